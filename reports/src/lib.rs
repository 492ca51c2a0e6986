//! `hrc-reports`: the tables, figures and HTML page `hrc` makes of what hrc-core computes.
//!
//! A [`Table`] is a list of named columns; it writes itself as CSV (RFC 4180, `.` decimal
//! point, shortest round-trip numbers) or as JSON records. [`write_atomically`] guarantees that
//! a file is either absent, its old self, or complete: never half written;
//! [`write_dir_atomically`] does the same for a directory (a replay's run directory, a
//! report). Both are hrc-core's ([`hrc_core::output`]): their temporaries are registered,
//! for `hrc`'s signal handler to remove.
//!
//! A [`Report`] reads run directories ([`Run`], `docs/run-directory.md`) into polars frames, compares them
//! ([`comparison`], [`per_task`]), draws the paper's figures for them ([`plot`]) and writes
//! CSV, Parquet, PNG, SVG and one self-contained HTML page.

mod compare;
mod error;
mod frame_io;
mod html;
pub mod plot;
mod report;
mod run;
mod table;
mod tasks;
pub mod thin;

pub use compare::comparison;
pub use error::ReportError;
pub use frame_io::json_records;
pub use hrc_core::output::{write_atomically, write_dir_atomically};
pub use html::CSP;
pub use report::{Format, Report};
pub use run::{InputFile, RUN_FILES, Run, SETTINGS_FILE};
pub use table::{Table, Value};
pub use tasks::per_task;
