//! Running one `hrc` process under a time limit, and the checks every case gets: its exit, the
//! inputs it must not touch, the output it must write whole or not at all, the temporary files
//! it must not leave.

use std::collections::BTreeMap;
use std::hash::{DefaultHasher, Hasher};
use std::io::Read;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// How long one process may run: `HRC_FUZZ_TIMEOUT_S`, default 60 s, far beyond what a debug
/// build needs for any case of the bundled sessions: a case still running then hangs.
pub fn time_limit() -> Duration {
    let s = std::env::var("HRC_FUZZ_TIMEOUT_S").ok().and_then(|v| v.parse::<f64>().ok()).unwrap_or(60.0);
    Duration::from_secs_f64(s.max(1.0))
}

/// What one process did.
#[derive(Debug)]
pub struct Exit {
    pub command: String,
    pub status: Option<ExitStatus>,
    /// Killed by us at the time limit.
    pub timed_out: bool,
    pub stderr: String,
}

impl Exit {
    pub fn code(&self) -> Option<i32> {
        self.status.and_then(|s| s.code())
    }

    /// Exited by itself with 0 or 3: it finished and wrote what it writes.
    pub fn finished(&self) -> bool {
        matches!(self.code(), Some(0 | 3))
    }

    /// The exit rule: 0, 1, 2 or 3; never a panic (101), an abort (134), a signal or a hang.
    pub fn check(&self) -> Result<(), String> {
        let tail = || tail(&self.stderr);
        if self.timed_out {
            return Err(format!("hang: still running after {:?} (killed); stderr: {}", time_limit(), tail()));
        }
        match (self.code(), self.status.and_then(|s| s.signal())) {
            (Some(0..=3), _) => Ok(()),
            (Some(101), _) => Err(format!("panic (exit 101): {}", tail())),
            (Some(134), _) | (_, Some(6)) => Err(format!("abort (exit 134): {}", tail())),
            (Some(c), _) => Err(format!("exit {c} is not one of 0, 1, 2, 3: {}", tail())),
            (None, Some(s)) => Err(format!("killed by signal {s}: {}", tail())),
            (None, None) => Err("no exit status".into()),
        }
    }
}

/// The last lines of a process's stderr, for a failure message.
pub fn tail(text: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(6)..].join(" | ")
}

/// The error a process ended with: stderr from its last `hrc: usage:` or `hrc: error:` on
/// (empty: none).
pub fn message(exit: &Exit) -> &str {
    let at = ["hrc: usage:", "hrc: error:"].iter().filter_map(|p| exit.stderr.rfind(p)).max();
    at.map_or("", |i| &exit.stderr[i..])
}

/// Runs `hrc ARGS` in `cwd`; past [`time_limit`] it gets SIGINT (as Ctrl-C would), then SIGKILL.
pub fn hrc(cwd: &Path, args: &[String]) -> Exit {
    let command = format!("hrc {}", args.join(" "));
    let mut child = Command::new(hrc_tests::hrc_path())
        .args(args)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawning hrc");
    let err = drain(child.stderr.take());
    let (status, timed_out) = wait_limited(&mut child, time_limit());
    let text =
        |h: std::thread::JoinHandle<Vec<u8>>| String::from_utf8_lossy(&h.join().unwrap_or_default()).into_owned();
    Exit { command, status, timed_out, stderr: text(err) }
}

fn drain<R: Read + Send + 'static>(pipe: Option<R>) -> std::thread::JoinHandle<Vec<u8>> {
    std::thread::spawn(move || {
        let mut bytes = Vec::new();
        if let Some(mut p) = pipe {
            let _ = p.read_to_end(&mut bytes);
        }
        bytes
    })
}

/// Waits for `child` up to `limit`; then interrupts it and, 5 s later, kills it.
fn wait_limited(child: &mut Child, limit: Duration) -> (Option<ExitStatus>, bool) {
    if let Some(s) = wait_until(child, Instant::now() + limit) {
        return (Some(s), false);
    }
    interrupt(child.id());
    if let Some(s) = wait_until(child, Instant::now() + Duration::from_secs(5)) {
        return (Some(s), true);
    }
    let _ = child.kill();
    (child.wait().ok(), true)
}

/// Polls `child` until it exits or `deadline` passes (std has no wait with a timeout).
pub fn wait_until(child: &mut Child, deadline: Instant) -> Option<ExitStatus> {
    loop {
        if let Ok(Some(s)) = child.try_wait() {
            return Some(s);
        }
        if Instant::now() >= deadline {
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// SIGINT to `pid`, through kill(1): the workspace forbids `unsafe`, and libc's kill is.
pub fn interrupt(pid: u32) {
    let _ = Command::new("kill").args(["-INT", &pid.to_string()]).status();
}

/// A file's length and hash, or a directory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Entry {
    Dir,
    File { bytes: u64, hash: u64 },
}

/// Every entry below a root (the root itself at the empty path); empty when the root is absent.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Snapshot(pub BTreeMap<PathBuf, Entry>);

impl Snapshot {
    pub fn of(root: &Path) -> Snapshot {
        let mut s = Snapshot::default();
        s.add(root, Path::new(""));
        s
    }

    fn add(&mut self, path: &Path, rel: &Path) {
        let Ok(meta) = std::fs::symlink_metadata(path) else { return };
        if meta.is_dir() {
            self.0.insert(rel.to_path_buf(), Entry::Dir);
            let mut names: Vec<_> = std::fs::read_dir(path).into_iter().flatten().flatten().collect();
            names.sort_by_key(|e| e.file_name());
            for e in names {
                self.add(&e.path(), &rel.join(e.file_name()));
            }
        } else {
            let bytes = std::fs::read(path).unwrap_or_default();
            let mut h = DefaultHasher::new();
            h.write(&bytes);
            self.0.insert(rel.to_path_buf(), Entry::File { bytes: bytes.len() as u64, hash: h.finish() });
        }
    }

    /// The entries of `self` that `after` lost or changed, skipping those below `except`
    /// (relative paths), and the entries `after` gained outside `except`.
    pub fn changes(&self, after: &Snapshot, except: &[PathBuf]) -> Vec<String> {
        let skip = |p: &Path| except.iter().any(|e| !e.as_os_str().is_empty() && p.starts_with(e));
        let mut out = Vec::new();
        for (p, e) in &self.0 {
            match after.0.get(p) {
                _ if skip(p) => {}
                None => out.push(format!("{} removed", shown(p))),
                Some(a) if a != e => out.push(format!("{} changed", shown(p))),
                Some(_) => {}
            }
        }
        for p in after.0.keys().filter(|p| !self.0.contains_key(*p) && !skip(p)) {
            out.push(format!("{} added", shown(p)));
        }
        out
    }
}

fn shown(p: &Path) -> String {
    if p.as_os_str().is_empty() { "(the root)".into() } else { p.display().to_string() }
}

/// Files a writer leaves when it does not clean up: `.NAME.PID.tmp`, `.NAME.PID.old`.
pub fn leftovers(root: &Path) -> Vec<String> {
    Snapshot::of(root).0.into_keys().filter(|p| is_leftover(p)).map(|p| p.display().to_string()).collect()
}

fn is_leftover(path: &Path) -> bool {
    path.iter().any(|part| {
        let name = part.to_string_lossy();
        name.ends_with(".tmp") || name.contains(".tmp.") || name.ends_with(".old")
    })
}

/// One process of a case and what it may touch.
#[derive(Debug)]
pub struct Case {
    /// The case's own directory: inputs, outputs, the working directory.
    pub dir: PathBuf,
    pub args: Vec<String>,
    /// The output the command writes (its `-o`), inside `dir`.
    pub out: Option<PathBuf>,
    /// Files the command must write when it finishes (exit 0 or 3), relative to `out`.
    pub complete: Vec<PathBuf>,
}

impl Case {
    pub fn new(dir: &Path, args: Vec<String>) -> Case {
        Case { dir: dir.to_path_buf(), args, out: None, complete: Vec::new() }
    }

    pub fn out(mut self, out: &Path, complete: &[&str]) -> Case {
        self.out = Some(out.to_path_buf());
        self.complete = complete.iter().map(PathBuf::from).collect();
        self
    }

    /// Runs the case once and checks the rules every command obeys; the exit and the problems
    /// found (empty: none).
    pub fn run(&self) -> (Exit, Vec<String>) {
        let out_rel =
            self.out.as_deref().and_then(|o| new_ancestor(o).strip_prefix(&self.dir).ok()).map(Path::to_path_buf);
        let before = Snapshot::of(&self.dir);
        let out_before = self.out.as_deref().map(Snapshot::of);
        let exit = hrc(&self.dir, &self.args);
        let mut problems: Vec<String> = exit.check().err().into_iter().collect();
        let after = Snapshot::of(&self.dir);
        // Inputs: everything that was there before, apart from the output it was told to write
        // (and the folders it may make to hold it).
        let except: Vec<PathBuf> = out_rel.clone().into_iter().collect();
        let after_kept = Snapshot(after.0.into_iter().filter(|(p, _)| !is_leftover(p)).collect());
        for c in before.changes(&after_kept, &except) {
            problems.push(format!("input or bystander file {c}"));
        }
        if let (Some(out), Some(out_before)) = (&self.out, &out_before) {
            if exit.finished() {
                // An empty name is the output itself (a log).
                for f in self.complete.iter().map(|f| if f.as_os_str().is_empty() { out.clone() } else { out.join(f) })
                {
                    if !f.exists() {
                        problems.push(format!("finished (exit {:?}) without {}", exit.code(), f.display()));
                    }
                }
            } else if Snapshot::of(out) != *out_before {
                let was = if out_before.0.is_empty() { "absent" } else { "there" };
                problems.push(format!("failed, yet its output {} (before: {was}) was changed", out.display()));
            }
        }
        for l in leftovers(&self.dir) {
            problems.push(format!("temporary file left: {l}"));
        }
        (exit, problems)
    }
}

/// The outermost of `out` and its folders that does not exist yet (`out` when it exists).
fn new_ancestor(out: &Path) -> &Path {
    let mut top = out;
    while let Some(parent) = top.parent().filter(|p| !p.as_os_str().is_empty() && !p.exists()) {
        top = parent;
    }
    top
}

/// The failures of a fuzz test, printed as they come and listed at its end.
#[derive(Debug, Default)]
pub struct Findings {
    pub cases: usize,
    pub failed: Vec<String>,
}

impl Findings {
    /// Records the problems of one case (none: it passed).
    pub fn record(&mut self, case: &str, exit: &Exit, problems: Vec<String>) {
        self.cases += 1;
        if problems.is_empty() {
            return;
        }
        let line = format!("{case}\n    {}\n    problems: {}", exit.command, problems.join("; "));
        eprintln!("FUZZ FAIL {line}");
        self.failed.push(line);
    }

    /// Panics with every failure, and how to run them again.
    pub fn assert_none(&self, test: &str) {
        assert!(
            self.failed.is_empty(),
            "{test}: {} of {} cases failed (seed {}; rerun with HRC_FUZZ_SEED={} HRC_FUZZ_CASES=...):\n{}",
            self.failed.len(),
            self.cases,
            super::seed(),
            super::seed(),
            self.failed.join("\n")
        );
    }
}
