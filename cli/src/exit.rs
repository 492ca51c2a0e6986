//! How a command's outcome becomes an exit code and a message on stderr.

use std::io;
use std::process::ExitCode;

use hrc_core::ErrorKind;

/// A flag the user must fix on the command line: exit code 2. Errors of the library carry
/// their own [`ErrorKind`]; this is for what only the command line can judge.
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// The kind of the outermost error in `e`'s chain that has one ([`hrc_core::Kind`]); `None`
/// for an error no layer classified (an output that cannot be written, mostly).
pub fn kind(e: &anyhow::Error) -> Option<ErrorKind> {
    use hrc_core::Kind;
    e.chain().find_map(|cause| {
        if cause.is::<UsageError>() {
            return Some(ErrorKind::Input);
        }
        macro_rules! kind_of {
            ($($t:ty),*) => {
                $(if let Some(err) = cause.downcast_ref::<$t>() {
                    return Some(err.kind());
                })*
            };
        }
        kind_of!(
            hrc_core::replay::ReplayError,
            hrc_core::schedule::ScheduleError,
            hrc_core::robot::RobotError,
            hrc_core::plan::PlanError,
            hrc_core::safety::SafetyError,
            hrc_core::bag::BagError,
            hrc_core::replay::synth::SynthError,
            hrc_core::check::CheckError,
            hrc_core::output::Refused,
            hrc_reports::ReportError
        );
        None
    })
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
            let usage = kind(&e) == Some(ErrorKind::Input);
            eprintln!("hrc: {}{e:#}", if usage { "usage: " } else { "error: " });
            ExitCode::from(if usage { 2 } else { 1 })
        }
    }
}
