//! A simulated Quanser QCar: a rapier2d rigid body with the paper's drive train, tire
//! friction limits and imperfections; the paper's speed controller (feed-forward, or
//! feed-forward plus PI) and pure-pursuit steering with a drift trim; encoder odometry
//! along the known path. Facts: Quanser's QCar documentation and the paper's section 4.1.
// `!(x > 0.0)` is how the checks here reject NaN as well as non-positive values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod car;
pub mod control;
pub mod odometry;
pub mod params;
pub mod world;

pub use car::SimQcar;
pub use control::{pure_pursuit, trim_for_drift, Lane, SpeedController, SpeedGains, SpeedMode};
pub use odometry::{Encoder, Odometry};
pub use params::{Imperfections, ParamError, QcarParams};
pub use world::{Contact, Pose, QcarWorld, SUBSTEP_S};

/// Calibrates the steering trim as a lab would: drive straight with the wheels centred
/// for a few metres on an empty mat, measure the heading change per metre, and steer
/// against it. Returns the trim (rad) and the drift curvature it measured (1/m).
pub fn calibrate_trim(params: &QcarParams, gains: SpeedGains) -> (f64, f64) {
    let lane = Lane::new(vec![[0.0, 0.0], [10.0, 0.0]]);
    let mut car = SimQcar::new("calibration", params.clone(), lane, 0.0, gains, 0);
    car.steer_override = Some(0.0);
    car.target_speed = 0.5;
    let mut w = QcarWorld::new();
    w.add_qcar(
        car,
        Pose {
            x: 0.0,
            y: 0.0,
            heading: 0.0,
        },
    );
    w.step(1.0);
    let (p0, d0) = (
        w.pose("calibration").unwrap(),
        w.cars().next().unwrap().true_distance,
    );
    w.step(4.0);
    let (p1, d1) = (
        w.pose("calibration").unwrap(),
        w.cars().next().unwrap().true_distance,
    );
    let curvature = (p1.heading - p0.heading) / (d1 - d0).max(1e-6);
    (trim_for_drift(curvature, params.wheelbase_m), curvature)
}
