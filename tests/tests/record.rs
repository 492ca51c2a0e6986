//! `hrc record` end to end (issue 11): the crossing cell of the bundled datasets with scenarios
//! written here, recorded by the binary, and the log replayed.

use std::path::{Path, PathBuf};

use hrc_tests::{json, run, stderr, temp_dir, workspace_root};
use serde_json::Value;

/// The crossing dataset's scenario with its cell and job by absolute path, `extra` appended,
/// its operator's crossings removed and its time limit set.
fn scenario(dir: &Path, name: &str, duration_s: f64, extra: &str) -> PathBuf {
    let crossing = workspace_root().join("datasets/sessions/crossing");
    let text = std::fs::read_to_string(crossing.join("scenario.toml")).unwrap();
    let mut out = String::new();
    let mut skipping = false;
    for line in text.lines() {
        if line.starts_with("[[") || line.starts_with('[') {
            skipping = line == "[[cross]]";
        }
        if skipping {
            continue;
        }
        let line = match line.split_once(" = ").map(|(k, _)| k) {
            Some("cell") => format!("cell = {:?}", crossing.join("cell.toml").display().to_string()),
            Some("job") => format!("job = {:?}", crossing.join("job.toml").display().to_string()),
            Some("duration_s") => format!("duration_s = {duration_s:?}"),
            _ => line.to_owned(),
        };
        out.push_str(&line);
        out.push('\n');
    }
    out.push_str(extra);
    let path = dir.join(name);
    std::fs::write(&path, out).unwrap();
    path
}

fn record(scenario: &Path, bag: &Path) -> Value {
    let o = run(&["record", scenario.to_str().unwrap(), "-o", bag.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "hrc record failed: {}", stderr(&o));
    json(&o)
}

/// `hrc replay SESSION ARGS --scheduler levels -o RUN --json`: its summary.
fn replay(session: &Path, args: &[&str], run_dir: &Path) -> Value {
    let (session, run_dir) = (session.to_str().unwrap(), run_dir.to_str().unwrap());
    let mut all = vec!["replay", session, "--scheduler", "levels", "-o", run_dir, "--json"];
    all.extend_from_slice(args);
    let o = run(&all);
    // Exit 3: the replay runs on past the log's end into the watchdog's stop.
    assert!(matches!(o.status.code(), Some(0 | 3)), "{}", stderr(&o));
    json(&o)
}

#[test]
fn a_robot_alone_in_a_covered_cell_moves_at_full_speed() {
    let dir = temp_dir("record-alone");
    let s = scenario(&dir, "alone.toml", 8.0, "");
    let r = record(&s, &dir.join("alone.mcap"));
    let safety = &r["summary"]["safety"];
    // Held only until the first map arrives (50 ms of modelled latency): its own shadow and
    // the cells it hides are never taken for a person. The nearest cells no camera sees are
    // the grid's top corners beside the cameras, more than 1.2 m from the arm's shells: a
    // fifth of a second of braking at most when the arm swings towards one.
    assert!(safety["stop_s"].as_f64().unwrap() <= 0.052, "{safety}");
    assert!(safety["min_distance_m"].as_f64().unwrap() > 1.2, "{safety}");
    assert!(safety["slowed_s"].as_f64().unwrap() <= 0.2, "{safety}");
    assert_eq!(r["summary"]["replans"]["count"], 0);
    assert!(r["rays"].as_u64().unwrap() > 1_000_000);
}

#[test]
fn a_human_behind_the_robot_is_seen_by_the_other_cameras_and_slows_it() {
    let dir = temp_dir("record-behind");
    // Behind the robot's stand as the back cameras see it, in front of the front ones.
    let extra = "[places.behind]\nxy = [-0.9, 0.0]\nface = [0.0, 0.0]\n\n[[hinder]]\nat_s = 0.0\nplace = \"behind\"\nduration_s = 30.0\n";
    let s = scenario(&dir, "behind.toml", 8.0, extra);
    let r = record(&s, &dir.join("behind.mcap"));
    let safety = &r["summary"]["safety"];
    let held = safety["stop_s"].as_f64().unwrap() + safety["slowed_s"].as_f64().unwrap();
    assert!(held > 1.0, "the human behind the robot slows it: {safety}");
    assert!(safety["min_distance_m"].as_f64().unwrap() < 1.3, "{safety}");
    assert_eq!(safety["violations"]["outside_give_ups"], 0, "{safety}");
}

#[test]
fn recording_twice_gives_the_same_bytes_and_the_log_replays_as_recorded() {
    let dir = temp_dir("record-twice");
    let extra = "[[cross]]\nat_s = 1.0\nroute = [\"east\", \"west\"]\n";
    let s = scenario(&dir, "twice.toml", 12.0, extra);
    let first = record(&s, &dir.join("a.mcap"));
    record(&s, &dir.join("b.mcap"));
    let a = std::fs::read(dir.join("a.mcap")).unwrap();
    assert!(a == std::fs::read(dir.join("b.mcap")).unwrap(), "same scenario, same bytes");

    let crossing = workspace_root().join("datasets/sessions/crossing");
    let cell = crossing.join("cell.toml");
    let job = crossing.join("job.toml");
    let args = ["--cell", cell.to_str().unwrap(), "--job", job.to_str().unwrap()];
    let replayed = replay(&dir.join("a.mcap"), &args, &dir.join("run"));
    let recorded = &first["summary"];
    for key in ["replans", "reschedules", "tasks"] {
        assert_eq!(replayed[key], recorded[key], "{key}: the replay of the log does what the recording did");
    }
    assert_eq!(replayed["safety"]["min_distance_m"], recorded["safety"]["min_distance_m"]);
}

#[test]
fn a_scenario_with_an_unknown_key_or_place_is_a_usage_error_naming_it() {
    let dir = temp_dir("record-bad");
    let s = scenario(&dir, "bad.toml", 5.0, "[[hinder]]\nat_s = 1.0\nplace = \"nowhere\"\nduration_s = 1.0\n");
    let o = run(&["record", s.to_str().unwrap(), "-o", dir.join("x.mcap").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("bad.toml: hinder[0].place: unknown place \"nowhere\""), "{e}");
    assert!(!dir.join("x.mcap").exists(), "no half-written log");
    let text = std::fs::read_to_string(&s).unwrap().replace("range_m = 6.0", "range_m = 6.0\nzoom = 2");
    std::fs::write(&s, text).unwrap();
    let o = run(&["record", s.to_str().unwrap(), "-o", dir.join("x.mcap").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("unknown field `zoom`"), "{}", stderr(&o));
}

/// Fig. 13: the bundled IMA session (video 1) has the robot stopped while the operator hinders
/// it, about 50-75 s and 120-150 s, and never above `v_max` outside counted give-ups.
#[test]
fn the_ima_session_stops_the_robot_while_the_operator_hinders_it() {
    let dir = temp_dir("record-ima");
    let session = workspace_root().join("datasets/sessions/ima");
    let summary = replay(&session, &[], &dir.join("run"));
    assert_eq!(summary["safety"]["violations"]["outside_give_ups"], 0);
    let events = std::fs::read_to_string(dir.join("run/events.jsonl")).unwrap();
    let mut stops: Vec<(f64, f64)> = Vec::new();
    let mut since = None;
    for line in events.lines() {
        let e: Value = serde_json::from_str(line).unwrap();
        let t = e["t_s"].as_f64().unwrap();
        match e["kind"].as_str() {
            Some("stop") => since = since.or(Some(t)),
            Some("resume") => stops.extend(since.take().map(|s| (s, t))),
            _ => {}
        }
    }
    let held_through = |from: f64, to: f64| stops.iter().any(|&(a, b)| a <= from && b >= to);
    assert!(held_through(56.0, 75.0), "the first hindrance stops the robot: {stops:?}");
    assert!(held_through(126.0, 150.0), "the second one too: {stops:?}");
    let long: Vec<_> = stops.iter().filter(|(a, b)| b - a > 5.0).collect();
    assert_eq!(long.len(), 2, "and nothing else stops it for long: {stops:?}");
}

/// The bundled logs are what `hrc record` writes from their scenarios (the crossing session,
/// the shortest; the others are recorded the same way, `datasets/README.md`).
#[test]
fn the_committed_crossing_log_is_what_hrc_record_writes() {
    let dir = temp_dir("record-crossing");
    let session = workspace_root().join("datasets/sessions/crossing");
    let bag = dir.join("session.mcap");
    record(&session.join("scenario.toml"), &bag);
    let fresh = std::fs::read(&bag).unwrap();
    let committed = std::fs::read(session.join("session.mcap")).unwrap();
    assert!(fresh == committed, "datasets/sessions/crossing/session.mcap is stale: run hrc record on its scenario");
}

/// The recorded log is a ROS 2 bag the Python tools read: every topic, with the schemas hrc
/// writes, decodes in rosbags and in mcap + mcap-ros2-support to the cells hrc recorded.
#[test]
fn a_recorded_log_reads_in_rosbags_and_python_mcap() {
    let Some(py) = hrc_tests::python() else { return };
    let dir = temp_dir("record-interop");
    let s = scenario(&dir, "short.toml", 1.0, "");
    let bag = dir.join("short.mcap");
    record(&s, &bag);
    let out = std::process::Command::new(&py)
        .arg(workspace_root().join("tests/python/interop.py"))
        .arg("read")
        .arg(&bag)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows: Vec<Value> = String::from_utf8(out.stdout).unwrap().lines().map(python_json).collect();
    let ours = hrc_core::bag::Bag::open(&bag).unwrap();
    let first_map = ours
        .messages(hrc_core::bag::Filter { topics: Some(vec!["/rs4/voxels".into()]), ..Default::default() })
        .next()
        .unwrap();
    let map: hrc_core::bag::msg::VoxelGridMsg = hrc_core::bag::decode(&first_map).unwrap();
    let hex: String = map.cells.iter().map(|b| format!("{b:02x}")).collect();
    let mut counts = std::collections::BTreeMap::new();
    for m in ours.messages(hrc_core::bag::Filter::default()) {
        *counts.entry(m.channel.topic.clone()).or_insert(0usize) += 1;
    }
    let topics: Vec<&String> = counts.keys().collect();
    assert_eq!(topics.len(), 8, "fused, four cameras, joints, safety, events: {topics:?}");
    assert!(counts["/rs4/voxels"] >= 10 && counts["/rs4/sensor_3/voxels"] == counts["/rs4/voxels"]);
    for reader in ["rosbags", "mcap"] {
        let of = |topic: &str| rows.iter().filter(|r| r["reader"] == reader && r["topic"] == topic).collect::<Vec<_>>();
        let fused = of("/rs4/voxels");
        assert_eq!(fused[0]["msg"]["cells"], Value::String(hex.clone()), "{reader}");
        assert_eq!(fused[0]["msg"]["size_x"], 40, "{reader}");
        for (topic, n) in &counts {
            assert_eq!(of(topic).len(), *n, "{reader}: {topic}");
        }
        let events = of("/job/events");
        assert_eq!(events[0]["msg"]["task_id"], "shuttle", "{reader}");
        assert_eq!(events[0]["msg"]["kind"], 0, "{reader}: STARTED");
    }
}

/// A line of Python's `json`, which writes non-finite figures (no human seen, no map yet) as
/// `Infinity` and `NaN`; JSON has neither, so they read as null.
fn python_json(line: &str) -> Value {
    let finite = line.replace("-Infinity", "null").replace("Infinity", "null").replace("NaN", "null");
    serde_json::from_str(&finite).unwrap()
}
