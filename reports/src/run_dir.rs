use std::fs;
use std::io;
use std::path::{Path, PathBuf};

/// Builds a directory through a temporary sibling that is renamed into place once complete,
/// so that a run directory is either complete or absent: never half written.
///
/// `build` fills the temporary directory it is given. An existing directory at `path` is
/// replaced only when `build` succeeded (it is moved aside first, then removed).
pub fn write_dir_atomically<T, E>(path: &Path, build: impl FnOnce(&Path) -> Result<T, E>) -> Result<T, E>
where
    E: From<io::Error>,
{
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    fs::create_dir_all(&dir)?;
    let name = path.file_name().ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "no directory name"))?;
    let tmp = dir.join(format!(".{}.{}.tmp", name.to_string_lossy(), std::process::id()));
    let _ = fs::remove_dir_all(&tmp);
    fs::create_dir(&tmp)?;
    let result = build(&tmp);
    let result = result.and_then(|value| {
        let old = dir.join(format!(".{}.{}.old", name.to_string_lossy(), std::process::id()));
        if path.exists() {
            fs::rename(path, &old)?;
        }
        fs::rename(&tmp, path)?;
        let _ = fs::remove_dir_all(&old);
        Ok(value)
    });
    if result.is_err() {
        let _ = fs::remove_dir_all(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn complete_or_absent() {
        let root = std::env::temp_dir().join(format!("hrc-reports-dir-{}", std::process::id()));
        let _ = fs::remove_dir_all(&root);
        let run = root.join("run");
        write_dir_atomically(&run, |d| fs::write(d.join("a.txt"), "1")).unwrap();
        assert_eq!(fs::read_to_string(run.join("a.txt")).unwrap(), "1");
        let failed: Result<(), io::Error> = write_dir_atomically(&run, |d| {
            fs::write(d.join("a.txt"), "2")?;
            Err(io::Error::other("replay failed"))
        });
        assert!(failed.is_err());
        assert_eq!(fs::read_to_string(run.join("a.txt")).unwrap(), "1", "the old run is kept");
        assert_eq!(fs::read_dir(&root).unwrap().count(), 1, "no temporary directory left");
        write_dir_atomically(&run, |d| fs::write(d.join("b.txt"), "3")).unwrap();
        assert!(!run.join("a.txt").exists() && run.join("b.txt").exists(), "replaced whole");
        fs::remove_dir_all(&root).unwrap();
    }
}
