//! The safety state handed to the execution layer, and the watchdog that makes it fail safe.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::{
    Capsule, ClosestPair, DistanceQuery, ForbiddenZone, HumanSide, Proximity, RobotSide, SafetyError, SsmParams,
    VoxelGrid, find_intrusion,
};
use crate::limits::MAP_AGE_S;

/// How the safety layer turns maps into states.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    pub ssm: SsmParams,
    pub human_side: HumanSide,
    pub zones: Vec<ForbiddenZone>,
    /// The watchdog: a state older than this is a stop. Default 0.2 s, three missed maps at
    /// 15 Hz, the paper's map rate; at most [`MAP_AGE_S`], so that the watchdog is one.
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
        // In seconds, the unit of the documented range; every age it allows converts exactly.
        let age_s = self.max_map_age_ns as f64 / 1e9;
        MAP_AGE_S.check(age_s).map_err(|range| SafetyError::OutOfRange { field: "max_map_age_s", range })?;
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
    /// A number the bound depends on is NaN or infinite where it must be finite: the robot's
    /// geometry (placed by a NaN pose), or the closest pair computed from a map whose
    /// coordinates overflow. The distance is unknown; the text says which number.
    NotFinite { what: String },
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

fn not_finite(stamp_ns: i64, what: String) -> SafetyState {
    SafetyState::stop(stamp_ns, StopCause::NotFinite { what })
}

/// The first capsule of the robot's geometry with a coordinate or a radius that is not finite.
fn not_finite_robot(robot: RobotSide<'_>) -> Option<String> {
    let RobotSide::Geometry(capsules) = robot else { return None };
    let finite = |c: &Capsule| c.a_m.iter().chain(c.b_m.iter()).chain([&c.radius_m]).all(|v| v.is_finite());
    let k = capsules.iter().position(|c| !finite(c))?;
    Some(format!("robot geometry: capsule {k} is {:?}", capsules[k]))
}

/// Which number of a closest pair is not finite, if one is: a distance, a direction or a
/// point that overflowed (or a NaN the query passed on) bounds nothing.
fn not_finite_pair(p: &ClosestPair) -> Option<String> {
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    let parts = [
        ("distance", p.distance_m.is_finite()),
        ("n_rh", finite(p.n_rh.as_slice())),
        ("human point", finite(p.human_m.coords.as_slice())),
        ("robot point", finite(p.robot_m.coords.as_slice())),
    ];
    let (what, _) = parts.iter().find(|(_, ok)| !ok)?;
    Some(format!("closest pair: the {what} is not finite ({p:?})"))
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
        } else if let Some(what) = not_finite_robot(robot) {
            not_finite(stamp_ns, what)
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
                Proximity::Pair(p) => match not_finite_pair(&p) {
                    Some(what) => SafetyState { human_cells: p.human_cells, ..not_finite(stamp_ns, what) },
                    None => SafetyState {
                        stamp_ns,
                        v_max_mps: c.ssm.v_max_mps(p.distance_m),
                        n_rh: p.n_rh,
                        distance_m: p.distance_m,
                        stop: false,
                        cause: None,
                        human_cells: p.human_cells,
                    },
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
        for age_ns in [0, -1, i64::MIN, 10_000_000_001, i64::MAX] {
            let c = SafetyConfig { max_map_age_ns: age_ns, ..SafetyConfig::default() };
            assert!(SafetyMonitor::new(c).is_err(), "{age_ns} ns");
        }
        let e = SafetyConfig { max_map_age_ns: i64::MAX, ..SafetyConfig::default() }.validate().unwrap_err();
        assert_eq!(e.to_string(), "max_map_age_s: expected a value in (0, 10] s, got 9223372036.854776");
        assert!(SafetyMonitor::new(SafetyConfig { max_map_age_ns: 10_000_000_000, ..SafetyConfig::default() }).is_ok());
        let ssm = SsmParams { v_human_mps: f64::NAN, ..SsmParams::default() };
        assert!(SafetyMonitor::new(SafetyConfig { ssm, ..SafetyConfig::default() }).is_err());
    }

    fn not_finite_stop(s: &SafetyState) -> bool {
        s.stop && s.v_max_mps == 0.0 && matches!(s.cause, Some(StopCause::NotFinite { .. }))
    }

    /// The robot's geometry with a NaN or an infinity (a base pose of NaN), or so far out that
    /// the distance overflows: a stop, never the "no bound" of an infinite distance.
    #[test]
    fn nan_and_overflow_in_the_robot_geometry_stop() {
        let mut m = SafetyMonitor::new(SafetyConfig::default()).unwrap();
        let map = map(0, Some(20));
        let good = Capsule::sphere(Point3::new(0.05, 0.05, 0.05), 0.06);
        let s = m.observe(&map, RobotSide::Geometry(&[good]));
        assert!(!s.stop && s.v_max_mps.is_finite());
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e308, -f64::MAX] {
            let placed = [good, Capsule::sphere(Point3::new(v, 0.05, 0.05), 0.06)];
            let radius = [good, Capsule::sphere(Point3::new(0.05, 0.05, 0.05), v.abs())];
            let segment = [Capsule::new(Point3::new(0.05, 0.05, 0.05), Point3::new(0.05, v, 0.05), 0.06)];
            for (robot, what) in [(&placed[..], "placed"), (&radius, "radius"), (&segment, "segment")] {
                let s = m.observe(&map, RobotSide::Geometry(robot));
                // A finite sphere far away beside a good one bounds nothing: the good one is
                // the closest. Everything else holds a number that is not finite or overflows.
                let far_beside = v.is_finite() && what == "placed";
                assert_eq!(not_finite_stop(&s), !far_beside, "{what} {v}: {s:?}");
                assert_eq!(m.state_at(0).stop, s.stop);
            }
        }
        let alone = [Capsule::sphere(Point3::new(1e308, 0.0, 0.0), 0.06)];
        assert!(not_finite_stop(&m.observe(&map, RobotSide::Geometry(&alone))));
    }

    /// A map whose coordinates overflow (finite origin and resolution near the largest float)
    /// gives a distance that is not finite: a stop. A NaN in a map's geometry never makes a
    /// map (the caller reports it malformed, a stop too).
    #[test]
    fn nan_and_overflow_in_the_map_geometry_stop() {
        let huge = GridGeometry { origin_m: Point3::new(-1e308, 0.0, 0.0), resolution_m: 1e308, size: [40, 4, 4] };
        let mut far = VoxelGrid::filled(0, "cell", huge, Cell::FREE).unwrap();
        far.set([0, 0, 0], Cell::new(CellState::Occupied, Label::Robot));
        far.set([20, 0, 0], Cell::new(CellState::Occupied, Label::Human));
        let mut m = SafetyMonitor::new(SafetyConfig::default()).unwrap();
        assert!(not_finite_stop(&m.observe(&far, RobotSide::Cells)));
        let sphere = [Capsule::sphere(Point3::origin(), 0.06)];
        assert!(not_finite_stop(&m.observe(&far, RobotSide::Geometry(&sphere))));
        for bad in [f64::NAN, f64::INFINITY] {
            let g = GridGeometry { origin_m: Point3::new(bad, 0.0, 0.0), ..huge };
            assert!(VoxelGrid::filled(0, "cell", g, Cell::FREE).is_err());
            let g = GridGeometry { resolution_m: bad, ..huge };
            assert!(VoxelGrid::filled(0, "cell", g, Cell::FREE).is_err());
        }
    }

    /// Stamps and clocks at the ends of `i64`: the age saturates, the watchdog still stops.
    #[test]
    fn the_watchdog_survives_extreme_stamps() {
        let mut m = SafetyMonitor::new(SafetyConfig::default()).unwrap();
        m.observe(&map(i64::MIN, None), RobotSide::Cells);
        let s = m.state_at(i64::MAX);
        assert!(s.stop && s.cause == Some(StopCause::StaleMap { age_ns: i64::MAX }));
    }
}
