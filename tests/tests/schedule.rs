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
    let expected = [
        ("mockup-nominal", "levels", 22, 17.6),
        ("mockup-reschedule", "levels", 13, 11.2),
        ("random-10", "levels", 10, 7.2),
        ("mockup-nominal", "baseline", 22, 17.6),
        ("mockup-reschedule", "baseline", 13, 11.2),
        ("random-10", "baseline", 10, 6.966666666666667),
    ];
    assert_eq!(cases.len(), expected.len() * backends.len(), "every case with every backend: {v}");
    for (case, model, tasks, objective) in expected {
        let runs: Vec<_> = cases.iter().filter(|c| c["case"] == case && c["model"] == model).collect();
        assert_eq!(runs.len(), backends.len(), "{case} {model}: {v}");
        for c in runs {
            assert_eq!(
                (c["status"].as_str(), c["tasks"].as_u64(), c["runs"].as_u64()),
                (Some("optimal"), Some(tasks), Some(1)),
                "{c}"
            );
            assert!((c["objective"].as_f64().unwrap() - objective).abs() < 1e-6, "{case} {model}: {c}");
            assert!(c["solve_ms"].as_f64().is_some_and(|t| t > 0.0), "{c}");
        }
    }
}
