//! MotionBenchMaker problems (`problems/<family>_ur5/sceneNNNN.yaml` + `requestNNNN.yaml`, see
//! the benchmark's README): a MoveIt planning scene and a motion-plan request whose start and
//! goal joint values are named, mapped here to the model's joint order.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use parry3d::shape::{Ball, Cuboid};

use super::scene::Primitive;
use super::{PlanError, Scene};
use crate::robot::RobotModel;

/// One problem of the benchmark.
#[derive(Debug, Clone)]
pub struct Problem {
    /// The family, e.g. `bookshelf_small` (the directory name without `_ur5`).
    pub family: String,
    /// The problem's number, `NNNN` of its file names.
    pub number: u32,
    pub scene: Scene,
    pub start: Vec<f64>,
    pub goal: Vec<f64>,
}

#[derive(Deserialize)]
struct Request {
    start_state: StartState,
    goal_constraints: Vec<GoalConstraints>,
}

#[derive(Deserialize)]
struct StartState {
    joint_state: JointState,
}

#[derive(Deserialize)]
struct JointState {
    name: Vec<String>,
    position: Vec<f64>,
}

#[derive(Deserialize)]
struct GoalConstraints {
    joint_constraints: Vec<JointConstraint>,
}

#[derive(Deserialize)]
struct JointConstraint {
    joint_name: String,
    position: f64,
}

/// Every problem under `dir` (the benchmark directory or its `problems/`), sorted by family
/// and number; only `family` if given. An unknown family is an error that lists the known.
pub fn load_problems(dir: &Path, model: &RobotModel, family: Option<&str>) -> Result<Vec<Problem>, PlanError> {
    let root = if dir.join("problems").is_dir() { dir.join("problems") } else { dir.to_path_buf() };
    let io = |p: &Path, source: std::io::Error| PlanError::Io { file: p.display().to_string(), source };
    let mut families: Vec<(String, PathBuf)> = std::fs::read_dir(&root)
        .map_err(|e| io(&root, e))?
        .filter_map(Result::ok)
        .filter(|e| e.path().is_dir())
        .map(|e| (e.file_name().to_string_lossy().trim_end_matches("_ur5").to_owned(), e.path()))
        .collect();
    families.sort();
    if let Some(want) = family {
        if !families.iter().any(|(f, _)| f == want) {
            let known: Vec<&str> = families.iter().map(|(f, _)| f.as_str()).collect();
            return Err(PlanError::Request {
                file: root.display().to_string(),
                message: format!("no family {want:?}; expected one of {}", known.join(", ")),
            });
        }
        families.retain(|(f, _)| f == want);
    }
    let mut out = Vec::new();
    for (name, path) in families {
        let mut numbers: Vec<u32> = std::fs::read_dir(&path)
            .map_err(|e| io(&path, e))?
            .filter_map(Result::ok)
            .filter_map(|e| {
                let n = e.file_name().to_string_lossy().into_owned();
                n.strip_prefix("request")?.strip_suffix(".yaml")?.parse().ok()
            })
            .collect();
        numbers.sort_unstable();
        for number in numbers {
            let scene = Scene::load(&path.join(format!("scene{number:04}.yaml")))?;
            let (start, goal) = load_request(&path.join(format!("request{number:04}.yaml")), model)?;
            out.push(Problem { family: name.clone(), number, scene, start, goal });
        }
    }
    Ok(out)
}

/// Start and goal of a request file, in the model's joint order.
pub fn load_request(path: &Path, model: &RobotModel) -> Result<(Vec<f64>, Vec<f64>), PlanError> {
    let file = path.display().to_string();
    let err = |message: String| PlanError::Request { file: file.clone(), message };
    let text = std::fs::read_to_string(path).map_err(|source| PlanError::Io { file: file.clone(), source })?;
    let r: Request = serde_norway::from_str(&text).map_err(|e| err(format!("not a motion-plan request: {e}")))?;
    let js = &r.start_state.joint_state;
    if js.name.len() != js.position.len() {
        return Err(err(format!(
            "start_state.joint_state: {} names but {} positions",
            js.name.len(),
            js.position.len()
        )));
    }
    let start_by_name: HashMap<&str, f64> =
        js.name.iter().map(String::as_str).zip(js.position.iter().copied()).collect();
    let goal = r.goal_constraints.first().ok_or_else(|| err("goal_constraints is empty".into()))?;
    let goal_by_name: HashMap<&str, f64> =
        goal.joint_constraints.iter().map(|c| (c.joint_name.as_str(), c.position)).collect();
    let pick = |by_name: &HashMap<&str, f64>, field: &str| -> Result<Vec<f64>, PlanError> {
        model
            .joints
            .iter()
            .map(|j| {
                by_name
                    .get(j.name.as_str())
                    .copied()
                    .ok_or_else(|| err(format!("{field}: no value for joint {}", j.name)))
            })
            .collect()
    };
    Ok((
        pick(&start_by_name, "start_state.joint_state")?,
        pick(&goal_by_name, "goal_constraints[0].joint_constraints")?,
    ))
}

/// `scene` as VAMP reads a MotionBenchMaker scene (`vamp.problem_dict_to_vamp`, VAMP commit
/// f6de6a72, the one the benchmark was taken from): every cylinder becomes a capsule of its
/// radius around its axis segment, so each cap gains a half ball, except in the `box` family,
/// where VAMP replaces each cylinder by the box around it (half extents radius, radius, half
/// height) so that the top-down grasp of the cylinder stays possible. Both enclose the
/// cylinder: a configuration free here is free in `scene`, not the reverse. A capsule is the
/// cylinder with a ball at each end of its axis.
pub fn vamp_scene(scene: &Scene, family: &str) -> Scene {
    let mut out = Scene::default();
    for o in scene.obstacles() {
        let Primitive::Cylinder(c) = o.primitive else {
            out.push_parry(o.id.clone(), o.primitive, o.pose);
            continue;
        };
        if family == "box" {
            let half = parry3d::math::Vector::new(c.radius, c.half_height, c.radius);
            out.push_parry(o.id.clone(), Primitive::Box(Cuboid::new(half)), o.pose);
            continue;
        }
        out.push_parry(o.id.clone(), o.primitive, o.pose);
        for (end, sign) in ["+", "-"].into_iter().zip([1.0f32, -1.0]) {
            // parry3d's cylinder axis is its local y.
            let centre = o.pose.transform_point(parry3d::math::Vector::new(0.0, sign * c.half_height, 0.0));
            let pose = parry3d::math::Pose::from_translation(centre);
            out.push_parry(format!("{} cap{end}", o.id), Primitive::Sphere(Ball::new(c.radius)), pose);
        }
    }
    out
}
