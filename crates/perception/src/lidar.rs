//! The RPLIDAR A2M8 on the QCar's roof: 360 degrees, 10 Hz, 800 points per scan
//! (0.45 degrees), 12 m range, range noise and dropouts. A scan marks an invalid point
//! with range 0, as Quanser's `QCarLidar` does; NaN and negative ranges from a real
//! device are made invalid and counted, never used.

use crate::scene::Scene;
use leaseway_core::Vec2;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Sensor parameters (lab scale; a city-scale scenario scales the lengths by 10).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarSpec {
    /// Points per revolution.
    pub points: usize,
    /// Revolutions per second.
    pub rate_hz: f64,
    /// Maximum range, metres.
    pub range_m: f64,
    /// Minimum range, metres (closer returns are invalid).
    pub min_range_m: f64,
    /// Range noise standard deviation, metres.
    pub noise_m: f64,
    /// Share of points lost (no return).
    pub dropout: f64,
}

impl Default for LidarSpec {
    fn default() -> Self {
        LidarSpec {
            points: 800,
            rate_hz: 10.0,
            range_m: 12.0,
            min_range_m: 0.15,
            noise_m: 0.005,
            dropout: 0.02,
        }
    }
}

impl LidarSpec {
    /// Lengths multiplied by `k` (10 for city scale, as Quanser's virtual QCar).
    pub fn scaled(&self, k: f64) -> LidarSpec {
        LidarSpec {
            range_m: self.range_m * k,
            min_range_m: self.min_range_m * k,
            noise_m: self.noise_m * k,
            ..self.clone()
        }
    }

    /// Angle between points, radians.
    pub fn step(&self) -> f64 {
        std::f64::consts::TAU / self.points as f64
    }
}

/// One revolution, in the world frame: point `k` is at bearing `start + k * step`.
#[derive(Clone, Debug, PartialEq)]
pub struct Scan {
    /// Sensor position.
    pub origin: Vec2,
    /// Bearing of point 0, radians (world frame).
    pub start: f64,
    /// Angle between points, radians.
    pub step: f64,
    /// Ranges, metres; 0 = no valid return.
    pub ranges: Vec<f64>,
    /// Points made invalid by [`Scan::sanitize`] (NaN, infinite, negative).
    pub rejected: usize,
}

/// A scan that cannot be used at all.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ScanError {
    /// No points.
    #[error("empty lidar scan")]
    Empty,
    /// The angle step is not positive and finite.
    #[error("lidar scan with angle step {0}")]
    BadStep(f64),
    /// Sensor position not finite.
    #[error("lidar scan from a non-finite position")]
    BadOrigin,
}

impl Scan {
    /// Simulates one revolution from `origin` (sensor heading `heading`), skipping the
    /// observer's own body.
    pub fn simulate(
        spec: &LidarSpec,
        scene: &Scene,
        origin: Vec2,
        heading: f64,
        skip: Option<usize>,
        rng: &mut ChaCha8Rng,
    ) -> Scan {
        let step = spec.step();
        let z = crate::scene::ZBuffer::cast(
            scene,
            origin,
            heading - std::f64::consts::PI,
            step,
            spec.points,
            spec.range_m,
            skip,
        );
        Scan::from_zbuffer(spec, &z, rng)
    }

    /// The scan a lidar at the fan's origin returns: its hits with noise and dropouts.
    pub fn from_zbuffer(spec: &LidarSpec, z: &crate::scene::ZBuffer, rng: &mut ChaCha8Rng) -> Scan {
        let (origin, start, step) = (z.origin, z.start, z.step);
        let ranges = z
            .hits
            .iter()
            .copied()
            .map(|hit| {
                let lost = rng.gen::<f64>() < spec.dropout;
                let noise = gaussian(rng) * spec.noise_m;
                match hit {
                    Some((t, _)) if !lost => {
                        let r = t + noise;
                        if r >= spec.min_range_m && r <= spec.range_m {
                            r
                        } else {
                            0.0
                        }
                    }
                    _ => 0.0,
                }
            })
            .collect();
        Scan {
            origin,
            start,
            step,
            ranges,
            rejected: 0,
        }
    }

    /// Makes NaN, infinite and negative ranges invalid (0) and counts them; refuses a
    /// scan whose geometry is unusable.
    pub fn sanitize(&mut self) -> Result<(), ScanError> {
        if self.ranges.is_empty() {
            return Err(ScanError::Empty);
        }
        if !(self.step.is_finite() && self.step > 0.0) {
            return Err(ScanError::BadStep(self.step));
        }
        if !(self.origin.x.is_finite() && self.origin.y.is_finite() && self.start.is_finite()) {
            return Err(ScanError::BadOrigin);
        }
        for r in &mut self.ranges {
            if !r.is_finite() || *r < 0.0 {
                *r = 0.0;
                self.rejected += 1;
            }
        }
        Ok(())
    }

    /// Index of the point nearest bearing `a`.
    pub fn index(&self, a: f64) -> usize {
        let n = self.ranges.len() as i64;
        (((a - self.start) / self.step).round() as i64).rem_euclid(n) as usize
    }

    /// Valid ranges with bearings in `[a0, a1]` (radians, a0 <= a1, may wrap).
    pub fn ranges_between(&self, a0: f64, a1: f64) -> Vec<f64> {
        let k0 = ((a0 - self.start) / self.step).ceil() as i64;
        let k1 = ((a1 - self.start) / self.step).floor() as i64;
        let n = self.ranges.len() as i64;
        (k0..=k1.min(k0 + n - 1))
            .map(|k| self.ranges[k.rem_euclid(n) as usize])
            .filter(|&r| r > 0.0)
            .collect()
    }
}

/// A standard normal sample (Box-Muller), from the seeded generator.
pub fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.gen::<f64>().max(1e-12);
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{ObjectClass, SceneBody};
    use leaseway_core::OrientedBox;
    use rand::SeedableRng;

    #[test]
    fn a_scan_sees_a_box_at_its_range_and_nans_are_rejected_not_used() {
        let scene = Scene {
            bodies: vec![SceneBody {
                id: "c".into(),
                class: Some(ObjectClass::Car),
                obb: OrientedBox {
                    center: Vec2::new(2.0, 0.0),
                    axis: Vec2::new(1.0, 0.0),
                    half_len: 0.2,
                    half_width: 0.1,
                },
                height: 0.2,
            }],
        };
        let spec = LidarSpec {
            dropout: 0.0,
            ..LidarSpec::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut s = Scan::simulate(&spec, &scene, Vec2::default(), 0.0, None, &mut rng);
        assert_eq!(s.ranges.len(), 800);
        let ahead = s.ranges[s.index(0.0)];
        assert!((ahead - 1.8).abs() < 0.03, "{ahead}");
        assert_eq!(
            s.ranges[s.index(std::f64::consts::FRAC_PI_2)],
            0.0,
            "nothing to the left"
        );
        let hits = s.ranges_between(-0.1, 0.1);
        assert!(
            hits.len() >= 12 && hits.iter().all(|r| (r - 1.8).abs() < 0.05),
            "{hits:?}"
        );
        s.ranges[3] = f64::NAN;
        s.ranges[4] = -1.0;
        s.sanitize().unwrap();
        assert_eq!((s.rejected, s.ranges[3], s.ranges[4]), (2, 0.0, 0.0));
        s.step = f64::NAN;
        assert!(matches!(s.sanitize(), Err(ScanError::BadStep(_))));
    }
}
