//! `leaseway bench --cosim SCENARIO`: real-time factor of the co-simulation against SUMO
//! alone on the same demand, memory store vs etcd, libsumo vs TraCI, all in one run.

use crate::cli::{BackendArg, SimArgs, StoreArgs, StoreKind};
use crate::runcmd::{load, open_store, starter};
use anyhow::{Context, Result};
use leaseway_cosim::{run_scenario, sumo_alone, RunOptions};

/// Peak resident memory of this process so far (libsumo runs inside it), MiB.
fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

pub fn run(
    path: &std::path::Path,
    duration: Option<f64>,
    only: &[BackendArg],
    with_etcd: bool,
    rounds: u32,
) -> Result<std::process::ExitCode> {
    let sim = |store: StoreKind, backend: BackendArg| SimArgs {
        store: StoreArgs {
            kind: store,
            etcd: vec![],
            etcd_members: 1,
            etcd_tls: None,
            auth: Default::default(),
            prefix: "/leaseway-bench".into(),
            leftovers: crate::cli::LeftoversArgs {
                fresh: true,
                reuse: false,
            },
        },
        backend: Some(backend),
        seed: None,
        duration,
        perception: None,
        turn_signals: false,
        emergency_stops: None,
        junction: None,
        demand: None,
        penetration: None,
    };
    let base = sim(StoreKind::Memory, BackendArg::Libsumo);
    let mut sc = load(path, &base)?;
    sc.expect.clear();
    sc.run.truncate(1);
    let out = std::path::PathBuf::from("target/bench-cosim");
    let built: Vec<BackendArg> = if cfg!(feature = "libsumo") {
        vec![
            BackendArg::Libsumo,
            BackendArg::LibsumoCpp,
            BackendArg::Traci,
        ]
    } else {
        vec![BackendArg::Traci]
    };
    if let Some(b) = only.iter().find(|b| !built.contains(b)) {
        anyhow::bail!(
            "backend {} is not built into this leaseway (build with --features libsumo)",
            b.name()
        );
    }
    // The first row (SUMO alone on the first of these) is the baseline of "vs SUMO alone".
    let backends: Vec<BackendArg> = if only.is_empty() {
        built
    } else {
        built.into_iter().filter(|b| only.contains(b)).collect()
    };
    let stores: &[StoreKind] = if with_etcd {
        &[StoreKind::Memory, StoreKind::Etcd]
    } else {
        &[StoreKind::Memory]
    };
    // The rows: SUMO alone and SUMO reading everything per backend, then leaseway per
    // backend and store. The fast ones run in `rounds` interleaved rounds (the first also
    // warms up libsumo's import and the page cache), each row keeping its best; the etcd
    // runs take tens of seconds each: once, after them.
    let mut jobs: Vec<Job> = Vec::new();
    for &b in &backends {
        for read in [false, true] {
            jobs.push(Job::Alone { b, read });
        }
    }
    for &store in stores {
        for &b in &backends {
            jobs.push(Job::Cosim { b, store });
        }
    }
    let run_job = |job: Job, k: u32| -> Result<(f64, f64)> {
        match job {
            Job::Alone { b, read } => {
                let mut start = starter(b)?;
                sumo_alone(
                    &sc,
                    &out.join(format!("alone-{}-{read}-{k}", b.name())),
                    &mut *start,
                    read,
                )
                .context("SUMO alone")
            }
            Job::Cosim { b, store } => {
                let a = sim(store, b);
                let st = open_store(&a.store)?;
                let mut start = starter(b)?;
                let opt = RunOptions {
                    kv: st.kv.clone(),
                    prefix: format!("/leaseway-bench/{store:?}-{b:?}-{k}"),
                    out: &out.join(format!("{store:?}-{b:?}-{k}")),
                    policy: None,
                    backend: b.name(),
                    monitor: &leaseway_cosim::monitor::Silent,
                    trace: Default::default(),
                    leftovers: leaseway_cosim::Leftovers::Clear,
                };
                let r = run_scenario(&sc, &opt, &mut *start)?;
                Ok((r.primary.sim_seconds, r.primary.wall_seconds))
            }
        }
    };
    let fast = |j: &Job| {
        !matches!(
            j,
            Job::Cosim {
                store: StoreKind::Etcd,
                ..
            }
        )
    };
    // Per job: every round's (sim s, wall s), and the peak RSS after its last. A row shows
    // its best round, and the median round's wall s (how far this machine wandered).
    let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new(); jobs.len()];
    let mut rss: Vec<f64> = vec![0.0; jobs.len()];
    // After the first round (in the rows' order: it warms up), each round runs the rows in
    // an order of its own, the same every bench, so that no row always follows the same one:
    // a run right after a TraCI one was measured up to a third slower, whichever it was.
    for k in 0..rounds {
        for i in round_order(jobs.len(), k) {
            let job = jobs[i];
            if !fast(&job) && k > 0 {
                continue;
            }
            runs[i].push(run_job(job, k)?);
            rss[i] = peak_rss_mib();
        }
    }
    let rows = rows(&jobs, &runs, &rss);
    print_rows(&sc, &rows, &backends, rounds, with_etcd);
    Ok(std::process::ExitCode::SUCCESS)
}

/// The order of round `k`'s `n` rows: 0..n for the first, then a shuffle seeded by `k`.
fn round_order(n: usize, k: u32) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n).collect();
    if k == 0 {
        return order;
    }
    let mut x = 0x9e37_79b9_7f4a_7c15u64 ^ u64::from(k);
    for i in (1..n).rev() {
        // xorshift64*: enough to vary who follows whom.
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        let j = (x.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 33) as usize % (i + 1);
        order.swap(i, j);
    }
    order
}

#[cfg(test)]
mod tests {
    use super::round_order;

    #[test]
    fn every_round_runs_every_row_once_and_the_rounds_vary_who_follows_whom() {
        assert_eq!(round_order(9, 0), (0..9).collect::<Vec<_>>());
        let mut pairs = std::collections::BTreeSet::new();
        for k in 0..5 {
            let o = round_order(9, k);
            let mut sorted = o.clone();
            sorted.sort();
            assert_eq!(sorted, (0..9).collect::<Vec<_>>(), "round {k}: {o:?}");
            assert_eq!(o, round_order(9, k), "round {k} is not reproducible");
            pairs.extend(o.windows(2).map(|w| (w[0], w[1])));
        }
        // Five rounds of one fixed order would give only 8 distinct neighbours.
        assert!(pairs.len() > 20, "{pairs:?}");
    }
}

/// One benchmark row: SUMO alone, or the coupled run, on one backend (and store).
#[derive(Clone, Copy)]
enum Job {
    Alone { b: BackendArg, read: bool },
    Cosim { b: BackendArg, store: StoreKind },
}

/// A row of the table: name, backend, simulated s, best wall s, median wall s, peak RSS.
type Row = (String, BackendArg, f64, f64, f64, f64);

/// Each job's best round, its median round and its peak RSS, as table rows.
fn rows(jobs: &[Job], runs: &[Vec<(f64, f64)>], rss: &[f64]) -> Vec<Row> {
    let best = |r: &[(f64, f64)]| {
        *r.iter()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("every row ran at least once")
    };
    let median = |r: &[(f64, f64)]| {
        let mut w: Vec<f64> = r.iter().map(|x| x.1).collect();
        w.sort_by(f64::total_cmp);
        let n = w.len();
        if n % 2 == 1 {
            w[n / 2]
        } else {
            (w[n / 2 - 1] + w[n / 2]) / 2.0
        }
    };
    jobs.iter()
        .zip(runs)
        .zip(rss)
        .map(|((job, r), &rss)| {
            let (t, w) = best(r);
            let (name, b) = match *job {
                Job::Alone { b, read: false } => (format!("SUMO alone ({})", b.name()), b),
                Job::Alone { b, read: true } => (format!("SUMO + reading all ({})", b.name()), b),
                Job::Cosim { b, store } => (format!("leaseway, {store:?} store ({})", b.name()), b),
            };
            (name, b, t, w, median(r), rss)
        })
        .collect()
}

/// The benchmark's table and what its columns mean.
fn print_rows(
    sc: &leaseway_cosim::scenario::Scenario,
    rows: &[Row],
    backends: &[BackendArg],
    rounds: u32,
    with_etcd: bool,
) {
    let alone = rows[0].3;
    // SUMO alone through the same backend: what coupling costs on top of that backend.
    let alone_on = |b: BackendArg| {
        rows.iter()
            .find(|r| r.1 == b && r.0.starts_with("SUMO alone"))
            .map_or(f64::NAN, |r| r.3)
    };
    println!(
        "\nco-simulation benchmark: {} ({} s simulated, step {} s)",
        sc.name, sc.duration_s, sc.step_s
    );
    println!(
        "{:<38} {:>7} {:>7} {:>9} {:>12} {:>14} {:>14} {:>13}",
        "run",
        "sim s",
        "wall s",
        "median s",
        "x real time",
        "vs SUMO alone",
        "same backend",
        "peak RSS MiB"
    );
    for (name, b, t, w, med, rss) in rows {
        println!(
            "{:<38} {:>7.1} {:>7.2} {:>9.2} {:>12.1} {:>13.2}x {:>13.2}x {:>13.0}",
            name,
            t,
            w,
            med,
            t / w,
            w / alone,
            w / alone_on(*b),
            rss
        );
    }
    println!(
        "(each row the best of {rounds} interleaved rounds, its ratios too; median s: the median round{})",
        if with_etcd {
            "; the etcd runs: one"
        } else {
            ""
        }
    );
    println!("(\"vs SUMO alone\": against the first row, SUMO alone through {}; \"same backend\": against SUMO alone through the row's own backend)", backends[0].name());
    println!("(peak RSS is this process's high-water mark so far: libsumo runs in-process, a TraCI SUMO is a separate process)");
}
