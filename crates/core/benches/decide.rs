//! Scheduler decision time: 60 participants (48 connected cars, 8 non-V2V cars,
//! 4 pedestrians) at a city crossroads with a 4x4 grid and 4 crosswalks, against a
//! table already holding the cars' leases (the steady state of a co-simulation step).

use criterion::{criterion_group, criterion_main, Criterion};
use leaseway_core::*;

fn setup() -> (Scheduler, Vec<Participant>, LeaseTable) {
    let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 })).unwrap();
    let sched = Scheduler::new(ix.clone(), SchedulerConfig::city(Policy::Lease)).unwrap();
    let car_paths: Vec<&Path> = ix.paths.iter().filter(|p| p.turn != Turn::Walk).collect();
    let walk_paths: Vec<&Path> = ix.paths.iter().filter(|p| p.turn == Turn::Walk).collect();
    let mut ps = Vec::new();
    for i in 0..60 {
        let (kind, path) = match i {
            0..=47 => (ParticipantKind::V2v, car_paths[i % car_paths.len()]),
            48..=55 => (
                ParticipantKind::NonV2v,
                car_paths[(i * 7) % car_paths.len()],
            ),
            _ => (
                ParticipantKind::Pedestrian,
                walk_paths[i % walk_paths.len()],
            ),
        };
        let s = if kind == ParticipantKind::Pedestrian {
            0.5
        } else {
            30.0 + (i as f64 * 1.7) % 110.0
        };
        let speed = if kind == ParticipantKind::Pedestrian {
            1.2
        } else {
            10.0
        };
        ps.push(Participant {
            id: ParticipantId::from(format!("p{i}")),
            kind,
            path: path.id,
            s,
            speed,
            seen_at: None,
            follows: None,
        });
    }
    // Warm the table: a few steps so that leases exist.
    let mut table = LeaseTable::new(ix.blocks.len());
    for k in 0..3 {
        table = sched.decide(Time(k * 100), &ps, &table).table;
    }
    (sched, ps, table)
}

fn bench(c: &mut Criterion) {
    let (sched, ps, table) = setup();
    c.bench_function("decide_60_participants_grid4x4_crosswalks", |b| {
        b.iter(|| sched.decide(Time(300), &ps, &table))
    });
    let one = [ps[0].clone()];
    c.bench_function("decide_one_agent_in_60_lease_table", |b| {
        b.iter(|| sched.decide(Time(300), &one, &table))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
