//! Plane geometry in the intersection frame: origin at the centre of the crossroads,
//! x east, y north, metres.

use serde::{Deserialize, Serialize};
use std::ops::{Add, Mul, Sub};

/// A point or vector in the plane.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vec2 {
    /// East.
    pub x: f64,
    /// North.
    pub y: f64,
}

impl Vec2 {
    /// A vector.
    pub const fn new(x: f64, y: f64) -> Vec2 {
        Vec2 { x, y }
    }
    /// Unit vector at `heading` radians counter-clockwise from east.
    pub fn from_heading(heading: f64) -> Vec2 {
        Vec2::new(heading.cos(), heading.sin())
    }
    /// Dot product.
    pub fn dot(self, o: Vec2) -> f64 {
        self.x * o.x + self.y * o.y
    }
    /// Euclidean length.
    pub fn norm(self) -> f64 {
        self.dot(self).sqrt()
    }
    /// Rotated counter-clockwise by `a` radians.
    pub fn rotated(self, a: f64) -> Vec2 {
        let (s, c) = a.sin_cos();
        Vec2::new(c * self.x - s * self.y, s * self.x + c * self.y)
    }
    /// Perpendicular (rotated +90 degrees).
    pub fn perp(self) -> Vec2 {
        Vec2::new(-self.y, self.x)
    }
}

impl Add for Vec2 {
    type Output = Vec2;
    fn add(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x + o.x, self.y + o.y)
    }
}
impl Sub for Vec2 {
    type Output = Vec2;
    fn sub(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x - o.x, self.y - o.y)
    }
}
impl Mul<f64> for Vec2 {
    type Output = Vec2;
    fn mul(self, k: f64) -> Vec2 {
        Vec2::new(self.x * k, self.y * k)
    }
}

/// An axis-aligned rectangle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rect {
    /// Lower-left corner.
    pub min: Vec2,
    /// Upper-right corner.
    pub max: Vec2,
}

impl Rect {
    /// The rectangle spanned by two corners in any order.
    pub fn from_corners(a: Vec2, b: Vec2) -> Rect {
        Rect {
            min: Vec2::new(a.x.min(b.x), a.y.min(b.y)),
            max: Vec2::new(a.x.max(b.x), a.y.max(b.y)),
        }
    }
    /// Centre point.
    pub fn center(&self) -> Vec2 {
        (self.min + self.max) * 0.5
    }
    /// True when `p` lies inside or on the border.
    pub fn contains(&self, p: Vec2) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }
    /// True when the two overlap or touch.
    pub fn touches(&self, o: &Rect) -> bool {
        self.min.x <= o.max.x
            && o.min.x <= self.max.x
            && self.min.y <= o.max.y
            && o.min.y <= self.max.y
    }
    /// The smallest rectangle holding both.
    pub fn union(&self, o: &Rect) -> Rect {
        Rect {
            min: Vec2::new(self.min.x.min(o.min.x), self.min.y.min(o.min.y)),
            max: Vec2::new(self.max.x.max(o.max.x), self.max.y.max(o.max.y)),
        }
    }
    fn corners(&self) -> [Vec2; 4] {
        [
            self.min,
            Vec2::new(self.max.x, self.min.y),
            self.max,
            Vec2::new(self.min.x, self.max.y),
        ]
    }
}

/// An oriented box prepared for [`OrientedBox::overlaps_rect`] against many rectangles.
#[derive(Clone, Copy, Debug)]
pub struct RectTest {
    bounds: Rect,
    axes: [Vec2; 2],
    /// Its corners projected on its own axes.
    own: [(f64, f64); 2],
}

impl RectTest {
    /// Whether the box overlaps `r` (touching counts).
    pub fn overlaps(&self, r: &Rect) -> bool {
        // The x and y axes of the separating-axis test are the bounding-box test, done
        // first on the corners' own coordinates (the same numbers a projection onto x or
        // y gives): most block checks end here, without projecting the rectangle.
        if !self.bounds.touches(r) {
            return false;
        }
        let theirs = r.corners();
        self.axes.iter().zip(&self.own).all(|(ax, &(a0, a1))| {
            let (b0, b1) = project(&theirs, *ax);
            a0 <= b1 && b0 <= a1
        })
    }
}

/// An oriented rectangle: a participant's footprint at one pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrientedBox {
    /// Centre.
    pub center: Vec2,
    /// Unit vector along the length.
    pub axis: Vec2,
    /// Half of the length.
    pub half_len: f64,
    /// Half of the width.
    pub half_width: f64,
}

impl OrientedBox {
    /// Its four corners.
    pub fn corners(&self) -> [Vec2; 4] {
        let a = self.axis * self.half_len;
        let b = self.axis.perp() * self.half_width;
        [
            self.center + a + b,
            self.center + a - b,
            self.center - a - b,
            self.center - a + b,
        ]
    }

    /// Separating-axis test against an axis-aligned rectangle. Touching counts as
    /// overlap, so that the test errs on the safe side.
    pub fn overlaps_rect(&self, r: &Rect) -> bool {
        self.against_rects().overlaps(r)
    }

    /// The box ready to be tested against many rectangles (`overlaps_rect`'s answers,
    /// with its own corners and projections worked out once).
    pub fn against_rects(&self) -> RectTest {
        let corners = self.corners();
        let axes = [self.axis, self.axis.perp()];
        RectTest {
            bounds: bounds(&corners),
            axes,
            own: axes.map(|ax| project(&corners, ax)),
        }
    }

    /// The axis-aligned rectangle around it (from its corners, as the overlap tests).
    pub fn bounds(&self) -> Rect {
        bounds(&self.corners())
    }

    /// Distance from `p` to the box (0 inside it).
    pub fn distance_to(&self, p: Vec2) -> f64 {
        let r = p - self.center;
        let along = (r.dot(self.axis).abs() - self.half_len).max(0.0);
        let across = (r.dot(self.axis.perp()).abs() - self.half_width).max(0.0);
        (along * along + across * across).sqrt()
    }

    /// Separating-axis test between two oriented boxes (footprint collision check).
    pub fn overlaps(&self, o: &OrientedBox) -> bool {
        let mine = self.corners();
        let theirs = o.corners();
        let axes = [self.axis, self.axis.perp(), o.axis, o.axis.perp()];
        axes.iter().all(|ax| {
            let (a0, a1) = project(&mine, *ax);
            let (b0, b1) = project(&theirs, *ax);
            a0 < b1 && b0 < a1
        })
    }
}

/// The axis-aligned bounds of four points.
fn bounds(pts: &[Vec2; 4]) -> Rect {
    let mut min = pts[0];
    let mut max = pts[0];
    for p in &pts[1..] {
        min = Vec2::new(min.x.min(p.x), min.y.min(p.y));
        max = Vec2::new(max.x.max(p.x), max.y.max(p.y));
    }
    Rect { min, max }
}

fn project(pts: &[Vec2; 4], ax: Vec2) -> (f64, f64) {
    pts.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            let d = p.dot(ax);
            (lo.min(d), hi.max(d))
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_to_a_box_is_zero_inside_and_to_the_nearest_edge_or_corner_outside() {
        let b = OrientedBox {
            center: Vec2::new(1.0, 1.0),
            axis: Vec2::new(0.0, 1.0),
            half_len: 2.0,
            half_width: 1.0,
        };
        assert_eq!(b.distance_to(Vec2::new(1.5, 2.5)), 0.0);
        // Beyond the front (along +y): 1 m past the end.
        assert!((b.distance_to(Vec2::new(1.0, 4.0)) - 1.0).abs() < 1e-12);
        // Beside it (x): 0.5 m past the side.
        assert!((b.distance_to(Vec2::new(2.5, 1.0)) - 0.5).abs() < 1e-12);
        // Off a corner (2, 3): a 3-4-5 triangle.
        assert!((b.distance_to(Vec2::new(5.0, 7.0)) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn rotated_box_corner_touches_rect() {
        let r = Rect::from_corners(Vec2::new(0.0, 0.0), Vec2::new(1.0, 1.0));
        let b = OrientedBox {
            center: Vec2::new(1.6, 0.5),
            axis: Vec2::from_heading(std::f64::consts::FRAC_PI_4),
            half_len: 0.5,
            half_width: 0.5,
        };
        // Diagonal half-extent is 0.707: reaches x = 0.893 < 1, so it overlaps.
        assert!(b.overlaps_rect(&r));
        let far = OrientedBox {
            center: Vec2::new(1.8, 0.5),
            ..b
        };
        assert!(!far.overlaps_rect(&r));
    }

    #[test]
    fn rect_test_with_the_bounds_first_agrees_with_the_full_separating_axis_test() {
        // The four-axis test as it was, before the bounding box was checked first.
        let full = |b: &OrientedBox, r: &Rect| {
            let (mine, theirs) = (b.corners(), r.corners());
            [
                Vec2::new(1.0, 0.0),
                Vec2::new(0.0, 1.0),
                b.axis,
                b.axis.perp(),
            ]
            .iter()
            .all(|ax| {
                let (a0, a1) = project(&mine, *ax);
                let (b0, b1) = project(&theirs, *ax);
                a0 <= b1 && b0 <= a1
            })
        };
        let r = Rect::from_corners(Vec2::new(-1.0, -0.5), Vec2::new(1.0, 0.5));
        let mut seen = [0; 2];
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..20_000 {
            let b = OrientedBox {
                center: Vec2::new(6.0 * next() - 3.0, 4.0 * next() - 2.0),
                axis: Vec2::from_heading(std::f64::consts::TAU * next()),
                half_len: 1.5 * next(),
                half_width: 0.8 * next(),
            };
            let got = b.overlaps_rect(&r);
            assert_eq!(got, full(&b, &r), "{b:?}");
            seen[got as usize] += 1;
            // Whatever touches the rectangle touches any rectangle around it.
            if got {
                assert!(b.bounds().touches(&r.union(&Rect::from_corners(
                    Vec2::new(2.0, 2.0),
                    Vec2::new(3.0, 3.0)
                ))));
            }
        }
        assert!(
            seen[0] > 1000 && seen[1] > 1000,
            "both outcomes drawn: {seen:?}"
        );
    }

    #[test]
    fn boxes_side_by_side_do_not_overlap() {
        let a = OrientedBox {
            center: Vec2::new(0.0, 0.0),
            axis: Vec2::new(1.0, 0.0),
            half_len: 1.0,
            half_width: 0.5,
        };
        let b = OrientedBox {
            center: Vec2::new(0.0, 1.01),
            ..a
        };
        assert!(!a.overlaps(&b));
        let c = OrientedBox {
            center: Vec2::new(0.0, 0.9),
            ..a
        };
        assert!(a.overlaps(&c));
    }
}
