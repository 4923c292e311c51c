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
) -> Result<std::process::ExitCode> {
    let sim = |store: StoreKind, backend: BackendArg| SimArgs {
        store: StoreArgs {
            kind: store,
            etcd: vec![],
            prefix: "/leaseway-bench".into(),
        },
        backend: Some(backend),
        seed: None,
        duration,
        perception: None,
        emergency_stops: None,
        junction: None,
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
    let mut rows: Vec<(String, BackendArg, f64, f64, f64)> = Vec::new();
    // Fast runs: best of three (the first also warms up libsumo's import and the page
    // cache); etcd runs take a minute each: one.
    for &b in &backends {
        for read in [false, true] {
            let mut start = starter(b)?;
            let mut best = (0.0, f64::INFINITY);
            for k in 0..3 {
                let (t, w) = sumo_alone(
                    &sc,
                    &out.join(format!("alone-{}-{read}-{k}", b.name())),
                    &mut *start,
                    read,
                )
                .context("SUMO alone")?;
                if w < best.1 {
                    best = (t, w);
                }
            }
            let name = if read {
                format!("SUMO + reading all ({})", b.name())
            } else {
                format!("SUMO alone ({})", b.name())
            };
            rows.push((name, b, best.0, best.1, peak_rss_mib()));
        }
    }
    for (store, b) in backends
        .iter()
        .flat_map(|&b| stores.iter().map(move |&s| (s, b)))
    {
        let reps = if store == StoreKind::Memory { 3 } else { 1 };
        let mut best = (0.0, f64::INFINITY);
        for k in 0..reps {
            let a = sim(store, b);
            let st = open_store(&a.store)?;
            let mut start = starter(b)?;
            let opt = RunOptions {
                kv: st.kv.clone(),
                prefix: format!("/leaseway-bench/{store:?}-{b:?}-{k}"),
                out: &out.join(format!("{store:?}-{b:?}-{k}")),
                policy: None,
                backend: b.name(),
                print: false,
            };
            let r = run_scenario(&sc, &opt, &mut *start)?;
            if r.primary.wall_seconds < best.1 {
                best = (r.primary.sim_seconds, r.primary.wall_seconds);
            }
        }
        rows.push((
            format!("leaseway, {store:?} store ({})", b.name()),
            b,
            best.0,
            best.1,
            peak_rss_mib(),
        ));
    }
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
        "{:<38} {:>7} {:>7} {:>12} {:>14} {:>14} {:>13}",
        "run", "sim s", "wall s", "x real time", "vs SUMO alone", "same backend", "peak RSS MiB"
    );
    for (name, b, t, w, rss) in &rows {
        println!(
            "{:<38} {:>7.1} {:>7.2} {:>12.1} {:>13.2}x {:>13.2}x {:>13.0}",
            name,
            t,
            w,
            t / w,
            w / alone,
            w / alone_on(*b),
            rss
        );
    }
    println!("(\"vs SUMO alone\": against the first row, SUMO alone through {}; \"same backend\": against SUMO alone through the row's own backend)", backends[0].name());
    println!("(peak RSS is this process's high-water mark so far: libsumo runs in-process, a TraCI SUMO is a separate process)");
    Ok(std::process::ExitCode::SUCCESS)
}
