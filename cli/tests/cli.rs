//! The binary's own contract: usage errors exit 2 and say what was expected. (Having an
//! integration test here also makes `cargo test --workspace` build the `hrc` binary that the
//! end-to-end tests in `hrc-tests` run.)

use std::process::Command;

fn hrc(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hrc")).args(args).output().unwrap()
}

#[test]
fn no_command_is_a_usage_error() {
    let o = hrc(&[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("Usage"));
}

#[test]
fn help_lists_the_commands() {
    let o = hrc(&["--help"]);
    assert_eq!(o.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&o.stdout).contains("ssm"));
}
