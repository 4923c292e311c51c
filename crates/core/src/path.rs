//! Movements through the crossroads as polylines parameterised by arc length.

use crate::geometry::{OrientedBox, Vec2};
use serde::{Deserialize, Serialize};

/// A polyline with cumulative arc length, so a pose can be read at any distance `s`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Polyline {
    points: Vec<Vec2>,
    cumulative: Vec<f64>,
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
        Polyline { points, cumulative }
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
