//! `hrc check`: datasets whose expected figures are checked on every change.
//!
//! A dataset is a directory with an `expect.toml` ([`format`]): the session to replay (log,
//! cell, job, events, scheduler, cell overrides) and `[[expect]]` entries, each a metric path
//! into the replay's `summary.json` ([`metric`]) with bounds. A replay's summary compared with
//! them gives one [`Row`] per entry ([`verdict`]); [`bless`](mod@bless) rewrites the expected
//! values from a run; [`junit`] writes the rows for CI systems.
//!
//! The rules: a metric that is missing or null has no data and fails (a check never passes on
//! nothing); `optional = true` turns a failure into a warning; a replay whose summary lists
//! `problems` (damage in the log) adds a warning row, [`GAPS_METRIC`].

pub mod bless;
pub mod format;
pub mod junit;
pub mod metric;
pub mod run;
pub mod verdict;

use std::fmt;
use std::path::Path;

pub use bless::{Blessed, Blessing, bless, unified_diff};
pub use format::{Expect, ExpectFile, Expected, ReplaySpec};
pub use junit::junit_xml;
pub use metric::{BadMetricPath, Lookup, MetricPath};
pub use verdict::{GAPS_METRIC, Row, Tally, Verdict, dataset_order, evaluate, value_text};

/// An `expect.toml` that cannot be used: the file, the key (`expect[2].abs_tol`) and what was
/// expected.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CheckError {
    pub file: String,
    pub key: String,
    pub message: String,
}

impl CheckError {
    pub fn new(file: &Path, key: &str, message: String) -> CheckError {
        CheckError { file: file.display().to_string(), key: key.to_owned(), message }
    }
}

impl fmt::Display for CheckError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}: {}", self.file, self.key, self.message)
    }
}

impl std::error::Error for CheckError {}

impl crate::Kind for CheckError {
    fn kind(&self) -> crate::ErrorKind {
        crate::ErrorKind::Input
    }
}
