//! Mesh files of a URDF's `<collision>` elements: where they are, and their triangles.
//!
//! Read: STL, binary or ASCII (the `stl_io` crate), the format of nearly every ROS collision
//! mesh. Other formats (COLLADA `.dae`, `.obj`) are reported as unread, and the caller falls
//! back to an approximation it names.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Vector3};

use super::cover::Triangle;

/// The most triangles one mesh may hold, and the largest file read: a collision mesh has
/// thousands of triangles; these bound the memory and time a hostile file can cost.
pub const MAX_TRIANGLES: usize = 1 << 20;
pub const MAX_FILE_BYTES: u64 = 1 << 26;

/// Where a URDF mesh reference points:
/// - `package://NAME/REST`: `DIR/NAME/REST` for each `DIR` of `package_path`, in order, or
///   `DIR/REST` when `DIR` itself is named `NAME`; then the nearest folder named `NAME` that
///   holds the URDF (a URDF usually sits in its package's `urdf/` folder);
/// - `file://PATH`: `PATH`;
/// - anything else: a path relative to the URDF's folder.
///
/// The first candidate that exists wins; the error lists what was tried.
pub(crate) fn resolve(uri: &str, urdf_dir: &Path, package_path: &[PathBuf]) -> Result<PathBuf, String> {
    let candidates = candidates(uri, urdf_dir, package_path);
    if let Some(found) = candidates.iter().find(|p| p.is_file()) {
        return Ok(found.clone());
    }
    let tried: Vec<String> = candidates.iter().map(|p| p.display().to_string()).collect();
    Err(if tried.is_empty() {
        format!("{uri}: no package folder to look in (set [robot] package_path)")
    } else {
        format!("{uri}: not found (tried {})", tried.join(", "))
    })
}

fn candidates(uri: &str, urdf_dir: &Path, package_path: &[PathBuf]) -> Vec<PathBuf> {
    if let Some(rest) = uri.strip_prefix("package://") {
        let (package, inside) = rest.split_once('/').unwrap_or((rest, ""));
        let mut out = Vec::new();
        for dir in package_path {
            out.push(dir.join(package).join(inside));
            if dir.file_name().is_some_and(|n| n == package) {
                out.push(dir.join(inside));
            }
        }
        if let Some(root) = urdf_dir.ancestors().find(|a| a.file_name().is_some_and(|n| n == package)) {
            out.push(root.join(inside));
        }
        return out;
    }
    match uri.strip_prefix("file://") {
        Some(path) => vec![PathBuf::from(path)],
        None => vec![urdf_dir.join(uri)],
    }
}

/// The triangles of a mesh file, scaled per axis and placed by `at` (the collision origin).
pub(crate) fn read_triangles(path: &Path, scale: Vector3<f64>, at: &Isometry3<f64>) -> Result<Vec<Triangle>, String> {
    let name = path.display();
    let is_stl = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("stl"));
    if !is_stl {
        return Err(format!("{name}: only STL meshes are read"));
    }
    let size = std::fs::metadata(path).map_err(|e| format!("{name}: cannot read: {e}"))?.len();
    if size > MAX_FILE_BYTES {
        return Err(format!("{name}: {size} bytes, more than the {MAX_FILE_BYTES} a collision mesh may have"));
    }
    let bytes = std::fs::read(path).map_err(|e| format!("{name}: cannot read: {e}"))?;
    let triangles = stl_triangles(&bytes, scale, at).map_err(|e| format!("{name}: {e}"))?;
    if triangles.is_empty() {
        return Err(format!("{name}: holds no triangles"));
    }
    Ok(triangles)
}

/// The triangles of STL bytes (binary or ASCII), scaled and placed.
pub(crate) fn stl_triangles(bytes: &[u8], scale: Vector3<f64>, at: &Isometry3<f64>) -> Result<Vec<Triangle>, String> {
    let mesh = stl_io::read_stl(&mut Cursor::new(bytes)).map_err(|e| format!("does not parse as STL: {e}"))?;
    if mesh.faces.len() > MAX_TRIANGLES {
        return Err(format!("holds more than {MAX_TRIANGLES} triangles"));
    }
    let place = |i: usize| -> Result<Point3<f64>, String> {
        let v = mesh.vertices.get(i).ok_or("a face names a missing vertex")?;
        let p = Point3::new(f64::from(v[0]) * scale.x, f64::from(v[1]) * scale.y, f64::from(v[2]) * scale.z);
        if !p.iter().all(|c| c.is_finite()) {
            return Err(format!("vertex {i} is not finite"));
        }
        Ok(at * p)
    };
    mesh.faces.iter().map(|f| Ok([place(f.vertices[0])?, place(f.vertices[1])?, place(f.vertices[2])?])).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_tree() -> PathBuf {
        let root = std::env::temp_dir().join(format!("hrc-mesh-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(root.join("ws/my_robot/meshes")).unwrap();
        std::fs::create_dir_all(root.join("ws/my_robot/urdf")).unwrap();
        std::fs::write(root.join("ws/my_robot/meshes/a.stl"), b"solid a\nendsolid a\n").unwrap();
        root
    }

    #[test]
    fn package_uris_are_found_in_the_package_path_and_above_the_urdf() {
        let root = temp_tree();
        let urdf_dir = root.join("ws/my_robot/urdf");
        let want = root.join("ws/my_robot/meshes/a.stl");
        let uri = "package://my_robot/meshes/a.stl";
        assert_eq!(resolve(uri, &urdf_dir, &[]).unwrap(), want);
        assert_eq!(resolve(uri, Path::new("/"), &[root.join("ws")]).unwrap(), want);
        assert_eq!(resolve(uri, Path::new("/"), &[root.join("ws/my_robot")]).unwrap(), want);
        assert_eq!(resolve("../meshes/a.stl", &urdf_dir, &[]).unwrap(), urdf_dir.join("../meshes/a.stl"));
        let file_uri = format!("file://{}", want.display());
        assert_eq!(resolve(&file_uri, Path::new("/"), &[]).unwrap(), want);
        let e = resolve("package://other/m.stl", &urdf_dir, &[root.join("ws")]).unwrap_err();
        assert!(e.starts_with("package://other/m.stl: not found (tried ") && e.contains("ws/other/m.stl"), "{e}");
        let e = resolve("package://other/m.stl", Path::new("/"), &[]).unwrap_err();
        assert!(e.contains("package_path"), "{e}");
        std::fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn binary_and_ascii_stl_are_read_and_bad_ones_refused() {
        let ascii = b"solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
        let at = Isometry3::translation(0.0, 0.0, 1.0);
        let t = stl_triangles(ascii, Vector3::new(2.0, 1.0, 1.0), &at).unwrap();
        assert_eq!(t, vec![[Point3::new(0.0, 0.0, 1.0), Point3::new(2.0, 0.0, 1.0), Point3::new(0.0, 1.0, 1.0)]]);
        let mut binary = vec![0u8; 80];
        binary.extend(1u32.to_le_bytes());
        for v in [[0f32; 3], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
            binary.extend(v.iter().flat_map(|c| c.to_le_bytes()));
        }
        binary.extend([0u8; 2]);
        let t = stl_triangles(&binary, Vector3::repeat(1.0), &Isometry3::identity()).unwrap();
        assert_eq!(t[0][1], Point3::new(1.0, 0.0, 0.0));
        let mut huge = vec![0u8; 80];
        huge.extend(u32::MAX.to_le_bytes());
        assert!(stl_triangles(&huge, Vector3::repeat(1.0), &at).is_err());
        assert!(stl_triangles(b"not a mesh", Vector3::repeat(1.0), &at).is_err());
        let nan = String::from_utf8_lossy(ascii).replace("vertex 1 0 0", "vertex nan 0 0");
        assert!(stl_triangles(nan.as_bytes(), Vector3::repeat(1.0), &at).is_err());
    }
}
