//! Platoons: a connected car queued behind another in its lane applies for an entry a
//! car-following headway behind that car's, and never ahead of a leader with no lease.

use leaseway_core::*;

/// The city crossroads with platoons at SUMO's car-following headway.
fn city() -> (Intersection, Scheduler) {
    let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 })).unwrap();
    let cfg = SchedulerConfig {
        platoon_headway: Some(Dur::ms(1600)),
        ..SchedulerConfig::city(Policy::Lease)
    };
    let sched = Scheduler::new(ix.clone(), cfg).unwrap();
    (ix, sched)
}

/// A connected car from the south on the kerb lane, `to_zone` metres before its zone.
fn car(
    sched: &Scheduler,
    id: &str,
    turn: Turn,
    to_zone: f64,
    follows: Option<&str>,
) -> Participant {
    let path = sched
        .intersection()
        .find_path(Approach::South, 0, turn)
        .unwrap()
        .id;
    let (first, _) = sched.zone(ParticipantKind::V2v, path);
    Participant {
        id: id.into(),
        kind: ParticipantKind::V2v,
        path,
        s: first - to_zone,
        speed: 10.0,
        seen_at: None,
        follows: follows.map(ParticipantId::from),
    }
}

/// Its planned zone entry: its earliest window start, less the margin.
fn entry(sched: &Scheduler, t: &LeaseTable, id: &str) -> Option<Time> {
    let start = t
        .windows_of(&id.into())
        .iter()
        .map(|(_, w)| w.start)
        .min()?;
    Some(start + sched.config().v2v_margin)
}

#[test]
fn a_queued_car_is_booked_a_headway_behind_its_leader() {
    let (ix, sched) = city();
    let now = Time(60_000);
    let headway = sched.config().platoon_headway.expect("platoons on");
    let leader = car(&sched, "lead", Turn::Straight, 30.0, None);
    let d = sched.decide(now, &[leader], &LeaseTable::new(ix.blocks.len()));
    let lead_entry = entry(&sched, &d.table, "lead").expect("the leader is booked");
    // Straight on behind it, and turning right (other blocks than its leader's, which a
    // placement of its own alone would book ahead of the leader).
    for turn in [Turn::Straight, Turn::Right] {
        let follower = car(&sched, "next", turn, 40.0, Some("lead"));
        let d2 = sched.decide(now, &[follower], &d.table);
        let next_entry = entry(&sched, &d2.table, "next").expect("the follower is booked");
        assert!(
            next_entry >= lead_entry + headway,
            "{turn:?}: follower enters at {next_entry:?}, leader at {lead_entry:?}"
        );
        assert_eq!(d2.commands[0].reason, Reason::FollowLease);
        assert!(d2.table.overlaps().is_empty());
    }
}

#[test]
fn a_car_queued_behind_a_car_with_no_lease_waits_for_it() {
    let (ix, sched) = city();
    let now = Time(60_000);
    let follower = car(&sched, "next", Turn::Straight, 40.0, Some("lead"));
    let d = sched.decide(
        now,
        std::slice::from_ref(&follower),
        &LeaseTable::new(ix.blocks.len()),
    );
    assert!(d.table.windows_of(&follower.id).is_empty());
    assert_eq!(d.commands[0].reason, Reason::Queued);
    assert!(d.commands[0].speed <= sched.stop_line_speed(40.0));
    // Booked while its leader held a lease, it gives the lease up once that one is gone.
    let mut held = LeaseTable::new(ix.blocks.len());
    let lone = Participant {
        follows: None,
        ..follower.clone()
    };
    held = sched.decide(now, &[lone], &held).table;
    assert!(!held.windows_of(&follower.id).is_empty());
    let d = sched.decide(now, std::slice::from_ref(&follower), &held);
    assert!(d.table.windows_of(&follower.id).is_empty());
    assert!(d.events.iter().any(|e| e.kind == EventKind::Cancelled));
}

#[test]
fn without_platoons_a_queued_car_applies_only_once_first() {
    let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 })).unwrap();
    for cfg in [
        SchedulerConfig::city(Policy::Lease),
        SchedulerConfig {
            platoon_headway: Some(Dur::ms(1600)),
            ..SchedulerConfig::city(Policy::Lock)
        },
    ] {
        let sched = Scheduler::new(ix.clone(), cfg).unwrap();
        assert!(!sched.platoons());
        let leader = car(&sched, "lead", Turn::Straight, 5.0, None);
        let table = sched
            .decide(Time(60_000), &[leader], &LeaseTable::new(ix.blocks.len()))
            .table;
        let follower = car(&sched, "next", Turn::Straight, 6.0, Some("lead"));
        let d = sched.decide(Time(60_000), std::slice::from_ref(&follower), &table);
        assert!(d.table.windows_of(&follower.id).is_empty());
        assert_eq!(d.commands[0].reason, Reason::Queued);
    }
}
