//! `hrc robot fk` and `hrc bench scaler` end to end.

use hrc_tests::{json, run, stderr};

#[test]
fn fk_json_of_ur10e_at_zero() {
    let o = run(&["robot", "fk", "--robot", "ur10e", "--q", "0,0,0,0,0,0", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["robot"], "ur10e");
    assert_eq!(v["joints"].as_array().unwrap().len(), 6);
    assert_eq!(v["links"].as_array().unwrap().len(), 7);
    let p: Vec<f64> = v["tool"]["position_m"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let expected = [-0.6127 - 0.57155, -(0.17415 + 0.11655), 0.1807 - 0.11985];
    for k in 0..3 {
        assert!((p[k] - expected[k]).abs() < 1e-12, "{p:?}");
    }
    assert_eq!(v["tool"]["rotation"].as_array().unwrap().len(), 9);
}

#[test]
fn fk_of_the_benchmark_urdf_with_a_tip() {
    let urdf = hrc_tests::workspace_root().join("datasets/benchmarks/mbm-ur5/ur5_spherized.urdf");
    let o = run(&[
        "robot",
        "fk",
        "--robot",
        urdf.to_str().unwrap(),
        "--q",
        "0,-1.57,1.57,0,0,0",
        "--tip",
        "tool0",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert!(v["links"].as_array().unwrap().iter().any(|l| l["name"] == "robotiq_85_base_link"));
}

#[test]
fn fk_usage_errors_say_what_was_expected() {
    for (args, needle) in [
        (vec!["robot", "fk", "--robot", "ur10e", "--q", "0,0,0"], "expected 6 joint values"),
        (vec!["robot", "fk", "--robot", "ur10e", "--q", "0,0,x,0,0,0"], "not a finite number"),
        (vec!["robot", "fk", "--robot", "ur11", "--q", "0"], "unknown robot"),
        (vec!["robot", "fk", "--robot", "ur10e", "--q", "0,0,0,0,0,7"], "outside"),
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
}

#[test]
fn fk_of_a_broken_urdf_names_the_file() {
    let dir = hrc_tests::temp_dir("urdf");
    let file = dir.join("loop.urdf");
    std::fs::write(&file, r#"<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/><limit velocity="1" lower="0" upper="1"/></joint><joint name="k" type="revolute"><parent link="b"/><child link="a"/><limit velocity="1" lower="0" upper="1"/></joint></robot>"#).unwrap();
    let o = run(&["robot", "fk", "--robot", file.to_str().unwrap(), "--q", "0"]);
    assert_eq!(o.status.code(), Some(2), "a broken URDF is the input to fix");
    assert!(stderr(&o).contains("loop.urdf") && stderr(&o).contains("loop"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Seed 5 on the UR10e has known counts (measured once: 38 speed points, 368 of 2000 ticks
/// where Eq. 17 had to relax the acceleration rows); every run keeps the fast path in agreement
/// with the clarabel reference and its timing percentiles ordered.
#[test]
fn bench_scaler_of_a_seeded_run_has_its_known_counts() {
    let o = run(&["bench", "scaler", "--ticks", "2000", "--reference-ticks", "200", "--seed", "5", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!((v["robot"].clone(), v["seed"].clone()), ("ur10e".into(), 5.into()), "{v}");
    assert_eq!((v["ticks"].as_u64(), v["reference_ticks"].as_u64()), (Some(2000), Some(200)), "{v}");
    assert_eq!(v["speed_points"], 38, "the UR10e's speed points: {v}");
    assert_eq!(v["infeasible_ticks"], 368, "{v}");
    assert_eq!(v["reference_disagreements"], 0, "the fast path agrees with clarabel on every tick");
    for prefix in ["tick_ns", "reference_tick_ns"] {
        let p = |q: &str| v[format!("{prefix}_{q}")].as_f64().unwrap_or_else(|| panic!("{prefix}_{q}: {v}"));
        assert!(0.0 < p("median") && p("median") <= p("p99") && p("p99") <= p("max"), "{prefix}: {v}");
    }
}
