//! What the cases start from, made once per test process: the bundled demo session (the fastest
//! to replay), its unmutated replay (the reference of the
//! bound rule and the run directory `hrc report` cases mutate), and fresh case directories.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use hrc_tests::workspace_root;

use super::bound::Replay;
use super::harness::Case;

/// The files of the demo session a replay reads.
pub const DEMO_FILES: [&str; 5] = ["cell.toml", "job.toml", "events.toml", "scene.yaml", "session.mcap"];

/// The arguments of every replay case: the level scheduler only, into `out`.
pub fn replay_args(session: &str, out: &str) -> Vec<String> {
    ["replay", session, "--scheduler", "levels", "-o", out].map(String::from).to_vec()
}

#[derive(Debug)]
pub struct Fixture {
    pub root: PathBuf,
    /// `demo/`: a copy of the bundled demo session.
    pub demo: PathBuf,
    /// The unmutated replay of `demo/` (`hrc replay demo --scheduler levels`).
    pub reference: Replay,
    pub reference_dir: PathBuf,
}

/// Everything below `$CARGO_TARGET_TMPDIR/hrc-fuzz`, emptied when a test process starts: the
/// fixture and the directories of the cases that failed (those that pass are removed).
pub fn fixture() -> &'static Fixture {
    static FIXTURE: OnceLock<Fixture> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("hrc-fuzz");
        let _ = std::fs::remove_dir_all(&root);
        let demo = root.join("fixture/demo");
        std::fs::create_dir_all(&demo).expect("fixture directory");
        let bundled = workspace_root().join("datasets/sessions/demo");
        for f in DEMO_FILES {
            std::fs::copy(bundled.join(f), demo.join(f)).expect("copying the demo session");
        }
        let fixture_dir = root.join("fixture");
        let case = Case::new(&fixture_dir, replay_args("demo", "reference"))
            .out(&fixture_dir.join("reference"), &["summary.json", "timeline.csv", "settings.json"]);
        let (exit, problems) = case.run();
        assert!(problems.is_empty() && exit.finished(), "the unmutated replay: {problems:?}\n{}", exit.stderr);
        let reference_dir = fixture_dir.join("reference");
        let reference = Replay::read(&reference_dir).expect("the unmutated replay reads back");
        let own = super::bound::weaker(&reference, &reference, super::bound::Strictness::SameMaps);
        assert!(own.is_empty(), "the unmutated replay breaks the bound rule itself: {own:?}");
        assert!(
            reference.ticks.iter().any(|t| t.distance_m.is_some_and(|d| d < 1.3))
                && reference.summary["safety"]["stop_s"].as_f64().is_some_and(|s| s > 0.0),
            "the demo session must bring the human within the intrusion distance and stop the robot"
        );
        Fixture { root, demo, reference, reference_dir }
    })
}

/// A fresh, empty directory for case `n` of `test`.
pub fn case_dir(test: &str, n: usize) -> PathBuf {
    let dir = fixture().root.join(test).join(format!("{n:04}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("case directory");
    dir
}

/// Copies the fixture's demo session into `dir/demo/`.
pub fn demo_session(dir: &Path) -> PathBuf {
    copy_dir(&fixture().demo, &dir.join("demo"));
    dir.join("demo")
}

/// Copies the fixture's unmutated run directory into `dir/levels-run/` (a name no message
/// holds by chance).
pub fn reference_run(dir: &Path) -> PathBuf {
    copy_dir(&fixture().reference_dir, &dir.join("levels-run"));
    dir.join("levels-run")
}

/// A bundled session's small files into `dir/sessions/NAME/`, with every session they point
/// to (`crossing/cell.toml` reads `../demo/scene.yaml`): the paths inside stay as written.
pub fn bundled_session(dir: &Path, name: &str) -> PathBuf {
    let from = workspace_root().join("datasets/sessions");
    for entry in std::fs::read_dir(&from).expect("datasets/sessions").flatten() {
        let to = dir.join("sessions").join(entry.file_name());
        std::fs::create_dir_all(&to).expect("session directory");
        for f in std::fs::read_dir(entry.path()).expect("a session").flatten() {
            let keep = f.path().extension().is_some_and(|e| e == "toml" || e == "yaml" || e == "urdf");
            if keep {
                std::fs::copy(f.path(), to.join(f.file_name())).expect("copying a session file");
            }
        }
    }
    dir.join("sessions").join(name)
}

pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("directory");
    for e in std::fs::read_dir(from).expect("reading a fixture directory").flatten() {
        let target = to.join(e.file_name());
        if e.path().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), &target).expect("copying a fixture file");
        }
    }
}

/// Removes a case's directory once it passed; a failed one stays for a look.
pub fn done(dir: &Path, passed: bool) {
    if passed {
        let _ = std::fs::remove_dir_all(dir);
    }
}
