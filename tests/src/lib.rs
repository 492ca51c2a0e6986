//! Helpers for the end-to-end tests in `tests/`: find and run the `hrc` binary.
//!
//! Cargo gives a binary's path only to the integration tests of its own package, so this
//! crate finds `hrc` beside its own test executables (`target/<profile>/hrc`). `cargo test
//! --workspace` builds it first, because `hrc-cli` has integration tests of its own; when it
//! is missing (this crate tested alone), it is built with the cargo that runs the tests.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// Path of the `hrc` binary of the current build profile.
pub fn hrc_path() -> &'static Path {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let exe = std::env::current_exe().expect("test executable path");
        // target/<profile>/deps/<test> -> target/<profile>/hrc
        let profile_dir = exe.parent().and_then(Path::parent).expect("target/<profile>");
        let bin = profile_dir.join(format!("hrc{}", std::env::consts::EXE_SUFFIX));
        if !bin.exists() {
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
            let status = Command::new(cargo)
                .args(["build", "-p", "hrc-cli", "--bin", "hrc"])
                .status()
                .expect("running cargo build for hrc");
            assert!(status.success(), "cargo build -p hrc-cli failed");
        }
        bin
    })
}

/// Runs `hrc` with `args` in `dir` (the workspace root when `None`).
pub fn run_in(dir: Option<&Path>, args: &[&str]) -> Output {
    let root = workspace_root();
    Command::new(hrc_path())
        .args(args)
        .current_dir(dir.unwrap_or(&root))
        .output()
        .expect("running hrc")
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
