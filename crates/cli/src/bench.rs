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
        return crate::benchcosim::run(
            sc,
            args.duration,
            &args.backends,
            !args.no_etcd,
            args.rounds,
        );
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
        .map(|i| Participant {
            id: ParticipantId::from(format!("c{i}")),
            kind: ParticipantKind::V2v,
            path: paths[i % paths.len()].id,
            s: 30.0 + (i as f64 * 1.7) % 110.0,
            speed: 10.0,
            seen_at: None,
            follows: None,
        })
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
fn load(
    clients: usize,
    ops: usize,
    f: Arc<dyn Fn(usize, usize) -> Result<()> + Send + Sync>,
) -> Result<(f64, f64, f64)> {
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
        all.extend(
            h.join()
                .map_err(|_| anyhow::anyhow!("bench thread panicked"))??,
        );
    }
    let secs = t0.elapsed().as_secs_f64();
    let rate = all.len() as f64 / secs;
    Ok((rate, pct(&mut all, 0.5), pct(&mut all, 0.99)))
}

type Op = Arc<dyn Fn(usize, usize) -> Result<()> + Send + Sync>;

/// A bare guarded put of `doc_len` bytes on each client's own key. `watched`: the client
/// watches its key and takes the events that have come before each put, as a lease op's
/// table watch does (it does not wait for its own: the commit is noted).
fn txn_op(
    kvs: &[Arc<dyn Kv>],
    clients: usize,
    doc_len: Arc<std::sync::atomic::AtomicUsize>,
    watched: bool,
) -> Result<Op> {
    type Held = (
        i64,
        Option<std::sync::mpsc::Receiver<leaseway_store::WatchEvent>>,
    );
    let dir = if watched { "wtxn" } else { "txn" };
    let key = move |c: usize| format!("/bench/{dir}/{clients}/c{c}");
    let held: Vec<std::sync::Mutex<Held>> = kvs
        .iter()
        .enumerate()
        .map(|(c, kv)| {
            let events = watched.then(|| kv.watch_prefix(&key(c), 0)).transpose()?;
            Ok(std::sync::Mutex::new((0, events)))
        })
        .collect::<Result<_>>()?;
    let kvs = kvs.to_vec();
    Ok(Arc::new(move |c: usize, _i: usize| -> Result<()> {
        let size = doc_len.load(std::sync::atomic::Ordering::Relaxed).max(64);
        let mut h = held[c].lock().map_err(|_| anyhow::anyhow!("poisoned"))?;
        let (rev, events) = &mut *h;
        if let Some(events) = events {
            while events.try_recv().is_ok() {}
        }
        let guard = if *rev == 0 {
            Guard::Absent(key(c))
        } else {
            Guard::ModRevision(key(c), *rev)
        };
        *rev = kvs[c]
            .txn(&[guard], &[(key(c), vec![b'x'; size])])?
            .ok_or_else(|| anyhow::anyhow!("unexpected race on a private key"))?;
        Ok(())
    }))
}

fn etcd_bench(ops: usize) -> Result<()> {
    let server = EtcdServer::start().context("starting etcd for the benchmark")?;
    let rt = shared_runtime()?;
    let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 }))?;
    const ROUNDS: usize = 3;
    println!();
    println!("etcd {} (one member, data dir on tmpfs), {ops} operations per client, best of {ROUNDS} interleaved rounds", server.client_url);
    println!(
        "{:>7} {:>12} {:>7} {:>7} {:>12} {:>7} {:>7} {:>6} {:>12} {:>8} {:>10} {:>12} {:>9} {:>11}",
        "clients",
        "lease ops/s",
        "p50 ms",
        "p99 ms",
        "raw puts/s",
        "p50 ms",
        "p99 ms",
        "ratio",
        "bare txn/s",
        "txn/raw",
        "lease/txn",
        "watched/s",
        "w/raw",
        "lease/w"
    );
    for clients in [1usize, 8, 60] {
        let kvs: Vec<Arc<dyn Kv>> = (0..clients)
            .map(|_| {
                EtcdKv::connect(rt.clone(), std::slice::from_ref(&server.client_url))
                    .map(|k| Arc::new(k) as Arc<dyn Kv>)
            })
            .collect::<Result<_, _>>()?;
        // A lease operation as an agent makes it: the table from its etcd watch, one
        // block's window rewritten (apply or extend), one transaction guarded by that
        // block's mod revision, the commit noted in the watched copy. Each client owns its
        // blocks so the ratio measures the store path, not races.
        let stores: Arc<Vec<LeaseStore>> = Arc::new(
            kvs.iter()
                .enumerate()
                .map(|(c, kv)| {
                    LeaseStore::new(
                        kv.clone(),
                        Layout {
                            prefix: format!("/bench/{clients}/c{c}"),
                        },
                        ix.clone(),
                    )
                })
                .collect(),
        );
        let watches: Arc<Vec<std::sync::Mutex<TableWatch>>> = Arc::new(
            stores
                .iter()
                .map(|st| {
                    TableWatch::start(st, &mut OpCounts::default()).map(std::sync::Mutex::new)
                })
                .collect::<Result<_, _>>()?,
        );
        let doc_len = Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let (s2, dl, w2) = (stores.clone(), doc_len.clone(), watches.clone());
        let lease_op = Arc::new(move |c: usize, i: usize| -> Result<()> {
            let st = &s2[c];
            let mut ops = OpCounts::default();
            let mut w = w2[c].lock().map_err(|_| anyhow::anyhow!("poisoned"))?;
            let read = w.table(st, &mut ops)?;
            let mut new = read.clone();
            let bl = new.block_mut(BlockId(0));
            bl.leases_mut().clear();
            bl.insert(Lease::new(
                ParticipantId::from(format!("car{c}")),
                ParticipantKind::V2v,
                Window::new(Time(i as i64 * 100), Time(i as i64 * 100 + 2500)),
            ));
            match st.commit(&read, &new, &mut ops)? {
                CommitOutcome::Committed(rev) => w.note_commit(st, &read, &new, rev),
                CommitOutcome::Unchanged => {}
                CommitOutcome::Conflict => anyhow::bail!("unexpected race on a private block"),
            }
            dl.store(
                ops.bytes_written as usize,
                std::sync::atomic::Ordering::Relaxed,
            );
            Ok(())
        });
        let kv2 = kvs.clone();
        let dl2 = doc_len.clone();
        let raw_op = Arc::new(move |c: usize, i: usize| -> Result<()> {
            let size = dl2.load(std::sync::atomic::Ordering::Relaxed).max(64);
            kv2[c].put(
                &format!("/bench/raw/{clients}/c{c}/{}", i % 4),
                &vec![b'x'; size],
            )?;
            Ok(())
        });
        // etcd's own cost of a guard: a bare transaction comparing one key's mod revision
        // and putting the same bytes (a lease op underneath, without leaseway); and the
        // same by a client watching its key, as the table's watch does.
        let bare_op = txn_op(&kvs, clients, doc_len.clone(), false)?;
        let watched_op = txn_op(&kvs, clients, doc_len.clone(), true)?;
        let best = |a: (f64, f64, f64), b: (f64, f64, f64)| if b.0 > a.0 { b } else { a };
        let (mut l, mut r, mut x, mut w) = Default::default();
        for _ in 0..ROUNDS {
            l = best(l, load(clients, ops, lease_op.clone())?);
            r = best(r, load(clients, ops, raw_op.clone())?);
            x = best(x, load(clients, ops, bare_op.clone())?);
            w = best(w, load(clients, ops, watched_op.clone())?);
        }
        println!(
            "{:>7} {:>12.0} {:>7.2} {:>7.2} {:>12.0} {:>7.2} {:>7.2} {:>5.0}% {:>12.0} {:>7.0}% {:>9.0}% {:>12.0} {:>8.0}% {:>10.0}%",
            clients, l.0, l.1, l.2, r.0, r.1, r.2, 100.0 * l.0 / r.0, x.0, 100.0 * x.0 / r.0, 100.0 * l.0 / x.0,
            w.0, 100.0 * w.0 / r.0, 100.0 * l.0 / w.0
        );
    }
    println!("(lease op = the table from the watch, one transaction guarded by the block's mod revision, the commit noted; raw = one unconditional put of the same value size; bare txn = etcd's guarded put alone; watched txn = the same with the client watching its key and taking the events that came before each op: what the watch costs etcd and the client, without leaseway)");
    Ok(())
}
