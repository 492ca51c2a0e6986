//! Helpers for the end-to-end tests in `tests/`: find and run the `hrc` binary.
//!
//! Cargo gives a binary's path only to the integration tests of its own package, so this
//! crate finds `hrc` beside its own test executables (`target/<profile>/hrc`).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// Path of the `hrc` binary of the current build profile.
///
/// `cargo test --workspace` builds it before any test runs (`hrc-cli` has integration tests
/// of its own), with the same features as the tests. Only when it is missing or older than the
/// sources it is built from (this crate tested alone after an edit) is it built here, with the
/// cargo that runs the tests.
pub fn hrc_path() -> &'static Path {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let exe = std::env::current_exe().expect("test executable path");
        // target/<profile>/deps/<test> -> target/<profile>/hrc
        let profile_dir = exe.parent().and_then(Path::parent).expect("target/<profile>");
        let bin = profile_dir.join(format!("hrc{}", std::env::consts::EXE_SUFFIX));
        let built = std::fs::metadata(&bin).and_then(|m| m.modified()).ok();
        let root = workspace_root();
        let newest_source = ["core/src", "cli/src", "reports/src", "datasets/jobs", "reports/scripts"]
            .iter()
            .filter_map(|d| newest(&root.join(d)))
            .max();
        if built.is_none() || newest_source.is_some_and(|s| Some(s) > built) {
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
            let mut build = Command::new(cargo);
            build.args(["build", "--quiet", "-p", "hrc-cli", "--bin", "hrc"]).current_dir(&root);
            if profile_dir.file_name().is_some_and(|n| n == "release") {
                build.arg("--release");
            }
            if cfg!(feature = "highs") {
                build.args(["--features", "highs"]);
            }
            if cfg!(feature = "cbc") {
                build.args(["--features", "cbc"]);
            }
            let status = build.status().expect("running cargo build for hrc");
            assert!(status.success(), "cargo build -p hrc-cli failed");
        }
        assert!(bin.exists(), "{} was not built", bin.display());
        bin
    })
}

/// The newest modification time of the files under `dir`.
fn newest(dir: &Path) -> Option<std::time::SystemTime> {
    let mut best = None;
    for entry in std::fs::read_dir(dir).ok()?.flatten() {
        let path = entry.path();
        let t = if path.is_dir() { newest(&path) } else { entry.metadata().and_then(|m| m.modified()).ok() };
        best = best.max(t);
    }
    best
}

/// Runs `hrc` with `args` in `dir` (the workspace root when `None`).
pub fn run_in(dir: Option<&Path>, args: &[&str]) -> Output {
    let root = workspace_root();
    Command::new(hrc_path()).args(args).current_dir(dir.unwrap_or(&root)).output().expect("running hrc")
}

/// Runs `hrc` with `args` from the workspace root.
pub fn run(args: &[&str]) -> Output {
    run_in(None, args)
}

pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("workspace root").to_path_buf()
}

/// Stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Parses stdout as one JSON value, with the whole output in the panic message if it is not.
pub fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("stdout is not JSON ({e}):\n{}\nstderr:\n{}", stdout(o), stderr(o)))
}

/// The Python of the project's venv (`.venv`, made by `.ci/run`) with rosbags, mcap,
/// mcap-ros2-support and toppra. `None` when there is none, unless `HRC_REQUIRE_PYTHON` is set (as in CI),
/// where a missing venv fails the test instead of skipping it.
pub fn python() -> Option<PathBuf> {
    let py = workspace_root().join(".venv/bin/python");
    if py.exists() {
        return Some(py);
    }
    assert!(
        std::env::var_os("HRC_REQUIRE_PYTHON").is_none(),
        "HRC_REQUIRE_PYTHON is set but {} does not exist",
        py.display()
    );
    eprintln!("skipped: no {} (run .ci/run, or make it with pip install rosbags mcap mcap-ros2-support)", py.display());
    None
}

/// A fresh temporary directory for one test, removed when dropped unless the test is failing
/// (so that what it wrote can be looked at).
pub fn temp_dir(name: &str) -> TempDir {
    let dir = std::env::temp_dir().join(format!("hrc-e2e-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    TempDir(dir)
}

/// See [`temp_dir`].
#[derive(Debug)]
pub struct TempDir(PathBuf);

impl std::ops::Deref for TempDir {
    type Target = Path;

    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl TempDir {
    /// Keeps the directory past the guard (for one shared by several tests), and gives its path.
    pub fn keep(self) -> PathBuf {
        let dir = self.0.clone();
        std::mem::forget(self);
        dir
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("kept {} for a look", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}
