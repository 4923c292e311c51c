//! Movements through the crossroads as polylines parameterised by arc length.

use crate::geometry::{OrientedBox, Vec2};
use serde::{Deserialize, Serialize};

/// A polyline with cumulative arc length, so a pose can be read at any distance `s`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "PolylineDoc", into = "PolylineDoc")]
pub struct Polyline {
    points: Vec<Vec2>,
    cumulative: Vec<f64>,
    /// Corners of the bounding box (derived, not serialized).
    lo: Vec2,
    hi: Vec2,
}

/// A polyline as serialized.
#[derive(Clone, Serialize, Deserialize)]
struct PolylineDoc {
    points: Vec<Vec2>,
    cumulative: Vec<f64>,
}

impl From<PolylineDoc> for Polyline {
    fn from(d: PolylineDoc) -> Polyline {
        let (lo, hi) = bounds(&d.points);
        Polyline {
            points: d.points,
            cumulative: d.cumulative,
            lo,
            hi,
        }
    }
}

impl From<Polyline> for PolylineDoc {
    fn from(p: Polyline) -> PolylineDoc {
        PolylineDoc {
            points: p.points,
            cumulative: p.cumulative,
        }
    }
}

fn bounds(points: &[Vec2]) -> (Vec2, Vec2) {
    points.iter().fold(
        (
            Vec2::new(f64::INFINITY, f64::INFINITY),
            Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
        ),
        |(lo, hi), p| {
            (
                Vec2::new(lo.x.min(p.x), lo.y.min(p.y)),
                Vec2::new(hi.x.max(p.x), hi.y.max(p.y)),
            )
        },
    )
}

impl Polyline {
    /// A polyline through `points` (at least two, consecutive points distinct).
    pub fn new(points: Vec<Vec2>) -> Polyline {
        let mut cumulative = Vec::with_capacity(points.len());
        let mut acc = 0.0;
        for (i, p) in points.iter().enumerate() {
            if i > 0 {
                acc += (*p - points[i - 1]).norm();
            }
            cumulative.push(acc);
        }
        let (lo, hi) = bounds(&points);
        Polyline {
            points,
            cumulative,
            lo,
            hi,
        }
    }

    /// As [`Polyline::project`] where the polyline passes within `max_d` of `p`; `None`
    /// where it does not (told by its bounding box before any segment where it can be).
    pub fn project_within(&self, p: Vec2, max_d: f64) -> Option<(f64, f64)> {
        let dx = (self.lo.x - p.x).max(p.x - self.hi.x).max(0.0);
        let dy = (self.lo.y - p.y).max(p.y - self.hi.y).max(0.0);
        if dx * dx + dy * dy > max_d * max_d {
            return None;
        }
        Some(self.project(p)).filter(|&(_, d)| d <= max_d)
    }

    /// Total length.
    pub fn length(&self) -> f64 {
        *self.cumulative.last().unwrap_or(&0.0)
    }

    /// The points it passes through.
    pub fn points(&self) -> &[Vec2] {
        &self.points
    }

    /// Position and unit tangent at arc length `s`; beyond either end the first or
    /// last segment is extended, so a participant that has just left the path still
    /// has a pose.
    pub fn pose_at(&self, s: f64) -> (Vec2, Vec2) {
        let n = self.points.len();
        let seg = match self.cumulative.binary_search_by(|c| c.total_cmp(&s)) {
            Ok(i) => i.min(n - 2),
            Err(i) => i.clamp(1, n - 1) - 1,
        };
        let (a, b) = (self.points[seg], self.points[seg + 1]);
        let len = self.cumulative[seg + 1] - self.cumulative[seg];
        let dir = (b - a) * (1.0 / len);
        (a + dir * (s - self.cumulative[seg]), dir)
    }

    /// The arc length of the point on the polyline nearest to `p`, and its distance.
    pub fn project(&self, p: Vec2) -> (f64, f64) {
        let mut best = (0.0, f64::INFINITY);
        for i in 0..self.points.len() - 1 {
            let (a, b) = (self.points[i], self.points[i + 1]);
            let ab = b - a;
            let len2 = ab.dot(ab);
            let t = ((p - a).dot(ab) / len2).clamp(0.0, 1.0);
            let q = a + ab * t;
            let d = (p - q).norm();
            if d < best.1 {
                best = (self.cumulative[i] + t * len2.sqrt(), d);
            }
        }
        best
    }
}

/// A participant's footprint relative to its reference point, which is what `s`
/// measures along the path: `head` ahead of it, `tail` behind, `width` across.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Footprint {
    /// Length ahead of the reference point (QCar: 0.23 m).
    pub head: f64,
    /// Length behind the reference point (QCar: 0.19 m).
    pub tail: f64,
    /// Full width.
    pub width: f64,
}

impl Footprint {
    /// The QCar, reference point as in the paper's code (head 0.23 m, tail 0.19 m).
    pub const QCAR: Footprint = Footprint {
        head: 0.23,
        tail: 0.19,
        width: 0.192,
    };
    /// A full-size passenger car with SUMO's reference point, the front bumper.
    pub const CITY_CAR: Footprint = Footprint {
        head: 0.0,
        tail: 5.0,
        width: 1.8,
    };
    /// A pedestrian, seen as a square of 0.5 m centred on its position.
    pub const PEDESTRIAN: Footprint = Footprint {
        head: 0.25,
        tail: 0.25,
        width: 0.5,
    };

    /// The footprint at a pose, grown by `clearance` on every side.
    pub fn at(&self, pos: Vec2, dir: Vec2, clearance: f64) -> OrientedBox {
        let half_len = 0.5 * (self.head + self.tail) + clearance;
        OrientedBox {
            center: pos + dir * (0.5 * (self.head - self.tail)),
            axis: dir,
            half_len,
            half_width: 0.5 * self.width + clearance,
        }
    }
}
