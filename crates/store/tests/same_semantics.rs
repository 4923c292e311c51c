//! The same cases against the in-memory store and a real etcd.

mod common;
use leaseway_core::*;
use leaseway_store::quarantine::QUARANTINE_OWNER;
use leaseway_store::*;

fn lab() -> (Intersection, Scheduler) {
    let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Grid { n: 2 })).unwrap();
    let s = Scheduler::new(ix.clone(), SchedulerConfig::lab(Policy::Lease)).unwrap();
    (ix, s)
}

fn car(ix: &Intersection, id: &str, from: Approach) -> Participant {
    Participant {
        id: id.into(),
        kind: ParticipantKind::V2v,
        path: ix.find_path(from, 0, Turn::Straight).unwrap().id,
        s: 0.5,
        speed: 0.3,
        seen_at: None,
        follows: None,
    }
}

#[test]
fn commit_then_read_round_trips() {
    let (ix, sched) = lab();
    for b in common::backends() {
        let store = LeaseStore::new(b.kv.clone(), Layout::default(), ix.clone());
        let mut ops = OpCounts::default();
        let d = store
            .step(
                &sched,
                Time(0),
                &[car(&ix, "a", Approach::South)],
                3,
                &mut ops,
            )
            .unwrap();
        let back = store.read(&mut ops).unwrap();
        assert_eq!(
            back.windows_of(&"a".into()),
            d.table.windows_of(&"a".into()),
            "{}",
            b.name
        );
        assert!(
            back.blocks.iter().any(|bl| bl.version > 0),
            "{}: versions read",
            b.name
        );
    }
}

#[test]
fn stale_read_loses_the_race_and_writes_nothing() {
    let (ix, sched) = lab();
    for b in common::backends() {
        let store = LeaseStore::new(b.kv.clone(), Layout::default(), ix.clone());
        let mut ops = OpCounts::default();
        let read = store.read(&mut ops).unwrap();
        // Two cars decide on the same read; the second commit must fail.
        let da = sched.decide(Time(0), &[car(&ix, "a", Approach::South)], &read);
        let db = sched.decide(Time(0), &[car(&ix, "b", Approach::West)], &read);
        assert!(
            matches!(
                store.commit(&read, &da.table, &mut ops).unwrap(),
                CommitOutcome::Committed(_)
            ),
            "{}",
            b.name
        );
        assert_eq!(
            store.commit(&read, &db.table, &mut ops).unwrap(),
            CommitOutcome::Conflict,
            "{}",
            b.name
        );
        let now = store.read(&mut ops).unwrap();
        assert!(
            now.windows_of(&"b".into()).is_empty(),
            "{}: loser wrote nothing",
            b.name
        );
        assert!(
            !now.windows_of(&"a".into()).is_empty(),
            "{}: winner kept",
            b.name
        );
        // Retrying through `step` resolves it.
        store
            .step(
                &sched,
                Time(0),
                &[car(&ix, "b", Approach::West)],
                3,
                &mut ops,
            )
            .unwrap();
        let t = store.read(&mut ops).unwrap();
        assert!(!t.windows_of(&"a".into()).is_empty() && !t.windows_of(&"b".into()).is_empty());
        assert!(t.overlaps().is_empty(), "{}", b.name);
    }
}

#[test]
fn an_undecodable_value_quarantines_its_block_and_nothing_is_lost() {
    let (ix, sched) = lab();
    for b in common::backends() {
        let store = LeaseStore::new(b.kv.clone(), Layout::default(), ix.clone());
        let mut ops = OpCounts::default();
        let a = car(&ix, "a", Approach::South);
        let d = store
            .step(&sched, Time(0), std::slice::from_ref(&a), 3, &mut ops)
            .unwrap();
        let held = d.table.windows_of(&"a".into());
        let (block, _) = held[0];
        let bad_key = store.block_key(block).to_string();
        b.kv.put(&bad_key, b"leases: [yaml from another tool]")
            .unwrap();
        // The table still reads; the block keeps a's lease and is held for nobody else.
        let t = store.read(&mut ops).unwrap();
        assert_eq!(t.windows_of(&"a".into()), held, "{}", b.name);
        let faults = store.faults();
        assert_eq!(faults.len(), 1, "{}: {faults:?}", b.name);
        assert_eq!(faults[0].key, bad_key);
        assert!(faults[0].repaired_at.is_none());
        let west = car(&ix, "b", Approach::West);
        let d = store
            .step(&sched, Time(0), std::slice::from_ref(&west), 3, &mut ops)
            .unwrap();
        assert!(
            d.table
                .windows_of(&"b".into())
                .iter()
                .all(|(x, _)| *x != block),
            "{}: b was given the quarantined block",
            b.name
        );
        // The repair writes the leases as they were, guarded; the block is free again.
        let mut watch = None;
        let repaired = store
            .repair(&mut watch, &mut ops)
            .unwrap()
            .expect("a repair");
        assert!(repaired
            .windows_of(&"a".into())
            .iter()
            .any(|(x, _)| *x == block));
        let (kvs, _) = b.kv.get_prefix(&bad_key).unwrap();
        let doc = String::from_utf8_lossy(&kvs[0].value).to_string();
        assert!(
            doc.contains("[\"a\",") && !doc.contains(QUARANTINE_OWNER),
            "{doc}"
        );
        assert!(store.faults()[0].repaired_at.is_some(), "{}", b.name);
        assert!(store.repair(&mut watch, &mut ops).unwrap().is_none());
        // A key naming no block is recorded and left out.
        b.kv.put(&Layout::default().block_key("lab", "zz"), b"[]")
            .unwrap();
        store.read(&mut ops).unwrap();
        assert!(store
            .faults()
            .iter()
            .any(|f| f.why.contains("no block `zz`")));
    }
}

#[test]
fn a_forged_lease_for_ever_on_every_block_is_quarantined_and_repaired() {
    let (ix, sched) = lab();
    for b in common::backends() {
        let store = LeaseStore::new(b.kv.clone(), Layout::default(), ix.clone());
        let mut ops = OpCounts::default();
        let a = car(&ix, "a", Approach::South);
        let d = store
            .step(&sched, Time(0), std::slice::from_ref(&a), 3, &mut ops)
            .unwrap();
        let held = d.table.windows_of(&"a".into());
        let forged = r#"[["x","v2v",0,1000000000000,true]]"#;
        for bl in &ix.blocks {
            b.kv.put(store.block_key(bl.id), forged.as_bytes()).unwrap();
        }
        let t = store.read(&mut ops).unwrap();
        assert_eq!(store.faults().len(), ix.blocks.len(), "{}", b.name);
        assert!(store.faults()[0].why.contains("longer than any lease"));
        assert_eq!(t.windows_of(&"a".into()), held, "{}", b.name);
        let mut watch = None;
        let t = store
            .repair(&mut watch, &mut ops)
            .unwrap()
            .expect("a repair");
        assert_eq!(t.windows_of(&"a".into()), held);
        assert!(t.windows_of(&"x".into()).is_empty(), "{}", b.name);
        assert!(store.faults().iter().all(|f| f.repaired_at.is_some()));
        // Read back from the store by another process: as repaired.
        let other = LeaseStore::new(b.kv.clone(), Layout::default(), ix.clone());
        let back = other.read(&mut ops).unwrap();
        assert_eq!(back.windows_of(&"a".into()), held);
        assert!(other.faults().is_empty(), "{}", b.name);
    }
}

#[test]
fn a_repair_loses_to_a_write_made_after_the_bad_value() {
    let (ix, sched) = lab();
    for b in common::backends() {
        let store = LeaseStore::new(b.kv.clone(), Layout::default(), ix.clone());
        let mut ops = OpCounts::default();
        store
            .step(
                &sched,
                Time(0),
                &[car(&ix, "a", Approach::South)],
                3,
                &mut ops,
            )
            .unwrap();
        let key = store.block_key(BlockId(0)).to_string();
        b.kv.put(&key, b"junk").unwrap();
        store.read(&mut ops).unwrap();
        // Someone else writes a good value before the repair: it is kept.
        let good = "[]";
        b.kv.put(&key, good.as_bytes()).unwrap();
        let mut watch = None;
        store.repair(&mut watch, &mut ops).unwrap();
        let (kvs, _) = b.kv.get_prefix(&key).unwrap();
        assert_eq!(kvs[0].value, good.as_bytes(), "{}", b.name);
        assert!(store.repair(&mut watch, &mut ops).unwrap().is_none());
    }
}

#[test]
fn watch_sees_every_commit_in_order() {
    let (ix, sched) = lab();
    for b in common::backends() {
        let store = LeaseStore::new(b.kv.clone(), Layout::default(), ix.clone());
        let rx = store.watch(0).unwrap();
        let mut ops = OpCounts::default();
        for (i, from) in [Approach::South, Approach::West, Approach::North]
            .into_iter()
            .enumerate()
        {
            store
                .step(
                    &sched,
                    Time(0),
                    &[car(&ix, &format!("c{i}"), from)],
                    5,
                    &mut ops,
                )
                .unwrap();
        }
        let mut revs = Vec::new();
        while let Ok(ev) = rx.recv_timeout(std::time::Duration::from_secs(3)) {
            revs.push(ev.revision);
            if String::from_utf8_lossy(ev.value.as_deref().unwrap_or_default()).contains("c2") {
                break;
            }
        }
        assert!(revs.len() >= 3, "{}: {revs:?}", b.name);
        assert!(
            revs.windows(2).all(|w| w[0] <= w[1]),
            "{}: in order {revs:?}",
            b.name
        );
    }
}

#[test]
fn unreachable_etcd_is_a_clear_error() {
    let rt = shared_runtime().unwrap();
    // A port nobody listens on.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let url = format!("http://127.0.0.1:{port}");
    let r = EtcdKv::connect(rt, std::slice::from_ref(&url))
        .and_then(|kv| kv.get_prefix("/x").map(|_| ()));
    let err = r.unwrap_err().to_string();
    assert!(err.contains(&url) && err.contains("unavailable"), "{err}");
}

#[test]
fn publish_writes_state_and_surroundings_in_one_request() {
    let (ix, _) = lab();
    for b in common::backends() {
        let store = LeaseStore::new(b.kv.clone(), Layout::default(), ix.clone());
        let mut ops = OpCounts::default();
        let st = VehicleState {
            name: "a".into(),
            kind: ParticipantKind::V2v,
            location: [0.2, -1.0],
            speed: [0.0, 0.3],
            heading: 1.57,
            path: "s0-straight".into(),
            s: 1.2,
            stage: Phase::Planning,
            time: Time(500),
        };
        let seen = SurroundingObject {
            kind: ParticipantKind::Pedestrian,
            location: [1.0, 1.0],
            speed: [0.0, 0.0],
            time: Time(500),
        };
        store
            .publish(&st, &[("p1", seen.clone()), ("p2", seen.clone())], &mut ops)
            .unwrap();
        assert_eq!(ops.puts, 1, "{}: one request", b.name);
        let (kvs, _) = b.kv.get_prefix("/leaseway/car/a/").unwrap();
        let keys: Vec<&str> = kvs.iter().map(|k| k.key.as_str()).collect();
        assert_eq!(
            keys,
            [
                "/leaseway/car/a/state",
                "/leaseway/car/a/surrounding/p1",
                "/leaseway/car/a/surrounding/p2"
            ],
            "{}",
            b.name
        );
        let back: VehicleState = serde_json::from_slice(&kvs[0].value).unwrap();
        assert_eq!(back, st, "{}", b.name);
        // What it no longer reports is deleted in the same request; a new handle (an
        // agent restarted) finds what its predecessor published and deletes that too.
        let keys = |b: &common::Backend| -> Vec<String> {
            let (kvs, _) = b.kv.get_prefix("/leaseway/car/a/surrounding/").unwrap();
            kvs.iter().map(|k| k.key.clone()).collect()
        };
        let before = ops.puts;
        store
            .publish(&st, &[("p2", seen.clone())], &mut ops)
            .unwrap();
        assert_eq!(ops.puts, before + 1, "{}: still one request", b.name);
        assert_eq!(keys(&b), ["/leaseway/car/a/surrounding/p2"], "{}", b.name);
        // The same objects again (nothing to delete), then another one in their place.
        store
            .publish(&st, &[("p2", seen.clone())], &mut ops)
            .unwrap();
        assert_eq!(keys(&b), ["/leaseway/car/a/surrounding/p2"], "{}", b.name);
        store
            .publish(&st, &[("p3", seen.clone())], &mut ops)
            .unwrap();
        assert_eq!(keys(&b), ["/leaseway/car/a/surrounding/p3"], "{}", b.name);
        let again = LeaseStore::new(b.kv.clone(), Layout::default(), ix.clone());
        again.publish(&st, &[], &mut ops).unwrap();
        assert!(keys(&b).is_empty(), "{}: {:?}", b.name, keys(&b));
        // Changed blocks are decoded again: a second writer's lease is seen.
        let mut other = store.read(&mut ops).unwrap();
        other.block_mut(BlockId(0)).insert(Lease::new(
            "z".into(),
            ParticipantKind::V2v,
            Window::new(Time(0), Time(10)),
        ));
        let before = store.read(&mut ops).unwrap();
        assert!(matches!(
            store.commit(&before, &other, &mut ops).unwrap(),
            CommitOutcome::Committed(_)
        ));
        assert!(
            store
                .read(&mut ops)
                .unwrap()
                .block(BlockId(0))
                .of(&"z".into())
                .is_some(),
            "{}",
            b.name
        );
    }
}

#[test]
fn a_cached_table_is_as_safe_as_a_fresh_read() {
    let (ix, sched) = lab();
    for b in common::backends() {
        let store = LeaseStore::new(b.kv.clone(), Layout::default(), ix.clone());
        let mut ops = OpCounts::default();
        let mut cache = None;
        // a applies through the cache; the cache then holds what was committed, with versions.
        let da = store
            .step_cached(
                &mut cache,
                &sched,
                Time(0),
                &[car(&ix, "a", Approach::South)],
                3,
                &mut ops,
            )
            .unwrap();
        let fresh = store.read(&mut ops).unwrap();
        assert_eq!(
            cache
                .as_ref()
                .unwrap()
                .blocks
                .iter()
                .map(|x| x.version)
                .collect::<Vec<_>>(),
            fresh.blocks.iter().map(|x| x.version).collect::<Vec<_>>(),
            "{}",
            b.name
        );
        // Another writer (a physical car's agent) commits behind the cache's back.
        let other = store
            .step(
                &sched,
                Time(0),
                &[car(&ix, "w", Approach::West)],
                3,
                &mut ops,
            )
            .unwrap();
        // c decides on the stale cache: its commit loses the race, it re-reads, and
        // nobody's lease is lost.
        let before = ops.conflicts;
        store
            .step_cached(
                &mut cache,
                &sched,
                Time(0),
                &[car(&ix, "c", Approach::North)],
                3,
                &mut ops,
            )
            .unwrap();
        let t = store.read(&mut ops).unwrap();
        for (id, d) in [("a", &da), ("w", &other)] {
            assert_eq!(
                t.windows_of(&id.into()),
                d.table.windows_of(&id.into()),
                "{}: {id} kept",
                b.name
            );
        }
        assert!(!t.windows_of(&"c".into()).is_empty(), "{}", b.name);
        assert!(
            ops.conflicts > before,
            "{}: the stale cache lost a race",
            b.name
        );
        assert!(t.overlaps().is_empty());
    }
}

#[test]
fn many_cars_publish_in_chunks_etcd_accepts() {
    let (ix, _) = lab();
    for b in common::backends() {
        let store = LeaseStore::new(b.kv.clone(), Layout::default(), ix.clone());
        let mut ops = OpCounts::default();
        // 60 cars with 2 objects each: 180 puts, more than etcd's 128 per transaction.
        let cars: Vec<(VehicleState, Vec<(String, SurroundingObject)>)> = (0..60)
            .map(|i| {
                let st = VehicleState {
                    name: format!("c{i}"),
                    kind: ParticipantKind::V2v,
                    location: [0.2, -1.0],
                    speed: [0.0, 0.3],
                    heading: 1.57,
                    path: "s0-straight".into(),
                    s: 1.2,
                    stage: Phase::Planning,
                    time: Time(500),
                };
                let o = SurroundingObject {
                    kind: ParticipantKind::Pedestrian,
                    location: [1.0, 1.0],
                    speed: [0.0, 0.0],
                    time: Time(500),
                };
                (
                    st,
                    vec![("p1".to_string(), o.clone()), ("p2".to_string(), o)],
                )
            })
            .collect();
        store.publish_many(&cars, &mut ops).unwrap();
        assert_eq!(ops.puts, 2, "{}: two requests", b.name);
        let (kvs, _) = b.kv.get_prefix("/leaseway/car/").unwrap();
        assert_eq!(kvs.len(), 180, "{}", b.name);
        let back: VehicleState = serde_json::from_slice(
            &kvs.iter()
                .find(|k| k.key == "/leaseway/car/c59/state")
                .unwrap()
                .value,
        )
        .unwrap();
        assert_eq!(back, cars[59].0, "{}", b.name);
        // The next round reports p2 only: every p1 goes (its own requests, 128 a time).
        let fewer: Vec<_> = cars
            .iter()
            .map(|(st, o)| (st.clone(), vec![o[1].clone()]))
            .collect();
        store.publish_many(&fewer, &mut ops).unwrap();
        let (kvs, _) = b.kv.get_prefix("/leaseway/car/").unwrap();
        assert_eq!(kvs.len(), 120, "{}", b.name);
        assert!(!kvs.iter().any(|k| k.key.ends_with("/p1")), "{}", b.name);
    }
}

/// Polls `f` for up to 3 s (a watch delivers asynchronously).
fn eventually(mut f: impl FnMut() -> bool) -> bool {
    for _ in 0..300 {
        if f() {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    false
}

#[test]
fn a_watched_table_follows_other_writers_without_reading() {
    let (ix, sched) = lab();
    for b in common::backends() {
        let prefix = Layout {
            prefix: format!("/watched-{}", b.name),
        };
        let mine = LeaseStore::new(b.kv.clone(), prefix.clone(), ix.clone());
        let other = LeaseStore::new(b.kv.clone(), prefix, ix.clone());
        let (mut ops, mut theirs) = (OpCounts::default(), OpCounts::default());
        // A lease from before the watch starts, and one after.
        other
            .step(
                &sched,
                Time(0),
                &[car(&ix, "early", Approach::West)],
                5,
                &mut theirs,
            )
            .unwrap();
        let mut w = Some(TableWatch::start(&mine, &mut ops).unwrap());
        let d = other
            .step(
                &sched,
                Time(0),
                &[car(&ix, "late", Approach::South)],
                5,
                &mut theirs,
            )
            .unwrap();
        assert!(!d.table.windows_of(&"late".into()).is_empty());
        let truth = other.read(&mut theirs).unwrap();
        assert!(
            eventually(|| mine.table_watched(&mut w, &mut ops).unwrap() == truth),
            "{}: the watch delivers the other writer's commit",
            b.name
        );
        assert_eq!(ops.reads, 1, "{}: one read, to start the watch", b.name);
        // Deciding from the watch: its own commit is in the copy at once, with versions
        // that let the next commit through.
        let me = car(&ix, "me", Approach::North);
        let d = mine
            .step_watched(
                &mut w,
                &sched,
                Time(100),
                std::slice::from_ref(&me),
                5,
                &mut ops,
            )
            .unwrap();
        assert!(!d.table.windows_of(&"me".into()).is_empty(), "{}", b.name);
        let copy = mine.table_watched(&mut w, &mut ops).unwrap();
        assert_eq!(
            copy.windows_of(&"me".into()),
            d.table.windows_of(&"me".into()),
            "{}",
            b.name
        );
        let moved = Participant { s: 0.55, ..me };
        mine.step_watched(&mut w, &sched, Time(200), &[moved], 5, &mut ops)
            .unwrap();
        assert_eq!(ops.conflicts, 0, "{}: no race lost against itself", b.name);
        let fin = other.read(&mut theirs).unwrap();
        assert!(fin.overlaps().is_empty(), "{}", b.name);
        for id in ["early", "late", "me"] {
            assert!(
                !fin.windows_of(&id.into()).is_empty(),
                "{}: {id}'s lease kept",
                b.name
            );
        }
    }
}

#[test]
fn a_lagging_watch_loses_its_race_and_overwrites_nothing() {
    let (ix, sched) = lab();
    for b in common::backends() {
        let prefix = Layout {
            prefix: format!("/lagging-{}", b.name),
        };
        let mine = LeaseStore::new(b.kv.clone(), prefix.clone(), ix.clone());
        let other = LeaseStore::new(b.kv.clone(), prefix, ix.clone());
        let (mut ops, mut theirs) = (OpCounts::default(), OpCounts::default());
        let mut w = Some(TableWatch::start(&mine, &mut ops).unwrap());
        let stale = mine.table_watched(&mut w, &mut ops).unwrap();
        // Someone takes the block this car wants; this car decides on its old copy.
        other
            .step(
                &sched,
                Time(0),
                &[car(&ix, "first", Approach::South)],
                5,
                &mut theirs,
            )
            .unwrap();
        let d = sched.decide(Time(0), &[car(&ix, "second", Approach::South)], &stale);
        assert_eq!(
            mine.commit(&stale, &d.table, &mut ops).unwrap(),
            CommitOutcome::Conflict,
            "{}",
            b.name
        );
        // step_watched reads again after a lost race; both leases end up in the table,
        // one after the other.
        mine.step_watched(
            &mut w,
            &sched,
            Time(0),
            &[car(&ix, "second", Approach::South)],
            5,
            &mut ops,
        )
        .unwrap();
        let fin = other.read(&mut theirs).unwrap();
        assert!(fin.overlaps().is_empty(), "{}", b.name);
        assert!(
            !fin.windows_of(&"first".into()).is_empty()
                && !fin.windows_of(&"second".into()).is_empty(),
            "{}",
            b.name
        );
    }
}

#[test]
fn a_bad_value_arriving_by_watch_quarantines_its_block() {
    let (ix, _) = lab();
    for b in common::backends() {
        let layout = Layout {
            prefix: format!("/badwatch-{}", b.name),
        };
        let store = LeaseStore::new(b.kv.clone(), layout.clone(), ix.clone());
        let mut ops = OpCounts::default();
        let mut w = TableWatch::start(&store, &mut ops).unwrap();
        let key = layout.block_key("lab", "g0_0");
        b.kv.put(&key, b"not a lease document").unwrap();
        let block = ix.blocks.iter().find(|x| x.name == "g0_0").unwrap().id;
        assert!(
            eventually(|| w
                .table(&store, &mut ops)
                .unwrap()
                .block(block)
                .leases
                .iter()
                .any(quarantine::is_filler)),
            "{}",
            b.name
        );
        assert!(store.faults().iter().any(|f| f.key == key), "{}", b.name);
    }
}

#[test]
fn a_watched_table_kept_decoded_still_follows_other_writers_and_bad_values() {
    // The co-simulation's path: the table from the watch, agents deciding on a cached
    // copy, the copy noted back; the next step's table is the noted one without a decode,
    // until another writer's commit (or a bad value) arrives.
    let (ix, sched) = lab();
    for b in common::backends() {
        let layout = Layout {
            prefix: format!("/kept-{}", b.name),
        };
        let mine = LeaseStore::new(b.kv.clone(), layout.clone(), ix.clone());
        let other = LeaseStore::new(b.kv.clone(), layout.clone(), ix.clone());
        let (mut ops, mut theirs) = (OpCounts::default(), OpCounts::default());
        let mut w = TableWatch::start(&mine, &mut ops).unwrap();
        let mut cache = Some(w.table(&mine, &mut ops).unwrap());
        let me = car(&ix, "me", Approach::North);
        mine.step_cached(&mut cache, &sched, Time(0), &[me], 5, &mut ops)
            .unwrap();
        let noted = cache.unwrap();
        w.note_table(&mine, &noted);
        assert!(!noted.windows_of(&"me".into()).is_empty(), "{}", b.name);
        assert_eq!(w.table(&mine, &mut ops).unwrap(), noted, "{}", b.name);
        assert_eq!(
            other.read(&mut theirs).unwrap(),
            noted,
            "{}: the noted copy is the store's table",
            b.name
        );
        other
            .step(
                &sched,
                Time(0),
                &[car(&ix, "late", Approach::South)],
                5,
                &mut theirs,
            )
            .unwrap();
        let truth = other.read(&mut theirs).unwrap();
        assert!(
            eventually(|| w.table(&mine, &mut ops).unwrap() == truth),
            "{}: the other writer's commit replaces the kept copy",
            b.name
        );
        let key = layout.block_key("lab", "g0_0");
        b.kv.put(&key, b"not a lease document").unwrap();
        assert!(
            eventually(|| {
                w.table(&mine, &mut ops).unwrap();
                mine.faults().iter().any(|f| f.key == key)
            }),
            "{}: a bad value is reported, not hidden by the kept copy",
            b.name
        );
    }
}

#[test]
fn a_car_that_sees_more_objects_than_one_transaction_takes_publishes_them_all() {
    let (ix, _) = lab();
    for b in common::backends() {
        let store = LeaseStore::new(b.kv.clone(), Layout::default(), ix.clone());
        let mut ops = OpCounts::default();
        let st = VehicleState {
            name: "many".into(),
            kind: ParticipantKind::V2v,
            location: [0.2, -1.0],
            speed: [0.0, 0.3],
            heading: 1.57,
            path: "s0-straight".into(),
            s: 1.2,
            stage: Phase::Planning,
            time: Time(500),
        };
        let seen = SurroundingObject {
            kind: ParticipantKind::Pedestrian,
            location: [1.0, 1.0],
            speed: [0.0, 0.0],
            time: Time(500),
        };
        let ids: Vec<String> = (0..300).map(|i| format!("p{i:03}")).collect();
        let objects: Vec<(&str, SurroundingObject)> =
            ids.iter().map(|id| (id.as_str(), seen.clone())).collect();
        store.publish(&st, &objects, &mut ops).unwrap();
        let count = |b: &common::Backend| b.kv.get_prefix("/leaseway/car/many/").unwrap().0.len();
        assert_eq!(count(&b), 301, "{}: the state and 300 objects", b.name);
        // And all of them gone again, when it no longer sees them.
        store.publish(&st, &[], &mut ops).unwrap();
        assert_eq!(count(&b), 1, "{}: the state alone", b.name);
    }
}

#[test]
fn a_beacon_sends_a_state_or_object_again_only_when_dead_reckoning_would_be_off() {
    let (ix, _) = lab();
    for b in common::backends() {
        let store = LeaseStore::new(b.kv.clone(), Layout::default(), ix.clone())
            .with_beacon(leaseway_store::Beacon::at_scale(1.0));
        let mut ops = OpCounts::default();
        let at = |y: f64, ms: i64| VehicleState {
            name: "a".into(),
            kind: ParticipantKind::V2v,
            location: [0.2, y],
            speed: [0.0, 0.3],
            heading: 1.57,
            path: "s0-straight".into(),
            s: y + 2.25,
            stage: Phase::Planning,
            time: Time(ms),
        };
        let walker = |ms: i64| SurroundingObject {
            kind: ParticipantKind::Pedestrian,
            location: [1.0, 1.0],
            speed: [0.0, 0.0],
            time: Time(ms),
        };
        let stored = |key: &str| -> serde_json::Value {
            let (kvs, _) = b.kv.get_prefix(key).unwrap();
            serde_json::from_slice(&kvs[0].value).unwrap()
        };
        store
            .publish(&at(-1.0, 0), &[("p1", walker(0))], &mut ops)
            .unwrap();
        let puts = ops.puts;
        // 0.3 m/s for 100 ms is where it was reckoned to be: nothing goes.
        store
            .publish(&at(-0.97, 100), &[("p1", walker(100))], &mut ops)
            .unwrap();
        assert_eq!(ops.puts, puts, "{}: nothing due", b.name);
        assert_eq!(stored("/leaseway/car/a/state")["time"], 0, "{}", b.name);
        // It stopped: 3 cm off the reckoning after 200 ms.
        store
            .publish(&at(-0.97, 200), &[("p1", walker(200))], &mut ops)
            .unwrap();
        assert_eq!(stored("/leaseway/car/a/state")["time"], 200, "{}", b.name);
        assert_eq!(
            stored("/leaseway/car/a/surrounding/p1")["time"],
            0,
            "{}",
            b.name
        );
        // A second on, the standing walker is sent again (its heartbeat); gone, deleted.
        store
            .publish(&at(-0.97, 1000), &[("p1", walker(1000))], &mut ops)
            .unwrap();
        assert_eq!(
            stored("/leaseway/car/a/surrounding/p1")["time"],
            1000,
            "{}",
            b.name
        );
        store.publish(&at(-0.97, 1100), &[], &mut ops).unwrap();
        let (kvs, _) = b.kv.get_prefix("/leaseway/car/a/surrounding/").unwrap();
        assert!(kvs.is_empty(), "{}", b.name);
        // Seen again, it is sent at once.
        store
            .publish(&at(-0.97, 1200), &[("p1", walker(1200))], &mut ops)
            .unwrap();
        assert_eq!(
            stored("/leaseway/car/a/surrounding/p1")["time"],
            1200,
            "{}",
            b.name
        );
        // A new stage goes at once.
        let crossing = VehicleState {
            stage: Phase::Crossing,
            ..at(-0.97, 1300)
        };
        store
            .publish(&crossing, &[("p1", walker(1300))], &mut ops)
            .unwrap();
        assert_eq!(
            stored("/leaseway/car/a/state")["stage"],
            "crossing",
            "{}",
            b.name
        );
    }
}

#[test]
fn a_mirror_that_waits_for_a_revision_holds_every_change_of_it() {
    let (ix, _) = lab();
    for b in common::backends() {
        let prefix = format!("/waits-{}/", b.name);
        let store = LeaseStore::new(
            b.kv.clone(),
            Layout {
                prefix: prefix.clone(),
            },
            ix.clone(),
        );
        let mut ops = OpCounts::default();
        let mut m = Mirror::start(&store, &prefix, &mut ops).unwrap();
        let start = m.revision();
        // Many keys in each transaction, each waited for at once: a copy that has one
        // event of a revision does not yet hold the revision.
        let mut last = start;
        for t in 0..20 {
            let puts: Vec<(String, Vec<u8>)> = (0..60)
                .map(|k| (format!("{prefix}k{t}-{k}"), vec![b'x'; 100]))
                .collect();
            last = b.kv.txn(&[], &puts).unwrap().expect("no guards");
            m.wait_for(last, std::time::Duration::from_secs(10), &mut ops)
                .unwrap();
            assert!(m.revision() >= last, "{}", b.name);
            assert_eq!(
                m.iter().count(),
                (t + 1) * 60,
                "{}: every key of every transaction up to {t}",
                b.name
            );
        }
        // A revision nobody writes is not waited for for ever.
        let e = m
            .wait_for(last + 100, std::time::Duration::from_millis(200), &mut ops)
            .unwrap_err();
        assert!(e.to_string().contains("did not deliver"), "{e}");
    }
}
