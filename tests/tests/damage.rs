//! Damaged logs replayed end to end (issue 36, item 3): seeded bit flips and cuts in the chunks
//! of a copy of the bundled demo session's log. Whatever the damage, `hrc replay` exits 1, 2 or
//! 3 (never 0, never a panic or an abort), and every problem `hrc info` finds in the log is
//! named by the replay: in `summary.json` and as a warning on stderr when it ran (exit 3), in
//! its error when it could not (exit 1 or 2, e.g. no map could be read).

use std::path::{Path, PathBuf};

use hrc_tests::{json, run, stderr, temp_dir, workspace_root};
use serde_json::Value;

/// The bundled session whose log is damaged: the smallest, with a chunk per 0.3 s of its 60 s.
const SESSION: &str = "datasets/sessions/demo";
/// Opcode and length of an MCAP record: 9 bytes before its body.
const RECORD_HEAD: usize = 9;
/// A chunk record's body before its compressed data: start, end and uncompressed size (u64),
/// CRC (u32), compression (u32 length and text), compressed size (u64).
fn chunk_head(body: &[u8]) -> usize {
    let len = u32::from_le_bytes(body[28..32].try_into().unwrap()) as usize;
    32 + len + 8
}

/// A chunk record of the log: where it starts and its body's length.
#[derive(Debug, Clone, Copy)]
struct Chunk {
    at: usize,
    len: usize,
}

fn chunks(log: &[u8]) -> Vec<Chunk> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + RECORD_HEAD <= log.len() && log[pos] != 0x02 {
        let len = u64::from_le_bytes(log[pos + 1..pos + RECORD_HEAD].try_into().unwrap()) as usize;
        if log[pos] == 0x06 {
            out.push(Chunk { at: pos, len });
        }
        pos += RECORD_HEAD + len;
    }
    out
}

/// A seeded xorshift: the cases are the same on every run.
#[derive(Debug)]
struct Rng(u64);

impl Rng {
    fn below(&mut self, n: usize) -> usize {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 % n as u64) as usize
    }
}

/// What is done to a copy of the log.
#[derive(Debug, Clone)]
enum Damage {
    /// Bits flipped at these offsets.
    Flips(Vec<(usize, u8)>),
    /// The file cut at this length.
    Cut(usize),
}

impl Damage {
    fn apply(&self, log: &[u8]) -> Vec<u8> {
        let mut b = log.to_vec();
        match self {
            Damage::Flips(flips) => {
                for &(at, bit) in flips {
                    b[at] ^= 1 << bit;
                }
            }
            Damage::Cut(len) => b.truncate(*len),
        }
        b
    }
}

/// A byte of a chunk's compressed data.
fn in_data(rng: &mut Rng, log: &[u8], c: Chunk) -> usize {
    let body = c.at + RECORD_HEAD;
    let head = chunk_head(&log[body..]);
    body + head + rng.below(c.len - head)
}

/// The cases: flips in the compressed data of chunks drawn at random (and of the first, which
/// defines the channels, and of three at once), flips in chunk headers and opcodes, cuts inside
/// chunks.
fn cases(log: &[u8]) -> Vec<(String, Damage)> {
    let all = chunks(log);
    assert!(all.len() > 100, "{} chunks", all.len());
    let mut rng = Rng(0x36_da3a9e);
    let mut out = Vec::new();
    let bit = |rng: &mut Rng| rng.below(8) as u8;
    for k in 0..10 {
        let c = all[rng.below(all.len())];
        let at = in_data(&mut rng, log, c);
        out.push((format!("data-flip-{k}"), Damage::Flips(vec![(at, bit(&mut rng))])));
    }
    let at = in_data(&mut rng, log, all[0]);
    out.push(("first-chunk-flip".into(), Damage::Flips(vec![(at, bit(&mut rng))])));
    let three = (0..3)
        .map(|_| {
            let c = all[rng.below(all.len())];
            (in_data(&mut rng, log, c), bit(&mut rng))
        })
        .collect();
    out.push(("three-chunk-flips".into(), Damage::Flips(three)));
    for k in 0..4 {
        let c = all[rng.below(all.len())];
        let body = c.at + RECORD_HEAD;
        // The record's length, the chunk's uncompressed size, its CRC, its compressed size.
        let fields = [(c.at + 1, 8), (body + 16, 8), (body + 24, 4), (body + chunk_head(&log[body..]) - 8, 8)];
        let (start, n) = fields[k % fields.len()];
        out.push((format!("header-flip-{k}"), Damage::Flips(vec![(start + rng.below(n.min(3)), bit(&mut rng))])));
    }
    // A chunk's opcode 0x06 made 0x02 reads as a footer, 0x46 as a record of no known kind, 0x0e
    // as a metadata index (it parses: the bytes past one are not looked at).
    for (k, bit) in [2, 6, 3].into_iter().enumerate() {
        let c = all[rng.below(all.len())];
        out.push((format!("opcode-flip-{k}"), Damage::Flips(vec![(c.at, bit)])));
    }
    for k in 0..3 {
        let c = all[rng.below(all.len())];
        out.push((format!("cut-{k}"), Damage::Cut(c.at + 1 + rng.below(RECORD_HEAD + c.len - 1))));
    }
    out
}

/// The problems `hrc info` finds in a log: (file, detail).
fn info_problems(log: &Path) -> Vec<(String, String)> {
    let o = run(&["info", log.to_str().unwrap(), "--json"]);
    assert!(matches!(o.status.code(), Some(0 | 3)), "hrc info: {}", stderr(&o));
    let v = json(&o);
    v["problems"].as_array().unwrap().iter().map(pair).collect()
}

fn pair(p: &Value) -> (String, String) {
    (p["file"].as_str().unwrap().to_owned(), p["detail"].as_str().unwrap().to_owned())
}

/// A copy of the session whose log is `log`.
fn session_with(dir: &Path, log: &[u8]) -> PathBuf {
    let s = dir.join("s");
    std::fs::create_dir_all(&s).unwrap();
    for e in std::fs::read_dir(workspace_root().join(SESSION)).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x != "mcap") {
            std::fs::copy(&p, s.join(p.file_name().unwrap())).unwrap();
        }
    }
    std::fs::write(s.join("session.mcap"), log).unwrap();
    s
}

/// One case: what the replay did, checked against what `hrc info` finds.
fn check(dir: &Path, name: &str, log: &[u8]) -> Result<bool, String> {
    let case = dir.join(name);
    let session = session_with(&case, log);
    let expected = info_problems(&session.join("session.mcap"));
    let out = case.join("run");
    let o = run(&["replay", session.to_str().unwrap(), "--scheduler", "levels", "-o", out.to_str().unwrap()]);
    let e = stderr(&o);
    eprintln!("{name}: exit {:?}, {} problems in hrc info", o.status.code(), expected.len());
    let fail = |what: String| Err(format!("{name}: {what}\nhrc info: {expected:#?}\nstderr:\n{e}"));
    match o.status.code() {
        Some(3) => {
            let summary: Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
            let named: Vec<(String, String)> = summary["problems"].as_array().unwrap().iter().map(pair).collect();
            if named.is_empty() && !expected.is_empty() {
                return fail("exit 3 with problems: []".into());
            }
            for p in &expected {
                if !named.contains(p) {
                    return fail(format!("summary.json does not name {p:?}: {named:#?}"));
                }
                if !e.contains(&format!("hrc: warning: {}: {}", p.0, p.1)) {
                    return fail(format!("no warning for {p:?}"));
                }
            }
        }
        Some(1 | 2) => {
            if let Some(p) = expected.iter().find(|p| !e.contains(&p.1)) {
                return fail(format!("the error does not name {p:?}"));
            }
        }
        Some(0) if expected.is_empty() => {}
        code => return fail(format!("exit {code:?}")),
    }
    Ok(!expected.is_empty())
}

#[test]
fn every_problem_of_a_damaged_log_is_named_by_its_replay() {
    let dir = temp_dir("damage");
    let log = std::fs::read(workspace_root().join(SESSION).join("session.mcap")).unwrap();
    let cases = cases(&log);
    assert!(cases.len() >= 15);
    // Two at a time: each case is one replay of the whole job.
    let results: Vec<Result<bool, String>> = std::thread::scope(|scope| {
        let half = cases.len().div_ceil(2);
        let workers: Vec<_> = cases
            .chunks(half)
            .map(|part| {
                let (dir, log) = (&*dir, &log);
                scope.spawn(move || part.iter().map(|(name, d)| check(dir, name, &d.apply(log))).collect::<Vec<_>>())
            })
            .collect();
        workers.into_iter().flat_map(|w| w.join().unwrap()).collect()
    });
    let failures: Vec<&String> = results.iter().filter_map(|r| r.as_ref().err()).collect();
    assert!(
        failures.is_empty(),
        "{} of {} cases:\n{}",
        failures.len(),
        cases.len(),
        failures.iter().map(|s| s.as_str()).collect::<Vec<_>>().join("\n\n")
    );
    let damaged = results.iter().filter(|r| matches!(r, Ok(true))).count();
    assert!(damaged >= 15, "only {damaged} of {} cases damaged the log as hrc info sees it", cases.len());
}
