//! Outputs never destroy data (issue 36): `-o` refuses a file, a directory hrc did not write and
//! any directory that holds an input, `--force` allows only the first two, a run directory hrc
//! wrote is replaced, and a run stopped by a signal leaves no temporary behind.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};

use hrc_tests::{hrc_path, run, stderr, temp_dir, workspace_root};

/// Every file under `dir` (recursively, by path relative to it) with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut files = BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                todo.push(path);
            } else {
                let bytes = std::fs::read(&path).unwrap();
                files.insert(path.strip_prefix(dir).unwrap().to_path_buf(), bytes);
            }
        }
    }
    files
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut n: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    n.sort();
    n
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A copy of the demo session in `dir/name`, so that a refusal that failed would destroy the
/// copy, never the bundled dataset.
fn demo_copy(dir: &Path, name: &str) -> PathBuf {
    let to = dir.join(name);
    std::fs::create_dir_all(&to).unwrap();
    let from = workspace_root().join("datasets/sessions/demo");
    for file in ["session.mcap", "cell.toml", "job.toml", "events.toml", "scene.yaml"] {
        std::fs::copy(from.join(file), to.join(file)).unwrap();
    }
    to
}

/// A usage error (exit 2) whose message names `path` and says `why`.
fn refused(o: &Output, path: &Path, why: &str) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains(&format!("{}: ", path.display())) && e.contains(why), "expected {path:?} and {why:?} in:\n{e}");
}

/// `hrc replay` of the demo with one scheduler into `out`, `extra` flags appended.
fn replay(session: &Path, out: &Path, extra: &[&str]) -> Output {
    run(&[&["replay", s(session), "--scheduler", "levels", "-o", s(out)][..], extra].concat())
}

#[test]
fn replay_refuses_a_file_and_a_directory_it_did_not_write() {
    let dir = temp_dir("outputs-foreign");
    let session = workspace_root().join("datasets/sessions/demo");
    let file = dir.join("notes.txt");
    std::fs::write(&file, "my notes\n").unwrap();
    let o = replay(&session, &file, &[]);
    refused(&o, &file, "exists and is a file, not a run directory (use --force to replace it)");
    assert_eq!(std::fs::read(&file).unwrap(), b"my notes\n");

    let mine = dir.join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("thesis.tex"), "chapter 1\n").unwrap();
    let before = snapshot(&mine);
    let o = replay(&session, &mine, &[]);
    refused(&o, &mine, "exists and is not a run directory hrc wrote");
    assert_eq!(snapshot(&mine), before, "the user's directory is untouched");
    assert_eq!(names(&dir), ["mine", "notes.txt"], "no temporary left");

    // Forced, both are replaced by a run directory: what --force is documented to do.
    for out in [&file, &mine] {
        let o = replay(&session, out, &["--force"]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        assert!(out.join("summary.json").is_file() && out.join(".hrc-output").is_file());
    }
    assert!(!mine.join("thesis.tex").exists());
    assert_eq!(names(&dir), ["mine", "notes.txt"], "no temporary left");
}

#[test]
fn replay_never_writes_over_its_inputs_even_forced() {
    let dir = temp_dir("outputs-inputs");
    let session = demo_copy(&dir, "s");
    let before = snapshot(&session);
    for out in [session.clone(), dir.to_path_buf(), session.join(".")] {
        let o = replay(&session, &out, &["--force"]);
        refused(&o, &out, "an input of this run");
    }
    // Each input alone in a directory of its own: the cell, the job, the events, the log.
    let flags = [("cell.toml", "--cell"), ("job.toml", "--job"), ("events.toml", "--events")];
    for (file, flag) in flags {
        let own = dir.join(format!("own-{file}"));
        std::fs::create_dir(&own).unwrap();
        std::fs::copy(session.join(file), own.join(file)).unwrap();
        let o =
            run(&["replay", s(&session), flag, s(&own.join(file)), "--scheduler", "levels", "-o", s(&own), "--force"]);
        refused(&o, &own, &format!("holds {}, an input of this run", own.join(file).display()));
        assert_eq!(std::fs::read(own.join(file)).unwrap(), std::fs::read(session.join(file)).unwrap());
    }
    // A file the cell names (its scene), in a folder of its own.
    let scenes = dir.join("scenes");
    std::fs::create_dir(&scenes).unwrap();
    std::fs::copy(session.join("scene.yaml"), scenes.join("scene.yaml")).unwrap();
    let cell_text = std::fs::read_to_string(session.join("cell.toml")).unwrap();
    let moved = dir.join("moved-scene.toml");
    std::fs::write(&moved, cell_text.replace("scene = \"scene.yaml\"", "scene = \"scenes/scene.yaml\"")).unwrap();
    let o = run(&["replay", s(&session), "--cell", s(&moved), "--scheduler", "levels", "-o", s(&scenes), "--force"]);
    refused(&o, &scenes, "an input of this run");
    assert!(scenes.join("scene.yaml").is_file());
    let log = dir.join("own-log");
    std::fs::create_dir(&log).unwrap();
    std::fs::copy(session.join("session.mcap"), log.join("x.mcap")).unwrap();
    let (cell, job) = (session.join("cell.toml"), session.join("job.toml"));
    let inside = log.join("x.mcap");
    let args = ["replay", s(&inside), "--cell", s(&cell), "--job", s(&job), "-o", s(&log), "--force"];
    refused(&run(&args), &log, "an input of this run");
    assert_eq!(std::fs::read(log.join("x.mcap")).unwrap(), std::fs::read(session.join("session.mcap")).unwrap());
    assert_eq!(snapshot(&session), before, "the session is untouched");
    assert!(names(&dir).iter().all(|n| !n.starts_with('.')), "no temporary left: {:?}", names(&dir));
}

#[test]
fn a_run_directory_hrc_wrote_is_replaced_and_reported() {
    let dir = temp_dir("outputs-replace");
    let session = workspace_root().join("datasets/sessions/demo");
    let out = dir.join("run");
    for _ in 0..2 {
        let o = replay(&session, &out, &[]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        assert_eq!(std::fs::read_to_string(out.join(".hrc-output")).unwrap(), "hrc.replay/1\n");
        assert_eq!(names(&dir), ["run"], "no temporary or old run left");
    }
    // hrc report: into an existing file, a refusal that names it.
    let file = dir.join("report.html");
    std::fs::write(&file, "<p>mine</p>").unwrap();
    let o = run(&["report", s(&out), "-o", s(&file), "--formats", "csv"]);
    refused(&o, &file, "exists and is a file, not a report directory");
    assert_eq!(std::fs::read(&file).unwrap(), b"<p>mine</p>");
    // ... into the run it reads, refused; into its default, RUN/report, written and replaced.
    let o = run(&["report", s(&out), "-o", s(&out), "--formats", "csv", "--force"]);
    refused(&o, &out, "an input of this run");
    for _ in 0..2 {
        let o = run(&["report", s(&out), "--formats", "csv"]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        assert_eq!(names(&out.join("report")), [".hrc-output", "comparison.csv", "tasks.csv"]);
    }
    assert_eq!(names(&dir), ["report.html", "run"]);
}

/// The crossing dataset's scenario, cell and job copied into `dir` (the scene by absolute
/// path), for a record whose refusals, if they failed, would only harm the copies.
fn crossing_copy(dir: &Path, duration_s: f64) -> PathBuf {
    let from = workspace_root().join("datasets/sessions/crossing");
    let scene = workspace_root().join("datasets/sessions/demo/scene.yaml");
    let cell = std::fs::read_to_string(from.join("cell.toml")).unwrap();
    let cell = cell.replace("\"../demo/scene.yaml\"", &format!("{:?}", s(&scene)));
    std::fs::write(dir.join("cell.toml"), cell).unwrap();
    std::fs::copy(from.join("job.toml"), dir.join("job.toml")).unwrap();
    let scenario = std::fs::read_to_string(from.join("scenario.toml")).unwrap();
    let scenario = scenario.replace("duration_s = 60.0", &format!("duration_s = {duration_s:?}"));
    std::fs::write(dir.join("scenario.toml"), scenario).unwrap();
    dir.join("scenario.toml")
}

#[test]
fn record_refuses_its_inputs_and_files_that_are_not_logs() {
    let dir = temp_dir("outputs-record");
    let scenario = crossing_copy(&dir, 60.0);
    let notes = dir.join("notes.mcap");
    std::fs::write(&notes, "not a log\n").unwrap();
    // A directory that holds no input: refused as a directory, not as an input.
    let sub = dir.join("sub");
    std::fs::create_dir(&sub).unwrap();
    let before = snapshot(&dir);
    for input in ["scenario.toml", "cell.toml", "job.toml"] {
        let o = run(&["record", s(&scenario), "-o", s(&dir.join(input)), "--force"]);
        refused(&o, &dir.join(input), "an input of this run");
    }
    let o = run(&["record", s(&scenario), "-o", s(&notes)]);
    refused(&o, &notes, "exists and is not an MCAP log (use --force to replace it)");
    let o = run(&["record", s(&scenario), "-o", s(&sub), "--force"]);
    refused(&o, &sub, "exists and is a directory, not a log");
    let o = run(&["synth", s(&notes)]);
    refused(&o, &notes, "exists and is not an MCAP log");
    assert_eq!(snapshot(&dir), before, "nothing changed");
}

/// Spawns `hrc args` in the background, its output discarded.
fn spawn(args: &[&str]) -> Child {
    Command::new(hrc_path())
        .args(args)
        .current_dir(workspace_root())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawning hrc")
}

/// Polls for `temp` (2 ms apart, bounded); panics if `child` ends first or it takes too long.
fn wait_for(child: &mut Child, temp: &Path) {
    for _ in 0..10_000 {
        if temp.exists() {
            return;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("hrc ended ({status}) before {} appeared", temp.display());
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let _ = child.kill();
    panic!("{} did not appear within 20 s", temp.display());
}

fn signal(child: &mut Child, name: &str) -> ExitStatus {
    let sent = Command::new("kill").args([&format!("-{name}"), &child.id().to_string()]).status().unwrap();
    assert!(sent.success(), "kill -{name}");
    child.wait().unwrap()
}

#[test]
fn ctrl_c_midway_through_a_replay_leaves_no_temporary() {
    let dir = temp_dir("outputs-sigint");
    let out = dir.join("run");
    let session = workspace_root().join("datasets/sessions/ima");
    let mut child = spawn(&["replay", s(&session), "--scheduler", "levels", "-o", s(&out)]);
    let pid = child.id();
    let tmp = dir.join(format!(".run.{pid}.tmp"));
    let log = tmp.join(format!(".replay.mcap.{pid}.tmp"));
    // Midway: the run directory's temporary is there, and the log is being written into it.
    wait_for(&mut child, &log);
    let status = signal(&mut child, "INT");
    assert_eq!(status.code(), Some(130), "{status}");
    assert_eq!(names(&dir), Vec::<String>::new(), "no temporary (nor run directory) left");
}

#[test]
fn sigterm_midway_through_a_recording_leaves_no_temporary() {
    let dir = temp_dir("outputs-sigterm");
    let scenario = crossing_copy(&dir, 60.0);
    let before = names(&dir);
    let bag = dir.join("x.mcap");
    let mut child = spawn(&["record", s(&scenario), "-o", s(&bag)]);
    // One suffix: the recorder's temporary is the log's, not a temporary of a temporary.
    let tmp = dir.join(format!(".x.mcap.{}.tmp", child.id()));
    wait_for(&mut child, &tmp);
    assert_eq!(names(&dir).iter().filter(|n| n.ends_with(".tmp")).count(), 1, "{:?}", names(&dir));
    let status = signal(&mut child, "TERM");
    assert_eq!(status.code(), Some(143), "{status}");
    assert_eq!(names(&dir), before, "no temporary (nor log) left");
}
