//! Longitudinal kinematics used to estimate when a participant reaches a distance.

use serde::{Deserialize, Serialize};

/// A connected car's longitudinal limits.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// Speed limit / recommended crossing speed, m/s.
    pub v_max: f64,
    /// Acceleration used for the earliest-arrival estimate, m/s^2.
    pub accel: f64,
    /// Comfortable braking, m/s^2 (stop-line planning).
    pub brake: f64,
    /// Strongest braking the body allows, m/s^2 (emergency stop).
    pub emergency_brake: f64,
}

impl Limits {
    /// The paper's QCar: recommended 0.3 m/s.
    pub const QCAR: Limits = Limits {
        v_max: 0.3,
        accel: 0.5,
        brake: 0.6,
        emergency_brake: 2.0,
    };
    /// A city car at 50 km/h (SUMO's passenger defaults: accel 2.6, decel 4.5, emergency 9).
    pub const CITY: Limits = Limits {
        v_max: 13.89,
        accel: 2.6,
        brake: 4.5,
        emergency_brake: 9.0,
    };
}

/// Earliest time to cover `d` metres from speed `v0`, accelerating at `a` up to `v_max`
/// (and holding a speed above `v_max` if already faster).
pub fn earliest_time(d: f64, v0: f64, a: f64, v_max: f64) -> f64 {
    let d = d.max(0.0);
    let v0 = v0.max(0.0);
    if d == 0.0 {
        return 0.0;
    }
    // At top speed, or not picking up speed at all (a rate of 0: a non-V2V car assumed
    // to hold its speed), it covers the distance at its speed. (With a = 0 below, a
    // speed a hair under the top one gave 0 / 0: a perceived car's exit time was NaN and
    // its priority window empty, so it got no lease at all on the lab mat.)
    if v0 >= v_max || a <= 0.0 {
        return if v0 > 0.0 { d / v0 } else { f64::INFINITY };
    }
    let t_acc = (v_max - v0) / a;
    let d_acc = 0.5 * (v0 + v_max) * t_acc;
    if d <= d_acc {
        (-v0 + (v0 * v0 + 2.0 * a * d).sqrt()) / a
    } else {
        t_acc + (d - d_acc) / v_max
    }
}

/// Time to cover `d` when changing speed from `v0` to `v` at rate `a` then holding `v`.
/// Infinite when `v` is zero and the distance is not covered while slowing.
pub fn time_at_speed(d: f64, v0: f64, v: f64, a: f64) -> f64 {
    let t_change = (v - v0).abs() / a;
    let d_change = 0.5 * (v0 + v) * t_change;
    if d_change >= d {
        // Reached during the change: solve v0 t + s a t^2 / 2 = d.
        let sa = if v >= v0 { a } else { -a };
        let disc = v0 * v0 + 2.0 * sa * d;
        if disc < 0.0 {
            return f64::INFINITY;
        }
        return (-v0 + disc.sqrt()) / sa;
    }
    if v <= 0.0 {
        return f64::INFINITY;
    }
    t_change + (d - d_change) / v
}

/// The speed that, reached from `v0` at rate `a` and then held, covers `d` in time `t`
/// (bisection; `time_at_speed` falls as the speed rises). Clamped to `[0, v_max]`.
pub fn speed_for_arrival(d: f64, t: f64, v0: f64, a: f64, v_max: f64) -> f64 {
    if t <= 0.0 || time_at_speed(d, v0, v_max, a) >= t {
        return v_max;
    }
    let (mut lo, mut hi) = (0.0_f64, v_max);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if time_at_speed(d, v0, mid, a) > t {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// The highest speed from which braking at `b` stops within `d` (0 when `d <= 0`).
pub fn stop_speed(d: f64, b: f64) -> f64 {
    if d <= 0.0 {
        0.0
    } else {
        (2.0 * b * d).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn earliest_time_from_rest() {
        // 0.5 m/s^2 to 0.3 m/s takes 0.6 s over 0.09 m; 1 m total => 0.6 + 0.91/0.3.
        let t = earliest_time(1.0, 0.0, 0.5, 0.3);
        assert!((t - (0.6 + 0.91 / 0.3)).abs() < 1e-9, "{t}");
        assert!((earliest_time(0.04, 0.0, 0.5, 0.3) - 0.4).abs() < 1e-9);
    }

    #[test]
    fn speed_for_arrival_inverts_time_at_speed() {
        let v = speed_for_arrival(10.0, 5.0, 3.0, 2.0, 13.0);
        assert!((time_at_speed(10.0, 3.0, v, 2.0) - 5.0).abs() < 1e-6, "{v}");
        assert_eq!(speed_for_arrival(10.0, 0.5, 3.0, 2.0, 13.0), 13.0);
    }

    #[test]
    fn slowing_to_zero_before_distance_never_arrives() {
        assert!(time_at_speed(10.0, 1.0, 0.0, 1.0).is_infinite());
        assert!((stop_speed(0.5, 1.0) - 1.0).abs() < 1e-12);
    }
}

/// A plan for arriving `d` metres ahead after `t` seconds, starting at `v0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArrivalPlan {
    /// The speed to command now.
    pub command: f64,
    /// The speed the car will have on arrival.
    pub entry_speed: f64,
}

/// Plans an arrival after exactly `t` seconds (or as soon as possible), preferring to
/// arrive at `v_max`: slow to a holding speed, then speed up again so as to reach the
/// line at full speed (as AIM's cars do); when the wait is too long for that, slow
/// once and arrive at the holding speed.
pub fn plan_arrival(d: f64, t: f64, v0: f64, a: f64, v_max: f64) -> ArrivalPlan {
    let d = d.max(0.0);
    if earliest_time(d, v0, a, v_max) >= t {
        let entry = (v0 * v0 + 2.0 * a * d).sqrt().min(v_max.max(v0));
        return ArrivalPlan {
            command: v_max,
            entry_speed: entry,
        };
    }
    // Three phases: v0 -> v, hold v, v -> v_max ending on the line.
    let three = |v: f64| -> Option<f64> {
        let t1 = (v0 - v).abs() / a;
        let d1 = 0.5 * (v0 + v) * t1;
        let t3 = (v_max - v) / a;
        let d3 = 0.5 * (v + v_max) * t3;
        let hold = d - d1 - d3;
        if hold < 0.0 || v <= 0.0 {
            return None;
        }
        Some(t1 + hold / v + t3)
    };
    let (mut lo, mut hi) = (0.0_f64, v_max);
    let mut found = None;
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        match three(mid) {
            Some(tt) if tt > t => lo = mid,
            Some(_) => {
                hi = mid;
                found = Some(mid);
            }
            None => {
                // Too slow a hold to fit both changes, or too fast: narrow toward v_max
                // only if the profile fails because the changes are too long.
                lo = mid;
            }
        }
    }
    if let Some(v) = found {
        if three(v).is_some_and(|tt| (tt - t).abs() < 0.05 * t.max(0.1)) {
            return ArrivalPlan {
                command: v,
                entry_speed: v_max,
            };
        }
    }
    let v = speed_for_arrival(d, t, v0, a, v_max);
    ArrivalPlan {
        command: v,
        entry_speed: v,
    }
}

#[cfg(test)]
mod plan_tests {
    use super::*;

    #[test]
    fn short_wait_arrives_at_full_speed() {
        // 1.25 m at 0.3 m/s takes 4.17 s; asked for 5 s it can slow and speed up again.
        let p = plan_arrival(1.25, 5.0, 0.3, 0.5, 0.3);
        assert_eq!(p.entry_speed, 0.3);
        assert!(p.command < 0.3 && p.command > 0.15, "{p:?}");
    }

    #[test]
    fn long_wait_crawls_then_speeds_up() {
        let p = plan_arrival(1.25, 60.0, 0.3, 0.5, 0.3);
        assert!(p.entry_speed == 0.3 && p.command < 0.05, "{p:?}");
    }

    #[test]
    fn too_close_to_slow_and_recover_arrives_slow() {
        // 0.1 m is too short to slow from 0.3 and speed up again: slow once.
        let p = plan_arrival(0.1, 10.0, 0.3, 0.5, 0.3);
        assert!(p.entry_speed < 0.3 && p.command == p.entry_speed, "{p:?}");
    }

    #[test]
    fn no_time_means_full_speed() {
        let p = plan_arrival(1.0, 1.0, 0.3, 0.5, 0.3);
        assert_eq!(p.command, 0.3);
    }
}
