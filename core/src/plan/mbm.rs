//! MotionBenchMaker problems (`problems/<family>_ur5/sceneNNNN.yaml` + `requestNNNN.yaml`, see
//! the benchmark's README): a MoveIt planning scene and a motion-plan request whose start and
//! goal joint values are named, mapped here to the model's joint order.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use nalgebra::Point3;
use parry3d::shape::{Ball, Cuboid};

use super::collision::primitive::Primitive;
use super::{AllowedPairs, CollisionChecker, PlanError, Scene};
use crate::robot::{RobotModel, Sphere};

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

/// The forearm's spheres in VAMP's UR5 code of its published MotionBenchMaker figures (608 of
/// 700 valid, `resources/README.md`; the generated `src/impl/vamp/robots/ur5/fk.hh`, VAMP
/// commit 34a5b3f1, 36 spheres): one of 0.08 m at the link origin and four of 0.06 m every
/// 0.0975 m along the link's z axis, forearm_link frame, metres. The benchmark's
/// `ur5_spherized.urdf`, and VAMP's later `ur5.hh`, cover the same forearm with eight of
/// 0.04 m from 0.10 to 0.38 m: 2 cm thinner.
const VAMP_FOREARM: [([f64; 3], f64); 5] = [
    ([0.0, 0.0, 0.0], 0.08),
    ([0.0, 0.0, 0.0975], 0.06),
    ([0.0, 0.0, 0.195], 0.06),
    ([0.0, 0.0, 0.2925], 0.06),
    ([0.0, 0.0, 0.39], 0.06),
];

/// Radius of the finger-tip spheres in the same code, m (0.015 m in the URDF; same centres).
const VAMP_FINGER_TIP_M: f64 = 0.02;

/// The only links that same code tests for self-collision: every sphere pair it tests has one
/// of these on one side (the pairs the SRDF leaves enabled, restricted so). The forearm against
/// the wrist and the gripper, which hrc tests, is never tested there.
const VAMP_SELF_TESTED: [&str; 3] = ["base_link", "shoulder_link", "upper_arm_link"];

/// Links that code tests against the scene only, never for self-collision.
const VAMP_SCENE_ONLY: [&str; 2] = ["wrist_3_link", "fts_robotside"];

/// Links that code never tests against the scene (those tests are commented out there): the
/// base and the shoulder, which stay put on their pedestal.
const VAMP_NO_SCENE: [&str; 2] = ["base_link", "shoulder_link"];

/// Validity as VAMP decided it for its published MotionBenchMaker UR5 figures
/// (`resources/problem_tar_to_pkl_json.py`: a problem is valid when `validate` passes its start
/// and its goal; `scripts/evaluate_mbm.py` counts those): the scene as VAMP reads it
/// ([`vamp_scene`]), the forearm and finger-tip spheres of its generated code of the time
/// ([`VAMP_FOREARM`], [`VAMP_FINGER_TIP_M`]), its self-collision pairs ([`VAMP_SELF_TESTED`],
/// [`VAMP_SCENE_ONLY`]) and no scene test of the base and shoulder ([`VAMP_NO_SCENE`]). Like
/// `validate`, it tests no joint limits.
#[derive(Debug, Clone)]
pub struct VampRules {
    /// The robot without the base and shoulder spheres: against the scene, and the
    /// self-collision pairs without those links.
    arm: CollisionChecker,
    /// The whole robot in an empty scene: the self-collision pairs with the base or the shoulder.
    base: CollisionChecker,
}

impl VampRules {
    /// The rules for `model`, the benchmark's spherized UR5, and `srdf`, its SRDF. An error
    /// names `urdf` and the link VAMP's code has that the model lacks.
    pub fn new(model: &RobotModel, srdf: &AllowedPairs, urdf: &Path) -> Result<Self, PlanError> {
        let mut vamp = model.clone();
        let link = |name: &str| {
            vamp.links.iter().position(|l| l.name == name).ok_or_else(|| PlanError::Request {
                file: urdf.display().to_string(),
                message: format!("no link {name}, which VAMP's UR5 has"),
            })
        };
        let forearm = link("forearm_link")?;
        let tips = [link("robotiq_85_left_finger_tip_link")?, link("robotiq_85_right_finger_tip_link")?];
        for &name in VAMP_SELF_TESTED.iter().chain(&VAMP_SCENE_ONLY).chain(&VAMP_NO_SCENE) {
            link(name)?;
        }
        vamp.links[forearm].spheres =
            VAMP_FOREARM.iter().map(|&([x, y, z], r)| Sphere { centre_m: Point3::new(x, y, z), radius_m: r }).collect();
        for t in tips {
            vamp.links[t].spheres.iter_mut().for_each(|s| s.radius_m = VAMP_FINGER_TIP_M);
        }
        let tested = |a: &str, b: &str| {
            !srdf.contains(a, b)
                && (VAMP_SELF_TESTED.contains(&a) || VAMP_SELF_TESTED.contains(&b))
                && !VAMP_SCENE_ONLY.contains(&a)
                && !VAMP_SCENE_ONLY.contains(&b)
        };
        let names: Vec<&str> = vamp.links.iter().filter(|l| !l.spheres.is_empty()).map(|l| l.name.as_str()).collect();
        // Each checker tests the link pairs `keep` selects among those VAMP tests; the checker
        // takes the pairs it must not test.
        let untested = |keep: &dyn Fn(&str, &str) -> bool| -> AllowedPairs {
            let mut out = AllowedPairs::default();
            for (i, &a) in names.iter().enumerate() {
                for &b in &names[i + 1..] {
                    if !(tested(a, b) && keep(a, b)) {
                        out.insert(a, b);
                    }
                }
            }
            out
        };
        let with_base = |a: &str, b: &str| VAMP_NO_SCENE.contains(&a) || VAMP_NO_SCENE.contains(&b);
        let base = CollisionChecker::new(vamp.clone(), Scene::default(), Some(&untested(&with_base)));
        let arm_pairs = untested(&|a, b| !with_base(a, b));
        for l in vamp.links.iter_mut().filter(|l| VAMP_NO_SCENE.contains(&l.name.as_str())) {
            l.spheres.clear();
        }
        Ok(Self { arm: CollisionChecker::new(vamp, Scene::default(), Some(&arm_pairs)), base })
    }

    /// Whether `problem` is valid by VAMP's rules: its start and goal free.
    pub fn is_valid(&mut self, problem: &Problem) -> bool {
        self.arm.set_scene(vamp_scene(&problem.scene, &problem.family));
        [&problem.start, &problem.goal].into_iter().all(|q| self.arm.is_free(q, false) && self.base.is_free(q, false))
    }
}

/// The benchmark bundled with the repository, for tests: its directory, its spherized UR5 and
/// its SRDF.
#[cfg(test)]
pub(crate) fn bundled() -> (PathBuf, RobotModel, AllowedPairs) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/benchmarks/mbm-ur5");
    let model = crate::robot::load_urdf(&dir.join("ur5_spherized.urdf"), &Default::default()).unwrap();
    let srdf = AllowedPairs::load(&dir.join("ur5.srdf")).unwrap();
    (dir, model, srdf)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// VAMP's rules count on the bundled set what VAMP published, 608 of 700, and per family
    /// what was measured once (hrc's own rules: 689).
    #[test]
    fn vamp_rules_count_the_608_valid_problems_vamp_published() {
        let (dir, model, srdf) = bundled();
        let mut rules = VampRules::new(&model, &srdf, &dir.join("ur5_spherized.urdf")).unwrap();
        let mut valid = std::collections::BTreeMap::<String, usize>::new();
        for p in load_problems(&dir, &model, None).unwrap() {
            *valid.entry(p.family.clone()).or_default() += usize::from(rules.is_valid(&p));
        }
        let expected = [
            ("bookshelf_small", 78),
            ("bookshelf_tall", 69),
            ("bookshelf_thin", 74),
            ("box", 100),
            ("cage", 94),
            ("table_pick", 99),
            ("table_under_pick", 94),
        ];
        assert_eq!(valid, expected.into_iter().map(|(f, n)| (f.to_owned(), n)).collect());
        assert_eq!(valid.values().sum::<usize>(), 608);
    }

    #[test]
    fn vamp_rules_name_the_urdf_and_the_missing_link() {
        let (dir, mut model, srdf) = bundled();
        let forearm = model.link_index("forearm_link").unwrap();
        model.links[forearm].name = "elbow_link".into();
        let e = VampRules::new(&model, &srdf, &dir.join("ur5_spherized.urdf")).unwrap_err().to_string();
        assert!(e.contains("ur5_spherized.urdf: no link forearm_link"), "{e}");
    }
}
