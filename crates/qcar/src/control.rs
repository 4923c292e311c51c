//! The paper's control subsystem (section 4.1): speed by feed-forward plus PI on the
//! measured speed, steering by pure pursuit along the lane with a trim for drift.

use serde::{Deserialize, Serialize};

/// Which speed controller a car runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SpeedMode {
    /// `duty = k_ff v` only: the paper's first version, kept to show why it added PI.
    FeedForward,
    /// `duty = k_ff v + k_p e + k_i sum(e)`.
    FeedForwardPi,
}

/// Gains of the speed controller.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpeedGains {
    pub k_ff: f64,
    pub k_p: f64,
    /// Per second (the sum is of `e * dt`).
    pub k_i: f64,
    pub mode: SpeedMode,
}

impl Default for SpeedGains {
    fn default() -> Self {
        SpeedGains {
            k_ff: 0.1,
            k_p: 0.2,
            k_i: 0.2,
            mode: SpeedMode::FeedForwardPi,
        }
    }
}

/// Speed controller state.
#[derive(Clone, Debug)]
pub struct SpeedController {
    pub gains: SpeedGains,
    pwm_limit: f64,
    integral: f64,
}

impl SpeedController {
    pub fn new(gains: SpeedGains, pwm_limit: f64) -> SpeedController {
        SpeedController {
            gains,
            pwm_limit,
            integral: 0.0,
        }
    }

    /// Duty for a target and a measured speed over one control period `dt`.
    /// A target of zero with the car nearly still releases the integrator, so a parked
    /// car does not creep on a remembered error.
    pub fn duty(&mut self, target: f64, measured: f64, dt: f64) -> f64 {
        let g = self.gains;
        let ff = g.k_ff * target;
        if g.mode == SpeedMode::FeedForward {
            return ff.clamp(-self.pwm_limit, self.pwm_limit);
        }
        if target == 0.0 && measured.abs() < 0.02 {
            self.integral = 0.0;
            return 0.0;
        }
        let e = target - measured;
        let unclipped = ff + g.k_p * e + g.k_i * (self.integral + e * dt);
        // Anti-windup: integrate only while the output is not saturated in the same sense.
        if unclipped.abs() < self.pwm_limit || unclipped.signum() != e.signum() {
            self.integral += e * dt;
        }
        (ff + g.k_p * e + g.k_i * self.integral).clamp(-self.pwm_limit, self.pwm_limit)
    }

    /// Sets the integrator so that, on target, the output is `duty` (bumpless take-over).
    pub fn preset(&mut self, duty: f64, target: f64) {
        if self.gains.mode == SpeedMode::FeedForwardPi && self.gains.k_i > 0.0 {
            self.integral = (duty - self.gains.k_ff * target) / self.gains.k_i;
        }
    }

    pub fn reset(&mut self) {
        self.integral = 0.0;
    }
}

/// A lane centreline as a polyline (mat frame, metres), with arc lengths.
#[derive(Clone, Debug)]
pub struct Lane {
    pub points: Vec<[f64; 2]>,
    s: Vec<f64>,
}

impl Lane {
    pub fn new(points: Vec<[f64; 2]>) -> Lane {
        let mut s = vec![0.0];
        for w in points.windows(2) {
            let d = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
            s.push(s.last().unwrap() + d);
        }
        Lane { points, s }
    }

    pub fn length(&self) -> f64 {
        *self.s.last().unwrap_or(&0.0)
    }

    /// Point at arc length `s` (clamped to the ends; beyond the end it extends the
    /// last segment, so a car that runs past still has somewhere to steer to).
    pub fn point_at(&self, s: f64) -> [f64; 2] {
        let n = self.points.len();
        if n == 1 {
            return self.points[0];
        }
        let i = match self.s.iter().position(|x| *x > s) {
            Some(0) => 0,
            Some(i) => i - 1,
            None => n - 2,
        };
        let (a, b) = (self.points[i], self.points[i + 1]);
        let seg = (self.s[i + 1] - self.s[i]).max(1e-12);
        let f = (s - self.s[i]) / seg;
        [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
    }

    /// Arc length and signed lateral offset (left positive) of the closest point.
    pub fn project(&self, p: [f64; 2]) -> (f64, f64) {
        let mut best = (f64::INFINITY, 0.0, 0.0);
        for (i, w) in self.points.windows(2).enumerate() {
            let (a, b) = (w[0], w[1]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len2 = (dx * dx + dy * dy).max(1e-12);
            let f = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0);
            let (qx, qy) = (a[0] + f * dx, a[1] + f * dy);
            let d2 = (p[0] - qx).powi(2) + (p[1] - qy).powi(2);
            if d2 < best.0 {
                let side = (dx * (p[1] - a[1]) - dy * (p[0] - a[0])).signum();
                best = (d2, self.s[i] + f * len2.sqrt(), side * d2.sqrt());
            }
        }
        (best.1, best.2)
    }
}

/// Pure pursuit: the steering angle that arcs the rear axle onto the lane point one
/// look-ahead distance ahead. The trim is added to cancel a known drift.
pub fn pure_pursuit(
    lane: &Lane,
    rear_axle: [f64; 2],
    heading: f64,
    speed: f64,
    wheelbase: f64,
    trim: f64,
) -> f64 {
    let look = (0.25 + 0.5 * speed.abs()).max(0.2);
    let (s, _) = lane.project(rear_axle);
    let target = lane.point_at(s + look);
    let (dx, dy) = (target[0] - rear_axle[0], target[1] - rear_axle[1]);
    let alpha = dy.atan2(dx) - heading;
    let ld = (dx * dx + dy * dy).sqrt().max(1e-6);
    (2.0 * wheelbase * alpha.sin()).atan2(ld) + trim
}

/// The steering trim that cancels a measured drift curvature (1/m).
pub fn trim_for_drift(drift_curvature: f64, wheelbase: f64) -> f64 {
    (-drift_curvature * wheelbase).atan()
}
