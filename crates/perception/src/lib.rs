//! The QCar's perception (the paper's section 4.2), pure and I/O-free:
//! - [`scene`]: what the sensors can hit (bodies and static obstacles), exact 2-D ray casts;
//! - [`lidar`]: the RPLIDAR A2M8 scan (800 points, 12 m, noise, dropouts) and its validation;
//! - [`camera`]: the four CSI cameras, pixel <-> angle (`angle = 0.1840 * pixel + bias`),
//!   simulated detections (occlusion, misses, false positives) and the calibration fit;
//! - [`fusion`]: detections + lidar -> positioned objects, duplicates merged;
//! - [`frame`]: one car's sensors for one frame, end to end;
//! - [`tracker`]: constant-velocity Kalman tracks, gated greedy association, deletion of
//!   tracks unseen for 0.5 s;
//! - [`pipeline`]: the one-slot mailbox between sensor and detector threads (frames dropped, never waited on);
//! - [`metrics`]: tracking accuracy against ground truth (RMSE, misses, false tracks, ID switches).
//!
//! Angles: radians, counter-clockwise from the intersection frame's x axis, except where
//! a name says `deg` (the camera's pixel-to-angle line, as in the paper, is in degrees,
//! clockwise from the camera's axis, since pixels grow to the right).

pub mod camera;
pub mod frame;
pub mod fusion;
pub mod lidar;
pub mod metrics;
pub mod pipeline;
pub mod scene;
pub mod tracker;

pub use camera::{calibrate, CameraDetection, CameraModel, CameraRig, PixelLine};
pub use frame::{Frame, Sensors};
pub use fusion::{fuse, FusedObject, FusionConfig};
pub use lidar::{LidarSpec, Scan, ScanError};
pub use metrics::{TrackingMetrics, TruthObject};
pub use scene::{ObjectClass, Scene, SceneBody};
pub use tracker::{Track, Tracker, TrackerConfig};

/// Wraps an angle into (-pi, pi].
pub fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let r = a.rem_euclid(t);
    if r > std::f64::consts::PI {
        r - t
    } else {
        r
    }
}
