//! `hrc ssm`: the ISO/TS 15066 speed bound of Eq. 15 for a separation, or its curve.

use std::io::Write;

use anyhow::Context;
use hrc_core::safety::SsmParams;
use hrc_reports::Table;
use serde_json::json;

use super::{non_negative, positive, print_json};
use crate::exit::{Outcome, UsageError};

/// The speed bound v_max (ISO/TS 15066 speed and separation monitoring, paper Eq. 15).
///
/// v_max is the largest speed at which the robot may move towards the human when they are
/// DISTANCE apart, such that it can still stop before the protective separation distance
/// S_p = v_h (v_r/a_max + T_r) + v_r T_r + v_r^2/(2 a_max) + C + Z_d + Z_r is violated.
/// Below C + Z_d + Z_r the bound is 0: the robot must stand still.
///
/// Defaults are the paper's Fig. 4 values. Examples:
///
///   hrc ssm --distance 2.0
///
///   hrc ssm --curve 0:4:0.05 > fig4.csv
///
///   hrc ssm --distance 1.5 --v-human 1.6 --c 0.85 --json
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("what").required(true).args(["distance", "curve"])))]
pub struct Args {
    /// Separation between the closest human and robot points, m.
    #[arg(long, value_name = "M", value_parser = non_negative, allow_negative_numbers = true)]
    distance: Option<f64>,
    /// The curve v_max(distance) from FROM to TO (inclusive) every STEP metres, as CSV with
    /// columns distance_m,v_max_mps (the data of the paper's Fig. 4).
    #[arg(long, value_name = "FROM:TO:STEP", value_parser = parse_curve, allow_hyphen_values = true)]
    curve: Option<Curve>,
    #[command(flatten)]
    params: SsmArgs,
    /// Print one JSON object instead of text (with --curve: the points under "curve").
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Clone, Copy)]
struct Curve {
    from_m: f64,
    to_m: f64,
    step_m: f64,
}

/// At most this many points: a typo like 0:100:0.000001 should not print 10^8 lines.
const MAX_CURVE_POINTS: f64 = 1e6;

fn parse_curve(s: &str) -> Result<Curve, String> {
    let parts: Vec<&str> = s.split(':').collect();
    let [from, to, step] = parts[..] else {
        return Err(format!("expected FROM:TO:STEP in metres, like 0:4:0.05, got {s:?}"));
    };
    let (from_m, to_m, step_m) = (
        non_negative(from).map_err(|e| format!("FROM: {e}"))?,
        non_negative(to).map_err(|e| format!("TO: {e}"))?,
        positive(step).map_err(|e| format!("STEP: {e}"))?,
    );
    if to_m < from_m {
        return Err(format!("TO ({to_m}) must not be below FROM ({from_m})"));
    }
    if (to_m - from_m) / step_m > MAX_CURVE_POINTS {
        return Err(format!("{s} has more than {MAX_CURVE_POINTS} points; use a larger STEP"));
    }
    Ok(Curve { from_m, to_m, step_m })
}

/// The SSM parameters as flags, shared by every command that computes the bound.
#[derive(Debug, Clone, clap::Args)]
pub struct SsmArgs {
    /// v_h, the human's speed towards the robot, m/s (ISO 13855: 1.6 for walking).
    #[arg(long, value_name = "M/S", default_value_t = SsmParams::default().v_human_mps, value_parser = non_negative, allow_negative_numbers = true)]
    v_human: f64,
    /// a_max, the robot's braking deceleration, m/s^2.
    #[arg(long, value_name = "M/S^2", default_value_t = SsmParams::default().a_max_mps2, value_parser = positive, allow_negative_numbers = true)]
    a_max: f64,
    /// T_r, the robot system's reaction time, s.
    #[arg(long, value_name = "S", default_value_t = SsmParams::default().t_reaction_s, value_parser = non_negative, allow_negative_numbers = true)]
    t_reaction: f64,
    /// C, the sensing system's intrusion distance, m (0.85 for body detection, ISO 13855).
    #[arg(long, value_name = "M", default_value_t = SsmParams::default().c_m, value_parser = non_negative, allow_negative_numbers = true)]
    c: f64,
    /// Z_d, the human position uncertainty, m.
    #[arg(long, value_name = "M", default_value_t = SsmParams::default().z_d_m, value_parser = non_negative, allow_negative_numbers = true)]
    z_d: f64,
    /// Z_r, the robot position uncertainty, m.
    #[arg(long, value_name = "M", default_value_t = SsmParams::default().z_r_m, value_parser = non_negative, allow_negative_numbers = true)]
    z_r: f64,
}

impl SsmArgs {
    /// The parameters, validated (a bad combination is a usage error).
    pub fn params(&self) -> anyhow::Result<SsmParams> {
        let p = SsmParams {
            v_human_mps: self.v_human,
            a_max_mps2: self.a_max,
            t_reaction_s: self.t_reaction,
            c_m: self.c,
            z_d_m: self.z_d,
            z_r_m: self.z_r,
        };
        p.validate().map_err(|e| UsageError(e.to_string()))?;
        Ok(p)
    }
}

pub fn params_json(p: &SsmParams) -> serde_json::Value {
    json!({
        "v_human_mps": p.v_human_mps,
        "a_max_mps2": p.a_max_mps2,
        "t_reaction_s": p.t_reaction_s,
        "c_m": p.c_m,
        "z_d_m": p.z_d_m,
        "z_r_m": p.z_r_m,
    })
}

/// The distances of a curve, computed from the index (no accumulated rounding) and rounded
/// to the nanometre so that 0.1 * 3 prints as 0.3.
fn curve_points(c: Curve) -> impl Iterator<Item = f64> {
    let n = ((c.to_m - c.from_m) / c.step_m + 1e-9).floor() as u64;
    (0..=n).map(move |i| ((c.from_m + i as f64 * c.step_m) * 1e9).round() / 1e9)
}

pub fn run(args: &Args) -> anyhow::Result<Outcome> {
    let p = args.params.params()?;
    if let Some(curve) = args.curve {
        let mut table = Table::new(["distance_m", "v_max_mps"]);
        for d in curve_points(curve) {
            table.push(vec![d.into(), p.v_max_mps(d).into()]);
        }
        if args.json {
            print_json(&json!({ "params": params_json(&p), "curve": table.to_json_records() }))?;
        } else {
            let mut out = std::io::stdout().lock();
            table.write_csv(&mut out).context("writing the curve")?;
            out.flush()?;
        }
    } else if let Some(d) = args.distance {
        let v = p.v_max_mps(d);
        if args.json {
            print_json(&json!({ "distance_m": d, "v_max_mps": v, "params": params_json(&p) }))?;
        } else {
            let mut out = std::io::stdout().lock();
            writeln!(out, "v_max {v:.6} m/s at a separation of {d} m")?;
            writeln!(
                out,
                "  v_h {} m/s, a_max {} m/s^2, T_r {} s, C {} m, Z_d {} m, Z_r {} m; the robot must stand still up to {} m",
                p.v_human_mps,
                p.a_max_mps2,
                p.t_reaction_s,
                p.c_m,
                p.z_d_m,
                p.z_r_m,
                p.intrusion_m()
            )?;
        }
    }
    Ok(Outcome::Complete)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_parsing_and_points() {
        let c = parse_curve("0:0.3:0.1").unwrap();
        assert_eq!(curve_points(c).collect::<Vec<_>>(), vec![0.0, 0.1, 0.2, 0.3]);
        assert!(parse_curve("1:0:0.1").is_err());
        assert!(parse_curve("0:1").is_err());
        assert!(parse_curve("0:1:0").unwrap_err().contains("STEP"));
        assert!(parse_curve("-1:1:0.1").unwrap_err().contains("FROM"));
        assert!(parse_curve("0:1e9:0.0001").is_err());
    }
}
