//! `leaseway agent --frames DIR`: the real detector on the car's frames while it drives,
//! over a real etcd. A recording is written as the agent runs (as `qcar_agent.py --record`
//! does on the car): a car stands in the box ahead of the QCar. The agent must publish it
//! among its surroundings where it stands, give it a priority lease, and let it go once
//! the frames stop (nothing seen is not something there for ever).
//! Needs `scripts/model.sh` (the model, Debian's photos).

mod common;
use common::*;

use leaseway_core::{ParticipantKind, Vec2};
use leaseway_detector::recording::write_frame;
use leaseway_detector::render::{Placed, Sprites};
use leaseway_hil::perceive::LivePerception;
use leaseway_perception::ObjectClass;
use leaseway_store::{OpCounts, SurroundingObject};
use rand::SeedableRng;
use std::path::PathBuf;
use std::time::Duration;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn a_car_the_detector_sees_ahead_gets_a_priority_lease_and_is_let_go_when_the_frames_stop() {
    let HilStore {
        _etcd,
        _clock,
        base,
        kv,
        layout,
        store,
    } = hil_store();
    let mut ops = OpCounts::default();
    // The QCar stands 0.6 m before the box, heading north in the east lane (x = 1.8 on
    // the mat); a car stands in the box in its lane, 1.1 m ahead.
    let (server, _car) = fake_car_at(0.6, 0.0);
    let dir = std::env::temp_dir().join(format!("leaseway-live-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let index_path = dir.join("frames.jsonl");
    let mut index = std::fs::File::create(&index_path).unwrap();
    let sprites = Sprites::from_darknet_photos(&root().join(".cache/darknet/data"))
        .expect("Debian's darknet photos (run scripts/model.sh)");
    let live = LivePerception::start(&dir, &root(), None, true)
        .expect("the project's model (run scripts/model.sh)");
    let mut agent = agent_for(&server, &kv).with_perception(live);
    // The time base runs as a co-simulation's would, stepped here: left alone it stops
    // 10 s after its last step (its cap on running ahead), and so would the leases' clock.
    let t0 = std::time::Instant::now();
    let tick = |agent: &mut leaseway_hil::agent::Agent| {
        base.set(t0.elapsed().as_secs_f64());
        agent.tick();
        std::thread::sleep(Duration::from_millis(100));
    };
    let parked = Placed {
        class: ObjectClass::Car,
        pos: Vec2::new(1.8, 1.7),
        across: 0.55,
        deep: 0.1,
    };
    let pose = [1.8, 0.6, std::f64::consts::FRAC_PI_2];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for k in 0..12 {
        write_frame(
            &dir,
            &mut index,
            k,
            k as f64 * 0.1,
            pose,
            &[parked],
            &sprites,
            &mut rng,
        )
        .unwrap();
        tick(&mut agent);
    }
    // Published among its surroundings, where it stands (the mat's (1.8, 1.7) is the
    // intersection's (0.2, 0.1)).
    let prefix = format!("{}/car/qcar1/surrounding/", layout.prefix);
    let (kvs, _) = kv.get_prefix(&prefix).unwrap();
    let seen: Vec<(String, SurroundingObject)> = kvs
        .iter()
        .map(|x| {
            (
                x.key.clone(),
                serde_json::from_slice::<SurroundingObject>(&x.value).unwrap(),
            )
        })
        .collect();
    let cars: Vec<&(String, SurroundingObject)> = seen
        .iter()
        .filter(|(k, o)| k.contains("/cam") && o.kind == ParticipantKind::NonV2v)
        .collect();
    assert_eq!(cars.len(), 1, "one car seen: {seen:?}");
    let at = Vec2::new(cars[0].1.location[0], cars[0].1.location[1]);
    assert!(
        (at - Vec2::new(0.2, 0.1)).norm() < 0.15,
        "seen at {at:?}, stands at (0.2, 0.1)"
    );
    // A priority lease for it on the box (the lab's one block), and the QCar's own window
    // there after it: it waits for the car it saw.
    let table = store.read(&mut ops).unwrap();
    let leases: Vec<&leaseway_core::Lease> =
        table.blocks.iter().flat_map(|b| b.leases.iter()).collect();
    let theirs: Vec<&&leaseway_core::Lease> = leases
        .iter()
        .filter(|l| l.kind.has_priority() && l.owner.0.starts_with("qcar1/cam"))
        .collect();
    assert!(
        !theirs.is_empty(),
        "no priority lease for what it saw: {leases:?}"
    );
    let mine: Vec<&&leaseway_core::Lease> =
        leases.iter().filter(|l| &*l.owner.0 == "qcar1").collect();
    assert!(!mine.is_empty(), "{leases:?}");
    for m in &mine {
        for t in &theirs {
            assert!(
                m.window.start >= t.window.end || m.window.end <= t.window.start,
                "the QCar's window {:?} overlaps the seen car's {:?}",
                m.window,
                t.window
            );
        }
    }
    let r = agent.report();
    let p = r.perception.expect("perception counts");
    assert!(
        p.detector.offered >= 10 && p.detector.perceived >= 5,
        "{p:?}"
    );
    assert!(p.periods_with_tracks >= 5, "{p:?}");
    // The frames stop: after a second its tracks no longer count, and once its windows
    // have run out it holds nothing.
    for _ in 0..60 {
        tick(&mut agent);
    }
    let table = store.read(&mut ops).unwrap();
    let left: Vec<String> = table
        .blocks
        .iter()
        .flat_map(|b| b.leases.iter())
        .filter(|l| l.owner.0.starts_with("qcar1/cam"))
        .map(|l| format!("{} {:?}", l.owner.0, l.window))
        .collect();
    assert!(
        left.is_empty(),
        "still held for what is no longer seen: {left:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
