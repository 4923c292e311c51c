//! What a connected car's perception hands its agent in the co-simulation: non-V2V cars,
//! pedestrians and obstacles within range, as priority participants on every path they
//! may take. Ground truth from SUMO here; the sensor models replace it in `perception`.
//! A perceived car's intent is unknown, so it gets a lease on every path that fits its
//! position and heading (each turn from its lane until it commits to one); a pedestrian
//! at a corner gets the crosswalks it may step onto.

use leaseway_core::{Intersection, Rect, Vec2};

/// Buildings on the four corners of the crossroads, `gap` metres back from the road
/// (the paper's third experiment: the cars cannot see each other round the corner).
pub fn corner_buildings(ix: &Intersection, gap: f64) -> Vec<Rect> {
    let a = ix.spec.half() + gap;
    let b = ix.spec.half() + ix.spec.arm_length;
    [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
        .iter()
        .map(|&(sx, sy)| Rect::from_corners(Vec2::new(sx * a, sy * a), Vec2::new(sx * b, sy * b)))
        .collect()
}

/// Whether the segment `p`-`q` passes through `r` (Liang-Barsky clipping).
pub fn segment_hits(p: Vec2, q: Vec2, r: &Rect) -> bool {
    let d = q - p;
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (dp, lo, hi, x) in [(d.x, r.min.x, r.max.x, p.x), (d.y, r.min.y, r.max.y, p.y)] {
        if dp.abs() < 1e-12 {
            if x < lo || x > hi {
                return false;
            }
            continue;
        }
        let (mut a, mut b) = ((lo - x) / dp, (hi - x) / dp);
        if a > b {
            std::mem::swap(&mut a, &mut b);
        }
        t0 = t0.max(a);
        t1 = t1.min(b);
        if t0 > t1 {
            return false;
        }
    }
    true
}

/// Whether an observer at `from` sees a point at `to`: within `range` and no building between.
pub fn visible(from: Vec2, to: Vec2, range: f64, buildings: &[Rect]) -> bool {
    (to - from).norm() <= range && !buildings.iter().any(|b| segment_hits(from, to, b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use leaseway_core::{BlockLayout, IntersectionSpec};

    #[test]
    fn corner_buildings_hide_the_cross_street() {
        let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Single)).unwrap();
        let b = corner_buildings(&ix, 0.1);
        // South car and west car 1.5 m out: the south-west building is between them.
        assert!(!visible(
            Vec2::new(0.2, -1.9),
            Vec2::new(-1.9, -0.2),
            10.0,
            &b
        ));
        // Along the same road (east car looking west): clear.
        assert!(visible(
            Vec2::new(1.9, 0.2),
            Vec2::new(-1.9, -0.2),
            10.0,
            &b
        ));
        // Out of range.
        assert!(!visible(
            Vec2::new(1.9, 0.2),
            Vec2::new(-1.9, -0.2),
            1.0,
            &b
        ));
    }
}
