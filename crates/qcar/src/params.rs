//! The QCar's parameters: the paper's body table, Quanser's drive constants, and the
//! imperfections the paper's first requirement exists for. Checked when loaded.

use serde::{Deserialize, Serialize};

/// One simulated QCar. Defaults are the paper's table (appendix A) and Quanser's `pal`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QcarParams {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Body length and width, m.
    pub length_m: f64,
    pub width_m: f64,
    /// Front to rear axle, m.
    pub wheelbase_m: f64,
    /// Left to right wheel, m.
    pub track_m: f64,
    /// Nominal tire diameter, m (odometry assumes it).
    pub tire_diameter_m: f64,
    /// Steering limit, degrees each way.
    pub steering_limit_deg: f64,
    /// Steering servo time constant, s.
    pub steering_tau_s: f64,
    /// PWM duty clip (Quanser's `pwmLimit`).
    pub pwm_limit: f64,
    /// Motor: acceleration per unit duty at full battery, m/s^2.
    pub motor_accel_per_duty: f64,
    /// Motor torque response time constant, s.
    pub motor_tau_s: f64,
    /// Speed-dependent drag, 1/s: with the motor gain it sets duty -> speed
    /// (about `duty = 0.1 v`, as the paper's feed-forward assumes).
    pub drag_per_s: f64,
    /// Rolling resistance, m/s^2.
    pub rolling_mps2: f64,
    /// Tire friction coefficient (bounds traction, braking and cornering).
    pub tire_friction: f64,
    /// Imperfections.
    pub imperfections: Imperfections,
}

/// What makes a real QCar drift, mis-measure and slow down.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Imperfections {
    /// Steady yaw drift with no steering command (unequal wheel diameters, suspension
    /// tilt), as a path curvature, 1/m (positive = to the left).
    pub drift_curvature_per_m: f64,
    /// Actual driven-tire diameter relative to nominal (0.01 = 1% larger): odometry
    /// that assumes the nominal diameter is off by as much.
    pub tire_diameter_error: f64,
    /// Encoder noise: standard deviation of the counts per read.
    pub encoder_noise_counts: f64,
    /// Battery voltage at the start (3S LiPo: 12.6 V full).
    pub battery_start_v: f64,
    /// Voltage lost per second of driving (sag), V/s.
    pub battery_sag_v_per_s: f64,
}

impl Default for QcarParams {
    fn default() -> Self {
        QcarParams {
            mass_kg: 2.7,
            length_m: 0.425,
            width_m: 0.192,
            wheelbase_m: 0.256,
            track_m: 0.170,
            tire_diameter_m: 0.066,
            steering_limit_deg: 30.0,
            steering_tau_s: 0.05,
            pwm_limit: 0.3,
            // 38 / 4: steady speed 9.5 x duty, a little under the paper's 10 x duty, so
            // feed-forward alone undershoots as on the real car.
            motor_accel_per_duty: 38.0,
            motor_tau_s: 0.08,
            drag_per_s: 4.0,
            rolling_mps2: 0.08,
            tire_friction: 0.7,
            imperfections: Imperfections::default(),
        }
    }
}

impl Default for Imperfections {
    fn default() -> Self {
        Imperfections {
            drift_curvature_per_m: 0.0,
            tire_diameter_error: 0.0,
            encoder_noise_counts: 0.0,
            battery_start_v: 12.3,
            battery_sag_v_per_s: 0.0,
        }
    }
}

impl Imperfections {
    /// A typical lab car: drifts left, tires 1.5% worn, noisy encoder, sagging battery.
    pub fn typical() -> Imperfections {
        Imperfections {
            drift_curvature_per_m: 0.12,
            tire_diameter_error: -0.015,
            encoder_noise_counts: 20.0,
            battery_start_v: 12.3,
            battery_sag_v_per_s: 0.004,
        }
    }
}

/// Nominal battery voltage at which the motor gain holds.
pub const BATTERY_NOMINAL_V: f64 = 12.0;
/// Below this the QCar shuts down (3S LiPo).
pub const BATTERY_SHUTDOWN_V: f64 = 10.0;
/// Encoder counts per motor revolution (720 lines, 4x quadrature).
pub const COUNTS_PER_MOTOR_REV: f64 = 720.0 * 4.0;
/// Pinion to spur gear ratio (wheel revolutions per motor revolution).
pub const GEAR_RATIO: f64 = (13.0 * 19.0) / (70.0 * 37.0);

/// A parameter outside its range: which and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("qcar parameter `{field}` = {value}: {why}")]
pub struct ParamError {
    pub field: &'static str,
    pub value: f64,
    pub why: &'static str,
}

impl QcarParams {
    /// Metres travelled per encoder count with the nominal tire.
    pub fn metres_per_count(&self) -> f64 {
        std::f64::consts::PI * self.tire_diameter_m * GEAR_RATIO / COUNTS_PER_MOTOR_REV
    }

    /// Steady speed for a duty at nominal battery, m/s.
    pub fn steady_speed(&self, duty: f64) -> f64 {
        (self.motor_accel_per_duty * duty - self.rolling_mps2 * duty.signum()) / self.drag_per_s
    }

    /// Rejects values no QCar can have, so a scenario fails at load, not at step 10,000.
    pub fn validate(&self) -> Result<(), ParamError> {
        let positive: [(&'static str, f64); 11] = [
            ("mass_kg", self.mass_kg),
            ("length_m", self.length_m),
            ("width_m", self.width_m),
            ("wheelbase_m", self.wheelbase_m),
            ("track_m", self.track_m),
            ("tire_diameter_m", self.tire_diameter_m),
            ("steering_tau_s", self.steering_tau_s),
            ("motor_accel_per_duty", self.motor_accel_per_duty),
            ("motor_tau_s", self.motor_tau_s),
            ("drag_per_s", self.drag_per_s),
            ("tire_friction", self.tire_friction),
        ];
        for (field, value) in positive {
            // `!(x > 0)` also rejects NaN.
            if !(value > 0.0) || !value.is_finite() {
                return Err(ParamError {
                    field,
                    value,
                    why: "must be a finite number > 0",
                });
            }
        }
        let checks: [(&'static str, f64, bool, &'static str); 8] = [
            (
                "steering_limit_deg",
                self.steering_limit_deg,
                self.steering_limit_deg > 0.0 && self.steering_limit_deg < 90.0,
                "must be in (0, 90) degrees",
            ),
            (
                "pwm_limit",
                self.pwm_limit,
                self.pwm_limit > 0.0 && self.pwm_limit <= 1.0,
                "must be in (0, 1]",
            ),
            (
                "rolling_mps2",
                self.rolling_mps2,
                self.rolling_mps2 >= 0.0,
                "must be >= 0",
            ),
            (
                "wheelbase_m",
                self.wheelbase_m,
                self.wheelbase_m < self.length_m,
                "must be shorter than the body",
            ),
            (
                "imperfections.tire_diameter_error",
                self.imperfections.tire_diameter_error,
                self.imperfections.tire_diameter_error.abs() < 0.5,
                "must be within +-0.5",
            ),
            (
                "imperfections.encoder_noise_counts",
                self.imperfections.encoder_noise_counts,
                self.imperfections.encoder_noise_counts >= 0.0,
                "must be >= 0",
            ),
            (
                "imperfections.battery_start_v",
                self.imperfections.battery_start_v,
                self.imperfections.battery_start_v > BATTERY_SHUTDOWN_V
                    && self.imperfections.battery_start_v <= 12.6,
                "must be in (10.0, 12.6] V (3S LiPo)",
            ),
            (
                "imperfections.drift_curvature_per_m",
                self.imperfections.drift_curvature_per_m,
                self.imperfections.drift_curvature_per_m.abs() < 2.0,
                "must be within +-2 1/m",
            ),
        ];
        for (field, value, ok, why) in checks {
            if !ok || !value.is_finite() {
                return Err(ParamError { field, value, why });
            }
        }
        if !(self.imperfections.battery_sag_v_per_s >= 0.0) {
            return Err(ParamError {
                field: "imperfections.battery_sag_v_per_s",
                value: self.imperfections.battery_sag_v_per_s,
                why: "must be >= 0",
            });
        }
        Ok(())
    }
}
