//! The safety state handed to the execution layer, and the watchdog that makes it fail safe.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::{
    DistanceQuery, ForbiddenZone, HumanSide, Proximity, RobotSide, SafetyError, SsmParams, VoxelGrid, find_intrusion,
};

/// How the safety layer turns maps into states.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    pub ssm: SsmParams,
    pub human_side: HumanSide,
    pub zones: Vec<ForbiddenZone>,
    /// The watchdog: a state older than this is a stop. Default 0.2 s, three missed maps at
    /// 15 Hz, the paper's map rate.
    pub max_map_age_ns: i64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            ssm: SsmParams::default(),
            human_side: HumanSide::default(),
            zones: Vec::new(),
            max_map_age_ns: 200_000_000,
        }
    }
}

impl SafetyConfig {
    pub fn validate(&self) -> Result<(), SafetyError> {
        self.ssm.validate()?;
        for z in &self.zones {
            z.validate()?;
        }
        if self.max_map_age_ns <= 0 {
            return Err(SafetyError::Parameter {
                field: "max_map_age_ns",
                expected: "a positive age",
                value: self.max_map_age_ns as f64,
            });
        }
        Ok(())
    }
}

/// Why the state demands a safety-rated stop (`delta_s = 0`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "cause")]
pub enum StopCause {
    /// No map has arrived yet.
    NoMap,
    /// The newest map is older than the watchdog allows.
    StaleMap { age_ns: i64 },
    /// The newest map could not be used; the text says why.
    MalformedMap { reason: String },
    /// A human-side cell is inside the named forbidden zone.
    ForbiddenZone { zone: String },
    /// Human cells are present but no robot to measure from: the distance is unknown.
    RobotNotSeen,
}

/// What the execution layer receives (`hrc_msgs/msg/SafetyState`, plus the cause of a stop).
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyState {
    /// Stamp of the map the state was computed from, ns (the query time for `NoMap`).
    pub stamp_ns: i64,
    /// Eq. 15, m/s; infinite when no human is in the map; 0 whenever `stop` is set.
    pub v_max_mps: f64,
    /// Eq. 4, unit vector from the closest robot point to the closest human cell; zero when
    /// there is no pair.
    pub n_rh: Vector3<f64>,
    /// Separation of that pair, m; infinite when no human is in the map, NaN when unknown.
    pub distance_m: f64,
    /// Safety-rated stop requested (`delta_s = 0`).
    pub stop: bool,
    pub cause: Option<StopCause>,
    /// Cells on the human side of the map (`n` in the paper's `n_RH` count of Fig. 13).
    pub human_cells: usize,
}

impl SafetyState {
    fn stop(stamp_ns: i64, cause: StopCause) -> Self {
        Self {
            stamp_ns,
            v_max_mps: 0.0,
            n_rh: Vector3::zeros(),
            distance_m: f64::NAN,
            stop: true,
            cause: Some(cause),
            human_cells: 0,
        }
    }
}

/// The safety layer as a state machine over maps: feed it maps with [`observe`], ask it for
/// the state at any time with [`state_at`].
///
/// [`observe`]: SafetyMonitor::observe
/// [`state_at`]: SafetyMonitor::state_at
///
/// # Example
///
/// A 4 m long map with a robot cell at one end and a human cell 2 m from it: the state is the
/// ISO/TS 15066 bound at their separation; once the map is older than the watchdog allows,
/// the state is a stop.
///
/// ```
/// use hrc_core::safety::{
///     Cell, CellState, GridGeometry, Label, RobotSide, SafetyConfig, SafetyMonitor, StopCause, VoxelGrid,
/// };
/// use nalgebra::Point3;
///
/// let mut monitor = SafetyMonitor::new(SafetyConfig::default())?;
/// let geometry = GridGeometry { origin_m: Point3::origin(), resolution_m: 0.1, size: [40, 4, 4] };
/// let mut map = VoxelGrid::filled(0, "cell", geometry, Cell::FREE)?;
/// map.set([0, 0, 0], Cell::new(CellState::Occupied, Label::Robot));
/// map.set([20, 0, 0], Cell::new(CellState::Occupied, Label::Human));
///
/// let state = monitor.observe(&map, RobotSide::Cells);
/// assert!(!state.stop);
/// assert!((state.distance_m - 2.0).abs() < 1e-9, "{}", state.distance_m);
/// // Eq. 15 with the default parameters (2 m/s human, 7.5 m/s^2 braking, C = 1.3 m).
/// let expected = 14.500225f64.sqrt() - 0.015 - 2.0;
/// assert!((state.v_max_mps - expected).abs() < 1e-12);
///
/// // The default watchdog allows 0.2 s without a new map.
/// assert_eq!(monitor.state_at(200_000_000), state);
/// let late = monitor.state_at(250_000_000);
/// assert!(late.stop && late.v_max_mps == 0.0);
/// assert_eq!(late.cause, Some(StopCause::StaleMap { age_ns: 250_000_000 }));
/// # Ok::<(), hrc_core::safety::SafetyError>(())
/// ```
#[derive(Debug)]
pub struct SafetyMonitor {
    config: SafetyConfig,
    query: DistanceQuery,
    latest: Option<SafetyState>,
}

impl SafetyMonitor {
    pub fn new(config: SafetyConfig) -> Result<Self, SafetyError> {
        config.validate()?;
        Ok(Self { config, query: DistanceQuery::new(), latest: None })
    }

    pub fn config(&self) -> &SafetyConfig {
        &self.config
    }

    /// Computes the state of one map and makes it the newest. Maps older than the newest one
    /// are still evaluated and returned but do not replace it.
    pub fn observe(&mut self, map: &VoxelGrid, robot: RobotSide<'_>) -> SafetyState {
        let c = &self.config;
        let stamp_ns = map.stamp_ns();
        let state = if let Some(hit) = find_intrusion(map, &c.zones, c.human_side) {
            SafetyState::stop(stamp_ns, StopCause::ForbiddenZone { zone: c.zones[hit.zone].name.clone() })
        } else {
            match self.query.closest(map, c.human_side, robot) {
                Proximity::NoHuman => SafetyState {
                    stamp_ns,
                    v_max_mps: f64::INFINITY,
                    n_rh: Vector3::zeros(),
                    distance_m: f64::INFINITY,
                    stop: false,
                    cause: None,
                    human_cells: 0,
                },
                Proximity::NoRobot { human_cells } => {
                    SafetyState { human_cells, ..SafetyState::stop(stamp_ns, StopCause::RobotNotSeen) }
                }
                Proximity::Pair(p) => SafetyState {
                    stamp_ns,
                    v_max_mps: c.ssm.v_max_mps(p.distance_m),
                    n_rh: p.n_rh,
                    distance_m: p.distance_m,
                    stop: false,
                    cause: None,
                    human_cells: p.human_cells,
                },
            }
        };
        self.replace_if_newer(state.clone());
        state
    }

    /// Records that a map arrived at `stamp_ns` but could not be used: until a good map newer
    /// than it arrives, the state is a stop.
    pub fn observe_malformed(&mut self, stamp_ns: i64, reason: impl Into<String>) {
        self.replace_if_newer(SafetyState::stop(stamp_ns, StopCause::MalformedMap { reason: reason.into() }));
    }

    fn replace_if_newer(&mut self, state: SafetyState) {
        if self.latest.as_ref().is_none_or(|l| state.stamp_ns >= l.stamp_ns) {
            self.latest = Some(state);
        }
    }

    /// The state the execution layer must obey at `now_ns`: the newest map's state, or a stop
    /// when there is none or it is older than `max_map_age_ns`.
    pub fn state_at(&self, now_ns: i64) -> SafetyState {
        match &self.latest {
            None => SafetyState::stop(now_ns, StopCause::NoMap),
            Some(s) => {
                let age_ns = now_ns.saturating_sub(s.stamp_ns);
                if age_ns > self.config.max_map_age_ns {
                    SafetyState::stop(s.stamp_ns, StopCause::StaleMap { age_ns })
                } else {
                    s.clone()
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::safety::{Cell, CellState, GridGeometry, Label};
    use nalgebra::Point3;

    const MS: i64 = 1_000_000;

    fn map(stamp_ns: i64, human_x: Option<u32>) -> VoxelGrid {
        let g = GridGeometry { origin_m: Point3::origin(), resolution_m: 0.1, size: [40, 4, 4] };
        let mut m = VoxelGrid::filled(stamp_ns, "cell", g, Cell::FREE).unwrap();
        m.set([0, 0, 0], Cell::new(CellState::Occupied, Label::Robot));
        if let Some(x) = human_x {
            m.set([x, 0, 0], Cell::new(CellState::Occupied, Label::Human));
        }
        m
    }

    #[test]
    fn state_follows_eq15() {
        let mut m = SafetyMonitor::new(SafetyConfig::default()).unwrap();
        let s = m.observe(&map(0, Some(20)), RobotSide::Cells);
        assert!(!s.stop);
        assert!((s.distance_m - 2.0).abs() < 1e-12);
        assert_eq!(s.v_max_mps, SsmParams::default().v_max_mps(s.distance_m));
        assert_eq!(s.n_rh, Vector3::x());
        let none = m.observe(&map(MS, None), RobotSide::Cells);
        assert_eq!((none.v_max_mps, none.stop), (f64::INFINITY, false));
    }

    #[test]
    fn watchdog_stops_on_missing_stale_and_malformed_maps() {
        let mut m = SafetyMonitor::new(SafetyConfig::default()).unwrap();
        let s = m.state_at(0);
        assert!(s.stop && s.v_max_mps == 0.0 && s.cause == Some(StopCause::NoMap));
        m.observe(&map(100 * MS, None), RobotSide::Cells);
        assert!(!m.state_at(300 * MS).stop, "exactly at the age limit is still fresh");
        let stale = m.state_at(300 * MS + 1);
        assert!(stale.stop && stale.v_max_mps == 0.0);
        assert_eq!(stale.cause, Some(StopCause::StaleMap { age_ns: 200 * MS + 1 }));
        m.observe_malformed(150 * MS, "cells: expected 640 bytes, got 12");
        let bad = m.state_at(160 * MS);
        assert!(bad.stop && matches!(bad.cause, Some(StopCause::MalformedMap { .. })));
        m.observe(&map(170 * MS, None), RobotSide::Cells);
        assert!(!m.state_at(171 * MS).stop, "a good map after the bad one clears the stop");
        // An old map arriving late does not replace the newest one.
        m.observe(&map(10 * MS, Some(5)), RobotSide::Cells);
        assert_eq!(m.state_at(171 * MS).v_max_mps, f64::INFINITY);
    }

    #[test]
    fn forbidden_zone_and_unseen_robot_stop() {
        let zones = vec![ForbiddenZone { name: "press".into(), min_m: [3.0, 0.0, 0.0], max_m: [4.0, 0.4, 0.4] }];
        let mut m = SafetyMonitor::new(SafetyConfig { zones, ..SafetyConfig::default() }).unwrap();
        let s = m.observe(&map(0, Some(35)), RobotSide::Cells);
        assert!(s.stop && s.v_max_mps == 0.0);
        assert_eq!(s.cause, Some(StopCause::ForbiddenZone { zone: "press".into() }));
        assert!(!m.observe(&map(0, Some(25)), RobotSide::Cells).stop);
        let mut no_robot = map(0, Some(25));
        no_robot.set([0, 0, 0], Cell::FREE);
        let s = m.observe(&no_robot, RobotSide::Cells);
        assert!(s.stop && s.cause == Some(StopCause::RobotNotSeen) && s.human_cells == 1);
    }

    #[test]
    fn bad_config_is_refused() {
        let c = SafetyConfig { max_map_age_ns: 0, ..SafetyConfig::default() };
        assert!(SafetyMonitor::new(c).is_err());
    }
}
