//! Exit codes follow from the kind of error alone (`cli/src/exit.rs`): input the user must fix
//! exits 2, a solver failure or an output that cannot be written exits 1, a run that met
//! damage finishes with 3. The README's table, case by case.

use std::path::Path;

use hrc_tests::{run, stderr, temp_dir, workspace_root};

/// A job no schedule satisfies, though each bound alone could hold (so the job's own check
/// passes and the MILP finds out): doing r1 rests the human (`strain`) and so r1 must be
/// theirs, but it also tires them past the fatigue bound, so it must be the robot's.
const INFEASIBLE_JOB: &str = r#"name = "torn"
[[task]]
id = "h1"
human = { time_s = 5.0, cost = 1.0 }
quality = { strain = 0.6 }
[[task]]
id = "r1"
human = { time_s = 5.0, cost = 1.0 }
robot = { time_s = 5.0, cost = 1.0 }
quality = { strain = -1.0, fatigue = 1.0 }
[[task]]
id = "r2"
robot = { time_s = 5.0, cost = 1.0 }
[quality_bounds]
strain = { total = 0.5 }
fatigue = { total = 0.5 }
"#;

fn code(args: &[&str]) -> (Option<i32>, String) {
    let o = run(args);
    (o.status.code(), stderr(&o))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn a_solver_failure_exits_1_with_the_solver_named() {
    let dir = temp_dir("exit-solver");
    let job = dir.join("torn.toml");
    std::fs::write(&job, INFEASIBLE_JOB).unwrap();
    let (c, e) = code(&["schedule", s(&job)]);
    assert_eq!(c, Some(1), "{e}");
    assert!(e.starts_with("hrc: error: ") && e.contains("no schedule satisfies the job"), "{e}");

    // The same job in a replay: the nominal plan is solved first, and fails the same way.
    let demo = workspace_root().join("datasets/sessions/demo");
    let cell = demo.join("cell.toml");
    let out = dir.join("run");
    let (c, e) = code(&["replay", s(&demo), "--job", s(&job), "--cell", s(&cell), "-o", s(&out)]);
    assert_eq!(c, Some(1), "{e}");
    assert!(e.contains("no schedule satisfies the job"), "{e}");
    assert!(!out.exists(), "no run directory for a replay that did not run");
}

#[test]
fn input_the_user_must_fix_exits_2_naming_the_file() {
    let dir = temp_dir("exit-input");
    let demo = workspace_root().join("datasets/sessions/demo");
    let missing = dir.join("no-such-cell.toml");
    let out = dir.join("run");
    let cases: [(Vec<&str>, &str); 4] = [
        // A file that does not exist.
        (vec!["replay", s(&demo), "--cell", s(&missing), "-o", s(&out)], "no-such-cell.toml"),
        (vec!["schedule", s(&missing)], "no-such-cell.toml"),
        // A key the cell file does not have.
        (vec!["replay", s(&demo), "--set", "safety.v_human=2", "-o", s(&out)], "v_human"),
        // A value outside its range.
        (vec!["replay", s(&demo), "--set", "safety.v_human_mps=1e308", "-o", s(&out)], "[0, 10] m/s"),
    ];
    for (args, needle) in cases {
        let (c, e) = code(&args);
        assert_eq!(c, Some(2), "{args:?}: {e}");
        assert!(e.starts_with("hrc: usage: ") && e.contains(needle), "{args:?}: {e}");
    }
}

#[test]
fn an_output_that_cannot_be_written_exits_1() {
    let demo = workspace_root().join("datasets/sessions/demo");
    // A directory inside a file cannot be made: the file system says no, not the user's input.
    let (c, e) = code(&["replay", s(&demo), "--scheduler", "levels", "-o", "/dev/null/run"]);
    assert_eq!(c, Some(1), "{e}");
    assert!(e.starts_with("hrc: error: ") && e.contains("/dev/null"), "{e}");
}
