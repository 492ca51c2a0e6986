//! A simulated velocity-controlled arm at the robot rate, as the replay drives it.

use super::RobotModel;

/// Settings of the simulated arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Control period, s (500 Hz: 0.002).
    pub period_s: f64,
    /// Time constant of a first-order lag between command and speed, s; 0 for none.
    pub lag_s: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self { period_s: 0.002, lag_s: 0.0 }
    }
}

/// A velocity-controlled arm: each step takes a joint-speed command, clamps it to the joint
/// speed limits, follows it through the optional lag, limits the change of speed to the
/// acceleration limits, and integrates the position with the new speed held over the period
/// (a zero-order hold, as a velocity interface applies a command), clamped to the joint range. Deterministic: no clock, no noise.
#[derive(Debug, Clone)]
pub struct SimulatedArm {
    config: SimConfig,
    q: Vec<f64>,
    q_dot: Vec<f64>,
    /// (lower, upper, velocity, acceleration) per joint.
    limits: Vec<(f64, f64, f64, f64)>,
    /// The wanted change of speed of the current step, per joint.
    dv: Vec<f64>,
    time_s: f64,
}

impl SimulatedArm {
    pub fn new(model: &RobotModel, q0: &[f64], config: SimConfig) -> Self {
        Self {
            config,
            q: q0.to_vec(),
            q_dot: vec![0.0; q0.len()],
            limits: model
                .joints
                .iter()
                .map(|j| (j.limits.lower, j.limits.upper, j.limits.velocity, j.limits.acceleration))
                .collect(),
            dv: vec![0.0; q0.len()],
            time_s: 0.0,
        }
    }

    pub fn q(&self) -> &[f64] {
        &self.q
    }

    pub fn q_dot(&self) -> &[f64] {
        &self.q_dot
    }

    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    pub fn period_s(&self) -> f64 {
        self.config.period_s
    }

    /// Advances one period under the command `q_dot_cmd`.
    ///
    /// A change of speed beyond the acceleration limits is scaled down as a whole (every joint
    /// by the same factor) rather than clipped joint by joint: a command along the path's
    /// tangent then stays along it, so an arm that cannot brake as fast as a stop demands
    /// slows down along its path instead of leaving it.
    pub fn step(&mut self, q_dot_cmd: &[f64]) {
        let t = self.config.period_s;
        let follow = if self.config.lag_s > 0.0 { 1.0 - (-t / self.config.lag_s).exp() } else { 1.0 };
        let mut k: f64 = 1.0;
        for (j, &(_, _, v_max, a_max)) in self.limits.iter().enumerate() {
            // A NaN command is a fault upstream: hold still rather than propagate it.
            let cmd = if q_dot_cmd[j].is_nan() { 0.0 } else { q_dot_cmd[j].clamp(-v_max, v_max) };
            let dv = follow * (cmd - self.q_dot[j]);
            self.dv[j] = dv;
            if dv.abs() > a_max * t {
                k = k.min(a_max * t / dv.abs());
            }
        }
        for (j, &(lower, upper, _, _)) in self.limits.iter().enumerate() {
            let v_new = self.q_dot[j] + k * self.dv[j];
            let q_new = (self.q[j] + v_new * t).clamp(lower, upper);
            self.q_dot[j] = if q_new == lower || q_new == upper { 0.0 } else { v_new };
            self.q[j] = q_new;
        }
        self.time_s += t;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::UrModel;

    #[test]
    fn clamps_speed_and_acceleration() {
        let m = UrModel::Ur10e.model();
        let mut arm = SimulatedArm::new(&m, &[0.0; 6], SimConfig::default());
        arm.step(&[10.0, 0.0, 0.0, 0.0, 0.0, -10.0]);
        // The change keeps the direction of the clamped command (2.09, 0, ..., -3.14 rad/s):
        // joint 6 changes most and meets 5 rad/s^2, joint 1 in proportion.
        assert!((arm.q_dot()[5] + 5.0 * 0.002).abs() < 1e-15, "one period of 5 rad/s^2");
        assert!((arm.q_dot()[0] / arm.q_dot()[5] + 120.0 / 180.0).abs() < 1e-12, "{:?}", arm.q_dot());
        for _ in 0..1000 {
            arm.step(&[10.0, 0.0, 0.0, 0.0, 0.0, -10.0]);
        }
        assert!((arm.q_dot()[0] - 120f64.to_radians()).abs() < 1e-12);
        assert!((arm.q_dot()[5] + 180f64.to_radians()).abs() < 1e-12);
        assert!((arm.time_s() - 1001.0 * 0.002).abs() < 1e-12);
    }

    #[test]
    fn lag_slows_the_response_and_runs_are_deterministic() {
        let m = UrModel::Ur5e.model();
        let lagged = SimConfig { lag_s: 0.05, ..SimConfig::default() };
        let run = |c: SimConfig| {
            let mut arm = SimulatedArm::new(&m, &[0.0; 6], c);
            for _ in 0..100 {
                arm.step(&[0.5; 6]);
            }
            arm.q().to_vec()
        };
        assert!(run(lagged)[0] < run(SimConfig::default())[0]);
        assert_eq!(run(lagged), run(lagged));
    }
}
