//! `cell.toml`: the cell a session happens in (`replay.md`): the robot and its base in the cell,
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
use crate::plan::{
    AllowedPairs, Budget, CollisionChecker, Planner, PlannerConfig, RrtConfig, SAMPLED_M, Scene, Timing,
};
use crate::robot::{self, RobotModel, UrdfOptions};
use crate::safety::{ForbiddenZone, HumanSide, SafetyConfig, SsmParams};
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetySection {
    pub v_human_mps: f64,
    pub a_max_mps2: f64,
    pub t_reaction_s: f64,
    pub c_m: f64,
    pub z_d_m: f64,
    pub z_r_m: f64,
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
        let p = SsmParams::default();
        Self {
            v_human_mps: p.v_human_mps,
            a_max_mps2: p.a_max_mps2,
            t_reaction_s: p.t_reaction_s,
            c_m: p.c_m,
            z_d_m: p.z_d_m,
            z_r_m: p.z_r_m,
            d_adm_m: 0.1,
            max_map_age_s: 0.2,
            include_occluded: true,
            zones: Vec::new(),
        }
    }
}

impl SafetySection {
    pub fn ssm(&self) -> SsmParams {
        SsmParams {
            v_human_mps: self.v_human_mps,
            a_max_mps2: self.a_max_mps2,
            t_reaction_s: self.t_reaction_s,
            c_m: self.c_m,
            z_d_m: self.z_d_m,
            z_r_m: self.z_r_m,
        }
    }

    /// The safety layer's settings for a replay: the robot side of every distance is the
    /// simulated robot's model, so the shadow of the recorded robot in a logged map is not
    /// taken for the human (`replay.md`).
    pub fn config(&self) -> SafetyConfig {
        SafetyConfig {
            ssm: self.ssm(),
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
    fn default() -> Self {
        Self {
            horizon_steps: 20,
            step_s: 0.05,
            retry_s: 1.0,
            seed: 0,
            budget: 2000,
            range: RrtConfig::default().range_rad,
            shortcut_attempts: PlannerConfig::default().shortcut_attempts,
            sampled_m: SAMPLED_M,
            timing: Timing::RestToRest,
        }
    }
}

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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CellToml {
    name: String,
    robot: RobotSection,
    #[serde(default)]
    poses: BTreeMap<String, Vec<f64>>,
    #[serde(default)]
    robot_task: Vec<RobotTask>,
    #[serde(default)]
    safety: SafetySection,
    #[serde(default)]
    plan: PlanSection,
    #[serde(default)]
    latency: LatencySection,
}

/// A loaded, checked cell.
#[derive(Debug, Clone)]
pub struct Cell {
    pub file: PathBuf,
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

impl Cell {
    /// Reads `path`, applies `overrides`, and checks the result (robot, poses, scene).
    pub fn load(path: &Path, overrides: &[Override]) -> Result<Cell, ReplayError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ReplayError::Read { file: path.display().to_string(), source })?;
        Cell::parse(&text, path, overrides)
    }

    /// Parses cell TOML; `path` names it in errors and anchors its relative paths.
    pub fn parse(text: &str, path: &Path, overrides: &[Override]) -> Result<Cell, ReplayError> {
        let mut table: toml::Table = toml::from_str(text).map_err(|e| input(path, "(syntax)", e.to_string()))?;
        for o in overrides {
            set_path(&mut table, &o.key, o.value.clone()).map_err(|m| input(path, &o.key, m))?;
        }
        let file: CellToml = toml::Value::Table(table).try_into().map_err(|e: toml::de::Error| {
            let message = e.to_string();
            input(path, "(schema)", message.trim().to_owned())
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let model_name = file.robot.model.clone();
        // A URDF path is relative to the cell file.
        let model = robot::load(&model_name, Some(dir), &UrdfOptions::default())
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
        let cell = Cell {
            file: path.to_path_buf(),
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

    /// Everything that can be checked without the job.
    fn check(&self) -> Result<(), ReplayError> {
        let f = &self.file;
        self.safety.config().validate().map_err(|e| input(f, "safety", e.to_string()))?;
        let s = &self.safety;
        if !(s.d_adm_m.is_finite() && s.d_adm_m >= 0.0) {
            return Err(input(f, "safety.d_adm_m", format!("expected a clearance >= 0 m, got {}", s.d_adm_m)));
        }
        let p = &self.plan;
        if p.horizon_steps == 0 || !(p.step_s > 0.0 && p.step_s.is_finite()) {
            return Err(input(f, "plan", "expected horizon_steps >= 1 and step_s > 0"));
        }
        if !(p.retry_s >= 0.0 && p.retry_s.is_finite()) || p.budget == 0 || !(p.range > 0.0 && p.range.is_finite()) {
            return Err(input(f, "plan", "expected retry_s >= 0, budget >= 1 sample and range > 0"));
        }
        if !(p.sampled_m >= 0.0 && p.sampled_m.is_finite()) {
            return Err(input(
                f,
                "plan.sampled_m",
                format!("expected a sphere travel >= 0 m (0: certify every edge), got {}", p.sampled_m),
            ));
        }
        let l = &self.latency;
        for (key, v) in
            [("latency.map_s", l.map_s), ("latency.replan_s", l.replan_s), ("latency.reschedule_s", l.reschedule_s)]
        {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(input(f, key, format!("expected a time >= 0 s, got {v}")));
            }
        }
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
            if let Some(d) = t.dwell_s.iter().find(|d| !(d.is_finite() && **d >= 0.0)) {
                return Err(input(f, key, format!("dwell_s: expected times >= 0 s, got {d}")));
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

    const CELL: &str = r#"
        name = "t"
        [robot]
        model = "ur10e"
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
        assert_eq!(c.safety.a_max_mps2, 7.5);
        assert_eq!(c.robot_task("r1").unwrap().dwell_s, [1.0, 0.5]);
        let c = parse(CELL, &["safety.a_max_mps2=5", "plan.horizon_steps=10", "name=other"]).unwrap();
        assert_eq!((c.safety.a_max_mps2, c.plan.horizon_steps, c.name.as_str()), (5.0, 10, "other"));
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
            (CELL.to_owned(), vec!["plan.timing=smooth"], "unknown variant `smooth`"),
            (CELL.to_owned(), vec!["plan.sampled_m=-0.1"], "plan.sampled_m: expected a sphere travel >= 0 m"),
            (CELL.to_owned(), vec!["safety=1"], "safety"),
            (CELL.replace("ur10e", "ur99"), vec![], "robot.model"),
        ] {
            let e = parse(&text, &overrides).unwrap_err().to_string();
            assert!(e.starts_with("cell.toml: ") && e.contains(needle), "{e:?} should name {needle:?}");
        }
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
