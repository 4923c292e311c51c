//! What a connected car's perception hands its agent in the co-simulation: non-V2V cars,
//! pedestrians and obstacles within range, as priority participants on every path they
//! may take. Ground truth from SUMO here; the sensor models replace it in `perception`.
//! A perceived car's intent is unknown, so it gets a lease on every path that fits its
//! position and heading (each turn from its lane until it commits to one); a pedestrian
//! at a corner gets the crosswalks it may step onto.

use leaseway_core::{Intersection, Participant, ParticipantId, ParticipantKind, Rect, Turn, Vec2};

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
        out.push(Participant {
            id: ParticipantId::from(format!("{}~{}", o.id, path.name)),
            kind: o.kind,
            path: path.id,
            s,
            speed,
            seen_at: Some((o.pos, o.dir)),
        });
    };
    match (o.kind, o.obstacle) {
        (_, true) => {
            // Every vehicle path through it: it holds what lies ahead of it on each.
            for p in ix.paths.iter().filter(|p| p.turn != Turn::Walk) {
                match p.line.project_within(o.pos, 0.5 * lane_w) {
                    Some((s, d)) if d < 0.5 * lane_w => push(p, s, 0.0),
                    _ => {}
                }
            }
        }
        (ParticipantKind::Pedestrian, _) => {
            for p in ix.paths.iter().filter(|p| p.turn == Turn::Walk) {
                let (s, d) = p.line.project(o.pos);
                let (start, tangent) = p.line.pose_at(0.0);
                let on_it = d < 0.6 * ix.spec.crosswalk_width
                    && tangent.dot(o.dir) > 0.3
                    && s > 0.0
                    && s < p.line.length();
                // Near the corner where it starts, walking towards it or standing: may step
                // onto it within seconds (two crosswalk widths is about 7 s of walking).
                // Not one walking this crosswalk the other way, towards that corner: it is
                // finishing its crossing, not about to cross back. (Taken to, a pedestrian
                // on the east crosswalk held the far end of it from behind their back for
                // 20 s; a car turning across it stood at the box's edge all that time, in
                // a non-V2V driver's way, who waited for it: city-60 seed 6.)
                let to_start = start - o.pos;
                let walking_back = o.speed >= 0.2
                    && d < 0.6 * ix.spec.crosswalk_width
                    && s > 0.0
                    && tangent.dot(o.dir) < -0.3;
                let at_corner = !walking_back
                    && to_start.norm() < 2.0 * ix.spec.crosswalk_width
                    && (o.speed < 0.2
                        || to_start.dot(o.dir) > 0.0
                        || to_start.norm() < 0.75 * ix.spec.crosswalk_width);
                if on_it || at_corner {
                    push(p, s.max(0.0), o.speed);
                }
            }
        }
        _ => {
            // (A non-V2V car on its paths as it drives them: see `non_v2v_turn_shape`.)
            for p in ix.paths_of(o.kind).iter().filter(|p| p.turn != Turn::Walk) {
                let Some((s, _)) = p.line.project_within(o.pos, 0.6 * lane_w) else {
                    continue;
                };
                if s <= 0.0 || s >= p.line.length() {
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
        let o = Seen {
            id: "h".into(),
            kind: ParticipantKind::NonV2v,
            pos: Vec2::new(0.2, -1.0),
            dir: Vec2::new(0.0, 1.0),
            speed: 0.3,
            obstacle: false,
        };
        let mut names: Vec<String> = participants(&ix, &o)
            .iter()
            .map(|p| p.id.0.to_string())
            .collect();
        names.sort();
        assert_eq!(names, ["h~s0-left", "h~s0-right", "h~s0-straight"]);
        // Past the box, heading north: the turns from the south no longer fit; what
        // fits are the movements that end on this exit arm (their blocks lie behind it).
        let o = Seen {
            pos: Vec2::new(0.2, 1.0),
            ..o
        };
        let mut names: Vec<String> = participants(&ix, &o)
            .iter()
            .map(|p| p.id.0.to_string())
            .collect();
        names.sort();
        assert_eq!(names, ["h~e0-right", "h~s0-straight", "h~w0-left"]);
    }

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

    #[test]
    fn a_pedestrian_at_a_corner_may_step_onto_either_crosswalk() {
        let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Single)).unwrap();
        // The south-east corner (sidewalk corner at about (8.4, -8.4)), standing.
        let o = Seen {
            id: "p".into(),
            kind: ParticipantKind::Pedestrian,
            pos: Vec2::new(8.2, -8.6),
            dir: Vec2::new(0.0, 1.0),
            speed: 0.0,
            obstacle: false,
        };
        let names: Vec<String> = participants(&ix, &o)
            .iter()
            .map(|p| p.id.0.to_string())
            .collect();
        assert!(!names.is_empty(), "{names:?}");
        assert!(names.iter().all(|n| n.starts_with("p~walk-")), "{names:?}");
    }

    #[test]
    fn a_pedestrian_finishing_a_crossing_is_not_taken_to_cross_back() {
        let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Single)).unwrap();
        // On the east crosswalk (x about 8.4), walking north, 6 m from its north-east end.
        let o = Seen {
            id: "p".into(),
            kind: ParticipantKind::Pedestrian,
            pos: Vec2::new(8.4, 1.9),
            dir: Vec2::new(0.0, 1.0),
            speed: 1.4,
            obstacle: false,
        };
        let names: Vec<String> = participants(&ix, &o)
            .iter()
            .map(|p| p.id.0.to_string())
            .collect();
        // (The north crosswalk, which it may step onto from that corner, stays.)
        assert!(names.iter().any(|n| n == "p~walk-e-ccw"), "{names:?}");
        assert!(!names.iter().any(|n| n == "p~walk-e-cw"), "{names:?}");
        // Standing there, it may turn round: both ways.
        let standing = Seen { speed: 0.0, ..o };
        let names: Vec<String> = participants(&ix, &standing)
            .iter()
            .map(|p| p.id.0.to_string())
            .collect();
        assert!(names.iter().any(|n| n == "p~walk-e-cw"), "{names:?}");
    }

    #[test]
    fn a_non_v2v_car_turning_along_sumos_lane_is_on_its_path() {
        let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 })).unwrap();
        // Halfway through SUMO's left turn from the south's inner lane (the junction lane's
        // quadratic Bezier from (1.6, -10.4) by (1.6, 1.6) to (-10.4, 1.6), at t = 0.5).
        let o = Seen {
            id: "h".into(),
            kind: ParticipantKind::NonV2v,
            pos: Vec2::new(-1.4, -1.4),
            dir: Vec2::new(-1.0, 1.0) * std::f64::consts::FRAC_1_SQRT_2,
            speed: 5.0,
            obstacle: false,
        };
        let ps = participants(&ix, &o);
        let left = ps
            .iter()
            .find(|p| p.id.as_str() == "h~s1-left")
            .unwrap_or_else(|| panic!("not on its left turn: {ps:?}"));
        let on = ix.non_v2v_paths[left.path.0 as usize]
            .line
            .pose_at(left.s)
            .0;
        assert!((on - o.pos).norm() < 0.05, "placed at {on:?}");
        // The connected cars' quarter circle is nearly a metre off where it drives.
        let (_, off) = ix.paths[left.path.0 as usize].line.project(o.pos);
        assert!(off > 0.5, "{off}");
    }
}
