//! `hrc-reports`: the tables `hrc` writes, in formats other tools read.
//!
//! A [`Table`] is a list of named columns; it writes itself as CSV (RFC 4180, `.` decimal
//! point, shortest round-trip numbers) or as JSON records. [`write_atomically`] guarantees that
//! a file is either absent, its old self, or complete: never half written;
//! [`write_dir_atomically`] does the same for a directory (a replay's run directory).

mod atomic;
mod run_dir;
mod table;

pub use atomic::write_atomically;
pub use run_dir::write_dir_atomically;
pub use table::{Table, Value};
