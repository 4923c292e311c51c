//! What a car's agent perceives, as the lease core wants it: non-V2V cars, pedestrians and
//! obstacles as priority participants on every path they may take. A perceived car's
//! intent is unknown, so it gets a lease on every path that fits its position and heading
//! (each turn from its lane until it commits to one); a pedestrian at a corner gets the
//! crosswalks it may step onto.

use leaseway_core::{
    Intersection, Participant, ParticipantId, ParticipantKind, PerceivedObject, SchedulerConfig,
    Turn, Vec2,
};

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
    /// The movement a car's turn signals announce, where they are read and can be taken
    /// at their word (`None`: not known). A car that announces one is a participant on
    /// that movement's paths alone; one that announces none, on every path it may take.
    pub signalled: Option<Turn>,
}

/// Below this speed (m/s) a perceived pedestrian is taken to stand: its heading says
/// nothing of where it will walk.
const WALKER_STANDING: f64 = 0.2;

/// The priority participants for one perceived object. A pedestrian walking a crosswalk
/// towards its end is not taken to cross back: from a traced collision (city-60 seed 6),
/// regression test `a_pedestrian_finishing_a_crossing_is_not_taken_to_cross_back`.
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
            follows: None,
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
                let walking_back = o.speed >= WALKER_STANDING
                    && d < 0.6 * ix.spec.crosswalk_width
                    && s > 0.0
                    && tangent.dot(o.dir) < -0.3;
                let at_corner = !walking_back
                    && to_start.norm() < 2.0 * ix.spec.crosswalk_width
                    && (o.speed < WALKER_STANDING
                        || to_start.dot(o.dir) > 0.0
                        || to_start.norm() < 0.75 * ix.spec.crosswalk_width);
                if on_it {
                    push(p, s.max(0.0), o.speed);
                } else if at_corner {
                    push(p, corner_s(ix, s, to_start.norm(), o.speed), o.speed);
                }
            }
        }
        _ => {
            // (A non-V2V car on its paths as it drives them: see `non_v2v_turn_shape`.)
            let on: Vec<(&leaseway_core::Path, f64)> = ix
                .paths_of(o.kind)
                .iter()
                .filter(|p| p.turn != Turn::Walk)
                .filter_map(|p| {
                    let (s, _) = p.line.project_within(o.pos, 0.6 * lane_w)?;
                    let ahead = s > 0.0 && s < p.line.length();
                    (ahead && p.line.pose_at(s).1.dot(o.dir) > 0.7).then_some((p, s))
                })
                .collect();
            // What its signals announce, where that is a movement from the one lane it is
            // in. (A blinker for a lane change is none; nor is a car between two lanes,
            // changing over, taken at its blinker's word.)
            let one_lane = on
                .windows(2)
                .all(|w| (w[0].0.from, w[0].0.lane) == (w[1].0.from, w[1].0.lane));
            let announced = o
                .signalled
                .filter(|&turn| one_lane && on.iter().any(|(p, _)| p.turn == turn));
            for (p, s) in on {
                if announced.is_none_or(|turn| p.turn == turn) {
                    push(p, s, o.speed);
                }
            }
        }
    }
    out
}

/// Where a pedestrian near the corner a crosswalk starts at is placed on it: `s` its
/// position along the crosswalk's line, `d` metres from the line's start, at `speed`.
/// Standing, or within three quarters of a crosswalk's width of the start, where it is
/// along the line (at least its start), held from now. Walking towards it from further,
/// that far before it less all but those three quarters of a width, so that its window
/// opens when it can be there with that much to spare (it may cut the corner or step on
/// from the side). (Held from now wherever it was, a walker still seconds away held the
/// crosswalk from the corner every step, and the cars booked across it waited: at 1,000
/// vehicles/h per approach, every car connected, that took the box below its demand.
/// Placed at the line's start when near, a walker beside the crosswalk, already level
/// with SUMO's crosswalk, which starts at the box's edge, was taken to be 1.5 m behind
/// where it steps on, and a car turning right was let by under its feet: city-60 seeds
/// 584, 611, 761, 765, 946.)
fn corner_s(ix: &Intersection, s: f64, d: f64, speed: f64) -> f64 {
    let along = s.max(0.0);
    if speed >= WALKER_STANDING {
        along - (d - 0.75 * ix.spec.crosswalk_width).max(0.0)
    } else {
        along
    }
}

/// A perceived object as the lease core's input wants it: a car's reference point (its
/// centre moved by the footprint's head/tail asymmetry) and a heading (its velocity, or
/// the lane's when it stands still: a standing track's velocity is noise, and a heading
/// from it gave a parked car priority windows on a crossing path instead of its own).
/// `k`: lengths x k (1 in the lab, 10 at city scale). Shared with the physical car's live
/// perception (`leaseway agent --frames`).
pub fn seen_of(f: &PerceivedObject, ix: &Intersection, cfg: &SchedulerConfig, k: f64) -> Seen {
    let speed = f.vel.norm();
    let moving = speed > 0.05 * k;
    let mut dir = if moving {
        f.vel * (1.0 / speed)
    } else {
        Vec2::new(1.0, 0.0)
    };
    if f.kind == ParticipantKind::NonV2v && !moving {
        // Standing: the direction of the lane it stands in.
        let best = ix
            .non_v2v_paths
            .iter()
            .filter(|p| p.turn != Turn::Walk)
            .map(|p| (p.line.project(f.pos), p))
            .min_by(|a, b| a.0 .1.total_cmp(&b.0 .1));
        if let Some(((s, _), p)) = best {
            dir = p.line.pose_at(s).1;
        }
    }
    let pos = if f.kind == ParticipantKind::NonV2v {
        let fp = cfg.non_v2v_footprint;
        f.pos - dir * (0.5 * (fp.head - fp.tail))
    } else {
        f.pos
    };
    Seen {
        id: f.id.0.to_string(),
        kind: f.kind,
        pos,
        dir,
        speed,
        obstacle: false,
        signalled: None,
    }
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
            signalled: None,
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
            signalled: None,
        };
        let names: Vec<String> = participants(&ix, &o)
            .iter()
            .map(|p| p.id.0.to_string())
            .collect();
        assert!(!names.is_empty(), "{names:?}");
        assert!(names.iter().all(|n| n.starts_with("p~walk-")), "{names:?}");
    }

    #[test]
    fn a_pedestrian_walking_up_to_a_corner_is_placed_before_the_crosswalk() {
        let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Single)).unwrap();
        let walk = ix
            .paths
            .iter()
            .find(|p| p.turn == Turn::Walk)
            .expect("a crosswalk");
        let (start, tangent) = walk.line.pose_at(0.0);
        // Walking along the crosswalk's line towards its start, `d` metres before it.
        let at = |d: f64, speed: f64| {
            let o = Seen {
                id: "p".into(),
                kind: ParticipantKind::Pedestrian,
                pos: start - tangent * d,
                dir: tangent,
                speed,
                obstacle: false,
                signalled: None,
            };
            participants(&ix, &o)
                .into_iter()
                .find(|p| p.path == walk.id)
                .map(|p| p.s)
        };
        let w = ix.spec.crosswalk_width;
        // Seconds away: placed before the start by all but three quarters of a width.
        let far = at(1.5 * w, 1.3).expect("on its crosswalk");
        assert!((far + 0.75 * w).abs() < 1e-9, "{far}");
        // Coming nearer, it moves up without a jump; about to step on, or standing there:
        // held from now.
        let nearer = at(1.0 * w, 1.3).unwrap();
        assert!((nearer + 0.25 * w).abs() < 1e-9, "{nearer}");
        assert_eq!(at(0.5 * w, 1.3), Some(0.0));
        assert_eq!(at(1.5 * w, 0.0), Some(0.0));
        // Beside the crosswalk, level with a point 1.5 m along it (where SUMO's crosswalk
        // starts, at the box's edge), walking across towards it: there, not at the start
        // (city-60 seed 761).
        let normal = leaseway_core::Vec2::new(-tangent.y, tangent.x);
        let beside = Seen {
            id: "p".into(),
            kind: ParticipantKind::Pedestrian,
            pos: start + tangent * 1.5 + normal * 1.6,
            dir: normal * -1.0,
            speed: 1.0,
            obstacle: false,
            signalled: None,
        };
        let s = participants(&ix, &beside)
            .into_iter()
            .find(|p| p.path == walk.id)
            .expect("at the corner of its crosswalk")
            .s;
        assert!((s - 1.5).abs() < 1e-9, "{s}");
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
            signalled: None,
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
            signalled: None,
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

    /// The paths a car on the south approach `at` metres along `lane`'s straight path is a
    /// participant on, with its signals announcing `signalled`.
    fn paths_signalled(
        ix: &Intersection,
        lane: &str,
        at: f64,
        signalled: Option<Turn>,
    ) -> Vec<String> {
        let straight = ix.paths.iter().find(|p| p.name == lane).unwrap();
        let (pos, dir) = straight.line.pose_at(at);
        let o = Seen {
            id: "h".into(),
            kind: ParticipantKind::NonV2v,
            pos,
            dir,
            speed: 8.0,
            obstacle: false,
            signalled,
        };
        let mut names: Vec<String> = participants(ix, &o)
            .iter()
            .map(|p| p.id.0.to_string())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_car_that_signals_a_movement_is_a_participant_on_that_movement_alone() {
        let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 })).unwrap();
        // The kerb lane: straight on or right.
        let kerb = |s| paths_signalled(&ix, "s0-straight", 5.0, s);
        assert_eq!(kerb(None), ["h~s0-right", "h~s0-straight"]);
        assert_eq!(kerb(Some(Turn::Right)), ["h~s0-right"]);
        assert_eq!(kerb(Some(Turn::Straight)), ["h~s0-straight"]);
        // A left blinker in the kerb lane is for a lane change: no movement from here.
        assert_eq!(kerb(Some(Turn::Left)), ["h~s0-right", "h~s0-straight"]);
        let inner = |s| paths_signalled(&ix, "s1-straight", 5.0, s);
        assert_eq!(inner(None), ["h~s1-left", "h~s1-straight"]);
        assert_eq!(inner(Some(Turn::Left)), ["h~s1-left"]);
    }

    #[test]
    fn a_car_between_two_lanes_is_not_taken_at_its_blinkers_word() {
        let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 })).unwrap();
        let (kerb, inner) = (
            ix.paths.iter().find(|p| p.name == "s0-straight").unwrap(),
            ix.paths.iter().find(|p| p.name == "s1-straight").unwrap(),
        );
        let (a, dir) = kerb.line.pose_at(5.0);
        let (b, _) = inner.line.pose_at(5.0);
        // Half-way over from the kerb lane to the inner one, signalling left.
        let o = Seen {
            id: "h".into(),
            kind: ParticipantKind::NonV2v,
            pos: (a + b) * 0.5,
            dir,
            speed: 8.0,
            obstacle: false,
            signalled: Some(Turn::Left),
        };
        let mut names: Vec<String> = participants(&ix, &o)
            .iter()
            .map(|p| p.id.0.to_string())
            .collect();
        names.sort();
        assert_eq!(
            names,
            ["h~s0-right", "h~s0-straight", "h~s1-left", "h~s1-straight"]
        );
    }
}
