//! 60 connected cars, each its own etcd client and thread, apply, extend and cancel
//! leases on the same blocks at once, in lockstep simulated time. Afterwards: no two
//! leases overlap, and no lease that a car held was lost while it still needed it.

use leaseway_core::*;
use leaseway_store::*;
use rand::{Rng, SeedableRng};
use std::sync::{Arc, Barrier, Mutex};

const CARS: usize = 60;
const STEPS: i64 = 60;

#[test]
fn sixty_concurrent_clients_never_overlap_or_lose_a_lease() {
    let server = EtcdServer::start().expect("etcd must be installed (scripts/setup.sh)");
    let rt = shared_runtime().unwrap();
    let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 })).unwrap();
    let sched = Arc::new(Scheduler::new(ix.clone(), SchedulerConfig::city(Policy::Lease)).unwrap());
    let barrier = Arc::new(Barrier::new(CARS));
    let problems = Arc::new(Mutex::new(Vec::<String>::new()));
    let totals = Arc::new(Mutex::new(OpCounts::default()));
    let mut handles = Vec::new();
    for i in 0..CARS {
        let kv: Arc<dyn Kv> = Arc::new(
            EtcdKv::connect(rt.clone(), std::slice::from_ref(&server.client_url)).unwrap(),
        );
        let store = LeaseStore::new(kv, Layout::default(), ix.clone());
        let (sched, barrier, problems, totals) = (
            sched.clone(),
            barrier.clone(),
            problems.clone(),
            totals.clone(),
        );
        let paths: Vec<PathId> = ix
            .paths
            .iter()
            .filter(|p| p.turn != Turn::Walk)
            .map(|p| p.id)
            .collect();
        handles.push(std::thread::spawn(move || {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(i as u64);
            let id = ParticipantId::from(format!("car{i:02}"));
            let path = paths[rng.gen_range(0..paths.len())];
            let mut p = Participant {
                id: id.clone(),
                kind: ParticipantKind::V2v,
                path,
                s: rng.gen_range(40.0..140.0),
                speed: rng.gen_range(5.0..13.0),
                seen_at: None,
                follows: None,
            };
            let mut ops = OpCounts::default();
            let mut held = false;
            for step in 0..STEPS {
                barrier.wait();
                let now = Time(step * 500);
                let phase = sched.phase(&p);
                let d = match store.step(&sched, now, std::slice::from_ref(&p), 200, &mut ops) {
                    Ok(d) => d,
                    Err(e) => {
                        problems
                            .lock()
                            .unwrap()
                            .push(format!("{id} step {step}: {e}"));
                        continue;
                    }
                };
                let mine = d.table.windows_of(&id);
                // A car in planning that held a lease must still hold one unless it
                // cancelled it itself this step.
                let cancelled = d
                    .events
                    .iter()
                    .any(|e| e.owner == id && e.kind == EventKind::Cancelled);
                if held && phase == Phase::Planning && mine.is_empty() && !cancelled {
                    problems
                        .lock()
                        .unwrap()
                        .push(format!("{id} lost its lease at step {step}"));
                }
                held = !mine.is_empty();
                // Random speed disturbances force extensions and re-applications.
                let cmd = d
                    .commands
                    .iter()
                    .find(|c| c.id == id)
                    .map_or(p.speed, |c| c.speed);
                let noise = if rng.gen_bool(0.2) {
                    rng.gen_range(0.3..1.0)
                } else {
                    1.0
                };
                p.speed = (cmd * noise).max(0.0);
                p.s += p.speed * 0.5;
            }
            let mut t = totals.lock().unwrap();
            t.txns += ops.txns;
            t.conflicts += ops.conflicts;
        }));
    }
    for h in handles {
        h.join().unwrap();
    }
    let kv: Arc<dyn Kv> =
        Arc::new(EtcdKv::connect(rt, std::slice::from_ref(&server.client_url)).unwrap());
    let store = LeaseStore::new(kv, Layout::default(), ix);
    let table = store.read(&mut OpCounts::default()).unwrap();
    let problems = problems.lock().unwrap();
    assert!(problems.is_empty(), "{problems:#?}");
    assert!(table.overlaps().is_empty(), "{:?}", table.overlaps());
    let t = totals.lock().unwrap();
    eprintln!(
        "{} transactions, {} lost races (retried)",
        t.txns, t.conflicts
    );
    assert!(
        t.conflicts > 0,
        "60 clients on 24 blocks must have raced at least once"
    );
}
