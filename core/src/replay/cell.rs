//! `cell.toml`: the cell a session happens in (`docs/cell.md`): the robot and its base in the cell,
//! named poses, what the robot does for each task, and the settings of every layer.
//!
//! Paths inside the file (a URDF, the scene, a SRDF) are relative to the file. Settings can be
//! overridden by key path before the file is typed (`safety.a_max_mps2=5`): the what-if a user
//! asks for, checked like the file itself.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use super::ReplayError;
use crate::limits::{ANGLE_RAD, LATENCY_S, LENGTH_M, Limit, MAP_AGE_S, POSITION_M, SAFETY_DISTANCE_M, TIME_S};
use crate::plan::{
    Alg2Config, AllowedPairs, Budget, CollisionChecker, Planner, PlannerConfig, RrtConfig, SAMPLED_M, Scene, Timing,
};
use crate::robot::{self, RobotModel, UrdfOptions};
use crate::safety::{ForbiddenZone, HumanSide, SafetyConfig, SafetyError, SsmParams};
use crate::schedule::{Actor, Job};

/// A pose in the cell frame: position (m) and roll, pitch, yaw (rad, applied about the fixed
/// x, y, z axes in that order).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseToml {
    pub xyz: [f64; 3],
    #[serde(default)]
    pub rpy: [f64; 3],
}

impl PoseToml {
    pub fn isometry(&self) -> Isometry3<f64> {
        let [x, y, z] = self.xyz;
        let [r, p, yaw] = self.rpy;
        Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(r, p, yaw))
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSection {
    /// `ur3e`, `ur5e`, `ur10e`, `ur16e`, or a URDF path relative to the cell file.
    pub model: String,
    /// The base's pose in the cell frame (the frame of the maps). Default: the origin.
    #[serde(default)]
    pub base: Option<PoseToml>,
    /// Where the robot stands at the start, rad.
    pub home: Vec<f64>,
    /// Static obstacles (MoveIt planning-scene YAML, base frame), relative to the cell file.
    #[serde(default)]
    pub scene: Option<String>,
    /// Link pairs that cannot collide (SRDF); without it self-collision is not checked.
    #[serde(default)]
    pub srdf: Option<String>,
    /// Folders holding the ROS packages a URDF's `package://` meshes name, relative to the
    /// cell file.
    #[serde(default)]
    pub package_path: Vec<String>,
}

/// What the robot does for one task of the job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotTask {
    pub id: String,
    /// Named poses, reached in order, each planned with Alg. 2.
    pub path: Vec<String>,
    /// Time at each pose (grasp, release), s; empty for none.
    #[serde(default)]
    pub dwell_s: Vec<f64>,
}

/// `[safety]`: the SSM parameters of `hrc ssm --json`, the planner's clearance and the watchdog.
/// Its keys are refused when unknown by [`SafetySection::check_keys`] (serde cannot refuse
/// them in a struct it flattens another into).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SafetySection {
    /// Eq. 5 and 12-15's parameters, as keys of `[safety]` itself (`v_human_mps`, ...).
    #[serde(flatten)]
    pub ssm: SsmParams,
    /// `d_adm` of Eq. 1: the clearance the planner keeps from human and occluded cells, m.
    pub d_adm_m: f64,
    /// The watchdog: a map older than this stops the robot, s.
    pub max_map_age_s: f64,
    /// Occluded cells count as human (the paper's conservative choice).
    pub include_occluded: bool,
    pub zones: Vec<ForbiddenZone>,
}

impl Default for SafetySection {
    fn default() -> Self {
        Self { ssm: SsmParams::default(), d_adm_m: 0.1, max_map_age_s: 0.2, include_occluded: true, zones: Vec::new() }
    }
}

impl SafetySection {
    /// Refuses the first key of the `[safety]` table of `file` that is not one of this
    /// section's, naming the keys it has: a misspelt SSM parameter would otherwise be ignored
    /// and its default used.
    pub fn check_keys(table: &toml::Table, file: &Path) -> Result<(), ReplayError> {
        let known = toml::Table::try_from(SafetySection::default()).unwrap_or_default();
        match table.keys().find(|k| !known.contains_key(*k)) {
            Some(k) => {
                let names: Vec<&str> = known.keys().map(String::as_str).collect();
                Err(input(
                    file,
                    format!("safety.{k}"),
                    format!("unknown key (the keys of [safety] are {})", names.join(", ")),
                ))
            }
            None => Ok(()),
        }
    }

    /// The safety layer's settings for a replay: the robot side of every distance is the
    /// simulated robot's model, so the shadow of the recorded robot in a logged map is not
    /// taken for the human.
    pub fn config(&self) -> SafetyConfig {
        SafetyConfig {
            ssm: self.ssm,
            human_side: self.human_side(),
            zones: self.zones.clone(),
            max_map_age_ns: (self.max_map_age_s * 1e9).round() as i64,
        }
    }

    pub fn human_side(&self) -> HumanSide {
        HumanSide { include_occluded: self.include_occluded, include_robot_shadow: false }
    }
}

/// `[plan]`: Alg. 2 and RRT-Connect.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanSection {
    /// `h_P`: steps checked ahead at each map.
    pub horizon_steps: usize,
    /// Nominal time of one step, s.
    pub step_s: f64,
    /// `T`: wait after a failed replan before a full plan on the dynamic map, s.
    pub retry_s: f64,
    pub seed: u64,
    /// Samples a plan or a replan may draw: a budget that does not depend on the machine.
    pub budget: usize,
    /// Longest edge RRT-Connect grows by, rad.
    pub range: f64,
    /// Random shortcut attempts after each plan.
    pub shortcut_attempts: usize,
    /// Sphere travel, m, between the configurations that the sampled checks probe while the
    /// trees grow and while shortcutting ([`RrtConfig::sampled_m`]); the path kept is
    /// certified edge by edge either way. 0 certifies every edge as it is tried.
    pub sampled_m: f64,
    /// How Alg. 2 times its plans, replans and retries: `"rest-to-rest"` (a stop at every
    /// waypoint) or `"blended"` (through the waypoints, as a real controller moves).
    pub timing: Timing,
}

impl Default for PlanSection {
    /// Alg. 2's and the planner's own defaults, with a sample budget instead of Alg. 2's live
    /// time budget, so that a replay plans the same on any machine.
    fn default() -> Self {
        let alg2 = Alg2Config::default();
        Self {
            horizon_steps: alg2.horizon_steps,
            step_s: alg2.step_s,
            retry_s: alg2.retry_after_s,
            seed: 0,
            budget: 2000,
            range: RrtConfig::default().range_rad,
            shortcut_attempts: PlannerConfig::default().shortcut_attempts,
            sampled_m: SAMPLED_M,
            timing: alg2.timing,
        }
    }
}

/// `plan.horizon_steps`: each step is one edge or curve check at every map, so ten thousand
/// (500 times the default) keeps a map's check far shorter than a session.
const HORIZON_STEPS: Limit = Limit::closed(1.0, 10_000.0, "steps");

/// `plan.step_s`: the horizon check and a brake's certification take one check per step, so
/// a step far below the 2 ms control tick only multiplies the work (from half a tick); up to
/// a second, twenty times the default, beyond which a step holds most of a motion.
const STEP_S: Limit = Limit::closed(1e-3, 1.0, "s");

/// `plan.budget`: RRT-Connect's trees hold up to one configuration per sample, so a million
/// (500 times the bundled sessions') keeps a plan's memory and time bounded.
const BUDGET_SAMPLES: Limit = Limit::closed(1.0, 1e6, "samples");

/// `plan.range`: the longest edge a tree grows by; an angle of a few turns. At least 10 mrad: a
/// connect walks to its target in steps of this length, so 1e-300 rad never arrived (a hang
/// the fuzz suite found).
const RANGE_RAD: Limit = Limit::closed(0.01, ANGLE_RAD.max, "rad");

/// `plan.shortcut_attempts`: one edge check each after every plan, so ten thousand (500
/// times the default) at most.
const SHORTCUT_ATTEMPTS: Limit = Limit::closed(0.0, 10_000.0, "");

/// `plan.sampled_m`: a sphere travel, m; 0 certifies every edge as it is tried.
const SAMPLED_TRAVEL_M: Limit = Limit::closed(0.0, LENGTH_M.max, "m");

/// `[latency]`: computation times, modelled (never measured), s.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LatencySection {
    /// From a map's stamp to the safety layer having it.
    pub map_s: f64,
    /// From a map reaching the safety layer to Alg. 2 having checked (and replanned on) it.
    pub replan_s: f64,
    /// From a task end, failure or job change to the new assignments.
    pub reschedule_s: f64,
}

/// A cell file as typed, before its model, scene and checks: what `cell.toml` holds, or what
/// a program builds as a value ([`Cell::from_toml`] checks either the same way).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellToml {
    pub name: String,
    pub robot: RobotSection,
    #[serde(default)]
    pub poses: BTreeMap<String, Vec<f64>>,
    #[serde(default)]
    pub robot_task: Vec<RobotTask>,
    #[serde(default)]
    pub safety: SafetySection,
    #[serde(default)]
    pub plan: PlanSection,
    #[serde(default)]
    pub latency: LatencySection,
}

impl CellToml {
    /// Every number of the file against its documented range ([`crate::limits`], or the
    /// plan's own above), checked once where the file is typed; the error names the key.
    fn check_numbers(&self, f: &Path) -> Result<(), ReplayError> {
        let (s, p, l) = (&self.safety, &self.plan, &self.latency);
        // The SSM parameters' ranges are the safety layer's own.
        s.ssm.validate().map_err(|e| safety_error(f, e))?;
        let scalars = [
            ("safety.d_adm_m", s.d_adm_m, SAFETY_DISTANCE_M),
            ("safety.max_map_age_s", s.max_map_age_s, MAP_AGE_S),
            ("plan.horizon_steps", p.horizon_steps as f64, HORIZON_STEPS),
            ("plan.step_s", p.step_s, STEP_S),
            ("plan.retry_s", p.retry_s, TIME_S),
            ("plan.budget", p.budget as f64, BUDGET_SAMPLES),
            ("plan.range", p.range, RANGE_RAD),
            ("plan.shortcut_attempts", p.shortcut_attempts as f64, SHORTCUT_ATTEMPTS),
            ("plan.sampled_m", p.sampled_m, SAMPLED_TRAVEL_M),
            ("latency.map_s", l.map_s, LATENCY_S),
            ("latency.replan_s", l.replan_s, LATENCY_S),
            ("latency.reschedule_s", l.reschedule_s, LATENCY_S),
        ];
        for (key, value, limit) in scalars {
            in_range(f, key, &[value], limit)?;
        }
        let mut lists: Vec<(String, &[f64], Limit)> = Vec::new();
        if let Some(base) = &self.robot.base {
            lists.push(("robot.base.xyz".into(), &base.xyz, POSITION_M));
            lists.push(("robot.base.rpy".into(), &base.rpy, ANGLE_RAD));
        }
        lists.push(("robot.home".into(), &self.robot.home, ANGLE_RAD));
        lists.extend(self.poses.iter().map(|(name, q)| (format!("poses.{name}"), q.as_slice(), ANGLE_RAD)));
        for (k, z) in s.zones.iter().enumerate() {
            let zone = format!("safety.zones[{k}] (zone {:?})", z.name);
            lists.push((format!("{zone} min_m"), &z.min_m, POSITION_M));
            lists.push((format!("{zone} max_m"), &z.max_m, POSITION_M));
        }
        for (k, t) in self.robot_task.iter().enumerate() {
            lists.push((format!("robot_task[{k}] (task {:?}) dwell_s", t.id), &t.dwell_s, TIME_S));
        }
        lists.into_iter().try_for_each(|(key, values, limit)| in_range(f, &key, values, limit))
    }
}

/// `values` (one or a list) in `limit`, or the input error naming `key` and the first outside.
fn in_range(f: &Path, key: &str, values: &[f64], limit: Limit) -> Result<(), ReplayError> {
    limit.check_all(values).map_err(|e| input(f, key, e.to_string()))
}

/// A safety setting the safety layer refuses, under its key in the `[safety]` section.
fn safety_error(f: &Path, e: SafetyError) -> ReplayError {
    match e {
        SafetyError::OutOfRange { field, range } => input(f, format!("safety.{field}"), range.to_string()),
        other => input(f, "safety", other.to_string()),
    }
}

/// A loaded, checked cell.
#[derive(Debug, Clone)]
pub struct Cell {
    pub file: PathBuf,
    /// The files and folders the cell file names: URDF, scene, SRDF, package folders.
    pub sources: Vec<PathBuf>,
    pub name: String,
    pub model: RobotModel,
    pub model_name: String,
    pub base_in_cell: Isometry3<f64>,
    pub home: Vec<f64>,
    pub scene: Scene,
    pub allowed: Option<AllowedPairs>,
    pub poses: BTreeMap<String, Vec<f64>>,
    pub robot_tasks: Vec<RobotTask>,
    pub safety: SafetySection,
    pub plan: PlanSection,
    pub latency: LatencySection,
}

/// A `--set` override: a key path into the file and a TOML value (`safety.a_max_mps2=5`).
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    pub key: String,
    pub value: toml::Value,
}

/// A `--set` argument that is not `KEY=VALUE`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum OverrideError {
    #[error("{0:?}: expected KEY=VALUE, e.g. safety.a_max_mps2=5")]
    NoValue(String),
    #[error("{0:?}: expected a key path such as plan.horizon_steps")]
    BadKey(String),
}

impl Override {
    /// Parses `KEY=VALUE`; a value that is not TOML (`ur5e`) is taken as a string.
    pub fn parse(text: &str) -> Result<Override, OverrideError> {
        let (key, value) = text.split_once('=').ok_or_else(|| OverrideError::NoValue(text.to_owned()))?;
        let key = key.trim();
        if key.is_empty() || key.split('.').any(str::is_empty) {
            return Err(OverrideError::BadKey(text.to_owned()));
        }
        let value = value.trim();
        let parsed = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_owned()));
        Ok(Override { key: key.to_owned(), value: parsed })
    }
}

fn input(file: &Path, key: impl Into<String>, message: impl Into<String>) -> ReplayError {
    ReplayError::Input { file: file.display().to_string(), key: key.into(), message: message.into() }
}

fn syntax(file: &Path, key: &'static str, e: toml::de::Error) -> ReplayError {
    ReplayError::Syntax { file: file.display().to_string(), key, source: crate::TomlError::from(e) }
}

impl Cell {
    /// Reads `path`, applies `overrides`, and checks the result (robot, poses, scene).
    pub fn load(path: &Path, overrides: &[Override]) -> Result<Cell, ReplayError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ReplayError::Read { file: path.display().to_string(), source })?;
        Cell::parse(&text, path, overrides)
    }

    /// Parses cell TOML; `path` names it in errors and anchors its relative paths.
    pub fn parse(text: &str, path: &Path, overrides: &[Override]) -> Result<Cell, ReplayError> {
        let mut table: toml::Table = toml::from_str(text).map_err(|e| syntax(path, "(syntax)", e))?;
        for o in overrides {
            set_path(&mut table, &o.key, o.value.clone()).map_err(|m| input(path, &o.key, m))?;
        }
        if let Some(toml::Value::Table(safety)) = table.get("safety") {
            SafetySection::check_keys(safety, path)?;
        }
        let file: CellToml = toml::Value::Table(table).try_into().map_err(|e| syntax(path, "(schema)", e))?;
        Cell::from_toml(file, path)
    }

    /// Checks `file` (every number in its range, then the robot, the poses and the scene) and
    /// loads what it names; `path` names it in errors and anchors its relative paths.
    pub fn from_toml(file: CellToml, path: &Path) -> Result<Cell, ReplayError> {
        file.check_numbers(path)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let model_name = file.robot.model.clone();
        // A URDF path is relative to the cell file.
        let options = UrdfOptions {
            package_path: file.robot.package_path.iter().map(|p| dir.join(p)).collect(),
            ..UrdfOptions::default()
        };
        let model = robot::load(&model_name, Some(dir), &options)
            .map_err(|source| ReplayError::Model { file: path.display().to_string(), source })?;
        let plan = |key: &'static str| {
            move |source| ReplayError::Plan { context: format!("{}: {key}", path.display()), source }
        };
        let scene = match &file.robot.scene {
            Some(s) => Scene::load(&dir.join(s)).map_err(plan("robot.scene"))?,
            None => Scene::default(),
        };
        let allowed = match &file.robot.srdf {
            Some(s) => Some(AllowedPairs::load(&dir.join(s)).map_err(plan("robot.srdf"))?),
            None => None,
        };
        let base_in_cell = file.robot.base.map_or_else(Isometry3::identity, |b| b.isometry());
        let r = &file.robot;
        let mut sources: Vec<PathBuf> =
            robot::UrModel::from_name(&r.model).is_none().then(|| dir.join(&r.model)).into_iter().collect();
        sources.extend(r.scene.iter().chain(&r.srdf).map(|s| dir.join(s)));
        sources.extend(options.package_path.iter().cloned());
        let cell = Cell {
            file: path.to_path_buf(),
            sources,
            name: file.name,
            model,
            model_name,
            base_in_cell,
            home: file.robot.home,
            scene,
            allowed,
            poses: file.poses,
            robot_tasks: file.robot_task,
            safety: file.safety,
            plan: file.plan,
            latency: file.latency,
        };
        cell.check()?;
        Ok(cell)
    }

    /// Everything that can be checked without the job, once every number is in its range
    /// ([`CellToml::check_numbers`]): the zones' corners, the poses against the model.
    fn check(&self) -> Result<(), ReplayError> {
        let f = &self.file;
        self.safety.config().validate().map_err(|e| safety_error(f, e))?;
        let mut planner = self.planner();
        let mut check = |key: String, q: &[f64], what: &'static str| {
            planner
                .check_endpoint(what, q, false)
                .map_err(|source| ReplayError::Plan { context: format!("{}: {key}", f.display()), source })
        };
        check("robot.home".into(), &self.home, "home")?;
        for (name, q) in &self.poses {
            check(format!("poses.{name}"), q, "pose")?;
        }
        for (k, t) in self.robot_tasks.iter().enumerate() {
            let key = format!("robot_task[{k}] (task {:?})", t.id);
            if let Some(first) = self.robot_tasks[..k].iter().position(|other| other.id == t.id) {
                return Err(input(f, key, format!("id: robot_task[{first}] already has this id")));
            }
            if t.path.is_empty() {
                return Err(input(f, key, "path: expected at least one pose"));
            }
            for pose in &t.path {
                if !self.poses.contains_key(pose) {
                    let known = self.poses.keys().cloned().collect::<Vec<_>>().join(", ");
                    return Err(input(f, key, format!("path: unknown pose {pose:?} (the [poses] are: {known})")));
                }
            }
            if !(t.dwell_s.is_empty() || t.dwell_s.len() == t.path.len()) {
                return Err(input(
                    f,
                    key,
                    format!("dwell_s: expected one time per pose ({}) or none, got {}", t.path.len(), t.dwell_s.len()),
                ));
            }
        }
        Ok(())
    }

    /// Checks the cell against the job: every task the robot can do has a `robot_task`, and
    /// every `robot_task` names a task of the job.
    pub fn check_job(&self, job: &Job, job_file: &Path) -> Result<(), ReplayError> {
        for t in &self.robot_tasks {
            if job.index_of(&t.id).is_none() {
                return Err(input(
                    &self.file,
                    format!("robot_task (task {:?})", t.id),
                    format!("no task {:?} in the job {}", t.id, job_file.display()),
                ));
            }
        }
        for t in job.tasks.iter().filter(|t| t.capability(Actor::Robot).is_some()) {
            if self.robot_task(&t.id).is_none() {
                return Err(input(
                    &self.file,
                    "robot_task",
                    format!(
                        "the job {} lets the robot do task {:?}: expected a [[robot_task]] with id = {:?}",
                        job_file.display(),
                        t.id,
                        t.id
                    ),
                ));
            }
        }
        Ok(())
    }

    pub fn robot_task(&self, id: &str) -> Option<&RobotTask> {
        self.robot_tasks.iter().find(|t| t.id == id)
    }

    /// The planner of this cell: its scene and SRDF, with the sample budget (no time limit).
    pub fn planner(&self) -> Planner {
        let checker = CollisionChecker::new(self.model.clone(), self.scene.clone(), self.allowed.as_ref());
        let mut rrt = RrtConfig {
            range_rad: self.plan.range,
            seed: self.plan.seed,
            sampled_m: RrtConfig::sampled_m_or_certified(self.plan.sampled_m),
            ..RrtConfig::default()
        };
        Budget::Samples(self.plan.budget).apply(&mut rrt);
        Planner::new(checker, PlannerConfig { rrt, shortcut_attempts: self.plan.shortcut_attempts })
    }
}

/// Sets `key` (dotted) in `table` to `value`, creating tables on the way; the key's last part
/// must be a setting, not a whole section.
fn set_path(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().unwrap_or(key);
    let mut at = table;
    for p in parts {
        let entry = at.entry(p.to_owned()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        at = entry.as_table_mut().ok_or_else(|| format!("{p} is a value, not a table, so {key} cannot be set"))?;
    }
    if at.get(last).is_some_and(toml::Value::is_table) {
        return Err(format!("{key} is a table; set one of its keys (e.g. {key}.<name>=...)"));
    }
    at.insert(last.to_owned(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::limits::Number;

    const CELL: &str = r#"
        name = "t"
        [robot]
        model = "ur10e"
        base = { xyz = [0.0, 0.0, 1.0], rpy = [0.0, 0.0, 0.0] }
        home = [0.0, -1.571, 1.571, -1.571, -1.571, 0.0]
        [poses]
        a = [0.5, -1.2, 1.2, -1.5, -1.571, 0.0]
        b = [-0.5, -1.2, 1.2, -1.5, -1.571, 0.0]
        [[robot_task]]
        id = "r1"
        path = ["a", "b"]
        dwell_s = [1.0, 0.5]
    "#;

    fn parse(text: &str, overrides: &[&str]) -> Result<Cell, ReplayError> {
        let o: Vec<Override> = overrides.iter().map(|s| Override::parse(s).unwrap()).collect();
        Cell::parse(text, Path::new("cell.toml"), &o)
    }

    #[test]
    fn parses_and_overrides() {
        let c = parse(CELL, &[]).unwrap();
        assert_eq!(c.safety.ssm.a_max_mps2, 7.5);
        assert_eq!(c.robot_task("r1").unwrap().dwell_s, [1.0, 0.5]);
        let c = parse(CELL, &["safety.a_max_mps2=5", "plan.horizon_steps=10", "name=other"]).unwrap();
        assert_eq!((c.safety.ssm.a_max_mps2, c.plan.horizon_steps, c.name.as_str()), (5.0, 10, "other"));
        // The timing: rest-to-rest unless the file or a `--set` says otherwise (a bare word
        // on the command line is taken as a string).
        assert_eq!(parse(CELL, &[]).unwrap().plan.timing, Timing::RestToRest);
        assert_eq!(parse(CELL, &["plan.timing=blended"]).unwrap().plan.timing, Timing::Blended);
        let in_file = format!("{CELL}\n[plan]\ntiming = \"blended\"\n");
        assert_eq!(parse(&in_file, &["plan.timing=rest-to-rest"]).unwrap().plan.timing, Timing::RestToRest);
        assert_eq!(parse(&in_file, &[]).unwrap().plan.timing, Timing::Blended);
        // Sampled checks unless the cell asks for certified ones (0) everywhere.
        assert_eq!(parse(CELL, &[]).unwrap().planner().config.rrt.sampled_m, Some(SAMPLED_M));
        assert_eq!(parse(CELL, &["plan.sampled_m=0"]).unwrap().planner().config.rrt.sampled_m, None);
        assert_eq!(parse(CELL, &["plan.sampled_m=0.2"]).unwrap().planner().config.rrt.sampled_m, Some(0.2));
    }

    #[test]
    fn bad_cells_name_file_key_and_expectation() {
        for (text, overrides, needle) in [
            (CELL.replace("\"a\", \"b\"", "\"a\", \"zz\""), vec![], "unknown pose \"zz\""),
            (CELL.replace("dwell_s = [1.0, 0.5]", "dwell_s = [1.0]"), vec![], "dwell_s: expected one time per pose"),
            (CELL.replace("a = [0.5,", "a = [9.5,"), vec![], "poses.a"),
            (CELL.to_owned(), vec!["safety.a_max_mps2=-1"], "safety"),
            (CELL.to_owned(), vec!["plan.bogus=1"], "bogus"),
            (
                CELL.to_owned(),
                vec!["safety.v_human=1e308"],
                "safety.v_human: unknown key (the keys of [safety] are a_max_mps2, c_m, d_adm_m, include_occluded, max_map_age_s, t_reaction_s, v_human_mps, z_d_m, z_r_m, zones)",
            ),
            (format!("{CELL}\n[safety]\nc = 0.5\n"), vec![], "safety.c: unknown key"),
            (CELL.to_owned(), vec!["plan.timing=smooth"], "unknown variant `smooth`"),
            (CELL.to_owned(), vec!["plan.sampled_m=-0.1"], "plan.sampled_m: expected a value in [0, 1000] m, got -0.1"),
            (CELL.to_owned(), vec!["safety=1"], "safety"),
            (CELL.replace("ur10e", "ur99"), vec![], "robot.model"),
            (
                format!("{CELL}\n[[robot_task]]\nid = \"r1\"\npath = [\"b\"]\n"),
                vec![],
                "robot_task[1] (task \"r1\"): id: robot_task[0] already has this id",
            ),
            (
                CELL.to_owned(),
                vec!["safety.zones=[{name = \"press\", min_m = [0, 0, 0], max_m = [1, 1, 1], margin_m = 0.2}]"],
                "unknown field `margin_m`",
            ),
        ] {
            let e = crate::error_chain(&parse(&text, &overrides).unwrap_err());
            assert!(e.starts_with("cell.toml: ") && e.contains(needle), "{e:?} should name {needle:?}");
        }
    }

    /// The values of the fuzzing pass (issue 36), each refused as input (exit 2) that names
    /// the key, the value and the range: before, each switched the bound or the watchdog off,
    /// aborted, hung or ended a dwell early.
    #[test]
    fn numbers_outside_their_range_name_key_value_and_range() {
        let dwell = CELL.replace("dwell_s = [1.0, 0.5]", "dwell_s = [1.0, 1e12]");
        let zone = |corner: &str| format!("safety.zones=[{{name = \"press\", min_m = {corner}, max_m = [1, 1, 1]}}]");
        let cases: Vec<(&str, String, &str, &str, f64)> = vec![
            (CELL, "safety.v_human_mps=1e308".into(), "safety.v_human_mps", "[0, 10] m/s", 1e308),
            (CELL, "safety.a_max_mps2=0".into(), "safety.a_max_mps2", "(0, 100] m/s^2", 0.0),
            (CELL, "safety.t_reaction_s=inf".into(), "safety.t_reaction_s", "[0, 10] s", f64::INFINITY),
            (CELL, "safety.c_m=-1".into(), "safety.c_m", "[0, 10] m", -1.0),
            (CELL, "safety.z_d_m=nan".into(), "safety.z_d_m", "[0, 10] m", f64::NAN),
            (CELL, "safety.z_r_m=11".into(), "safety.z_r_m", "[0, 10] m", 11.0),
            (CELL, "safety.d_adm_m=nan".into(), "safety.d_adm_m", "[0, 10] m", f64::NAN),
            (CELL, "robot.base.xyz=[nan,0,0]".into(), "robot.base.xyz", "[-1000, 1000] m", f64::NAN),
            (CELL, "robot.base.xyz=[0,inf,0]".into(), "robot.base.xyz", "[-1000, 1000] m", f64::INFINITY),
            (CELL, "robot.base.xyz=[0,0,1e308]".into(), "robot.base.xyz", "[-1000, 1000] m", 1e308),
            (CELL, "robot.base.rpy=[inf,0,0]".into(), "robot.base.rpy", "[-100, 100] rad", f64::INFINITY),
            (CELL, "robot.home=[nan,0,0,0,0,0]".into(), "robot.home", "[-100, 100] rad", f64::NAN),
            (CELL, "poses.a=[0,1e308,0,0,0,0]".into(), "poses.a", "[-100, 100] rad", 1e308),
            (CELL, "safety.max_map_age_s=inf".into(), "safety.max_map_age_s", "(0, 10] s", f64::INFINITY),
            (CELL, "safety.max_map_age_s=1e300".into(), "safety.max_map_age_s", "(0, 10] s", 1e300),
            (CELL, "safety.max_map_age_s=nan".into(), "safety.max_map_age_s", "(0, 10] s", f64::NAN),
            (CELL, "safety.max_map_age_s=-inf".into(), "safety.max_map_age_s", "(0, 10] s", f64::NEG_INFINITY),
            (CELL, zone("[nan, 0, 0]"), "safety.zones[0] (zone \"press\") min_m", "[-1000, 1000] m", f64::NAN),
            (CELL, "plan.step_s=1e308".into(), "plan.step_s", "[0.001, 1] s", 1e308),
            (CELL, "plan.step_s=0".into(), "plan.step_s", "[0.001, 1] s", 0.0),
            (CELL, "plan.horizon_steps=0".into(), "plan.horizon_steps", "[1, 10000] steps", 0.0),
            (CELL, "plan.horizon_steps=10001".into(), "plan.horizon_steps", "[1, 10000] steps", 10001.0),
            (CELL, "plan.retry_s=-1".into(), "plan.retry_s", "[0, 86400] s", -1.0),
            (CELL, "plan.budget=0".into(), "plan.budget", "[1, 1000000] samples", 0.0),
            (CELL, "plan.budget=10000000".into(), "plan.budget", "[1, 1000000] samples", 1e7),
            (CELL, "plan.range=0".into(), "plan.range", "[0.01, 100] rad", 0.0),
            (CELL, "plan.range=1e-300".into(), "plan.range", "[0.01, 100] rad", 1e-300),
            (CELL, "plan.shortcut_attempts=10001".into(), "plan.shortcut_attempts", "[0, 10000]", 10001.0),
            (CELL, "latency.map_s=1e9".into(), "latency.map_s", "[0, 60] s", 1e9),
            (CELL, "latency.replan_s=nan".into(), "latency.replan_s", "[0, 60] s", f64::NAN),
            (CELL, "latency.reschedule_s=-1".into(), "latency.reschedule_s", "[0, 60] s", -1.0),
            (&dwell, "name=t".into(), "robot_task[0] (task \"r1\") dwell_s", "[0, 86400] s", 1e12),
        ];
        for (text, set, key, range, value) in cases {
            let e = parse(text, &[set.as_str()]).unwrap_err();
            assert!(matches!(e, ReplayError::Input { .. }), "{set}: {e:?}");
            assert_eq!(
                e.to_string(),
                format!("cell.toml: {key}: expected a value in {range}, got {}", Number(value)),
                "{set}"
            );
        }
    }

    /// The ends of every range are valid settings, and so is each bundled session's cell.
    #[test]
    fn the_ends_of_the_ranges_and_the_bundled_cells_are_accepted() {
        let ends = [
            "safety.v_human_mps=10",
            "safety.a_max_mps2=100",
            "safety.max_map_age_s=10",
            "safety.d_adm_m=0",
            "plan.step_s=1",
            "plan.horizon_steps=10000",
            "plan.budget=1000000",
            "plan.shortcut_attempts=0",
            "latency.map_s=60",
            "robot.base.xyz=[1000, -1000, 0]",
        ];
        let c = parse(CELL, &ends).unwrap();
        assert_eq!(c.safety.config().max_map_age_ns, 10_000_000_000);
        assert!(parse(CELL, &["plan.step_s=0.001"]).is_ok());
        let sessions = Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/sessions");
        let mut cells = 0;
        for entry in std::fs::read_dir(&sessions).unwrap() {
            let file = entry.unwrap().path().join("cell.toml");
            if file.exists() {
                Cell::load(&file, &[]).unwrap_or_else(|e| panic!("{}: {}", file.display(), crate::error_chain(&e)));
                cells += 1;
            }
        }
        assert!(cells >= 5, "{cells} cells under {}", sessions.display());
    }

    /// Files that cannot be read keep their I/O error as the source, under the file and key.
    #[test]
    fn unreadable_files_keep_their_io_error() {
        let not_found = |e: &dyn std::error::Error| {
            let mut s = e.source();
            while let Some(x) = s {
                if let Some(io) = x.downcast_ref::<std::io::Error>() {
                    return io.kind() == std::io::ErrorKind::NotFound;
                }
                s = x.source();
            }
            false
        };
        let e = Cell::load(Path::new("/nonexistent/cell.toml"), &[]).unwrap_err();
        assert!(matches!(e, ReplayError::Read { .. }) && not_found(&e), "{e:?}");
        assert_eq!(e.to_string(), "/nonexistent/cell.toml: (file): cannot read");

        let e = parse(&CELL.replace("model = \"ur10e\"", "model = \"ur10e\"\nscene = \"none.yaml\""), &[]).unwrap_err();
        let ReplayError::Plan { context, source: crate::plan::PlanError::Io { file, .. } } = &e else {
            panic!("{e:?}")
        };
        assert_eq!((context.as_str(), file.as_str()), ("cell.toml: robot.scene", "none.yaml"));
        assert!(not_found(&e));
        assert!(crate::error_chain(&e).starts_with("cell.toml: robot.scene: none.yaml: "), "{e}");

        // A URDF path is relative to the cell file's directory.
        let e = parse(&CELL.replace("ur10e", "ur99.urdf"), &[]).unwrap_err();
        let ReplayError::Model { source: robot::RobotError::UnknownRobot(name), .. } = &e else { panic!("{e:?}") };
        assert_eq!(name, "ur99.urdf");
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/benchmarks/mbm-ur5");
        let text = CELL.replace("ur10e", "ur5_spherized.urdf");
        let c = Cell::parse(&text, &dir.join("cell.toml"), &[]).unwrap();
        assert_eq!((c.model.dof(), c.model_name.as_str()), (6, "ur5_spherized.urdf"));
    }

    #[test]
    fn the_job_must_match_the_cell() {
        let c = parse(CELL, &[]).unwrap();
        let job = |robot_id: &str| {
            Job::parse(
                &format!(
                    "name = \"j\"\n[[task]]\nid = \"{robot_id}\"\nrobot = {{ time_s = 5.0, cost = 0.1 }}\n[[task]]\nid = \"h\"\nhuman = {{ time_s = 5.0, cost = 0.1 }}\n"
                ),
                "job.toml",
            )
            .unwrap()
        };
        assert!(c.check_job(&job("r1"), Path::new("job.toml")).is_ok());
        let e = c.check_job(&job("r2"), Path::new("job.toml")).unwrap_err().to_string();
        assert!(e.contains("no task \"r1\" in the job"), "{e}");
    }
}
