//! `hrc schedule` end to end on the bundled jobs.

use hrc_tests::{json, run, stderr, stdout};

#[test]
fn mockup_nominal_levels() {
    let o = run(&["schedule", "datasets/jobs/mockup.toml", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["solver"], "microlp");
    assert_eq!(v["scheduler"], "levels");
    assert!((v["objective"].as_f64().unwrap() - 17.6).abs() < 1e-9);
    assert!((v["makespan_s"].as_f64().unwrap() - 156.0).abs() < 1e-9);
    assert!(v["solve_ms"].as_f64().unwrap() >= 0.0);
    let levels = v["levels"].as_array().unwrap();
    let ids: usize =
        levels.iter().map(|l| l["human"].as_array().unwrap().len() + l["robot"].as_array().unwrap().len()).sum();
    assert_eq!(ids, 22);
    assert!(v.get("executed_makespan_s").is_none(), "no events, no execution figures");
}

#[test]
fn mockup_t3_failure_with_both_schedulers() {
    for scheduler in ["levels", "baseline"] {
        let o = run(&[
            "schedule",
            "datasets/jobs/mockup.toml",
            "--scheduler",
            scheduler,
            "--events",
            "datasets/jobs/mockup-t3-fails.toml",
            "--json",
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let v = json(&o);
        assert!((v["objective"].as_f64().unwrap() - 17.6).abs() < 1e-6, "{scheduler}");
        assert!((v["executed_makespan_s"].as_f64().unwrap() - 176.0).abs() < 1e-6, "{scheduler}");
        let r = &v["reschedules"][0];
        assert!((r["objective"].as_f64().unwrap() - 11.2).abs() < 1e-6, "{scheduler}: {r}");
        assert!((r["makespan_s"].as_f64().unwrap() - 108.0).abs() < 1e-6);
        assert_eq!(r["at_s"], 68.0);
        assert!(r["solve_ms"].is_number());
        if scheduler == "baseline" {
            // The nominal sequence (one of the optima: backends may pick another): every task
            // once, each actor's tasks one after the other, ending at the nominal makespan.
            let seq = &v["sequence"];
            let mut ids: Vec<&str> = Vec::new();
            let mut end = 0.0f64;
            for actor in ["human", "robot"] {
                let mut free_at = 0.0;
                for t in seq[actor].as_array().unwrap() {
                    let (start, stop) = (t["start_s"].as_f64().unwrap(), t["end_s"].as_f64().unwrap());
                    assert!(start >= free_at - 1e-9 && stop > start, "{actor}: {t} overlaps or is empty");
                    free_at = stop;
                    ids.push(t["id"].as_str().unwrap());
                }
                end = end.max(free_at);
            }
            ids.sort_unstable_by_key(|id| id.parse::<u32>().unwrap());
            let all: Vec<String> = (1..=22).map(|k| k.to_string()).collect();
            assert_eq!(ids, all, "{seq}");
            assert!((end - v["makespan_s"].as_f64().unwrap()).abs() < 1e-6 && (end - 156.0).abs() < 1e-6, "{v}");
        }
    }
}

#[test]
fn gantt_csv_is_complete_and_deterministic() {
    let dir = hrc_tests::temp_dir("gantt");
    let out = |name: &str| {
        let path = dir.join(name);
        let o = run(&[
            "schedule",
            "datasets/jobs/mockup.toml",
            "--events",
            "datasets/jobs/mockup-t3-fails.toml",
            "--gantt",
            path.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        std::fs::read(&path).unwrap()
    };
    let a = out("a.csv");
    assert_eq!(a, out("b.csv"), "same inputs, byte-identical output");
    let text = String::from_utf8(a).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("task,actor,level,start_s,end_s"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 22 + 1 + 1, "every task, the failed attempt and the recovery");
    assert!(rows.iter().any(|r| r[0] == "home" && r[1] == "robot"));
    assert!(rows.iter().any(|r| r[0] == "3" && r[1] == "human"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn ima_video1_runs_and_text_output_reads() {
    let o = run(&["schedule", "datasets/jobs/ima-video1.toml"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("level  1"), "{}", stdout(&o));
}

#[test]
fn backends_not_built_in_are_usage_errors() {
    let o = run(&["schedule", "datasets/jobs/mockup.toml", "--solver", "highs", "--json"]);
    if cfg!(feature = "highs") {
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let v = json(&o);
        assert_eq!(v["solver"], "highs");
        assert!((v["objective"].as_f64().unwrap() - 17.6).abs() < 1e-6);
    } else {
        assert_eq!(o.status.code(), Some(2));
        assert!(stderr(&o).contains("not built in"), "{}", stderr(&o));
    }
    let o = run(&["schedule", "datasets/jobs/mockup.toml", "--solver", "gurobi"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn bad_job_files_name_the_file_and_task() {
    let dir = hrc_tests::temp_dir("badjob");
    let file = dir.join("cycle.toml");
    std::fs::write(&file, "name = \"c\"\n[[task]]\nid = \"a\"\nhuman = { time_s = 1.0, cost = 0.1 }\nafter = [\"b\"]\n[[task]]\nid = \"b\"\nhuman = { time_s = 1.0, cost = 0.1 }\nafter = [\"a\"]\n").unwrap();
    // A job in a cycle and a missing file are the user's to fix: usage errors.
    let o = run(&["schedule", file.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("cycle") && stderr(&o).contains("cycle.toml"), "{}", stderr(&o));
    let o = run(&["schedule", dir.join("missing.toml").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.toml"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Seed 1 has known optima (measured once with microlp: the mock-up's nominal plan 17.6 and its
/// reschedule 11.2 with both models, the random 10-task job 7.2 with Eq. 16 and 6.967 with the
/// baseline); every backend built in must find the same optimum of the same case, to 1e-6.
#[test]
fn bench_schedule_of_a_seeded_run_has_its_known_optima() {
    let o = run(&["bench", "schedule", "--sizes", "10", "--repeat", "1", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["seed"], 1);
    let backends = v["backends"].as_array().unwrap();
    assert!(backends.iter().any(|b| b == "microlp"), "{v}");
    let cases = v["cases"].as_array().unwrap();
    assert!(cases.iter().any(|c| c["case"] == "mockup-reschedule"
        && c["model"] == "baseline"
        && (c["objective"].as_f64().unwrap() - 11.2).abs() < 1e-6));
    assert!(cases.iter().all(|c| c["solve_ms"].is_number()));
    // Eq. 16, tight and literal on every case, with their sizes when they solved.
    for model in ["tight", "literal"] {
        let random = cases.iter().find(|c| c["case"] == "random-10" && c["baseline_model"] == model).unwrap();
        assert_eq!(random["status"], "optimal", "{random}");
        assert!(random["model_size"]["binaries"].as_u64().unwrap() > 0, "{random}");
    }
    let pair = &v["paper_pair"];
    assert_eq!(pair["paper"]["literal_s"], 31.6);
    assert_eq!(pair["measured"].as_array().unwrap().len(), v["backends"].as_array().unwrap().len());
}

/// a (both actors), b (both, after a), c (the human only): the sizes counted by hand in
/// core/src/schedule/literal.rs.
const THREE: &str = "name = \"three\"\n[[task]]\nid = \"a\"\nhuman = { time_s = 4.0, cost = 0.5 }\nrobot = { time_s = 5.0, cost = 0.2 }\n[[task]]\nid = \"b\"\nhuman = { time_s = 3.0, cost = 0.4 }\nrobot = { time_s = 6.0, cost = 0.3 }\nafter = [\"a\"]\n[[task]]\nid = \"c\"\nhuman = { time_s = 2.0, cost = 0.1 }\n";

#[test]
fn baseline_models_and_their_sizes() {
    let dir = hrc_tests::temp_dir("literal");
    let file = dir.join("three.toml");
    std::fs::write(&file, THREE).unwrap();
    let job = file.to_str().unwrap();
    let size = |v: &serde_json::Value| {
        let m = &v["model_size"];
        [&m["binaries"], &m["continuous"], &m["rows"]].map(|x| x.as_u64().unwrap())
    };
    for (flags, model, expected) in [
        (&["--scheduler", "levels"][..], None, [11, 3, 10]),
        (&["--scheduler", "baseline"][..], Some("tight"), [4, 4, 8]),
        (&["--scheduler", "baseline", "--baseline-model", "tight"][..], Some("tight"), [4, 4, 8]),
        (&["--scheduler", "baseline", "--baseline-model", "literal"][..], Some("literal"), [9, 7, 18]),
        (&["--scheduler", "baseline", "--baseline-model", "literal", "--big-m", "13"][..], Some("literal"), [9, 7, 18]),
    ] {
        let o = run(&[&["schedule", job, "--json"][..], flags].concat());
        assert_eq!(o.status.code(), Some(0), "{flags:?}: {}", stderr(&o));
        let v = json(&o);
        assert_eq!(size(&v), expected, "{flags:?}");
        assert_eq!(v["baseline_model"].as_str(), model, "{flags:?}");
        assert!((v["objective"].as_f64().unwrap() - (0.7 + 8.0 / 6.0)).abs() < 1e-9, "{flags:?}: {v}");
        if model == Some("literal") {
            assert!(v["big_m"].as_f64().unwrap() == 1e6 || v["big_m"] == 13.0, "{v}");
        } else {
            assert!(v.get("big_m").is_none());
        }
    }
    let o = run(&["schedule", job, "--scheduler", "baseline", "--baseline-model", "literal"]);
    assert!(
        stdout(&o).contains("baseline (literal model, big-M 1000000)")
            && stdout(&o).contains("9 binaries, 7 continuous, 18 rows"),
        "{}",
        stdout(&o)
    );
    // Flags that cannot apply are usage errors; a big-M below the horizon cuts optima.
    let o = run(&["schedule", job, "--baseline-model", "literal"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("add --scheduler baseline"), "{}", stderr(&o));
    let o = run(&["schedule", job, "--scheduler", "baseline", "--big-m", "100"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--big-m is the literal model's"), "{}", stderr(&o));
    let o = run(&["schedule", job, "--scheduler", "baseline", "--baseline-model", "literal", "--big-m", "12"]);
    assert_eq!(o.status.code(), Some(2), "a big-M below the horizon is a flag to fix");
    assert!(stderr(&o).contains("below the horizon") && stderr(&o).contains("13 s"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The literal model needs CBC or HiGHS on the mock-up: microlp finds no schedule of it.
#[test]
#[cfg_attr(not(any(feature = "cbc", feature = "highs")), ignore = "needs hrc built with cbc or highs")]
fn literal_baseline_on_the_mockup_t3_failure() {
    let solver = if cfg!(feature = "cbc") { "cbc" } else { "highs" };
    let o = run(&[
        "schedule",
        "datasets/jobs/mockup.toml",
        "--scheduler",
        "baseline",
        "--baseline-model",
        "literal",
        "--solver",
        solver,
        "--events",
        "datasets/jobs/mockup-t3-fails.toml",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["baseline_model"], "literal");
    assert!((v["objective"].as_f64().unwrap() - 17.6).abs() < 1e-6, "{v}");
    assert!((v["executed_makespan_s"].as_f64().unwrap() - 176.0).abs() < 1e-6);
    let r = &v["reschedules"][0];
    assert!((r["objective"].as_f64().unwrap() - 11.2).abs() < 1e-6, "{r}");
    assert!((r["makespan_s"].as_f64().unwrap() - 108.0).abs() < 1e-6);
    // 22 tasks, 16 the human can do and 10 the robot, 37 precedences: binaries 16 + 10 + C(16,2)
    // + C(10,2) = 191, continuous 2 * 22 + 1 = 45, rows 3 * 22 + 37 + 2 * 165 = 433.
    assert_eq!(v["model_size"], serde_json::json!({ "binaries": 191, "continuous": 45, "rows": 433 }));
    assert_eq!(r["model_size"], serde_json::json!({ "binaries": 66, "continuous": 27, "rows": 172 }));
}
