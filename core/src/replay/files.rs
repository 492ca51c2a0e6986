//! A session on disk: the log, the cell, the job and the events, found from what the user gave,
//! loaded and replayed.

use std::path::{Path, PathBuf};

use super::cell::{Cell, Override};
use super::engine::{ReplayConfig, ReplayInputs, run};
use super::record::Recorder;
use super::session::SessionReader;
use super::summary::ReplayOutput;
use super::world::{AfterLog, LoggedWorld, logged_task_events};
use super::{ReplayError, SessionError};
use crate::bag::{Bag, Problem};
use crate::schedule::{Events, Job};

/// The files of one session.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SessionFiles {
    pub bag: PathBuf,
    pub cell: PathBuf,
    pub job: PathBuf,
    pub events: Option<PathBuf>,
    /// The session's name: its directory's, else the log's file stem.
    pub name: String,
}

fn input(file: &Path, key: &str, message: impl Into<String>) -> ReplayError {
    ReplayError::Input { file: file.display().to_string(), key: key.to_owned(), message: message.into() }
}

impl SessionFiles {
    /// `session` is a session directory (`session.mcap`, `cell.toml`, `job.toml`, optionally
    /// `events.toml`) or a log (an `.mcap` file or a rosbag2 directory with `metadata.yaml`);
    /// the other paths, when given, override the directory's files.
    pub fn resolve(
        session: &Path,
        cell: Option<&Path>,
        job: Option<&Path>,
        events: Option<&Path>,
    ) -> Result<SessionFiles, ReplayError> {
        let is_session_dir = session.is_dir() && !session.join("metadata.yaml").exists();
        let stem =
            |p: &Path| p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "session".into());
        if is_session_dir {
            let at = |name: &str| session.join(name);
            let bag = at("session.mcap");
            if !bag.exists() {
                return Err(input(
                    session,
                    "session.mcap",
                    "a session directory holds session.mcap (the log), cell.toml and job.toml",
                ));
            }
            let pick = |given: Option<&Path>, name: &str| -> Result<PathBuf, ReplayError> {
                match given {
                    Some(p) => Ok(p.to_path_buf()),
                    None if at(name).exists() => Ok(at(name)),
                    None => Err(input(
                        session,
                        name,
                        format!(
                            "missing: expected {name} in the session directory or --{}",
                            name.trim_end_matches(".toml")
                        ),
                    )),
                }
            };
            let events = events.map(Path::to_path_buf).or_else(|| Some(at("events.toml")).filter(|p| p.exists()));
            let name = session.canonicalize().ok().as_deref().map_or_else(|| stem(session), stem);
            return Ok(SessionFiles { bag, cell: pick(cell, "cell.toml")?, job: pick(job, "job.toml")?, events, name });
        }
        if !session.exists() {
            return Err(input(
                session,
                "(path)",
                "no such file or directory: expected a session directory, an .mcap file or a rosbag2 directory",
            ));
        }
        let need = |p: Option<&Path>, flag: &str| {
            p.map(Path::to_path_buf).ok_or_else(|| {
                input(session, flag, format!("a log alone does not say the cell and the job: give --{flag}"))
            })
        };
        Ok(SessionFiles {
            bag: session.to_path_buf(),
            cell: need(cell, "cell")?,
            job: need(job, "job")?,
            events: events.map(Path::to_path_buf),
            name: stem(session),
        })
    }
}

/// What a run needs besides its world: the cell, the job and the events checked against it
/// (no events without a file). A replay and a recording load them alike.
pub fn load_inputs(
    cell_file: &Path,
    job_file: &Path,
    events_file: Option<&Path>,
    overrides: &[Override],
) -> Result<(Cell, Job, Events), ReplayError> {
    let cell = Cell::load(cell_file, overrides)?;
    let job = Job::load(job_file)?;
    cell.check_job(&job, job_file)?;
    let events = match events_file {
        // A task the events add needs its motions in the cell, as the job's tasks do.
        Some(p) => Events::load_in_cell(p, &job, &|id| cell.robot_task(id).is_some())?,
        None => Events::default(),
    };
    Ok((cell, job, events))
}

/// A session loaded and checked, ready to replay (several times: both schedulers).
#[derive(Debug)]
pub struct LoadedSession {
    pub files: SessionFiles,
    pub bag: Bag,
    pub cell: Cell,
    pub job: Job,
    pub events: Events,
}

impl LoadedSession {
    pub fn load(files: SessionFiles, overrides: &[Override]) -> Result<LoadedSession, ReplayError> {
        let (cell, job, events) = load_inputs(&files.cell, &files.job, files.events.as_deref(), overrides)?;
        let bag = Bag::open(&files.bag)?;
        // A log without maps cannot be replayed: say so now, naming it.
        if let Err(e) = SessionReader::new(&bag, None, 1_000_000) {
            return Err(input(&files.bag, crate::bag::topics::FUSED_MAP, e.to_string()));
        }
        Ok(LoadedSession { files, bag, cell, job, events })
    }

    /// Replays the session through the stack with `config`, recording into `recorder`.
    pub fn replay(
        &self,
        config: &ReplayConfig,
        after_log: AfterLog,
        recorder: &mut dyn Recorder,
    ) -> Result<ReplayOutput, ReplayError> {
        let (out, mut event_problems) =
            self.with_world(after_log, |world, inputs| run(world, inputs, config, recorder))?;
        let mut out = out?;
        // Damage in the events topic counts like damage anywhere else, once.
        event_problems.retain(|p| !out.summary.problems.iter().any(|q| q.detail == p.detail));
        out.summary.problems.extend(event_problems.iter().map(Into::into));
        Ok(out)
    }

    /// The log as the world of a replay, and what the engine runs on besides it, handed to
    /// `f` (to [`run`], or to an [`Engine`](super::Engine) stepped by the caller); beside
    /// `f`'s result, the problems met reading the log's task events.
    pub fn with_world<T>(
        &self,
        after_log: AfterLog,
        f: impl FnOnce(&mut LoggedWorld<'_>, ReplayInputs<'_>) -> T,
    ) -> Result<(T, Vec<Problem>), ReplayError> {
        let (logged, event_problems) = logged_task_events(&self.bag);
        let reader = SessionReader::new(&self.bag, None, 1_000_000)?;
        let mut world = LoggedWorld::new(reader, after_log).ok_or(SessionError::NoMaps)?;
        let bag_name = self.files.bag.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let inputs = ReplayInputs {
            cell: &self.cell,
            job: &self.job,
            events: &self.events,
            logged: &logged,
            bag_name: &bag_name,
        };
        Ok((f(&mut world, inputs), event_problems))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::ExpectFile;

    fn datasets() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/sessions")
    }

    #[test]
    fn every_bundled_session_loads_with_its_overrides() {
        let mut n = 0;
        for dir in std::fs::read_dir(datasets()).unwrap() {
            let expect = dir.unwrap().path().join("expect.toml");
            let Ok(file) = ExpectFile::load(&expect) else { continue };
            let r = &file.replay;
            load_inputs(&r.cell, &r.job, r.events.as_deref(), &r.set)
                .unwrap_or_else(|e| panic!("{}: {}", expect.display(), crate::error_chain(&e)));
            n += 1;
        }
        assert!(n >= 6, "{n} sessions");
    }

    /// The same task in the demo's job.toml is refused without a [[robot_task]]; from events
    /// it was accepted and done in place, the robot not moving.
    #[test]
    fn events_are_checked_against_the_cell_and_named() {
        let dir = std::env::temp_dir().join(format!("hrc-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let demo = datasets().join("demo");
        let events = dir.join("events.toml");
        let refused = |text: &str| {
            std::fs::write(&events, text).unwrap();
            let e = load_inputs(&demo.join("cell.toml"), &demo.join("job.toml"), Some(&events), &[]).unwrap_err();
            assert!(matches!(e, ReplayError::Schedule(_)), "{e:?}");
            e.to_string()
        };
        let robot = "[[add]]\nat_s = 1.0\ntask = { id = \"r9\", robot = { time_s = 2.0, cost = 0.1 } }\n";
        let e = refused(robot);
        let at = format!("{}: add[0].task.robot: ", events.display());
        assert!(e.starts_with(&at) && e.contains("no [[robot_task]] with id = \"r9\""), "{e}");
        let e = refused(&robot.replace("r9", "r1"));
        assert!(e.contains("add[0].task.id: \"r1\" is already the id of task[0] of the job"), "{e}");
        let e = refused("[[duration]]\ntask = \"h1\"\ntime_s = 1e10\n");
        assert!(
            e.starts_with(&format!("{}: duration[0].time_s: expected a value in (0, 86400] s", events.display())),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
