//! The `hrc` binary: argument parsing and printing over `hrc-core`.
//!
//! Exit codes: 0 success, 1 error (or, for `hrc check`, a failed check), 2 usage error, 3
//! finished but with data gaps; 128 + the signal's number (130 Ctrl-C, 143 SIGTERM, 129
//! SIGHUP) when stopped by one, after its temporary outputs were removed.

#![cfg_attr(not(test), warn(clippy::unwrap_used))]

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod commands;
mod exit;

/// Reading a log decodes millions of small messages (a JointState is ten allocations); the
/// system allocator spends a sixth of that time in malloc and free, mimalloc a fraction of it.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Replay human-robot collaboration sessions through a safety-aware control stack.
///
/// hrc implements the architecture of Pupa et al. (IEEE T-ASE 2025): a safety layer that
/// turns voxel maps into the ISO/TS 15066 speed bound, a scheduling layer that assigns tasks
/// to the human and the robot, and an execution layer that plans and scales the robot's
/// motion. Every command that reports figures takes --json.
#[derive(Debug, Parser)]
#[command(name = "hrc", version, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    Ssm(commands::ssm::Args),
    Info(commands::info::Args),
    Audit(commands::audit::Args),
    Synth(commands::synth::Args),
    Robot(commands::robot::Args),
    Schedule(commands::schedule::Args),
    Plan(commands::plan::Args),
    Replay(commands::replay::Args),
    Report(commands::report::Args),
    Record(commands::record::Args),
    Check(commands::check::Args),
    Bench(commands::bench::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    exit::on_signals_remove_temps();
    let result = match cli.command {
        Command::Ssm(args) => commands::ssm::run(&args),
        Command::Info(args) => commands::info::run(&args),
        Command::Audit(args) => commands::audit::run(&args),
        Command::Synth(args) => commands::synth::run(&args),
        Command::Robot(args) => commands::robot::run(&args),
        Command::Schedule(args) => commands::schedule::run(&args),
        Command::Plan(args) => commands::plan::run(&args),
        Command::Replay(args) => commands::replay::run(&args),
        Command::Report(args) => commands::report::run(&args),
        Command::Record(args) => commands::record::run(&args),
        Command::Check(args) => commands::check::run(&args),
        Command::Bench(args) => commands::bench::run(&args),
    };
    exit::report(result)
}
