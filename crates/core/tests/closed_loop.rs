//! The scheduler driving point-mass cars in closed loop: the paper's first two
//! experiments in their purest form, plus the lock baseline.

use leaseway_core::*;

struct Outcome {
    makespan: f64,
    collisions: usize,
    overlaps: usize,
    stops: usize,
}

/// Two QCars 1.5 m from the box edge, one from the south and one from the west,
/// arriving at the same time (the paper's first experiment).
fn two_cars(layout: BlockLayout, policy: Policy) -> Outcome {
    let ix = Intersection::build(IntersectionSpec::lab(layout)).unwrap();
    let cfg = SchedulerConfig::lab(policy);
    let sched = Scheduler::new(ix.clone(), cfg.clone()).unwrap();
    let mut w = PointMassWorld::new();
    let south = ix.find_path(Approach::South, 0, Turn::Straight).unwrap().id;
    let west = ix.find_path(Approach::West, 0, Turn::Straight).unwrap().id;
    w.spawn(
        "car1",
        ParticipantKind::V2v,
        south,
        0.35,
        0.3,
        cfg.limits,
        cfg.v2v_footprint,
    );
    w.spawn(
        "car2",
        ParticipantKind::V2v,
        west,
        0.35,
        0.3,
        cfg.limits,
        cfg.v2v_footprint,
    );
    let mut table = LeaseTable::new(ix.blocks.len());
    let (mut collisions, mut overlaps, mut stops) = (0, 0, 0);
    let dt = Dur::ms(50);
    let mut crossed: Vec<Option<f64>> = vec![None; 2];
    let mut first_entry: Option<f64> = None;
    while crossed.iter().any(|c| c.is_none()) && w.now < Time(60_000) {
        for (i, b) in w.bodies.iter().enumerate() {
            if first_entry.is_none() && sched.phase(&b.p) != Phase::Planning {
                first_entry = Some(w.now.secs());
            }
            if crossed[i].is_none() && sched.phase(&b.p) == Phase::PostCrossing {
                crossed[i] = Some(w.now.secs());
            }
        }
        let d = sched.decide(w.now, &w.active(), &table);
        table = d.table;
        overlaps += table.overlaps().len();
        w.step(&ix, dt, &d.commands);
        collisions += w.collisions(&ix).len();
        stops += w
            .bodies
            .iter()
            .filter(|b| b.finished.is_none() && b.p.speed < 1e-3)
            .count();
    }
    // The paper's measure: total time for both cars to cross, from the first one
    // reaching the intersection to the last one leaving it.
    let makespan = crossed
        .iter()
        .map(|c| c.expect("both crossed"))
        .fold(0.0, f64::max)
        - first_entry.expect("entered");
    Outcome {
        makespan,
        collisions,
        overlaps,
        stops,
    }
}

#[test]
fn lease_beats_lock_and_grid_beats_single_block() {
    let lock = two_cars(BlockLayout::Single, Policy::Lock);
    let single = two_cars(BlockLayout::Single, Policy::Lease);
    let grid = two_cars(BlockLayout::Grid { n: 2 }, Policy::Lease);
    for (name, o) in [("lock", &lock), ("lease", &single), ("grid", &grid)] {
        assert_eq!(o.collisions, 0, "{name}: collisions");
        assert_eq!(o.overlaps, 0, "{name}: overlapping leases");
    }
    let saving = |o: &Outcome| 1.0 - o.makespan / lock.makespan;
    eprintln!(
        "lock {:.2}s lease {:.2}s ({:.0}%) grid {:.2}s ({:.0}%)",
        lock.makespan,
        single.makespan,
        100.0 * saving(&single),
        grid.makespan,
        100.0 * saving(&grid)
    );
    // Measured here: the grid lease saves about 29% (the paper reports 30%). The
    // single-block lease is on a par with the lock at 0.3 m/s: its 2 x 200 ms margins
    // cost about what the lock's stop-and-go does (README, "Lease vs lock").
    assert!(
        saving(&grid) >= 0.25,
        "grid saves only {:.0}%",
        100.0 * saving(&grid)
    );
    assert!(
        grid.makespan < single.makespan,
        "grid {} vs single {}",
        grid.makespan,
        single.makespan
    );
    assert!(
        single.makespan <= lock.makespan * 1.05,
        "lease {} vs lock {}",
        single.makespan,
        lock.makespan
    );
    assert!(
        lock.stops > 0,
        "under the lock one car must wait at the edge"
    );
}

#[test]
fn same_inputs_same_decisions() {
    let a = two_cars(BlockLayout::Grid { n: 2 }, Policy::Lease);
    let b = two_cars(BlockLayout::Grid { n: 2 }, Policy::Lease);
    assert_eq!(a.makespan.to_bits(), b.makespan.to_bits());
    assert_eq!(a.stops, b.stops);
}
