//! `scenario.toml`: what `hrc record` simulates (`replay.md`, the simulated world).
//!
//! ```toml
//! name = "ima"
//! cell = "cell.toml"            # the session's files, relative to this file
//! job = "job.toml"
//! events = "events.toml"        # optional: injected failures, durations, job changes
//! scheduler = "levels"          # or "baseline"
//! seed = 7                      # the cameras' noise and dropout
//! duration_s = 400.0            # the time limit of the recording
//! record_rate_hz = 500.0        # /joint_states and /rs4/safety (default: every 500 Hz tick)
//!
//! [grid]                        # the monitored volume, cell frame
//! origin_m = [-2.5, -2.5, 0.0]
//! size = [50, 50, 22]
//! cell_m = 0.1
//! rate_hz = 10.0                # the cameras fire together (synchronized sensors)
//! sensor_maps = true            # write /rs4/sensor_<k>/voxels besides /rs4/voxels
//!
//! [[camera]]                    # any number
//! name = "north"
//! xyz = [0.0, 2.5, 2.4]
//! look_at = [0.0, 0.0, 0.8]
//! fov_deg = [87.0, 58.0]
//! rays = [96, 64]
//! range_m = 6.0
//! noise_m = 0.005               # optional, default 0
//! dropout = 0.01                # optional, default 0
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
//! speed_mps = 1.2               # at most 2 m/s
//! accel_mps2 = 1.0
//! turn_radps = 3.0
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
//! Times are seconds from the recording's start. A place, task or key that does not exist is an
//! error naming the file and the key.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::Point3;
use serde::Deserialize;

use super::body::BodySize;
use super::camera::CameraModel;
use super::human::{Gait, Intervention, Place};
use super::rays::Bounds;
use crate::replay::ReplayError;
use crate::safety::GridGeometry;
use crate::schedule::{Actor, Job, SchedulerKind};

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

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GridToml {
    origin_m: [f64; 3],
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
    xyz: [f64; 3],
    look_at: [f64; 3],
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
    min_m: [f64; 3],
    max_m: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlaceToml {
    xy: [f64; 2],
    face: Option<[f64; 2]>,
    reach: Option<[f64; 3]>,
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

fn nanos(s: f64) -> i64 {
    (s * 1e9).round() as i64
}

impl Scenario {
    pub fn load(path: &Path) -> Result<Scenario, ReplayError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ReplayError::Read { file: path.display().to_string(), source })?;
        Self::parse(&text, path)
    }

    /// Parses a scenario; the session files it names stay relative to `path`'s directory.
    pub fn parse(text: &str, path: &Path) -> Result<Scenario, ReplayError> {
        let t: ScenarioToml = toml::from_str(text).map_err(|e| input(path, "(schema)", e.to_string().trim()))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let positive = |v: f64, key: &str, what: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(input(path, key, format!("expected {what} > 0, got {v}")))
            }
        };
        positive(t.duration_s, "duration_s", "a time limit in seconds")?;
        if !(t.record_rate_hz > 0.0 && t.record_rate_hz <= 500.0) {
            return Err(input(path, "record_rate_hz", format!("expected 0 < Hz <= 500, got {}", t.record_rate_hz)));
        }
        let scheduler = match t.scheduler.as_str() {
            "levels" => SchedulerKind::Levels,
            "baseline" => SchedulerKind::Baseline,
            other => {
                return Err(input(path, "scheduler", format!("expected \"levels\" or \"baseline\", got {other:?}")));
            }
        };
        // The log carries the cell side as a float32: the recorder's maps use that value, so
        // that a replay of the log sees exactly the cells the recording saw.
        let cell_m = f64::from(positive(t.grid.cell_m, "grid.cell_m", "a cell side in metres")? as f32);
        let grid = GridGeometry { origin_m: Point3::from(t.grid.origin_m), resolution_m: cell_m, size: t.grid.size };
        grid.validate().map_err(|e| input(path, "grid", crate::error_chain(&e)))?;
        positive(t.grid.rate_hz, "grid.rate_hz", "a map rate in Hz")?;
        let mut cameras = Vec::new();
        for (k, c) in t.camera.iter().enumerate() {
            let key = |field: &str| format!("camera[{k}].{field}");
            for (i, f) in c.fov_deg.iter().enumerate() {
                if !(f.is_finite() && *f > 0.0 && *f < 180.0) {
                    return Err(input(
                        path,
                        &key(&format!("fov_deg[{i}]")),
                        format!("expected 0 < degrees < 180, got {f}"),
                    ));
                }
            }
            if c.rays.contains(&0) {
                return Err(input(path, &key("rays"), "expected at least one ray along each axis"));
            }
            positive(c.range_m, &key("range_m"), "a range in metres")?;
            if !(c.noise_m.is_finite() && c.noise_m >= 0.0) {
                return Err(input(
                    path,
                    &key("noise_m"),
                    format!("expected a standard deviation >= 0 m, got {}", c.noise_m),
                ));
            }
            if !(0.0..=1.0).contains(&c.dropout) {
                return Err(input(
                    path,
                    &key("dropout"),
                    format!("expected a probability in [0, 1], got {}", c.dropout),
                ));
            }
            if c.xyz == c.look_at {
                return Err(input(path, &key("look_at"), "the camera looks at its own centre"));
            }
            cameras.push(CameraModel {
                name: c.name.clone(),
                origin_m: Point3::from(c.xyz),
                look_at_m: Point3::from(c.look_at),
                fov_deg: c.fov_deg,
                rays: c.rays,
                range_m: c.range_m,
                noise_m: c.noise_m,
                dropout: c.dropout,
            });
        }
        if cameras.is_empty() {
            return Err(input(path, "camera", "a scenario needs at least one [[camera]]"));
        }
        let mut static_boxes = Vec::new();
        for (k, b) in t.static_box.iter().enumerate() {
            if !(0..3).all(|i| b.min_m[i] < b.max_m[i]) {
                return Err(input(
                    path,
                    &format!("static_box[{k}]"),
                    format!("{}: expected min_m < max_m on every axis", b.name),
                ));
            }
            static_boxes.push(Bounds { min_m: Point3::from(b.min_m), max_m: Point3::from(b.max_m) });
        }
        let places: BTreeMap<&str, Place> = t
            .places
            .iter()
            .map(|(name, p)| (name.as_str(), Place { xy_m: p.xy, face_m: p.face, reach_m: p.reach.map(Point3::from) }))
            .collect();
        let place = |name: &str, key: &str| {
            places.get(name).cloned().ok_or_else(|| {
                let known: Vec<&str> = places.keys().copied().collect();
                input(path, key, format!("unknown place {name:?}; [places] has {}", known.join(", ")))
            })
        };
        let h = &t.human;
        if !(h.speed_mps > 0.0 && h.speed_mps <= 2.0) {
            return Err(input(
                path,
                "human.speed_mps",
                format!("expected 0 < m/s <= 2 (ISO/TS 15066's walking human), got {}", h.speed_mps),
            ));
        }
        positive(h.accel_mps2, "human.accel_mps2", "an acceleration")?;
        positive(h.turn_radps, "human.turn_radps", "a turn rate")?;
        positive(h.height_m, "human.height_m", "a height")?;
        positive(h.width_m, "human.width_m", "a width")?;
        let mut task_places = BTreeMap::new();
        for (task, p) in &h.tasks {
            task_places.insert(task.clone(), place(p, &format!("human.tasks.{task}"))?);
        }
        let mut interventions = Vec::new();
        for (k, i) in t.hinder.iter().enumerate() {
            positive(i.duration_s, &format!("hinder[{k}].duration_s"), "a duration")?;
            interventions.push(Intervention {
                at_ns: nanos(i.at_s),
                route: vec![place(&i.place, &format!("hinder[{k}].place"))?],
                stay_ns: nanos(i.duration_s),
            });
        }
        for (k, c) in t.cross.iter().enumerate() {
            if c.route.is_empty() {
                return Err(input(path, &format!("cross[{k}].route"), "expected the places to walk through"));
            }
            let route = c
                .route
                .iter()
                .enumerate()
                .map(|(j, p)| place(p, &format!("cross[{k}].route[{j}]")))
                .collect::<Result<Vec<_>, _>>()?;
            interventions.push(Intervention { at_ns: nanos(c.at_s), route, stay_ns: 0 });
        }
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
            size: BodySize { height_m: h.height_m, width_m: h.width_m },
            gait: Gait { speed_mps: h.speed_mps, accel_mps2: h.accel_mps2, turn_radps: h.turn_radps },
            rest: place(&h.rest, "human.rest")?,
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
        let msg = |text: String| parse(&text).unwrap_err().to_string();
        let m = msg(SCENARIO.replace("a = \"rest\"", "a = \"nowhere\""));
        assert!(m.starts_with("dir/scenario.toml: human.tasks.a: unknown place \"nowhere\""), "{m}");
        let m = msg(SCENARIO.replace("range_m = 5.0", "range_m = 5.0\nfocus = 1"));
        assert!(m.contains("dir/scenario.toml") && m.contains("unknown field `focus`"), "{m}");
        let m = msg(SCENARIO.replace("range_m = 5.0", "range_m = -1.0"));
        assert!(m.starts_with("dir/scenario.toml: camera[0].range_m: expected"), "{m}");
        let m = msg(SCENARIO.replace("[human]", "[human]\nspeed_mps = 3.0"));
        assert!(m.starts_with("dir/scenario.toml: human.speed_mps:"), "{m}");
    }
}
