//! The message types a replay reads and writes, their CDR layouts and their `ros2msg`
//! definitions (as rosbag2 and the rosbags library write them: the type's text, then every
//! dependency after a line of 80 `=` and a line `MSG: pkg/Type`).

use super::cdr::{CdrError, CdrReader, CdrWriter};

/// `builtin_interfaces/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    pub fn from_ns(ns: i64) -> Self {
        Self { sec: ns.div_euclid(1_000_000_000) as i32, nanosec: ns.rem_euclid(1_000_000_000) as u32 }
    }

    pub fn to_ns(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `geometry_msgs/Point` and `geometry_msgs/Vector3` share this layout.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Xyz {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `sensor_msgs/JointState`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

/// `std_msgs/MultiArrayDimension`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MultiArrayDimension {
    pub label: String,
    pub size: u32,
    pub stride: u32,
}

/// `std_msgs/Float64MultiArray`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Float64MultiArray {
    pub dim: Vec<MultiArrayDimension>,
    pub data_offset: u32,
    pub data: Vec<f64>,
}

/// `sensor_msgs/PointField`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PointField {
    pub name: String,
    pub offset: u32,
    pub datatype: u8,
    pub count: u32,
}

/// `sensor_msgs/PointCloud2`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PointCloud2 {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub fields: Vec<PointField>,
    pub is_bigendian: bool,
    pub point_step: u32,
    pub row_step: u32,
    pub data: Vec<u8>,
    pub is_dense: bool,
}

/// `hrc_msgs/msg/VoxelGrid`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VoxelGridMsg {
    pub header: Header,
    pub origin: Xyz,
    pub resolution: f32,
    pub size: [u32; 3],
    pub cells: Vec<u8>,
}

/// `hrc_msgs/msg/SafetyState`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SafetyStateMsg {
    pub header: Header,
    pub v_max: f64,
    pub n_rh: Xyz,
    pub distance: f64,
    pub stop: bool,
}

/// `hrc_msgs/msg/TaskEvent`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TaskEventMsg {
    pub header: Header,
    pub task_id: String,
    pub actor: String,
    pub kind: u8,
    pub payload: String,
}

/// A message that can be read from and written to CDR, with its type name and definition.
pub trait RosMessage: Sized {
    /// `pkg/msg/Type`, the schema name.
    const TYPE: &'static str;
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError>;
    fn write(&self, w: &mut CdrWriter);

    fn decode(payload: &[u8]) -> Result<Self, CdrError> {
        Self::read(&mut CdrReader::new(payload)?)
    }

    fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        self.write(&mut w);
        w.finish()
    }
}

/// The header stamp of a message whose type starts with a `std_msgs/Header` (every type a
/// replay reads), from the first bytes of its CDR payload: the acquisition time, even of a
/// message whose body is damaged. `None` when the payload is too short, or the stamp is zero
/// (never set).
pub fn header_stamp_ns(payload: &[u8]) -> Option<i64> {
    let mut r = CdrReader::new(payload).ok()?;
    let stamp = Time { sec: r.i32().ok()?, nanosec: r.u32().ok()? };
    (stamp != Time::default()).then(|| stamp.to_ns())
}

fn read_header(r: &mut CdrReader<'_>) -> Result<Header, CdrError> {
    let sec = r.i32()?;
    let nanosec = r.u32()?;
    Ok(Header { stamp: Time { sec, nanosec }, frame_id: r.string()? })
}

fn write_header(w: &mut CdrWriter, h: &Header) {
    w.i32(h.stamp.sec);
    w.u32(h.stamp.nanosec);
    w.string(&h.frame_id);
}

fn read_xyz(r: &mut CdrReader<'_>) -> Result<Xyz, CdrError> {
    Ok(Xyz { x: r.f64()?, y: r.f64()?, z: r.f64()? })
}

fn write_xyz(w: &mut CdrWriter, v: &Xyz) {
    w.f64(v.x);
    w.f64(v.y);
    w.f64(v.z);
}

impl RosMessage for JointState {
    const TYPE: &'static str = "sensor_msgs/msg/JointState";
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: read_header(r)?,
            name: r.string_seq()?,
            position: r.f64_seq()?,
            velocity: r.f64_seq()?,
            effort: r.f64_seq()?,
        })
    }
    fn write(&self, w: &mut CdrWriter) {
        write_header(w, &self.header);
        w.string_seq(&self.name);
        w.f64_seq(&self.position);
        w.f64_seq(&self.velocity);
        w.f64_seq(&self.effort);
    }
}

impl RosMessage for Float64MultiArray {
    const TYPE: &'static str = "std_msgs/msg/Float64MultiArray";
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let n = r.seq_len(12)?;
        let dim = (0..n)
            .map(|_| Ok(MultiArrayDimension { label: r.string()?, size: r.u32()?, stride: r.u32()? }))
            .collect::<Result<_, CdrError>>()?;
        Ok(Self { dim, data_offset: r.u32()?, data: r.f64_seq()? })
    }
    fn write(&self, w: &mut CdrWriter) {
        w.u32(self.dim.len() as u32);
        for d in &self.dim {
            w.string(&d.label);
            w.u32(d.size);
            w.u32(d.stride);
        }
        w.u32(self.data_offset);
        w.f64_seq(&self.data);
    }
}

impl RosMessage for PointCloud2 {
    const TYPE: &'static str = "sensor_msgs/msg/PointCloud2";
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let header = read_header(r)?;
        let (height, width) = (r.u32()?, r.u32()?);
        let n = r.seq_len(13)?;
        let fields = (0..n)
            .map(|_| Ok(PointField { name: r.string()?, offset: r.u32()?, datatype: r.u8()?, count: r.u32()? }))
            .collect::<Result<_, CdrError>>()?;
        Ok(Self {
            header,
            height,
            width,
            fields,
            is_bigendian: r.bool()?,
            point_step: r.u32()?,
            row_step: r.u32()?,
            data: r.bytes()?.to_vec(),
            is_dense: r.bool()?,
        })
    }
    fn write(&self, w: &mut CdrWriter) {
        write_header(w, &self.header);
        w.u32(self.height);
        w.u32(self.width);
        w.u32(self.fields.len() as u32);
        for f in &self.fields {
            w.string(&f.name);
            w.u32(f.offset);
            w.u8(f.datatype);
            w.u32(f.count);
        }
        w.bool(self.is_bigendian);
        w.u32(self.point_step);
        w.u32(self.row_step);
        w.bytes(&self.data);
        w.bool(self.is_dense);
    }
}

impl RosMessage for VoxelGridMsg {
    const TYPE: &'static str = "hrc_msgs/msg/VoxelGrid";
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: read_header(r)?,
            origin: read_xyz(r)?,
            resolution: r.f32()?,
            size: [r.u32()?, r.u32()?, r.u32()?],
            cells: r.bytes()?.to_vec(),
        })
    }
    fn write(&self, w: &mut CdrWriter) {
        write_header(w, &self.header);
        write_xyz(w, &self.origin);
        w.f32(self.resolution);
        for s in self.size {
            w.u32(s);
        }
        w.bytes(&self.cells);
    }
}

impl RosMessage for SafetyStateMsg {
    const TYPE: &'static str = "hrc_msgs/msg/SafetyState";
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self { header: read_header(r)?, v_max: r.f64()?, n_rh: read_xyz(r)?, distance: r.f64()?, stop: r.bool()? })
    }
    fn write(&self, w: &mut CdrWriter) {
        write_header(w, &self.header);
        w.f64(self.v_max);
        write_xyz(w, &self.n_rh);
        w.f64(self.distance);
        w.bool(self.stop);
    }
}

impl RosMessage for TaskEventMsg {
    const TYPE: &'static str = "hrc_msgs/msg/TaskEvent";
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: read_header(r)?,
            task_id: r.string()?,
            actor: r.string()?,
            kind: r.u8()?,
            payload: r.string()?,
        })
    }
    fn write(&self, w: &mut CdrWriter) {
        write_header(w, &self.header);
        w.string(&self.task_id);
        w.string(&self.actor);
        w.u8(self.kind);
        w.string(&self.payload);
    }
}

const TIME: &str = "int32 sec\nuint32 nanosec\n";
const HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const XYZ: &str = "float64 x\nfloat64 y\nfloat64 z\n";

/// The `.msg` text of a type (comments removed) and the types it uses directly.
fn own_definition(type_name: &str) -> Option<(&'static str, &'static [&'static str])> {
    Some(match type_name {
        "builtin_interfaces/msg/Time" => (TIME, &[]),
        "std_msgs/msg/Header" => (HEADER, &["builtin_interfaces/msg/Time"]),
        "geometry_msgs/msg/Point" | "geometry_msgs/msg/Vector3" => (XYZ, &[]),
        "sensor_msgs/msg/JointState" => (
            "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
            &["std_msgs/msg/Header"],
        ),
        "std_msgs/msg/MultiArrayDimension" => ("string label\nuint32 size\nuint32 stride\n", &[]),
        "std_msgs/msg/MultiArrayLayout" => {
            ("std_msgs/MultiArrayDimension[] dim\nuint32 data_offset\n", &["std_msgs/msg/MultiArrayDimension"])
        }
        "std_msgs/msg/Float64MultiArray" => {
            ("std_msgs/MultiArrayLayout layout\nfloat64[] data\n", &["std_msgs/msg/MultiArrayLayout"])
        }
        "sensor_msgs/msg/PointField" => (
            "uint8 INT8=1\nuint8 UINT8=2\nuint8 INT16=3\nuint8 UINT16=4\nuint8 INT32=5\nuint8 UINT32=6\nuint8 FLOAT32=7\nuint8 FLOAT64=8\nstring name\nuint32 offset\nuint8 datatype\nuint32 count\n",
            &[],
        ),
        "sensor_msgs/msg/PointCloud2" => (
            "std_msgs/Header header\nuint32 height\nuint32 width\nsensor_msgs/PointField[] fields\nbool is_bigendian\nuint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n",
            &["std_msgs/msg/Header", "sensor_msgs/msg/PointField"],
        ),
        "hrc_msgs/msg/VoxelGrid" => (
            "std_msgs/Header header\ngeometry_msgs/Point origin\nfloat32 resolution\nuint32 size_x\nuint32 size_y\nuint32 size_z\nuint8[] cells\n",
            &["std_msgs/msg/Header", "geometry_msgs/msg/Point"],
        ),
        "hrc_msgs/msg/SafetyState" => (
            "std_msgs/Header header\nfloat64 v_max\ngeometry_msgs/Vector3 n_rh\nfloat64 distance\nbool stop\n",
            &["std_msgs/msg/Header", "geometry_msgs/msg/Vector3"],
        ),
        "hrc_msgs/msg/TaskEvent" => (
            "uint8 STARTED=0\nuint8 FINISHED=1\nuint8 FAILED=2\nuint8 ADDED=3\nuint8 TIME_UPDATE=4\nstd_msgs/Header header\nstring task_id\nstring actor\nuint8 kind\nstring payload\n",
            &["std_msgs/msg/Header"],
        ),
        _ => return None,
    })
}

/// The full `ros2msg` schema text of a known type, dependencies appended depth first in the
/// order they are used (the layout of rosbag2 and rosbags), each once.
pub fn definition(type_name: &str) -> Option<String> {
    let (text, _) = own_definition(type_name)?;
    let mut out = text.to_owned();
    let mut seen = vec![type_name.to_owned()];
    fn deps(t: &str, out: &mut String, seen: &mut Vec<String>) {
        let Some((_, uses)) = own_definition(t) else { return };
        for &d in uses {
            if seen.iter().any(|s| s == d) {
                continue;
            }
            seen.push(d.to_owned());
            let (text, _) = own_definition(d).unwrap_or(("", &[]));
            out.push_str(&"=".repeat(80));
            out.push_str("\nMSG: ");
            out.push_str(&d.replacen("/msg/", "/", 1));
            out.push('\n');
            out.push_str(text);
            deps(d, out, seen);
        }
    }
    deps(type_name, &mut out, &mut seen);
    Some(out)
}

/// Why a `ros2msg` schema text is not one: the first line that is not a field, a constant or a
/// comment, or no field at all.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum SchemaParseError {
    #[error("line {line}: {text:?} is not `type name`")]
    NotAField { line: usize, text: String },
    #[error("no fields")]
    NoFields,
}

/// The field names of the main section of a `ros2msg` schema text.
pub fn parse_fields(schema: &str) -> Result<Vec<String>, SchemaParseError> {
    let mut names = Vec::new();
    for (n, raw) in schema.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.starts_with("====") {
            break;
        }
        if line.is_empty() {
            continue;
        }
        let mut parts = line.split_whitespace();
        let (Some(ty), Some(name)) = (parts.next(), parts.next()) else {
            return Err(SchemaParseError::NotAField { line: n + 1, text: raw.to_owned() });
        };
        let type_ok = valid_type(ty);
        let name = name.split('=').next().unwrap_or(name);
        let name_ok = !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !type_ok || !name_ok {
            return Err(SchemaParseError::NotAField { line: n + 1, text: raw.to_owned() });
        }
        // Constants (`uint8 A=1`) are not fields.
        if !line.contains('=') {
            names.push(name.to_owned());
        }
    }
    if names.is_empty() {
        return Err(SchemaParseError::NoFields);
    }
    Ok(names)
}

/// A field type of the msg format: a primitive, `pkg/Type` or a same-package `Type`, with an
/// optional array suffix (`[]`, `[N]`, `[<=N]`) and string bound (`string<=N`).
fn valid_type(ty: &str) -> bool {
    const PRIMITIVES: [&str; 17] = [
        "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
        "uint64", "string", "wstring", "time", "duration",
    ];
    let base = ty.split('[').next().unwrap_or(ty);
    let base = base.split("<=").next().unwrap_or(base);
    let ident = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    let array_ok = ty[base.len()..].is_empty() || ty.contains('[') && ty.ends_with(']');
    let base_ok = PRIMITIVES.contains(&base)
        || match base.split_once('/') {
            Some((pkg, t)) => ident(pkg) && ident(t.trim_start_matches("msg/")),
            None => base.starts_with(|c: char| c.is_ascii_uppercase()) && ident(base),
        };
    base_ok && (array_ok || ty.starts_with("string<=") || ty.starts_with("wstring<="))
}

/// The field names hrc expects for a known type.
pub fn expected_fields(type_name: &str) -> Option<Vec<String>> {
    own_definition(type_name).and_then(|(text, _)| parse_fields(text).ok())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn definitions_have_the_rosbag2_layout() {
        let d = definition("sensor_msgs/msg/JointState").unwrap();
        let bar = "=".repeat(80);
        assert_eq!(
            d,
            format!(
                "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n{bar}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n{bar}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
            )
        );
        assert!(definition("hrc_msgs/msg/VoxelGrid").unwrap().contains("MSG: geometry_msgs/Point\nfloat64 x"));
        assert_eq!(parse_fields(&d).unwrap(), ["header", "name", "position", "velocity", "effort"]);
        assert!(parse_fields("this is not a schema at all\n").is_err());
    }

    #[test]
    fn the_bundled_msg_files_are_the_definitions_written() {
        // datasets/msg is what other tools (the interop tests' rosbags) learn hrc_msgs from.
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/msg");
        for name in ["VoxelGrid", "SafetyState", "TaskEvent"] {
            let text = std::fs::read_to_string(dir.join(format!("{name}.msg"))).unwrap();
            let lines: String = text
                .lines()
                .map(|l| l.split('#').next().unwrap().split_whitespace().collect::<Vec<_>>().join(" "))
                .filter(|l| !l.is_empty())
                .map(|l| l + "\n")
                .collect();
            assert_eq!(lines, own_definition(&format!("hrc_msgs/msg/{name}")).unwrap().0, "{name}.msg");
        }
    }

    #[test]
    fn round_trips() {
        let js = JointState {
            header: Header { stamp: Time::from_ns(1_500_000_001), frame_id: "base".into() },
            name: vec!["a".into(), "bb".into()],
            position: vec![1.0, -2.0],
            velocity: vec![0.5, 0.25],
            effort: vec![],
        };
        assert_eq!(JointState::decode(&js.encode()).unwrap(), js);
        let v = VoxelGridMsg {
            header: Header::default(),
            origin: Xyz { x: 1.0, y: 2.0, z: 3.0 },
            resolution: 0.05,
            size: [2, 1, 1],
            cells: vec![5, 9],
        };
        assert_eq!(VoxelGridMsg::decode(&v.encode()).unwrap(), v);
        let s = SafetyStateMsg {
            header: Header::default(),
            v_max: 0.7,
            n_rh: Xyz { x: 1.0, y: 0.0, z: 0.0 },
            distance: 1.9,
            stop: true,
        };
        assert_eq!(SafetyStateMsg::decode(&s.encode()).unwrap(), s);
        let t = TaskEventMsg {
            header: Header::default(),
            task_id: "3".into(),
            actor: "robot".into(),
            kind: 2,
            payload: String::new(),
        };
        assert_eq!(TaskEventMsg::decode(&t.encode()).unwrap(), t);
        let f = Float64MultiArray {
            dim: vec![MultiArrayDimension { label: "x".into(), size: 5, stride: 5 }],
            data_offset: 0,
            data: vec![1.0, 2.0],
        };
        assert_eq!(Float64MultiArray::decode(&f.encode()).unwrap(), f);
        let p = PointCloud2 {
            header: Header::default(),
            height: 1,
            width: 1,
            fields: vec![PointField { name: "x".into(), offset: 0, datatype: 7, count: 1 }],
            is_bigendian: false,
            point_step: 4,
            row_step: 4,
            data: vec![0, 0, 128, 63],
            is_dense: true,
        };
        assert_eq!(PointCloud2::decode(&p.encode()).unwrap(), p);
    }
}
