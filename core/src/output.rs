//! Outputs that never destroy data: every file and directory hrc writes is built under a
//! temporary name beside its target and renamed into place once complete, and a target that is
//! not hrc's to replace is refused before anything is written.
//!
//! A temporary is named with one suffix, `.NAME.PID.tmp` beside `NAME` (a rename across file
//! systems is not atomic, so it stays in the target's directory). Every live temporary is listed
//! in a process-wide registry: it is removed when its handle is dropped (on an error, or a panic
//! that unwinds), and [`remove_temps`] removes them all for a signal handler, which is the
//! binary's to install (the library never exits the process).
//!
//! A directory hrc writes holds [`MARKER`], one line naming its format and version
//! (`hrc.replay/1`). hrc replaces a directory only when it has that marker or is empty, unless
//! forced, and never one that holds an input of the run, forced or not: see [`OutputDir`] and
//! [`check_log`].

use std::fs::{self, File};
use std::io::{self, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, PoisonError};

/// The file that makes a directory one hrc wrote and may replace.
pub const MARKER: &str = ".hrc-output";

/// A kind of directory hrc writes: how messages call it, and the line its [`MARKER`] holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DirKind {
    pub what: &'static str,
    pub format: &'static str,
}

/// `hrc report`'s directory of tables, figures and `report.html`.
pub const REPORT_DIR: DirKind = DirKind { what: "report directory", format: "hrc.report/1" };

/// Why an output path is refused. `Input` is refused even when forced: replacing the output
/// would delete what the run reads.
#[derive(Debug, thiserror::Error)]
pub enum Refused {
    #[error(
        "{}: {} {}, an input of this run: writing there would destroy it (--force does not change that)",
        .path.display(), if *.same { "is" } else { "holds" }, .input.display()
    )]
    Input { path: PathBuf, input: PathBuf, same: bool },
    #[error("{}: exists and is a file, not a {} (use --force to replace it)", .path.display(), .kind.what)]
    File { path: PathBuf, kind: DirKind },
    #[error(
        "{}: exists and is not a {} hrc wrote (it has files and no {}; use --force to replace it and all it holds)",
        .path.display(), .kind.what, MARKER
    )]
    Foreign { path: PathBuf, kind: DirKind },
    #[error("{}: exists and is a directory, not a log", .path.display())]
    Directory { path: PathBuf },
    #[error("{}: exists and is not an MCAP log (use --force to replace it)", .path.display())]
    NotALog { path: PathBuf },
}

/// A refused output is the user's to change.
impl crate::Kind for Refused {
    fn kind(&self) -> crate::ErrorKind {
        crate::ErrorKind::Input
    }
}

/// The live temporaries. Once `closed` (by [`remove_temps`]), no temporary is made or moved
/// into place any more, so that a signal handler's clean-up is the last word.
#[derive(Debug)]
struct Registry {
    live: Vec<PathBuf>,
    closed: bool,
}

static REGISTRY: Mutex<Registry> = Mutex::new(Registry { live: Vec::new(), closed: false });

/// The registry, also after a panic elsewhere: its list stays valid whatever was interrupted.
fn registry() -> MutexGuard<'static, Registry> {
    REGISTRY.lock().unwrap_or_else(PoisonError::into_inner)
}

fn interrupted() -> io::Error {
    io::Error::new(io::ErrorKind::Interrupted, "interrupted: the temporary outputs were removed")
}

/// Removes every live temporary, and makes any later one fail to be made or moved into place:
/// for a signal handler, just before the process exits.
pub fn remove_temps() {
    let mut r = registry();
    r.closed = true;
    for path in r.live.drain(..) {
        remove_any(&path);
    }
}

/// Removes a file, a symbolic link (not what it points to) or a directory tree, if there.
fn remove_any(path: &Path) {
    let Ok(meta) = fs::symlink_metadata(path) else { return };
    let _ = if meta.is_dir() { fs::remove_dir_all(path) } else { fs::remove_file(path) };
}

fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// `.NAME.PID.SUFFIX` beside `target`: hidden, and one per process.
fn sibling(target: &Path, suffix: &str) -> io::Result<PathBuf> {
    let name = target.file_name().ok_or_else(|| {
        io::Error::new(io::ErrorKind::InvalidInput, format!("{}: no file or directory name", target.display()))
    })?;
    Ok(parent_dir(target).join(format!(".{}.{}.{suffix}", name.to_string_lossy(), std::process::id())))
}

/// The temporary name of `target`: `.NAME.PID.tmp` beside it.
fn temp_path(target: &Path) -> io::Result<PathBuf> {
    sibling(target, "tmp")
}

/// A registered temporary: removed when dropped, unless it was moved into place. Never dropped
/// while the registry is locked (its drop takes the lock).
#[derive(Debug)]
struct Temp {
    path: PathBuf,
}

impl Temp {
    /// Lets `make` create `path` and registers it, under the registry's lock so that a
    /// clean-up never misses it.
    fn make<T>(path: PathBuf, make: impl FnOnce(&Path) -> io::Result<T>) -> io::Result<(Temp, T)> {
        let mut r = registry();
        if r.closed {
            return Err(interrupted());
        }
        // A temporary of this name is a leftover of a killed process that had this PID.
        remove_any(&path);
        let value = make(&path)?;
        r.live.push(path.clone());
        Ok((Temp { path }, value))
    }

    /// Runs `place` (which moves the temporary away) and forgets the temporary if it succeeded,
    /// under the registry's lock, so that a clean-up finds it either still there or in place.
    fn place(self, place: impl FnOnce(&mut Registry, &Path) -> io::Result<()>) -> io::Result<()> {
        let placed = {
            let mut r = registry();
            if r.closed {
                Err(interrupted())
            } else {
                place(&mut r, &self.path).map(|()| r.live.retain(|p| *p != self.path))
            }
        };
        // Unlocked: removes the temporary if it was not placed.
        drop(self);
        placed
    }
}

impl Drop for Temp {
    fn drop(&mut self) {
        let mut r = registry();
        if let Some(i) = r.live.iter().position(|p| *p == self.path) {
            r.live.swap_remove(i);
            remove_any(&self.path);
        }
    }
}

/// A file written under its temporary name and moved over its target by
/// [`TempFile::persist`]; dropped before, it is removed.
#[derive(Debug)]
pub struct TempFile {
    temp: Temp,
    target: PathBuf,
}

impl TempFile {
    /// Creates the temporary of `target`, to be written through the file returned.
    pub fn create(target: &Path) -> io::Result<(TempFile, File)> {
        let (temp, file) = Temp::make(temp_path(target)?, |p| File::create(p))?;
        Ok((TempFile { temp, target: target.to_path_buf() }, file))
    }

    /// Where it is being written.
    pub fn path(&self) -> &Path {
        &self.temp.path
    }

    /// Moves the file over its target (the caller has synced it).
    pub fn persist(self) -> io::Result<()> {
        let TempFile { temp, target } = self;
        temp.place(|_, tmp| fs::rename(tmp, &target))
    }
}

/// Writes a file through its temporary, renamed over the target once complete, so that a
/// crash or an error midway never leaves a half-written output behind: the file is absent,
/// its old self, or complete.
pub fn write_atomically<F>(path: &Path, write: F) -> io::Result<()>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    let (temp, file) = TempFile::create(path)?;
    let mut out = BufWriter::new(file);
    write(&mut out)?;
    out.into_inner().map_err(io::IntoInnerError::into_error)?.sync_all()?;
    temp.persist()
}

/// An input of a run: where it is and, for a symbolic link, where the link itself lives (an
/// output that holds either would destroy it).
#[derive(Debug, Clone)]
struct Input {
    given: PathBuf,
    places: Vec<PathBuf>,
}

impl Input {
    fn new(given: &Path) -> Input {
        let link =
            given.file_name().and_then(|name| fs::canonicalize(parent_dir(given)).ok().map(|dir| dir.join(name)));
        let places = fs::canonicalize(given).ok().into_iter().chain(link).collect();
        Input { given: given.to_path_buf(), places }
    }

    fn inside(&self, dir: &Path) -> bool {
        self.places.iter().any(|p| p.starts_with(dir))
    }
}

/// Refuses `path` if it is or holds one of `inputs`.
fn input_at(path: &Path, inputs: &[Input]) -> Result<(), Refused> {
    let Ok(at) = fs::canonicalize(path) else { return Ok(()) };
    match inputs.iter().find(|i| i.inside(&at)) {
        Some(i) => {
            Err(Refused::Input { path: path.to_path_buf(), input: i.given.clone(), same: i.places.contains(&at) })
        }
        None => Ok(()),
    }
}

/// A directory output that may be written: it does not exist, is empty, or holds a
/// [`MARKER`] (or, forced, is anything else), and holds none of the run's inputs.
#[derive(Debug, Clone)]
pub struct OutputDir {
    path: PathBuf,
    kind: DirKind,
    inputs: Vec<Input>,
    force: bool,
}

impl OutputDir {
    /// Checks that `path` may be replaced by a directory of `kind` (see [`OutputDir`]).
    /// `inputs` are the files and directories the run reads; `force` allows replacing a file or
    /// a directory hrc did not write, never one that holds an input.
    pub fn check(path: &Path, kind: DirKind, inputs: &[&Path], force: bool) -> Result<OutputDir, Refused> {
        let inputs = inputs.iter().map(|p| Input::new(p)).collect();
        let out = OutputDir { path: path.to_path_buf(), kind, inputs, force };
        out.may_replace()?;
        Ok(out)
    }

    /// Adds inputs known only once the run's files are read (the files a cell names), and
    /// checks again.
    pub fn protect(&mut self, more: &[PathBuf]) -> Result<(), Refused> {
        self.inputs.extend(more.iter().map(|p| Input::new(p)));
        input_at(&self.path, &self.inputs)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn may_replace(&self) -> Result<(), Refused> {
        input_at(&self.path, &self.inputs)?;
        let Ok(meta) = fs::metadata(&self.path) else { return Ok(()) };
        if self.force {
            return Ok(());
        }
        let path = self.path.clone();
        if !meta.is_dir() {
            return Err(Refused::File { path, kind: self.kind });
        }
        let marked = self.path.join(MARKER).is_file();
        let empty = fs::read_dir(&self.path).is_ok_and(|mut entries| entries.next().is_none());
        if marked || empty { Ok(()) } else { Err(Refused::Foreign { path, kind: self.kind }) }
    }

    /// Swaps the complete temporary `tmp` with the target, the old one moved to `old` (and
    /// registered, to be removed). Checked again here: the target may have changed since.
    fn swap(&self, r: &mut Registry, tmp: &Path, old: &Path) -> io::Result<()> {
        self.may_replace().map_err(io::Error::other)?;
        let existed = fs::symlink_metadata(&self.path).is_ok();
        if existed {
            fs::rename(&self.path, old)?;
            r.live.push(old.to_path_buf());
        }
        if let Err(e) = fs::rename(tmp, &self.path) {
            // Put back; should that fail too, what was there stays at `old`, unregistered.
            if existed {
                let _ = fs::rename(old, &self.path);
                r.live.retain(|p| p != old);
            }
            return Err(e);
        }
        Ok(())
    }
}

/// Builds the directory `out` through its temporary, renamed into place once complete with
/// its [`MARKER`], so that it is either complete or absent: never half written. `build` fills
/// the temporary directory it is given; what was at `out` is replaced only when `build`
/// succeeded.
pub fn write_dir_atomically<T, E>(out: &OutputDir, build: impl FnOnce(&Path) -> Result<T, E>) -> Result<T, E>
where
    E: From<io::Error>,
{
    fs::create_dir_all(parent_dir(&out.path))?;
    let (temp, ()) = Temp::make(temp_path(&out.path)?, |p| fs::create_dir(p))?;
    let value = build(&temp.path)?;
    fs::write(temp.path.join(MARKER), format!("{}\n", out.kind.format))?;
    let old = sibling(&out.path, "old")?;
    temp.place(|r, tmp| out.swap(r, tmp, &old))?;
    let mut r = registry();
    if let Some(i) = r.live.iter().position(|p| *p == old) {
        r.live.swap_remove(i);
        remove_any(&old);
    }
    Ok(value)
}

/// Checks that `path` may be (re)written as an MCAP log: it is none of `inputs`, not a
/// directory, and, unless `force`, absent or an MCAP log already.
pub fn check_log(path: &Path, inputs: &[&Path], force: bool) -> Result<(), Refused> {
    let inputs: Vec<Input> = inputs.iter().map(|p| Input::new(p)).collect();
    input_at(path, &inputs)?;
    let Ok(meta) = fs::metadata(path) else { return Ok(()) };
    if meta.is_dir() {
        return Err(Refused::Directory { path: path.to_path_buf() });
    }
    if force || starts_with_magic(path) { Ok(()) } else { Err(Refused::NotALog { path: path.to_path_buf() }) }
}

fn starts_with_magic(path: &Path) -> bool {
    let mut head = [0u8; 8];
    File::open(path).and_then(|mut f| f.read_exact(&mut head)).is_ok() && head.as_slice() == mcap::MAGIC
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run directory as `hrc replay` names it.
    const RUNS: DirKind = DirKind { what: "run directory", format: "hrc.replay/1" };

    /// A fresh directory for one test.
    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("hrc-core-output-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn live_temps() -> Vec<PathBuf> {
        registry().live.clone()
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut n: Vec<String> =
            fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        n.sort();
        n
    }

    fn run_dir(path: &Path, inputs: &[&Path]) -> Result<OutputDir, Refused> {
        OutputDir::check(path, RUNS, inputs, false)
    }

    #[test]
    fn one_suffix_beside_the_target() {
        let tmp = temp_path(Path::new("runs/x.mcap")).unwrap();
        assert_eq!(tmp, Path::new(&format!("runs/.x.mcap.{}.tmp", std::process::id())));
        assert_eq!(temp_path(Path::new("x")).unwrap(), Path::new(&format!("./.x.{}.tmp", std::process::id())));
        assert!(temp_path(Path::new("..")).is_err());
    }

    #[test]
    fn a_file_is_complete_or_untouched() {
        let dir = scratch("file");
        let path = dir.join("out.csv");
        write_atomically(&path, |w| w.write_all(b"a,b\n1,2\n")).unwrap();
        assert_eq!(fs::read_to_string(&path).unwrap(), "a,b\n1,2\n");
        let err = write_atomically(&path, |w| {
            w.write_all(b"partial")?;
            Err(io::Error::other("disk full"))
        });
        assert!(err.is_err());
        assert_eq!(fs::read_to_string(&path).unwrap(), "a,b\n1,2\n", "old content kept");
        assert_eq!(names(&dir), ["out.csv"], "no temporary file left");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_temp_file_is_registered_until_persisted_or_dropped() {
        let dir = scratch("registry");
        let (a, _) = TempFile::create(&dir.join("a")).unwrap();
        let (b, mut file) = TempFile::create(&dir.join("b")).unwrap();
        assert!(live_temps().contains(&a.path().to_path_buf()) && live_temps().contains(&b.path().to_path_buf()));
        let (a_tmp, b_tmp) = (a.path().to_path_buf(), b.path().to_path_buf());
        file.write_all(b"b").unwrap();
        b.persist().unwrap();
        drop(a);
        assert!(!live_temps().contains(&a_tmp) && !live_temps().contains(&b_tmp));
        assert_eq!(names(&dir), ["b"]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_directory_is_complete_or_absent_and_marked() {
        let root = scratch("dir");
        let run = root.join("run");
        let out = run_dir(&run, &[]).unwrap();
        write_dir_atomically(&out, |d| fs::write(d.join("a.txt"), "1")).unwrap();
        assert_eq!(fs::read_to_string(run.join("a.txt")).unwrap(), "1");
        assert_eq!(fs::read_to_string(run.join(MARKER)).unwrap(), "hrc.replay/1\n");
        let failed: Result<(), io::Error> = write_dir_atomically(&out, |d| {
            fs::write(d.join("a.txt"), "2")?;
            Err(io::Error::other("replay failed"))
        });
        assert!(failed.is_err());
        assert_eq!(fs::read_to_string(run.join("a.txt")).unwrap(), "1", "the old run is kept");
        assert_eq!(names(&root), ["run"], "no temporary directory left");
        let out = run_dir(&run, &[]).expect("a marked directory may be replaced");
        write_dir_atomically(&out, |d| fs::write(d.join("b.txt"), "3")).unwrap();
        assert!(!run.join("a.txt").exists() && run.join("b.txt").exists(), "replaced whole");
        assert_eq!(names(&root), ["run"], "the old run removed");
        fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn files_and_foreign_directories_are_refused_unless_forced() {
        let root = scratch("refused");
        let file = root.join("file");
        fs::write(&file, "mine").unwrap();
        let e = run_dir(&file, &[]).unwrap_err();
        let text = format!("{}: exists and is a file, not a run directory (use --force", file.display());
        assert!(e.to_string().starts_with(&text), "{e}");
        let mine = root.join("mine");
        fs::create_dir(&mine).unwrap();
        assert!(run_dir(&mine, &[]).is_ok(), "an empty directory is fine");
        fs::write(mine.join("notes.txt"), "mine").unwrap();
        assert!(matches!(run_dir(&mine, &[]), Err(Refused::Foreign { .. })));
        let forced = OutputDir::check(&mine, RUNS, &[], true).unwrap();
        write_dir_atomically(&forced, |d| fs::write(d.join("a.txt"), "1")).unwrap();
        assert_eq!(names(&mine), [MARKER, "a.txt"]);
        fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_directory_that_is_or_holds_an_input_is_refused_even_forced() {
        let root = scratch("inputs");
        let session = root.join("s");
        fs::create_dir_all(&session).unwrap();
        let cell = session.join("cell.toml");
        fs::write(&cell, "x").unwrap();
        for out in [session.clone(), root.clone(), session.join(".")] {
            let e = OutputDir::check(&out, RUNS, &[&cell], true).unwrap_err();
            assert!(matches!(&e, Refused::Input { input, .. } if *input == cell), "{e}");
        }
        assert!(OutputDir::check(&session.join("runs"), RUNS, &[&cell], false).is_ok(), "inside is fine");
        // A link to an input elsewhere is an input too: replacing its directory deletes it.
        let links = root.join("links");
        fs::create_dir(&links).unwrap();
        fs::write(links.join(MARKER), "hrc.replay/1\n").unwrap();
        std::os::unix::fs::symlink(&cell, links.join("cell.toml")).unwrap();
        let e = OutputDir::check(&links, RUNS, &[&links.join("cell.toml")], true).unwrap_err();
        assert!(e.to_string().contains("an input of this run"), "{e}");
        fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_log_replaces_only_a_log_and_never_an_input() {
        let root = scratch("log");
        let scenario = root.join("scenario.toml");
        fs::write(&scenario, "x").unwrap();
        assert!(matches!(check_log(&scenario, &[&scenario], true), Err(Refused::Input { .. })));
        assert!(matches!(check_log(&root, &[], true), Err(Refused::Directory { .. })));
        let text = root.join("notes.mcap");
        fs::write(&text, "not a log").unwrap();
        assert!(matches!(check_log(&text, &[], false), Err(Refused::NotALog { .. })));
        assert!(check_log(&text, &[], true).is_ok());
        let log = root.join("log.mcap");
        fs::write(&log, [mcap::MAGIC, b"rest"].concat()).unwrap();
        assert!(check_log(&log, &[&scenario], false).is_ok());
        assert!(check_log(&root.join("new.mcap"), &[&scenario], false).is_ok());
        fs::remove_dir_all(&root).unwrap();
    }
}
