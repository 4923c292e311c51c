//! The four CSI cameras (front, left, rear, right; 160 x 120 degrees; 820 x 410 frames
//! as Quanser's driver delivers them) and the paper's pixel-to-angle line.
//!
//! A simulated camera reports what a detector would: a box per visible car or person
//! (its footprint's angular extent through the camera's true pixel line, occlusion by
//! ray tests), with misses and false positives at configurable rates. Perception maps
//! boxes back to angles with the line it believes (nominal or calibrated), so a badly
//! calibrated camera shows up as position error, as on the real car.

use crate::lidar::gaussian;
use crate::scene::{angular_extent, ObjectClass, Scene, ZBuffer};
use crate::wrap;
use leaseway_core::Vec2;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// `angle_deg = slope * pixel + bias`: degrees clockwise from the camera's axis at
/// horizontal pixel `pixel` (the paper: slope 0.1840).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PixelLine {
    /// Degrees per pixel.
    pub slope: f64,
    /// Degrees at pixel 0.
    pub bias: f64,
}

impl PixelLine {
    /// The paper's slope, centred on a frame `width` pixels wide.
    pub fn nominal(width: u32) -> PixelLine {
        PixelLine {
            slope: 0.1840,
            bias: -0.1840 * width as f64 / 2.0,
        }
    }
    /// Angle (degrees clockwise) at a pixel column.
    pub fn angle(&self, px: f64) -> f64 {
        self.slope * px + self.bias
    }
    /// Pixel column at an angle (degrees clockwise).
    pub fn pixel(&self, deg: f64) -> f64 {
        (deg - self.bias) / self.slope
    }
}

/// Fits the pixel line to `(pixel, angle_deg)` pairs from targets at known bearings
/// (least squares). None with fewer than two distinct pixels.
pub fn calibrate(samples: &[(f64, f64)]) -> Option<PixelLine> {
    let n = samples.len() as f64;
    if samples.len() < 2 {
        return None;
    }
    let (mx, my) = samples
        .iter()
        .fold((0.0, 0.0), |(a, b), &(x, y)| (a + x / n, b + y / n));
    let sxx: f64 = samples.iter().map(|&(x, _)| (x - mx) * (x - mx)).sum();
    if sxx < 1e-9 {
        return None;
    }
    let sxy: f64 = samples.iter().map(|&(x, y)| (x - mx) * (y - my)).sum();
    let slope = sxy / sxx;
    Some(PixelLine {
        slope,
        bias: my - slope * mx,
    })
}

/// One camera on the car.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CameraModel {
    /// front, left, rear, right.
    pub name: String,
    /// Axis relative to the car's heading, radians counter-clockwise.
    pub yaw: f64,
    /// Mount point in the car frame (forward, left), metres.
    pub mount: (f64, f64),
    /// Mount height, metres.
    pub height_m: f64,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Vertical field of view, degrees.
    pub vfov_deg: f64,
    /// Frame size, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// How this camera really maps pixels to angles (the simulation's truth).
    pub line: PixelLine,
}

/// A box as a detector reports it.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CameraDetection {
    /// Index of the camera in the rig.
    pub camera: usize,
    /// Class.
    pub class: ObjectClass,
    /// Confidence.
    pub score: f64,
    /// Left, top, right, bottom, pixels.
    pub bbox: [f64; 4],
    /// The body it came from (simulation only; None for a false positive or a real detector).
    pub truth: Option<String>,
}

/// The four cameras and the detector's error rates.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CameraRig {
    /// Cameras (QCar 1 driver ids: right 0, rear 1, left 2, front 3; here front, left, rear, right).
    pub cameras: Vec<CameraModel>,
    /// Detection range, metres.
    pub range_m: f64,
    /// Chance a visible object is missed in a frame.
    pub miss_rate: f64,
    /// Expected false boxes per camera per frame.
    pub false_positive_rate: f64,
    /// Box edge noise, pixels (standard deviation).
    pub pixel_noise: f64,
    /// Share of an object's angular extent that must be unoccluded for a detection.
    pub min_visible: f64,
}

impl CameraRig {
    /// The QCar's rig at lab scale (lengths x `k` for city scale), nominal lines.
    pub fn qcar(k: f64) -> CameraRig {
        let cam = |name: &str, yaw_deg: f64, mount: (f64, f64)| CameraModel {
            name: name.into(),
            yaw: yaw_deg.to_radians(),
            mount: (mount.0 * k, mount.1 * k),
            height_m: 0.15 * k,
            hfov_deg: 160.0,
            vfov_deg: 120.0,
            width: 820,
            height: 410,
            line: PixelLine::nominal(820),
        };
        CameraRig {
            cameras: vec![
                cam("front", 0.0, (0.2, 0.0)),
                cam("left", 90.0, (0.0, 0.09)),
                cam("rear", 180.0, (-0.17, 0.0)),
                cam("right", -90.0, (0.0, -0.09)),
            ],
            range_m: 6.0 * k,
            miss_rate: 0.05,
            false_positive_rate: 0.01,
            pixel_noise: 2.0,
            min_visible: 0.3,
        }
    }

    /// Where camera `i` is and which way it looks, for a car at `pos` heading `heading`.
    pub fn pose(&self, i: usize, pos: Vec2, heading: f64) -> (Vec2, f64) {
        let c = &self.cameras[i];
        let f = Vec2::from_heading(heading);
        (pos + f * c.mount.0 + f.perp() * c.mount.1, heading + c.yaw)
    }

    /// What the detector reports this frame. `skip`: the observer's own body. Occlusion
    /// from a fan of rays at 0.25 degrees around the car.
    pub fn simulate(
        &self,
        scene: &Scene,
        pos: Vec2,
        heading: f64,
        skip: Option<usize>,
        rng: &mut ChaCha8Rng,
    ) -> Vec<CameraDetection> {
        let n = 1440;
        let z = ZBuffer::cast(
            scene,
            pos,
            heading - std::f64::consts::PI,
            std::f64::consts::TAU / n as f64,
            n,
            self.range_m * 1.5,
            skip,
        );
        self.simulate_z(scene, &z, pos, heading, skip, rng)
    }

    /// As [`CameraRig::simulate`], with occlusion read from a fan cast around the car
    /// (the lidar's, before noise): one ray pass serves the lidar and the four cameras.
    pub fn simulate_z(
        &self,
        scene: &Scene,
        z: &ZBuffer,
        pos: Vec2,
        heading: f64,
        skip: Option<usize>,
        rng: &mut ChaCha8Rng,
    ) -> Vec<CameraDetection> {
        let mut out = Vec::new();
        for (ci, cam) in self.cameras.iter().enumerate() {
            let (cpos, axis) = self.pose(ci, pos, heading);
            let half = 0.5 * cam.hfov_deg.to_radians();
            for (bi, b) in scene.bodies.iter().enumerate() {
                let Some(class) = b.class else { continue };
                if Some(bi) == skip {
                    continue;
                }
                let rel = b.obb.center - cpos;
                let dist = rel.norm();
                if dist - b.radius() > self.range_m || dist < 1e-6 {
                    continue;
                }
                // Angular extent of the footprint around the bearing of its centre.
                let centre = wrap(rel.y.atan2(rel.x) - axis);
                if centre.abs() > half + std::f64::consts::FRAC_PI_4 {
                    continue;
                }
                // The same extent in camera-relative bearings.
                let Some((wlo, whi)) = angular_extent(cpos, b) else {
                    continue;
                };
                let shift = centre - rel.y.atan2(rel.x);
                let (lo, hi) = (wlo + shift, whi + shift);
                // Occlusion: the share of the fan's rays across the body that hit it first
                // (seen from the car's centre); the box spans the visible part only, as a
                // detector's would, mapped onto the extent seen from the camera.
                let Some((zlo, zhi)) = z.extent(b) else {
                    continue;
                };
                let (visible, nearest, vlo, vhi) = z.visible(bi, zlo, zhi);
                if visible < self.min_visible || rng.gen::<f64>() < self.miss_rate {
                    continue;
                }
                let span = (zhi - zlo).max(1e-9);
                let (f0, f1) = (
                    ((vlo - 0.5 * z.step - zlo) / span).clamp(0.0, 1.0),
                    ((vhi + 0.5 * z.step - zlo) / span).clamp(0.0, 1.0),
                );
                let (lo, hi) = (
                    (lo + (hi - lo) * f0).max(-half),
                    (lo + (hi - lo) * f1).min(half),
                );
                if lo >= hi {
                    continue;
                }
                // Pixels: clockwise angles through the camera's true line; rows from the
                // object's height over the mount height at the nearest distance.
                let (x0, x1) = (
                    cam.line.pixel(-hi.to_degrees()),
                    cam.line.pixel(-lo.to_degrees()),
                );
                let deg_per_row = cam.vfov_deg / cam.height as f64;
                let top = ((b.height - cam.height_m) / nearest).atan().to_degrees();
                let bottom = (-cam.height_m / nearest).atan().to_degrees();
                let mid = cam.height as f64 / 2.0;
                let (w, h) = (cam.width as f64, cam.height as f64);
                let n = |rng: &mut ChaCha8Rng| gaussian(rng) * self.pixel_noise;
                let bbox = [
                    (x0 + n(rng)).clamp(0.0, w),
                    (mid - top / deg_per_row).clamp(0.0, h),
                    (x1 + n(rng)).clamp(0.0, w),
                    (mid - bottom / deg_per_row).clamp(0.0, h),
                ];
                if bbox[2] <= bbox[0] {
                    continue;
                }
                out.push(CameraDetection {
                    camera: ci,
                    class,
                    score: 0.5 + 0.5 * visible,
                    bbox,
                    truth: Some(b.id.clone()),
                });
            }
            if rng.gen::<f64>() < self.false_positive_rate {
                let x: f64 = rng.gen_range(0.0..cam.width as f64 - 40.0);
                let wpx: f64 = rng.gen_range(10.0..40.0);
                let class = if rng.gen::<bool>() {
                    ObjectClass::Car
                } else {
                    ObjectClass::Person
                };
                out.push(CameraDetection {
                    camera: ci,
                    class,
                    score: rng.gen_range(0.3..0.5),
                    bbox: [x, 150.0, x + wpx, 260.0],
                    truth: None,
                });
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::SceneBody;
    use leaseway_core::OrientedBox;
    use rand::SeedableRng;

    fn person(id: &str, x: f64, y: f64) -> SceneBody {
        SceneBody {
            id: id.into(),
            class: Some(ObjectClass::Person),
            obb: OrientedBox {
                center: Vec2::new(x, y),
                axis: Vec2::new(1.0, 0.0),
                half_len: 0.03,
                half_width: 0.03,
            },
            height: 0.17,
        }
    }

    fn perfect() -> CameraRig {
        CameraRig {
            miss_rate: 0.0,
            false_positive_rate: 0.0,
            pixel_noise: 0.0,
            ..CameraRig::qcar(1.0)
        }
    }

    #[test]
    fn an_object_ahead_is_in_the_middle_of_the_front_frame_and_one_to_the_left_in_the_left_frame() {
        let rig = perfect();
        let scene = Scene {
            bodies: vec![person("ahead", 2.0, 0.0)],
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let d = rig.simulate(&scene, Vec2::default(), 0.0, None, &mut rng);
        let front: Vec<_> = d.iter().filter(|d| d.camera == 0).collect();
        assert_eq!(front.len(), 1, "{d:?}");
        let cx = 0.5 * (front[0].bbox[0] + front[0].bbox[2]);
        assert!((cx - 410.0).abs() < 1.0, "{cx}");
        // Straight ahead is 92 degrees off the side cameras' axes: outside their 160 degrees.
        assert_eq!(d.len(), 1, "{d:?}");
        // 45 degrees to the left of the car: in the front camera and, right of centre, in
        // the left camera (clockwise angle -45): the 160-degree cameras overlap.
        let scene = Scene {
            bodies: vec![person("p", 1.5, 1.5)],
        };
        let d = rig.simulate(&scene, Vec2::default(), 0.0, None, &mut rng);
        assert!(
            d.iter().any(|d| d.camera == 0) && d.iter().all(|d| d.camera < 2),
            "{d:?}"
        );
        let left = d.iter().find(|d| d.camera == 1).unwrap();
        let deg = rig.cameras[1]
            .line
            .angle(0.5 * (left.bbox[0] + left.bbox[2]));
        // Seen from the camera's mount, 9 cm left of the car's reference point.
        let want = 90.0 - (1.5_f64 - 0.09).atan2(1.5).to_degrees();
        assert!((deg - want).abs() < 0.5, "{deg} vs {want}");
    }

    #[test]
    fn a_hidden_object_is_not_detected_and_misses_happen_at_their_rate() {
        let rig = perfect();
        let wall = SceneBody::wall(
            "w".into(),
            &leaseway_core::Rect::from_corners(Vec2::new(0.8, -0.5), Vec2::new(1.0, 0.5)),
            1.0,
        );
        let scene = Scene {
            bodies: vec![wall, person("behind", 2.0, 0.0)],
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        assert!(rig
            .simulate(&scene, Vec2::default(), 0.0, None, &mut rng)
            .is_empty());
        let rig = CameraRig {
            miss_rate: 0.3,
            cameras: vec![perfect().cameras[0].clone()],
            ..perfect()
        };
        let scene = Scene {
            bodies: vec![person("p", 2.0, 0.0)],
        };
        let seen = (0..2000)
            .filter(|_| {
                !rig.simulate(&scene, Vec2::default(), 0.0, None, &mut rng)
                    .is_empty()
            })
            .count();
        assert!((1300..1500).contains(&seen), "{seen}");
    }

    #[test]
    fn calibration_recovers_a_camera_line_from_known_targets() {
        let mut rig = perfect();
        rig.cameras[0].line = PixelLine {
            slope: 0.181,
            bias: -72.0,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut samples = Vec::new();
        for k in -6..=6 {
            let a = (k as f64 * 10.0).to_radians();
            let scene = Scene {
                bodies: vec![person("t", 2.0 * a.cos() + 0.2, 2.0 * a.sin())],
            };
            let d = rig.simulate(&scene, Vec2::default(), 0.0, None, &mut rng);
            let f = d.iter().find(|d| d.camera == 0).unwrap();
            samples.push((0.5 * (f.bbox[0] + f.bbox[2]), -(k as f64 * 10.0)));
        }
        let fit = calibrate(&samples).unwrap();
        assert!(
            (fit.slope - 0.181).abs() < 0.001 && (fit.bias + 72.0).abs() < 0.3,
            "{fit:?}"
        );
        assert!(calibrate(&[(1.0, 2.0)]).is_none());
    }
}
