//! Camera boxes + lidar ranges -> positioned objects (the paper: the lidar points inside a
//! box's angle range give its range), then duplicates merged: the same object seen by
//! two adjacent cameras, and the doubles that non-maximum suppression lets through.

use crate::camera::{CameraDetection, CameraRig, PixelLine};
use crate::lidar::Scan;
use crate::scene::ObjectClass;
use crate::wrap;
use leaseway_core::{OrientedBox, Vec2};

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
    /// Lidar points in a box whose ranges are further apart than this plus
    /// `cluster_gap_per_m` times their range belong to different things (an object in front
    /// of the detected one, or the background through a gap), metres. The share grows with
    /// range because rays spread: a surface seen at a grazing angle steps further per ray.
    pub cluster_gap: f64,
    /// See `cluster_gap`.
    pub cluster_gap_per_m: f64,
    /// Lidar points this close to a known footprint (a connected car's, from its own
    /// state) are that car's, metres.
    pub known_margin: f64,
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
            cluster_gap: 0.1 * k,
            cluster_gap_per_m: 0.05,
            known_margin: 0.05 * k,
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
    /// Boxes whose lidar points all lie on known footprints (connected cars: dropped,
    /// they publish where they are).
    pub on_known: usize,
}

/// Fuses one frame: each box's angle range (through the believed pixel line) selects the
/// lidar points whose bearing from that camera falls inside it; their dominant range
/// cluster's low quantile is the near surface; the centre lies `depth` further on. Then
/// greedy merging by score. `known`: footprints of cars that publish their own state
/// (connected cars); their points are set aside first, so a box on one of them finds no
/// range (it is that car) and a box on something behind or before one finds its own.
#[allow(clippy::too_many_arguments)]
pub fn fuse(
    dets: &[CameraDetection],
    scan: &Scan,
    rig: &CameraRig,
    pos: Vec2,
    heading: f64,
    known: &[OrientedBox],
    cfg: &FusionConfig,
    stats: &mut FusionStats,
) -> Vec<FusedObject> {
    let on_known = known_points(scan, known, cfg.known_margin);
    // Scan points in the world frame, once; and those on known footprints.
    let mut points: Vec<Vec2> = Vec::new();
    let mut known_pts: Vec<Vec2> = Vec::new();
    for (k, &r) in scan.ranges.iter().enumerate() {
        if r > 0.0 {
            let p = scan.origin + Vec2::from_heading(scan.start + k as f64 * scan.step) * r;
            if on_known[k] {
                known_pts.push(p);
            } else {
                points.push(p);
            }
        }
    }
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
        let inside = |p: &Vec2| {
            let r = *p - cpos;
            let a = wrap(r.y.atan2(r.x) - axis - mid);
            (a.abs() <= half.max(0.2_f64.to_radians())).then(|| (r.norm(), *p))
        };
        let mut ranges: Vec<(f64, Vec2)> = points.iter().filter_map(inside).collect();
        let known_in = known_pts.iter().filter(|p| inside(p).is_some()).count();
        if ranges.is_empty() {
            if known_in > 0 {
                stats.on_known += 1;
            } else {
                stats.no_range += 1;
            }
            continue;
        }
        ranges.sort_by(|a, b| a.0.total_cmp(&b.0));
        let ranges = dominant_cluster(&ranges, cfg.cluster_gap, cfg.cluster_gap_per_m);
        // Mostly a known car: the box is that car's (what else it holds stands before or
        // behind it: a pedestrian in front of a connected car is not a car).
        if known_in > ranges.len() {
            stats.on_known += 1;
            continue;
        }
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

/// Which rays of the scan end on (or within `margin` of) one of the `known` footprints
/// (but the one the sensor stands in). Only the rays each footprint spans are tested.
fn known_points(scan: &Scan, known: &[OrientedBox], margin: f64) -> Vec<bool> {
    let n = scan.ranges.len();
    let mut on = vec![false; n];
    if n == 0 || scan.step <= 0.0 {
        return on;
    }
    for b in known {
        if b.distance_to(scan.origin) == 0.0 {
            continue; // the footprint the sensor stands in: its own car's
        }
        let rel = b.center - scan.origin;
        let dist = rel.norm();
        let reach = b.half_len.hypot(b.half_width) + margin;
        // The bearings it spans (all of them if the sensor is inside its reach).
        let half = if dist <= reach {
            std::f64::consts::PI
        } else {
            (reach / dist).asin()
        };
        let centre = rel.y.atan2(rel.x);
        let k0 = ((centre - half - scan.start) / scan.step).floor() as i64;
        let k1 = ((centre + half - scan.start) / scan.step).ceil() as i64;
        for k in k0..=k1.min(k0 + n as i64 - 1) {
            let i = k.rem_euclid(n as i64) as usize;
            let r = scan.ranges[i];
            if r > 0.0 && !on[i] {
                let p = scan.origin + Vec2::from_heading(scan.start + i as f64 * scan.step) * r;
                on[i] = b.distance_to(p) <= margin;
            }
        }
    }
    on
}

/// The points (sorted by range) of the thing the box is about: split where consecutive
/// ranges jump by more than `gap + per_m * range`, keep the cluster with the most points (the nearest of
/// equals). A box spans its object's visible extent, so whatever stands in front of the
/// object inside that extent (a pedestrian before a car, a car's edge before a pedestrian)
/// and the background seen past its edges are the smaller clusters; the low quantile of
/// all the points took the range of the thing in front.
fn dominant_cluster(sorted: &[(f64, Vec2)], gap: f64, per_m: f64) -> &[(f64, Vec2)] {
    let mut best = (0, 0);
    let mut start = 0;
    for i in 1..=sorted.len() {
        if i == sorted.len() || sorted[i].0 - sorted[i - 1].0 > gap + per_m * sorted[i - 1].0 {
            if i - start > best.1 - best.0 {
                best = (start, i);
            }
            start = i;
        }
    }
    &sorted[best.0..best.1]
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
            &[],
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
            &[],
            &FusionConfig::nominal(&rig, 1.0),
            &mut stats
        )
        .is_empty());
        assert_eq!(stats.no_range, dets.len());
    }

    fn body(
        id: &str,
        class: ObjectClass,
        x: f64,
        y: f64,
        half_len: f64,
        half_width: f64,
    ) -> SceneBody {
        SceneBody {
            id: id.into(),
            class: Some(class),
            obb: OrientedBox {
                center: Vec2::new(x, y),
                axis: Vec2::new(0.0, 1.0),
                half_len,
                half_width,
            },
            height: 0.2,
        }
    }

    /// A car broadside 3 m ahead and a pedestrian 1 m in front of its middle: the car's box
    /// holds the pedestrian's lidar points too, and the car is placed by its own (the most
    /// points in the box), not at the pedestrian's range.
    fn car_behind_a_pedestrian(known: &[OrientedBox]) -> (Vec<FusedObject>, FusionStats) {
        let rig = CameraRig {
            miss_rate: 0.0,
            false_positive_rate: 0.0,
            pixel_noise: 0.0,
            ..CameraRig::qcar(1.0)
        };
        let car = body("car", ObjectClass::Car, 3.0, 0.0, 0.21, 0.1);
        let ped = body("ped", ObjectClass::Person, 2.0, 0.0, 0.04, 0.04);
        let scene = Scene {
            bodies: vec![car, ped],
        };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let lidar = LidarSpec {
            noise_m: 0.0,
            dropout: 0.0,
            ..LidarSpec::default()
        };
        let scan = Scan::simulate(&lidar, &scene, Vec2::default(), 0.0, None, &mut rng);
        let dets = rig.simulate(&scene, Vec2::default(), 0.0, None, &mut rng);
        assert!(
            dets.iter().any(|d| d.class == ObjectClass::Car)
                && dets.iter().any(|d| d.class == ObjectClass::Person),
            "{dets:?}"
        );
        let mut stats = FusionStats::default();
        let objs = fuse(
            &dets,
            &scan,
            &rig,
            Vec2::default(),
            0.0,
            known,
            &FusionConfig::nominal(&rig, 1.0),
            &mut stats,
        );
        (objs, stats)
    }

    #[test]
    fn a_car_is_ranged_by_its_own_points_not_by_a_pedestrian_in_front_of_it() {
        let (objs, _) = car_behind_a_pedestrian(&[]);
        let car: Vec<_> = objs
            .iter()
            .filter(|o| o.class == ObjectClass::Car)
            .collect();
        assert_eq!(car.len(), 1, "{objs:?}");
        // Its near side is at 2.9 m: the centre estimate is about 3.0, not near 2.0.
        assert!((car[0].pos.x - 3.0).abs() < 0.15, "{:?}", car[0].pos);
        let ped: Vec<_> = objs
            .iter()
            .filter(|o| o.class == ObjectClass::Person)
            .collect();
        assert_eq!(ped.len(), 1, "{objs:?}");
        assert!(
            (ped[0].pos - Vec2::new(2.0, 0.0)).norm() < 0.1,
            "{:?}",
            ped[0].pos
        );
    }

    #[test]
    fn a_known_car_gives_no_object_and_the_pedestrian_before_it_stays_a_pedestrian() {
        // The car publishes its state: its footprint is known.
        let known = [OrientedBox {
            center: Vec2::new(3.0, 0.0),
            axis: Vec2::new(0.0, 1.0),
            half_len: 0.21,
            half_width: 0.1,
        }];
        let (objs, stats) = car_behind_a_pedestrian(&known);
        assert!(
            objs.iter().all(|o| o.class == ObjectClass::Person),
            "no car object: {objs:?}"
        );
        assert_eq!(objs.len(), 1, "{objs:?}");
        assert!(
            (objs[0].pos - Vec2::new(2.0, 0.0)).norm() < 0.1,
            "{:?}",
            objs[0].pos
        );
        assert!(stats.on_known >= 1, "{stats:?}");
        // The footprint the sensor stands in is its own, not a known other car.
        let own = [OrientedBox {
            center: Vec2::default(),
            axis: Vec2::new(1.0, 0.0),
            half_len: 0.21,
            half_width: 0.1,
        }];
        let (objs, stats) = car_behind_a_pedestrian(&own);
        assert_eq!((objs.len(), stats.on_known), (2, 0), "{objs:?}");
    }
}
