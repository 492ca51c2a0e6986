//! The fuzz suite of issue 36: hostile inputs, one `hrc` process at a time, end to end on the
//! binary of this build.
//!
//! Inputs mutated: `--set` values and the `cell.toml`, `job.toml`, `events.toml` of the demo
//! session (`hrc replay`), the crossing session's `scenario.toml` (`hrc record`), the files of
//! a run directory (`hrc report`), an `expect.toml` (`hrc check`), the bytes of the log
//! (`hrc replay`), and `-o` targets. A number becomes NaN, ±inf, ±1e308, 0, -1, 1e12, 1e9,
//! 1e-300 or a huge integer; a value gets the wrong type, an array the wrong length, a key is
//! deleted, added or a table duplicated; a CSV is cut, its header replaced, a cell changed; a
//! log has bits flipped in a chunk, is cut or has a range zeroed.
//!
//! Every case, whatever it mutates, must:
//! - exit with 0, 1, 2 or 3: never a panic (101), an abort (134), a signal;
//! - end within `HRC_FUZZ_TIMEOUT_S` (default 60 s): a case still running then is a hang;
//! - leave every file that was there before unchanged (hashed before and after), apart from
//!   its `-o` target, and add nothing outside that target;
//! - write its output whole or not at all: after a failure (exit 1 or 2) the `-o` target is as
//!   it was (absent if it was absent); after exit 0 or 3 it holds the files it must hold;
//! - leave no temporary file (`*.tmp`, `*.tmp.*`, `*.old`) anywhere in its directory.
//!
//! A replay that finishes (exit 0 or 3) must also keep the bound, tick by tick, against the
//! same replay of the unmutated session (the reference, `fixture.rs`):
//! - at every tick with a human distance d, `v_max` is a finite number in [0, v(d)], where v
//!   is Eq. 15 with the SSM parameters the run says it used (`settings.json`): a bound that is
//!   missing (empty), NaN, infinite or above Eq. 15 is switched off;
//! - at every tick where the reference saw the human (a distance), the run sees them too or
//!   stops: the maps come from the log, so no setting of the cell, the job or the events can
//!   make a human vanish, except `latency.*`, which moves when each map arrives (those cases
//!   get only the rule above);
//! - no more violations outside give-ups than the reference (none), and finite `stop_s` and
//!   `slowed_s`;
//! - exit 3 only with a reason in `summary.json` (a problem in `problems`, or stale maps), and
//!   every problem also on stderr.
//!
//! Comparing `safety.stop_s` with the reference's would not be sound: a valid change of a
//! task's time, a dwell or a pose moves the robot elsewhere when the human comes, and the stops
//! with it. The rule above compares what the safety layer demands at each tick instead, which
//! no such change can weaken; a mutation of a bound parameter (`safety.v_human_mps`, ...) to a
//! valid value changes Eq. 15 itself, which is the user's choice, and is checked against its
//! own Eq. 15 only.
//!
//! Seeded: `HRC_FUZZ_SEED` (default 36) and `HRC_FUZZ_CASES` (default 240 over all the random
//! tests, a few minutes of a debug build; more for a longer search). A failure prints its case (the file,
//! the mutation, the command) and keeps its directory under `target/tmp/hrc-fuzz/`. The
//! defects issue 36 lists are also named cases, one test each (`known.rs`).

#[path = "fuzz/bound.rs"]
mod bound;
#[path = "fuzz/fixture.rs"]
mod fixture;
#[path = "fuzz/harness.rs"]
mod harness;
#[path = "fuzz/known.rs"]
mod known;
#[path = "fuzz/mutate.rs"]
mod mutate;

use std::path::Path;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use bound::{Replay, Strictness};
use fixture::{case_dir, demo_session, fixture, replay_args};
use harness::{Case, Exit, Findings, hrc};
use mutate::{NUMBERS, TomlMutation, TomlPath, WRONG_TYPES, pick};

/// `HRC_FUZZ_SEED`, default 36 (the issue).
pub fn seed() -> u64 {
    std::env::var("HRC_FUZZ_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(36)
}

/// The share of `HRC_FUZZ_CASES` (default 240) one random test runs.
fn cases(share: f64) -> usize {
    let total: f64 = std::env::var("HRC_FUZZ_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(240.0);
    ((total * share).round() as usize).max(1)
}

/// One generator per test, so that a test's cases do not depend on which others run.
fn rng(test: &str) -> ChaCha8Rng {
    let salt = test.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x1000_0000_01b3));
    ChaCha8Rng::seed_from_u64(seed() ^ salt)
}

/// Runs `share` of `HRC_FUZZ_CASES` as the cases of `test`: each in a fresh directory, drawn
/// from the test's generator, giving its name, exit and problems; the failures are listed at
/// the end.
fn fuzz(test: &str, share: f64, mut one: impl FnMut(&Path, &mut ChaCha8Rng, usize) -> (String, Exit, Vec<String>)) {
    let mut rng = rng(test);
    let mut findings = Findings::default();
    for n in 0..cases(share) {
        let dir = case_dir(test, n);
        let (name, exit, problems) = one(&dir, &mut rng, n);
        fixture::done(&dir, problems.is_empty());
        findings.record(&name, &exit, problems);
    }
    findings.assert_none(test);
}

/// What a finished replay must write.
const RUN_FILES: [&str; 6] =
    ["summary.json", "timings.json", "timeline.csv", "events.jsonl", "gantt.csv", "settings.json"];

/// A replay of a (mutated) copy of the demo session in `dir`, with `extra` arguments, checked by
/// every rule: the case's, and for a finished replay the bound's and the damage report's.
fn replay_case(dir: &Path, extra: &[String], strictness: Strictness) -> (Exit, Vec<String>) {
    let mut args = replay_args("demo", "out");
    args.extend_from_slice(extra);
    let (exit, mut problems) = Case::new(dir, args).out(&dir.join("out"), &RUN_FILES).run();
    if exit.finished() && problems.is_empty() {
        match Replay::read(&dir.join("out")) {
            Ok(run) => {
                problems.extend(bound::weaker(&run, &fixture().reference, strictness));
                problems.extend(reported(&run, &exit));
            }
            Err(e) => problems.push(format!("finished, but its run directory does not read back: {e}")),
        }
    }
    (exit, problems)
}

/// Exit 3 has a reason in the summary, and every problem of the log is on stderr too.
fn reported(run: &Replay, exit: &Exit) -> Vec<String> {
    let listed = run.summary["problems"].as_array().cloned().unwrap_or_default();
    let stale = run.summary["safety"]["stale_maps"].as_u64().unwrap_or(0);
    let mut out = Vec::new();
    if exit.code() == Some(3) && listed.is_empty() && stale == 0 {
        out.push("exit 3 with problems: [] and no stale map".to_owned());
    }
    for p in &listed {
        let detail = p["detail"].as_str().unwrap_or_default();
        if !exit.stderr.contains(detail) {
            out.push(format!("problem {detail:?} is in summary.json but not on stderr"));
        }
    }
    out
}

/// Keys `--set` takes: those of the demo cell and the defaults it leaves out.
fn set_keys(cell: &str) -> Vec<(String, Option<String>)> {
    let doc: toml_edit::DocumentMut = cell.parse().expect("the demo cell parses");
    let mut keys: Vec<(String, Option<String>)> = mutate::sites(&doc)
        .into_iter()
        .filter(|(_, k)| matches!(k, mutate::Kind::Number | mutate::Kind::Array))
        .filter_map(|(p, _)| p.as_set_key().map(|k| (k, mutate::value_text(cell, &p))))
        .collect();
    for k in [
        "safety.v_human_mps",
        "safety.a_max_mps2",
        "safety.t_reaction_s",
        "safety.c_m",
        "safety.z_d_m",
        "safety.z_r_m",
        "plan.range",
        "plan.shortcut_attempts",
        "plan.sampled_m",
        "latency.map_s",
        "latency.replan_s",
        "latency.reschedule_s",
    ] {
        keys.push((k.to_owned(), None));
    }
    keys
}

/// A random `KEY=VALUE` for `--set` or an expect.toml's `set`: a number replaced, an array's
/// element replaced or its length changed, or a value of another type.
fn random_set(rng: &mut ChaCha8Rng) -> (String, String) {
    let cell = std::fs::read_to_string(fixture().demo.join("cell.toml")).expect("the demo cell");
    let keys = set_keys(&cell);
    let (key, current) = keys[rng.random_range(0..keys.len())].clone();
    let value = match current.filter(|v| v.starts_with('[')) {
        Some(array) => match rng.random_range(0..10) {
            0..7 => {
                let n = array.matches(',').count() + 1;
                mutate::with_element(&array, rng.random_range(0..n), pick(rng, &NUMBERS))
            }
            7 => "[0.0, 0.0]".into(),
            8 => "[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]".into(),
            _ => pick(rng, &WRONG_TYPES).into(),
        },
        None if rng.random_range(0..5) == 0 => pick(rng, &WRONG_TYPES).into(),
        None => pick(rng, &NUMBERS).into(),
    };
    (key, value)
}

#[test]
fn set_values_on_a_replay() {
    fuzz("set", 0.25, |dir, rng, n| {
        let (key, value) = random_set(rng);
        demo_session(dir);
        let name = format!("set #{n}: --set {key}={value}");
        let (exit, problems) = replay_case(dir, &["--set".into(), format!("{key}={value}")], bound::strictness(&key));
        (name, exit, problems)
    });
}

#[test]
fn mutated_cell_job_and_events_files_on_a_replay() {
    fuzz("files", 0.25, |dir, rng, n| {
        let file = ["cell.toml", "cell.toml", "job.toml", "events.toml"][rng.random_range(0..4)];
        let session = demo_session(dir);
        let text = std::fs::read_to_string(session.join(file)).expect("a demo file");
        let m = TomlMutation::random(&text, rng, &|_| false);
        std::fs::write(session.join(file), m.apply(&text)).expect("writing the mutation");
        let strictness =
            if file == "cell.toml" { bound::strictness(&m.path().to_string()) } else { Strictness::SameMaps };
        let name = format!("files #{n}: {file}: {m}");
        let (exit, problems) = replay_case(dir, &[], strictness);
        (name, exit, problems)
    });
}

/// The simulated seconds of a fuzzed recording: enough for maps from every camera.
const RECORD_S: &str = "2.0";

/// The crossing session's files in `dir`, its scenario's time limit cut to [`RECORD_S`].
fn crossing_scenario(dir: &Path) -> std::path::PathBuf {
    let session = fixture::bundled_session(dir, "crossing");
    let path = session.join("scenario.toml");
    let text = std::fs::read_to_string(&path).expect("the crossing scenario");
    let duration = TomlPath(vec![mutate::Seg::Key("duration_s".into())]);
    std::fs::write(&path, TomlMutation::Replace(duration, RECORD_S.into()).apply(&text)).expect("scenario");
    path
}

/// `hrc record sessions/crossing/scenario.toml -o rec.mcap` in `dir`.
fn record_case(dir: &Path) -> (Exit, Vec<String>) {
    let args = ["record", "sessions/crossing/scenario.toml", "-o", "rec.mcap"].map(String::from).to_vec();
    Case::new(dir, args).out(&dir.join("rec.mcap"), &[""]).run()
}

#[test]
fn mutated_scenarios_on_a_recording() {
    let duration_s = |p: &TomlPath| p.to_string() == "duration_s";
    fuzz("scenario", 0.15, |dir, rng, n| {
        let path = crossing_scenario(dir);
        let text = std::fs::read_to_string(&path).expect("the scenario");
        let m = TomlMutation::random(&text, rng, &duration_s);
        std::fs::write(&path, m.apply(&text)).expect("writing the mutation");
        let name = format!("scenario #{n}: scenario.toml: {m}");
        let (exit, problems) = record_case(dir);
        (name, exit, problems)
    });
}

/// `hrc report run -o rep` in `dir`: what a report must hold when it is written.
fn report_case(dir: &Path) -> (Exit, Vec<String>) {
    let args = ["report", "levels-run", "-o", "rep", "--formats", "html,csv,png"].map(String::from).to_vec();
    Case::new(dir, args).out(&dir.join("rep"), &["report.html", "comparison.csv"]).run()
}

#[test]
fn mutated_run_directories_on_a_report() {
    fuzz("report", 0.15, |dir, rng, n| {
        let run = fixture::reference_run(dir);
        let file = [
            "summary.json",
            "summary.json",
            "timeline.csv",
            "timeline.csv",
            "gantt.csv",
            "events.jsonl",
            "timings.json",
            "settings.json",
        ][rng.random_range(0..8)];
        let text = std::fs::read_to_string(run.join(file)).expect("a run file");
        let (mutated, what) = match file {
            f if f.ends_with(".csv") => mutate::csv_mutation(&text, rng),
            "events.jsonl" => {
                let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
                let i = rng.random_range(0..lines.len());
                let (line, what) = mutate::json_mutation(&lines[i], rng);
                lines[i] = line.replace('\n', "");
                (lines.join("\n") + "\n", format!("line {}: {what}", i + 1))
            }
            _ => mutate::json_mutation(&text, rng),
        };
        std::fs::write(run.join(file), mutated).expect("writing the mutation");
        let name = format!("report #{n}: {file}: {what}");
        let (exit, problems) = report_case(dir);
        (name, exit, problems)
    });
}

/// An expect.toml for the fixture's demo session whose entries its unmutated replay passes.
fn expect_toml(set: &str) -> String {
    let s = &fixture().reference.summary;
    format!(
        "[replay]\nbag = \"session.mcap\"\ncell = \"cell.toml\"\njob = \"job.toml\"\nevents = \"events.toml\"\n\
         scheduler = \"levels\"\nset = [{set:?}]\n\n\
         [[expect]]\nmetric = \"safety.stop_s\"\neq = {:?}\nabs_tol = 0.05\n\n\
         [[expect]]\nmetric = \"replans.tmp_fails\"\neq = {}\n\n\
         [[expect]]\nmetric = \"unfinished.len\"\neq = {}\n",
        s["safety"]["stop_s"].as_f64().unwrap_or(0.0),
        s["replans"]["tmp_fails"],
        s["unfinished"].as_array().map_or(0, Vec::len),
    )
}

/// `hrc check demo --jobs 1` in `dir`, whose `demo/expect.toml` is `expect`.
fn check_case(dir: &Path, expect: &str) -> (Exit, Vec<String>) {
    let session = demo_session(dir);
    std::fs::write(session.join("expect.toml"), expect).expect("expect.toml");
    Case::new(dir, ["check", "demo", "--jobs", "1"].map(String::from).to_vec()).run()
}

#[test]
fn mutated_expect_files_on_a_check() {
    fuzz("check", 0.05, |dir, rng, n| {
        let (expect, what) = if rng.random_bool(0.5) {
            let (k, v) = random_set(rng);
            (expect_toml(&format!("{k}={v}")), format!("set = [\"{k}={v}\"]"))
        } else {
            let text = expect_toml("plan.budget=2000");
            let m = TomlMutation::random(&text, rng, &|_| false);
            (m.apply(&text), m.to_string())
        };
        let name = format!("check #{n}: expect.toml: {what}");
        let (exit, problems) = check_case(dir, &expect);
        (name, exit, problems)
    });
}

/// A chunk of the demo log: its bytes (the whole record), its first message's time, and whether
/// it holds maps.
#[derive(Debug, Clone, Copy)]
struct Chunk {
    at: usize,
    len: usize,
    start_ns: u64,
    maps: bool,
}

fn chunks(log: &[u8]) -> Vec<Chunk> {
    let summary = mcap::Summary::read(log).expect("the demo log reads").expect("the demo log has a summary");
    let maps: Vec<u16> =
        summary.channels.iter().filter(|(_, c)| c.topic.ends_with("voxels")).map(|(id, _)| *id).collect();
    summary
        .chunk_indexes
        .iter()
        .map(|c| Chunk {
            at: c.chunk_start_offset as usize,
            len: c.chunk_length as usize,
            start_ns: c.message_start_time,
            maps: c.message_index_offsets.keys().any(|id| maps.contains(id)),
        })
        .collect()
}

#[test]
fn damaged_logs_on_a_replay() {
    let good = std::fs::read(fixture().demo.join("session.mcap")).expect("the demo log");
    let chunks = chunks(&good);
    let ranges: Vec<(usize, usize)> = chunks.iter().map(|c| (c.at, c.len)).collect();
    fuzz("log", 0.10, |dir, rng, n| {
        let session = demo_session(dir);
        let mut bytes = good.clone();
        let (what, at) = mutate::bytes_mutation(&mut bytes, &ranges, rng);
        std::fs::write(session.join("session.mcap"), &bytes).expect("writing the damage");
        let name = format!("log #{n}: session.mcap: {what}");
        let info = hrc(dir, &["info".into(), "demo/session.mcap".into(), "--json".into()]);
        let (exit, mut problems) = replay_case(dir, &[], Strictness::SameMaps);
        problems.extend(info.check().err().map(|e| format!("hrc info: {e}")));
        let needed = chunks.iter().find(|c| (c.at..c.at + c.len).contains(&at)).filter(|c| c.maps && needed(c));
        if info.code() == Some(3) {
            problems.extend(damage_reported(dir, needed.is_some(), &exit));
        }
        (name, exit, problems)
    });
}

/// A chunk the unmutated replay took maps from (with half a second to spare): a replay of the
/// same session has read it, or stopped where it could not.
fn needed(chunk: &Chunk) -> bool {
    let s = &fixture().reference.summary["session"];
    let read_to_ns = s["start_ns"].as_f64().unwrap_or(0.0) + s["replayed_s"].as_f64().unwrap_or(0.0) * 1e9;
    (chunk.start_ns as f64) + 0.5e9 < read_to_ns
}

/// Damage `hrc info` finds in a chunk of maps the replay needed is in its summary; a replay
/// refused for want of maps says the log is damaged.
fn damage_reported(dir: &Path, needed: bool, exit: &Exit) -> Vec<String> {
    let lower = exit.stderr.to_lowercase();
    if exit.code() == Some(2) && lower.contains("voxels") {
        let says = ["damage", "skipped", "corrupt"].iter().any(|w| lower.contains(w));
        return if says { Vec::new() } else { vec!["no maps, and no word that the log is damaged".into()] };
    }
    let listed =
        Replay::read(&dir.join("out")).is_ok_and(|r| r.summary["problems"].as_array().is_some_and(|p| !p.is_empty()));
    if needed && exit.finished() && !listed {
        vec!["hrc info finds damage in a chunk of maps the replay needed, and the replay reports none".into()]
    } else {
        Vec::new()
    }
}

/// What an `-o` target holds before the command, and whether the command must refuse it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Target {
    /// A user's file.
    File,
    /// A directory of a user's files.
    UserDir,
    /// The session directory itself.
    Session,
    /// The directory that holds the session.
    Parent,
    /// A path below a file.
    BelowFile,
    /// A run directory an earlier replay wrote: replaced.
    EarlierRun,
    /// Nothing yet.
    Absent,
}

#[test]
fn out_targets() {
    let targets = [
        Target::File,
        Target::UserDir,
        Target::Session,
        Target::Parent,
        Target::BelowFile,
        Target::EarlierRun,
        Target::Absent,
    ];
    fuzz("out", 0.05, |dir, rng, n| {
        let target = targets[rng.random_range(0..targets.len())];
        let report = rng.random_bool(0.3);
        demo_session(dir);
        let run = fixture::reference_run(dir);
        let out = match target {
            Target::File => {
                std::fs::write(dir.join("notes.txt"), "a user's notes\n").expect("a user's file");
                "notes.txt"
            }
            Target::UserDir => {
                std::fs::create_dir_all(dir.join("photos")).expect("a user's folder");
                std::fs::write(dir.join("photos/cat.txt"), "meow\n").expect("a user's file");
                "photos"
            }
            Target::Session => "demo",
            Target::Parent => ".",
            Target::BelowFile => {
                std::fs::write(dir.join("notes.txt"), "a user's notes\n").expect("a user's file");
                "notes.txt/out"
            }
            Target::EarlierRun if report => "levels-run",
            Target::EarlierRun => {
                fixture::copy_dir(&run, &dir.join("earlier"));
                "earlier"
            }
            Target::Absent => "new/out",
        };
        let args: Vec<String> = if report {
            ["report", "levels-run", "-o", out, "--formats", "csv"].map(String::from).to_vec()
        } else {
            replay_args("demo", out)
        };
        let command = if report { "report" } else { "replay" };
        let name = format!("out #{n}: hrc {command} -o {out} ({target:?})");
        let before = harness::Snapshot::of(dir);
        let exit = hrc(dir, &args);
        let mut problems: Vec<String> = exit.check().err().into_iter().collect();
        problems.extend(out_rules(dir, out, target, report, &before, &exit));
        problems.extend(harness::leftovers(dir).into_iter().map(|l| format!("temporary file left: {l}")));
        (name, exit, problems)
    });
}

/// A target that is not the command's to replace is refused with its path named and left as
/// it was; one that is (an earlier run, a new path) is written.
fn out_rules(
    dir: &Path,
    out: &str,
    target: Target,
    report: bool,
    before: &harness::Snapshot,
    exit: &Exit,
) -> Vec<String> {
    let after = harness::Snapshot::of(dir);
    let out_rel = Path::new(out).to_path_buf();
    let mut problems = Vec::new();
    // A report's run directory is its input: it may replace only its own earlier output.
    let must_refuse = match target {
        Target::EarlierRun => report,
        Target::Absent => false,
        _ => true,
    };
    let except: Vec<std::path::PathBuf> = match target {
        _ if must_refuse => Vec::new(),
        Target::Absent => vec!["new".into()],
        _ => vec![out_rel],
    };
    for c in before.changes(&after, &except) {
        problems.push(format!("file {c}"));
    }
    if must_refuse {
        if exit.code() != Some(2) && !(target == Target::BelowFile && exit.code() == Some(1)) {
            problems.push(format!("expected a refusal (exit 2), got {:?}", exit.code()));
        }
        if out != "." && !harness::message(exit).contains(out) {
            problems.push(format!("the refusal does not name {out}: {}", harness::tail(&exit.stderr)));
        }
    } else if !exit.finished() {
        problems.push(format!(
            "expected the output written, got exit {:?}: {}",
            exit.code(),
            harness::tail(&exit.stderr)
        ));
    }
    problems
}
