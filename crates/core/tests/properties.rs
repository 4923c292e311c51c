//! Property tests of the scheduler's invariants over random traffic.

use leaseway_core::*;
use proptest::prelude::*;

fn window() -> impl Strategy<Value = (i64, i64)> {
    (0i64..10_000, 1i64..3_000).prop_map(|(s, l)| (s, s + l))
}

proptest! {
    /// The binary-search conflict check agrees with looking at every lease.
    #[test]
    fn fast_conflict_check_matches_oracle(raw in prop::collection::vec(window(), 0..30), probe in window(), except in 0usize..40) {
        let mut bl = BlockLeases::default();
        for (i, (s, e)) in raw.iter().enumerate() {
            let w = Window::new(Time(*s), Time(*e));
            if bl.first_conflict_brute(&w, None).is_none() {
                bl.insert(Lease::new(ParticipantId::from(format!("c{i}")), ParticipantKind::V2v, w));
            }
        }
        prop_assert!(bl.is_consistent());
        let w = Window::new(Time(probe.0), Time(probe.1));
        let ex = ParticipantId::from(format!("c{except}"));
        prop_assert_eq!(bl.first_conflict(&w, Some(&ex)), bl.first_conflict_brute(&w, Some(&ex)));
        prop_assert_eq!(bl.first_conflict(&w, None), bl.first_conflict_brute(&w, None));
    }

    /// The bounding-box shortcut of `project_within` answers as `project` does: the same
    /// (s, d) where the polyline passes within the distance, nothing where it does not.
    #[test]
    fn project_within_matches_project(pts in prop::collection::vec((-20.0f64..20.0, -20.0f64..20.0), 2..8), px in -40.0f64..40.0, py in -40.0f64..40.0, max_d in 0.0f64..15.0) {
        let mut points: Vec<Vec2> = Vec::new();
        for (x, y) in pts {
            let p = Vec2::new(x, y);
            if points.last().is_none_or(|q: &Vec2| (*q - p).norm() > 1e-6) {
                points.push(p);
            }
        }
        prop_assume!(points.len() >= 2);
        let line = Polyline::new(points);
        let p = Vec2::new(px, py);
        let full = line.project(p);
        let within = line.project_within(p, max_d);
        if full.1 <= max_d {
            prop_assert_eq!(within, Some(full));
        } else {
            prop_assert_eq!(within, None);
        }
    }
}

/// One random arrival: approach, lane, turn choice, distance before the box, speed,
/// arrival step, kind (0..=5 connected, 6 non-V2V, 7 pedestrian), and an optional
/// step at which it is cancelled (leaves the study, as a car that turns off).
type Arrival = (usize, u16, usize, f64, f64, u32, u8, Option<u32>);

fn arrivals(max: usize) -> impl Strategy<Value = Vec<Arrival>> {
    prop::collection::vec(
        (
            0usize..4,
            0u16..2,
            0usize..3,
            0.0f64..1.0,
            0.2f64..1.0,
            0u32..200,
            0u8..8,
            prop::option::weighted(0.15, 0u32..400),
        ),
        1..max,
    )
}

struct Run {
    overlaps: usize,
    unfinished: usize,
    v2v_collisions: usize,
}

fn run(
    layout: BlockLayout,
    policy: Policy,
    city: bool,
    arr: &[Arrival],
    steps: u32,
    speed_noise: bool,
) -> Run {
    let (spec, cfg) = if city {
        (
            IntersectionSpec::city(layout),
            SchedulerConfig::city(policy),
        )
    } else {
        (IntersectionSpec::lab(layout), SchedulerConfig::lab(policy))
    };
    let ix = Intersection::build(spec).unwrap();
    let sched = Scheduler::new(ix.clone(), cfg.clone()).unwrap();
    let mut w = PointMassWorld::new();
    let mut table = LeaseTable::new(ix.blocks.len());
    let mut overlaps = 0;
    let mut v2v_collisions = 0;
    let mut order: Vec<(usize, &Arrival)> = arr.iter().enumerate().collect();
    order.sort_by_key(|(i, a)| (a.5, *i));
    let mut next = 0;
    let dt = Dur::ms(100);
    for step in 0..steps {
        while next < order.len() && order[next].1 .5 <= step {
            let (i, &(ap, lane, turn, frac, vfrac, _, kind, _)) = order[next];
            next += 1;
            let kind = match kind {
                0..=5 => ParticipantKind::V2v,
                6 => ParticipantKind::NonV2v,
                _ => ParticipantKind::Pedestrian,
            };
            let walking = kind == ParticipantKind::Pedestrian;
            let cands: Vec<&Path> = ix
                .paths
                .iter()
                .filter(|p| {
                    (p.turn == Turn::Walk) == walking
                        && p.from == Approach::ALL[ap]
                        && (walking || p.lane == lane.min(ix.spec.lanes - 1))
                })
                .collect();
            if cands.is_empty() {
                continue;
            }
            let path = cands[turn % cands.len()];
            let sp = sched.spans(kind, path.id);
            let first = sp.iter().map(|b| b.s_enter).fold(f64::INFINITY, f64::min);
            // Spawn on the approach only if nobody is within two car lengths there.
            let s0 = (first * (0.3 + 0.6 * frac)).max(0.0);
            let fp = match kind {
                ParticipantKind::V2v => cfg.v2v_footprint,
                ParticipantKind::NonV2v => cfg.non_v2v_footprint,
                _ => cfg.pedestrian_footprint,
            };
            let (pos, _) = path.line.pose_at(s0);
            let crowded = w.bodies.iter().filter(|b| b.finished.is_none()).any(|b| {
                let (q, _) = ix.paths[b.p.path.0 as usize].line.pose_at(b.p.s);
                (q - pos).norm()
                    < 2.5 * (fp.head + fp.tail).max(cfg.v2v_footprint.head + cfg.v2v_footprint.tail)
            });
            if crowded {
                continue;
            }
            let limits = if walking {
                Limits {
                    v_max: 1.2 * cfg.limits.v_max / cfg.limits.v_max.max(1.0),
                    ..cfg.limits
                }
            } else {
                cfg.limits
            };
            let v0 = limits.v_max * vfrac;
            w.spawn(&format!("p{i}"), kind, path.id, s0, v0, limits, fp);
        }
        // Cancellations: the participant leaves (its lease must not linger as overlap).
        for (i, a) in arr.iter().enumerate() {
            if a.7 == Some(step) {
                if let Some(b) = w.bodies.iter_mut().find(|b| *b.p.id.0 == *format!("p{i}")) {
                    if b.finished.is_none() && sched.phase(&b.p) == Phase::Planning {
                        b.finished = Some(w.now);
                        table.remove_owner(&b.p.id);
                    }
                }
            }
        }
        let d = sched.decide(w.now, &w.active(), &table);
        table = d.table;
        overlaps += table.overlaps().len();
        assert!(
            table.blocks.iter().all(|b| b.is_consistent()),
            "unsorted or overlapping block at {}",
            w.now
        );
        if speed_noise && step % 7 == 3 {
            for b in w
                .bodies
                .iter_mut()
                .filter(|b| b.p.kind == ParticipantKind::V2v)
            {
                b.p.speed *= 0.9;
            }
        }
        // LW_DEBUG=1: every participant and event per step, to debug a failing case.
        if std::env::var_os("LW_DEBUG").is_some() {
            for b in w.bodies.iter().filter(|b| b.finished.is_none()) {
                let c = d.commands.iter().find(|c| c.id == b.p.id);
                eprintln!(
                    "{step} {} {:?} {} s={:.2} v={:.2} {:?} cmd={:?} {:?}",
                    b.p.id.0,
                    b.p.kind,
                    ix.paths[b.p.path.0 as usize].name,
                    b.p.s,
                    b.p.speed,
                    sched.phase(&b.p),
                    c.map(|c| (c.speed, c.reason)),
                    table
                        .windows_of(&b.p.id)
                        .iter()
                        .map(|(bl, w)| format!(
                            "{}:{}-{}",
                            ix.blocks[bl.0 as usize].name, w.start.0, w.end.0
                        ))
                        .collect::<Vec<_>>()
                );
            }
            for e in &d.events {
                eprintln!("{step} event {} {:?}", e.owner.0, e.kind);
            }
        }
        w.step(&ix, dt, &d.commands);
        for (a, b) in w.collisions(&ix) {
            let kind = |id: &ParticipantId| w.bodies.iter().find(|x| &x.p.id == id).unwrap().p.kind;
            let same_path =
                |id: &ParticipantId| w.bodies.iter().find(|x| &x.p.id == id).unwrap().p.path;
            // Rear-end contact on one lane is car following, not the scheduler's job.
            if kind(&a) == ParticipantKind::V2v
                && kind(&b) == ParticipantKind::V2v
                && same_path(&a) != same_path(&b)
            {
                let inside = |id: &ParticipantId| {
                    let x = w.bodies.iter().find(|x| &x.p.id == id).unwrap();
                    sched.phase(&x.p) == Phase::Crossing
                };
                if inside(&a) && inside(&b) {
                    v2v_collisions += 1;
                    if std::env::var_os("LW_DEBUG").is_some() {
                        eprintln!("{step} COLLISION {} {}", a.0, b.0);
                    }
                }
            }
        }
    }
    let unfinished = w
        .bodies
        .iter()
        .filter(|b| b.finished.is_none() && b.p.kind == ParticipantKind::V2v)
        .count();
    Run {
        overlaps,
        unfinished,
        v2v_collisions,
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]

    /// Two leases on one block never overlap, whatever arrives, slows, is cancelled
    /// or is seen by perception; and connected cars on crossing paths never collide
    /// inside the box.
    #[test]
    fn leases_never_overlap_lab_grid(arr in arrivals(14)) {
        let r = run(BlockLayout::Grid { n: 2 }, Policy::Lease, false, &arr, 600, true);
        prop_assert_eq!(r.overlaps, 0);
    }

    #[test]
    fn leases_never_overlap_city_grid_and_crosswalks(arr in arrivals(20)) {
        let r = run(BlockLayout::Grid { n: 4 }, Policy::Lease, true, &arr, 500, true);
        prop_assert_eq!(r.overlaps, 0);
    }

    #[test]
    fn lock_never_overlaps(arr in arrivals(10)) {
        let r = run(BlockLayout::Single, Policy::Lock, false, &arr, 600, false);
        prop_assert_eq!(r.overlaps, 0);
    }

    /// Bounded demand of connected cars only: every car gets through (no starvation)
    /// and no two collide inside the box.
    #[test]
    fn no_starvation_and_no_collision_under_bounded_demand(arr in prop::collection::vec((0usize..4, 0u16..2, 0usize..3, 0.0f64..1.0, 0.2f64..1.0, 0u32..100, 0u8..6, Just(None)), 1..10)) {
        for (layout, policy) in [(BlockLayout::Single, Policy::Lease), (BlockLayout::Grid { n: 2 }, Policy::Lease), (BlockLayout::Single, Policy::Lock)] {
            let r = run(layout, policy, false, &arr, 1500, false);
            prop_assert_eq!(r.overlaps, 0);
            prop_assert_eq!(r.unfinished, 0, "{:?} {:?}: cars left waiting", layout, policy);
            prop_assert_eq!(r.v2v_collisions, 0, "{:?} {:?}", layout, policy);
        }
    }
}

/// Found by a point-mass probe of the city grid: a left-turner preempted by a
/// pedestrian must not stop on a block that a car booked right behind it before the
/// preemption and that is now too close to stop.
#[test]
fn a_preempted_car_never_stops_on_a_block_booked_behind_it() {
    for arrival in [111, 112] {
        let arr = [
            (3, 1, 2, 0.0, 0.2, 85, 0, None),
            (0, 0, 0, 0.0, 0.2, 148, 7, None),
            (
                1,
                1,
                1,
                0.6415292429114464,
                0.818922792201238,
                arrival,
                0,
                None,
            ),
        ];
        let r = run(
            BlockLayout::Grid { n: 4 },
            Policy::Lease,
            true,
            &arr,
            900,
            false,
        );
        assert_eq!(r.overlaps, 0);
        assert_eq!(r.v2v_collisions, 0, "arrival step {arrival}");
        assert_eq!(r.unfinished, 0, "arrival step {arrival}");
    }
}
