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
            assert!(v["sequence"]["robot"][0]["start_s"].is_number());
        }
    }
}

#[test]
fn gantt_csv_is_complete_and_deterministic() {
    let dir = std::env::temp_dir().join(format!("hrc-e2e-gantt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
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
    let dir = std::env::temp_dir().join(format!("hrc-e2e-badjob-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("cycle.toml");
    std::fs::write(&file, "name = \"c\"\n[[task]]\nid = \"a\"\nhuman = { time_s = 1.0, cost = 0.1 }\nafter = [\"b\"]\n[[task]]\nid = \"b\"\nhuman = { time_s = 1.0, cost = 0.1 }\nafter = [\"a\"]\n").unwrap();
    let o = run(&["schedule", file.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("cycle") && stderr(&o).contains("cycle.toml"), "{}", stderr(&o));
    let o = run(&["schedule", dir.join("missing.toml").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("missing.toml"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bench_schedule_json() {
    let o = run(&["bench", "schedule", "--sizes", "10", "--repeat", "1", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    let cases = v["cases"].as_array().unwrap();
    assert!(cases.iter().any(|c| c["case"] == "mockup-reschedule"
        && c["model"] == "baseline"
        && (c["objective"].as_f64().unwrap() - 11.2).abs() < 1e-6));
    assert!(cases.iter().all(|c| c["solve_ms"].is_number()));
}
