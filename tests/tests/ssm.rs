//! `hrc ssm` end to end.

use hrc_tests::{json, run, stderr, stdout};

#[test]
fn distance_json_has_the_documented_keys() {
    let o = run(&["ssm", "--distance", "2.0", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["distance_m"], 2.0);
    let expected = 14.500225f64.sqrt() - 0.015 - 2.0;
    assert!((v["v_max_mps"].as_f64().unwrap() - expected).abs() < 1e-12);
    let p = &v["params"];
    for (k, val) in [
        ("v_human_mps", 2.0),
        ("a_max_mps2", 7.5),
        ("t_reaction_s", 0.002),
        ("c_m", 1.3),
        ("z_d_m", 0.0),
        ("z_r_m", 0.0),
    ] {
        assert_eq!(p[k], val, "params.{k}");
    }
}

#[test]
fn parameters_change_the_bound() {
    let v = json(&run(&[
        "ssm",
        "--distance",
        "2",
        "--v-human",
        "1.6",
        "--a-max",
        "5",
        "--t-reaction",
        "0.1",
        "--c",
        "0.85",
        "--z-d",
        "0.1",
        "--z-r",
        "0.05",
        "--json",
    ]));
    assert!((v["v_max_mps"].as_f64().unwrap() - (12.81f64.sqrt() - 2.1)).abs() < 1e-12);
    assert_eq!(v["params"]["c_m"], 0.85);
}

#[test]
fn curve_is_fig4_csv() {
    let o = run(&["ssm", "--curve", "0:4:0.5"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = stdout(&o);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "distance_m,v_max_mps");
    assert_eq!(lines.len(), 1 + 9);
    assert_eq!(lines[1], "0,0");
    assert_eq!(lines[3], "1,0", "inside C = 1.3 m the robot stands still");
    let last: Vec<f64> = lines[9].split(',').map(|f| f.parse().unwrap()).collect();
    assert_eq!(last[0], 4.0);
    assert!((last[1] - (44.500225f64.sqrt() - 2.015)).abs() < 1e-12);
    let vs: Vec<f64> = lines[1..].iter().map(|l| l.split(',').nth(1).unwrap().parse().unwrap()).collect();
    assert!(vs.windows(2).all(|w| w[1] >= w[0]), "monotone: {vs:?}");
}

#[test]
fn bad_parameters_are_usage_errors_naming_them() {
    for (args, name) in [
        (vec!["ssm", "--distance", "1", "--v-human", "-1"], "--v-human"),
        (vec!["ssm", "--distance", "1", "--c", "nan"], "--c"),
        (vec!["ssm", "--distance", "-0.5"], "--distance"),
        (vec!["ssm", "--distance", "1", "--a-max", "0"], "--a-max"),
        (vec!["ssm", "--distance", "1", "--t-reaction", "inf"], "--t-reaction"),
        (vec!["ssm", "--curve", "0:4"], "--curve"),
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(name), "{args:?} should name {name}: {}", stderr(&o));
        assert!(o.stdout.is_empty(), "{args:?}: nothing on stdout");
    }
    let o = run(&["ssm"]);
    assert_eq!(o.status.code(), Some(2), "distance or curve is required");
}
