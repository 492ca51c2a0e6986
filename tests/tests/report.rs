//! `hrc report` end to end (issue 12): the demo session replayed with both schedulers and
//! `--report`, its tables checked against the runs' `summary.json`, its figures against a
//! second rendering, its page in headless Chromium; and the errors of bad input.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use hrc_tests::{json, run, stderr, stdout, temp_dir};
use polars::prelude::*;
use serde_json::Value;

/// `hrc replay datasets/sessions/demo --report` once for every test here: the run directory
/// (levels/ and baseline/) with its report/.
fn demo_run() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        // Shared by every test here until the process ends, which drops no static: kept.
        let dir = temp_dir("report-demo").keep().join("demo");
        let out = run(&["replay", "datasets/sessions/demo", "-o", dir.to_str().unwrap(), "--report"]);
        assert!(out.status.success(), "replay --report failed:\n{}", stderr(&out));
        dir
    })
}

fn summary(run_dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(run_dir.join("summary.json")).unwrap()).unwrap()
}

fn read_csv(path: &Path, schema: Option<SchemaRef>) -> DataFrame {
    CsvReadOptions::default()
        .with_has_header(true)
        .with_schema(schema)
        .try_into_reader_with_file_path(Some(path.to_path_buf()))
        .and_then(|r| r.finish())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn read_parquet(path: &Path) -> DataFrame {
    ParquetReader::new(std::fs::File::open(path).unwrap()).finish().unwrap()
}

/// A number of the comparison table, by run and column (null: `None`).
fn figure(df: &DataFrame, row: usize, column: &str) -> Option<f64> {
    let c = df.column(column).unwrap_or_else(|_| panic!("no column {column}"));
    c.cast(&DataType::Float64).unwrap().f64().unwrap().get(row)
}

#[test]
fn comparison_figures_are_the_summaries() {
    let dir = demo_run();
    let df = read_parquet(&dir.join("report/comparison.parquet"));
    let labels: Vec<String> = df.column("run").unwrap().str().unwrap().iter().map(|v| v.unwrap().to_owned()).collect();
    assert_eq!(labels, ["demo/baseline", "demo/levels"]);
    for (row, scheduler) in ["baseline", "levels"].into_iter().enumerate() {
        let s = summary(&dir.join(scheduler));
        let num = |p: &str| s.pointer(p).unwrap_or_else(|| panic!("{p}")).as_f64();
        let len = |p: &str| s.pointer(p).and_then(Value::as_array).map(|a| a.len() as f64);
        let expected = [
            ("makespan_s", num("/makespan_s")),
            ("nominal_makespan_s", num("/nominal_makespan_s")),
            ("unfinished", len("/unfinished")),
            ("reschedules", len("/reschedules")),
            ("replans", num("/replans/count")),
            ("replans_solved", num("/replans/solved")),
            ("tmp_fails", num("/replans/tmp_fails")),
            ("fails", num("/replans/fails")),
            ("late_brakes", num("/replans/late_brakes")),
            ("min_distance_m", num("/safety/min_distance_m")),
            ("min_margin_mps", num("/safety/min_margin_mps")),
            ("violations", num("/safety/violations/count")),
            ("violation_s", num("/safety/violations/duration_s")),
            ("worst_margin_mps", num("/safety/violations/worst_mps")),
            ("stop_s", num("/safety/stop_s")),
            ("slowed_s", num("/safety/slowed_s")),
            ("robot_busy_s", num("/robot/busy_s")),
            ("robot_idle_s", num("/robot/idle_s")),
            ("human_busy_s", num("/human/busy_s")),
            ("human_idle_s", num("/human/idle_s")),
        ];
        for (column, value) in expected {
            assert!(value.is_some(), "{scheduler}: {column} has a value in summary.json");
            assert_eq!(figure(&df, row, column), value, "{scheduler}: {column}");
        }
        assert_eq!(df.column("scheduler").unwrap().str().unwrap().get(row), Some(scheduler));
        let timings: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(scheduler).join("timings.json")).unwrap()).unwrap();
        let solves: Vec<f64> =
            timings["reschedules_ms"].as_array().unwrap()[1..].iter().map(|v| v.as_f64().unwrap()).collect();
        let mean = solves.iter().sum::<f64>() / solves.len() as f64;
        let got = figure(&df, row, "reschedule_solve_mean_ms").unwrap();
        assert!((got - mean).abs() <= 1e-12 * mean.abs(), "{scheduler}: solve mean {got} against {mean}");
    }
    // The two schedulers ran with the same settings: no `set.` column.
    assert!(df.get_column_names().iter().all(|c| !c.starts_with("set.")), "{:?}", df.get_column_names());
}

/// A parameter changed with `--set` is a `set.` column with each run's value, and Fig. 4 draws
/// one curve per distinct SSM setting.
#[test]
fn differing_settings_are_columns() {
    let tmp = temp_dir("report-set");
    let slow = tmp.join("a5");
    let args = ["replay", "datasets/sessions/demo", "--scheduler", "levels", "--set", "safety.a_max_mps2=5"];
    let out = run(&[&args[..], &["-o", slow.to_str().unwrap()]].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    let levels = demo_run().join("levels");
    let report = tmp.join("report");
    let out = run(&[
        "report",
        levels.to_str().unwrap(),
        slow.to_str().unwrap(),
        "-o",
        report.to_str().unwrap(),
        "--formats",
        "csv,svg",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let df = read_csv(&report.join("comparison.csv"), None);
    let set: Vec<String> =
        df.get_column_names().iter().filter(|c| c.starts_with("set.")).map(|c| c.to_string()).collect();
    assert_eq!(set, ["set.safety.a_max_mps2"]);
    assert_eq!(figure(&df, 0, "set.safety.a_max_mps2"), Some(7.5));
    assert_eq!(figure(&df, 1, "set.safety.a_max_mps2"), Some(5.0));
    let vmax = std::fs::read_to_string(report.join("figures/vmax.svg")).unwrap();
    let texts: Vec<&str> =
        vmax.split("</text>").filter_map(|t| t.rsplit_once('>').map(|(_, text)| text.trim())).collect();
    for label in ["levels", "a5"] {
        assert!(texts.contains(&label), "Fig. 4 has a curve labelled {label}: {texts:?}");
    }
}

/// A run of the literal baseline, whose `summary.json` names its scheduler with the big-M
/// (`{"baseline_literal": {"big_m": ..}}`), is read like any other; reading it as a plain
/// name once made `hrc report` refuse it.
#[test]
fn a_literal_baseline_run_is_reported_with_its_big_m() {
    let tmp = temp_dir("report-literal");
    let dir = tmp.join("literal");
    let args = ["replay", "datasets/sessions/demo", "--scheduler", "baseline", "--baseline-model", "literal"];
    let out = run(&[&args[..], &["--big-m", "5000", "-o", dir.to_str().unwrap()]].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    let report = tmp.join("report");
    let out = run(&["report", dir.to_str().unwrap(), "-o", report.to_str().unwrap(), "--formats", "csv"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let df = read_csv(&report.join("comparison.csv"), None);
    assert_eq!(df.column("scheduler").unwrap().str().unwrap().get(0), Some("baseline (literal model, big-M 5000)"));
    assert_eq!(figure(&df, 0, "makespan_s"), summary(&dir)["makespan_s"].as_f64());
}

#[test]
fn parquet_reads_back_as_the_csv() {
    let dir = demo_run().join("report");
    for name in ["comparison", "tasks"] {
        let parquet = read_parquet(&dir.join(format!("{name}.parquet")));
        let csv = read_csv(&dir.join(format!("{name}.csv")), Some(parquet.schema().clone()));
        assert!(parquet.height() > 0, "{name} has rows");
        assert!(parquet.equals_missing(&csv), "{name}: parquet\n{parquet}\ncsv\n{csv}");
    }
    let tasks = read_parquet(&dir.join("tasks.parquet"));
    // Every executed task of the Gantt charts is a row: 7 per scheduler in the demo.
    let executed = tasks.column("executed_start_s").unwrap().f64().unwrap().iter().flatten().count();
    let gantt = |s: &str| std::fs::read_to_string(demo_run().join(s).join("gantt.csv")).unwrap();
    let expected: usize =
        ["levels", "baseline"].iter().map(|s| gantt(s).lines().filter(|l| l.starts_with("executed,")).count()).sum();
    assert_eq!(executed, expected);
}

#[test]
fn thinning_keeps_the_minimum_margin() {
    let dir = demo_run().join("levels");
    let run = hrc_reports::Run::load(&dir, "levels".into()).unwrap();
    let rows = run.timeline.height();
    let thinned = hrc_reports::plot::thinned_timeline(&run, "margin_mps");
    let points: usize = thinned.iter().map(Vec::len).sum();
    assert!(points < rows / 4, "thinned to {points} of {rows} rows");
    let min = thinned.iter().flatten().map(|p| p.1).fold(f64::INFINITY, f64::min);
    assert_eq!(Some(min), run.summary.safety.min_margin_mps);
}

#[test]
fn figures_are_byte_identical() {
    let dir = demo_run();
    let again = temp_dir("report-again");
    let out = run(&["report", dir.to_str().unwrap(), "-o", again.to_str().unwrap(), "--formats", "png,svg"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let mut names: Vec<PathBuf> =
        std::fs::read_dir(dir.join("report/figures")).unwrap().map(|e| e.unwrap().path()).collect();
    names.sort();
    // Fig. 4, the runs' bars, and three figures per run, each as PNG and SVG.
    assert_eq!(names.len(), 2 * (2 + 3 * 2), "{names:?}");
    for path in names {
        let name = path.file_name().unwrap();
        let first = std::fs::read(&path).unwrap();
        assert!(first.len() > 1000, "{} is {} bytes", path.display(), first.len());
        assert_eq!(first, std::fs::read(again.join("figures").join(name)).unwrap(), "{name:?} differs");
    }
    assert_eq!(stdout(&out).lines().count(), 16, "one line per file written:\n{}", stdout(&out));
}

#[test]
fn page_is_self_contained() {
    let html = std::fs::read_to_string(demo_run().join("report/report.html")).unwrap();
    for needle in ["http://", "https://", "<script", "src=", "href=", "@import", "url("] {
        assert!(!html.contains(needle), "the page has {needle}");
    }
    assert!(html.contains(hrc_reports::CSP), "the page states its policy");
    assert!(html.contains(&format!("hrc {}", env!("CARGO_PKG_VERSION"))), "the page names the hrc version");
    assert_eq!(html.matches("<svg").count(), 8, "every figure inline");
    let sha = |p: &str| {
        let out = Command::new("sha256sum").arg(demo_run().join(p)).output().unwrap();
        String::from_utf8(out.stdout).unwrap().split_whitespace().next().unwrap().to_owned()
    };
    for file in ["levels/summary.json", "baseline/timeline.csv", "levels/settings.json"] {
        assert!(html.contains(&sha(file)), "the page has the SHA-256 of {file}");
    }
}

/// Headless Chromium: the console lines it logs (`--enable-logging=stderr`) for the page, and
/// its screenshot. A page without script logs nothing to the console unless something failed:
/// a load the policy refused, a resource that could not be read.
fn chromium(page: &Path, dir: &Path) -> Option<(Vec<String>, PathBuf)> {
    let found = Command::new("chromium").arg("--version").output().is_ok_and(|o| o.status.success());
    if !found {
        assert!(std::env::var_os("HRC_REQUIRE_CHROMIUM").is_none(), "HRC_REQUIRE_CHROMIUM is set but chromium is not");
        eprintln!("skipped: no chromium (apt-get install chromium)");
        return None;
    }
    let shot = dir.join("screenshot.png");
    let out = Command::new("chromium")
        .args(["--headless", "--disable-gpu", "--no-sandbox", "--enable-logging=stderr", "--v=0"])
        .arg(format!("--user-data-dir={}", dir.join("profile").display()))
        .args(["--window-size=1100,1600", "--hide-scrollbars"])
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("running chromium");
    assert!(out.status.success(), "chromium failed:\n{}", stderr(&out));
    let console = stderr(&out)
        .lines()
        .filter(|l| l.contains(":CONSOLE") || l.contains("net::ERR_") || l.contains("Failed to load"))
        .map(str::to_owned)
        .collect();
    Some((console, shot))
}

/// The standard deviation of a PNG's grey levels: 0 for a blank page.
fn grey_deviation(png_path: &Path) -> f64 {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(png_path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let grey: Vec<f64> = buf[..info.buffer_size()]
        .chunks(channels)
        .map(|p| p[..3.min(channels)].iter().map(|&c| c as f64).sum::<f64>() / 3.0)
        .collect();
    let mean = grey.iter().sum::<f64>() / grey.len() as f64;
    (grey.iter().map(|g| (g - mean).powi(2)).sum::<f64>() / grey.len() as f64).sqrt()
}

#[test]
fn page_opens_in_chromium() {
    let dir = temp_dir("report-chromium");
    let page = demo_run().join("report/report.html");
    let Some((console, shot)) = chromium(&page, &dir) else { return };
    assert!(console.is_empty(), "console messages:\n{}", console.join("\n"));
    let deviation = grey_deviation(&shot);
    assert!(deviation > 10.0, "the screenshot is blank: grey deviation {deviation}");

    // The check sees what it is there for: the same page with one image from the network.
    let bad = dir.join("bad.html");
    let html = std::fs::read_to_string(&page).unwrap();
    std::fs::write(&bad, html.replacen("<h1>", "<img src=\"http://127.0.0.1:9/x.png\"><h1>", 1)).unwrap();
    let (console, _) = chromium(&bad, &dir).unwrap();
    assert!(console.iter().any(|l| l.contains("127.0.0.1:9")), "the refused load is logged: {console:?}");
}

#[test]
fn bad_input_names_the_directory_and_the_file() {
    let tmp = temp_dir("report-bad");
    let empty = tmp.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let out = run(&["report", empty.to_str().unwrap(), "-o", tmp.join("out").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "a usage error: {}", stderr(&out));
    let missing = empty.join("summary.json");
    assert!(
        stderr(&out).contains(&format!("{} is not a run directory: {} is missing", empty.display(), missing.display())),
        "{}",
        stderr(&out)
    );

    // A run directory without its timeline.
    let partial = tmp.join("partial");
    copy_run(&demo_run().join("levels"), &partial);
    std::fs::remove_file(partial.join("timeline.csv")).unwrap();
    let out = run(&["report", partial.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains(&partial.join("timeline.csv").display().to_string()), "{}", stderr(&out));
    assert!(!partial.join("report").exists(), "nothing written");

    // A run of another session: refused, unless --allow-mixed.
    let other = tmp.join("other");
    copy_run(&demo_run().join("levels"), &other);
    let mut s = summary(&other);
    s["session"]["bag"] = "other.mcap".into();
    std::fs::write(other.join("summary.json"), serde_json::to_string_pretty(&s).unwrap()).unwrap();
    let levels = demo_run().join("levels");
    let mixed = tmp.join("mixed");
    let args = ["report", levels.to_str().unwrap(), other.to_str().unwrap(), "-o", mixed.to_str().unwrap()];
    let out = run(&args);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains(&other.display().to_string()) && stderr(&out).contains("--allow-mixed"),
        "{}",
        stderr(&out)
    );
    let out = run(&[&args[..], &["--allow-mixed", "--json", "--formats", "csv"]].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    let rows = json(&out)["comparison"].as_array().unwrap().len();
    assert_eq!(rows, 2);

    let out = run(&["report", levels.to_str().unwrap(), "--formats", "pdf"]);
    assert_eq!(out.status.code(), Some(2), "a usage error: {}", stderr(&out));
}

/// A copy of the demo's levels run with `file` edited, reported into an `-o` directory that
/// does not exist yet: the report must refuse it as bad input (exit 2, no panic) in words that
/// start with the file's path and go on with `expected`, and write nothing.
fn refused(name: &str, file: &str, edit: impl FnOnce(String) -> String, expected: &str) {
    let tmp = temp_dir(&format!("report-{name}"));
    let damaged = tmp.join("run");
    copy_run(&demo_run().join("levels"), &damaged);
    let path = damaged.join(file);
    std::fs::write(&path, edit(std::fs::read_to_string(&path).unwrap())).unwrap();
    let out_dir = tmp.join("out");
    let out = run(&["report", damaged.to_str().unwrap(), "-o", out_dir.to_str().unwrap()]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{name}: a usage error, not a panic (101):\n{err}");
    assert!(!err.contains("panicked"), "{name}: {err}");
    let message = format!("{}: {expected}", path.display());
    assert!(err.contains(&message), "{name}: expected\n{message}\nin\n{err}");
    assert!(!out_dir.exists(), "{name}: the report directory was made");
}

/// `summary.json` with `key` set to `value`.
fn with_summary(key: &str, value: Value) -> impl FnOnce(String) -> String {
    let key = key.to_owned();
    move |text| {
        let mut s: Value = serde_json::from_str(&text).unwrap();
        s[key.as_str()] = value;
        serde_json::to_string_pretty(&s).unwrap()
    }
}

/// The timeline with line `n` (1-based, the header is line 1) changed by `edit`.
fn with_timeline_line(n: usize, edit: impl Fn(&str) -> String) -> impl FnOnce(String) -> String {
    move |text| {
        let lines: Vec<String> =
            text.lines().enumerate().map(|(i, l)| if i + 1 == n { edit(l) } else { l.to_owned() }).collect();
        lines.join("\n") + "\n"
    }
}

/// Issue 36: one NaN in the timeline's clock made plotters panic (exit 101) after the tables
/// were written, leaving a report directory without its page.
#[test]
fn a_nan_time_is_refused_with_its_line() {
    let nan_time = |l: &str| format!("NaN{}", &l[l.find(',').unwrap()..]);
    let expected = "line 2, column t_s: expected a value in [0, 86400] s, got NaN";
    refused("nan-time", "timeline.csv", with_timeline_line(2, nan_time), expected);
    // Further down, line numbers count from the header.
    let expected = "line 10, column t_s: expected a value in [0, 86400] s, got NaN";
    refused("nan-time-10", "timeline.csv", with_timeline_line(10, nan_time), expected);
}

/// Issue 36: a makespan no replay writes (negative, 1e308) and a schema of another version
/// were reported as if they were figures.
#[test]
fn summary_values_out_of_range_are_refused() {
    let makespan = "makespan_s: expected a value in [0, 86400] s, got";
    refused(
        "negative-makespan",
        "summary.json",
        with_summary("makespan_s", (-5.0).into()),
        &format!("{makespan} -5.0"),
    );
    refused("huge-makespan", "summary.json", with_summary("makespan_s", 1e308.into()), &format!("{makespan} 1e308"));
    let schema = r#"schema: expected "hrc.replay/1" (the run directories this hrc writes), got "hrc.replay/99""#;
    refused("schema", "summary.json", with_summary("schema", "hrc.replay/99".into()), schema);
}

/// Issue 36: a timeline with another header, or cut in the middle of its last row, was read as
/// far as it went.
#[test]
fn a_foreign_or_cut_timeline_is_refused() {
    let header = hrc_core::replay::summary::TimelineRow::HEADER.join(",");
    let foreign = |_: &str| "time,task,s,alpha,v_max,v_rh,margin,distance,stop".to_owned();
    let expected =
        format!("line 1: expected the header {header}, got time,task,s,alpha,v_max,v_rh,margin,distance,stop");
    refused("foreign-header", "timeline.csv", with_timeline_line(1, foreign), &expected);

    let lines = std::fs::read_to_string(demo_run().join("levels/timeline.csv")).unwrap().lines().count();
    let cut = |text: String| {
        let last = text.trim_end().rfind('\n').unwrap() + 1;
        text[..last + (text.len() - last) / 2].to_owned()
    };
    let expected = format!("line {lines}: the last record has no line break: the file is cut short");
    refused("cut-timeline", "timeline.csv", cut, &expected);

    let short = |l: &str| l[..l.rfind(',').unwrap()].to_owned();
    let expected = format!("line 7: expected 9 fields ({header}), got 8");
    refused("short-row", "timeline.csv", with_timeline_line(7, short), &expected);
}

/// The other files read back are checked alike: a Gantt row of an unknown actor, an event at
/// an infinite time, a solve time below zero, an SSM setting out of the cell's range.
#[test]
fn the_other_run_files_are_checked() {
    let gantt = std::fs::read_to_string(demo_run().join("levels/gantt.csv")).unwrap();
    let line = gantt.lines().position(|l| l.contains(",robot,")).unwrap() + 1;
    let robot_to_arm = |text: String| text.replacen(",robot,", ",arm,", 1);
    let expected = format!("line {line}, column actor: expected one of human, robot, got \"arm\"");
    refused("gantt-actor", "gantt.csv", robot_to_arm, &expected);

    let late = |text: String| text.replacen("{\"t_s\":", "{\"t_s\":1e300,\"x\":", 1);
    refused("event-time", "events.jsonl", late, "line 1: t_s: expected a value in [0, 86400] s, got 1e300");

    let negative = |text: String| {
        let mut t: Value = serde_json::from_str(&text).unwrap();
        t["reschedules_ms"][0] = (-1.0).into();
        t.to_string()
    };
    refused("solve-time", "timings.json", negative, "reschedules_ms.0: expected a value in [0, 86400000] ms, got -1.0");

    let fast_human = |text: String| {
        let mut s: Value = serde_json::from_str(&text).unwrap();
        s["safety"]["v_human_mps"] = 1e308.into();
        s.to_string()
    };
    let expected = "safety.v_human_mps: expected a value in [0, 10] m/s, got 1e308";
    refused("ssm", hrc_reports::SETTINGS_FILE, fast_human, expected);
}

/// Issue 36: `-o` an existing file failed with "File exists (os error 17)", naming no path.
#[test]
fn an_output_that_is_a_file_is_named() {
    let tmp = temp_dir("report-out-file");
    let file = tmp.join("notes.txt");
    std::fs::write(&file, "mine").unwrap();
    let out = run(&["report", demo_run().join("levels").to_str().unwrap(), "-o", file.to_str().unwrap()]);
    assert!(!out.status.success() && out.status.code() != Some(101), "{}", stderr(&out));
    assert!(stderr(&out).contains(&file.display().to_string()), "the path is named: {}", stderr(&out));
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "mine", "the file is kept");
}

fn copy_run(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for name in hrc_reports::RUN_FILES.iter().chain([&hrc_reports::SETTINGS_FILE]) {
        std::fs::copy(from.join(name), to.join(name)).unwrap();
    }
}
