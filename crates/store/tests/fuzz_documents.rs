//! Whatever anyone writes under the lease prefix, a read gives a table whose every block is
//! in order and free of overlaps: a value that cannot be trusted is quarantined and
//! reported, never a panic, never an error that ends the run.

use leaseway_core::*;
use leaseway_store::*;
use proptest::prelude::*;
use std::sync::Arc;

fn store() -> (LeaseStore, Arc<MemoryKv>) {
    let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Grid { n: 2 })).unwrap();
    let kv = Arc::new(MemoryKv::new());
    (LeaseStore::new(kv.clone(), Layout::default(), ix), kv)
}

fn every_block_is_sound(t: &LeaseTable) -> Result<(), TestCaseError> {
    prop_assert!(t.overlaps().is_empty());
    for b in &t.blocks {
        prop_assert!(b.is_consistent());
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    #[test]
    fn any_bytes_in_a_block(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let (store, kv) = store();
        kv.put(&Layout::default().block_key("lab", "g0_0"), &bytes).unwrap();
        let t = store.read(&mut OpCounts::default()).unwrap();
        every_block_is_sound(&t)?;
    }

    #[test]
    fn any_leases_in_a_block(
        leases in proptest::collection::vec(
            (prop_oneof!["a", "b", "(quarantined)", ""], any::<i64>(), any::<i64>(), any::<bool>()),
            0..6,
        ),
        kind in prop_oneof!["v2v", "non-v2v", "pedestrian", "obstacle", "car"],
    ) {
        let (store, kv) = store();
        let list: Vec<String> = leases
            .iter()
            .map(|(o, s, e, c)| format!(r#"["{o}","{kind}",{s},{e},{c}]"#))
            .collect();
        let doc = format!("[{}]", list.join(","));
        kv.put(&Layout::default().block_key("lab", "g0_0"), doc.as_bytes()).unwrap();
        let mut ops = OpCounts::default();
        let t = store.read(&mut ops).unwrap();
        every_block_is_sound(&t)?;
        // Whatever was there, the repair leaves a value every reader takes as it is.
        store.repair(&mut None, &mut ops).unwrap();
        let other = LeaseStore::new(kv.clone(), Layout::default(), store.intersection().clone());
        every_block_is_sound(&other.read(&mut ops).unwrap())?;
        prop_assert!(other.faults().is_empty(), "{:?}", other.faults());
    }
}
