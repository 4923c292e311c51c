//! One simulated QCar's drive train, steering and on-board loop, apart from the rapier
//! body it moves (see `world`).

use crate::control::{pure_pursuit, Lane, SpeedController, SpeedGains};
use crate::odometry::{Encoder, Odometry};
use crate::params::{QcarParams, BATTERY_NOMINAL_V, BATTERY_SHUTDOWN_V};

/// Gravity, m/s^2 (for the tire friction limit).
const G: f64 = 9.81;
/// Below this a car is stopped (m/s).
const STOPPED: f64 = 0.005;

/// A QCar as its agent drives it: a target speed in, an estimated pose out.
#[derive(Clone, Debug)]
pub struct SimQcar {
    pub id: String,
    pub params: QcarParams,
    pub lane: Lane,
    /// Steering trim (rad), from `calibrate_trim` or zero.
    pub trim: f64,
    /// Speed the agent asks for, m/s.
    pub target_speed: f64,
    /// Strongest braking until stopped (a preempted lease, an obstacle).
    pub emergency: bool,
    /// Open-loop steering (calibration runs); `None` follows the lane.
    pub steer_override: Option<f64>,
    /// Comfort limits (acceleration, braking, m/s^2) the speed set-point ramps within,
    /// as the scheduler's plans assume; `None` steps it. Emergency stops ignore it.
    pub ramp: Option<(f64, f64)>,
    setpoint: f64,
    pub controller: SpeedController,
    pub encoder: Encoder,
    pub odometry: Odometry,
    /// Controller period, s (Quanser's examples: 100 Hz).
    pub control_period: f64,
    pub(crate) next_control: f64,
    /// Last commands.
    pub duty: f64,
    pub steer_cmd: f64,
    /// Actuator states.
    pub(crate) drive_accel: f64,
    pub steer: f64,
    pub battery_v: f64,
    /// Ground truth, for reports only: longitudinal speed and distance driven.
    pub true_speed: f64,
    pub true_distance: f64,
}

impl SimQcar {
    pub fn new(
        id: &str,
        params: QcarParams,
        lane: Lane,
        s0: f64,
        gains: SpeedGains,
        seed: u64,
    ) -> SimQcar {
        let controller = SpeedController::new(gains, params.pwm_limit);
        let encoder = Encoder::new(&params, seed);
        let odometry = Odometry::new(&params, s0);
        let battery_v = params.imperfections.battery_start_v;
        SimQcar {
            id: id.to_string(),
            params,
            lane,
            trim: 0.0,
            target_speed: 0.0,
            emergency: false,
            steer_override: None,
            ramp: None,
            setpoint: 0.0,
            controller,
            encoder,
            odometry,
            control_period: 0.01,
            next_control: 0.0,
            duty: 0.0,
            steer_cmd: 0.0,
            drive_accel: 0.0,
            steer: 0.0,
            battery_v,
            true_speed: 0.0,
            true_distance: 0.0,
        }
    }

    /// Drive train, speed estimate and controller as after a long run at `speed`.
    pub(crate) fn set_steady(&mut self, speed: f64) {
        let p = &self.params;
        self.drive_accel = p.drag_per_s * speed + p.rolling_mps2 * speed.signum();
        let gain = p.motor_accel_per_duty * self.battery_v / BATTERY_NOMINAL_V;
        self.duty = self.drive_accel / gain;
        self.odometry.speed = speed;
        self.true_speed = speed;
        self.setpoint = speed;
        self.controller.preset(self.duty, speed);
    }

    /// The on-board loop, when due: read the encoder, update odometry, compute duty and
    /// steering. `rear_axle` and `heading` stand for what the lane camera sees.
    pub(crate) fn control(&mut self, t: f64, rear_axle: [f64; 2], heading: f64) {
        if t + 1e-9 < self.next_control {
            return;
        }
        self.next_control = t + self.control_period;
        let counts = self.encoder.read();
        self.odometry.update(counts, t);
        let v = self.odometry.speed;
        self.duty = if self.emergency {
            self.controller.reset();
            if v.abs() > 0.02 {
                -self.params.pwm_limit * v.signum()
            } else {
                0.0
            }
        } else {
            self.setpoint = match self.ramp {
                Some((up, down)) => self.target_speed.clamp(
                    self.setpoint - down * self.control_period,
                    self.setpoint + up * self.control_period,
                ),
                None => self.target_speed,
            };
            self.controller.duty(self.setpoint, v, self.control_period)
        };
        if self.emergency {
            self.setpoint = v.max(0.0);
        }
        if self.battery_v <= BATTERY_SHUTDOWN_V {
            self.duty = 0.0;
        }
        let limit = self.params.steering_limit_deg.to_radians();
        let steer = self.steer_override.unwrap_or_else(|| {
            pure_pursuit(
                &self.lane,
                rear_axle,
                heading,
                v,
                self.params.wheelbase_m,
                self.trim,
            )
        });
        self.steer_cmd = steer.clamp(-limit, limit);
    }

    /// Drive train and tires over one physics substep: from the body's longitudinal and
    /// lateral speed, the new ones and the yaw rate. Forces are bounded by tire friction.
    pub(crate) fn dynamics(&mut self, dt: f64, v_long: f64, v_lat: f64) -> (f64, f64, f64) {
        let p = &self.params;
        let im = &p.imperfections;
        self.battery_v = (self.battery_v
            - im.battery_sag_v_per_s * dt * (self.duty != 0.0) as u8 as f64)
            .max(0.0);
        let gain = p.motor_accel_per_duty * self.battery_v / BATTERY_NOMINAL_V;
        self.drive_accel += (gain * self.duty - self.drive_accel) * (dt / p.motor_tau_s).min(1.0);
        let grip = p.tire_friction * G;
        let tire = (self.drive_accel - p.drag_per_s * v_long).clamp(-grip, grip);
        let mut v = v_long + tire * dt;
        // Rolling resistance brings a car to rest; it never pushes it backwards.
        let roll = p.rolling_mps2 * dt;
        v = if v.abs() <= roll {
            0.0
        } else {
            v - roll * v.signum()
        };
        if v.abs() < STOPPED && self.duty == 0.0 {
            v = 0.0;
        }
        // Braking stops the car; it backs up only when asked to (the ESC needs a
        // deliberate reverse command).
        if v_long >= 0.0 && v < 0.0 && (self.emergency || self.target_speed >= 0.0) {
            v = 0.0;
            self.drive_accel = self.drive_accel.max(0.0);
        }
        let limit = p.steering_limit_deg.to_radians();
        self.steer +=
            (self.steer_cmd.clamp(-limit, limit) - self.steer) * (dt / p.steering_tau_s).min(1.0);
        let mut yaw = v * self.steer.tan() / p.wheelbase_m + im.drift_curvature_per_m * v;
        if v.abs() > 1e-6 {
            let max_yaw = grip / v.abs();
            yaw = yaw.clamp(-max_yaw, max_yaw);
        }
        // Tires take out sideways motion within a few milliseconds.
        let lat = v_lat * (-dt / 0.01).exp();
        self.true_speed = v;
        self.true_distance += v.abs() * dt;
        self.encoder.advance(v * dt);
        (v, lat, yaw)
    }
}
