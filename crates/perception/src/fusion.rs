//! Camera boxes + lidar ranges -> positioned objects (the paper: the lidar points inside a
//! box's angle range give its range), then duplicates merged: the same object seen by
//! two adjacent cameras, and the doubles that non-maximum suppression lets through.

use crate::camera::{CameraDetection, CameraRig, PixelLine};
use crate::lidar::Scan;
use crate::scene::ObjectClass;
use crate::wrap;
use leaseway_core::Vec2;

/// Fusion parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FusionConfig {
    /// The pixel line perception believes for each camera (nominal or calibrated).
    pub lines: Vec<PixelLine>,
    /// Central share of a box's angle range whose lidar points are used (the edges catch
    /// the background).
    pub core: f64,
    /// Quantile of the ranges in the box taken as the object's near surface.
    pub quantile: f64,
    /// From the near surface to the object's centre, metres: car, person.
    pub depth: (f64, f64),
    /// Two boxes of one class whose objects are closer than this are one object, metres
    /// (car, person), if they come from different cameras (the 160-degree cameras
    /// overlap) or overlap in angle in one camera (a double that NMS let through): two
    /// cars side by side in one camera stay two.
    pub merge: (f64, f64),
}

impl FusionConfig {
    /// For a rig, believing each camera's nominal line; lengths x `k`.
    pub fn nominal(rig: &CameraRig, k: f64) -> FusionConfig {
        FusionConfig {
            lines: rig
                .cameras
                .iter()
                .map(|c| PixelLine::nominal(c.width))
                .collect(),
            core: 0.6,
            quantile: 0.25,
            depth: (0.1 * k, 0.02 * k),
            merge: (0.3 * k, 0.1 * k),
        }
    }
}

/// A fused object, world frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FusedObject {
    /// Class.
    pub class: ObjectClass,
    /// Estimated centre.
    pub pos: Vec2,
    /// Best detector confidence among the merged boxes.
    pub score: f64,
    /// Cameras that saw it.
    pub cameras: Vec<usize>,
    /// The bodies its boxes came from (simulation only), for diagnostics.
    pub truth: Vec<String>,
}

/// What one frame of fusion did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FusionStats {
    /// Boxes in.
    pub boxes: usize,
    /// Boxes with no lidar return in their angle range (dropped).
    pub no_range: usize,
    /// Boxes merged into another.
    pub merged: usize,
}

/// Fuses one frame: each box's angle range (through the believed pixel line) selects the
/// lidar points whose bearing from that camera falls inside it; their low quantile is the
/// near surface; the centre lies `depth` further on. Then greedy merging by score.
pub fn fuse(
    dets: &[CameraDetection],
    scan: &Scan,
    rig: &CameraRig,
    pos: Vec2,
    heading: f64,
    cfg: &FusionConfig,
    stats: &mut FusionStats,
) -> Vec<FusedObject> {
    // Scan points in the world frame, once.
    let points: Vec<Vec2> = scan
        .ranges
        .iter()
        .enumerate()
        .filter(|(_, &r)| r > 0.0)
        .map(|(k, &r)| scan.origin + Vec2::from_heading(scan.start + k as f64 * scan.step) * r)
        .collect();
    let mut objs: Vec<FusedObject> = Vec::new();
    // Per object: (camera, world bearing interval) of each merged box.
    let mut spans: Vec<Vec<(usize, f64, f64)>> = Vec::new();
    let mut order: Vec<usize> = (0..dets.len()).collect();
    order.sort_by(|&a, &b| dets[b].score.total_cmp(&dets[a].score).then(a.cmp(&b)));
    stats.boxes += dets.len();
    for i in order {
        let d = &dets[i];
        let Some(line) = cfg.lines.get(d.camera) else {
            continue;
        };
        let (cpos, axis) = rig.pose(d.camera, pos, heading);
        // Clockwise degrees -> counter-clockwise radians from the camera axis.
        let (a_left, a_right) = (
            -line.angle(d.bbox[0]).to_radians(),
            -line.angle(d.bbox[2]).to_radians(),
        );
        let (mid, half) = (
            0.5 * (a_left + a_right),
            0.5 * (a_left - a_right).abs() * cfg.core,
        );
        let mut ranges: Vec<(f64, Vec2)> = points
            .iter()
            .filter_map(|&p| {
                let r = p - cpos;
                let a = wrap(r.y.atan2(r.x) - axis - mid);
                (a.abs() <= half.max(0.2_f64.to_radians())).then(|| (r.norm(), p))
            })
            .collect();
        if ranges.is_empty() {
            stats.no_range += 1;
            continue;
        }
        ranges.sort_by(|a, b| a.0.total_cmp(&b.0));
        let q = ((ranges.len() - 1) as f64 * cfg.quantile).round() as usize;
        let surface = ranges[q].0;
        let (depth, gate) = match d.class {
            ObjectClass::Car => (cfg.depth.0, cfg.merge.0),
            ObjectClass::Person => (cfg.depth.1, cfg.merge.1),
        };
        let centre = cpos + Vec2::from_heading(axis + mid) * (surface + depth);
        let (b0, b1) = (axis + a_right, axis + a_left);
        let same = |s: &[(usize, f64, f64)]| {
            s.iter().all(|&(c, s0, s1)| {
                if c != d.camera {
                    return true;
                }
                // In b0's frame: this box is [0, b1 - b0], the other [r0, r0 + (s1 - s0)].
                let r0 = wrap(s0 - b0);
                let inter = (r0 + (s1 - s0)).min(b1 - b0) - r0.max(0.0);
                inter > 0.5 * (s1 - s0).min(b1 - b0)
            })
        };
        if let Some(k) = (0..objs.len()).find(|&k| {
            objs[k].class == d.class && (objs[k].pos - centre).norm() < gate && same(&spans[k])
        }) {
            spans[k].push((d.camera, b0, b1));
            let o = &mut objs[k];
            stats.merged += 1;
            let n = o.cameras.len() as f64;
            o.pos = (o.pos * n + centre) * (1.0 / (n + 1.0));
            o.cameras.push(d.camera);
            o.truth.extend(d.truth.iter().cloned());
            continue;
        }
        spans.push(vec![(d.camera, b0, b1)]);
        objs.push(FusedObject {
            class: d.class,
            pos: centre,
            score: d.score,
            cameras: vec![d.camera],
            truth: d.truth.iter().cloned().collect(),
        });
    }
    objs
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lidar::LidarSpec;
    use crate::scene::{Scene, SceneBody};
    use leaseway_core::OrientedBox;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn a_car_seen_by_two_cameras_is_one_object_near_its_centre() {
        let rig = CameraRig {
            miss_rate: 0.0,
            false_positive_rate: 0.0,
            ..CameraRig::qcar(1.0)
        };
        // 45 degrees front-left: both the front and the left camera see it.
        let body = SceneBody {
            id: "c".into(),
            class: Some(ObjectClass::Car),
            obb: OrientedBox {
                center: Vec2::new(1.5, 1.5),
                axis: Vec2::new(1.0, 0.0),
                half_len: 0.21,
                half_width: 0.1,
            },
            height: 0.2,
        };
        let scene = Scene { bodies: vec![body] };
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let scan = Scan::simulate(
            &LidarSpec::default(),
            &scene,
            Vec2::default(),
            0.0,
            None,
            &mut rng,
        );
        let dets = rig.simulate(&scene, Vec2::default(), 0.0, None, &mut rng);
        assert!(dets.len() >= 2, "{dets:?}");
        let mut stats = FusionStats::default();
        let objs = fuse(
            &dets,
            &scan,
            &rig,
            Vec2::default(),
            0.0,
            &FusionConfig::nominal(&rig, 1.0),
            &mut stats,
        );
        assert_eq!(objs.len(), 1, "{objs:?}");
        assert!(objs[0].cameras.len() >= 2);
        let err = (objs[0].pos - Vec2::new(1.5, 1.5)).norm();
        assert!(err < 0.1, "error {err} at {:?}", objs[0].pos);
        // Without lidar returns the box cannot be placed: dropped and counted.
        let empty = Scan {
            ranges: vec![0.0; 800],
            ..scan
        };
        let mut stats = FusionStats::default();
        assert!(fuse(
            &dets,
            &empty,
            &rig,
            Vec2::default(),
            0.0,
            &FusionConfig::nominal(&rig, 1.0),
            &mut stats
        )
        .is_empty());
        assert_eq!(stats.no_range, dets.len());
    }
}
