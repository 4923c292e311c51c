//! Scheduler configuration: policy, margins, thresholds, footprints and limits.

use crate::kinematics::Limits;
use crate::path::Footprint;
use crate::time::Dur;
use serde::{Deserialize, Serialize};

/// How the intersection is shared.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Policy {
    /// Leases: advance reservations of time windows per block.
    Lease,
    /// The baseline: one participant in the intersection at a time, first come first
    /// served, taken only at the edge and held until the holder has left.
    Lock,
}

/// Everything the scheduler needs besides the intersection and the inputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SchedulerConfig {
    /// Lease or lock.
    pub policy: Policy,
    /// Padding on each side of a connected car's window (paper's code: 200 ms).
    pub v2v_margin: Dur,
    /// Padding on each side of a perceived non-V2V car's window (paper's code: 500 ms).
    pub non_v2v_margin: Dur,
    /// Padding on each side of a perceived pedestrian's window.
    pub pedestrian_margin: Dur,
    /// A car applies once its zone is this close, metres.
    pub apply_distance: f64,
    /// Under the lock, a car asks for the lock only this close to the zone, metres.
    pub lock_request_distance: f64,
    /// While crossing, extend when fewer than this remain on a block's window.
    pub extend_threshold: Dur,
    /// How much an extension adds.
    pub extend_by: Dur,
    /// Bring a lease forward only if it gains more than this (paper's code: 100 ms).
    pub bring_forward_min_gain: Dur,
    /// How far past its planned entry a car may still enter within its lease.
    pub late_tolerance: Dur,
    /// Perceived participants standing still near or inside the zone hold it this long.
    pub stationary_hold: Dur,
    /// Below this speed a perceived participant counts as standing still, m/s.
    pub stationary_speed: f64,
    /// Longest window given to a perceived participant, refreshed while it is seen.
    pub max_priority_window: Dur,
    /// A perceived participant's window as the table holds it is kept, not rewritten,
    /// while it covers the new estimate and exceeds it by at most this at either end
    /// (the estimate moves by milliseconds from step to step with perception's speed).
    pub priority_tolerance: Dur,
    /// Give up placing a lease further ahead than this (the car then stops and retries).
    pub max_horizon: Dur,
    /// A car waiting without a lease stops this far before its first block, metres.
    pub stop_buffer: f64,
    /// A connected car counts as in its zone (crossing) once it is this far past its line,
    /// metres. In the city a tenth of the stop buffer (5 cm): counted in by a hair, a SUMO
    /// car creeping up to its line at 4 mm/s took a crossing car's privileges, claimed its
    /// whole path from now and had a non-V2V car standing at the box give way to it
    /// (city-60 seed 8). On the mat 0: a QCar that overshot its stop point (a physical car
    /// behind a lossy link does) must hold its blocks from the moment it is over its line.
    pub line_tolerance: f64,
    /// How often commands are updated: a command holds this long, so the stop-line
    /// speed leaves room for one period at that speed before braking starts.
    pub control_period: Dur,
    /// Fraction of `limits.accel` assumed while crossing from a standstill (the
    /// conservative exit estimate).
    pub crossing_accel_factor: f64,
    /// Connected cars' limits.
    pub limits: Limits,
    /// Connected cars' footprint.
    pub v2v_footprint: Footprint,
    /// Non-V2V cars' footprint.
    pub non_v2v_footprint: Footprint,
    /// Pedestrians' footprint.
    pub pedestrian_footprint: Footprint,
    /// Walking speed assumed for when a pedestrian will be off a block, m/s, when it is
    /// slower now: its window is re-estimated every step it is seen, so a slow walker is
    /// covered; a stale window (it walked off elsewhere) stays short.
    pub pedestrian_exit_speed: f64,
    /// Acceleration assumed for when a non-V2V car will be off a block, m/s^2 (0: it
    /// keeps its speed). Re-estimated every step it is seen.
    pub non_v2v_exit_accel: f64,
    /// A car queued behind a connected car in its lane applies too, for an entry at least
    /// this long after that car's (a car-following headway): the queue leaves as a
    /// platoon at speed instead of one standing start at a time. `None` (the default): a
    /// queued car applies only once it is first in its lane. (On by default, at 1.6 s,
    /// city-60's seeds 1-960 had 23 colliding pairs with a connected car against 16: its
    /// non-V2V drivers break the platoons, and more cars cross the box at speed.) SUMO's
    /// drivers (tau 1 s, a 2.5 m gap, 5 m cars) follow at 1.5 s at the city's limit.
    #[serde(default)]
    pub platoon_headway: Option<Dur>,
    /// The car-following the drivers keep behind a car that leaves by the same exit from
    /// another approach (a turner merging ahead of a car going straight on): a car is not
    /// booked onto its last block so soon after such a car that it would catch it there,
    /// brake in the box and overstay its windows. `None`: not checked.
    #[serde(default)]
    pub exit_follow: Option<Following>,
}

/// A driver's car-following, as SUMO's Krauss model has it: it keeps a gap from which it
/// can brake at `limits.brake` to the leader's speed after a reaction time `tau`, plus a
/// standstill gap.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Following {
    /// Reaction time (SUMO's `tau`).
    pub tau: Dur,
    /// The gap kept at a standstill, metres (SUMO's `minGap`).
    pub min_gap: f64,
}

impl SchedulerConfig {
    /// Defaults for QCars on the lab mat.
    pub fn lab(policy: Policy) -> SchedulerConfig {
        SchedulerConfig {
            policy,
            v2v_margin: Dur::ms(200),
            non_v2v_margin: Dur::ms(500),
            pedestrian_margin: Dur::ms(1000),
            apply_distance: 1.5,
            lock_request_distance: 0.25,
            extend_threshold: Dur::ms(500),
            extend_by: Dur::ms(1000),
            bring_forward_min_gain: Dur::ms(100),
            late_tolerance: Dur::ms(200),
            stationary_hold: Dur::ms(2000),
            stationary_speed: 0.02,
            max_priority_window: Dur::ms(20_000),
            priority_tolerance: Dur::ms(100),
            max_horizon: Dur::ms(300_000),
            stop_buffer: 0.02,
            line_tolerance: 0.0,
            control_period: Dur::ms(100),
            crossing_accel_factor: 0.5,
            limits: Limits::QCAR,
            v2v_footprint: Footprint::QCAR,
            non_v2v_footprint: Footprint::QCAR,
            pedestrian_footprint: Footprint {
                head: 0.03,
                tail: 0.03,
                width: 0.06,
            },
            pedestrian_exit_speed: 0.1,
            non_v2v_exit_accel: 0.0,
            platoon_headway: None,
            // On the mat no driver follows another through its exit: a QCar does as its
            // agent says.
            exit_follow: None,
        }
    }

    /// Defaults for full-size cars at a city crossroads.
    pub fn city(policy: Policy) -> SchedulerConfig {
        SchedulerConfig {
            apply_distance: 120.0,
            // Full-size cars under automatic control reach nearly their rated acceleration
            // from the line; assuming half of it made every standing start hold the box
            // for 6 s and cut the crossroads' capacity in half.
            crossing_accel_factor: 0.9,
            lock_request_distance: 8.0,
            stationary_speed: 0.3,
            stop_buffer: 0.5,
            line_tolerance: 0.05,
            limits: Limits::CITY,
            v2v_footprint: Footprint::CITY_CAR,
            non_v2v_footprint: Footprint::CITY_CAR,
            pedestrian_footprint: Footprint::PEDESTRIAN,
            pedestrian_exit_speed: 1.0,
            non_v2v_exit_accel: 1.0,
            // SUMO's drivers in leaseway's vTypes (tau 1 s, minGap 2.5 m).
            exit_follow: Some(Following {
                tau: Dur::ms(1000),
                min_gap: 2.5,
            }),
            ..SchedulerConfig::lab(policy)
        }
    }

    /// Checks ranges; the message names the field.
    pub fn validate(&self) -> Result<(), crate::Error> {
        let bad = |field: &'static str, why: String| Err(crate::Error::InvalidSpec { field, why });
        for (field, d) in [
            ("v2v_margin", self.v2v_margin),
            ("non_v2v_margin", self.non_v2v_margin),
            ("pedestrian_margin", self.pedestrian_margin),
            ("late_tolerance", self.late_tolerance),
            ("priority_tolerance", self.priority_tolerance),
        ] {
            if d.0 < 0 {
                return bad(field, format!("must be >= 0 ms, got {}", d.0));
            }
        }
        if !(self.pedestrian_exit_speed > 0.0 && self.pedestrian_exit_speed.is_finite()) {
            return bad(
                "pedestrian_exit_speed",
                format!(
                    "must be a positive speed, got {}",
                    self.pedestrian_exit_speed
                ),
            );
        }
        if !(self.non_v2v_exit_accel >= 0.0 && self.non_v2v_exit_accel.is_finite()) {
            return bad(
                "non_v2v_exit_accel",
                format!("must be >= 0, got {}", self.non_v2v_exit_accel),
            );
        }
        if let Some(f) = self.exit_follow {
            if f.tau.0 < 0 {
                return bad(
                    "exit_follow.tau",
                    format!("must be >= 0 ms, got {}", f.tau.0),
                );
            }
            if !(f.min_gap >= 0.0 && f.min_gap.is_finite()) {
                return bad(
                    "exit_follow.min_gap",
                    format!("must be a distance >= 0, got {}", f.min_gap),
                );
            }
        }
        if self.extend_by.0 <= 0 {
            return bad("extend_by", "must be > 0 ms".into());
        }
        let l = &self.limits;
        for (field, v) in [
            ("limits.v_max", l.v_max),
            ("limits.accel", l.accel),
            ("limits.brake", l.brake),
            ("limits.emergency_brake", l.emergency_brake),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(field, format!("must be positive, got {v}"));
            }
        }
        if !(self.crossing_accel_factor > 0.0 && self.crossing_accel_factor <= 1.0) {
            return bad(
                "crossing_accel_factor",
                format!("must be in (0, 1], got {}", self.crossing_accel_factor),
            );
        }
        if !(self.line_tolerance == 0.0
            || (self.line_tolerance > 0.0 && self.line_tolerance < self.stop_buffer))
        {
            return bad(
                "line_tolerance",
                format!(
                    "must be >= 0 and below stop_buffer ({}), got {}",
                    self.stop_buffer, self.line_tolerance
                ),
            );
        }
        if !(self.apply_distance > 0.0) {
            return bad(
                "apply_distance",
                format!("must be positive, got {}", self.apply_distance),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_valid_and_a_bad_line_tolerance_is_named() {
        let city = SchedulerConfig::city(Policy::Lease);
        assert!(city.validate().is_ok());
        assert!(SchedulerConfig::lab(Policy::Lease).validate().is_ok());
        assert_eq!(city.line_tolerance, 0.1 * city.stop_buffer);
        for bad in [-0.01, city.stop_buffer, f64::NAN] {
            let cfg = SchedulerConfig {
                line_tolerance: bad,
                ..city.clone()
            };
            match cfg.validate() {
                Err(crate::Error::InvalidSpec { field, .. }) => assert_eq!(field, "line_tolerance"),
                other => panic!("line_tolerance {bad} accepted: {other:?}"),
            }
        }
    }
}
