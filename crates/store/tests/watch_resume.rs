//! A watch that ends (its etcd restarted) starts again from the revision its copy holds:
//! what was written meanwhile arrives with no read, deletes included.

use leaseway_core::{Intersection, IntersectionSpec};
use leaseway_store::*;
use std::time::{Duration, Instant};

#[test]
fn a_watch_cut_by_an_etcd_restart_resumes_from_its_revision_without_reading() {
    let mut cluster = EtcdCluster::start(1).expect("etcd (scripts/setup.sh)");
    let kv = std::sync::Arc::new(
        EtcdKv::connect(shared_runtime().unwrap(), &cluster.client_urls()).unwrap(),
    );
    let ix =
        Intersection::build(IntersectionSpec::lab(leaseway_core::BlockLayout::Single)).unwrap();
    let prefix = "/resume/".to_string();
    let store = LeaseStore::new(
        kv.clone(),
        Layout {
            prefix: prefix.clone(),
        },
        ix,
    );
    let mut ops = OpCounts::default();
    let mut m = Mirror::start(&store, &prefix, &mut ops).unwrap();
    kv.put("/resume/a", b"1").unwrap();
    kv.put("/resume/gone", b"2").unwrap();
    let holds = |m: &mut Mirror, ops: &mut OpCounts, key: &str, want: Option<&[u8]>| {
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            // A cut watch is an error until etcd is back; then the copy catches up.
            let _ = m.sync_or_resume(&*kv, ops);
            if m.get(key).map(|(v, _)| v) == want {
                return true;
            }
            if Instant::now() > deadline {
                return false;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    assert!(holds(&mut m, &mut ops, "/resume/gone", Some(b"2")));
    // The member dies: the watch ends. It comes back on its own data; meanwhile (as far
    // as the copy knows) a key is written and another deleted.
    cluster.kill(0);
    let deadline = Instant::now() + Duration::from_secs(30);
    while m.sync(&mut ops).is_ok() {
        assert!(Instant::now() < deadline, "the watch did not end");
        std::thread::sleep(Duration::from_millis(20));
    }
    cluster.restart(0).unwrap();
    kv.put("/resume/b", b"3").unwrap();
    kv.txn_with_deletes(&[], &[], &["/resume/gone".to_string()])
        .unwrap();
    let reads = ops.reads;
    assert!(
        holds(&mut m, &mut ops, "/resume/b", Some(b"3")),
        "the write made while cut"
    );
    assert!(
        holds(&mut m, &mut ops, "/resume/gone", None),
        "the delete made while cut"
    );
    assert_eq!(m.get("/resume/a").map(|(v, _)| v), Some(&b"1"[..]));
    assert_eq!(ops.reads, reads, "caught up by watch, not by a read");
    assert_eq!(ops.watch_resumes, 1, "{ops:?}");
}
