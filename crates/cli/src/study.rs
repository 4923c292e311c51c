//! `leaseway study`: connected point-mass cars through the crossroads, each car's
//! agent committing its own lease changes to the store, under each policy in turn.

use crate::cli::{PolicyArg, Scale, StudyArgs};
use anyhow::{bail, Context, Result};
use leaseway_core::*;
use leaseway_store::*;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use std::sync::Arc;

/// How long a car's watch may take to deliver the newest lease change before the study
/// gives up (on loopback it takes well under a millisecond).
const SYNC_PATIENCE: std::time::Duration = std::time::Duration::from_secs(10);

#[derive(Serialize)]
pub(crate) struct PolicyReport {
    pub(crate) policy: &'static str,
    pub(crate) blocks: usize,
    /// Simulated time until every car had crossed, s.
    pub(crate) sim_seconds: f64,
    /// Seconds each car was on its way (spawned, not yet crossed), summed: what
    /// per-vehicle rates divide by.
    pub(crate) car_seconds: f64,
    /// Wall time of one car's lease step through the store (read, decide, commit), ms.
    pub(crate) step_ms_p50: f64,
    /// Same, 99th percentile.
    pub(crate) step_ms_p99: f64,
    /// From the first car reaching the intersection to the last one leaving it.
    crossing_time_s: f64,
    mean_delay_s: f64,
    stops: usize,
    pub(crate) collisions: usize,
    pub(crate) overlaps: usize,
    leases: Counts,
    pub(crate) etcd_ops: OpCounts,
    lease_saving_vs_lock: Option<f64>,
}

#[derive(Serialize, Default)]
struct Counts {
    applied: usize,
    postponed: usize,
    brought_forward: usize,
    extended: usize,
    cancelled: usize,
}

impl Counts {
    fn tally(&mut self, events: &[Event]) {
        for e in events {
            match e.kind {
                EventKind::Applied => self.applied += 1,
                EventKind::Postponed => self.postponed += 1,
                EventKind::BroughtForward => self.brought_forward += 1,
                EventKind::Extended => self.extended += 1,
                EventKind::Cancelled => self.cancelled += 1,
                EventKind::Observed => {}
            }
        }
    }
}

/// The cars' agents against the store: each car's copy of the table, kept by its own
/// watch, and what their steps cost.
struct Agents {
    store: LeaseStore,
    watches: Vec<Option<TableWatch>>,
    /// The newest lease change any car committed.
    newest: i64,
    ops: OpCounts,
    /// Wall time of each step, ms.
    step_ms: Vec<f64>,
}

impl Agents {
    fn new(store: LeaseStore, cars: usize) -> Agents {
        Agents {
            store,
            watches: (0..cars).map(|_| None).collect(),
            newest: 0,
            ops: OpCounts::default(),
            step_ms: Vec::new(),
        }
    }

    /// Car `i`'s agent step: its copy brought up to the newest lease change (the study is
    /// the only writer, so it knows which: the copy is then the table a read would give,
    /// and the run is deterministic); then it decides for itself and commits (retrying a
    /// lost race).
    fn step(
        &mut self,
        i: usize,
        sched: &Scheduler,
        now: Time,
        p: &Participant,
    ) -> Result<Decision> {
        let started = std::time::Instant::now();
        let watch = &mut self.watches[i];
        if let Some(w) = watch.as_mut() {
            w.wait_for(self.newest, SYNC_PATIENCE, &mut self.ops)
                .with_context(|| format!("{}'s watch at {now}", p.id))?;
        }
        let d = self
            .store
            .step_watched(
                watch,
                sched,
                now,
                std::slice::from_ref(p),
                20,
                &mut self.ops,
            )
            .with_context(|| format!("{} at {now}", p.id))?;
        self.newest = self.newest.max(watch.as_ref().map_or(0, |w| w.written()));
        self.step_ms.push(started.elapsed().as_secs_f64() * 1e3);
        Ok(d)
    }

    /// Car `i` has left and takes no more lease steps: its watch ends.
    fn leave(&mut self, i: usize) {
        self.watches[i] = None;
    }
}

#[derive(Serialize)]
struct Report {
    study: String,
    scale: &'static str,
    store: String,
    seed: u64,
    cars: usize,
    step_ms: i64,
    policies: Vec<PolicyReport>,
}

/// What one study run is: its cars, their scale and arrivals, its step and limit.
pub(crate) struct Setup {
    pub(crate) cars: usize,
    pub(crate) scale: Scale,
    pub(crate) grid: u16,
    pub(crate) seed: u64,
    pub(crate) step_ms: i64,
    pub(crate) max_seconds: f64,
    pub(crate) realtime: bool,
}

impl Setup {
    fn of(a: &StudyArgs) -> Setup {
        Setup {
            cars: a.cars,
            scale: a.scale,
            grid: a.grid,
            seed: a.seed,
            step_ms: a.step_ms,
            max_seconds: a.max_seconds,
            realtime: a.realtime,
        }
    }
}

struct Arrival {
    from: Approach,
    lane: u16,
    turn: Turn,
    s: f64,
    at: Time,
}

fn arrivals(args: &Setup, ix: &Intersection, first_s: f64) -> Vec<Arrival> {
    if args.cars == 2 {
        // The paper's first experiment: orthogonal approaches, same arrival.
        let s = first_s - if args.scale == Scale::Lab { 1.25 } else { 60.0 };
        return vec![
            Arrival {
                from: Approach::South,
                lane: 0,
                turn: Turn::Straight,
                s,
                at: Time(0),
            },
            Arrival {
                from: Approach::West,
                lane: 0,
                turn: Turn::Straight,
                s,
                at: Time(0),
            },
        ];
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
    let gap = if args.scale == Scale::Lab { 1500 } else { 2500 };
    (0..args.cars)
        .map(|i| {
            let from = Approach::ALL[rng.gen_range(0..4)];
            let lane = rng.gen_range(0..ix.spec.lanes);
            let turns: Vec<Turn> = ix
                .paths
                .iter()
                // A car's paths only: the city's crosswalks are paths too (a car sent
                // over one at full speed, spawned a metre from its zone, could not wait
                // for its lease).
                .filter(|p| p.from == from && p.lane == lane && p.turn != Turn::Walk)
                .map(|p| p.turn)
                .collect();
            let turn = turns[rng.gen_range(0..turns.len())];
            // One arrival per approach lane at a time: spread spawns in time.
            Arrival {
                from,
                lane,
                turn,
                s: 0.0,
                at: Time(i as i64 * gap / 4 + rng.gen_range(0..gap / 4)),
            }
        })
        .collect()
}

/// The point-mass study under each policy (`leaseway study` without a kind).
pub fn run(args: StudyArgs) -> Result<std::process::ExitCode> {
    if args.cars == 0 {
        bail!("--cars must be at least 1");
    }
    if args.step_ms <= 0 || args.step_ms > 1000 {
        bail!("--step-ms must be in 1..=1000, got {}", args.step_ms);
    }
    let store = crate::runcmd::open_store(&args.store)?;
    let kv = store.kv.clone();
    let mut reports = Vec::new();
    for (k, &pol) in args.policy.iter().enumerate() {
        // Each policy in its own key space so the runs do not see each other.
        let layout = Layout {
            prefix: format!("{}/study-{k}", args.store.prefix),
        };
        reports.push(run_policy(&Setup::of(&args), pol, kv.clone(), layout)?);
    }
    let lock = reports
        .iter()
        .find(|r| r.policy == "lock")
        .map(|r| r.crossing_time_s);
    for r in &mut reports {
        if r.policy != "lock" {
            r.lease_saving_vs_lock = lock.map(|l| 1.0 - r.crossing_time_s / l);
        }
    }
    print_table(&reports);
    let report = Report {
        study: if args.cars == 2 {
            "paper-1-two-cars".into()
        } else {
            format!("random-{}-cars", args.cars)
        },
        scale: if args.scale == Scale::Lab {
            "lab"
        } else {
            "city"
        },
        store: kv.describe(),
        seed: args.seed,
        cars: args.cars,
        step_ms: args.step_ms,
        policies: reports,
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let path = args.out.join("report.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", path.display()))?;
    println!("report: {}", path.display());
    let bad = report
        .policies
        .iter()
        .any(|r| r.collisions > 0 || r.overlaps > 0);
    Ok(if bad {
        std::process::ExitCode::from(1)
    } else {
        std::process::ExitCode::SUCCESS
    })
}

/// Spawns every car whose arrival has come, noting its trip time at the speed limit.
fn spawn_due(
    world: &mut PointMassWorld,
    arr: &[Arrival],
    spawned: &mut [bool],
    ideal: &mut [f64],
    ix: &Intersection,
    cfg: &SchedulerConfig,
) {
    for (i, a) in arr.iter().enumerate() {
        if !spawned[i] && a.at <= world.now {
            let path = ix.find_path(a.from, a.lane, a.turn).expect("path exists");
            world.spawn(
                &format!("car{i}"),
                ParticipantKind::V2v,
                path.id,
                a.s,
                cfg.limits.v_max,
                cfg.limits,
                cfg.v2v_footprint,
            );
            spawned[i] = true;
            ideal[i] = (ix.paths[path.id.0 as usize].line.length() - a.s) / cfg.limits.v_max;
        }
    }
}

pub(crate) fn run_policy(
    args: &Setup,
    pol: PolicyArg,
    kv: Arc<dyn Kv>,
    layout: Layout,
) -> Result<PolicyReport> {
    let (ix, sched) = scheduler_of(args, pol)?;
    let cfg = sched.config().clone();
    let probe = ix
        .find_path(Approach::South, 0, Turn::Straight)
        .expect("south straight path");
    let first_s = sched
        .spans(ParticipantKind::V2v, probe.id)
        .iter()
        .map(|b| b.s_enter)
        .fold(f64::INFINITY, f64::min);
    let arr = arrivals(args, &ix, first_s);
    let mut agents = Agents::new(LeaseStore::new(kv, layout, ix.clone()), arr.len());
    let mut world = PointMassWorld::new();
    let mut spawned = vec![false; arr.len()];
    let (mut entered, mut exited) = (vec![None; arr.len()], vec![None; arr.len()]);
    let mut counts = Counts::default();
    let (mut stops, mut collisions, mut overlaps) = (0, 0, 0);
    let dt = Dur(args.step_ms);
    let limit = Time::from_secs(args.max_seconds);
    let bar = indicatif::ProgressBar::new(arr.len() as u64).with_message(format!("{pol:?}"));
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg:>10} [{bar:30}] {pos}/{len} cars crossed, {elapsed}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut ideal = vec![0.0; arr.len()];
    let mut car_seconds = 0.0;
    while exited.iter().any(|e: &Option<Time>| e.is_none()) {
        if world.now > limit {
            bar.abandon();
            bail!(
                "{pol:?}: not every car crossed within {} s of simulated time",
                args.max_seconds
            );
        }
        spawn_due(&mut world, &arr, &mut spawned, &mut ideal, &ix, &cfg);
        let mut commands = Vec::new();
        for b in world.bodies.iter().filter(|b| b.finished.is_none()) {
            let i: usize = b.p.id.0[3..].parse().expect("car index");
            match sched.phase(&b.p) {
                Phase::Planning => {}
                Phase::Crossing => {
                    entered[i].get_or_insert(world.now);
                }
                Phase::PostCrossing => {
                    entered[i].get_or_insert(world.now);
                    if exited[i].is_none() {
                        exited[i] = Some(world.now);
                        bar.inc(1);
                    }
                }
            }
            let d = agents.step(i, &sched, world.now, &b.p)?;
            if exited[i].is_none() {
                car_seconds += dt.secs();
            }
            counts.tally(&d.events);
            commands.extend(d.commands);
        }
        // The study's own check, not a car's read: not counted in the cars' traffic.
        overlaps += agents
            .store
            .read(&mut OpCounts::default())?
            .overlaps()
            .len();
        world.step(&ix, dt, &commands);
        // A car that reached its path's end within the step has left its zone too (a
        // city car at speed passes the short stretch after the box within one step and was
        // never seen past its zone: the study waited for it to its time limit).
        for b in world.bodies.iter() {
            let Some(done) = b.finished else { continue };
            let i: usize = b.p.id.0[3..].parse().expect("car index");
            agents.leave(i);
            if exited[i].is_none() {
                entered[i].get_or_insert(done);
                exited[i] = Some(done);
                bar.inc(1);
            }
        }
        collisions += box_contacts(&world, &ix, &sched);
        stops += world
            .bodies
            .iter()
            .filter(|b| b.finished.is_none() && b.p.speed < 1e-3)
            .count();
        if args.realtime {
            std::thread::sleep(std::time::Duration::from_millis(args.step_ms as u64));
        }
    }
    bar.finish();
    // Let the cars drive off so delays compare whole trips.
    while world.bodies.iter().any(|b| b.finished.is_none()) && world.now < limit {
        world.step(&ix, dt, &[]);
    }
    let first = entered.iter().flatten().min().copied().unwrap_or(Time(0));
    let last = exited.iter().flatten().max().copied().unwrap_or(Time(0));
    let delays: Vec<f64> = world
        .bodies
        .iter()
        .enumerate()
        .filter_map(|(i, b)| b.finished.map(|f| (f - b.spawned).secs() - ideal[i]))
        .collect();
    let mean_delay_s = delays.iter().sum::<f64>() / delays.len().max(1) as f64;
    let mut step_ms = std::mem::take(&mut agents.step_ms);
    step_ms.sort_by(f64::total_cmp);
    let pct = |q: f64| {
        step_ms
            .get(((step_ms.len() as f64 - 1.0) * q).round() as usize)
            .copied()
            .unwrap_or(0.0)
    };
    Ok(PolicyReport {
        policy: match pol {
            PolicyArg::Lock => "lock",
            PolicyArg::Lease => "lease",
            PolicyArg::LeaseGrid => "lease-grid",
        },
        blocks: ix.blocks.len(),
        sim_seconds: last.secs(),
        car_seconds,
        step_ms_p50: pct(0.5),
        step_ms_p99: pct(0.99),
        crossing_time_s: (last - first).secs(),
        mean_delay_s,
        stops,
        collisions,
        overlaps,
        leases: counts,
        etcd_ops: agents.ops,
        lease_saving_vs_lock: None,
    })
}

fn print_table(rs: &[PolicyReport]) {
    println!();
    println!(
        "{:<11} {:>6} {:>11} {:>10} {:>9} {:>6} {:>8} {:>8} {:>8} {:>7} {:>7}",
        "policy",
        "blocks",
        "crossing s",
        "delay s",
        "saving",
        "coll.",
        "overlap",
        "applied",
        "postpon.",
        "txns",
        "races"
    );
    for r in rs {
        let saving = r
            .lease_saving_vs_lock
            .map_or("-".to_string(), |s| format!("{:.0}%", 100.0 * s));
        println!(
            "{:<11} {:>6} {:>11.2} {:>10.2} {:>9} {:>6} {:>8} {:>8} {:>8} {:>7} {:>7}",
            r.policy,
            r.blocks,
            r.crossing_time_s,
            r.mean_delay_s,
            saving,
            r.collisions,
            r.overlaps,
            r.leases.applied,
            r.leases.postponed,
            r.etcd_ops.txns,
            r.etcd_ops.conflicts
        );
    }
}

/// The intersection and scheduler of a policy at the study's scale.
fn scheduler_of(args: &Setup, pol: PolicyArg) -> Result<(Intersection, Scheduler)> {
    let block_layout = if pol == PolicyArg::LeaseGrid {
        BlockLayout::Grid { n: args.grid }
    } else {
        BlockLayout::Single
    };
    let policy = if pol == PolicyArg::Lock {
        Policy::Lock
    } else {
        Policy::Lease
    };
    let (spec, cfg) = match args.scale {
        Scale::Lab => (
            IntersectionSpec::lab(block_layout),
            SchedulerConfig::lab(policy),
        ),
        Scale::City => (
            IntersectionSpec::city(block_layout),
            SchedulerConfig::city(policy),
        ),
    };
    let ix = Intersection::build(spec)?;
    let sched = Scheduler::new(ix.clone(), cfg)?;
    Ok((ix, sched))
}

/// Contacts inside the box between cars from different approaches: the point-mass world
/// has no car following, so queues on one approach overlap; only these are the
/// scheduler's (SUMO runs count every contact).
fn box_contacts(world: &PointMassWorld, ix: &Intersection, sched: &Scheduler) -> usize {
    world
        .collisions(ix)
        .iter()
        .filter(|(a, b)| {
            let body =
                |id: &ParticipantId| world.bodies.iter().find(|x| &x.p.id == id).expect("body");
            let (a, b) = (body(a), body(b));
            let from = |x: &Body| ix.paths[x.p.path.0 as usize].from;
            from(a) != from(b)
                && sched.phase(&a.p) == Phase::Crossing
                && sched.phase(&b.p) == Phase::Crossing
        })
        .count()
}
