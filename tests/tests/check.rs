//! `hrc check` end to end (issue 11, item 4): the bundled datasets pass; a changed expectation
//! and a metric without data fail, and `--bless` restores the file byte for byte; an invalid
//! expect.toml is refused by file and key; shards merged give the verdicts of one run; the JSON
//! lines and the JUnit report are what CI tools read.

use std::path::{Path, PathBuf};
use std::process::Output;

use hrc_tests::{run, run_in, stderr, stdout, temp_dir, workspace_root};
use serde_json::Value;

fn demo() -> PathBuf {
    workspace_root().join("datasets/sessions/demo")
}

/// A copy of the demo session's files (not its expect.toml) in `dir`.
fn copy_demo(dir: &Path) {
    std::fs::create_dir_all(dir).unwrap();
    for name in ["session.mcap", "cell.toml", "job.toml", "events.toml", "scene.yaml"] {
        std::fs::copy(demo().join(name), dir.join(name)).unwrap();
    }
}

/// A copy of the demo dataset, expect.toml included; returns that file's path.
fn copy_demo_dataset(dir: &Path) -> PathBuf {
    copy_demo(dir);
    let expect = dir.join("expect.toml");
    std::fs::copy(demo().join("expect.toml"), &expect).unwrap();
    expect
}

const REPLAY: &str = "[replay]\nbag = \"session.mcap\"\ncell = \"cell.toml\"\njob = \"job.toml\"\nevents = \"events.toml\"\nscheduler = \"levels\"\n";

fn check(dir: &Path, args: &[&str]) -> Output {
    let mut all = vec!["check", dir.to_str().unwrap()];
    all.extend_from_slice(args);
    run(&all)
}

fn code(o: &Output) -> Option<i32> {
    o.status.code()
}

/// The --json lines, each checked to have exactly the five keys.
fn lines(o: &Output) -> Vec<Value> {
    stdout(o)
        .lines()
        .map(|l| {
            let v: Value = serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}\n{}", stderr(o)));
            let keys: Vec<&str> = v.as_object().expect("an object").keys().map(String::as_str).collect();
            let mut sorted = keys.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, ["actual", "dataset", "expected", "metric", "verdict"], "{l}");
            assert!(["pass", "fail", "warn", "no_data"].contains(&v["verdict"].as_str().unwrap()), "{l}");
            v
        })
        .collect()
}

fn verdict_of<'a>(rows: &'a [Value], metric: &str) -> &'a str {
    rows.iter().find(|r| r["metric"] == metric).unwrap_or_else(|| panic!("no row {metric}"))["verdict"]
        .as_str()
        .unwrap()
}

/// (tests, failures, testcases) of a JUnit report, parsed.
fn junit(path: &Path) -> (usize, usize, Vec<(String, String, bool)>) {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{e}:\n{text}"));
    let suite = doc.root_element();
    assert_eq!(suite.tag_name().name(), "testsuite");
    let n = |a: &str| suite.attribute(a).unwrap().parse::<usize>().unwrap();
    let cases = suite
        .children()
        .filter(|c| c.has_tag_name("testcase"))
        .map(|c| {
            let failed = c.children().any(|f| f.has_tag_name("failure") && f.attribute("message").is_some());
            (c.attribute("classname").unwrap().to_owned(), c.attribute("name").unwrap().to_owned(), failed)
        })
        .collect();
    (n("tests"), n("failures"), cases)
}

#[test]
fn the_bundled_datasets_pass_with_json_lines_of_five_keys_and_a_junit_report() {
    let dir = temp_dir("check-bundled");
    let report = dir.join("report.xml");
    let o = run(&["check", "datasets", "--json", "--junit", report.to_str().unwrap()]);
    assert_eq!(code(&o), Some(0), "{}{}", stdout(&o), stderr(&o));
    let rows = lines(&o);
    assert!(rows.iter().all(|r| r["verdict"] == "pass"), "{}", stdout(&o));
    for dataset in ["datasets/sessions/demo", "datasets/sessions/demo-baseline"] {
        let of: Vec<&Value> = rows.iter().filter(|r| r["dataset"] == dataset).collect();
        assert!(of.len() >= 8, "{dataset}: {} rows", of.len());
        assert!(of.iter().any(|r| r["metric"] == "makespan_s" && r["actual"].is_number()));
    }
    let (tests, failures, cases) = junit(&report);
    assert_eq!((tests, failures, cases.len()), (rows.len(), 0, rows.len()));
    assert_eq!(cases[0].0, rows[0]["dataset"].as_str().unwrap());
    // The table: one line per verdict between the header and the closing line.
    let t = run(&["check"]);
    assert_eq!(code(&t), Some(0), "{}", stderr(&t));
    let text = stdout(&t);
    assert!(text.starts_with("dataset"), "{text}");
    assert!(text.contains(&format!("check: {} passed, 0 failed", rows.len())), "{text}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn filter_keeps_the_datasets_whose_directory_matches() {
    let datasets = |o: &Output| {
        let mut d: Vec<String> = lines(o).iter().map(|r| r["dataset"].as_str().unwrap().to_owned()).collect();
        d.dedup();
        d
    };
    // * crosses directories; a relative path to DIR matches exactly.
    let o = run(&["check", "datasets", "--filter", "*baseline*", "--jobs", "1", "--json"]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    assert_eq!(datasets(&o), ["datasets/sessions/demo-baseline"]);
    let o = run(&["check", "datasets", "--filter", "sessions/demo", "--json"]);
    assert_eq!(datasets(&o), ["datasets/sessions/demo"]);
    let none = run(&["check", "datasets", "--filter", "nothing-like-this"]);
    assert_eq!(code(&none), Some(2));
    assert!(stderr(&none).contains("matches none"), "{}", stderr(&none));
}

#[test]
fn a_changed_expectation_fails_and_bless_restores_the_file_with_its_tolerances() {
    let dir = temp_dir("check-changed");
    let expect = copy_demo_dataset(&dir.join("demo"));
    let original = std::fs::read_to_string(&expect).unwrap();
    assert!(
        original.contains("eq = 35.0\nabs_tol = 0.01\n") && original.contains("eq = 6.421999999999515\nabs_tol = 0.05")
    );
    let changed = original
        .replace("eq = 35.0\nabs_tol = 0.01\n", "eq = 36.0\nabs_tol = 0.01\n")
        .replace("eq = 6.421999999999515\nabs_tol = 0.05", "eq = 9.0\nabs_tol = 0.05");
    std::fs::write(&expect, &changed).unwrap();

    let report = dir.join("report.xml");
    let o = check(&dir, &["--json", "--junit", report.to_str().unwrap()]);
    assert_eq!(code(&o), Some(1), "{}", stderr(&o));
    let rows = lines(&o);
    assert_eq!(verdict_of(&rows, "makespan_s"), "fail");
    assert_eq!(verdict_of(&rows, "safety.stop_s"), "fail");
    assert_eq!(rows.iter().filter(|r| r["verdict"] == "pass").count(), rows.len() - 2);
    let (tests, failures, cases) = junit(&report);
    assert_eq!((tests, failures), (rows.len(), 2));
    let failed: Vec<&str> = cases.iter().filter(|c| c.2).map(|c| c.1.as_str()).collect();
    assert_eq!(failed, ["makespan_s", "safety.stop_s"]);
    // The table says which, and the closing line counts.
    let t = check(&dir, &[]);
    assert_eq!(code(&t), Some(1));
    assert!(stdout(&t).contains(&format!("check: {} passed, 2 failed", rows.len() - 2)), "{}", stdout(&t));

    // Bless: the run's values come back, and with them the original file, tolerances,
    // comments and all.
    let b = check(&dir, &["--bless"]);
    assert_eq!(code(&b), Some(0), "{}{}", stdout(&b), stderr(&b));
    let diff = stdout(&b);
    assert!(
        diff.contains("-eq = 36.0\n+eq = 35.0\n") && diff.contains("-eq = 9.0\n+eq = 6.421999999999515\n"),
        "{diff}"
    );
    assert_eq!(std::fs::read_to_string(&expect).unwrap(), original);
    let again = check(&dir, &["--json"]);
    assert_eq!(code(&again), Some(0), "{}", stderr(&again));
    assert!(lines(&again).iter().all(|r| r["verdict"] == "pass"));
    // Nothing left to bless: the file is not touched.
    let idle = check(&dir, &["--bless", "--json"]);
    assert_eq!(code(&idle), Some(0));
    assert!(stderr(&idle).contains("blessed 0 values"), "{}", stderr(&idle));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_metric_without_data_fails_missing_or_null_and_warns_when_optional() {
    let dir = temp_dir("check-no-data");
    // A metric that does not exist.
    let missing = dir.join("missing");
    copy_demo(&missing);
    std::fs::write(
        missing.join("expect.toml"),
        format!(
            "{REPLAY}[[expect]]\nmetric = \"makespan_s\"\neq = 35.0\nabs_tol = 0.01\n\
             [[expect]]\nmetric = \"safety.no_such_figure\"\neq = 0\n\
             [[expect]]\nmetric = \"reschedules.5.at_s\"\nge = 0\noptional = true\n"
        ),
    )
    .unwrap();
    let o = check(&missing, &["--json"]);
    assert_eq!(code(&o), Some(1), "{}", stderr(&o));
    let rows = lines(&o);
    assert_eq!(verdict_of(&rows, "makespan_s"), "pass");
    assert_eq!(verdict_of(&rows, "safety.no_such_figure"), "no_data");
    assert_eq!(verdict_of(&rows, "reschedules.5.at_s"), "warn");
    assert!(rows.iter().filter(|r| r["verdict"] != "pass").all(|r| r["actual"].is_null()));
    assert!(stderr(&o).contains("no key \"no_such_figure\" in safety"), "{}", stderr(&o));
    // Bless cannot make data appear: still a failure, the entry untouched.
    let before = std::fs::read_to_string(missing.join("expect.toml")).unwrap();
    let b = check(&missing, &["--bless"]);
    assert_eq!(code(&b), Some(1));
    assert_eq!(std::fs::read_to_string(missing.join("expect.toml")).unwrap(), before);

    // A null metric: nobody in the cell, so no closest distance.
    let nobody = dir.join("nobody");
    std::fs::create_dir_all(&nobody).unwrap();
    let bag = nobody.join("session.mcap");
    let s = run(&[
        "synth",
        bag.to_str().unwrap(),
        "--duration-s",
        "30",
        "--joint-rate-hz",
        "50",
        "--human-near-m",
        "40",
        "--human-far-m",
        "50",
    ]);
    assert_eq!(code(&s), Some(0), "{}", stderr(&s));
    for name in ["cell.toml", "job.toml", "scene.yaml"] {
        std::fs::copy(demo().join(name), nobody.join(name)).unwrap();
    }
    let expect = REPLAY.replace("events = \"events.toml\"\n", "")
        + "[[expect]]\nmetric = \"safety.min_distance_m\"\nge = 0.0\n[[expect]]\nmetric = \"unfinished.len\"\neq = 0\n";
    std::fs::write(nobody.join("expect.toml"), expect).unwrap();
    let o = check(&nobody, &["--json"]);
    assert_eq!(code(&o), Some(1), "{}", stderr(&o));
    let rows = lines(&o);
    assert_eq!(verdict_of(&rows, "safety.min_distance_m"), "no_data");
    assert_eq!(verdict_of(&rows, "unfinished.len"), "pass");
    assert!(stderr(&o).contains("safety.min_distance_m is null"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_invalid_expect_toml_exits_2_naming_the_file_and_the_key() {
    let dir = temp_dir("check-invalid");
    let d = dir.join("demo");
    copy_demo(&d);
    let expect = d.join("expect.toml");
    let cases: [(String, &str); 6] = [
        (
            format!(
                "{REPLAY}[[expect]]\nmetric = \"makespan_s\"\neq = 35.0\n[[expect]]\nmetric = \"a\"\neq = 1\nabs_tol = \"x\"\n"
            ),
            "expect[1].abs_tol",
        ),
        (format!("{REPLAY}[[expect]]\nmetric = \"makespan_s\"\nequals = 35.0\n"), "expect[0].equals"),
        (format!("{REPLAY}[[expect]]\nmetric = \"makespan_s\"\n"), "expect[0].eq"),
        (REPLAY.replace("session.mcap", "nothing.mcap") + "[[expect]]\nmetric = \"a\"\neq = 1\n", "replay.bag"),
        (REPLAY.replace("levels", "fifo") + "[[expect]]\nmetric = \"a\"\neq = 1\n", "replay.scheduler"),
        (REPLAY.to_owned(), "expect"),
    ];
    for (text, key) in &cases {
        std::fs::write(&expect, text).unwrap();
        let o = check(&dir, &["--json"]);
        let e = stderr(&o);
        assert_eq!(code(&o), Some(2), "{key}: {e}");
        assert!(e.contains(&format!("{}: {key}: ", expect.display())), "{key}: {e}");
        assert!(stdout(&o).is_empty(), "nothing ran: {}", stdout(&o));
    }
    // A cell override the cell does not take is the cell's error, named by its file and key.
    std::fs::write(
        &expect,
        REPLAY.to_owned() + "set = [\"safety.no_such_key=1\"]\n[[expect]]\nmetric = \"a\"\neq = 1\n",
    )
    .unwrap();
    let o = check(&dir, &[]);
    assert_eq!(code(&o), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("cell.toml"), "{}", stderr(&o));
    // Usage: a directory without datasets, a bad shard.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    assert_eq!(code(&check(&empty, &[])), Some(2));
    assert_eq!(code(&run(&["check", "--shard", "3/2"])), Some(2));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn two_shards_merged_give_the_verdicts_and_exit_code_of_one_run() {
    let dir = temp_dir("check-shards");
    let sets = dir.join("sets");
    copy_demo_dataset(&sets.join("a"));
    // b: the baseline on a's files, one expectation off.
    std::fs::create_dir_all(sets.join("b")).unwrap();
    let baseline = std::fs::read_to_string(workspace_root().join("datasets/sessions/demo-baseline/expect.toml"))
        .unwrap()
        .replace("../demo/", "../a/")
        .replace("eq = 35.0\n", "eq = 34.0\n");
    std::fs::write(sets.join("b/expect.toml"), baseline).unwrap();
    // c: a with an override, checked on figures it keeps.
    copy_demo(&sets.join("c"));
    std::fs::write(
        sets.join("c/expect.toml"),
        REPLAY.to_owned()
            + "set = [\"plan.horizon_steps=10\"]\n[[expect]]\nmetric = \"unfinished.len\"\neq = 0\n\
               [[expect]]\nmetric = \"safety.violations.outside_give_ups\"\neq = 0\n",
    )
    .unwrap();

    let s = sets.to_str().unwrap();
    let whole = run_in(Some(&dir), &["check", s, "--json"]);
    assert_eq!(code(&whole), Some(1), "{}", stderr(&whole));
    let rows = lines(&whole);
    let datasets: Vec<&str> = rows.iter().map(|r| r["dataset"].as_str().unwrap()).collect();
    assert_eq!(datasets.first(), Some(&format!("{s}/a").as_str()));
    assert_eq!(datasets.last(), Some(&format!("{s}/c").as_str()));
    assert_eq!(rows.iter().filter(|r| r["verdict"] == "fail").count(), 1);

    let mut shard_files = Vec::new();
    for i in 1..=2 {
        let o = run_in(Some(&dir), &["check", s, "--shard", &format!("{i}/2"), "--json"]);
        let path = dir.join(format!("shard-{i}.jsonl"));
        std::fs::write(&path, &o.stdout).unwrap();
        shard_files.push(path);
        // Round robin: a and c in shard 1, b in shard 2.
        let mine: Vec<String> =
            lines(&o).iter().map(|r| r["dataset"].as_str().unwrap().rsplit('/').next().unwrap().to_owned()).collect();
        let mut names = mine.clone();
        names.dedup();
        assert_eq!(names, if i == 1 { ["a", "c"].as_slice() } else { ["b"].as_slice() });
        assert_eq!(code(&o), Some(if i == 1 { 0 } else { 1 }));
    }
    // Merged in either order: the lines, table and exit code of the whole run.
    let (f1, f2) = (shard_files[0].to_str().unwrap(), shard_files[1].to_str().unwrap());
    let merged = run_in(Some(&dir), &["check", "--merge", f2, f1, "--json"]);
    assert_eq!(code(&merged), Some(1), "{}", stderr(&merged));
    assert_eq!(stdout(&merged), stdout(&whole));
    let table = run_in(Some(&dir), &["check", s]);
    let merged_table = run_in(Some(&dir), &["check", "--merge", f1, f2]);
    assert_eq!(stdout(&merged_table), stdout(&table));
    assert_eq!(code(&merged_table), Some(1));
    // A JUnit report from the merge counts the whole.
    let report = dir.join("merged.xml");
    run_in(Some(&dir), &["check", "--merge", f1, f2, "--junit", report.to_str().unwrap()]);
    let (tests, failures, _) = junit(&report);
    assert_eq!((tests, failures), (rows.len(), 1));
    // Overlapping shards and lines that are not verdicts are refused.
    assert_eq!(code(&run_in(Some(&dir), &["check", "--merge", f1, f1])), Some(2));
    let bad = dir.join("bad.jsonl");
    std::fs::write(&bad, "{\"dataset\":\"x\",\"metric\":\"m\",\"verdict\":\"pass\"}\n").unwrap();
    let o = run_in(Some(&dir), &["check", "--merge", bad.to_str().unwrap()]);
    assert_eq!(code(&o), Some(2));
    assert!(stderr(&o).contains("bad.jsonl:1"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_damaged_log_that_passes_exits_3() {
    let dir = temp_dir("check-gaps");
    let d = dir.join("demo");
    copy_demo(&d);
    let bag = d.join("session.mcap");
    let bytes = std::fs::read(&bag).unwrap();
    std::fs::write(&bag, &bytes[..bytes.len() / 2]).unwrap();
    std::fs::write(
        d.join("expect.toml"),
        REPLAY.to_owned() + "[[expect]]\nmetric = \"safety.violations.outside_give_ups\"\neq = 0\n",
    )
    .unwrap();
    let o = check(&dir, &["--json"]);
    assert_eq!(code(&o), Some(3), "{}", stderr(&o));
    let rows = lines(&o);
    assert_eq!(verdict_of(&rows, "safety.violations.outside_give_ups"), "pass");
    let gaps = rows.iter().find(|r| r["metric"] == "problems").expect("a data-gaps row");
    assert_eq!(gaps["verdict"], "warn");
    assert!(!gaps["actual"].as_array().unwrap().is_empty());
    // The merge of that output keeps the exit code.
    let f = dir.join("gaps.jsonl");
    std::fs::write(&f, &o.stdout).unwrap();
    assert_eq!(code(&run(&["check", "--merge", f.to_str().unwrap()])), Some(3));
    std::fs::remove_dir_all(&dir).unwrap();
}
