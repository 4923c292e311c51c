//! One car's sensors for one frame, end to end: one fan of rays around the car serves the
//! lidar scan, the cameras' occlusion test and (for the metrics) what the car could see;
//! then the cameras' boxes, and their fusion with the scan into positioned objects.

use crate::camera::CameraRig;
use crate::fusion::{fuse, FusedObject, FusionConfig, FusionStats};
use crate::lidar::{LidarSpec, Scan, ScanError};
use crate::scene::{Scene, ZBuffer};
use leaseway_core::{OrientedBox, Vec2};
use rand_chacha::ChaCha8Rng;

/// A car's lidar, cameras and fusion settings.
#[derive(Clone, Debug)]
pub struct Sensors {
    /// The lidar.
    pub lidar: LidarSpec,
    /// The four cameras and the detector's error rates.
    pub rig: CameraRig,
    /// How boxes and ranges are fused.
    pub fusion: FusionConfig,
}

/// What one frame produced.
#[derive(Clone, Debug)]
pub struct Frame {
    /// The fan of rays (noise-free), for visibility questions.
    pub fan: ZBuffer,
    /// The lidar scan.
    pub scan: Scan,
    /// Fused objects.
    pub objects: Vec<FusedObject>,
}

impl Sensors {
    /// Senses the scene from a car at `origin` heading `heading` (its own body `skip`);
    /// `known`: footprints of the cars that publish their own state (see [`fuse`]).
    #[allow(clippy::too_many_arguments)]
    pub fn frame(
        &self,
        scene: &Scene,
        origin: Vec2,
        heading: f64,
        skip: Option<usize>,
        known: &[OrientedBox],
        rng: &mut ChaCha8Rng,
        stats: &mut FusionStats,
    ) -> Result<Frame, ScanError> {
        let reach = self.lidar.range_m.max(self.rig.range_m * 1.5);
        let fan = ZBuffer::cast(
            scene,
            origin,
            heading - std::f64::consts::PI,
            self.lidar.step(),
            self.lidar.points,
            reach,
            skip,
        );
        let mut scan = Scan::from_zbuffer(&self.lidar, &fan, rng);
        scan.sanitize()?;
        let dets = self.rig.simulate_z(scene, &fan, origin, heading, skip, rng);
        let objects = fuse(
            &dets,
            &scan,
            &self.rig,
            origin,
            heading,
            known,
            &self.fusion,
            stats,
        );
        Ok(Frame { fan, scan, objects })
    }
}
