//! `leaseway intersection`: an intersection of physical cars alone, paced to the wall
//! clock (the service and its referee are `leaseway_hil::intersection`).

use crate::cli::IntersectionArgs;
use anyhow::{bail, Context, Result};
use leaseway_core::{Approach, Turn, Vec2};
use leaseway_hil::frame::IntersectionFile;
use leaseway_hil::intersection::{IntersectionReport, IntersectionService, ServiceConfig};
use leaseway_hil::referee::{BlindCar, Obstacle};
use leaseway_store::{shared_runtime, EtcdKv};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

pub fn intersection(a: IntersectionArgs) -> Result<ExitCode> {
    anyhow::ensure!(a.step_ms >= 10, "--step-ms must be at least 10");
    anyhow::ensure!(
        a.duration.is_finite() && a.duration > 0.0,
        "--duration must be a positive number of seconds"
    );
    anyhow::ensure!(
        a.lost_after.is_finite() && a.lost_after > 0.0,
        "--lost-after must be a positive number of seconds"
    );
    anyhow::ensure!(
        a.blind_speed.is_finite() && a.blind_speed > 0.0 && a.blind_speed <= 20.0,
        "--blind-speed must be within (0, 20] m/s"
    );
    let mut file = IntersectionFile::load(&a.intersection)?;
    if let Some(p) = &a.policy {
        file.policy = p.clone();
    }
    let obstacles = a
        .obstacle
        .iter()
        .enumerate()
        .map(|(i, s)| obstacle(i, s).with_context(|| format!("--obstacle {s}")))
        .collect::<Result<Vec<_>>>()?;
    let blind = a
        .blind
        .iter()
        .enumerate()
        .map(|(i, s)| blind_car(i, s, a.blind_speed).with_context(|| format!("--blind {s}")))
        .collect::<Result<Vec<_>>>()?;
    let kv = Arc::new(
        EtcdKv::connect_as(shared_runtime()?, &a.etcd, a.auth.access()?)
            .with_context(|| format!("connecting to etcd at {}", a.etcd.join(",")))?,
    );
    let step_s = a.step_ms as f64 / 1e3;
    let cfg = ServiceConfig {
        prefix: a.prefix.clone(),
        file,
        cars: a.cars.clone(),
        step_s,
        clock_bind: a.clock_bind.clone(),
        obstacles,
        blind,
        lost_after_s: a.lost_after,
        leftovers: a.leftovers.leftovers(),
    };
    let mut svc = IntersectionService::start(cfg, kv)?;
    eprintln!(
        "intersection {} ({} policy) under {} at {}: clock on {}, waiting for {}",
        a.intersection.display(),
        a.policy.as_deref().unwrap_or("the file's"),
        a.prefix,
        a.etcd.join(","),
        svc.clock_addr(),
        a.cars.join(", ")
    );
    let t_end = pace(&a, &mut svc, step_s)?;
    let report = svc.finish(t_end);
    for n in svc.referee().take_notices() {
        eprintln!("{n}");
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let path = a.out.join("report.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", path.display()))?;
    print_summary(&report);
    println!("report: {}", path.display());
    Ok(if report.verdict.problems.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// Steps at the wall clock until every car has crossed, --duration or Ctrl-C; returns the
/// intersection time it ended at. Says each car's stage when one changes, and every 5 s.
fn pace(a: &IntersectionArgs, svc: &mut IntersectionService, step_s: f64) -> Result<f64> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    let period = Duration::from_secs_f64(step_s);
    let start = Instant::now();
    let (mut k, mut said, mut said_at) = (0u32, Vec::new(), Instant::now());
    loop {
        let t = k as f64 * step_s;
        svc.step(t)
            .with_context(|| format!("the intersection's step at t = {t:.1} s"))?;
        for n in svc.referee().take_notices() {
            eprintln!("{n}");
        }
        let stages = svc.referee().stages();
        if stages != said || said_at.elapsed() >= Duration::from_secs(5) {
            let line: Vec<String> = stages.iter().map(|(id, s)| format!("{id} {s}")).collect();
            eprintln!("t = {t:5.1} s: {}", line.join(", "));
            (said, said_at) = (stages, Instant::now());
        }
        if svc.referee().all_crossed() || t >= a.duration || stop.load(Ordering::Relaxed) {
            return Ok(t);
        }
        k += 1;
        let due = start + period * k;
        match due.checked_duration_since(Instant::now()) {
            Some(w) => std::thread::sleep(w),
            None if Instant::now() - due > period => svc.late(),
            None => {}
        }
    }
}

/// `X,Y,APPEARS[,CLEARS]`.
fn obstacle(i: usize, s: &str) -> Result<Obstacle> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .context("numbers wanted: X,Y,APPEARS[,CLEARS]")?;
    if !(3..=4).contains(&v.len()) || v.iter().any(|x| !x.is_finite() || x.abs() > 1e6) {
        bail!("wants X,Y,APPEARS[,CLEARS], finite, e.g. 0.2,-0.2,3,9");
    }
    if v.get(3).is_some_and(|c| *c <= v[2]) {
        bail!("it must clear after it appears");
    }
    Ok(Obstacle {
        id: format!("obstacle-{}", i + 1),
        pos: Vec2::new(v[0], v[1]),
        appears_s: v[2],
        clears_s: v.get(3).copied(),
    })
}

/// `FROM[:TURN]@DEPART_S`.
fn blind_car(i: usize, s: &str, speed: f64) -> Result<BlindCar> {
    let (movement, depart) = s
        .split_once('@')
        .context("wants FROM[:TURN]@DEPART_S, e.g. west@2")?;
    let (from, turn) = movement.split_once(':').unwrap_or((movement, "straight"));
    let from = match from {
        "south" => Approach::South,
        "north" => Approach::North,
        "east" => Approach::East,
        "west" => Approach::West,
        x => bail!("from {x:?}: south, north, east or west"),
    };
    let turn = match turn {
        "straight" => Turn::Straight,
        "left" => Turn::Left,
        "right" => Turn::Right,
        x => bail!("turn {x:?}: straight, left or right"),
    };
    let depart_s: f64 = depart.trim().parse().context("DEPART_S: a number")?;
    anyhow::ensure!(
        depart_s.is_finite() && depart_s >= 0.0,
        "DEPART_S must be a number >= 0"
    );
    Ok(BlindCar {
        id: format!("blind-{}", i + 1),
        from,
        turn,
        depart_s,
        speed,
    })
}

fn print_summary(r: &IntersectionReport) {
    let v = &r.verdict;
    println!(
        "\nintersection {} ({}), {:.1} s, {} late steps",
        r.intersection, r.policy, r.duration_s, r.late_steps
    );
    println!(
        "{:<12} {:>7} {:>9} {:>8} {:>10} {:>13} {:>9} {:>7}",
        "car", "states", "entered", "exited", "crossing", "outside lease", "clearing", "lost s"
    );
    let opt = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.2}"));
    for c in &v.cars {
        println!(
            "{:<12} {:>7} {:>9} {:>8} {:>10} {:>13} {:>9} {:>7.1}",
            c.id,
            c.states,
            opt(c.entered_s),
            opt(c.exited_s),
            opt(c.crossing_s),
            c.outside_lease_steps,
            c.clearing_steps,
            c.lost_s
        );
    }
    println!(
        "crossing time (first in to last out): {} s; lease overlaps {}; contacts {}; priority leases for {}",
        opt(v.crossing_time_s),
        v.overlaps,
        v.contacts.len(),
        if v.leased_for.is_empty() { "-".to_string() } else { v.leased_for.join(", ") }
    );
    println!(
        "store: {} reads, {} puts, {} B written, {} B read",
        r.store.reads, r.store.puts, r.store.bytes_written, r.store.bytes_read
    );
    if v.problems.is_empty() {
        println!("ok: every car crossed inside its leases, nothing touched");
    } else {
        for p in &v.problems {
            println!("PROBLEM: {p}");
        }
    }
}
