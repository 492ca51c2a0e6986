//! `scenario.toml`: what `hrc record` simulates (`datasets/README.md`).
//!
//! ```toml
//! name = "ima"
//! cell = "cell.toml"            # the session's files, relative to this file
//! job = "job.toml"
//! events = "events.toml"        # optional: injected failures, durations, job changes
//! scheduler = "levels"          # or "baseline"
//! seed = 7                      # the cameras' noise and dropout
//! duration_s = 400.0            # the time limit of the recording, (0, 86400] s
//! record_rate_hz = 500.0        # /joint_states and /rs4/safety, (0, 500] Hz (default: every tick)
//!
//! [grid]                        # the monitored volume, cell frame
//! origin_m = [-2.5, -2.5, 0.0]
//! size = [50, 50, 22]           # at most 2^26 cells in all
//! cell_m = 0.1
//! rate_hz = 10.0                # the cameras fire together (synchronized sensors), [0.1, 100] Hz
//! sensor_maps = true            # write /rs4/sensor_<k>/voxels besides /rs4/voxels
//!
//! [[camera]]                    # any number
//! name = "north"
//! xyz = [0.0, 2.5, 2.4]
//! look_at = [0.0, 0.0, 0.8]
//! fov_deg = [87.0, 58.0]        # each in (0, 170] degrees
//! rays = [96, 64]               # at most 2^24 rays in all
//! range_m = 6.0
//! noise_m = 0.005               # optional, default 0; [0, 1] m
//! dropout = 0.01                # optional, default 0; [0, 1]
//!
//! [[static_box]]                # what the cameras see besides the cell's scene: cell frame
//! name = "machine"
//! min_m = [1.0, -2.5, 0.0]
//! max_m = [2.5, -1.2, 1.8]
//!
//! [places]                      # where the human stands: floor x, y; optional face, reach
//! rest = { xy = [2.0, 2.0], face = [0.0, 0.0] }
//! machine = { xy = [1.6, -0.9], face = [1.6, -2.0], reach = [1.6, -1.3, 1.1] }
//!
//! [human]
//! height_m = 1.75
//! width_m = 0.45
//! speed_mps = 1.2               # (0, 2] m/s
//! accel_mps2 = 1.0              # (0, 100] m/s^2
//! turn_radps = 3.0              # (0, 100] rad/s
//! rest = "rest"                 # where the human waits
//! [human.tasks]                 # the place of every task the human may be given
//! T3 = "machine"
//!
//! [[hinder]]                    # walk into the robot's area and stay there
//! at_s = 50.0
//! place = "robot_area"
//! duration_s = 25.0
//! [[cross]]                     # walk across the cell through the places of `route`
//! at_s = 10.0
//! route = ["west", "east"]
//! ```
//!
//! Times are seconds from the recording's start, in [0, 86400] (a hinder's `duration_s` above
//! zero). Every coordinate (`origin_m`, `xyz`, `look_at`, the boxes' corners, `xy`, `face`,
//! `reach`) lies in [-1000, 1000] m, and every length (`cell_m`, `range_m`, `height_m`,
//! `width_m`) in (0, 1000] m ([`crate::limits`]). What the cameras keep in memory for a recording
//! (their rays, each ray's walk to the grid's edge, their per-cell counts, a frame's maps) is
//! estimated from the grid and the rays before anything is allocated, and a scenario above 8 GiB
//! is refused. A value outside its range, a list of the wrong length, a place, task or key that
//! does not exist is an error naming the file, the key and the value.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::Point3;
use serde::Deserialize;

use super::body::BodySize;
use super::camera::{CameraModel, world_worst_bytes};
use super::human::{Gait, Intervention, Place};
use super::rays::Bounds;
use crate::limits::{CELLS, DECELERATION_MPS2, LENGTH_M, Limit, POSITION_M, RATE_HZ, RAYS, TIME_S};
use crate::replay::ReplayError;
use crate::safety::GridGeometry;
use crate::schedule::{Actor, Job, SchedulerKind};

/// A recording's length or a hinder's stay, s: above zero (a recording of nothing, or a stay
/// of none, is a mistake), at most the day of any time.
const SPAN_S: Limit = Limit::above(0.0, TIME_S.max, "s");

/// How often the cameras fire, Hz. At least one map per the watchdog's largest age
/// (`MAP_AGE_S`, 10 s), or every map would be stale before the next and the robot stand still
/// for good. At most a map per 10 ms, beyond the depth cameras of such cells (30 to 90 Hz):
/// every map is ray-cast by each camera and replanned around in the loop, so the rate
/// multiplies a recording's time, and above the 500 Hz tick the frames would fall behind
/// their own schedule, a map every tick for ever.
const SENSOR_RATE_HZ: Limit = Limit::closed(0.1, 100.0, "Hz");

/// A camera's field of view along each axis, degrees: the rays spread as tan(fov / 2), which
/// grows without bound towards 180 degrees; a pinhole model has no wider lens.
const FOV_DEG: Limit = Limit::above(0.0, 170.0, "deg");

/// The standard deviation of a camera's depth noise, m: depth cameras have millimetres to
/// centimetres; a metre leaves no map worth the name.
const NOISE_M: Limit = Limit::closed(0.0, 1.0, "m");

/// A probability (a pixel without depth).
const PROBABILITY: Limit = Limit::closed(0.0, 1.0, "");

/// The operator's walking speed, m/s: above zero, at most ISO/TS 15066's walking human.
const WALK_MPS: Limit = Limit::above(0.0, 2.0, "m/s");

/// How fast the operator turns, rad/s: above zero (or they never face their way), and far
/// beyond a person's few rad/s.
const TURN_RADPS: Limit = Limit::above(0.0, 100.0, "rad/s");

/// What the simulated world may keep for a recording, bytes ([`world_worst_bytes`]:
/// the cameras' rays, their walks through the grid and their per-cell counts, and a frame's
/// maps), checked before any of it is allocated: a workstation's memory. A ray's walk goes to
/// the grid's edge, so this, not [`RAYS`] or [`CELLS`] alone, is what bounds a many-ray camera
/// over a large grid.
const WORLD_BYTES: Limit = Limit::closed(0.0, (1u64 << 33) as f64, "bytes");

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioToml {
    name: String,
    cell: PathBuf,
    job: PathBuf,
    events: Option<PathBuf>,
    #[serde(default = "levels")]
    scheduler: String,
    #[serde(default)]
    seed: u64,
    duration_s: f64,
    #[serde(default = "robot_rate")]
    record_rate_hz: f64,
    grid: GridToml,
    #[serde(default)]
    camera: Vec<CameraToml>,
    #[serde(default)]
    static_box: Vec<BoxToml>,
    #[serde(default)]
    places: BTreeMap<String, PlaceToml>,
    human: HumanToml,
    #[serde(default)]
    hinder: Vec<HinderToml>,
    #[serde(default)]
    cross: Vec<CrossToml>,
}

fn robot_rate() -> f64 {
    500.0
}

fn levels() -> String {
    "levels".into()
}

// Coordinates are read as lists, not arrays, so that a list of the wrong length is refused
// naming its key, as an out-of-range coordinate is (`position`).

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GridToml {
    origin_m: Vec<f64>,
    size: [u32; 3],
    cell_m: f64,
    rate_hz: f64,
    #[serde(default = "yes")]
    sensor_maps: bool,
}

fn yes() -> bool {
    true
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraToml {
    name: String,
    xyz: Vec<f64>,
    look_at: Vec<f64>,
    fov_deg: [f64; 2],
    rays: [u32; 2],
    range_m: f64,
    #[serde(default)]
    noise_m: f64,
    #[serde(default)]
    dropout: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxToml {
    name: String,
    min_m: Vec<f64>,
    max_m: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlaceToml {
    xy: Vec<f64>,
    face: Option<Vec<f64>>,
    reach: Option<Vec<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct HumanToml {
    #[serde(default = "height")]
    height_m: f64,
    #[serde(default = "width")]
    width_m: f64,
    #[serde(default = "speed")]
    speed_mps: f64,
    #[serde(default = "accel")]
    accel_mps2: f64,
    #[serde(default = "turn")]
    turn_radps: f64,
    rest: String,
    #[serde(default)]
    tasks: BTreeMap<String, String>,
}

fn height() -> f64 {
    BodySize::default().height_m
}
fn width() -> f64 {
    BodySize::default().width_m
}
fn speed() -> f64 {
    1.2
}
fn accel() -> f64 {
    1.0
}
fn turn() -> f64 {
    3.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct HinderToml {
    at_s: f64,
    place: String,
    duration_s: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CrossToml {
    at_s: f64,
    route: Vec<String>,
}

/// A loaded, checked scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub file: PathBuf,
    pub name: String,
    pub cell: PathBuf,
    pub job: PathBuf,
    pub events: Option<PathBuf>,
    pub scheduler: SchedulerKind,
    pub seed: u64,
    pub duration_s: f64,
    /// `/joint_states` and `/rs4/safety` are written at this rate (the robot's 500 Hz by
    /// default; lower keeps a committed log small), Hz.
    pub record_rate_hz: f64,
    pub grid: GridGeometry,
    pub rate_hz: f64,
    pub sensor_maps: bool,
    pub cameras: Vec<CameraModel>,
    pub static_boxes: Vec<Bounds>,
    pub size: BodySize,
    pub gait: Gait,
    pub rest: Place,
    /// The place of each task the human may do.
    pub task_places: BTreeMap<String, Place>,
    pub interventions: Vec<Intervention>,
}

fn input(file: &Path, key: &str, message: impl Into<String>) -> ReplayError {
    ReplayError::Input { file: file.display().to_string(), key: key.to_owned(), message: message.into() }
}

/// `value` if `limit` holds it, else the error naming `file`, `key`, the value and the range.
fn check(file: &Path, key: &str, limit: Limit, value: f64) -> Result<f64, ReplayError> {
    limit.check(value).map_err(|e| input(file, key, e.to_string()))
}

/// `N` coordinates of a point in the cell, m.
fn position<const N: usize>(file: &Path, key: &str, values: &[f64]) -> Result<[f64; N], ReplayError> {
    let coords: [f64; N] =
        values.try_into().map_err(|_| input(file, key, format!("expected {N} coordinates, got {}", values.len())))?;
    POSITION_M.check_all(&coords).map_err(|e| input(file, key, e.to_string()))?;
    Ok(coords)
}

fn nanos(s: f64) -> i64 {
    (s * 1e9).round() as i64
}

/// The monitored volume and the cameras' rate.
fn parse_grid(file: &Path, g: &GridToml) -> Result<GridGeometry, ReplayError> {
    let origin_m = position::<3>(file, "grid.origin_m", &g.origin_m)?;
    // In f64: three u32 multiplied may overflow a u64, never an f64.
    check(file, "grid.size", CELLS, g.size.iter().map(|&s| f64::from(s)).product())?;
    // The log carries the cell side as a float32: the recorder's maps use that value, so
    // that a replay of the log sees exactly the cells the recording saw.
    let cell_m = f64::from(check(file, "grid.cell_m", LENGTH_M, g.cell_m)? as f32);
    let grid = GridGeometry { origin_m: Point3::from(origin_m), resolution_m: cell_m, size: g.size };
    // A side below float32's smallest rounds to 0, which this refuses.
    grid.validate().map_err(|e| input(file, "grid", crate::error_chain(&e)))?;
    check(file, "grid.rate_hz", SENSOR_RATE_HZ, g.rate_hz)?;
    Ok(grid)
}

/// Camera `k`.
fn parse_camera(file: &Path, k: usize, c: &CameraToml) -> Result<CameraModel, ReplayError> {
    let key = |field: &str| format!("camera[{k}] ({}).{field}", c.name);
    let origin_m = Point3::from(position::<3>(file, &key("xyz"), &c.xyz)?);
    let look_at_m = Point3::from(position::<3>(file, &key("look_at"), &c.look_at)?);
    if look_at_m == origin_m {
        return Err(input(file, &key("look_at"), "the camera looks at its own centre"));
    }
    FOV_DEG.check_all(&c.fov_deg).map_err(|e| input(file, &key("fov_deg"), e.to_string()))?;
    check(file, &key("rays"), RAYS, f64::from(c.rays[0]) * f64::from(c.rays[1]))?;
    Ok(CameraModel {
        name: c.name.clone(),
        origin_m,
        look_at_m,
        fov_deg: c.fov_deg,
        rays: c.rays,
        range_m: check(file, &key("range_m"), LENGTH_M, c.range_m)?,
        noise_m: check(file, &key("noise_m"), NOISE_M, c.noise_m)?,
        dropout: check(file, &key("dropout"), PROBABILITY, c.dropout)?,
    })
}

/// Static box `k`.
fn parse_box(file: &Path, k: usize, b: &BoxToml) -> Result<Bounds, ReplayError> {
    let key = |field: &str| format!("static_box[{k}] ({}).{field}", b.name);
    let min_m = position::<3>(file, &key("min_m"), &b.min_m)?;
    let max_m = position::<3>(file, &key("max_m"), &b.max_m)?;
    if !(0..3).all(|i| min_m[i] < max_m[i]) {
        return Err(input(file, &key("max_m"), "expected min_m < max_m on every axis"));
    }
    Ok(Bounds { min_m: Point3::from(min_m), max_m: Point3::from(max_m) })
}

/// The place `name`.
fn parse_place(file: &Path, name: &str, p: &PlaceToml) -> Result<Place, ReplayError> {
    let key = |field: &str| format!("places.{name}.{field}");
    Ok(Place {
        xy_m: position(file, &key("xy"), &p.xy)?,
        face_m: p.face.as_deref().map(|f| position(file, &key("face"), f)).transpose()?,
        reach_m: p.reach.as_deref().map(|r| position(file, &key("reach"), r).map(Point3::from)).transpose()?,
    })
}

/// The operator's body and gait.
fn parse_body(file: &Path, h: &HumanToml) -> Result<(BodySize, Gait), ReplayError> {
    let size = BodySize {
        height_m: check(file, "human.height_m", LENGTH_M, h.height_m)?,
        width_m: check(file, "human.width_m", LENGTH_M, h.width_m)?,
    };
    let gait = Gait {
        speed_mps: check(file, "human.speed_mps", WALK_MPS, h.speed_mps)?,
        // It brakes the walk too, towards each place.
        accel_mps2: check(file, "human.accel_mps2", DECELERATION_MPS2, h.accel_mps2)?,
        turn_radps: check(file, "human.turn_radps", TURN_RADPS, h.turn_radps)?,
    };
    Ok((size, gait))
}

/// The places of `[places]`, by name.
struct Places(BTreeMap<String, Place>);

impl Places {
    fn parse(file: &Path, places: &BTreeMap<String, PlaceToml>) -> Result<Places, ReplayError> {
        places
            .iter()
            .map(|(name, p)| Ok((name.clone(), parse_place(file, name, p)?)))
            .collect::<Result<_, _>>()
            .map(Places)
    }

    /// The place `name`, which `key` of `file` names.
    fn get(&self, file: &Path, name: &str, key: &str) -> Result<Place, ReplayError> {
        self.0.get(name).cloned().ok_or_else(|| {
            let known: Vec<&str> = self.0.keys().map(String::as_str).collect();
            input(file, key, format!("unknown place {name:?}; [places] has {}", known.join(", ")))
        })
    }
}

/// The hinders and crossings, in the file's order.
fn parse_interventions(
    file: &Path,
    hinder: &[HinderToml],
    cross: &[CrossToml],
    places: &Places,
) -> Result<Vec<Intervention>, ReplayError> {
    let mut interventions = Vec::new();
    for (k, i) in hinder.iter().enumerate() {
        let key = |field: &str| format!("hinder[{k}].{field}");
        interventions.push(Intervention {
            at_ns: nanos(check(file, &key("at_s"), TIME_S, i.at_s)?),
            route: vec![places.get(file, &i.place, &key("place"))?],
            stay_ns: nanos(check(file, &key("duration_s"), SPAN_S, i.duration_s)?),
        });
    }
    for (k, c) in cross.iter().enumerate() {
        let at_s = check(file, &format!("cross[{k}].at_s"), TIME_S, c.at_s)?;
        if c.route.is_empty() {
            return Err(input(file, &format!("cross[{k}].route"), "expected the places to walk through"));
        }
        let route = c
            .route
            .iter()
            .enumerate()
            .map(|(j, p)| places.get(file, p, &format!("cross[{k}].route[{j}]")))
            .collect::<Result<Vec<_>, _>>()?;
        interventions.push(Intervention { at_ns: nanos(at_s), route, stay_ns: 0 });
    }
    Ok(interventions)
}

impl Scenario {
    pub fn load(path: &Path) -> Result<Scenario, ReplayError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ReplayError::Read { file: path.display().to_string(), source })?;
        Self::parse(&text, path)
    }

    /// Parses a scenario; the session files it names stay relative to `path`'s directory.
    /// Every number is checked against its range here, and the world's memory before the
    /// world is made (`WORLD_BYTES`).
    pub fn parse(text: &str, path: &Path) -> Result<Scenario, ReplayError> {
        let t: ScenarioToml = toml::from_str(text).map_err(|source| ReplayError::Syntax {
            file: path.display().to_string(),
            key: "(schema)",
            source: crate::TomlError::from(source),
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        check(path, "duration_s", SPAN_S, t.duration_s)?;
        check(path, "record_rate_hz", RATE_HZ, t.record_rate_hz)?;
        let scheduler = match t.scheduler.as_str() {
            "levels" => SchedulerKind::Levels,
            "baseline" => SchedulerKind::Baseline,
            other => {
                return Err(input(path, "scheduler", format!("expected \"levels\" or \"baseline\", got {other:?}")));
            }
        };
        let grid = parse_grid(path, &t.grid)?;
        let cameras =
            t.camera.iter().enumerate().map(|(k, c)| parse_camera(path, k, c)).collect::<Result<Vec<_>, _>>()?;
        if cameras.is_empty() {
            return Err(input(path, "camera", "a scenario needs at least one [[camera]]"));
        }
        WORLD_BYTES
            .check(world_worst_bytes(&grid, &cameras))
            .map_err(|e| input(path, "camera", format!("the cameras' rays, their walks and maps over [grid]: {e}")))?;
        let static_boxes =
            t.static_box.iter().enumerate().map(|(k, b)| parse_box(path, k, b)).collect::<Result<Vec<_>, _>>()?;
        let places = Places::parse(path, &t.places)?;
        let (size, gait) = parse_body(path, &t.human)?;
        let mut task_places = BTreeMap::new();
        for (task, p) in &t.human.tasks {
            task_places.insert(task.clone(), places.get(path, p, &format!("human.tasks.{task}"))?);
        }
        let interventions = parse_interventions(path, &t.hinder, &t.cross, &places)?;
        Ok(Scenario {
            file: path.to_path_buf(),
            name: t.name,
            cell: dir.join(&t.cell),
            job: dir.join(&t.job),
            events: t.events.map(|e| dir.join(e)),
            scheduler,
            seed: t.seed,
            duration_s: t.duration_s,
            record_rate_hz: t.record_rate_hz,
            grid,
            rate_hz: t.grid.rate_hz,
            sensor_maps: t.grid.sensor_maps,
            cameras,
            static_boxes,
            size,
            gait,
            rest: places.get(path, &t.human.rest, "human.rest")?,
            task_places,
            interventions,
        })
    }

    /// Every task of `job` that the human can do has a place.
    pub fn check_job(&self, job: &Job) -> Result<(), ReplayError> {
        for task in &job.tasks {
            if task.capability(Actor::Human).is_some() && !self.task_places.contains_key(&task.id) {
                return Err(input(
                    &self.file,
                    &format!("human.tasks.{}", task.id),
                    format!("task {} of {} can be given to the human: it needs a place", task.id, self.job.display()),
                ));
            }
        }
        for task in self.task_places.keys() {
            if job.index_of(task).is_none() {
                return Err(input(
                    &self.file,
                    &format!("human.tasks.{task}"),
                    format!("no task {task} in {}", self.job.display()),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCENARIO: &str = r#"
        name = "t"
        cell = "cell.toml"
        job = "job.toml"
        duration_s = 10.0
        [grid]
        origin_m = [0.0, 0.0, 0.0]
        size = [10, 10, 10]
        cell_m = 0.1
        rate_hz = 10.0
        [[camera]]
        name = "c"
        xyz = [0.0, 0.0, 2.0]
        look_at = [0.5, 0.5, 0.0]
        fov_deg = [60.0, 45.0]
        rays = [10, 8]
        range_m = 5.0
        [places]
        rest = { xy = [1.0, 1.0] }
        [human]
        rest = "rest"
        [human.tasks]
        a = "rest"
        [[hinder]]
        at_s = 1.0
        place = "rest"
        duration_s = 3.0
        [[cross]]
        at_s = 2.0
        route = ["rest"]
    "#;

    fn parse(text: &str) -> Result<Scenario, ReplayError> {
        Scenario::parse(text, Path::new("dir/scenario.toml"))
    }

    #[test]
    fn a_scenario_parses_with_its_defaults_and_paths_beside_it() {
        let s = parse(SCENARIO).unwrap();
        assert_eq!(s.cell, Path::new("dir/cell.toml"));
        assert_eq!(s.cameras[0].noise_m, 0.0);
        assert_eq!(s.gait.speed_mps, 1.2);
        assert!(s.sensor_maps);
        assert_eq!(s.task_places["a"].xy_m, [1.0, 1.0]);
    }

    #[test]
    fn errors_name_the_file_and_the_key() {
        let msg = |text: String| crate::error_chain(&parse(&text).unwrap_err());
        let m = msg(SCENARIO.replace("a = \"rest\"", "a = \"nowhere\""));
        assert!(m.starts_with("dir/scenario.toml: human.tasks.a: unknown place \"nowhere\""), "{m}");
        let m = msg(SCENARIO.replace("range_m = 5.0", "range_m = 5.0\nfocus = 1"));
        assert!(m.contains("dir/scenario.toml") && m.contains("unknown field `focus`"), "{m}");
        let m = msg(SCENARIO.replace("range_m = 5.0", "range_m = -1.0"));
        assert!(m.starts_with("dir/scenario.toml: camera[0] (c).range_m: expected"), "{m}");
        let m = msg(SCENARIO.replace("[human]", "[human]\nspeed_mps = 3.0"));
        assert!(m.starts_with("dir/scenario.toml: human.speed_mps:"), "{m}");
    }

    /// For each `(from, to, message)`: `SCENARIO` with its first `from` replaced by `to` is
    /// refused with `message` after the file's name.
    fn assert_all_refused(cases: &[(&str, &str, &str)]) {
        for (from, to, message) in cases {
            assert!(SCENARIO.contains(from), "{from:?} is not in the scenario");
            let e = parse(&SCENARIO.replacen(from, to, 1)).unwrap_err().to_string();
            assert_eq!(e, format!("dir/scenario.toml: {message}"), "{to}");
        }
    }

    #[test]
    fn the_fuzzed_values_are_refused_naming_the_file_the_key_and_the_value() {
        let cases = [
            // An allocation of 1.1 TB when the world was made: refused before.
            (
                "rays = [10, 8]",
                "rays = [100000, 100000]",
                "camera[0] (c).rays: expected a value in [1, 16777216] rays, got 10000000000",
            ),
            // A map every tick for ever: a hang.
            ("rate_hz = 10.0", "rate_hz = 1e6", "grid.rate_hz: expected a value in [0.1, 100] Hz, got 1000000"),
            (
                "xyz = [0.0, 0.0, 2.0]",
                "xyz = [inf, 0.0, 2.0]",
                "camera[0] (c).xyz: expected a value in [-1000, 1000] m, got inf",
            ),
            (
                "look_at = [0.5, 0.5, 0.0]",
                "look_at = [nan, 0.5, 0.0]",
                "camera[0] (c).look_at: expected a value in [-1000, 1000] m, got NaN",
            ),
            ("xy = [1.0, 1.0]", "xy = [nan, 1.0]", "places.rest.xy: expected a value in [-1000, 1000] m, got NaN"),
            ("xy = [1.0, 1.0]", "xy = [1.0, 1.0, 1.0]", "places.rest.xy: expected 2 coordinates, got 3"),
            ("at_s = 1.0", "at_s = nan", "hinder[0].at_s: expected a value in [0, 86400] s, got NaN"),
        ];
        assert_all_refused(&cases);
    }

    #[test]
    fn every_number_is_refused_outside_its_range() {
        let cases = [
            (
                "duration_s = 10.0",
                "duration_s = 1e12",
                "duration_s: expected a value in (0, 86400] s, got 1000000000000",
            ),
            (
                "duration_s = 10.0",
                "duration_s = 10.0\nrecord_rate_hz = 0.0",
                "record_rate_hz: expected a value in (0, 500] Hz, got 0",
            ),
            (
                "origin_m = [0.0, 0.0, 0.0]",
                "origin_m = [0.0, -inf, 0.0]",
                "grid.origin_m: expected a value in [-1000, 1000] m, got -inf",
            ),
            ("origin_m = [0.0, 0.0, 0.0]", "origin_m = [0.0, 0.0]", "grid.origin_m: expected 3 coordinates, got 2"),
            ("size = [10, 10, 10]", "size = [10, 0, 10]", "grid.size: expected a value in [1, 67108864] cells, got 0"),
            // The product of three u32 overflows a u64.
            (
                "size = [10, 10, 10]",
                "size = [4294967295, 4294967295, 4294967295]",
                "grid.size: expected a value in [1, 67108864] cells, got 7.9228162458924105e28",
            ),
            ("cell_m = 0.1", "cell_m = nan", "grid.cell_m: expected a value in (0, 1000] m, got NaN"),
            ("rate_hz = 10.0", "rate_hz = 0.01", "grid.rate_hz: expected a value in [0.1, 100] Hz, got 0.01"),
            (
                "look_at = [0.5, 0.5, 0.0]",
                "look_at = [0.0, 0.0, 2.0]",
                "camera[0] (c).look_at: the camera looks at its own centre",
            ),
            (
                "fov_deg = [60.0, 45.0]",
                "fov_deg = [60.0, 180.0]",
                "camera[0] (c).fov_deg: expected a value in (0, 170] deg, got 180",
            ),
            ("rays = [10, 8]", "rays = [0, 8]", "camera[0] (c).rays: expected a value in [1, 16777216] rays, got 0"),
            ("range_m = 5.0", "range_m = inf", "camera[0] (c).range_m: expected a value in (0, 1000] m, got inf"),
            (
                "range_m = 5.0",
                "range_m = 5.0\nnoise_m = -0.1",
                "camera[0] (c).noise_m: expected a value in [0, 1] m, got -0.1",
            ),
            (
                "range_m = 5.0",
                "range_m = 5.0\ndropout = 1.5",
                "camera[0] (c).dropout: expected a value in [0, 1], got 1.5",
            ),
            ("[places]", BOX_NAN, "static_box[0] (b).min_m: expected a value in [-1000, 1000] m, got NaN"),
            ("[places]", BOX_INSIDE_OUT, "static_box[0] (b).max_m: expected min_m < max_m on every axis"),
            (
                "xy = [1.0, 1.0] }",
                "xy = [1.0, 1.0], face = [1e9, 0.0] }",
                "places.rest.face: expected a value in [-1000, 1000] m, got 1000000000",
            ),
            (
                "xy = [1.0, 1.0] }",
                "xy = [1.0, 1.0], reach = [1.0, 1.0] }",
                "places.rest.reach: expected 3 coordinates, got 2",
            ),
            ("[human]", "[human]\nheight_m = nan", "human.height_m: expected a value in (0, 1000] m, got NaN"),
            ("[human]", "[human]\nwidth_m = 0.0", "human.width_m: expected a value in (0, 1000] m, got 0"),
            ("[human]", "[human]\nspeed_mps = 3.0", "human.speed_mps: expected a value in (0, 2] m/s, got 3"),
            ("[human]", "[human]\naccel_mps2 = 0.0", "human.accel_mps2: expected a value in (0, 100] m/s^2, got 0"),
            ("[human]", "[human]\nturn_radps = inf", "human.turn_radps: expected a value in (0, 100] rad/s, got inf"),
            ("duration_s = 3.0", "duration_s = nan", "hinder[0].duration_s: expected a value in (0, 86400] s, got NaN"),
            ("at_s = 2.0", "at_s = -1.0", "cross[0].at_s: expected a value in [0, 86400] s, got -1"),
        ];
        assert_all_refused(&cases);
    }

    const BOX_NAN: &str = "[[static_box]]\nname = \"b\"\nmin_m = [nan, 0.0, 0.0]\nmax_m = [1.0, 1.0, 1.0]\n[places]";
    const BOX_INSIDE_OUT: &str =
        "[[static_box]]\nname = \"b\"\nmin_m = [0.0, 0.0, 0.0]\nmax_m = [1.0, -1.0, 1.0]\n[places]";

    #[test]
    fn a_world_too_large_for_memory_is_refused_before_it_is_made() {
        // Each within its own range (2^24 rays, 2^26 cells), but every ray walks some 1200
        // cells to the grid's edge: hundreds of GB. Only parsed, never allocated.
        let big = SCENARIO
            .replace("rays = [10, 8]", "rays = [4096, 4096]")
            .replace("size = [10, 10, 10]", "size = [400, 400, 400]");
        let m = parse(&big).unwrap_err().to_string();
        assert!(m.starts_with("dir/scenario.toml: camera: the cameras' rays, their walks and maps over [grid]: expected a value in [0, 8589934592] bytes, got "), "{m}");
    }

    #[test]
    fn every_bundled_scenario_loads() {
        let sessions = Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/sessions");
        let mut loaded = 0;
        for entry in std::fs::read_dir(&sessions).unwrap() {
            let file = entry.unwrap().path().join("scenario.toml");
            if file.exists() {
                let s = Scenario::load(&file).unwrap_or_else(|e| panic!("{}", crate::error_chain(&e)));
                assert!(world_worst_bytes(&s.grid, &s.cameras) < WORLD_BYTES.max / 100.0, "{}", file.display());
                loaded += 1;
            }
        }
        assert!(loaded >= 4, "{loaded} scenarios in {}", sessions.display());
    }
}
