//! `leaseway study scale`: bandwidth and lease throughput against the number of cars, the
//! point-mass study at each count.

use crate::cli::{PolicyArg, Scale, ScaleStudyArgs};
use crate::demand::plot::{Panel, COLOURS};
use crate::etcdmetrics::{EtcdFigures, Reading};
use crate::study::{run_policy, PolicyReport, Setup};
use crate::synclatency::{SyncLatency, Timed, Watcher};
use anyhow::{bail, Context, Result};
use leaseway_store::Layout;
use serde::Serialize;
use std::fmt::Write;
use std::sync::Arc;
use std::time::Duration;

/// The paper's budget: 4 KB per car per 100 ms.
const PAPER_B_PER_S: f64 = 40_000.0;
/// An SAE J2735 basic safety message, about 300 bytes, at 10 Hz.
const BSM_B_PER_S: f64 = 3_000.0;
/// One DSRC channel, shared by everyone in range.
const CHANNEL_BIT_PER_S: f64 = 6e6;

/// One car count.
#[derive(Serialize)]
struct Row {
    cars: usize,
    /// Bytes written per vehicle per second it was on its way.
    written_b_per_vehicle_s: f64,
    /// Bytes read, the same way.
    read_b_per_vehicle_s: f64,
    /// Lease transactions per simulated second, all cars.
    txns_per_s: f64,
    /// Lease transactions per car.
    txns_per_car: f64,
    /// Transactions that lost a race.
    conflicts: u64,
    /// Reads.
    reads: u64,
    /// Wall time of one car's lease step (read, decide, commit), ms.
    step_ms_p50: f64,
    step_ms_p99: f64,
    /// Share of a 6 Mbit/s channel all the cars together would use at these rates.
    channel_share: f64,
    /// Contacts in the box between cars of different approaches, and lease overlaps.
    contacts: usize,
    overlaps: usize,
    /// From a car sending a lease change to a watcher of the table having it.
    sync: SyncLatency,
    /// etcd's own account (its `/metrics`); none for the memory store, nor for an etcd
    /// joined over TLS (its page wants a client certificate).
    etcd: Option<EtcdFigures>,
    /// The whole study report of this count.
    study: PolicyReport,
}

#[derive(Serialize)]
struct ScaleReport {
    scale: &'static str,
    policy: &'static str,
    store: String,
    seed: u64,
    step_ms: i64,
    rows: Vec<Row>,
    /// Counts that could not run, with why.
    failed: Vec<(usize, String)>,
}

pub fn run(a: ScaleStudyArgs) -> Result<std::process::ExitCode> {
    if a.cars.is_empty() || a.cars.contains(&0) {
        bail!("--cars wants car counts of at least 1, e.g. 12,30,60");
    }
    if a.step_ms <= 0 || a.step_ms > 1000 {
        bail!("--step-ms must be in 1..=1000, got {}", a.step_ms);
    }
    let store = crate::runcmd::open_store(&a.store)?;
    let (mut rows, mut failed) = (Vec::new(), Vec::new());
    for (k, &n) in a.cars.iter().enumerate() {
        eprintln!("study scale: {n} cars ({} of {})", k + 1, a.cars.len());
        let setup = Setup {
            cars: n,
            scale: a.scale,
            grid: a.grid,
            seed: a.seed,
            step_ms: a.step_ms,
            max_seconds: a.max_seconds,
            realtime: false,
        };
        let layout = Layout {
            prefix: format!("{}/scale-{n}", a.store.prefix),
        };
        match run_count(&setup, a.policy, &store, layout) {
            Ok(r) => rows.push(r),
            Err(e) => {
                eprintln!("study scale: {n} cars: {e:#}");
                failed.push((n, format!("{e:#}")));
            }
        }
    }
    let report = ScaleReport {
        scale: if a.scale == Scale::Lab { "lab" } else { "city" },
        policy: match a.policy {
            PolicyArg::Lock => "lock",
            PolicyArg::Lease => "lease",
            PolicyArg::LeaseGrid => "lease-grid",
        },
        store: store.kv.describe(),
        seed: a.seed,
        step_ms: a.step_ms,
        rows,
        failed,
    };
    let md = markdown(&report);
    print!("\n{md}");
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    for (name, text) in [
        ("scale.md", md),
        ("scale.json", serde_json::to_string_pretty(&report)?),
    ] {
        let p = a.out.join(name);
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))?;
    }
    leaseway_picture::write_svg_and_png(&a.out.join("scale.svg"), &svg(&report))?;
    println!(
        "written: {}/scale.md, scale.json, scale.svg, scale.png",
        a.out.display()
    );
    let bad = !report.failed.is_empty() || report.rows.iter().any(|r| r.overlaps > 0);
    Ok(if bad {
        std::process::ExitCode::from(1)
    } else {
        std::process::ExitCode::SUCCESS
    })
}

/// One count's study, with its sync latency and etcd's figures measured around it.
fn run_count(
    setup: &Setup,
    policy: PolicyArg,
    store: &crate::runcmd::Store,
    layout: Layout,
) -> Result<Row> {
    let timed = Arc::new(Timed::new(store.kv.clone()));
    let watcher = Watcher::start(&*timed, &format!("{}/lease/", layout.prefix))?;
    let metrics = |when: &str| {
        if store.metrics_urls.is_empty() {
            return None;
        }
        Reading::of(&store.metrics_urls)
            .map_err(|e| eprintln!("study scale: etcd's metrics {when} not read: {e:#}"))
            .ok()
    };
    let before = metrics("before");
    let r = run_policy(setup, policy, timed.clone(), layout);
    let sync = watcher.finish(&timed, Duration::from_secs(10));
    let r = r?;
    let etcd = match (before, metrics("after")) {
        (Some(b), Some(a)) => Some(a.since(&b, r.car_seconds)),
        _ => None,
    };
    Ok(row(setup.cars, r, sync, etcd))
}

fn row(cars: usize, r: PolicyReport, sync: SyncLatency, etcd: Option<EtcdFigures>) -> Row {
    let per_car_s = |b: u64| {
        if r.car_seconds > 0.0 {
            b as f64 / r.car_seconds
        } else {
            0.0
        }
    };
    let (w, rd) = (
        per_car_s(r.etcd_ops.bytes_written),
        per_car_s(r.etcd_ops.bytes_read),
    );
    Row {
        cars,
        written_b_per_vehicle_s: w,
        read_b_per_vehicle_s: rd,
        txns_per_s: if r.sim_seconds > 0.0 {
            r.etcd_ops.txns as f64 / r.sim_seconds
        } else {
            0.0
        },
        txns_per_car: r.etcd_ops.txns as f64 / cars as f64,
        conflicts: r.etcd_ops.conflicts,
        reads: r.etcd_ops.reads,
        step_ms_p50: r.step_ms_p50,
        step_ms_p99: r.step_ms_p99,
        channel_share: (w + rd) * 8.0 * cars as f64 / CHANNEL_BIT_PER_S,
        contacts: r.collisions,
        overlaps: r.overlaps,
        sync,
        etcd,
        study: r,
    }
}

fn markdown(r: &ScaleReport) -> String {
    let mut s = format!(
        "# Scaling: {} scale, {} policy, seed {}, {} ms step; store: {}\n\n",
        r.scale, r.policy, r.seed, r.step_ms, r.store
    );
    s.push_str("| cars | written B/veh/s | read B/veh/s | lease txns/s | txns per car | races | reads | step p50 ms | step p99 ms | sync p50 ms | sync p99 ms | share of 6 Mbit/s | contacts | overlaps |\n");
    s.push_str("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for x in &r.rows {
        let _ = writeln!(
            s,
            "| {} | {:.0} | {:.0} | {:.1} | {:.1} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1}% | {} | {} |",
            x.cars,
            x.written_b_per_vehicle_s,
            x.read_b_per_vehicle_s,
            x.txns_per_s,
            x.txns_per_car,
            x.conflicts,
            x.reads,
            x.step_ms_p50,
            x.step_ms_p99,
            x.sync.p50_ms,
            x.sync.p99_ms,
            100.0 * x.channel_share,
            x.contacts,
            x.overlaps
        );
    }
    for (n, why) in &r.failed {
        let _ = writeln!(s, "| {n} | could not run: {why} |||||||||||||");
    }
    if r.rows.iter().any(|x| x.etcd.is_some()) {
        s.push_str("\netcd's own account (its `/metrics`, all members; gRPC bytes include framing and the sync watch):\n\n");
        s.push_str("| cars | db kB | in use kB | received B/veh/s | sent B/veh/s | raft proposals | puts | range reads |\n");
        s.push_str("|---:|---:|---:|---:|---:|---:|---:|---:|\n");
        for x in &r.rows {
            if let Some(e) = &x.etcd {
                let _ = writeln!(
                    s,
                    "| {} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} |",
                    x.cars,
                    e.db_bytes / 1e3,
                    e.db_in_use_bytes / 1e3,
                    e.received_b_per_vehicle_s,
                    e.sent_b_per_vehicle_s,
                    e.proposals_committed,
                    e.puts,
                    e.ranges
                );
            }
        }
    }
    let _ = writeln!(
        s,
        "\nFor scale: the paper budgets {:.0} B per car per second (4 KB per 100 ms); a J2735 basic safety message stream is about {:.0} B/s (300 B at 10 Hz); one DSRC channel carries 6 Mbit/s for everyone in range. Bytes are counted at the client (keys and values); sync is the time from a car sending a lease change to a watcher of the table having it; contacts are between cars of different approaches in the box (the point-mass world has no car following).",
        PAPER_B_PER_S, BSM_B_PER_S
    );
    s
}

/// Bandwidth, latency and lease throughput against the number of cars, three panels.
fn svg(r: &ScaleReport) -> String {
    let cars: Vec<f64> = r.rows.iter().map(|x| x.cars as f64).collect();
    let x_range = (
        cars.iter().copied().fold(f64::INFINITY, f64::min),
        cars.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let (pw, ph, left, top) = (320.0, 220.0, 70.0, 70.0);
    let mut s = format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n", left + 3.0 * (pw + 60.0), top + ph + 60.0);
    let _ = writeln!(s, "<text x=\"{left}\" y=\"20\" font-size=\"15\">Scaling ({} scale, {}): per vehicle bandwidth, latency and lease throughput against cars</text>", r.scale, r.policy);
    let panel = |k: f64, y_max: f64| Panel {
        x: left + k * (pw + 60.0),
        y: top,
        w: pw,
        h: ph,
        x_range,
        y_max,
    };
    let ticks = |max: f64| -> Vec<(f64, String)> {
        (0..=4)
            .map(|t| (max * t as f64 / 4.0, format!("{:.1}", max * t as f64 / 4.0)))
            .collect()
    };
    let pts = |f: &dyn Fn(&Row) -> f64| -> Vec<(f64, f64, Option<(f64, f64)>)> {
        r.rows.iter().map(|x| (x.cars as f64, f(x), None)).collect()
    };
    let legend = |s: &mut String, p: &Panel, names: &[(&str, &str)]| {
        for (i, (name, colour)) in names.iter().enumerate() {
            let _ = writeln!(
                s,
                "<text x=\"{}\" y=\"{}\" fill=\"{colour}\">{name}</text>",
                p.x + 8.0 + 70.0 * i as f64,
                p.y + 16.0
            );
        }
    };
    let kb_max = r
        .rows
        .iter()
        .map(|x| x.written_b_per_vehicle_s.max(x.read_b_per_vehicle_s))
        .fold(BSM_B_PER_S, f64::max)
        * 1.1
        / 1e3;
    let bw = panel(0.0, kb_max);
    bw.axes(
        &mut s,
        "kB per vehicle per second (J2735 BSM dashed)",
        &cars,
        &ticks(kb_max),
    );
    bw.line(
        &mut s,
        &pts(&|x| x.written_b_per_vehicle_s / 1e3),
        COLOURS[0],
    );
    bw.line(&mut s, &pts(&|x| x.read_b_per_vehicle_s / 1e3), COLOURS[1]);
    legend(
        &mut s,
        &bw,
        &[("written", COLOURS[0]), ("read", COLOURS[1])],
    );
    // Across the panel's frame (one car count has no x range to span).
    let (_, by) = bw.at(x_range.0, BSM_B_PER_S / 1e3);
    let (x0, x1) = (bw.x, bw.x + bw.w);
    let _ = writeln!(s, "<line x1=\"{x0:.1}\" y1=\"{by:.1}\" x2=\"{x1:.1}\" y2=\"{by:.1}\" stroke=\"#555\" stroke-dasharray=\"4 3\"/>");
    let ms_max = r
        .rows
        .iter()
        .map(|x| x.step_ms_p99.max(x.sync.p99_ms))
        .fold(1.0, f64::max)
        * 1.1;
    let lat = panel(1.0, ms_max);
    lat.axes(
        &mut s,
        "ms: lease step and sync, p50 and p99",
        &cars,
        &ticks(ms_max),
    );
    let lines: [(&str, &str, &dyn Fn(&Row) -> f64); 4] = [
        ("step p50", COLOURS[3], &|x| x.step_ms_p50),
        ("step p99", COLOURS[2], &|x| x.step_ms_p99),
        ("sync p50", COLOURS[4], &|x| x.sync.p50_ms),
        ("sync p99", COLOURS[5], &|x| x.sync.p99_ms),
    ];
    for (_, colour, f) in &lines {
        lat.line(&mut s, &pts(f), colour);
    }
    let names: Vec<(&str, &str)> = lines.iter().map(|(n, c, _)| (*n, *c)).collect();
    legend(&mut s, &lat, &names);
    let tx_max = r.rows.iter().map(|x| x.txns_per_s).fold(1.0, f64::max) * 1.1;
    let tx = panel(2.0, tx_max);
    tx.axes(
        &mut s,
        "lease transactions per second, all cars",
        &cars,
        &ticks(tx_max),
    );
    tx.line(&mut s, &pts(&|x| x.txns_per_s), COLOURS[0]);
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">cars</text>",
        left + 1.5 * pw + 60.0,
        top + ph + 40.0
    );
    s.push_str("</svg>\n");
    s
}
