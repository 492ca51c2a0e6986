//! The simulated operator: walks between named places, works at the place of each task the
//! scheduler gives them, and interrupts whatever they do for the scenario's interventions
//! (`hinder`: into the robot's work area for a while; `cross`: across the cell), as the operators
//! of the paper's videos 1 and 2 do.
//!
//! Cell frame, metres and seconds; time is an argument (the world's clock), never read.

use std::collections::VecDeque;

use nalgebra::Point3;

use super::body::{BodySize, CAPSULES, Posture};
use crate::safety::Capsule;

/// A named spot of the cell.
#[derive(Debug, Clone, PartialEq)]
pub struct Place {
    /// Where the person stands, floor point x, y, m.
    pub xy_m: [f64; 2],
    /// A floor point the person faces when standing there.
    pub face_m: Option<[f64; 2]>,
    /// A point both hands reach towards while standing there (working or hindering).
    pub reach_m: Option<Point3<f64>>,
}

/// How the person moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gait {
    /// Walking speed, m/s (at most 2 m/s, the ISO/TS 15066 human speed).
    pub speed_mps: f64,
    pub accel_mps2: f64,
    /// How fast the person turns, rad/s.
    pub turn_radps: f64,
}

/// Something the scenario makes the person do at a time, whatever the job.
#[derive(Debug, Clone, PartialEq)]
pub struct Intervention {
    pub at_ns: i64,
    /// Places to walk through, in order.
    pub route: Vec<Place>,
    /// How long to stay at the last place, ns.
    pub stay_ns: i64,
}

/// The task the person works at.
#[derive(Debug, Clone, PartialEq)]
struct Work {
    place: Place,
    left_ns: i64,
}

#[derive(Debug, Clone, PartialEq)]
struct Active {
    route: VecDeque<Place>,
    stay_ns: i64,
    /// Set when the last place is reached.
    until_ns: Option<i64>,
}

/// Where the person is and how they move right now.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Stride {
    at_m: [f64; 2],
    yaw_rad: f64,
    speed_mps: f64,
    walked_m: f64,
    walking: bool,
}

/// The person and what they are doing.
#[derive(Debug, Clone)]
pub struct Human {
    size: BodySize,
    gait: Gait,
    rest: Place,
    stride: Stride,
    reach_m: Option<Point3<f64>>,
    work: Option<Work>,
    interventions: VecDeque<Intervention>,
    active: Option<Active>,
    last_ns: Option<i64>,
}

/// Arrived: nearer to the goal than this, m.
const ARRIVED_M: f64 = 1e-3;
/// The person walks only when facing within this of the way to go; else turns first, rad.
const WALK_CONE_RAD: f64 = std::f64::consts::FRAC_PI_3;

impl Human {
    /// A person standing at `rest`, who goes back there when they have nothing to do.
    /// `interventions` in any order.
    pub fn new(size: BodySize, gait: Gait, rest: Place, mut interventions: Vec<Intervention>) -> Self {
        interventions.sort_by_key(|i| i.at_ns);
        let yaw_rad = rest.face_m.map_or(0.0, |f| (f[1] - rest.xy_m[1]).atan2(f[0] - rest.xy_m[0]));
        Self {
            size,
            gait,
            stride: Stride { at_m: rest.xy_m, yaw_rad, speed_mps: 0.0, walked_m: 0.0, walking: false },
            rest,
            reach_m: None,
            work: None,
            interventions: interventions.into(),
            active: None,
            last_ns: None,
        }
    }

    /// Starts a task: walk to `place`, then work there for `work_ns`.
    pub fn assign(&mut self, place: Place, work_ns: i64) {
        self.work = Some(Work { place, left_ns: work_ns.max(0) });
    }

    /// Drops the task (it failed).
    pub fn stop_work(&mut self) {
        self.work = None;
    }

    pub fn is_working(&self) -> bool {
        self.work.is_some()
    }

    /// The body now.
    pub fn capsules(&self) -> [Capsule; CAPSULES] {
        let s = &self.stride;
        self.size.capsules(&Posture {
            at_m: s.at_m,
            yaw_rad: s.yaw_rad,
            walked_m: s.walked_m,
            walking: s.walking,
            reach_m: self.reach_m,
        })
    }

    /// Where the person stands, floor x, y, m.
    pub fn at_m(&self) -> [f64; 2] {
        self.stride.at_m
    }

    /// Moves the person on to `now_ns`; `true` when the task's work ended in this step.
    pub fn advance(&mut self, now_ns: i64) -> bool {
        let dt_ns = self.last_ns.map_or(0, |l| now_ns - l);
        self.last_ns = Some(now_ns);
        if dt_ns <= 0 {
            return false;
        }
        let dt_s = dt_ns as f64 * 1e-9;
        // An intervention interrupts whatever the person does; the work's clock stops.
        if self.active.is_none() && self.interventions.front().is_some_and(|i| i.at_ns <= now_ns) {
            let i = self.interventions.pop_front().map(|i| Active {
                route: i.route.into(),
                stay_ns: i.stay_ns,
                until_ns: None,
            });
            self.active = i;
        }
        self.reach_m = None;
        if let Some(active) = self.active.as_mut() {
            if let Some(place) = active.route.front().cloned()
                && self.stride.towards(&self.gait, &place, dt_s)
            {
                if active.route.len() > 1 {
                    active.route.pop_front();
                } else {
                    match active.until_ns {
                        None => active.until_ns = Some(now_ns + active.stay_ns),
                        Some(until) if until <= now_ns => self.active = None,
                        Some(_) => self.reach_m = place.reach_m,
                    }
                }
            }
            return false;
        }
        let goal = self.work.as_ref().map_or_else(|| self.rest.clone(), |w| w.place.clone());
        let there = self.stride.towards(&self.gait, &goal, dt_s);
        match self.work.as_mut() {
            Some(w) if there => {
                self.reach_m = w.place.reach_m;
                w.left_ns -= dt_ns;
                if w.left_ns <= 0 {
                    self.work = None;
                    return true;
                }
                false
            }
            _ => false,
        }
    }
}

impl Stride {
    /// One step of walking towards `place` (turn, then walk with bounded speed and
    /// acceleration; at the place, turn to face its `face_m`). `true` once standing there.
    fn towards(&mut self, gait: &Gait, place: &Place, dt_s: f64) -> bool {
        let (dx, dy) = (place.xy_m[0] - self.at_m[0], place.xy_m[1] - self.at_m[1]);
        let d = dx.hypot(dy);
        let max_turn = gait.turn_radps * dt_s;
        let turn = |yaw: &mut f64, towards: f64| {
            let err = wrap(towards - *yaw);
            *yaw = wrap(*yaw + err.clamp(-max_turn, max_turn));
            err.abs()
        };
        if d <= ARRIVED_M {
            self.at_m = place.xy_m;
            self.speed_mps = 0.0;
            self.walking = false;
            if let Some(f) = place.face_m {
                turn(&mut self.yaw_rad, (f[1] - self.at_m[1]).atan2(f[0] - self.at_m[0]));
            }
            return true;
        }
        let off = turn(&mut self.yaw_rad, dy.atan2(dx));
        let wanted = if off > WALK_CONE_RAD { 0.0 } else { gait.speed_mps.min((2.0 * gait.accel_mps2 * d).sqrt()) };
        let dv = gait.accel_mps2 * dt_s;
        self.speed_mps = wanted.clamp(self.speed_mps - dv, self.speed_mps + dv).max(0.0);
        // Near the goal the braking profile would crawl the last millimetres: a step never
        // overshoots, and the last one lands on the place.
        let step = (self.speed_mps * dt_s).min(d);
        if self.speed_mps > 0.0 && d - step <= ARRIVED_M {
            self.at_m = place.xy_m;
        } else {
            self.at_m[0] += dx / d * step;
            self.at_m[1] += dy / d * step;
        }
        self.walked_m += step;
        self.walking = step > 0.0;
        false
    }
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[cfg(test)]
mod tests {
    use super::*;

    const TICK: i64 = 2_000_000;

    fn place(x: f64, y: f64) -> Place {
        Place { xy_m: [x, y], face_m: None, reach_m: None }
    }

    fn gait() -> Gait {
        Gait { speed_mps: 1.5, accel_mps2: 1.0, turn_radps: 3.0 }
    }

    #[test]
    fn walks_to_the_task_works_its_time_and_never_exceeds_its_speed() {
        let mut h = Human::new(BodySize::default(), gait(), place(0.0, 0.0), vec![]);
        h.assign(place(4.0, 0.0), 3_000_000_000);
        let mut t = 0;
        let mut last = h.at_m();
        let mut arrived = None;
        let end = loop {
            t += TICK;
            if h.advance(t) {
                break t;
            }
            let v = ((h.at_m()[0] - last[0]).hypot(h.at_m()[1] - last[1])) / (TICK as f64 * 1e-9);
            assert!(v <= 1.5 + 1e-9, "speed {v} at {t}");
            if arrived.is_none() && h.at_m() == [4.0, 0.0] {
                arrived = Some(t);
            }
            last = h.at_m();
            assert!(t < 60_000_000_000, "never finished");
        };
        let arrived = arrived.expect("reached the place");
        // 4 m at 1.5 m/s with 1 m/s^2: 1.5 s up, 1.5 s down (2.25 m), 1.75 m at speed: 4.17 s.
        // The braking profile is sampled at the tick: a little earlier than the continuous one.
        assert!((arrived as f64 * 1e-9 - 4.17).abs() < 0.1, "arrived at {arrived}");
        assert!((end - arrived - 3_000_000_000).abs() <= TICK, "worked {} ns", end - arrived);
    }

    #[test]
    fn an_intervention_interrupts_the_work_which_resumes_after_it() {
        let hinder = Intervention { at_ns: 1_000_000_000, route: vec![place(1.0, 0.0)], stay_ns: 2_000_000_000 };
        let mut h = Human::new(BodySize::default(), gait(), place(0.0, 0.0), vec![hinder]);
        h.assign(place(0.0, 0.0), 2_000_000_000);
        let mut t = 0;
        let mut max_x: f64 = 0.0;
        let end = loop {
            t += TICK;
            if h.advance(t) {
                break t;
            }
            max_x = max_x.max(h.at_m()[0]);
            assert!(t < 60_000_000_000);
        };
        assert_eq!(max_x, 1.0, "went to the hindering place");
        // 1 s of work, the walk there and back (2 x 2 s: 1 m without reaching full speed), the
        // 2 s stay, the turn back (about 0.6 s), 1 s more work.
        let s = end as f64 * 1e-9;
        assert!(s > 8.0 && s < 9.0, "ended at {s} s");
    }
}
