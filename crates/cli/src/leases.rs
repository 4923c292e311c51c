//! `leaseway leases`: the live lease table, per block.

use crate::cli::{LeasesArgs, Scale};
use anyhow::{Context, Result};
use leaseway_core::*;
use leaseway_store::*;
use std::sync::Arc;

pub fn run(args: LeasesArgs) -> Result<std::process::ExitCode> {
    let layout = if args.grid == 0 {
        BlockLayout::Single
    } else {
        BlockLayout::Grid { n: args.grid }
    };
    let spec = match args.scale {
        Scale::Lab => IntersectionSpec::lab(layout),
        Scale::City => IntersectionSpec::city(layout),
    };
    let ix = Intersection::build(spec)?;
    let kv: Arc<dyn Kv> =
        Arc::new(EtcdKv::connect(shared_runtime()?, &args.etcd).context("connecting to etcd")?);
    let store = LeaseStore::new(
        kv,
        Layout {
            prefix: args.prefix.clone(),
        },
        ix.clone(),
    );
    let rx = if args.watch {
        Some(store.watch(0)?)
    } else {
        None
    };
    loop {
        let table = store.read(&mut OpCounts::default()).with_context(|| {
            format!(
                "reading the lease table under {}",
                store.layout().lease_prefix(&ix.spec.name)
            )
        })?;
        print(&ix, &table);
        let Some(rx) = &rx else { break };
        // Block until something changes, then drain what else arrived meanwhile.
        if rx.recv().is_err() {
            anyhow::bail!("the etcd watch ended");
        }
        while rx.try_recv().is_ok() {}
        println!();
    }
    Ok(std::process::ExitCode::SUCCESS)
}

fn print(ix: &Intersection, t: &LeaseTable) {
    println!("intersection {} ({} blocks)", ix.spec.name, ix.blocks.len());
    println!(
        "{:<8} {:<14} {:<11} {:>9} {:>9} {:>8}",
        "block", "owner", "kind", "start s", "end s", "length"
    );
    let mut any = false;
    for (b, bl) in ix.blocks.iter().zip(&t.blocks) {
        for l in bl.leases.iter() {
            any = true;
            let kind = match l.kind {
                ParticipantKind::V2v => "v2v",
                ParticipantKind::NonV2v => "non-v2v",
                ParticipantKind::Pedestrian => "pedestrian",
                ParticipantKind::Obstacle => "obstacle",
            };
            println!(
                "{:<8} {:<14} {:<11} {:>9.3} {:>9.3} {:>8.3}",
                b.name,
                l.owner.0,
                kind,
                l.window.start.secs(),
                l.window.end.secs(),
                l.window.len().secs()
            );
        }
    }
    if !any {
        println!("(no leases)");
    }
}
