//! How a command's outcome becomes an exit code and a message on stderr.

use std::io;
use std::process::ExitCode;

/// The input is wrong in a way the user must fix on the command line: exit code 2.
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// An output path that is not hrc's to write is the user's to change: a usage error.
pub fn refused(e: hrc_core::output::Refused) -> anyhow::Error {
    UsageError(e.to_string()).into()
}

/// On SIGINT, SIGTERM or SIGHUP, removes every temporary output (a half-written run directory
/// or log) and exits with 128 + the signal's number, as a shell reports a process it stopped.
/// Without a handler (one that cannot be installed), the signal kills the process as before.
pub fn on_signals_remove_temps() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) else { return };
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            hrc_core::output::remove_temps();
            std::process::exit(128 + signal);
        }
    });
}

/// What a command that finished reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    Complete,
    /// Finished, but parts of the input could not be used (exit code 3).
    Gaps,
    /// Finished, and what it checked failed; it said so on stdout (exit code 1, no message).
    Failed,
}

pub fn report(result: anyhow::Result<Outcome>) -> ExitCode {
    match result {
        Ok(Outcome::Complete) => ExitCode::SUCCESS,
        Ok(Outcome::Gaps) => ExitCode::from(3),
        Ok(Outcome::Failed) => ExitCode::from(1),
        Err(e) => {
            // A reader that went away (`hrc ... | head`) is not an error of ours.
            if e.downcast_ref::<io::Error>().is_some_and(|io| io.kind() == io::ErrorKind::BrokenPipe) {
                return ExitCode::SUCCESS;
            }
            let usage = e.downcast_ref::<UsageError>().is_some();
            eprintln!("hrc: {}{e:#}", if usage { "usage: " } else { "error: " });
            ExitCode::from(if usage { 2 } else { 1 })
        }
    }
}
