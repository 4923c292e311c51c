//! One test per defect of the paper's published code (see the reference notes), named
//! after the defect, so each stays fixed.

use leaseway_core::*;

fn lease(owner: &str, s: i64, e: i64) -> Lease {
    Lease::new(
        ParticipantId(owner.into()),
        ParticipantKind::V2v,
        Window::new(Time(s), Time(e)),
    )
}

/// `owner` holds every block in `blocks` over `w`, marked committed (a car crossing them).
fn hold_committed<'a>(
    t: &mut LeaseTable,
    owner: &ParticipantId,
    blocks: impl IntoIterator<Item = &'a BlockSpan>,
    w: Window,
) {
    for b in blocks {
        t.block_mut(b.block).insert(Lease {
            committed: true,
            ..Lease::new(owner.clone(), ParticipantKind::V2v, w)
        });
    }
}

fn car(id: &str, ix: &Intersection, from: Approach, turn: Turn, s: f64, v: f64) -> Participant {
    Participant {
        id: id.into(),
        kind: ParticipantKind::V2v,
        path: ix.find_path(from, 0, turn).unwrap().id,
        s,
        speed: v,
        seen_at: None,
        follows: None,
    }
}

#[test]
fn overlap_test_catches_new_lease_containing_a_shorter_one() {
    let mut bl = BlockLeases::default();
    bl.insert(lease("short", 2000, 2500));
    let containing = Window::new(Time(1000), Time(4000));
    assert!(bl.first_conflict(&containing, None).is_some());
    assert!(containing.overlaps(&Window::new(Time(2000), Time(2500))));
    // Touching ends are not an overlap: half-open windows.
    assert!(bl
        .first_conflict(&Window::new(Time(2500), Time(3000)), None)
        .is_none());
}

#[test]
fn bring_forward_keeps_window_lengths() {
    let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Single)).unwrap();
    let sched = Scheduler::new(ix.clone(), SchedulerConfig::lab(Policy::Lease)).unwrap();
    let a = car("a", &ix, Approach::South, Turn::Straight, 1.0, 0.3);
    let b = car("b", &ix, Approach::West, Turn::Straight, 1.0, 0.3);
    let d = sched.decide(Time(0), &[a.clone(), b.clone()], &LeaseTable::new(1));
    let before = d.table.windows_of(&b.id)[0].1;
    // `a` leaves the study (cancels): `b` must move forward with the same length.
    let mut t = d.table.clone();
    t.remove_owner(&a.id);
    let d2 = sched.decide(
        Time(100),
        &[Participant {
            s: 1.03,
            ..b.clone()
        }],
        &t,
    );
    let after = d2.table.windows_of(&b.id)[0].1;
    assert!(
        d2.events
            .iter()
            .any(|e| e.kind == EventKind::BroughtForward),
        "{:?}",
        d2.events
    );
    assert!(after.start < before.start);
    assert!(
        (after.len().0 - before.len().0).abs() <= 5,
        "{before:?} -> {after:?}"
    );
}

#[test]
fn extension_postpones_every_later_overlapping_lease_not_every_other() {
    let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Single)).unwrap();
    let sched = Scheduler::new(ix.clone(), SchedulerConfig::lab(Policy::Lease)).unwrap();
    let mut t = LeaseTable::new(1);
    // `x` is inside the box, crawling, its window nearly over; three leases queue behind,
    // the first opening later than a car needs to stop (so it can still be postponed).
    t.block_mut(BlockId(0)).insert(lease("x", 0, 1200));
    t.block_mut(BlockId(0)).insert(lease("q1", 1800, 2600));
    t.block_mut(BlockId(0)).insert(lease("q2", 2600, 3400));
    t.block_mut(BlockId(0)).insert(lease("q3", 3400, 4200));
    let x = car("x", &ix, Approach::South, Turn::Straight, 2.0, 0.05);
    let d = sched.decide(Time(1000), &[x], &t);
    assert!(d.events.iter().any(|e| e.kind == EventKind::Extended));
    assert!(d.table.overlaps().is_empty(), "{:?}", d.table.overlaps());
    for q in ["q1", "q2", "q3"] {
        assert!(d.table.windows_of(&q.into()).len() == 1, "{q} lost");
    }
    let xend = d.table.windows_of(&"x".into())[0].1.end;
    assert!(xend >= Time(2200));
    assert!(
        d.table.windows_of(&"q1".into())[0].1.start >= xend,
        "q1 postponed behind x"
    );
}

#[test]
fn an_extension_never_postpones_a_car_too_close_to_stop() {
    // Found in city-60: a car stopped in the box extended its window and postponed a car
    // 15 m from the line at 50 km/h, which could not stop and drove into it.
    let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Single)).unwrap();
    let sched = Scheduler::new(ix.clone(), SchedulerConfig::lab(Policy::Lease)).unwrap();
    let mut t = LeaseTable::new(1);
    t.block_mut(BlockId(0)).insert(lease("x", 0, 1200));
    // q opens 200 ms from now and its agent has marked it committed: it cannot stop.
    t.block_mut(BlockId(0)).insert(Lease {
        committed: true,
        ..lease("q", 1200, 2000)
    });
    let x = car("x", &ix, Approach::South, Turn::Straight, 2.0, 0.05);
    let d = sched.decide(Time(1000), &[x], &t);
    assert_eq!(
        d.table.windows_of(&"q".into()),
        vec![(BlockId(0), Window::new(Time(1200), Time(2000)))],
        "q keeps its window"
    );
    assert!(d.table.overlaps().is_empty());
}

#[test]
fn a_car_marks_its_lease_committed_once_it_cannot_stop() {
    let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Single)).unwrap();
    let sched = Scheduler::new(ix.clone(), SchedulerConfig::lab(Policy::Lease)).unwrap();
    let path = ix.find_path(Approach::South, 0, Turn::Straight).unwrap().id;
    let first = sched
        .spans(ParticipantKind::V2v, path)
        .iter()
        .map(|b| b.s_enter)
        .fold(f64::INFINITY, f64::min);
    let far = car("c", &ix, Approach::South, Turn::Straight, first - 0.5, 0.3);
    let d = sched.decide(Time(0), &[far], &LeaseTable::new(1));
    assert!(
        d.table.blocks[0].leases.iter().all(|l| !l.committed),
        "0.5 m out at 0.3 m/s it can still stop"
    );
    let near = car("c", &ix, Approach::South, Turn::Straight, first - 0.05, 0.3);
    let d = sched.decide(Time(1000), &[near], &d.table);
    assert!(
        !d.table.blocks[0].leases.is_empty()
            && d.table.blocks[0].leases.iter().all(|l| l.committed),
        "5 cm out at 0.3 m/s it cannot"
    );
}

#[test]
fn times_are_milliseconds_everywhere() {
    assert_eq!(Time::from_secs(1.5), Time(1500));
    let mut t = LeaseTable::new(1);
    t.block_mut(BlockId(0)).insert(lease("a", 0, 1500));
    assert_eq!(t.expire(Time(1499)), 0);
    assert_eq!(t.expire(Time(1500)), 1);
}

#[test]
fn multi_block_leases_work() {
    let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 })).unwrap();
    let sched = Scheduler::new(ix.clone(), SchedulerConfig::city(Policy::Lease)).unwrap();
    let p = Participant {
        id: "c".into(),
        kind: ParticipantKind::V2v,
        path: ix.find_path(Approach::South, 1, Turn::Left).unwrap().id,
        s: 100.0,
        speed: 10.0,
        seen_at: None,
        follows: None,
    };
    let d = sched.decide(Time(0), &[p], &LeaseTable::new(ix.blocks.len()));
    let w = d.table.windows_of(&"c".into());
    assert!(
        w.len() >= 5,
        "a left turn crosses several grid blocks and two crosswalks: {w:?}"
    );
}

#[test]
fn two_observers_of_one_car_make_one_lease() {
    let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Single)).unwrap();
    let sched = Scheduler::new(ix.clone(), SchedulerConfig::lab(Policy::Lease)).unwrap();
    let obs = |observer: &str, dx: f64| Observation {
        observer: observer.into(),
        track: "7".into(),
        kind: ParticipantKind::NonV2v,
        pos: Vec2::new(-1.2 + dx, -0.2),
        vel: Vec2::new(0.3, 0.0),
    };
    let mut next = 0;
    let fused = fuse_observations(
        &[obs("car1", 0.0), obs("car2", 0.04)],
        &[],
        0.1,
        0.3,
        &mut next,
    );
    assert_eq!(fused.len(), 1);
    let o = &fused[0];
    let (path, s) = ix.locate(o.pos, Vec2::new(1.0, 0.0), false, 0.2).unwrap();
    let p = Participant {
        id: o.id.clone(),
        kind: o.kind,
        path,
        s,
        speed: 0.3,
        seen_at: None,
        follows: None,
    };
    let d = sched.decide(Time(0), &[p.clone(), p], &LeaseTable::new(1));
    assert_eq!(d.table.block(BlockId(0)).leases.len(), 1);
    // The next step keeps the id.
    let again = fuse_observations(&[obs("car2", 0.07)], &fused, 0.1, 0.3, &mut next);
    assert_eq!(again[0].id, fused[0].id);
}

#[test]
fn infeasible_window_stops_the_car_instead_of_crashing() {
    let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Single)).unwrap();
    let mut cfg = SchedulerConfig::lab(Policy::Lease);
    cfg.max_horizon = Dur::ms(5_000);
    let sched = Scheduler::new(ix.clone(), cfg).unwrap();
    let mut t = LeaseTable::new(1);
    t.block_mut(BlockId(0)).insert(Lease::new(
        "ped".into(),
        ParticipantKind::Pedestrian,
        Window::new(Time(0), Time(60_000)),
    ));
    // Close to the edge: it must be told to slow for the stop line.
    let c = car("c", &ix, Approach::South, Turn::Straight, 1.55, 0.3);
    let d = sched.decide(Time(0), &[c], &t);
    assert!(d.table.windows_of(&"c".into()).is_empty());
    assert_eq!(d.commands[0].reason, Reason::WaitAtEdge);
    assert!(d.commands[0].speed < 0.3);
}

#[test]
fn non_v2v_preempts_connected_lease_never_the_reverse() {
    let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Single)).unwrap();
    let sched = Scheduler::new(ix.clone(), SchedulerConfig::lab(Policy::Lease)).unwrap();
    let c = car("c", &ix, Approach::South, Turn::Straight, 1.0, 0.3);
    let d = sched.decide(Time(0), std::slice::from_ref(&c), &LeaseTable::new(1));
    let before = d.table.windows_of(&c.id)[0].1;
    let nv = Participant {
        id: "nv".into(),
        kind: ParticipantKind::NonV2v,
        path: ix.find_path(Approach::West, 0, Turn::Straight).unwrap().id,
        s: 1.0,
        speed: 0.3,
        seen_at: None,
        follows: None,
    };
    let d2 = sched.decide(
        Time(100),
        &[
            nv.clone(),
            Participant {
                s: 1.03,
                ..c.clone()
            },
        ],
        &d.table,
    );
    let after = d2.table.windows_of(&c.id)[0].1;
    let nvw = d2.table.windows_of(&nv.id)[0].1;
    assert!(
        after.start >= nvw.end,
        "connected lease moved behind the non-V2V one"
    );
    assert!(after.start > before.start);
    assert!(d2.table.overlaps().is_empty());
}

#[test]
fn a_car_committed_to_a_block_keeps_it_when_a_priority_participant_appears() {
    // Found with a physical car in city-60-hil: a pedestrian seen by another car took the
    // crosswalk the car was already crossing; the car crossed it without a lease.
    let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Single)).unwrap();
    let sched = Scheduler::new(ix.clone(), SchedulerConfig::lab(Policy::Lease)).unwrap();
    let mut t = LeaseTable::new(1);
    t.block_mut(BlockId(0)).insert(Lease {
        committed: true,
        ..lease("x", 0, 2000)
    });
    // Another connected car far out on the east arm perceives a non-V2V car about to enter from the west.
    let y = car("y", &ix, Approach::East, Turn::Straight, 0.1, 0.3);
    let path = ix.find_path(Approach::West, 0, Turn::Straight).unwrap().id;
    let first = sched
        .spans(ParticipantKind::NonV2v, path)
        .iter()
        .map(|b| b.s_enter)
        .fold(f64::INFINITY, f64::min);
    let h = Participant {
        id: "h".into(),
        kind: ParticipantKind::NonV2v,
        path,
        s: first - 0.1,
        speed: 0.3,
        seen_at: None,
        follows: None,
    };
    let d = sched.decide(Time(500), &[y, h], &t);
    assert_eq!(
        d.table.windows_of(&"x".into()),
        vec![(BlockId(0), Window::new(Time(0), Time(2000)))],
        "x keeps the block it is in"
    );
    let hw = d.table.blocks[0]
        .leases
        .iter()
        .find(|l| l.kind == ParticipantKind::NonV2v)
        .map(|l| l.window)
        .expect("h has a window");
    assert!(
        hw.start >= Time(2000),
        "h's window starts once x is out: {hw:?}"
    );
    assert!(d.table.overlaps().is_empty());
}

#[test]
fn a_turning_car_is_given_the_time_its_turn_takes() {
    // At the city crossroads a right turn is driven at 6.51 m/s at most (SUMO's junction
    // lane). A car arriving at 13.89 m/s slows to that before the box and crosses no
    // faster: its windows must cover that crossing, not one at 13.89 m/s.
    let capped = IntersectionSpec::city(BlockLayout::Grid { n: 4 });
    let uncapped = IntersectionSpec {
        right_turn_speed: None,
        left_turn_speed: None,
        ..capped.clone()
    };
    let last_exit = |spec: IntersectionSpec| {
        let ix = Intersection::build(spec).unwrap();
        let sched = Scheduler::new(ix.clone(), SchedulerConfig::city(Policy::Lease)).unwrap();
        let p = car("r", &ix, Approach::South, Turn::Right, 60.0, 13.89);
        let d = sched.decide(
            Time(0),
            std::slice::from_ref(&p),
            &LeaseTable::new(ix.blocks.len()),
        );
        let ws = d.table.windows_of(&p.id);
        assert!(!ws.is_empty());
        let first_start = ws.iter().map(|(_, w)| w.start).min().unwrap();
        let last_end = ws.iter().map(|(_, w)| w.end).max().unwrap();
        (ix, p, first_start, last_end)
    };
    let (ix, p, start, end) = last_exit(capped);
    let (_, _, start_u, end_u) = last_exit(uncapped);
    // The zone's length on this movement, driven at 6.51 m/s after slowing from 13.89.
    let sp = ix.spans(p.path, &SchedulerConfig::city(Policy::Lease).v2v_footprint);
    let zone = sp.iter().map(|b| b.s_exit).fold(0.0, f64::max)
        - sp.iter().map(|b| b.s_enter).fold(f64::INFINITY, f64::min);
    let at_turn_speed = Dur::from_secs_ceil(zone / 6.51);
    assert!(
        end - start >= at_turn_speed,
        "windows span {:?}, the turn takes {at_turn_speed:?}",
        end - start
    );
    assert!(
        end > end_u,
        "the capped turn's windows end later ({end:?}) than at the straight speed ({end_u:?})"
    );
    assert!(start <= start_u, "and start no later");
    // Straight on, nothing changes.
    let s = IntersectionSpec::city(BlockLayout::Grid { n: 4 });
    let ix = Intersection::build(s).unwrap();
    assert!(ix
        .find_path(Approach::South, 0, Turn::Straight)
        .unwrap()
        .v_limit
        .is_infinite());
    assert_eq!(
        ix.find_path(Approach::South, 0, Turn::Right)
            .unwrap()
            .v_limit,
        6.51
    );
}

fn built(spec: IntersectionSpec, cfg: SchedulerConfig) -> (Intersection, Scheduler) {
    let ix = Intersection::build(spec).unwrap();
    let sched = Scheduler::new(ix.clone(), cfg).unwrap();
    (ix, sched)
}

fn city() -> (Intersection, Scheduler) {
    built(
        IntersectionSpec::city(BlockLayout::Grid { n: 4 }),
        SchedulerConfig::city(Policy::Lease),
    )
}

/// The lab mat cut 2 x 2, with the two blocks the south kerb lane crosses (`g0_1`, then
/// `g1_1`, which the east approach crosses too) and a time well into a run.
fn lab_grid() -> (Intersection, Scheduler, BlockId, BlockId, Time) {
    let (ix, sched) = built(
        IntersectionSpec::lab(BlockLayout::Grid { n: 2 }),
        SchedulerConfig::lab(Policy::Lease),
    );
    let (g01, g11) = (
        ix.block_by_name("g0_1").unwrap().id,
        ix.block_by_name("g1_1").unwrap().id,
    );
    (ix, sched, g01, g11, Time(10_000))
}

/// Car `c` from the south, straight on, 0.5 m into its zone at `v`, and its blocks.
fn just_in_zone(ix: &Intersection, sched: &Scheduler, v: f64) -> (Participant, Vec<BlockSpan>) {
    let p0 = car("c", ix, Approach::South, Turn::Straight, 0.0, v);
    let sp = sched.spans(ParticipantKind::V2v, p0.path).to_vec();
    let c = Participant {
        s: sched.zone(ParticipantKind::V2v, p0.path).0 + 0.5,
        ..p0
    };
    (c, sp)
}

/// Car `c` (as [`just_in_zone`]) standing 0.3 m into its first block, before its second.
fn standing_in_first_block(ix: &Intersection, sched: &Scheduler) -> (Participant, Vec<BlockSpan>) {
    let (c0, sp) = just_in_zone(ix, sched, 0.0);
    let c = Participant {
        s: sp[0].s_enter + 0.3,
        ..c0
    };
    assert!(c.s < sp[1].s_enter, "stands in its first block only");
    (c, sp)
}

#[test]
fn a_crossing_car_claims_a_block_ahead_whose_window_opens_after_it_gets_there() {
    // Found in city-60 (seed 4): a car entered the zone with its box windows seconds in the
    // future (the table had changed under it) and, crossing, drove on at the limit into
    // the car that held the block then.
    let (ix, sched) = city();
    let (c, sp) = just_in_zone(&ix, &sched, 5.0);
    let now = Time(100_000);
    let mut t = LeaseTable::new(ix.blocks.len());
    for b in &sp {
        // Blocks it is in or about to reach: held now; the last one only 8 s from now.
        let w = if b.block == sp.last().unwrap().block {
            Window::new(now + Dur::ms(8_000), now + Dur::ms(10_000))
        } else {
            Window::new(now - Dur::ms(500), now + Dur::ms(6_000))
        };
        t.block_mut(b.block).insert(Lease {
            committed: true,
            ..Lease::new(c.id.clone(), ParticipantKind::V2v, w)
        });
    }
    let d = sched.decide(now, std::slice::from_ref(&c), &t);
    let last = sp.last().unwrap().block;
    let w = d
        .table
        .block(last)
        .of(&c.id)
        .map(|l| l.window)
        .expect("still holds its last block");
    // Claimed from the earliest the car can be there (not from now: a block ahead it can
    // reach only later may still be the car ahead's, leaving it).
    let l = sched.config().limits;
    let to_last = sp.last().unwrap().s_enter - c.s;
    let reach = now + Dur((earliest_time(to_last, c.speed, l.accel, l.v_max) * 1000.0) as i64);
    assert!(
        w.start <= reach - sched.config().v2v_margin + Dur(1),
        "the last block is claimed from when the car can be there ({reach:?}): {w:?}"
    );
    assert!(w.start > now, "not from now: {w:?}");
    assert_eq!(d.commands[0].reason, Reason::FollowLease);
    assert!(d.table.overlaps().is_empty());
}

#[test]
fn a_car_displaced_inside_its_braking_distance_brakes_hard_if_that_stops_it() {
    // Found in city-60 (seed 4): a non-V2V car's window pushed a car 6 m from the zone at
    // 27 km/h seconds later; braking normally it entered anyway, at a crawl, long before
    // its windows, into the path of the cars that held them.
    let (ix, sched) = city();
    let path = ix.find_path(Approach::South, 0, Turn::Straight).unwrap().id;
    let first = sched.zone(ParticipantKind::V2v, path).0;
    let at = |d: f64| Participant {
        id: "c".into(),
        kind: ParticipantKind::V2v,
        path,
        s: first - d,
        speed: 13.89,
        seen_at: None,
        follows: None,
    };
    let displaced = |d: f64| {
        let p = at(d);
        let placed = sched.decide(
            Time(0),
            std::slice::from_ref(&p),
            &LeaseTable::new(ix.blocks.len()),
        );
        // Everything moved 10 s later, as a priority window would have pushed it.
        let mut t = LeaseTable::new(ix.blocks.len());
        for (b, w) in placed.table.windows_of(&p.id) {
            t.block_mut(b).insert(Lease::new(
                p.id.clone(),
                ParticipantKind::V2v,
                Window::new(w.start + Dur::ms(10_000), w.end + Dur::ms(10_000)),
            ));
        }
        sched.decide(Time(0), &[p], &t).commands[0].clone()
    };
    // 20 m out at 13.89 m/s: braking at 4.5 m/s^2 takes 21 m, at 9 m/s^2 11 m.
    let c = displaced(20.0);
    assert!(c.emergency && c.speed < 13.89, "{c:?}");
    // 60 m out it stops in time braking normally.
    let c = displaced(60.0);
    assert!(!c.emergency, "{c:?}");
}

#[test]
fn a_car_held_standing_in_a_block_keeps_it_against_a_stale_commitment() {
    // Found in city-60 (seed 6): a car held in the box by a pedestrian could not extend its
    // window on the block it stood in past the next lease, marked committed on that car's
    // approach; that car had since stopped at the line, set off when its window opened and
    // drove into the one still standing there.
    let (ix, sched) = built(
        IntersectionSpec::lab(BlockLayout::Single),
        SchedulerConfig::lab(Policy::Lease),
    );
    let mut t = LeaseTable::new(1);
    t.block_mut(BlockId(0)).insert(lease("x", 0, 1200));
    t.block_mut(BlockId(0)).insert(Lease {
        committed: true,
        ..lease("q", 1200, 2000)
    });
    let x = car("x", &ix, Approach::South, Turn::Straight, 2.0, 0.0);
    let d = sched.decide(Time(1000), &[x], &t);
    let xw = d.table.windows_of(&"x".into())[0].1;
    let qw = d.table.windows_of(&"q".into());
    assert!(
        xw.end > Time(1200),
        "x, standing in the block, keeps it: {xw:?}"
    );
    assert_eq!(qw.len(), 1, "q is postponed, not dropped");
    assert!(qw[0].1.start >= xw.end, "q now starts after x: {qw:?}");
    assert!(d.table.overlaps().is_empty());
}

#[test]
fn a_stopped_participant_gives_way_to_a_car_crossing_even_in_another_cars_decision() {
    // Found in city-60 (seed 5): a connected car held in the box stood 44 s before a block
    // that a stopped non-V2V car's window held; the non-V2V car (SUMO's driver) waited for
    // the connected car. The give-way rule for a participant that stops applied only in the
    // held car's own decision, and that car did not see it; every other agent that did put
    // the window back. Now the table says so: the held car books the block from when the
    // priority window ends, committed.
    let (ix, sched, g01, g11, now) = lab_grid();
    let mut t = LeaseTable::new(ix.blocks.len());
    // `a` is crossing (its window on g0_1 has begun) and waits for g1_1.
    t.block_mut(g01).insert(Lease {
        committed: true,
        ..lease("a", 5_000, 13_000)
    });
    t.block_mut(g11).insert(Lease {
        committed: true,
        ..lease("a", 12_000, 14_000)
    });
    // A non-V2V car stopped at the edge of g1_1, seen by `b`, which is far out.
    let path = ix.find_path(Approach::East, 0, Turn::Straight).unwrap().id;
    let h = Participant {
        id: "h".into(),
        kind: ParticipantKind::NonV2v,
        path,
        s: sched.zone(ParticipantKind::NonV2v, path).0 - 0.05,
        speed: 0.0,
        seen_at: None,
        follows: None,
    };
    let b = car("b", &ix, Approach::West, Turn::Straight, 0.1, 0.3);
    let d = sched.decide(now, &[b, h], &t);
    assert!(
        d.table
            .block(g11)
            .leases
            .iter()
            .all(|l| l.kind == ParticipantKind::V2v),
        "h takes no window on g1_1: {:?}",
        d.table.block(g11)
    );
    assert_eq!(
        d.table.block(g11).of(&"a".into()).map(|l| l.window),
        Some(Window::new(Time(12_000), Time(14_000))),
        "a keeps its booking"
    );
    assert!(d.table.overlaps().is_empty());
}

#[test]
fn a_car_held_in_the_box_books_the_block_it_waits_for() {
    let (ix, sched, g01, g11, now) = lab_grid();
    let mut t = LeaseTable::new(ix.blocks.len());
    t.block_mut(g01).insert(lease("a", 5_000, 13_000));
    // A pedestrian's window holds g1_1 now, for 3 s.
    t.block_mut(g11).insert(Lease::new(
        "p".into(),
        ParticipantKind::Pedestrian,
        Window::new(Time(9_000), Time(13_000)),
    ));
    let path = ix.find_path(Approach::South, 0, Turn::Straight).unwrap().id;
    let g11_enter = sched
        .spans(ParticipantKind::V2v, path)
        .iter()
        .find(|b| b.block == g11)
        .unwrap()
        .s_enter;
    let a = Participant {
        id: "a".into(),
        kind: ParticipantKind::V2v,
        path,
        s: g11_enter - 0.1,
        speed: 0.0,
        seen_at: None,
        follows: None,
    };
    let d = sched.decide(now, &[a], &t);
    assert_eq!(d.commands[0].reason, Reason::Preempted);
    let w = d.table.block(g11).of(&"a".into()).expect("a books g1_1");
    assert!(w.committed && w.window.start >= Time(13_000), "{w:?}");
    assert!(d.table.overlaps().is_empty());
}

#[test]
fn a_pedestrian_on_a_crosswalk_block_ahead_stops_a_car_whose_lease_holds_it() {
    // Found in city-60 (seeds 8 and 12): a car that had its exit crosswalk first kept it
    // (a committed car's block is not taken from it), a pedestrian stepped onto it, and the
    // car drove on at the limit; or, held before the crosswalk, it drove on to clear a box
    // block a car behind it was given, into the pedestrian. Where the pedestrian *is*
    // stops the car, whatever the table says.
    let (ix, sched) = city();
    let (c, sp) = just_in_zone(&ix, &sched, 5.0);
    let now = Time(100_000);
    let mut t = LeaseTable::new(ix.blocks.len());
    hold_committed(
        &mut t,
        &c.id,
        &sp,
        Window::new(now - Dur::ms(500), now + Dur::ms(6_000)),
    );
    let exit = sp.last().unwrap().block;
    assert!(ix.blocks[exit.0 as usize].crosswalk);
    // A pedestrian walking across that exit crosswalk block, in the middle of it.
    let walker = |on: bool| {
        let (path, span) = ix
            .paths
            .iter()
            .filter(|p| p.turn == Turn::Walk)
            .find_map(|p| {
                let s = sched.spans(ParticipantKind::Pedestrian, p.id);
                s.iter().find(|b| b.block == exit).map(|b| (p.id, *b))
            })
            .expect("a walk over the exit crosswalk");
        Participant {
            id: "ped".into(),
            kind: ParticipantKind::Pedestrian,
            path,
            // On it, or at the kerb 2 m before it.
            s: if on {
                0.5 * (span.s_enter + span.s_exit)
            } else {
                (span.s_enter - 2.0).max(0.0)
            },
            speed: 1.2,
            seen_at: None,
            follows: None,
        }
    };
    let d = sched.decide(now, &[c.clone(), walker(true)], &t);
    let cmd = d.commands.iter().find(|x| x.id == c.id).unwrap();
    assert_eq!(cmd.reason, Reason::Preempted, "{cmd:?}");
    // No faster than it can still stop from before the block.
    let room = sp.last().unwrap().s_enter - c.s;
    let brake = SchedulerConfig::city(Policy::Lease).limits.brake;
    assert!(
        cmd.speed <= (2.0 * brake * room).sqrt(),
        "{cmd:?}, {room:.1} m to go"
    );
    assert!(d.table.overlaps().is_empty());
    // Not yet on it: the committed car keeps its block and drives on.
    let d = sched.decide(now, &[c.clone(), walker(false)], &t);
    let cmd = d.commands.iter().find(|x| x.id == c.id).unwrap();
    assert_eq!(cmd.reason, Reason::FollowLease, "{cmd:?}");
}

/// Krauss's safe speed (SUMO's drivers) for a follower `gap` metres behind a leader at
/// `v_leader`, with reaction time `tau` and braking `b`.
fn krauss_safe_speed(tau: f64, b: f64, v_leader: f64, gap: f64) -> f64 {
    -tau * b + ((tau * b).powi(2) + v_leader * v_leader + 2.0 * b * gap).sqrt()
}

#[test]
fn a_car_is_not_booked_to_catch_a_turner_merging_ahead_of_it_in_its_exit() {
    // Found in the demand study (platoons, 800/h, seed 5): a car crossing at the limit
    // was booked onto its exit 0.2 s after a slower right-turner from the side had left
    // it. Its driver braked in the box to keep its gap, overstayed its windows, and
    // stopped in a block a committed car was booked on next, which hit it.
    let (ix, sched) = city();
    let cfg = SchedulerConfig::city(Policy::Lease);
    let f = cfg.exit_follow.expect("checked in the city");
    let straight = car("f", &ix, Approach::East, Turn::Straight, 0.0, 13.89);
    let sp = sched.spans(ParticipantKind::V2v, straight.path).to_vec();
    let (exit, before) = (sp[sp.len() - 1].block, sp[sp.len() - 2].block);
    // A turn from another approach into the same exit lane, through the same block last
    // but one of the straight path.
    let turn = ix
        .paths
        .iter()
        .filter(|p| p.turn == Turn::Right || p.turn == Turn::Left)
        .find(|p| {
            let s = sched.spans(ParticipantKind::V2v, p.id);
            s.last().is_some_and(|b| b.block == exit) && s.iter().any(|b| b.block == before)
        })
        .expect("a turn into the same exit");
    let at = |id: &str, path: PathId, d: f64| Participant {
        id: id.into(),
        kind: ParticipantKind::V2v,
        path,
        s: sched.zone(ParticipantKind::V2v, path).0 - d,
        speed: 13.89,
        seen_at: None,
        follows: None,
    };
    let now = Time(100_000);
    let booked = |sched: &Scheduler| {
        let empty = LeaseTable::new(ix.blocks.len());
        let t = sched.decide(now, &[at("l", turn.id, 30.0)], &empty).table;
        let t = sched.decide(now, &[at("f", straight.path, 40.0)], &t).table;
        let on_exit = |id: &str| t.block(exit).of(&id.into()).map(|l| l.window).unwrap();
        assert!(t.overlaps().is_empty());
        (on_exit("l"), on_exit("f"))
    };
    // The follower's speed as it leaves the exit block, at the earliest it can, against
    // Krauss's safe speed behind the turner: leaving at the latest, at the speed of a car
    // that came as early and left as late as its window allows, then picking up speed.
    let kept = |(l, fw): (Window, Window)| {
        assert!(l.start < fw.start, "the turner goes first: {l:?} {fw:?}");
        let m = cfg.v2v_margin.secs();
        let span = sp[sp.len() - 1].s_exit - sp[sp.len() - 1].s_enter;
        let lim = cfg.limits;
        let v_l = (span / ((l.end - l.start).secs() - 2.0 * m)).min(lim.v_max);
        let dt = ((fw.start - l.end).secs() + 2.0 * m + span / lim.v_max).max(0.0);
        let a = lim.accel * cfg.crossing_accel_factor;
        let t_acc = ((lim.v_max - v_l) / a).min(dt);
        let x = v_l * t_acc + 0.5 * a * t_acc * t_acc + (dt - t_acc) * lim.v_max;
        let gap = x - 5.0 - f.min_gap;
        let v = (v_l + a * dt).min(lim.v_max);
        krauss_safe_speed(f.tau.secs(), lim.brake, v, gap) >= lim.v_max - 0.05
    };
    assert!(
        kept(booked(&sched)),
        "booked to keep its gap: {:?}",
        booked(&sched)
    );
    // Without the check it is booked right behind the turner, and would brake.
    let (_, unchecked) = built(
        IntersectionSpec::city(BlockLayout::Grid { n: 4 }),
        SchedulerConfig {
            exit_follow: None,
            ..SchedulerConfig::city(Policy::Lease)
        },
    );
    assert!(!kept(booked(&unchecked)), "{:?}", booked(&unchecked));
}

#[test]
fn a_car_refused_a_block_holds_until_the_refusing_lease_ends_not_the_last_lease_there() {
    // Found in city-60 (seed 1): a crossing car refused a block by a committed car held the
    // blocks before it until the end of *every* lease on that block, including those of
    // cars its own hold had postponed there; each step pushed them, and the hold, further
    // (9 s a step), and a car at the line waited 250 s.
    let (ix, sched) = city();
    let (c, sp) = just_in_zone(&ix, &sched, 3.0);
    let now = Time(100_000);
    let refused = sp[3].block;
    let mut t = LeaseTable::new(ix.blocks.len());
    for b in sp.iter().filter(|b| b.block != refused) {
        t.block_mut(b.block).insert(Lease {
            committed: true,
            ..Lease::new(
                c.id.clone(),
                ParticipantKind::V2v,
                Window::new(now - Dur::ms(500), now + Dur::ms(1_000)),
            )
        });
    }
    // A committed car holds the block now; another car is booked there much later.
    t.block_mut(refused).insert(Lease {
        committed: true,
        ..lease("other", now.0 - 1_000, now.0 + 2_000)
    });
    t.block_mut(refused)
        .insert(lease("late", now.0 + 100_000, now.0 + 102_000));
    let d = sched.decide(now, std::slice::from_ref(&c), &t);
    let cmd = &d.commands[0];
    assert_eq!(cmd.reason, Reason::Preempted, "{cmd:?}");
    let latest = d
        .table
        .windows_of(&c.id)
        .iter()
        .map(|(_, w)| w.end)
        .max()
        .unwrap();
    assert!(
        latest < now + Dur::ms(20_000),
        "held until {:.1} s, the refusing lease ends at {:.1} s",
        latest.secs(),
        (now + Dur::ms(2_000)).secs()
    );
    assert!(d.table.overlaps().is_empty());
}

#[test]
fn a_non_v2v_car_standing_in_a_block_holds_it_against_a_car_at_the_line() {
    // Found in city-60 (seed 6): a non-V2V car stopped in the box to turn left; a standing
    // participant only got its blocks up to the next connected lease, so the car waiting
    // at the line was given them, drove in, and hit it.
    let (ix, sched) = city();
    let nv_path = ix.find_path(Approach::South, 1, Turn::Left).unwrap().id;
    let c_path = ix.find_path(Approach::South, 1, Turn::Straight).unwrap().id;
    let c_spans = sched.spans(ParticipantKind::V2v, c_path).to_vec();
    let shared = *sched
        .spans(ParticipantKind::NonV2v, nv_path)
        .iter()
        .find(|b| {
            !ix.blocks[b.block.0 as usize].crosswalk && c_spans.iter().any(|x| x.block == b.block)
        })
        .expect("a box block both paths cross");
    let now = Time(100_000);
    let c = Participant {
        id: "c".into(),
        kind: ParticipantKind::V2v,
        path: c_path,
        s: sched.zone(ParticipantKind::V2v, c_path).0 - 1.0,
        speed: 0.0,
        seen_at: None,
        follows: None,
    };
    let mut t = LeaseTable::new(ix.blocks.len());
    for b in &c_spans {
        t.block_mut(b.block).insert(Lease::new(
            c.id.clone(),
            ParticipantKind::V2v,
            Window::new(now + Dur::ms(1_000), now + Dur::ms(5_000)),
        ));
    }
    let nv = |s: f64| Participant {
        id: "nv".into(),
        kind: ParticipantKind::NonV2v,
        path: nv_path,
        s,
        speed: 0.0,
        seen_at: None,
        follows: None,
    };
    // Standing in the shared block: it holds it from now, and the car's lease there, if
    // it keeps one, starts after.
    let d = sched.decide(
        now,
        &[c.clone(), nv(0.5 * (shared.s_enter + shared.s_exit))],
        &t,
    );
    let bl = d.table.block(shared.block);
    let held = bl
        .of(&"nv".into())
        .map(|l| l.window)
        .expect("the standing car holds the block it stands in");
    // Its full hold, not just until the car's lease began (1 s from now).
    let hold = SchedulerConfig::city(Policy::Lease).stationary_hold;
    assert!(held.start <= now && held.end >= now + hold, "{held:?}");
    if let Some(l) = bl.of(&c.id) {
        assert!(l.window.start >= held.end, "{:?} vs {held:?}", l.window);
    }
    assert!(d.table.overlaps().is_empty());
    // Standing before the box (waiting at its line): it gives way to the booked car.
    let d = sched.decide(now, &[c.clone(), nv(shared.s_enter - 8.0)], &t);
    let bl = d.table.block(shared.block);
    let cw = bl
        .of(&c.id)
        .map(|l| l.window)
        .expect("the car keeps the block");
    if let Some(l) = bl.of(&"nv".into()) {
        assert!(l.window.end <= cw.start, "{:?} vs {cw:?}", l.window);
    }
    assert!(d.table.overlaps().is_empty());
}

#[test]
fn a_car_back_from_lost_takes_over_its_stand_ins_blocks_and_still_yields_ahead() {
    // Found in the HIL agent-restart run: while a physical car's agent was down, the
    // co-simulation's stand-in for it (a stopped obstacle, with priority) held the block
    // it stood in, and the car's own lease there ran out. The restarted agent then
    // yielded to its own stand-in: inside the block, it "cleared" it at full speed, into
    // the next block while a non-V2V car had it (a collision). Handed over, the block is
    // the car's again and it waits at the next one.
    let (ix, sched) = city();
    let (c, sp) = standing_in_first_block(&ix, &sched);
    let now = Time(100_000);
    let stand_in = format!("lost:{}~{}", c.id, ix.paths[c.path.0 as usize].name);
    let prio = |owner: &str, kind, s: i64, e: i64| {
        Lease::new(owner.into(), kind, Window::new(Time(s), Time(e)))
    };
    let mut t = LeaseTable::new(ix.blocks.len());
    // Its own lease on the block it stands in ended as the stand-in's began.
    t.block_mut(sp[0].block).insert(Lease {
        committed: true,
        ..lease(&c.id.0, now.0 - 4_000, now.0)
    });
    t.block_mut(sp[0].block).insert(prio(
        &stand_in,
        ParticipantKind::Obstacle,
        now.0,
        now.0 + 3_000,
    ));
    // The stand-in also held the next block; a non-V2V car drives through it now.
    t.block_mut(sp[1].block).insert(prio(
        &stand_in,
        ParticipantKind::Obstacle,
        now.0 - 2_000,
        now.0 - 500,
    ));
    t.block_mut(sp[1].block).insert(prio(
        "nv",
        ParticipantKind::NonV2v,
        now.0 - 500,
        now.0 + 2_500,
    ));
    // With the stand-in in place, the car "cleared" its block at full speed (before the
    // hand-over existed); it no longer does even then, since the block ahead is a priority
    // participant's now (the rule of seed 22).
    let d = sched.decide(now, std::slice::from_ref(&c), &t);
    assert_eq!(
        d.commands[0].reason,
        Reason::Preempted,
        "{:?}",
        d.commands[0]
    );
    // Handed over: its block again, committed, from its old lease through the stand-in's.
    let prefix = format!("lost:{}~", c.id);
    assert!(t.hand_over(&prefix, &c.id, &[sp[0].block], now));
    let own = t.block(sp[0].block).of(&c.id).expect("its block again");
    assert!(own.committed);
    assert_eq!(
        own.window,
        Window::new(now - Dur::ms(4_000), now + Dur::ms(3_000))
    );
    assert!(t.owners().iter().all(|(o, _)| !o.0.starts_with(&prefix)));
    assert!(
        t.block(sp[1].block).of(&"nv".into()).is_some(),
        "the others' stay"
    );
    let d = sched.decide(now, std::slice::from_ref(&c), &t);
    // (Held: it creeps on to stop before the next block, no faster than it can stop.)
    assert_eq!(
        d.commands[0].reason,
        Reason::Preempted,
        "{:?}",
        d.commands[0]
    );
    assert!(d.table.block(sp[0].block).of(&c.id).is_some());
    assert!(d.table.overlaps().is_empty());
}

#[test]
fn a_hand_over_keeps_the_window_holding_now_and_no_one_elses() {
    let b = BlockId(0);
    let me = ParticipantId::from("qcar1");
    let stand = |s: i64, e: i64| {
        Lease::new(
            "lost:qcar1~s_1_straight".into(),
            ParticipantKind::Obstacle,
            Window::new(Time(s), Time(e)),
        )
    };
    let mut t = LeaseTable::new(2);
    // Its own lease later, apart from the stand-in's (someone between them).
    t.block_mut(b).insert(stand(1_000, 3_000));
    t.block_mut(b).insert(lease("other", 3_000, 4_000));
    t.block_mut(b).insert(lease("qcar1", 4_000, 6_000));
    // A car whose name starts the same is not the stand-in's.
    t.block_mut(BlockId(1)).insert(Lease::new(
        "lost:qcar10~s_1_straight".into(),
        ParticipantKind::Obstacle,
        Window::new(Time(0), Time(9_000)),
    ));
    assert!(t.hand_over("lost:qcar1~", &me, &[b, BlockId(1)], Time(2_000)));
    let own = t.block(b).of(&me).unwrap();
    assert_eq!(own.window, Window::new(Time(1_000), Time(3_000)));
    assert!(own.committed && own.kind == ParticipantKind::V2v);
    assert!(t.block(b).of(&"other".into()).is_some());
    assert_eq!(
        t.block(BlockId(1)).leases.len(),
        1,
        "qcar10's stand-in stays"
    );
    assert!(t.overlaps().is_empty());
    // Nothing of its stand-in's left: nothing to do.
    assert!(!t.hand_over("lost:qcar1~", &me, &[b], Time(2_000)));
}

#[test]
fn a_car_that_cannot_clear_a_block_before_a_priority_window_opens_stops_before_it() {
    // Found in the HIL agent-restart run: the restarted car stood at the edge of the box,
    // its next block free for 1 s and then a non-V2V car's. It claimed the block up to
    // that window, rolled in aiming to stop before the block after, and stood in the
    // non-V2V car's way when it came (a collision). It must stay out of it.
    let (ix, sched) = city();
    let (start, sp) = standing_in_first_block(&ix, &sched);
    let now = Time(100_000);
    let cfg = SchedulerConfig::city(Policy::Lease);
    let (dt, l) = (cfg.control_period.secs(), cfg.limits);
    // The non-V2V car's window on the next block opens in `opens` ms.
    for opens in (500..=3_000).step_by(250) {
        let mut c = start.clone();
        let mut t = LeaseTable::new(ix.blocks.len());
        for b in sp.iter().filter(|b| b.block != sp[1].block) {
            t.block_mut(b.block).insert(Lease {
                committed: b.block == sp[0].block,
                ..lease(&c.id.0, now.0 - 1_000, now.0 + 8_000)
            });
        }
        let nv = Window::new(now + Dur::ms(opens), now + Dur::ms(opens + 3_000));
        t.block_mut(sp[1].block)
            .insert(Lease::new("nv".into(), ParticipantKind::NonV2v, nv));
        // Closed loop at 10 Hz until the window has closed, each command applied a period
        // late (the loop's latency) at the service brake: the car is never in the block
        // while the non-V2V car may be.
        let mut at = now;
        let mut cmd = 0.0;
        while at < nv.end {
            let d = sched.decide(at, std::slice::from_ref(&c), &t);
            t = d.table;
            let v = if cmd > c.speed {
                (c.speed + l.accel * dt).min(cmd)
            } else {
                (c.speed - l.brake * dt).max(cmd).max(0.0)
            };
            cmd = d.commands[0].speed;
            c.s += 0.5 * (c.speed + v) * dt;
            c.speed = v;
            at = at + cfg.control_period;
            // In it and still there when the window opens: in the non-V2V car's way.
            let out_by_window = c.s > sp[1].s_exit;
            assert!(
                c.s <= sp[1].s_enter || at < nv.start || out_by_window,
                "window opening at +{opens} ms: in the block at {:.1} s (s {:.2}, block {:.2}..{:.2})",
                at.secs(),
                c.s,
                sp[1].s_enter,
                sp[1].s_exit
            );
            assert!(t.overlaps().is_empty());
        }
    }
}

#[test]
fn a_car_in_a_block_a_priority_window_has_taken_stays_rather_than_clear_into_a_committed_car() {
    // Found in city-60 (seed 28): a car held in the box (the block ahead was a committed
    // car's) stood in a block whose window ran out under a non-V2V car's priority window.
    // "Clearing" that block at full speed, it drove into the committed car ahead. Standing
    // in the junction it is in the non-V2V driver's sight; the car ahead is a sure hit.
    let (ix, sched) = city();
    let (c, sp) = standing_in_first_block(&ix, &sched);
    let now = Time(100_000);
    let mut t = LeaseTable::new(ix.blocks.len());
    // The block it stands in: a non-V2V car's now (its own window there has ended).
    t.block_mut(sp[0].block).insert(Lease::new(
        "nv".into(),
        ParticipantKind::NonV2v,
        Window::new(now - Dur::ms(200), now + Dur::ms(3_000)),
    ));
    // The block ahead: a committed car crossing it now.
    t.block_mut(sp[1].block).insert(Lease {
        committed: true,
        ..lease("k", now.0 - 500, now.0 + 3_000)
    });
    let d = sched.decide(now, std::slice::from_ref(&c), &t);
    assert_eq!(
        d.commands[0].reason,
        Reason::Preempted,
        "{:?}",
        d.commands[0]
    );
    // It creeps no further than it can stop before the block ahead.
    let l = SchedulerConfig::city(Policy::Lease).limits;
    let room = sp[1].s_enter - c.s;
    assert!(
        d.commands[0].speed <= (2.0 * l.brake * room).sqrt(),
        "{:?} with {room:.2} m to the block ahead",
        d.commands[0]
    );
    assert!(d.table.overlaps().is_empty());
}

#[test]
fn a_crossing_car_whose_claim_on_a_block_ahead_is_refused_stops_before_it() {
    // Found in city-60 at 450 vehicles/h (seed 3): a car just into the zone had its windows
    // on blocks ahead postponed 15 s by a car standing in the box, which held them now. Its
    // claim from now was refused, and driven at the limit it went into the standing car.
    let (ix, sched) = city();
    let (c, sp) = just_in_zone(&ix, &sched, 2.0);
    let now = Time(100_000);
    let mut t = LeaseTable::new(ix.blocks.len());
    let ahead = sp[1].block;
    for b in &sp {
        let w = if b.block == ahead {
            Window::new(now + Dur::ms(15_000), now + Dur::ms(17_000))
        } else {
            Window::new(now - Dur::ms(500), now + Dur::ms(19_000))
        };
        t.block_mut(b.block)
            .insert(Lease::new(c.id.clone(), ParticipantKind::V2v, w));
    }
    // The car standing in the block ahead, committed, there until 4 s from now.
    t.block_mut(ahead).insert(Lease {
        committed: true,
        ..lease("k", now.0 - 3_000, now.0 + 4_000)
    });
    let d = sched.decide(now, std::slice::from_ref(&c), &t);
    assert_eq!(
        d.commands[0].reason,
        Reason::Preempted,
        "{:?}",
        d.commands[0]
    );
    let l = SchedulerConfig::city(Policy::Lease).limits;
    let room = sp[1].s_enter - c.s;
    assert!(
        d.commands[0].speed <= (2.0 * l.brake * room).sqrt(),
        "{:?} with {room:.2} m to the block ahead",
        d.commands[0]
    );
    assert!(d.table.overlaps().is_empty());
}

#[test]
fn a_car_standing_in_the_stop_buffer_rebooks_a_lease_cut_short_rather_than_roll_in() {
    // Found in city-60 (seed 21, 229 s): a car crept to its line as its window opened,
    // stood inside the stop buffer, and counted as "cannot stop" (the buffer was part of
    // its stopping distance). So it kept a lease out of which a non-V2V car had just taken
    // two box blocks, rolled in, and stood in that car's way.
    let (ix, sched) = city();
    let (c0, sp) = just_in_zone(&ix, &sched, 0.0);
    let c = Participant {
        s: sp[0].s_enter - 0.2,
        ..c0
    };
    let now = Time(100_000);
    let mut t = LeaseTable::new(ix.blocks.len());
    let taken = sp[2].block;
    for b in sp.iter().filter(|b| b.block != taken) {
        let w = Window::new(now - Dur::ms(300), now + Dur::ms(9_000));
        t.block_mut(b.block)
            .insert(Lease::new(c.id.clone(), ParticipantKind::V2v, w));
    }
    // Someone else's priority window on the block taken out of its lease, for 4 s from now.
    t.block_mut(taken).insert(Lease::new(
        ParticipantId("x".into()),
        ParticipantKind::NonV2v,
        Window::new(now, now + Dur::ms(4_000)),
    ));
    let d = sched.decide(now, std::slice::from_ref(&c), &t);
    let mine = d.table.windows_of(&c.id);
    assert!(
        sp.iter().all(|b| mine.iter().any(|(x, _)| *x == b.block)),
        "it holds every block of its path again: {mine:?}"
    );
    let first = mine.iter().map(|(_, w)| w.start).min().unwrap();
    assert!(
        first > now + Dur::ms(2_000),
        "its lease moved after x's: {mine:?}"
    );
    let step = SchedulerConfig::city(Policy::Lease).control_period.secs();
    assert!(
        d.commands[0].speed * step < sp[0].s_enter - c.s,
        "it stays out of its zone: {:?}",
        d.commands[0]
    );
    assert!(d.table.overlaps().is_empty());
}

#[test]
fn a_car_held_in_the_box_does_not_clear_its_block_into_a_priority_block_ahead() {
    // Found in city-60 (seed 22, 210.7 s): a car stood in the box 0.57 m before its next
    // block when a non-V2V car was predicted through both. Clearing the block it stood in,
    // it drove at the limit into the block ahead, and into the connected car booked there
    // right after the non-V2V car.
    let (ix, sched) = city();
    let (c, sp) = standing_in_first_block(&ix, &sched);
    let now = Time(100_000);
    let mut t = LeaseTable::new(ix.blocks.len());
    for b in &sp {
        t.block_mut(b.block).insert(Lease::new(
            c.id.clone(),
            ParticipantKind::V2v,
            Window::new(now - Dur::ms(3_000), now + Dur::ms(500)),
        ));
    }
    for b in [sp[0].block, sp[1].block] {
        let bl = t.block_mut(b);
        bl.remove(&c.id);
        bl.insert(Lease::new(
            ParticipantId("x".into()),
            ParticipantKind::NonV2v,
            Window::new(now - Dur::ms(100), now + Dur::ms(1_500)),
        ));
    }
    let d = sched.decide(now, std::slice::from_ref(&c), &t);
    let step = SchedulerConfig::city(Policy::Lease).control_period.secs();
    assert_eq!(
        d.commands[0].reason,
        Reason::Preempted,
        "{:?}",
        d.commands[0]
    );
    assert!(
        c.s + d.commands[0].speed * step < sp[1].s_enter,
        "it stays out of the block ahead: {:?}",
        d.commands[0]
    );
    assert!(d.table.overlaps().is_empty());
}

#[test]
fn a_car_crept_a_hair_over_its_line_is_still_at_the_line() {
    // Found in city-60 (seed 8, 240.6 s): a car creeping at 4 mm/s as its first window
    // opened was counted in its zone by a hair. As a car standing in the zone it claimed
    // every block of its path from now, and a non-V2V car standing at the box lost its
    // priority there to it; the car drove through at the limit as that car moved off.
    let (ix, sched) = city();
    let (c0, sp) = just_in_zone(&ix, &sched, 0.004);
    let c = Participant {
        s: sp[0].s_enter + 0.001,
        ..c0
    };
    let now = Time(100_000);
    let mut t = LeaseTable::new(ix.blocks.len());
    for (i, b) in sp.iter().enumerate() {
        let w = if i == 0 {
            Window::new(now - Dur::ms(300), now + Dur::ms(5_000))
        } else {
            Window::new(now + Dur::ms(2_000), now + Dur::ms(6_000))
        };
        t.block_mut(b.block)
            .insert(Lease::new(c.id.clone(), ParticipantKind::V2v, w));
    }
    assert_eq!(sched.phase(&c), Phase::Planning);
    let d = sched.decide(now, std::slice::from_ref(&c), &t);
    assert_eq!(d.commands[0].phase, Phase::Planning, "{:?}", d.commands[0]);
    let mine = d.table.windows_of(&c.id);
    assert!(
        mine.iter()
            .filter(|(b, _)| *b != sp[0].block)
            .all(|(_, w)| w.start >= now + Dur::ms(1_500)),
        "its box windows were not claimed from now: {mine:?}"
    );
    // Past the line by more than the tolerance it is crossing.
    let inside = Participant {
        s: sp[0].s_enter + 0.2,
        ..c.clone()
    };
    assert_eq!(sched.phase(&inside), Phase::Crossing);
}

#[test]
fn on_the_mat_a_car_over_its_line_by_a_hair_is_crossing() {
    // The lab default has no line tolerance: a QCar that overshot its stop point (a
    // physical car behind a lossy link does) holds its blocks from the moment it is over.
    let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Grid { n: 2 })).unwrap();
    let sched = Scheduler::new(ix.clone(), SchedulerConfig::lab(Policy::Lease)).unwrap();
    assert_eq!(sched.config().line_tolerance, 0.0);
    let path = ix.paths.iter().find(|p| p.turn == Turn::Straight).unwrap();
    let first = sched.zone(ParticipantKind::V2v, path.id).0;
    let c = Participant {
        id: ParticipantId::from("q"),
        kind: ParticipantKind::V2v,
        path: path.id,
        s: first + 0.0005,
        speed: 0.0,
        seen_at: None,
        follows: None,
    };
    assert_eq!(sched.phase(&c), Phase::Crossing);
    let before = Participant {
        s: first - 0.0005,
        ..c
    };
    assert_eq!(sched.phase(&before), Phase::Planning);
}

/// A lease's document keeps its flat shape (what the etcd lease table holds and what other
/// tools read): owner, kind, start, end, and `committed` only when set; it reads back the
/// same, and an unknown field is ignored.
#[test]
fn a_lease_document_is_flat_and_reads_back() {
    let mut l = Lease::new(
        "v2v.e1".into(),
        ParticipantKind::V2v,
        Window::new(Time(1200), Time(3400)),
    );
    assert_eq!(
        serde_json::to_string(&l).unwrap(),
        r#"{"owner":"v2v.e1","kind":"v2v","start":1200,"end":3400}"#
    );
    l.committed = true;
    let doc = serde_json::to_string(&l).unwrap();
    assert_eq!(
        doc,
        r#"{"owner":"v2v.e1","kind":"v2v","start":1200,"end":3400,"committed":true}"#
    );
    assert_eq!(serde_json::from_str::<Lease>(&doc).unwrap(), l);
    let extra = r#"{"owner":"p1","kind":"pedestrian","start":5,"end":9,"note":"x"}"#;
    let p: Lease = serde_json::from_str(extra).unwrap();
    assert_eq!(
        (p.window.start, p.window.end, p.committed),
        (Time(5), Time(9), false)
    );
    let missing = serde_json::from_str::<Lease>(r#"{"owner":"p1","kind":"pedestrian","start":5}"#);
    assert!(missing.unwrap_err().to_string().contains("end"));
}

#[test]
fn a_crossing_car_a_few_milliseconds_short_on_a_block_ahead_drives_on_not_brakes() {
    // Found in city-60 (seed 10), once emergency stops were braked at the car's limit: a
    // car crossing at 11 m/s was 28 ms short on a block ahead (a committed car's lease came
    // next), braked, and so overstayed the blocks it was in by seconds, into a car that
    // crossed them next. Both windows are padded by a margin: a shortfall under half of it
    // is driven through; one over it still stops the car.
    let (ix, sched) = city();
    let cfg = SchedulerConfig::city(Policy::Lease);
    let v = 10.0;
    let (c, sp) = just_in_zone(&ix, &sched, v);
    let now = Time(100_000);
    // A block ahead that it can still stop before, braking as hard as it can.
    let ahead = *sp
        .iter()
        .find(|b| b.s_enter - c.s > 1.5 * v * v / (2.0 * cfg.limits.emergency_brake))
        .expect("a block beyond its stopping distance");
    // When it is out of that block at the scheduler's crossing estimate.
    let cap = cfg.limits.v_max.min(ix.paths[c.path.0 as usize].v_limit);
    let a = cfg.limits.accel * cfg.crossing_accel_factor;
    let out_by = now + Dur::from_secs_ceil(earliest_time(ahead.s_exit - c.s, v, a, cap));
    let decide_short_by = |short: Dur| {
        let end = Time(out_by.0 - short.0);
        let mut t = LeaseTable::new(ix.blocks.len());
        for b in &sp {
            let w = if b.block == ahead.block {
                Window::new(now - Dur::ms(500), end)
            } else {
                Window::new(now - Dur::ms(500), now + Dur::ms(6_000))
            };
            t.block_mut(b.block)
                .insert(Lease::new(c.id.clone(), ParticipantKind::V2v, w));
        }
        // The next car on that block, committed: the extension is refused.
        t.block_mut(ahead.block).insert(Lease {
            committed: true,
            ..lease("k", end.0, end.0 + 3_000)
        });
        sched.decide(now, std::slice::from_ref(&c), &t)
    };
    let within = decide_short_by(Dur(cfg.v2v_margin.0 / 4));
    assert_eq!(
        within.commands[0].reason,
        Reason::FollowLease,
        "{:?}",
        within.commands[0]
    );
    assert!(within.table.overlaps().is_empty());
    let over = decide_short_by(Dur(cfg.v2v_margin.0));
    assert_eq!(
        over.commands[0].reason,
        Reason::Preempted,
        "{:?}",
        over.commands[0]
    );
    assert!(over.table.overlaps().is_empty());
}

/// Car `c` from the south, straight on, 0.5 m into its zone at 8 m/s and braking: `x` is
/// the first block beyond its stopping distance (plus 2 m), where car `k`, committed,
/// stands for 4 s more, so `c` stops before it, its front at `stop_s`.
struct BrakingInTheBox {
    c: Participant,
    sp: Vec<BlockSpan>,
    now: Time,
    x: BlockSpan,
    stop_s: f64,
}

fn braking_in_the_box(ix: &Intersection, sched: &Scheduler) -> BrakingInTheBox {
    let cfg = sched.config();
    let v = 8.0;
    let (c, sp) = just_in_zone(ix, sched, v);
    let stop = v * v / (2.0 * cfg.limits.emergency_brake);
    let x = *sp
        .iter()
        .find(|b| b.s_enter - c.s > stop + 2.0)
        .expect("a block beyond its stopping distance");
    let stop_s = x.s_enter - cfg.stop_buffer;
    BrakingInTheBox {
        c,
        sp,
        now: Time(100_000),
        x,
        stop_s,
    }
}

impl BrakingInTheBox {
    /// The table: `c` holds its blocks but `x` from 0.5 s ago for 3 s, committed; `k` holds `x`.
    fn table(&self, n_blocks: usize) -> LeaseTable {
        let (c, now) = (&self.c, self.now);
        let mut t = LeaseTable::new(n_blocks);
        hold_committed(
            &mut t,
            &c.id,
            self.sp.iter().filter(|b| b.block != self.x.block),
            Window::new(now - Dur::ms(500), now + Dur::ms(3_000)),
        );
        t.block_mut(self.x.block).insert(Lease {
            committed: true,
            ..lease("k", now.0 - 2_000, now.0 + 4_000)
        });
        t
    }
}

#[test]
fn a_car_braking_to_a_stop_in_the_box_holds_the_blocks_it_will_stand_in() {
    // Found in city-60 (seed 19), once emergency stops were braked at the car's limit: a
    // car braking in the box stopped on blocks whose hold a car committed at its line had
    // refused; that car then drove off into it. The hold of a block it will stand in comes
    // before a committed car that has not begun to cross (it is postponed), not before one
    // already crossing (moved, two cars braking in the box took each other's next blocks
    // and waited for each other for good).
    let (ix, sched) = city();
    let setup = braking_in_the_box(&ix, &sched);
    let (c, sp, now, x, stop_s) = (&setup.c, &setup.sp, setup.now, setup.x, setup.stop_s);
    // A block it is not in yet and will still be in once stopped before `x`.
    let y = *sp
        .iter()
        .find(|b| {
            b.block != x.block && b.s_enter > c.s && b.s_enter < x.s_enter && b.s_exit > stop_s
        })
        .expect("a block it will stand in");
    let other = ix
        .blocks
        .iter()
        .map(|b| b.id)
        .find(|id| sp.iter().all(|b| b.block != *id))
        .expect("a block off its path");
    let decide = |m_crossing: bool| {
        let mut t = setup.table(ix.blocks.len());
        // Car m holds `y` next, committed (too close to stop at its line) ...
        t.block_mut(y.block).insert(Lease {
            committed: true,
            ..lease("m", now.0 + 3_000, now.0 + 5_000)
        });
        if m_crossing {
            // ... or already crossing: its lease has begun on a block of its own.
            t.block_mut(other).insert(Lease {
                committed: true,
                ..lease("m", now.0 - 1_000, now.0 + 3_000)
            });
        }
        sched.decide(now, std::slice::from_ref(c), &t)
    };
    let m = ParticipantId("m".into());
    let d = decide(false);
    assert_eq!(
        d.commands[0].reason,
        Reason::Preempted,
        "{:?}",
        d.commands[0]
    );
    let held = d
        .table
        .block(y.block)
        .of(&c.id)
        .expect("still holds y")
        .window;
    assert!(
        held.end > now + Dur::ms(4_000),
        "held past k's lease: {held:?}"
    );
    let moved = d.table.block(y.block).of(&m).map(|l| l.window);
    assert!(
        moved.is_none_or(|w| w.start >= held.end),
        "m postponed: {moved:?}"
    );
    assert!(d.table.overlaps().is_empty());
    let d = decide(true);
    assert_eq!(
        d.commands[0].reason,
        Reason::Preempted,
        "{:?}",
        d.commands[0]
    );
    let kept = d.table.block(y.block).of(&m).expect("m keeps y").window;
    assert_eq!(
        kept.start,
        now + Dur::ms(3_000),
        "crossing m keeps its lease"
    );
    assert!(d.table.overlaps().is_empty());
}

#[test]
fn a_car_braking_to_a_stop_holds_only_the_blocks_up_to_where_it_will_stand() {
    // Found in city-60 (seed 27), once emergency stops were braked at the car's limit: a
    // car held before a block also held the block before it, which it had not entered and
    // would not (it was in its stop buffer), and a car held facing it needed that block;
    // each waited for the other for the rest of the run. A block beyond where the car
    // will stand keeps the window it has.
    let (ix, sched) = city();
    let cfg = SchedulerConfig::city(Policy::Lease);
    let v = 10.0;
    // A left turn: its blocks are close together.
    let c0 = Participant {
        path: (0..2)
            .find_map(|lane| ix.find_path(Approach::South, lane, Turn::Left))
            .expect("a left turn from the south")
            .id,
        ..car("c", &ix, Approach::South, Turn::Straight, 0.0, v)
    };
    let sp = sched.spans(ParticipantKind::V2v, c0.path).to_vec();
    let first = sched.zone(ParticipantKind::V2v, c0.path).0;
    let tp = cfg.control_period.secs();
    // Where braking as hard as it can from here stops it, measured from where it is.
    let reach = v * tp + v * v / (2.0 * cfg.limits.emergency_brake);
    // Two blocks: `z`, beyond where it will stand, and `x`, just after, that it must not enter.
    let mut by_entry = sp.clone();
    by_entry.sort_by(|a, b| a.s_enter.total_cmp(&b.s_enter));
    let (z, x) = by_entry
        .windows(2)
        .map(|w| (w[0], w[1]))
        .find(|(z, x)| {
            (0.2..2.0).contains(&(x.s_enter - z.s_enter))
                && z.s_enter - reach - 0.1 > first + 2.0 * cfg.line_tolerance
        })
        .expect("two blocks past its stopping distance from inside the zone");
    let c = Participant {
        s: z.s_enter - reach - 0.1,
        ..c0
    };
    let now = Time(100_000);
    let mut t = LeaseTable::new(ix.blocks.len());
    hold_committed(
        &mut t,
        &c.id,
        sp.iter().filter(|b| b.block != x.block),
        Window::new(now - Dur::ms(500), now + Dur::ms(3_000)),
    );
    // A car stands in `x`, committed, for 4 s more: the car stops before it.
    t.block_mut(x.block).insert(Lease {
        committed: true,
        ..lease("k", now.0 - 2_000, now.0 + 4_000)
    });
    let d = sched.decide(now, std::slice::from_ref(&c), &t);
    assert_eq!(
        d.commands[0].reason,
        Reason::Preempted,
        "{:?}",
        d.commands[0]
    );
    assert!(d.commands[0].emergency, "{:?}", d.commands[0]);
    // The blocks it is in are held past k's lease; `z`, beyond its stop, is not.
    let inside = sp
        .iter()
        .find(|b| b.s_enter <= c.s && c.s < b.s_exit)
        .unwrap();
    let held = d.table.block(inside.block).of(&c.id).unwrap().window;
    assert!(held.end > now + Dur::ms(4_000), "{held:?}");
    let beyond = d.table.block(z.block).of(&c.id).unwrap().window;
    assert_eq!(beyond.end, now + Dur::ms(3_000), "{beyond:?}");
    assert!(d.table.overlaps().is_empty());
}

/// Car `c` from the south, straight on in the kerb lane, standing at its line (in the stop
/// buffer before its first block), holding `w` on every block of its path (not committed).
fn at_its_line_holding(
    ix: &Intersection,
    sched: &Scheduler,
    w: Window,
) -> (Participant, LeaseTable) {
    let c0 = car("c", ix, Approach::South, Turn::Straight, 0.0, 0.0);
    let c = Participant {
        s: sched.zone(ParticipantKind::V2v, c0.path).0 - 0.3,
        ..c0
    };
    let mut t = LeaseTable::new(ix.blocks.len());
    for b in sched.spans(ParticipantKind::V2v, c.path) {
        t.block_mut(b.block)
            .insert(Lease::new(c.id.clone(), ParticipantKind::V2v, w));
    }
    (c, t)
}

/// `c`'s command when it decides at `now` with `others` on `t` (the table it leaves stays
/// free of overlaps).
fn command_beside(
    sched: &Scheduler,
    now: Time,
    c: &Participant,
    t: &LeaseTable,
    others: &[Participant],
) -> Command {
    let mut ps = vec![c.clone()];
    ps.extend_from_slice(others);
    let d = sched.decide(now, &ps, t);
    assert!(d.table.overlaps().is_empty());
    d.commands.into_iter().find(|x| x.id == c.id).unwrap()
}

#[test]
fn a_car_does_not_leave_its_line_onto_a_path_a_standing_non_v2v_car_blocks() {
    // Found in city-60 (seed 2): a non-V2V car stood in the box across a connected car's
    // lane; its window there lasts a moment beyond now (renewed while it stands), so the
    // car at the line was booked right behind it, drove off, and once in the box had the
    // block ahead of it: it drove into the car still standing there.
    let (ix, sched) = city();
    let nv_path = ix.find_path(Approach::West, 0, Turn::Straight).unwrap().id;
    let now = Time(100_000);
    // Its lease opens just after the standing car's hold runs out.
    let hold = SchedulerConfig::city(Policy::Lease).stationary_hold;
    let (c, t) = at_its_line_holding(
        &ix,
        &sched,
        Window::new(now + hold + Dur::ms(100), now + hold + Dur::ms(6_000)),
    );
    let first = sched.zone(ParticipantKind::V2v, c.path).0;
    // A non-V2V car standing with its front where it is (`x` east of the centre, in the
    // eastbound kerb lane); the car's lane is the northbound kerb lane, x = 4.8.
    let nv = |x: f64| {
        let at = Vec2::new(x, -4.8);
        let line = &ix.paths[nv_path.0 as usize].line;
        Participant {
            id: "nv".into(),
            kind: ParticipantKind::NonV2v,
            path: nv_path,
            s: line.project(at).0,
            speed: 0.0,
            seen_at: Some((at, Vec2::new(1.0, 0.0))),
            follows: None,
        }
    };
    let command = |others: &[Participant]| command_beside(&sched, now, &c, &t, others);
    let stop_line = sched.stop_line_speed(first - c.s);
    // Nobody standing in its way: it sets off to make its window.
    let free = command(&[]);
    assert_eq!(free.reason, Reason::FollowLease, "{free:?}");
    assert!(free.speed > stop_line, "{free:?}");
    // Standing at its own line, clear of the car's path: no difference.
    let waiting = command(&[nv(-11.0)]);
    assert_eq!(waiting.reason, Reason::FollowLease, "{waiting:?}");
    assert!(waiting.speed > stop_line, "{waiting:?}");
    // Standing across the car's lane (its body from x = 2 to 7): it keeps its line.
    let blocked = command(&[nv(7.0)]);
    assert_eq!(blocked.reason, Reason::WaitAtEdge, "{blocked:?}");
    assert!(blocked.speed <= stop_line, "{blocked:?}");
}

#[test]
fn a_car_does_not_leave_its_line_ahead_of_a_non_v2v_car_pulling_away_across_its_path() {
    // Found in city-60 (seed 113): a non-V2V car pulled away from its line; at 0.8 m/s its
    // window on the box was seconds off, so a connected car at its line left on its lease
    // and met it in the box, the non-V2V car having reached 6 m/s at SUMO's 2.6 m/s^2.
    let (ix, sched) = city();
    let now = Time(100_000);
    let (c, t) = at_its_line_holding(
        &ix,
        &sched,
        Window::new(now + Dur::ms(300), now + Dur::ms(6_000)),
    );
    let first = sched.zone(ParticipantKind::V2v, c.path).0;
    // A non-V2V car 1 m before its zone at `v`, from `from`, straight on in its kerb lane.
    let nv = |from: Approach, v: f64| {
        let path = ix.find_path(from, 0, Turn::Straight).unwrap().id;
        Participant {
            id: "nv".into(),
            kind: ParticipantKind::NonV2v,
            path,
            s: sched.zone(ParticipantKind::NonV2v, path).0 - 1.0,
            speed: v,
            seen_at: None,
            follows: None,
        }
    };
    let command = |others: &[Participant]| command_beside(&sched, now, &c, &t, others);
    let stop_line = sched.stop_line_speed(first - c.s);
    // Pulling away on the opposite side's kerb lane (no block in common): it goes.
    let apart = command(&[nv(Approach::North, 1.0)]);
    assert_eq!(apart.reason, Reason::FollowLease, "{apart:?}");
    assert!(apart.speed > stop_line, "{apart:?}");
    // Standing at its line across the car's path: it goes (the driver waits to yield).
    let standing = command(&[nv(Approach::West, 0.0)]);
    assert_eq!(standing.reason, Reason::FollowLease, "{standing:?}");
    // Pulling away across the car's path: it keeps its line.
    let crossing = command(&[nv(Approach::West, 1.0)]);
    assert_eq!(crossing.reason, Reason::WaitAtEdge, "{crossing:?}");
    assert!(crossing.speed <= stop_line, "{crossing:?}");
}

#[test]
fn a_car_pulling_off_its_line_gives_way_to_a_car_stopping_in_the_box() {
    // Found in city-60 (seed 103): a car braking hard in the box for a pedestrian on its exit
    // crosswalk stopped on a block that a car just pulled off its line (0.9 m/s, 7 m from
    // the block) held next. That car had marked its whole lease committed once over its
    // line, so the braking car's hold there was refused, and the slow car drove into it.
    // A car pulling away commits only the blocks it cannot stop before (as one standing):
    // it can still wait; at speed in the box it commits its whole lease.
    let (ix, sched) = city();
    let cfg = SchedulerConfig::city(Policy::Lease);
    let setup = braking_in_the_box(&ix, &sched);
    let (c, sp, now, x, stop_s) = (&setup.c, &setup.sp, setup.now, setup.x, setup.stop_s);
    // A block c will stand in, on the path of a car from a side approach, straight on.
    let (y, mpath) = sp
        .iter()
        .filter(|b| b.s_enter > c.s && b.s_enter < x.s_enter && b.s_exit > stop_s)
        .find_map(|b| {
            ix.paths
                .iter()
                .filter(|p| p.turn == Turn::Straight && p.from != Approach::South)
                .find(|p| {
                    let msp = sched.spans(ParticipantKind::V2v, p.id);
                    // y is not m's first block: m is in that one, pulling away.
                    msp.iter()
                        .any(|m| m.block == b.block && m.s_enter > msp[0].s_exit)
                        && msp.iter().all(|m| m.block != x.block)
                })
                .map(|p| (*b, p.id))
        })
        .expect("a block c stands in that a side approach crosses");
    let msp = sched.spans(ParticipantKind::V2v, mpath).to_vec();
    let m_at = |speed: f64| Participant {
        id: "m".into(),
        kind: ParticipantKind::V2v,
        path: mpath,
        s: sched.zone(ParticipantKind::V2v, mpath).0 + cfg.line_tolerance + 0.1,
        speed,
        seen_at: None,
        follows: None,
    };
    let m_y = msp.iter().find(|b| b.block == y.block).unwrap();
    let table = || {
        let mut t = setup.table(ix.blocks.len());
        // m's lease has begun (it is over its line); it holds y once c is through.
        for b in &msp {
            let w = if b.block == y.block {
                Window::new(now + Dur::ms(3_000), now + Dur::ms(5_000))
            } else if sp.iter().any(|s| s.block == b.block) {
                continue;
            } else {
                Window::new(now - Dur::ms(500), now + Dur::ms(6_000))
            };
            t.block_mut(b.block)
                .insert(Lease::new("m".into(), ParticipantKind::V2v, w));
        }
        t
    };
    let m_id = ParticipantId("m".into());
    // Pulling away, m commits the block it is in, not y (7 m on, it can stop before it).
    let slow = m_at(0.9);
    assert!(m_y.s_enter - slow.s > 2.0, "y well ahead of m");
    let d = sched.decide(now, std::slice::from_ref(&slow), &table());
    assert!(d.table.block(msp[0].block).of(&m_id).unwrap().committed);
    assert!(!d.table.block(y.block).of(&m_id).unwrap().committed);
    // So c, braking to a stop it will make in y, holds y, and m's lease there moves later.
    let d = sched.decide(now, std::slice::from_ref(c), &d.table);
    assert_eq!(d.commands[0].reason, Reason::Preempted);
    let held = d.table.block(y.block).of(&c.id).unwrap().window;
    assert!(held.end > now + Dur::ms(4_000), "c holds y: {held:?}");
    let moved = d.table.block(y.block).of(&m_id).map(|l| l.window);
    assert!(
        moved.is_none_or(|w| w.start >= held.end),
        "m postponed: {moved:?}"
    );
    assert!(d.table.overlaps().is_empty());
    // And m, deciding next, stops before y.
    let d = sched.decide(now + Dur::ms(100), std::slice::from_ref(&slow), &d.table);
    assert_eq!(
        d.commands[0].reason,
        Reason::Preempted,
        "{:?}",
        d.commands[0]
    );
    // At speed in the box, m commits its whole lease: c's hold on y stops at m's window.
    let fast = m_at(8.0);
    let d = sched.decide(now, std::slice::from_ref(&fast), &table());
    assert!(d.table.block(y.block).of(&m_id).unwrap().committed);
}

#[test]
fn a_car_that_stopped_at_its_line_after_all_clears_its_commitment() {
    // Found in city-60 (seed 59): a left-turner that could not stop on its approach marked
    // its whole lease committed, then did stop, crept at its line for 5 s and pulled away
    // with the marks still on: a car braking in the box was refused its hold on the blocks
    // it stopped in, and the turner drove into it. Before its zone a car's marks say what it
    // can do now.
    let (ix, sched) = city();
    let now = Time(100_000);
    let (c, _) = at_its_line_holding(&ix, &sched, Window::new(now, now));
    // Its own lease, as it applied for it, then marked as by a car that could not stop.
    let mut t = sched
        .decide(
            now,
            std::slice::from_ref(&c),
            &LeaseTable::new(ix.blocks.len()),
        )
        .table;
    let placed = t.windows_of(&c.id);
    assert!(!placed.is_empty());
    for b in sched.spans(ParticipantKind::V2v, c.path) {
        t.block_mut(b.block).commit(&c.id);
    }
    let d = sched.decide(now, std::slice::from_ref(&c), &t);
    let held = d.table.windows_of(&c.id);
    assert_eq!(held, placed, "keeps its lease");
    for (b, _) in held {
        assert!(
            !d.table.block(b).of(&c.id).unwrap().committed,
            "standing at its line, it can wait: {b:?}"
        );
    }
    // Moving too fast to stop before its zone, it commits its whole lease again.
    let first = sched.zone(ParticipantKind::V2v, c.path).0;
    let fast = Participant {
        s: first - 2.0,
        speed: 10.0,
        ..c.clone()
    };
    let d = sched.decide(now + Dur::ms(200), std::slice::from_ref(&fast), &d.table);
    let held = d.table.windows_of(&c.id);
    assert!(!held.is_empty());
    assert!(held
        .iter()
        .all(|(b, _)| d.table.block(*b).of(&c.id).unwrap().committed));
}

#[test]
fn a_turning_non_v2v_car_is_booked_on_the_lane_it_drives() {
    // At the city crossroads SUMO's drivers turn along SUMO's junction lanes, which run up
    // to 2 m inside the quarter circles connected cars are planned on: a driver's windows
    // judged on the arc were on blocks it did not cross, and not on one it did (city-60
    // seeds 23, 47, 160, 185). Its windows are on the blocks of the lane it drives.
    let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 })).unwrap();
    let cfg = SchedulerConfig::city(Policy::Lease);
    let fp = cfg.non_v2v_footprint;
    let sched = Scheduler::new(ix.clone(), cfg).unwrap();
    let blocks = |spans: &[BlockSpan]| {
        let mut b: Vec<BlockId> = spans.iter().map(|b| b.block).collect();
        b.sort();
        b
    };
    let mut differ = 0;
    for path in ix.paths.iter().filter(|p| p.turn == Turn::Left) {
        let drives = blocks(&ix.non_v2v_spans(path.id, &fp));
        if drives != blocks(&ix.spans(path.id, &fp)) {
            differ += 1;
        }
        let h = Participant {
            id: "h".into(),
            kind: ParticipantKind::NonV2v,
            path: path.id,
            s: 100.0,
            speed: 8.0,
            seen_at: None,
            follows: None,
        };
        let d = sched.decide(
            Time(0),
            std::slice::from_ref(&h),
            &LeaseTable::new(ix.blocks.len()),
        );
        let booked: Vec<BlockId> = ix
            .blocks
            .iter()
            .map(|b| b.id)
            .filter(|b| d.table.block(*b).of(&h.id).is_some())
            .collect();
        assert_eq!(booked, drives, "{}", path.name);
    }
    assert!(
        differ > 0,
        "the arcs and SUMO's lanes cross the same blocks"
    );
}

#[test]
fn a_preempted_car_does_not_stop_in_a_block_a_priority_participant_needs_next() {
    // A car just off its line is preempted for the block after its first box block; braking
    // to just before that block, it would stand in the first box block, which a non-V2V car
    // turning across (that does not know of it) holds a moment later. It stops before the
    // first box block instead, while it still can. (It moved up to the block it had to
    // stop before, and the driver's turn passed through the block it stood in: city-60
    // seeds 79 and 111.)
    let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 })).unwrap();
    let sched = Scheduler::new(ix.clone(), SchedulerConfig::city(Policy::Lease)).unwrap();
    let cfg = sched.config().clone();
    let c = car("c", &ix, Approach::North, Turn::Straight, 0.0, 1.75);
    let spans = sched.spans(ParticipantKind::V2v, c.path).to_vec();
    let (first, _) = sched.zone(ParticipantKind::V2v, c.path);
    let c = Participant {
        s: first + 0.8,
        ..c
    };
    let in_box: Vec<&BlockSpan> = spans
        .iter()
        .filter(|b| !ix.blocks[b.block.0 as usize].crosswalk)
        .collect();
    let (x, y) = (in_box[0], in_box[1]);
    assert!(y.s_enter - cfg.stop_buffer > x.s_enter && y.s_enter < x.s_exit);
    let now = Time(10_000);
    let mut t = LeaseTable::new(ix.blocks.len());
    // The car's lease has begun. Driving on it would be out of the first box block seconds
    // before the driver's window there opens; standing in it until the driver is through
    // the next block, it would not.
    let mine = Window::new(Time(9_000), Time(16_000));
    hold_committed(
        &mut t,
        &c.id,
        spans.iter().filter(|b| b.block != y.block),
        mine,
    );
    let h = |w: Window| Lease::new("h".into(), ParticipantKind::NonV2v, w);
    t.block_mut(y.block)
        .insert(h(Window::new(now, Time(16_000))));
    t.block_mut(x.block)
        .insert(h(Window::new(Time(16_000), Time(21_000))));
    let d = sched.decide(now, std::slice::from_ref(&c), &t);
    let cmd = &d.commands[0];
    assert_eq!(cmd.reason, Reason::Preempted);
    // No faster than what stops it before the first box block.
    let room = x.s_enter - c.s - cfg.stop_buffer;
    let (b, tp) = (cfg.limits.brake, cfg.control_period.secs());
    let v_x = -b * tp + ((b * tp).powi(2) + 2.0 * b * room.max(0.0)).sqrt();
    assert!(
        cmd.speed <= v_x + 1e-9,
        "{} m/s, stops before x at {v_x}",
        cmd.speed
    );
}

#[test]
fn a_crossing_car_stops_before_a_non_v2v_car_standing_across_its_path() {
    // A driver turning left stopped in the middle of its turn (for walkers at its exit),
    // its tail across the lane of a car that is crossing from its line. The car's blocks
    // are its (committed, begun): a standing driver does not take blocks from a crossing
    // car. The car stops before the driver's body all the same. (It drove on into the
    // driver's tail: city-60 seed 160.)
    let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 })).unwrap();
    let sched = Scheduler::new(ix.clone(), SchedulerConfig::city(Policy::Lease)).unwrap();
    let cfg = sched.config().clone();
    let c = car("c", &ix, Approach::South, Turn::Straight, 0.0, 3.0);
    let (first, _) = sched.zone(ParticipantKind::V2v, c.path);
    let c = Participant {
        s: first + 0.5,
        ..c
    };
    let c_line = &ix.paths[c.path.0 as usize].line;
    // The driver, from the east, standing with its front 2 m past the car's lane centre.
    let h_path = ix.find_path(Approach::East, 0, Turn::Straight).unwrap();
    let h_line = &ix.paths_of(ParticipantKind::NonV2v)[h_path.id.0 as usize].line;
    let across = (0..(h_line.length() * 10.0) as usize)
        .map(|i| i as f64 * 0.1)
        .find(|&s| c_line.project(h_line.pose_at(s).0).1 < 0.1)
        .expect("the paths cross");
    let (pos, dir) = h_line.pose_at(across + 2.0);
    let h = Participant {
        id: "h".into(),
        kind: ParticipantKind::NonV2v,
        path: h_path.id,
        s: across + 2.0,
        speed: 0.0,
        seen_at: Some((pos, dir)),
        follows: None,
    };
    let now = Time(10_000);
    let mut t = LeaseTable::new(ix.blocks.len());
    hold_committed(
        &mut t,
        &c.id,
        sched.spans(ParticipantKind::V2v, c.path),
        Window::new(Time(9_000), Time(20_000)),
    );
    // Nobody in the way: it drives on.
    let free = sched.decide(now, std::slice::from_ref(&c), &t);
    assert_eq!(free.commands[0].reason, Reason::FollowLease);
    let d = sched.decide(now, &[c.clone(), h.clone()], &t);
    let cmd = d.commands.iter().find(|x| x.id == c.id).unwrap();
    assert_eq!(cmd.reason, Reason::Preempted, "{cmd:?}");
    // Braking normally to a stop before the driver's body, not through it.
    let touch = SweptPaths::new(&ix, &cfg.v2v_footprint)
        .first_touch(
            c.path.0 as usize,
            c.s,
            &[cfg.non_v2v_footprint.at(pos, dir, 0.0)],
        )
        .expect("the driver is on the car's swept path");
    let room = touch - c.s - cfg.stop_buffer;
    let (b, tp) = (cfg.limits.brake, cfg.control_period.secs());
    let v_stop = -b * tp + ((b * tp).powi(2) + 2.0 * b * room.max(0.0)).sqrt();
    assert!(
        !cmd.emergency && cmd.speed <= v_stop + 1e-9,
        "{cmd:?}, stops at {v_stop}"
    );
}

#[test]
fn an_obstacles_cover_is_its_own_beside_a_non_v2v_cars_window() {
    // A lost physical car's stand-in (an obstacle) on a block where a non-V2V car's window
    // opens a moment later. Merged into that car's lease, the obstacle's cover went when
    // the car was observed again and re-registered, and the block the lost car stood in
    // was nobody's (HIL agent-restart run). It takes the free part in its own name.
    let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 })).unwrap();
    let sched = Scheduler::new(ix.clone(), SchedulerConfig::city(Policy::Lease)).unwrap();
    let path = ix.find_path(Approach::South, 0, Turn::Straight).unwrap().id;
    let sp = sched.spans(ParticipantKind::Obstacle, path).to_vec();
    let b = sp[sp.len() / 2];
    let o = Participant {
        id: "lost:car~s0-straight".into(),
        kind: ParticipantKind::Obstacle,
        path,
        s: b.s_enter + 0.1,
        speed: 0.0,
        seen_at: None,
        follows: None,
    };
    let now = Time(10_000);
    let h = ParticipantId("h".into());
    let mut t = LeaseTable::new(ix.blocks.len());
    t.block_mut(b.block).insert(Lease::new(
        h.clone(),
        ParticipantKind::NonV2v,
        Window::new(Time(10_500), Time(15_000)),
    ));
    let d = sched.decide(now, std::slice::from_ref(&o), &t);
    let mine = d.table.block(b.block).of(&o.id).map(|l| l.window);
    assert_eq!(
        mine,
        Some(Window::new(now, Time(10_500))),
        "{:?}",
        d.table.block(b.block)
    );
    // The non-V2V car re-registered (removed, then its window again): the cover stays.
    let mut t2 = d.table.clone();
    t2.remove_owner(&h);
    assert!(t2.block(b.block).of(&o.id).is_some());
}

/// Car `c0` standing 0.5 m before the second block of its path (`x`), inside the first,
/// holding every block but `x` committed from 5 s before `now` until `until`: its spans,
/// `x` and the table.
fn standing_before_its_second_block(
    ix: &Intersection,
    sched: &Scheduler,
    c0: Participant,
    now: Time,
    until: Time,
) -> (Participant, Vec<BlockSpan>, BlockSpan, LeaseTable) {
    let sp = sched.spans(ParticipantKind::V2v, c0.path).to_vec();
    let mut by_entry = sp.clone();
    by_entry.sort_by(|a, b| a.s_enter.total_cmp(&b.s_enter));
    let x = by_entry[1];
    let c = Participant {
        s: x.s_enter - 0.5,
        ..c0
    };
    assert!(by_entry[0].s_enter <= c.s, "{by_entry:?}");
    let mut t = LeaseTable::new(ix.blocks.len());
    hold_committed(
        &mut t,
        &c.id,
        sp.iter().filter(|b| b.block != x.block),
        Window::new(now - Dur::ms(5_000), until),
    );
    (c, sp, x, t)
}

#[test]
fn a_car_standing_in_its_zone_for_a_connected_car_gives_up_the_blocks_beyond() {
    // Found in city-60 at 800 vehicles/h per approach, 80% connected, seed 2: a car
    // standing at the box's edge, waiting for the block a connected car stood in, kept
    // (renewed every step) the block that car needed next; neither moved again. Waiting,
    // it keeps the blocks it stands in and gives up those from the one it waits for on.
    let (ix, sched) = city();
    let c0 = Participant {
        path: (0..2)
            .find_map(|lane| ix.find_path(Approach::West, lane, Turn::Left))
            .expect("a left turn from the west")
            .id,
        ..car("c", &ix, Approach::West, Turn::Straight, 0.0, 0.0)
    };
    let now = Time(500_000);
    let (c, sp, x, mut t) =
        standing_before_its_second_block(&ix, &sched, c0, now, now + Dur::ms(60_000));
    // A connected car stands in `x`, committed, for a long time yet.
    t.block_mut(x.block).insert(Lease {
        committed: true,
        ..lease("k", now.0 - 5_000, now.0 + 300_000)
    });
    let d = sched.decide(now, std::slice::from_ref(&c), &t);
    assert_eq!(
        d.commands[0].reason,
        Reason::Preempted,
        "{:?}",
        d.commands[0]
    );
    assert_eq!(d.commands[0].speed, 0.0, "{:?}", d.commands[0]);
    for b in &sp {
        let mine = d.table.block(b.block).of(&c.id);
        if b.s_enter <= c.s {
            assert!(
                mine.is_some(),
                "it still holds the block it stands in: {b:?}"
            );
        } else {
            assert!(
                mine.is_none(),
                "it gave up a block beyond its wait: {b:?} {mine:?}"
            );
        }
    }
    assert!(d
        .events
        .iter()
        .any(|e| e.owner == c.id && e.kind == EventKind::Cancelled));
    assert!(d.table.overlaps().is_empty());
}

#[test]
fn a_car_held_before_a_block_waits_for_the_lease_in_force_not_a_later_committed_one() {
    // Found in city-60 at 1,000 vehicles/h per approach, seed 1: a car held in the box
    // waited until the end of every committed lease on the block ahead, however late; its
    // hold on the blocks it stood in then postponed that committed car's lease behind it,
    // which moved its wait later again, 7 s a step (a car held 70 s for one that had
    // passed). It waits for the lease in force, and for a committed one only when the gap
    // before it is too short to get through.
    let (ix, sched) = city();
    let c0 = car("c", &ix, Approach::South, Turn::Straight, 0.0, 0.0);
    let now = Time(500_000);
    let (c, sp, x, mut t) =
        standing_before_its_second_block(&ix, &sched, c0, now, now + Dur::ms(2_000));
    // `k` crosses `x` now; `w`, committed, is booked there 20 s from now.
    t.block_mut(x.block).insert(Lease {
        committed: true,
        ..lease("k", now.0 - 1_000, now.0 + 1_000)
    });
    t.block_mut(x.block).insert(Lease {
        committed: true,
        ..lease("w", now.0 + 20_000, now.0 + 22_000)
    });
    let d = sched.decide(now, std::slice::from_ref(&c), &t);
    assert_eq!(
        d.commands[0].reason,
        Reason::Preempted,
        "{:?}",
        d.commands[0]
    );
    let inside = sp
        .iter()
        .find(|b| b.s_enter <= c.s && c.s < b.s_exit)
        .unwrap();
    let held = d.table.block(inside.block).of(&c.id).unwrap().window;
    assert!(
        held.end < now + Dur::ms(20_000),
        "it holds the block it stands in until k is gone, not until w is: {held:?}"
    );
    // w's lease is where it was.
    let w = d
        .table
        .block(x.block)
        .of(&ParticipantId("w".into()))
        .unwrap()
        .window;
    assert_eq!(w, Window::new(now + Dur::ms(20_000), now + Dur::ms(22_000)));
    assert!(d.table.overlaps().is_empty());
}

#[test]
fn a_car_following_another_through_the_box_is_not_refused_the_block_that_one_is_leaving() {
    // Found in city-60 with platoons (seed 121): a car a headway behind another, entering
    // the box, asked to extend its window on a block ahead from now, while the car ahead
    // still held it for 20 ms; refused, it braked hard in the box.
    let (ix, sched) = city();
    let (c, sp) = just_in_zone(&ix, &sched, 11.0);
    let now = Time(100_000);
    let mut t = LeaseTable::new(ix.blocks.len());
    let ahead = sp[3];
    for b in &sp {
        // Its own windows: long enough everywhere but on `ahead`, which it will overstay.
        let (s, e) = if b.block == ahead.block {
            (1_000, 1_900)
        } else {
            (-500, 6_000)
        };
        t.block_mut(b.block).insert(Lease {
            committed: true,
            ..Lease::new(
                c.id.clone(),
                ParticipantKind::V2v,
                Window::new(now + Dur(s), now + Dur(e)),
            )
        });
    }
    // The car ahead is still on `ahead` for 20 ms.
    t.block_mut(ahead.block).insert(Lease {
        committed: true,
        ..lease("lead", 97_000, 100_020)
    });
    let d = sched.decide(now, std::slice::from_ref(&c), &t);
    assert_eq!(
        d.commands[0].reason,
        Reason::FollowLease,
        "{:?}",
        d.commands[0]
    );
    let w = d.table.block(ahead.block).of(&c.id).unwrap().window;
    assert!(w.end > now + Dur(1_900), "extended: {w:?}");
    assert!(d.table.overlaps().is_empty());
}

#[test]
fn a_car_stopping_right_at_a_blocks_exit_holds_that_block() {
    // Found in city-60 with platoons (seed 94): a car braking for a walker who stepped onto
    // its exit crosswalk was to stop right where it left the block before the crosswalk,
    // so it did not hold it; it stopped 6 cm short, in the block, and the committed car
    // booked there next drove through.
    let (ix, sched) = city();
    let path = ix.find_path(Approach::South, 0, Turn::Straight).unwrap().id;
    let sp = sched.spans(ParticipantKind::V2v, path).to_vec();
    let cfg = sched.config();
    // Its exit crosswalk, and the block whose exit is a stop buffer before it.
    let crosswalk = *sp
        .iter()
        .max_by(|a, b| a.s_enter.total_cmp(&b.s_enter))
        .unwrap();
    let stop_s = crosswalk.s_enter - cfg.stop_buffer;
    let before = *sp
        .iter()
        .min_by(|a, b| {
            (a.s_exit - stop_s)
                .abs()
                .total_cmp(&(b.s_exit - stop_s).abs())
        })
        .unwrap();
    assert!((before.s_exit - stop_s).abs() < 0.01, "{before:?} {stop_s}");
    // Gently braking to a stop there.
    let v = 3.0;
    let s = stop_s - v * v / (2.0 * cfg.limits.brake) - 0.5;
    let c = car("c", &ix, Approach::South, Turn::Straight, s, v);
    let now = Time(100_000);
    let mut t = LeaseTable::new(ix.blocks.len());
    for b in sp.iter().filter(|b| b.s_exit > s) {
        t.block_mut(b.block).insert(Lease {
            committed: true,
            ..lease("c", 99_000, 101_000)
        });
    }
    // A committed car from the west, booked on `before` right after, not crossing yet.
    t.block_mut(before.block).insert(Lease {
        committed: true,
        ..lease("w", 101_000, 102_000)
    });
    // A walker on the crosswalk.
    let walk = ix
        .paths
        .iter()
        .find(|p| {
            p.turn == Turn::Walk
                && sched
                    .spans(ParticipantKind::Pedestrian, p.id)
                    .iter()
                    .any(|b| b.block == crosswalk.block)
        })
        .unwrap();
    let wsp = sched.spans(ParticipantKind::Pedestrian, walk.id);
    let on = wsp.iter().find(|b| b.block == crosswalk.block).unwrap();
    let walker = Participant {
        id: "ped".into(),
        kind: ParticipantKind::Pedestrian,
        path: walk.id,
        s: 0.5 * (on.s_enter + on.s_exit),
        speed: 1.0,
        seen_at: None,
        follows: None,
    };
    let d = sched.decide(now, &[c.clone(), walker], &t);
    let cmd = d.commands.iter().find(|x| x.id == c.id).unwrap();
    assert_eq!(cmd.reason, Reason::Preempted, "{cmd:?}");
    let held = d.table.block(before.block).of(&c.id).unwrap().window;
    assert!(
        held.end > Time(101_000),
        "holds the block it stops at: {held:?}"
    );
    assert!(d.table.overlaps().is_empty());
}

/// On the lab mat (non-V2V cars assumed to hold their speed through the box), a perceived
/// car moving a hair under the cap, as a speed from a velocity vector comes out
/// (0.29999999999999993 m/s against 0.3), got a NaN exit time and no priority lease at all:
/// a blind car relayed to a physical car's agent was leased only once it was in the box.
#[test]
fn a_non_v2v_car_a_hair_under_its_cap_still_gets_its_priority_window() {
    let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Single)).unwrap();
    let sched = Scheduler::new(ix.clone(), SchedulerConfig::lab(Policy::Lease)).unwrap();
    assert_eq!(
        sched.config().non_v2v_exit_accel,
        0.0,
        "the lab's assumption"
    );
    let path = ix.find_path(Approach::West, 0, Turn::Straight).unwrap().id;
    for speed in [0.3, 0.299_999_999_999_999_93, 0.25] {
        let blind = Participant {
            id: "blind".into(),
            kind: ParticipantKind::NonV2v,
            path,
            s: 0.3,
            speed,
            seen_at: None,
            follows: None,
        };
        let d = sched.decide(Time(5_000), &[blind], &LeaseTable::new(ix.blocks.len()));
        let w = d.table.windows_of(&"blind".into());
        assert_eq!(w.len(), 1, "speed {speed}: {w:?}");
        // In 1.305 m at its speed, less the margin; out 2.56 m on, plus the margin.
        let (start, end) = (w[0].1.start.secs(), w[0].1.end.secs());
        assert!(
            (start - (5.0 + 1.305 / speed - 0.5)).abs() < 0.01,
            "speed {speed}: {start}"
        );
        assert!(
            (end - (5.0 + 2.56 / speed + 0.5)).abs() < 0.01,
            "speed {speed}: {end}"
        );
    }
}

#[test]
fn a_perceived_cars_window_that_moved_by_milliseconds_is_kept_not_rewritten() {
    // Re-registering each step's estimate rewrote the block every step: half the table's
    // writes in the city. The window held is kept while it covers the estimate and exceeds
    // it by at most `priority_tolerance` (100 ms) at either end; else the estimate is
    // registered.
    let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Single)).unwrap();
    let sched = Scheduler::new(ix.clone(), SchedulerConfig::lab(Policy::Lease)).unwrap();
    let path = ix.find_path(Approach::West, 0, Turn::Straight).unwrap().id;
    let nv = Participant {
        id: "nv".into(),
        kind: ParticipantKind::NonV2v,
        path,
        s: 1.0,
        speed: 0.3,
        seen_at: None,
        follows: None,
    };
    let now = Time(1_000);
    let estimate = sched
        .decide(now, std::slice::from_ref(&nv), &LeaseTable::new(1))
        .table
        .windows_of(&nv.id)[0]
        .1;
    assert!(estimate.start > now);
    let holding = |start: i64, end: i64| {
        let mut t = LeaseTable::new(1);
        t.block_mut(BlockId(0)).insert(Lease::new(
            nv.id.clone(),
            nv.kind,
            Window::new(estimate.start + Dur::ms(start), estimate.end + Dur::ms(end)),
        ));
        t
    };
    let registered = |t: &LeaseTable| {
        let d = sched.decide(now, std::slice::from_ref(&nv), t);
        d.table.windows_of(&nv.id)[0].1
    };
    // Covering it, 60 ms early and 80 ms late: kept as it is (nothing to write).
    let t = holding(-60, 80);
    let d = sched.decide(now, std::slice::from_ref(&nv), &t);
    assert!(d.table.block(BlockId(0)).same_leases(t.block(BlockId(0))));
    // Starting 10 ms after the estimate, ending 150 ms after it, or beginning 150 ms
    // before it: the estimate.
    for (start, end) in [(10, 50), (-50, 150), (-150, 50)] {
        assert_eq!(registered(&holding(start, end)), estimate, "{start}, {end}");
    }
    // The time beyond the estimate belongs to a connected car: the estimate, so that the
    // car is not displaced from what the estimate leaves it.
    let mut t = holding(-60, 80);
    t.block_mut(BlockId(0)).insert(Lease::new(
        "c".into(),
        ParticipantKind::V2v,
        Window::new(estimate.end + Dur::ms(20), estimate.end + Dur::ms(2_000)),
    ));
    assert_eq!(registered(&t), estimate);
    // With no tolerance, every estimate is registered as it is.
    let mut cfg = SchedulerConfig::lab(Policy::Lease);
    cfg.priority_tolerance = Dur::ms(0);
    let exact = Scheduler::new(ix.clone(), cfg).unwrap();
    let d = exact.decide(now, std::slice::from_ref(&nv), &holding(-60, 80));
    assert_eq!(d.table.windows_of(&nv.id)[0].1, estimate);
}

#[test]
fn a_car_standing_in_the_box_extends_past_the_non_v2v_cars_queued_behind_it_on_its_path() {
    // Found in the demand study (600 vehicles/h per approach, 80% connected, seed 2): a
    // connected car stopped in the box to turn left could not extend its windows past the
    // priority windows of the non-V2V drivers behind it on its path, each placed right after
    // its own, and stood there for minutes; everyone waited for it.
    let (ix, sched) = city();
    let path = ix.find_path(Approach::South, 1, Turn::Left).unwrap().id;
    let spans = sched.spans(ParticipantKind::V2v, path).to_vec();
    let inside = spans
        .iter()
        .find(|b| !ix.blocks[b.block.0 as usize].crosswalk)
        .expect("a box block");
    let now = Time(300_000);
    let c = Participant {
        id: "c".into(),
        kind: ParticipantKind::V2v,
        path,
        s: 0.5 * (inside.s_enter + inside.s_exit),
        speed: 0.0,
        seen_at: None,
        follows: None,
    };
    let ahead: Vec<&BlockSpan> = spans.iter().filter(|b| b.s_exit > c.s).collect();
    let mut t = LeaseTable::new(ix.blocks.len());
    hold_committed(
        &mut t,
        &c.id,
        ahead.iter().copied(),
        Window::new(now - Dur::ms(3_000), now + Dur::ms(800)),
    );
    // A driver coming up behind it on the same path, 20 m before the box.
    let nv = Participant {
        id: "nv~s1-left".into(),
        kind: ParticipantKind::NonV2v,
        path,
        s: sched.zone(ParticipantKind::NonV2v, path).0 - 20.0,
        speed: 8.0,
        seen_at: None,
        follows: None,
    };
    let d = sched.decide(now, &[c.clone(), nv.clone()], &t);
    let cmd = d.commands.iter().find(|x| x.id == c.id).unwrap();
    assert_ne!(cmd.reason, Reason::Preempted, "{cmd:?}");
    assert!(cmd.speed > 0.0, "{cmd:?}");
    for b in &ahead {
        let bl = d.table.block(b.block);
        let own = bl.of(&c.id).map(|l| l.window).expect("it keeps its blocks");
        assert!(
            own.end > now + Dur::ms(800),
            "not extended on {:?}: {own:?}",
            b.block
        );
        if let Some(l) = bl.of(&nv.id) {
            assert!(l.window.start >= own.end, "{:?} vs {own:?}", l.window);
        }
    }
    assert!(d.table.overlaps().is_empty());
}
