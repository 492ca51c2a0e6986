//! `hrc plan`, `hrc bench planner`, `hrc bench replan` and `hrc bench replay` end to end.

use hrc_tests::{json, run, run_in, stderr, workspace_root};

fn mbm(rel: &str) -> String {
    workspace_root().join("datasets/benchmarks/mbm-ur5").join(rel).to_string_lossy().into_owned()
}

const START: &str = "1.57,-1.5707,0,-1.5707,-1.57,3.14";
const GOAL: &str = "-0.5967475061264721,-0.7665678720674942,1.373208815745217,-2.184912337240673,-1.563569777871108,0.1145459363691259";

fn plan(extra: &[&str]) -> std::process::Output {
    let (urdf, srdf, scene) = (mbm("ur5_spherized.urdf"), mbm("ur5.srdf"), mbm("problems/box_ur5/scene0001.yaml"));
    let mut args = vec!["plan", "--robot", &urdf, "--srdf", &srdf, "--scene", &scene];
    args.extend_from_slice(extra);
    run(&args)
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

/// Seed 3 on box_ur5 problem 1 has a known result (measured once: 201 samples, 9 raw waypoints
/// shortcut to 3, 14.147 s timed), with sampled checks and with certified ones; whatever the
/// seed, the path must start and end at the query, stay within the joint limits, be free when
/// re-checked every millimetre, and be timed as the library times it.
#[test]
fn plan_of_a_seeded_query_has_its_known_path_and_keeps_the_invariants() {
    let o = plan(&["--start", START, "--goal", GOAL, "--seed", "3", "--timing", "rest-to-rest", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(
        (v["solved"].clone(), v["seed"].clone(), v["robot"].clone()),
        (true.into(), 3.into(), "ur5_robotiq85".into())
    );
    assert_eq!((v["samples"].as_u64(), v["raw_waypoints"].as_u64()), (Some(201), Some(9)), "{v}");
    let path: Vec<Vec<f64>> = v["waypoints"].as_array().unwrap().iter().map(floats).collect();
    assert_eq!(path.len(), 3, "{v}");
    let via = [
        -0.7528754449002564,
        -1.2901118755432224,
        1.9690329637463924,
        -2.1057953085318903,
        -0.32843249192042073,
        0.6026819897045647,
    ];
    assert!(path[1].iter().zip(via).all(|(a, b)| (a - b).abs() < 1e-9), "{:?}", path[1]);
    assert!((v["duration_s"].as_f64().unwrap() - 14.14670736092296).abs() < 1e-9, "{v}");
    for key in ["planning_us", "simplify_us"] {
        assert!(v[key].as_f64().is_some_and(|x| x > 0.0), "{key}: {v}");
    }

    // The invariants, checked with the library on the same model, scene and SRDF.
    let parse = |s: &str| -> Vec<f64> { s.split(',').map(|x| x.parse().unwrap()).collect() };
    assert_eq!(path[0], parse(START));
    assert_eq!(path[2], parse(GOAL));
    let model = hrc_core::robot::load(&mbm("ur5_spherized.urdf"), None, &Default::default()).unwrap();
    assert!(path.iter().all(|q| model.check_q(q).is_ok()));
    let duration = hrc_core::plan::time_parametrize(&model, &path).unwrap().duration_s();
    assert!((v["duration_s"].as_f64().unwrap() - duration).abs() < 1e-9, "{duration}");
    let scene = hrc_core::plan::Scene::load(std::path::Path::new(&mbm("problems/box_ur5/scene0001.yaml"))).unwrap();
    let srdf = hrc_core::plan::AllowedPairs::load(std::path::Path::new(&mbm("ur5.srdf"))).unwrap();
    let checker = hrc_core::plan::CollisionChecker::new(model, scene, Some(&srdf));
    let mut planner = hrc_core::plan::Planner::new(checker, Default::default());
    assert!(planner.path_is_free(&path, 1e-3, false), "the path is free sampled every millimetre");

    let again = json(&plan(&["--start", START, "--goal", GOAL, "--seed", "3", "--timing", "rest-to-rest", "--json"]));
    assert_eq!(again["waypoints"], v["waypoints"], "same seed, same path");

    // Sampled checks are the default; certifying every edge as it is tried decides every edge
    // of this query alike (measured once), so it finds the same path, more slowly.
    assert_eq!(v["sampled_m"].as_f64(), Some(hrc_core::plan::SAMPLED_M), "{v}");
    let certified = json(&plan(&[
        "--start",
        START,
        "--goal",
        GOAL,
        "--seed",
        "3",
        "--timing",
        "rest-to-rest",
        "--sampled-m",
        "0",
        "--json",
    ]));
    assert_eq!((certified["sampled_m"].as_f64(), &certified["waypoints"]), (Some(0.0), &v["waypoints"]), "{certified}");
    assert_eq!(certified["samples"], v["samples"], "{certified}");
}

/// `--timing` both ways on the seeded query: the same path; blended (the default) is shorter
/// than rest-to-rest and is what `--trajectory-csv` writes: 500 Hz rows from rest at the start
/// to rest at the goal, within the limits `--json` reports, and the same bytes on a second run.
#[test]
fn plan_timing_both_ways_and_the_trajectory_csv() {
    let dir = hrc_tests::temp_dir("plan-timing");
    let csv = |name: &str| dir.join(name).to_string_lossy().into_owned();
    let (a, b) = (csv("blended.csv"), csv("again.csv"));
    let query = ["--start", START, "--goal", GOAL, "--seed", "3", "--json"];
    let rest = json(&plan(&[&query[..], &["--timing", "rest-to-rest"]].concat()));
    let o = plan(&[&query[..], &["--trajectory-csv", &a]].concat());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let blended = json(&o);
    assert_eq!((rest["timing"].as_str(), blended["timing"].as_str()), (Some("rest-to-rest"), Some("blended")));
    assert_eq!(rest["waypoints"], blended["waypoints"]);
    let (t_rest, t_blend) = (rest["duration_s"].as_f64().unwrap(), blended["duration_s"].as_f64().unwrap());
    assert!(t_blend < 0.75 * t_rest, "blended {t_blend} s, rest-to-rest {t_rest} s");
    let velocity = floats(&blended["limits"]["velocity"]);
    let acceleration = floats(&blended["limits"]["acceleration"]);
    assert_eq!((velocity.len(), acceleration.len()), (6, 6), "{blended}");
    assert_eq!(velocity, floats(&rest["limits"]["velocity"]));

    let text = std::fs::read_to_string(&a).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 19);
    assert_eq!((header[0], header[1], header[7], header[13], header[18]), ("t_s", "q_1", "qd_1", "qdd_1", "qdd_6"));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), (t_blend * 500.0).floor() as usize + 2, "500 Hz and the end");
    assert!(rows.windows(2).rev().skip(1).all(|w| (w[1][0] - w[0][0] - 0.002).abs() < 1e-12));
    assert!((rows[rows.len() - 1][0] - t_blend).abs() < 1e-12);
    let path: Vec<Vec<f64>> = blended["waypoints"].as_array().unwrap().iter().map(floats).collect();
    for (row, end) in [(&rows[0], &path[0]), (&rows[rows.len() - 1], &path[path.len() - 1])] {
        assert!(row[1..7].iter().zip(end).all(|(q, e)| (q - e).abs() < 1e-9), "{row:?}");
        assert!(row[7..13].iter().all(|v| v.abs() < 1e-9), "at rest: {row:?}");
    }
    for row in &rows {
        for j in 0..6 {
            assert!(row[7 + j].abs() <= velocity[j] * (1.0 + 1e-9), "{row:?}");
            assert!(row[13 + j].abs() <= acceleration[j] * (1.0 + 1e-9), "{row:?}");
        }
    }
    assert_eq!(plan(&[&query[..], &["--trajectory-csv", &b]].concat()).status.code(), Some(0));
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap(), "byte-identical");
}

#[test]
fn plan_refuses_bad_starts_goals_and_scenes() {
    let o = plan(&["--start", START, "--goal", "0,0,0,0,0,4"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--goal") && stderr(&o).contains("outside"), "{}", stderr(&o));

    // A crate around the UR10e's flange at q = 0, (-1.184, -0.291, 0.061) m.
    let dir = hrc_tests::temp_dir("plan-scene");
    let crate_yaml = dir.join("crate.yaml");
    std::fs::write(&crate_yaml, "world:\n  collision_objects:\n    - id: crate\n      primitives: [{type: box, dimensions: [0.3, 0.3, 0.3]}]\n      primitive_poses: [{position: [-1.184, -0.291, 0.061], orientation: [0, 0, 0, 1]}]\n").unwrap();
    let o = run(&[
        "plan",
        "--robot",
        "ur10e",
        "--scene",
        crate_yaml.to_str().unwrap(),
        "--start",
        "0,0,0,0,0,0",
        "--goal",
        "1,0,0,0,0,0",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("start configuration is in collision") && stderr(&o).contains("scene object \"crate\""),
        "{}",
        stderr(&o)
    );

    let bad = dir.join("bad.yaml");
    std::fs::write(&bad, "world:\n  collision_objects:\n    - id: blob\n      primitives: [{type: mesh_thing, dimensions: [1]}]\n      primitive_poses: [{position: [0, 0, 0], orientation: [0, 0, 0, 1]}]\n").unwrap();
    let o = run(&[
        "plan",
        "--robot",
        "ur10e",
        "--scene",
        bad.to_str().unwrap(),
        "--start",
        "0,0,0,0,0,0",
        "--goal",
        "0,0,0,0,0,1",
    ]);
    assert_eq!(o.status.code(), Some(2), "a scene that cannot be read is the input to fix");
    assert!(
        stderr(&o).contains("bad.yaml") && stderr(&o).contains("\"blob\"") && stderr(&o).contains("mesh_thing"),
        "{}",
        stderr(&o)
    );
}

/// The first three table_pick problems with seed 0 (measured once: all valid, all solved, a
/// median of 4 waypoints; blended at least 25 % shorter than rest-to-rest and within 10 % of
/// the time-optimal duration, every blended trajectory free when re-checked); every run keeps its counts consistent (solved + unsolved = valid <=
/// problems, the family's figures are the totals' with one family) and its percentiles
/// ordered.
#[test]
fn bench_planner_of_a_seeded_family_has_its_known_counts() {
    // Without --mbm, the bundled set from the repository's root.
    let o = run(&["bench", "planner", "--family", "table_pick", "--first", "3", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    let count = |key: &str| v[key].as_u64().unwrap_or_else(|| panic!("{key}: {v}"));
    assert_eq!([count("problems"), count("valid"), count("solved"), count("invalid_paths")], [3, 3, 3, 0], "{v}");
    assert_eq!((v["seed"].clone(), v["waypoints_median"].clone()), (0.into(), 4.0.into()), "{v}");
    // By the rules of VAMP's published count these three are valid too; the first of
    // table_under_pick is not (VAMP's thicker forearm touches the table).
    assert_eq!(count("valid_vamp_rules"), 3, "{v}");
    assert_eq!(v["unsolved"], serde_json::json!([]));
    assert_eq!(count("solved") + v["unsolved"].as_array().unwrap().len() as u64, count("valid"));
    for key in ["planning_us", "simplify_us"] {
        let p = |q: &str| v[key][q].as_f64().unwrap_or_else(|| panic!("{key}.{q}: {v}"));
        assert!(0.0 < p("median") && p("median") <= p("p95") && p("p95") <= p("max"), "{key}: {v}");
    }
    let families = v["families"].as_array().unwrap();
    assert_eq!(families.len(), 1);
    assert_eq!(families[0]["family"], "table_pick");
    for key in [
        "problems",
        "valid",
        "valid_vamp_rules",
        "solved",
        "invalid_paths",
        "unsolved",
        "planning_us",
        "simplify_us",
        "duration_s_total",
    ] {
        assert_eq!(families[0][key], v[key], "{key}: one family's figures are the totals");
    }
    // Both timings of the solved paths, and the time-optimal duration along the blended path.
    let total = |k: &str| v["duration_s_total"][k].as_f64().unwrap_or_else(|| panic!("{k}: {v}"));
    let (rest, blended, optimal) = (total("rest_to_rest"), total("blended"), total("time_optimal"));
    assert!(0.0 < optimal && optimal <= blended && blended <= 0.75 * rest && blended <= 1.1 * optimal, "{v}");
    assert_eq!((count("invalid_trajectories"), count("untimed")), (0, 0), "{v}");
    let o = run(&["bench", "planner", "--family", "table_under_pick", "--first", "1", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!((v["problems"].as_u64(), v["valid_vamp_rules"].as_u64()), (Some(1), Some(0)), "{v}");
    let o = run(&["bench", "planner", "--mbm", &mbm(""), "--family", "kitchen"]);
    assert_eq!(o.status.code(), Some(2), "a family the benchmark does not have is a flag to fix");
    assert!(stderr(&o).contains("no family \"kitchen\"") && stderr(&o).contains("table_pick"), "{}", stderr(&o));
}

/// `--repeat N` plans each problem N times and keeps its fastest times: every figure but the
/// wall times is that of one run, none of the seeded plans differs, and N = 0 is a usage error.
#[test]
fn bench_planner_repeats_change_only_the_times() {
    let first = ["bench", "planner", "--family", "table_pick", "--first", "2", "--json"];
    let without_times = |mut v: serde_json::Value| {
        let strip = |o: &mut serde_json::Value| {
            for key in ["planning_us", "simplify_us", "total_us", "repeat"] {
                o.as_object_mut().map(|o| o.remove(key));
            }
        };
        v["families"].as_array_mut().into_iter().flatten().for_each(strip);
        strip(&mut v);
        v
    };
    let once = json(&run(&first));
    let thrice = json(&run(&[&first[..], &["--repeat", "3"]].concat()));
    assert_eq!((once["repeat"].clone(), thrice["repeat"].clone()), (1.into(), 3.into()));
    assert_eq!(thrice["repeat_mismatches"], 0, "{thrice}");
    assert!(thrice["total_us"]["median"].as_f64().is_some_and(|t| t > 0.0), "{thrice}");
    assert_eq!(without_times(once), without_times(thrice));
    let o = run(&[&first[..], &["--repeat", "0"]].concat());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--repeat"), "{}", stderr(&o));
}

/// `--balance` and `--dynamic-domain` reach the planner and the JSON: off, the first problem
/// of cage is solved by another path than with the defaults; a malformed domain and a negative
/// `--sampled-m` are usage errors.
#[test]
fn bench_planner_switches_the_tree_balance_and_the_dynamic_domain() {
    let first = ["bench", "planner", "--family", "cage", "--first", "1", "--json"];
    let on = json(&run(&first));
    assert_eq!(on["balance"], true);
    assert_eq!(on["dynamic_domain"], serde_json::json!({ "radius_rad": 4.0, "alpha": 0.001, "min_radius_rad": 1.0 }));
    let off = json(&run(&[&first[..], &["--balance", "false", "--dynamic-domain", "off"]].concat()));
    assert_eq!((off["balance"].clone(), off["dynamic_domain"].clone()), (false.into(), serde_json::Value::Null));
    assert_eq!((on["solved"].as_u64(), off["solved"].as_u64()), (Some(1), Some(1)), "{on} {off}");
    assert_ne!(on["duration_s_total"], off["duration_s_total"], "other trees, another path");
    for bad in ["4,0.001", "4,1.5,1", "1,0.001,4", "x,0,1"] {
        let o = run(&[&first[..], &["--dynamic-domain", bad]].concat());
        assert_eq!(o.status.code(), Some(2), "{bad}: {}", stderr(&o));
        assert!(stderr(&o).contains("--dynamic-domain"), "{bad}: {}", stderr(&o));
    }
    // A negative sphere travel is a usage error, as for hrc plan, not a silent 0.
    let o = run(&[&first[..], &["--sampled-m=-0.1"]].concat());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--sampled-m") && stderr(&o).contains(">= 0"), "{}", stderr(&o));
}

#[test]
fn bench_planner_names_a_missing_benchmark_directory_and_the_flag() {
    // The default is taken from the current directory: nothing there outside the repository.
    let dir = hrc_tests::temp_dir("bench-planner-nowhere");
    let o = run_in(Some(&dir), &["bench", "planner", "--first", "1"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("--mbm: no benchmark directory ") && e.contains("/datasets/benchmarks/mbm-ur5 (the default"),
        "{e}"
    );
    let o = run_in(Some(&dir), &["bench", "planner", "--mbm", "elsewhere"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("--mbm: no benchmark directory ") && e.trim_end().ends_with("/elsewhere"), "{e}");
}

#[test]
fn bench_replan_json_reports_the_closed_loop_figures() {
    let o = run(&["bench", "replan", "--sim-s", "10", "--seed", "5", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    // The ticks before 10 s, and the maps that came in them.
    assert_eq!((v["maps"].as_u64(), v["ticks"].as_u64()), (Some(150), Some(5000)), "15 Hz and 500 Hz for 10 s");
    // Seeded, with a sample budget: these counts are the same on any machine.
    let r = &v["replans"];
    let counts: Vec<_> = ["count", "solved", "tmp_fails", "retries", "retries_solved", "fails", "late_brakes"]
        .iter()
        .map(|k| r[k].as_u64().unwrap_or_else(|| panic!("replans.{k}: {v}")))
        .collect();
    assert_eq!(counts, [6, 4, 2, 5, 2, 0, 0], "{r}");
    assert_eq!(v["tmp_fail_why"], serde_json::json!({ "goal": 0, "start": 2, "no_path": 0, "refused": 0 }));
    assert_eq!((v["motions"].as_u64(), v["motions_failed"].as_u64()), (Some(1), Some(0)));
    assert_eq!(v["robot_failures"], serde_json::json!([]));
    assert_eq!(v["safety"]["violations"]["outside_give_ups"], 0);
    for key in ["median", "p95", "p99", "max"] {
        assert!(v["replan_us"][key].as_f64().is_some_and(|x| x > 0.0), "replan_us.{key}");
    }
    assert_eq!(v["median_us"], v["replan_us"]["median"]);
    assert!(v["realtime_factor"].as_f64().is_some_and(|x| x > 0.0));
    for layer in ["world", "safety", "planner", "scheduler", "scaler", "arm", "recorder", "other"] {
        assert!(v["layer_shares"][layer].as_f64().is_some_and(|x| (0.0..=1.0).contains(&x)), "{layer}");
    }
}

#[test]
fn bench_replay_times_the_bundled_demo_session() {
    // Without SESSION, the bundled demo from the repository's root.
    let o = run(&["bench", "replay", "--repeat", "1", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!((v["session"].as_str(), v["scheduler"].as_str()), (Some("demo"), Some("levels")));
    assert_eq!((v["maps"].as_u64(), v["ticks"].as_u64()), (Some(584), Some(17_501)));
    assert_eq!(v["deterministic"], true);
    assert_eq!(v["realtime_factors"].as_array().map(Vec::len), Some(1));
    for key in ["realtime_factor", "wall_s", "session_wall_s", "tick_us"] {
        assert!(v[key].as_f64().is_some_and(|x| x > 0.0), "{key}: {v}");
    }
    for key in ["world_s", "safety_s", "planner_s", "scheduler_s", "scaler_s", "arm_s", "recorder_s"] {
        assert!(v["layers"][key].as_f64().is_some(), "layers.{key}");
    }
    assert!(v["recording"]["bytes"].as_u64().is_some_and(|b| b > 0));
    let text = hrc_tests::stdout(&run(&["bench", "replay", "--repeat", "1", "--scheduler", "baseline"]));
    assert!(text.starts_with("demo (baseline): ") && text.contains("realtime factor"), "{text}");
}

#[test]
fn bench_replay_names_a_missing_session() {
    let dir = hrc_tests::temp_dir("bench-replay-nowhere");
    let o = run_in(Some(&dir), &["bench", "replay"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("no session directory ") && e.contains("/datasets/sessions/demo (the default"), "{e}");
}

#[test]
fn the_readme_example_plans_in_the_bundled_cell() {
    let scene = workspace_root().join("datasets/scenes/ur10e-cell.yaml");
    let o = run(&[
        "plan",
        "--robot",
        "ur10e",
        "--scene",
        scene.to_str().unwrap(),
        "--start=-2.478,-0.144,-0.344,1.441,0.982,1.399",
        "--goal=-0.607,2.579,2.056,2.347,-0.626,2.112",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("solved in "));
    assert!(stderr(&o).contains("self-collision is not checked"), "the missing SRDF is said");
}

/// Blended timing against an independent reference: the `toppra` package (PyPI) times the path
/// of each trajectory `--trajectory-csv` writes under the limits `--json` reports, on the first
/// problem of every MotionBenchMaker family. hrc's own time-optimal duration along that path
/// (`blend.time_optimal_s`) agrees with toppra's within 1 %; the blended trajectory is never
/// faster than toppra's by more than toppra's discretisation could explain (1 %), and the total
/// is within 10 % above toppra's (the target).
#[test]
fn blended_timing_is_within_ten_percent_of_toppra() {
    let Some(py) = hrc_tests::python() else { return };
    let has_toppra = std::process::Command::new(&py).args(["-c", "import toppra"]).output().unwrap().status.success();
    if !has_toppra {
        assert!(
            std::env::var_os("HRC_REQUIRE_PYTHON").is_none(),
            "HRC_REQUIRE_PYTHON is set but {} has no toppra",
            py.display()
        );
        eprintln!("skipped: {} has no toppra (pip install toppra)", py.display());
        return;
    }
    let script = workspace_root().join("tests/scripts/toppra_duration.py");
    let dir = hrc_tests::temp_dir("plan-toppra");
    let urdf = mbm("ur5_spherized.urdf");
    let model = hrc_core::robot::load_urdf(std::path::Path::new(&urdf), &Default::default()).unwrap();
    let (mut ours_s, mut reference_s) = (0.0, 0.0);
    let families =
        ["bookshelf_small", "bookshelf_tall", "bookshelf_thin", "box", "cage", "table_pick", "table_under_pick"];
    for family in families {
        let problem = |file: &str| mbm(&format!("problems/{family}_ur5/{file}0001.yaml"));
        let request = problem("request");
        let (start, goal) = hrc_core::plan::mbm::load_request(std::path::Path::new(&request), &model).unwrap();
        let list = |q: &[f64]| q.iter().map(f64::to_string).collect::<Vec<_>>().join(",");
        let (start, goal) = (format!("--start={}", list(&start)), format!("--goal={}", list(&goal)));
        let (csv, plan_json) = (dir.join(format!("{family}.csv")), dir.join(format!("{family}.json")));
        let (srdf, scene, csv_arg) = (mbm("ur5.srdf"), problem("scene"), csv.to_string_lossy().into_owned());
        let args = ["plan", "--robot", &urdf, "--srdf", &srdf, "--scene", &scene, &start, &goal];
        let o = run(&[&args[..], &["--time-limit-s", "10", "--trajectory-csv", &csv_arg, "--json"]].concat());
        if o.status.code() == Some(2) {
            continue; // an invalid problem (start or goal in collision)
        }
        assert_eq!(o.status.code(), Some(0), "{family}: {}", stderr(&o));
        std::fs::write(&plan_json, &o.stdout).unwrap();
        let report = json(&o);
        let ours = report["duration_s"].as_f64().unwrap();
        let optimal = report["blend"]["time_optimal_s"].as_f64().unwrap();
        let r = std::process::Command::new(&py).arg(&script).arg(&csv).arg(&plan_json).output().unwrap();
        assert!(r.status.success(), "{family}: toppra: {}", String::from_utf8_lossy(&r.stderr));
        let reference = serde_json::from_slice::<serde_json::Value>(&r.stdout).unwrap()["duration_s"].as_f64().unwrap();
        eprintln!(
            "{family}: hrc {ours:.4} s (optimal {optimal:.4} s), toppra {reference:.4} s, {:.4}",
            ours / reference
        );
        assert!((optimal / reference - 1.0).abs() < 0.01, "{family}: hrc's optimum {optimal} s, toppra {reference} s");
        assert!(ours >= 0.99 * reference, "{family}: hrc {ours} s, below toppra's {reference} s");
        (ours_s, reference_s) = (ours_s + ours, reference_s + reference);
    }
    eprintln!("total: hrc {ours_s:.3} s, toppra {reference_s:.3} s, {:.4}", ours_s / reference_s);
    assert!(reference_s > 0.0, "no problem was timed");
    assert!(ours_s <= 1.10 * reference_s, "total: hrc {ours_s} s, toppra {reference_s} s");
}
