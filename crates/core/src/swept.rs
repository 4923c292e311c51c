//! Where, along each path, a connected car's footprint would first touch something that
//! stands still in the crossroads: the check behind "don't leave the line onto a path a
//! standing car blocks", finer than the blocks (a car standing in a block need not be in
//! the way of every path through it).

use crate::geometry::OrientedBox;
use crate::intersection::Intersection;
use crate::path::Footprint;

/// The footprint of a connected car sampled along every path, where it is over the
/// crossroads' blocks.
#[derive(Clone, Debug)]
pub struct SweptPaths {
    /// Per path: arc length of the reference point, the footprint there (grown by the
    /// spec's clearance) and its bounding radius, ordered by arc length.
    samples: Vec<Vec<(f64, OrientedBox, f64)>>,
}

impl SweptPaths {
    /// Samples every path of `ix` every `sample_step` with the footprint `fp`.
    pub fn new(ix: &Intersection, fp: &Footprint) -> SweptPaths {
        let step = ix.spec.sample_step;
        let grow = ix.spec.clearance;
        let all = ix.blocks.iter().map(|b| b.rect).reduce(|a, b| a.union(&b));
        let samples = ix
            .paths
            .iter()
            .map(|p| {
                let n = (p.line.length() / step).ceil() as usize;
                (0..=n)
                    .map(|i| i as f64 * step)
                    .map(|s| {
                        let (pos, dir) = p.line.pose_at(s);
                        let b = fp.at(pos, dir, grow);
                        (s, b, radius(&b))
                    })
                    .filter(|(_, b, _)| all.is_none_or(|a| b.bounds().touches(&a)))
                    .collect()
            })
            .collect();
        SweptPaths { samples }
    }

    /// The first arc length at or after `from` (less one sample step, so that a footprint
    /// already touching counts) at which the footprint on path `path` touches one of
    /// `boxes`, if any does over the crossroads.
    pub fn first_touch(&self, path: usize, from: f64, boxes: &[OrientedBox]) -> Option<f64> {
        if boxes.is_empty() {
            return None;
        }
        let sp = &self.samples[path];
        let start = sp.partition_point(|(s, _, _)| *s < from);
        let start = start.saturating_sub(1);
        let radii: Vec<f64> = boxes.iter().map(radius).collect();
        sp[start..]
            .iter()
            .find(|(_, fb, ra)| {
                boxes
                    .iter()
                    .zip(&radii)
                    .any(|(b, rb)| near(fb, *ra, b, *rb) && fb.overlaps(b))
            })
            .map(|(s, _, _)| *s)
    }
}

/// The radius of a box's bounding circle.
fn radius(b: &OrientedBox) -> f64 {
    b.half_len.hypot(b.half_width)
}

/// Bounding-circle test: false when the boxes cannot overlap. (Squared, and a hair
/// generous so that rounding never calls a touching pair apart: the exact test follows.)
fn near(a: &OrientedBox, ra: f64, b: &OrientedBox, rb: f64) -> bool {
    let d = a.center - b.center;
    let r = ra + rb;
    d.dot(d) <= r * r * (1.0 + 1e-9)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::intersection::{BlockLayout, IntersectionSpec};

    #[test]
    fn a_box_on_a_path_is_touched_where_the_footprint_reaches_it_and_not_past_it() {
        let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 })).unwrap();
        let fp = Footprint::CITY_CAR;
        let swept = SweptPaths::new(&ix, &fp);
        let path = ix.paths.iter().find(|p| p.name == "s0-straight").unwrap();
        let i = path.id.0 as usize;
        // A car standing on the path with its front level with the crossroads' centre.
        let mid = path.line.project(crate::geometry::Vec2::new(0.0, 0.0)).0;
        let (pos, dir) = path.line.pose_at(mid);
        let standing = fp.at(pos, dir, 0.0);
        let s = swept.first_touch(i, 0.0, &[standing]).expect("touched");
        // The car behind touches it when its front (the reference) is within the clearance
        // of the standing car's tail: about 5 m (its length) before the standing car's front.
        let at = mid - fp.tail;
        assert!((s - at).abs() < 0.5, "touched at {s}, the tail is at {at}");
        // From beyond the standing car, nothing is touched.
        assert_eq!(swept.first_touch(i, mid + fp.tail + 1.0, &[standing]), None);
        // A box beside the path, clear by more than the clearance, is never touched.
        let beside = OrientedBox {
            center: pos + dir.perp() * (fp.width + 2.0 * ix.spec.clearance),
            ..standing
        };
        assert_eq!(swept.first_touch(i, 0.0, &[beside]), None);
    }
}
