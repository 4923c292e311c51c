//! What a connected car's perception hands its agent in the co-simulation: non-V2V cars,
//! pedestrians and obstacles within range, as priority participants on every path they
//! may take. Ground truth from SUMO here; the sensor models replace it in `perception`.
//! A perceived car's intent is unknown, so it gets a lease on every path that fits its
//! position and heading (each turn from its lane until it commits to one); a pedestrian
//! at a corner gets the crosswalks it may step onto.

use leaseway_core::{Intersection, Participant, ParticipantId, ParticipantKind, Turn, Vec2};

/// A perceived object, intersection frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Seen {
    /// Its id (SUMO id, or `obstacle{i}`).
    pub id: String,
    /// Non-V2V car, or pedestrian.
    pub kind: ParticipantKind,
    /// Reference point (front bumper for city cars; the QCar's reference point in the lab).
    pub pos: Vec2,
    /// Heading (unit).
    pub dir: Vec2,
    /// Speed, m/s.
    pub speed: f64,
    /// A static obstacle.
    pub obstacle: bool,
}

/// The priority participants for one perceived object.
pub fn participants(ix: &Intersection, o: &Seen) -> Vec<Participant> {
    let lane_w = ix.spec.lane_width;
    let mut out = Vec::new();
    let mut push = |path: &leaseway_core::Path, s: f64, speed: f64| {
        out.push(Participant { id: ParticipantId(format!("{}~{}", o.id, path.name)), kind: o.kind, path: path.id, s, speed });
    };
    match (o.kind, o.obstacle) {
        (_, true) => {
            // Every vehicle path through it: it holds what lies ahead of it on each.
            for p in ix.paths.iter().filter(|p| p.turn != Turn::Walk) {
                let (s, d) = p.line.project(o.pos);
                if d < 0.5 * lane_w {
                    push(p, s, 0.0);
                }
            }
        }
        (ParticipantKind::Pedestrian, _) => {
            for p in ix.paths.iter().filter(|p| p.turn == Turn::Walk) {
                let (s, d) = p.line.project(o.pos);
                let (start, tangent) = p.line.pose_at(0.0);
                let on_it = d < 0.6 * ix.spec.crosswalk_width && tangent.dot(o.dir) > 0.3 && s > 0.0 && s < p.line.length();
                // At the corner where it starts: may step onto it at any moment.
                let at_corner = (o.pos - start).norm() < 0.75 * ix.spec.crosswalk_width;
                if on_it || at_corner {
                    push(p, s.max(0.0), o.speed.max(1.0));
                }
            }
        }
        _ => {
            for p in ix.paths.iter().filter(|p| p.turn != Turn::Walk) {
                let (s, d) = p.line.project(o.pos);
                if d > 0.6 * lane_w || s <= 0.0 || s >= p.line.length() {
                    continue;
                }
                let (_, tangent) = p.line.pose_at(s);
                if tangent.dot(o.dir) > 0.7 {
                    push(p, s, o.speed);
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use leaseway_core::{BlockLayout, IntersectionSpec};

    #[test]
    fn an_approaching_car_may_take_any_turn_from_its_lane() {
        let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Grid { n: 2 })).unwrap();
        let o = Seen { id: "h".into(), kind: ParticipantKind::NonV2v, pos: Vec2::new(0.2, -1.0), dir: Vec2::new(0.0, 1.0), speed: 0.3, obstacle: false };
        let mut names: Vec<String> = participants(&ix, &o).iter().map(|p| p.id.0.clone()).collect();
        names.sort();
        assert_eq!(names, ["h~s0-left", "h~s0-right", "h~s0-straight"]);
        // Past the box, heading north: only straight still fits.
        let o = Seen { pos: Vec2::new(0.2, 1.0), ..o };
        let names: Vec<String> = participants(&ix, &o).iter().map(|p| p.id.0.clone()).collect();
        assert_eq!(names, ["h~s0-straight"]);
    }

    #[test]
    fn a_pedestrian_at_a_corner_may_step_onto_either_crosswalk() {
        let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Single)).unwrap();
        // The south-east corner (sidewalk corner at about (8.4, -8.4)), standing.
        let o = Seen { id: "p".into(), kind: ParticipantKind::Pedestrian, pos: Vec2::new(8.2, -8.6), dir: Vec2::new(0.0, 1.0), speed: 0.0, obstacle: false };
        let names: Vec<String> = participants(&ix, &o).iter().map(|p| p.id.0.clone()).collect();
        assert!(!names.is_empty(), "{names:?}");
        assert!(names.iter().all(|n| n.starts_with("p~walk-")), "{names:?}");
    }
}
