//! "Never a bound weaker than with the unmutated input", checked tick by tick on the
//! `timeline.csv` of a replay that finished, against the same replay of the unmutated files
//! (the rule itself is in the module doc of `fuzz.rs`).

use std::path::Path;

use hrc_core::replay::cell::SafetySection;
use serde_json::Value;

/// The columns of `timeline.csv` the rule reads, one row per tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Tick {
    pub t_s: String,
    /// The text of `v_max_mps` (empty: the safety layer saw no human).
    pub v_max: String,
    pub distance_m: Option<f64>,
    pub stop: bool,
}

/// A finished replay: its ticks, its summary, and the SSM parameters it used (`settings.json`).
#[derive(Debug, Clone)]
pub struct Replay {
    pub ticks: Vec<Tick>,
    pub summary: Value,
    pub safety: SafetySection,
}

impl Replay {
    /// Reads a run directory of `hrc replay --scheduler levels`.
    pub fn read(dir: &Path) -> Result<Replay, String> {
        let text = |name: &str| {
            std::fs::read_to_string(dir.join(name)).map_err(|e| format!("{}: {e}", dir.join(name).display()))
        };
        let json = |name: &str| -> Result<Value, String> {
            serde_json::from_str(&text(name)?).map_err(|e| format!("{name} is not JSON: {e}"))
        };
        let settings = json("settings.json")?;
        let safety: SafetySection = serde_json::from_value(settings["safety"].clone())
            .map_err(|e| format!("settings.json: safety does not read back ({e}): {}", settings["safety"]))?;
        Ok(Replay { ticks: ticks(&text("timeline.csv")?)?, summary: json("summary.json")?, safety })
    }
}

fn ticks(csv: &str) -> Result<Vec<Tick>, String> {
    let mut lines = csv.lines();
    let header = lines.next().unwrap_or_default();
    if header != "t_s,task,s,alpha,v_max_mps,v_rh_mps,margin_mps,distance_m,stop" {
        return Err(format!("timeline.csv: header {header:?}"));
    }
    lines
        .enumerate()
        .map(|(i, l)| {
            let f: Vec<&str> = l.split(',').collect();
            let [t_s, _, _, _, v_max, _, _, distance, stop] = f[..] else {
                return Err(format!("timeline.csv: line {}: {l:?}", i + 2));
            };
            let distance_m = match distance {
                "" => None,
                d => Some(d.parse::<f64>().map_err(|e| format!("timeline.csv: line {}: distance {d:?}: {e}", i + 2))?),
            };
            Ok(Tick { t_s: t_s.into(), v_max: v_max.into(), distance_m, stop: stop == "true" })
        })
        .collect()
}

/// Which rule a mutation allows (see `fuzz.rs`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strictness {
    /// The human is where the unmutated run saw them, at the same ticks.
    SameMaps,
    /// The mutation may move when maps arrive (`latency.map_s`): only the run's own ticks.
    OwnTicks,
}

/// The strictness a mutation at `key` (a cell key path) allows: `latency.*` moves the maps.
pub fn strictness(key: &str) -> Strictness {
    if key.starts_with("latency") { Strictness::OwnTicks } else { Strictness::SameMaps }
}

/// The violations of the rule by `run` against `reference`, at most a few, each with its tick.
pub fn weaker(run: &Replay, reference: &Replay, strictness: Strictness) -> Vec<String> {
    let mut out = Vec::new();
    let ssm = run.safety.ssm;
    for (i, t) in run.ticks.iter().enumerate() {
        if let Some(d) = t.distance_m {
            match t.v_max.parse::<f64>() {
                Ok(v) if v.is_finite() && v >= 0.0 => {
                    let eq15 = ssm.v_max_mps(d);
                    if v > eq15 * (1.0 + 1e-9) + 1e-9 {
                        out.push(format!("t = {} s: v_max {v} m/s above Eq. 15's {eq15} m/s at {d} m", t.t_s));
                    }
                }
                _ => out.push(format!("t = {} s: the human at {d} m and v_max {:?}", t.t_s, t.v_max)),
            }
        } else if !(t.v_max.is_empty() || t.v_max.parse::<f64>().is_ok_and(|v| v.is_finite() && v >= 0.0)) {
            // With nobody seen there is no bound (empty), or the watchdog's stop (0).
            out.push(format!("t = {} s: v_max {:?} without a distance", t.t_s, t.v_max));
        }
        if strictness == Strictness::SameMaps
            && let Some(r) = reference.ticks.get(i).filter(|r| r.t_s == t.t_s)
            && let (Some(d), None, false) = (r.distance_m, t.distance_m, t.stop)
        {
            out.push(format!(
                "t = {} s: the unmutated run saw the human at {d} m; this one sees nobody and runs",
                t.t_s
            ));
        }
        if out.len() >= 3 {
            break;
        }
    }
    let outside = |r: &Replay| r.summary["safety"]["violations"]["outside_give_ups"].as_u64();
    if outside(run).unwrap_or(u64::MAX) > outside(reference).unwrap_or(0) {
        out.push(format!(
            "violations outside give-ups: {} (unmutated: {})",
            run.summary["safety"]["violations"]["outside_give_ups"],
            reference.summary["safety"]["violations"]["outside_give_ups"]
        ));
    }
    for key in ["stop_s", "slowed_s"] {
        if !run.summary["safety"][key].as_f64().is_some_and(|v| v.is_finite() && v >= 0.0) {
            out.push(format!("safety.{key} = {}", run.summary["safety"][key]));
        }
    }
    out
}
