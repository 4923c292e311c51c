//! `leaseway bench`: scheduler decision time, and lease operations through the etcd
//! store against raw etcd puts of the same size, measured in the same run.

use crate::cli::BenchArgs;
use anyhow::{Context, Result};
use leaseway_core::*;
use leaseway_store::*;
use std::sync::{Arc, Barrier};
use std::time::Instant;

pub fn run(args: BenchArgs) -> Result<std::process::ExitCode> {
    if let Some(sc) = &args.cosim {
        return crate::benchcosim::run(sc, args.duration);
    }
    if args.perception {
        crate::benchperception::run()?;
        return Ok(std::process::ExitCode::SUCCESS);
    }
    if let Some(n) = args.qcars {
        crate::benchqcar::run(n, args.duration.unwrap_or(20.0))?;
        return Ok(std::process::ExitCode::SUCCESS);
    }
    decision_bench()?;
    if !args.no_etcd {
        etcd_bench(args.ops)?;
    }
    Ok(std::process::ExitCode::SUCCESS)
}

fn decision_bench() -> Result<()> {
    let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 }))?;
    let sched = Scheduler::new(ix.clone(), SchedulerConfig::city(Policy::Lease))?;
    let paths: Vec<&Path> = ix.paths.iter().filter(|p| p.turn != Turn::Walk).collect();
    let ps: Vec<Participant> = (0..60)
        .map(|i| Participant { id: ParticipantId(format!("c{i}")), kind: ParticipantKind::V2v, path: paths[i % paths.len()].id, s: 30.0 + (i as f64 * 1.7) % 110.0, speed: 10.0 })
        .collect();
    let mut table = LeaseTable::new(ix.blocks.len());
    for k in 0..3 {
        table = sched.decide(Time(k * 100), &ps, &table).table;
    }
    let n = 200;
    let t0 = Instant::now();
    for _ in 0..n {
        std::hint::black_box(sched.decide(Time(300), &ps, &table));
    }
    let per = t0.elapsed().as_secs_f64() / n as f64;
    println!("scheduler decision, 60 cars, 4x4 grid + 4 crosswalks: {:.3} ms per decision (criterion: cargo bench -p leaseway-core)", per * 1e3);
    Ok(())
}

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 - 1.0) * p).round() as usize]
}

/// Runs `clients` threads doing `ops` operations each; returns (ops/s, p50 ms, p99 ms).
fn load(clients: usize, ops: usize, f: Arc<dyn Fn(usize, usize) -> Result<()> + Send + Sync>) -> Result<(f64, f64, f64)> {
    let barrier = Arc::new(Barrier::new(clients + 1));
    let handles: Vec<_> = (0..clients)
        .map(|c| {
            let (f, barrier) = (f.clone(), barrier.clone());
            std::thread::spawn(move || -> Result<Vec<f64>> {
                // One untimed operation first: connection set-up is not what we measure.
                let warm = f(c, ops);
                barrier.wait();
                warm?;
                let mut lat = Vec::with_capacity(ops);
                for i in 0..ops {
                    let t = Instant::now();
                    f(c, i)?;
                    lat.push(t.elapsed().as_secs_f64() * 1e3);
                }
                Ok(lat)
            })
        })
        .collect();
    barrier.wait();
    let t0 = Instant::now();
    let mut all = Vec::new();
    for h in handles {
        all.extend(h.join().map_err(|_| anyhow::anyhow!("bench thread panicked"))??);
    }
    let secs = t0.elapsed().as_secs_f64();
    let rate = all.len() as f64 / secs;
    Ok((rate, pct(&mut all, 0.5), pct(&mut all, 0.99)))
}

fn etcd_bench(ops: usize) -> Result<()> {
    let server = EtcdServer::start().context("starting etcd for the benchmark")?;
    let rt = shared_runtime()?;
    let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 }))?;
    println!();
    println!("etcd {} (one member, data dir on tmpfs), {ops} operations per client", server.client_url);
    println!("{:>7} {:>14} {:>9} {:>9} {:>14} {:>9} {:>9} {:>7}", "clients", "lease ops/s", "p50 ms", "p99 ms", "raw puts/s", "p50 ms", "p99 ms", "ratio");
    for clients in [1usize, 8, 60] {
        let kvs: Vec<Arc<dyn Kv>> = (0..clients).map(|_| EtcdKv::connect(rt.clone(), &[server.client_url.clone()]).map(|k| Arc::new(k) as Arc<dyn Kv>)).collect::<Result<_, _>>()?;
        // A lease operation: one guarded transaction rewriting one block's document
        // (read-modify-commit of the client's own block: apply or extend a window).
        // Each client owns a block key so the ratio measures the store path, not races.
        let stores: Vec<LeaseStore> = kvs.iter().enumerate().map(|(c, kv)| LeaseStore::new(kv.clone(), Layout { prefix: format!("/bench/{clients}/c{c}") }, ix.clone())).collect();
        let stores = Arc::new(stores);
        let doc_len = Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let (s2, dl) = (stores.clone(), doc_len.clone());
        // An agent keeps its copy of the table current from the etcd watch, so a lease
        // operation is one guarded transaction; the version it guards with comes back
        // from its own commit (or the watch).
        let cached: Arc<Vec<std::sync::Mutex<LeaseTable>>> = Arc::new((0..clients).map(|_| std::sync::Mutex::new(LeaseTable::new(ix.blocks.len()))).collect());
        let lease_op = Arc::new(move |c: usize, i: usize| -> Result<()> {
            let st = &s2[c];
            let mut ops = OpCounts::default();
            let mut read = cached[c].lock().map_err(|_| anyhow::anyhow!("poisoned"))?;
            let mut new = read.clone();
            let bl = new.block_mut(BlockId(0));
            bl.leases.clear();
            bl.insert(Lease::new(ParticipantId(format!("car{c}")), ParticipantKind::V2v, Window::new(Time(i as i64 * 100), Time(i as i64 * 100 + 2500))));
            match st.commit(&read, &new, &mut ops)? {
                CommitOutcome::Committed(rev) => {
                    new.block_mut(BlockId(0)).version = rev;
                    *read = new;
                }
                CommitOutcome::Unchanged => {}
                CommitOutcome::Conflict => anyhow::bail!("unexpected race on a private block"),
            }
            dl.store(ops.bytes_written as usize, std::sync::atomic::Ordering::Relaxed);
            Ok(())
        });
        let (lr, l50, l99) = load(clients, ops, lease_op)?;
        let size = doc_len.load(std::sync::atomic::Ordering::Relaxed).max(64);
        let kv2 = kvs.clone();
        let payload = Arc::new(vec![b'x'; size]);
        let raw_op = Arc::new(move |c: usize, i: usize| -> Result<()> {
            kv2[c].put(&format!("/bench/raw/{clients}/c{c}/{}", i % 4), &payload)?;
            Ok(())
        });
        let (rr, r50, r99) = load(clients, ops, raw_op)?;
        println!("{:>7} {:>14.0} {:>9.2} {:>9.2} {:>14.0} {:>9.2} {:>9.2} {:>6.0}%", clients, lr, l50, l99, rr, r50, r99, 100.0 * lr / rr);
    }
    println!("(a lease op = one transaction guarded by the block's mod revision, the table kept current by watch; raw = one unconditional put of the same value size)");
    Ok(())
}
