//! What the sensors see: footprints of bodies (cars, persons) and static obstacles
//! (buildings), with exact ray casts. Rays are cast object by object over the rays each
//! footprint covers (a z-buffer over bearing), so a scan costs the sum of the rays the
//! objects span rather than rays x objects; the result is the same as casting each ray
//! against every body (`cast` does that, and a test checks the two agree).

use leaseway_core::{OrientedBox, Rect, Vec2};

/// What a detector reports an object as.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum ObjectClass {
    /// A car (any vehicle).
    Car,
    /// A pedestrian.
    Person,
}

/// A body in the scene.
#[derive(Clone, Debug)]
pub struct SceneBody {
    /// Its id (SUMO id).
    pub id: String,
    /// Car or person; None: a static obstacle that is not an object (a building).
    pub class: Option<ObjectClass>,
    /// Footprint.
    pub obb: OrientedBox,
    /// Height, metres (for the cameras' vertical extent).
    pub height: f64,
}

impl SceneBody {
    /// A static box (building).
    pub fn wall(id: String, r: &Rect, height: f64) -> SceneBody {
        let c = r.center();
        SceneBody {
            id,
            class: None,
            obb: OrientedBox {
                center: c,
                axis: Vec2::new(1.0, 0.0),
                half_len: 0.5 * (r.max.x - r.min.x),
                half_width: 0.5 * (r.max.y - r.min.y),
            },
            height,
        }
    }

    /// Bounding radius around the centre.
    pub fn radius(&self) -> f64 {
        self.obb.half_len.hypot(self.obb.half_width)
    }

    /// Distance along the unit ray from `o` in direction `d` to this footprint, if hit
    /// (from inside: 0).
    pub fn ray(&self, o: Vec2, d: Vec2) -> Option<f64> {
        // In the box frame the footprint is axis-aligned: slab test.
        let ax = self.obb.axis;
        let ay = ax.perp();
        let rel = o - self.obb.center;
        let (px, py) = (rel.dot(ax), rel.dot(ay));
        let (dx, dy) = (d.dot(ax), d.dot(ay));
        let (mut t0, mut t1) = (0.0_f64, f64::INFINITY);
        for (p, dd, h) in [(px, dx, self.obb.half_len), (py, dy, self.obb.half_width)] {
            if dd.abs() < 1e-12 {
                if p.abs() > h {
                    return None;
                }
                continue;
            }
            let (mut a, mut b) = ((-h - p) / dd, (h - p) / dd);
            if a > b {
                std::mem::swap(&mut a, &mut b);
            }
            t0 = t0.max(a);
            t1 = t1.min(b);
            if t0 > t1 {
                return None;
            }
        }
        Some(t0)
    }
}

/// The bearings (low, high) under which a body's footprint is seen from `origin`, around
/// the bearing of its centre (so high - low < pi, no wrap in between); None if `origin`
/// is at its centre.
pub fn angular_extent(origin: Vec2, b: &SceneBody) -> Option<(f64, f64)> {
    let rel = b.obb.center - origin;
    if rel.norm() <= b.radius() * 1e-3 {
        return None;
    }
    let centre = rel.y.atan2(rel.x);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for c in b.obb.corners() {
        let r = c - origin;
        let a = centre + crate::wrap(r.y.atan2(r.x) - centre);
        lo = lo.min(a);
        hi = hi.max(a);
    }
    Some((lo, hi))
}

/// The nearest hit of each ray of a fan around one point: the lidar's scan before noise,
/// and what the cameras' occlusion test and the truth for the metrics read.
#[derive(Clone, Debug)]
pub struct ZBuffer {
    /// Where the rays start.
    pub origin: Vec2,
    /// Bearing of ray 0.
    pub start: f64,
    /// Angle between rays.
    pub step: f64,
    /// Nearest hit per ray: distance and body index.
    pub hits: Vec<Option<(f64, usize)>>,
}

impl ZBuffer {
    /// Casts the fan.
    pub fn cast(
        scene: &Scene,
        origin: Vec2,
        start: f64,
        step: f64,
        n: usize,
        max: f64,
        skip: Option<usize>,
    ) -> ZBuffer {
        ZBuffer {
            origin,
            start,
            step,
            hits: scene.zbuffer(origin, start, step, n, max, skip),
        }
    }

    /// The angular extent of a body's footprint from the origin ([`angular_extent`]).
    pub fn extent(&self, b: &SceneBody) -> Option<(f64, f64)> {
        angular_extent(self.origin, b)
    }

    /// Of the rays between bearings `lo` and `hi` (at least the nearest one), the share
    /// whose first hit is body `i`, the nearest such hit, and the bearings of the first
    /// and last such ray.
    pub fn visible(&self, i: usize, lo: f64, hi: f64) -> (f64, f64, f64, f64) {
        let n = self.hits.len() as i64;
        let mut k0 = ((lo - self.start) / self.step).ceil() as i64;
        let mut k1 = ((hi - self.start) / self.step).floor() as i64;
        if k1 < k0 {
            k0 = (((lo + hi) / 2.0 - self.start) / self.step).round() as i64;
            k1 = k0;
        }
        let (mut seen, mut total, mut nearest) = (0, 0, f64::INFINITY);
        let (mut a0, mut a1) = (f64::INFINITY, f64::NEG_INFINITY);
        for k in k0..=k1.min(k0 + n - 1) {
            total += 1;
            if let Some((t, b)) = self.hits[k.rem_euclid(n) as usize] {
                if b == i {
                    seen += 1;
                    nearest = nearest.min(t);
                    let a = self.start + k as f64 * self.step;
                    a0 = a0.min(a);
                    a1 = a1.max(a);
                }
            }
        }
        (seen as f64 / total.max(1) as f64, nearest, a0, a1)
    }
}

/// Bodies and walls, with the observer's own body excluded by index.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// Everything a ray can hit.
    pub bodies: Vec<SceneBody>,
}

impl Scene {
    /// The nearest hit along one ray within `max` metres: (distance, body index).
    /// Brute force over every body: the reference the z-buffer scan is checked against.
    pub fn cast(&self, o: Vec2, d: Vec2, max: f64, skip: Option<usize>) -> Option<(f64, usize)> {
        let mut best: Option<(f64, usize)> = None;
        for (i, b) in self.bodies.iter().enumerate() {
            if Some(i) == skip {
                continue;
            }
            if let Some(t) = b.ray(o, d) {
                if t <= max && best.is_none_or(|(bt, _)| t < bt) {
                    best = Some((t, i));
                }
            }
        }
        best
    }

    /// Nearest hit for each of `n` rays at bearings `start + k * step` from `o`: the
    /// distance and the body index (None: nothing within `max`). Object-ordered: each
    /// body within range only tests the rays its angular extent covers.
    pub fn zbuffer(
        &self,
        o: Vec2,
        start: f64,
        step: f64,
        n: usize,
        max: f64,
        skip: Option<usize>,
    ) -> Vec<Option<(f64, usize)>> {
        let mut out: Vec<Option<(f64, usize)>> = vec![None; n];
        let dirs: Vec<Vec2> = (0..n)
            .map(|k| Vec2::from_heading(start + k as f64 * step))
            .collect();
        for (i, b) in self.bodies.iter().enumerate() {
            if Some(i) == skip {
                continue;
            }
            let rel = b.obb.center - o;
            let dist = rel.norm();
            let r = b.radius();
            if dist - r > max {
                continue;
            }
            let ks: Box<dyn Iterator<Item = usize>> = if dist <= r * 1.000001 {
                Box::new(0..n) // the observer is inside its bounding circle: every ray may hit
            } else {
                let centre = rel.y.atan2(rel.x);
                let half = (r / dist).asin();
                let k0 = ((centre - half - start) / step).floor() as i64;
                let k1 = ((centre + half - start) / step).ceil() as i64;
                let n = n as i64;
                Box::new((k0..=k1).map(move |k| k.rem_euclid(n) as usize))
            };
            for k in ks {
                if let Some(t) = b.ray(o, dirs[k]) {
                    if t <= max && out[k].is_none_or(|(bt, bi)| t < bt || (t == bt && i < bi)) {
                        out[k] = Some((t, i));
                    }
                }
            }
        }
        out
    }

    /// Whether the point `p` of body `target` is the first thing hit from `o`.
    pub fn sees(&self, o: Vec2, p: Vec2, target: usize, max: f64, skip: Option<usize>) -> bool {
        let d = p - o;
        let n = d.norm();
        if n < 1e-9 {
            return true;
        }
        self.cast(o, d * (1.0 / n), max, skip)
            .is_some_and(|(_, i)| i == target)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car(id: &str, x: f64, y: f64, heading: f64) -> SceneBody {
        SceneBody {
            id: id.into(),
            class: Some(ObjectClass::Car),
            obb: OrientedBox {
                center: Vec2::new(x, y),
                axis: Vec2::from_heading(heading),
                half_len: 2.2,
                half_width: 0.9,
            },
            height: 1.5,
        }
    }

    #[test]
    fn the_zbuffer_scan_equals_casting_every_ray_against_every_body() {
        let mut s = Scene::default();
        for (i, (x, y, h)) in [
            (10.0, 0.0, 0.3),
            (20.0, 1.0, 1.0),
            (-5.0, -8.0, 2.0),
            (0.5, 30.0, 0.0),
            (3.0, 3.0, 0.7),
            (0.0, 0.0, 0.0),
        ]
        .iter()
        .enumerate()
        {
            s.bodies.push(car(&format!("c{i}"), *x, *y, *h));
        }
        s.bodies.push(SceneBody::wall(
            "b".into(),
            &Rect::from_corners(Vec2::new(-20.0, 5.0), Vec2::new(-8.0, 15.0)),
            10.0,
        ));
        let o = Vec2::new(0.0, 0.0);
        let step = std::f64::consts::TAU / 800.0;
        let z = s.zbuffer(o, -std::f64::consts::PI, step, 800, 25.0, Some(5));
        let mut hits = 0;
        for (k, zk) in z.iter().enumerate() {
            let d = Vec2::from_heading(-std::f64::consts::PI + k as f64 * step);
            let c = s.cast(o, d, 25.0, Some(5));
            assert_eq!(zk.map(|x| x.1), c.map(|x| x.1), "ray {k}");
            if let (Some(a), Some(b)) = (zk, c) {
                assert!((a.0 - b.0).abs() < 1e-9);
                hits += 1;
            }
        }
        assert!(hits > 100, "{hits}");
    }

    #[test]
    fn a_car_behind_another_is_hidden() {
        let s = Scene {
            bodies: vec![car("near", 10.0, 0.0, 0.0), car("far", 20.0, 0.0, 0.0)],
        };
        assert!(s.sees(Vec2::default(), Vec2::new(10.0, 0.0), 0, 50.0, None));
        assert!(!s.sees(Vec2::default(), Vec2::new(20.0, 0.0), 1, 50.0, None));
        // From the side, both are visible.
        assert!(s.sees(Vec2::new(20.0, 10.0), Vec2::new(20.0, 0.0), 1, 50.0, None));
        assert_eq!(
            s.bodies[0].ray(Vec2::default(), Vec2::new(1.0, 0.0)),
            Some(7.8)
        );
    }
}
