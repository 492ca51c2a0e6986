//! The defects issue 36 found, one named test each, with the outcome the issue asks for: a bad
//! value is refused (exit 2) by a message that names the file, the key and the value; a refused
//! `-o` names its path and leaves it as it was; an interrupted run leaves no temporary file; a
//! damaged log says so.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use super::bound::Strictness;
use super::fixture::{self, case_dir, demo_session};
use super::harness::{self, Case, Exit, Snapshot, leftovers, message, time_limit};
use super::mutate::{Seg, TomlMutation, TomlPath};
use super::{check_case, crossing_scenario, expect_toml, record_case, replay_case, report_case};

/// `a.b[0].c` as a path.
fn path(text: &str) -> TomlPath {
    let mut segs = Vec::new();
    for part in text.split('.') {
        let (key, index) = match part.split_once('[') {
            Some((k, i)) => (k, i.trim_end_matches(']').parse::<usize>().ok()),
            None => (part, None),
        };
        segs.push(Seg::Key(key.to_owned()));
        segs.extend(index.map(Seg::Index));
    }
    TomlPath(segs)
}

/// The ways a message may write `v`: as given, or as Rust prints it.
fn forms(v: f64, given: &str) -> Vec<String> {
    vec![given.to_owned(), format!("{v}"), format!("{v:e}"), format!("{v:?}")]
}

/// The case passed the rules every case obeys, exited 2, and its message names one of each of
/// `names` and, when given, the value.
fn refused(exit: &Exit, problems: &[String], names: &[&[&str]], value: Option<(f64, &str)>) {
    assert!(problems.is_empty(), "{}: {problems:#?}", exit.command);
    assert_eq!(exit.code(), Some(2), "{}: expected a usage error (exit 2); stderr:\n{}", exit.command, exit.stderr);
    let m = message(exit);
    for group in names {
        assert!(group.iter().any(|n| m.contains(n)), "{}: the message names none of {group:?}: {m}", exit.command);
    }
    if let Some((v, given)) = value {
        let f = forms(v, given);
        assert!(
            f.iter().any(|s| m.contains(s.as_str())),
            "{}: the message does not give the value {given}: {m}",
            exit.command
        );
    }
}

/// A replay of the demo session with `--set KV`.
fn set(test: &str, kv: &str) -> (Exit, Vec<String>) {
    let dir = case_dir(test, 0);
    demo_session(&dir);
    let key = kv.split_once('=').map_or(kv, |(k, _)| k);
    replay_case(&dir, &["--set".into(), kv.into()], super::bound::strictness(key))
}

/// A replay of the demo session whose `file` is changed by `edit`.
fn edited(test: &str, file: &str, edit: impl FnOnce(&str) -> String) -> (Exit, Vec<String>) {
    let dir = case_dir(test, 0);
    let session = demo_session(&dir);
    let text = std::fs::read_to_string(session.join(file)).unwrap();
    std::fs::write(session.join(file), edit(&text)).unwrap();
    replay_case(&dir, &[], Strictness::SameMaps)
}

fn replace(at: &str, value: &str) -> impl Fn(&str) -> String {
    let m = TomlMutation::Replace(path(at), value.to_owned());
    move |text| m.apply(text)
}

fn append(extra: &'static str) -> impl Fn(&str) -> String {
    move |text| format!("{text}\n{extra}")
}

const CELL_SET: &[&str] = &["cell.toml", "--set"];

#[test]
fn set_v_human_1e308_is_refused_not_a_bound_switched_off() {
    let (exit, problems) = set("known-v-human", "safety.v_human_mps=1e308");
    refused(&exit, &problems, &[CELL_SET, &["v_human_mps"]], Some((1e308, "1e308")));
}

#[test]
fn set_base_xyz_nan_inf_1e308_is_refused() {
    for (v, text) in [(f64::NAN, "nan"), (f64::INFINITY, "inf"), (1e308, "1e308")] {
        let (exit, problems) = set(&format!("known-base-xyz-{text}"), &format!("robot.base.xyz=[{text},0,0]"));
        refused(&exit, &problems, &[CELL_SET, &["xyz"]], Some((v, text)));
    }
}

#[test]
fn set_base_rpy_inf_is_refused() {
    let (exit, problems) = set("known-base-rpy", "robot.base.rpy=[inf,0,0]");
    refused(&exit, &problems, &[CELL_SET, &["rpy"]], Some((f64::INFINITY, "inf")));
}

#[test]
fn set_max_map_age_inf_1e300_nan_and_minus_inf_are_refused_with_their_value() {
    for (v, text) in [(f64::INFINITY, "inf"), (1e300, "1e300"), (f64::NAN, "nan"), (f64::NEG_INFINITY, "-inf")] {
        let (exit, problems) = set(&format!("known-map-age-{text}"), &format!("safety.max_map_age_s={text}"));
        refused(&exit, &problems, &[CELL_SET, &["max_map_age_s"]], Some((v, text)));
        let m = message(&exit);
        assert!(!m.contains("got 0") && !m.contains("9223372036854776000"), "{text} reported as another value: {m}");
    }
}

#[test]
fn set_plan_step_1e308_is_refused_not_an_abort() {
    let (exit, problems) = set("known-step", "plan.step_s=1e308");
    refused(&exit, &problems, &[CELL_SET, &["step_s"]], Some((1e308, "1e308")));
}

#[test]
fn latency_map_1e9_is_refused_in_a_set_a_cell_and_an_expect_file() {
    let (exit, problems) = set("known-latency-set", "latency.map_s=1e9");
    refused(&exit, &problems, &[CELL_SET, &["map_s"]], Some((1e9, "1e9")));
    let (exit, problems) = edited("known-latency-cell", "cell.toml", append("[latency]\nmap_s = 1e9\n"));
    refused(&exit, &problems, &[&["cell.toml"], &["map_s"]], Some((1e9, "1e9")));
    let dir = case_dir("known-latency-expect", 0);
    let (exit, problems) = check_case(&dir, &expect_toml("latency.map_s=1e9"));
    refused(&exit, &problems, &[&["expect.toml", "cell.toml"], &["map_s"]], Some((1e9, "1e9")));
}

#[test]
fn dwell_1e12_is_refused_not_taken_for_zero() {
    let (exit, problems) = edited("known-dwell", "cell.toml", replace("robot_task[0].dwell_s[1]", "1e12"));
    refused(&exit, &problems, &[&["cell.toml"], &["dwell_s"]], Some((1e12, "1e12")));
}

/// A recording of the crossing scenario (cut short) with `edit` applied to its scenario.
fn scenario(test: &str, edit: impl FnOnce(&str) -> String) -> (Exit, Vec<String>) {
    let dir = case_dir(test, 0);
    let file = crossing_scenario(&dir);
    let text = std::fs::read_to_string(&file).unwrap();
    std::fs::write(&file, edit(&text)).unwrap();
    record_case(&dir)
}

#[test]
fn scenario_rays_100000_squared_are_refused_before_anything_is_allocated() {
    let (exit, problems) = scenario("known-rays", replace("camera[0].rays", "[100000, 100000]"));
    refused(&exit, &problems, &[&["scenario.toml"], &["rays"]], None);
}

#[test]
fn scenario_grid_rate_1e6_is_refused_not_a_hang() {
    let (exit, problems) = scenario("known-grid-rate", replace("grid.rate_hz", "1e6"));
    refused(&exit, &problems, &[&["scenario.toml"], &["rate_hz"]], Some((1e6, "1e6")));
}

#[test]
fn scenario_camera_and_place_coordinates_that_are_not_finite_are_refused() {
    let cases: [(&str, &str, &str, f64, &str); 3] = [
        ("camera[0].xyz[0]", "inf", "xyz", f64::INFINITY, "known-camera-xyz"),
        ("camera[0].look_at[0]", "nan", "look_at", f64::NAN, "known-camera-look-at"),
        ("places.rest.xy[0]", "nan", "xy", f64::NAN, "known-place-xy"),
    ];
    for (at, text, key, v, test) in cases {
        let (exit, problems) = scenario(test, replace(at, text));
        refused(&exit, &problems, &[&["scenario.toml"], &[key]], Some((v, text)));
    }
    let longer = TomlMutation::Push(path("places.rest.xy"), "0.0".into());
    let (exit, problems) = scenario("known-place-xy-3", move |t| longer.apply(t));
    refused(&exit, &problems, &[&["scenario.toml"], &["xy"]], None);
}

#[test]
fn scenario_hinder_at_nan_is_refused() {
    let hinder = "[[hinder]]\nat_s = nan\nplace = \"west\"\nduration_s = 1.0\n";
    let (exit, problems) = scenario("known-hinder", append(hinder));
    refused(&exit, &problems, &[&["scenario.toml"], &["at_s"]], Some((f64::NAN, "nan")));
}

#[test]
fn events_duration_1e10_is_refused_not_ended_in_one_tick() {
    let (exit, problems) =
        edited("known-duration", "events.toml", append("[[duration]]\ntask = \"h1\"\ntime_s = 1e10\n"));
    refused(&exit, &problems, &[&["events.toml"], &["time_s"]], Some((1e10, "1e10")));
}

#[test]
fn events_add_of_a_robot_task_without_a_robot_task_entry_is_refused() {
    let add =
        "[[add]]\nat_s = 1.0\ntask = { id = \"r9\", name = \"a new move\", robot = { time_s = 2.0, cost = 0.2 } }\n";
    let (exit, problems) = edited("known-add-robot", "events.toml", append(add));
    refused(&exit, &problems, &[&["events.toml", "cell.toml"], &["robot_task"], &["r9"]], None);
}

#[test]
fn events_add_with_an_id_of_the_job_is_refused_naming_the_file() {
    let add =
        "[[add]]\nat_s = 1.0\ntask = { id = \"h2\", name = \"packing again\", human = { time_s = 2.0, cost = 0.2 } }\n";
    let (exit, problems) = edited("known-add-clash", "events.toml", append(add));
    refused(&exit, &problems, &[&["events.toml"], &["h2"]], None);
}

#[test]
fn task_times_of_1e308_are_refused_naming_the_file_not_an_infeasible_milp() {
    let (exit, problems) = edited("known-job-time", "job.toml", replace("task[0].robot.time_s", "1e308"));
    refused(&exit, &problems, &[&["job.toml"], &["time_s"]], Some((1e308, "1e308")));
    let (exit, problems) =
        edited("known-recovery-time", "events.toml", replace("failure[0].recovery.robot.time_s", "1e308"));
    refused(&exit, &problems, &[&["events.toml"], &["time_s"]], Some((1e308, "1e308")));
}

/// A replay of the demo session into `out` (relative to the case directory) after `prepare`.
fn replay_into(test: &str, out: &str, prepare: impl FnOnce(&Path)) -> (PathBuf, Exit, Vec<String>) {
    let dir = case_dir(test, 0);
    demo_session(&dir);
    prepare(&dir);
    let case = Case::new(&dir, fixture::replay_args("demo", out)).out(&dir.join(out), &super::RUN_FILES);
    let (exit, problems) = case.run();
    (dir, exit, problems)
}

#[test]
fn replay_out_an_existing_file_is_refused() {
    let (_, exit, problems) =
        replay_into("known-out-file", "notes.txt", |d| std::fs::write(d.join("notes.txt"), "mine\n").unwrap());
    refused(&exit, &problems, &[&["notes.txt"]], None);
}

#[test]
fn replay_out_a_directory_of_a_users_files_is_refused() {
    let (_, exit, problems) = replay_into("known-out-dir", "photos", |d| {
        std::fs::create_dir(d.join("photos")).unwrap();
        std::fs::write(d.join("photos/cat.txt"), "meow\n").unwrap();
    });
    refused(&exit, &problems, &[&["photos"]], None);
}

#[test]
fn replay_out_its_own_session_is_refused_and_the_inputs_kept() {
    let dir = case_dir("known-out-session", 0);
    demo_session(&dir);
    let before = Snapshot::of(&dir.join("demo"));
    let case = Case::new(&dir, fixture::replay_args("demo", "demo"));
    let (exit, problems) = case.run();
    assert_eq!(before.changes(&Snapshot::of(&dir.join("demo")), &[]), Vec::<String>::new(), "the session's files");
    refused(&exit, &problems, &[&["demo"]], None);
}

#[test]
fn replay_into_its_own_earlier_run_directory_replaces_it() {
    let (dir, exit, problems) = replay_into("known-out-again", "out", |_| {});
    assert!(problems.is_empty() && exit.finished(), "{problems:?}\n{}", exit.stderr);
    let case = Case::new(&dir, fixture::replay_args("demo", "out")).out(&dir.join("out"), &super::RUN_FILES);
    let (exit, problems) = case.run();
    assert!(
        problems.is_empty() && exit.finished(),
        "a second replay into the same run directory: {problems:?}\n{}",
        exit.stderr
    );
}

#[test]
fn report_out_an_existing_file_is_refused_naming_it() {
    let dir = case_dir("known-report-out-file", 0);
    fixture::reference_run(&dir);
    std::fs::write(dir.join("notes.txt"), "mine\n").unwrap();
    let args = ["report", "levels-run", "-o", "notes.txt", "--formats", "csv"].map(String::from).to_vec();
    let (exit, problems) = Case::new(&dir, args).out(&dir.join("notes.txt"), &[]).run();
    refused(&exit, &problems, &[&["notes.txt"]], None);
}

/// Starts `hrc ARGS` in `dir`, interrupts it (SIGINT, as Ctrl-C) as soon as a temporary file of
/// it appears, and gives the names of the temporary files seen then.
fn interrupt_once_writing(dir: &Path, args: &[&str]) -> Vec<String> {
    let mut child = Command::new(hrc_tests::hrc_path())
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + time_limit();
    let seen = loop {
        let now = leftovers(dir);
        if !now.is_empty() || Instant::now() > deadline {
            break now;
        }
        if child.try_wait().unwrap().is_some() {
            break Vec::new();
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    };
    harness::interrupt(child.id());
    if harness::wait_until(&mut child, Instant::now() + time_limit()).is_none() {
        let _ = child.kill();
        let _ = child.wait();
        panic!("hrc {args:?} still running {:?} after SIGINT", time_limit());
    }
    assert!(!seen.is_empty(), "hrc {args:?} ended before it wrote a temporary file, or never wrote one");
    seen
}

/// Each temporary file or folder is named with one `.tmp` suffix.
fn one_suffix(seen: &[String]) {
    for path in seen {
        let name = Path::new(path).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        assert_eq!(name.matches(".tmp").count(), 1, "one temporary suffix: {path}");
    }
}

#[test]
fn ctrl_c_during_a_replay_leaves_no_temporary_directory() {
    let dir = case_dir("known-ctrl-c-replay", 0);
    let session = demo_session(&dir);
    // The whole log, so that the replay is still running when it is interrupted.
    std::fs::copy(
        hrc_tests::workspace_root().join("datasets/sessions/demo/session.mcap"),
        session.join("session.mcap"),
    )
    .unwrap();
    let seen = interrupt_once_writing(&dir, &["replay", "demo", "--scheduler", "levels", "-o", "out"]);
    one_suffix(&seen);
    assert_eq!(leftovers(&dir), Vec::<String>::new(), "left after Ctrl-C (seen while running: {seen:?})");
    assert!(!dir.join("out").exists(), "a run directory after Ctrl-C");
}

#[test]
fn ctrl_c_during_a_recording_leaves_no_temporary_file_and_it_had_one_suffix() {
    let dir = case_dir("known-ctrl-c-record", 0);
    let file = crossing_scenario(&dir);
    let text = std::fs::read_to_string(&file).unwrap();
    std::fs::write(&file, replace("duration_s", "60.0")(&text)).unwrap();
    let seen = interrupt_once_writing(&dir, &["record", "sessions/crossing/scenario.toml", "-o", "rec.mcap"]);
    one_suffix(&seen);
    assert_eq!(leftovers(&dir), Vec::<String>::new(), "left after Ctrl-C (seen while running: {seen:?})");
    assert!(!dir.join("rec.mcap").exists(), "a log after Ctrl-C");
}

/// `hrc report` of the fixture's run directory after `edit` changed its `file`.
fn report_of(test: &str, file: &str, edit: impl FnOnce(&str) -> String) -> (Exit, Vec<String>) {
    let dir = case_dir(test, 0);
    let run = fixture::reference_run(&dir);
    let text = std::fs::read_to_string(run.join(file)).unwrap();
    std::fs::write(run.join(file), edit(&text)).unwrap();
    report_case(&dir)
}

/// `summary.json` with `key` set to the JSON text `value`.
fn summary_with(key: &'static str, value: &'static str) -> impl Fn(&str) -> String {
    move |text| {
        let mut v: serde_json::Value = serde_json::from_str(text).unwrap();
        v[key] = serde_json::Value::String("\u{1}".into());
        serde_json::to_string_pretty(&v).unwrap().replace("\"\\u0001\"", value)
    }
}

#[test]
fn report_of_a_timeline_with_a_nan_time_is_refused_and_writes_nothing() {
    let (exit, problems) = report_of("known-report-nan", "timeline.csv", |text| {
        let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
        // The first row: the one that sets the start of the time axis.
        let rest = lines[1].split_once(',').unwrap().1.to_owned();
        lines[1] = format!("NaN,{rest}");
        lines.join("\n") + "\n"
    });
    refused(&exit, &problems, &[&["timeline.csv"], &["t_s", "NaN"]], None);
}

#[test]
fn report_of_a_makespan_negative_or_1e308_is_refused() {
    for (value, test) in [("-1.0", "known-report-makespan-neg"), ("1e308", "known-report-makespan-huge")] {
        let (exit, problems) = report_of(test, "summary.json", summary_with("makespan_s", value));
        refused(&exit, &problems, &[&["summary.json"], &["makespan_s"]], None);
    }
}

#[test]
fn report_of_a_summary_of_another_schema_is_refused() {
    let (exit, problems) =
        report_of("known-report-schema", "summary.json", summary_with("schema", "\"hrc.replay/99\""));
    refused(&exit, &problems, &[&["summary.json"], &["schema", "hrc.replay/99"]], None);
}

#[test]
fn report_of_a_timeline_with_a_foreign_header_or_cut_mid_row_is_refused() {
    let (exit, problems) = report_of("known-report-header", "timeline.csv", |text| {
        let body = text.split_once('\n').unwrap().1;
        format!("when,what,how_much,a,b,c,d,e,f\n{body}")
    });
    refused(&exit, &problems, &[&["timeline.csv"]], None);
    let (exit, problems) = report_of("known-report-cut", "timeline.csv", |text| {
        let end = text.len() - text.lines().last().unwrap().len() / 2 - 1;
        text[..end].to_owned()
    });
    refused(&exit, &problems, &[&["timeline.csv"]], None);
}

/// The demo session with `damage` done to its log, replayed.
fn damaged(test: &str, damage: impl FnOnce(&mut Vec<u8>, &[super::Chunk])) -> (Exit, Vec<String>) {
    let dir = case_dir(test, 0);
    let session = demo_session(&dir);
    let mut bytes = std::fs::read(session.join("session.mcap")).unwrap();
    let chunks = super::chunks(&bytes);
    damage(&mut bytes, &chunks);
    std::fs::write(session.join("session.mcap"), &bytes).unwrap();
    replay_case(&dir, &[], Strictness::SameMaps)
}

#[test]
fn a_bit_flip_in_a_chunk_of_maps_is_reported_by_the_replay() {
    let (exit, problems) = damaged("known-log-flip", |bytes, chunks| {
        let c = chunks.iter().filter(|c| c.maps).nth(1).expect("two chunks of maps");
        bytes[c.at + c.len / 2] ^= 0x10;
    });
    assert!(problems.is_empty(), "{problems:#?}");
    assert_eq!(exit.code(), Some(3), "{}", exit.stderr);
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(fixture::fixture().root.join("known-log-flip/0000/out/summary.json")).unwrap(),
    )
    .unwrap();
    assert!(summary["problems"].as_array().is_some_and(|p| !p.is_empty()), "problems: {}", summary["problems"]);
    assert!(exit.stderr.contains("warning") && exit.stderr.contains("session.mcap"), "{}", exit.stderr);
}

#[test]
fn a_log_whose_chunks_of_maps_are_all_damaged_says_so() {
    let (exit, problems) = damaged("known-log-no-maps", |bytes, chunks| {
        for c in chunks.iter().filter(|c| c.maps) {
            bytes[c.at + c.len / 2] ^= 0x10;
        }
    });
    assert!(problems.is_empty(), "{problems:#?}");
    let said = ["damage", "skipped", "corrupt"].iter().any(|w| exit.stderr.to_lowercase().contains(w));
    assert!(matches!(exit.code(), Some(2 | 3)) && said, "exit {:?}: {}", exit.code(), exit.stderr);
}
