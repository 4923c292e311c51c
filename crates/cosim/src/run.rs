//! One run of a scenario variant: SUMO advances, each connected car's agent reads its
//! own state and what it perceives, publishes them, maintains its lease through the
//! store, and commands its speed in SUMO. Lockstep, on simulation time.

use crate::demand::{kind_of_vtype, routes_xml};
use crate::perception::{corner_buildings, visible};
use crate::qcars::QcarFleet;
use crate::report::{Comm, Latency, LeaseCounts, RunReport, Vehicles};
use crate::scenario::{
    EmergencyStops, Junction, PolicyName, Scale, Scenario, Variant, VehicleKind,
};
use crate::sensing::{Observer, PerceptionMode, Sensing};
use crate::world::{
    obstacle_shape, overlapping_pairs, pair, person_shape, vehicle_shape, Owner, Tracked,
};
use leaseway_agent::{participants, Fix, LeaseAgent, Next, Perceived, Period, Seen, SpeedCommand};
use leaseway_core::*;
use leaseway_store::{
    Kv, Layout, LeaseStore, OpCounts, StoreError, SurroundingObject, VehicleState,
};
use leaseway_sumo::frames::dir_from_sumo_angle;
use leaseway_sumo::netfile::NetInfo;
use leaseway_sumo::{
    PersonObs, SumoBackend, SumoError, SumoLaunch, VehicleObs, LANE_CHANGE_STRATEGIC_ONLY,
    SPEED_MODE_EMERGENCY, SPEED_MODE_IGNORE_JUNCTION,
};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The network or scenario is unusable.
    #[error("{0}")]
    Input(String),
    /// SUMO failed (did not start, died, refused a command).
    #[error("run {run} at t = {t:.1} s: {source}")]
    Sumo {
        /// Run name.
        run: String,
        /// Simulation time.
        t: f64,
        /// What SUMO said.
        source: SumoError,
    },
    /// The store failed.
    #[error("run {run} at t = {t:.1} s: store: {source}")]
    Store {
        /// Run name.
        run: String,
        /// Simulation time.
        t: f64,
        /// What failed.
        source: StoreError,
    },
}

/// Starts a SUMO for a launch (libsumo or TraCI: the caller's choice).
pub type StartSumo<'a> = dyn FnMut(&SumoLaunch) -> Result<Box<dyn SumoBackend>, SumoError> + 'a;

/// The scheduler set-up of a variant.
pub fn scheduler_for(sc: &Scenario, policy: PolicyName) -> Result<Scheduler, RunError> {
    let layout = if policy == PolicyName::LeaseGrid {
        BlockLayout::Grid { n: sc.grid }
    } else {
        BlockLayout::Single
    };
    let pol = if policy == PolicyName::Lock {
        Policy::Lock
    } else {
        Policy::Lease
    };
    let (mut spec, cfg) = match sc.scale {
        Scale::Lab => (IntersectionSpec::lab(layout), SchedulerConfig::lab(pol)),
        Scale::City => (IntersectionSpec::city(layout), SchedulerConfig::city(pol)),
    };
    if let Some(shape) = sc.turn_shape {
        spec.turn_shape = shape;
    }
    if let Some(shape) = sc.non_v2v_turn_shape {
        spec.non_v2v_turn_shape = Some(shape);
    }
    let cfg = sc.scheduler.apply(cfg);
    let ix = Intersection::build(spec).map_err(|e| RunError::Input(e.to_string()))?;
    Scheduler::new(ix, cfg)
        .map_err(|e| RunError::Input(format!("{}: [scheduler]: {e}", sc.file.display())))
}

/// Runs one variant into `out_dir`.
pub fn run_variant(
    sc: &Scenario,
    v: &Variant,
    kv: Arc<dyn Kv>,
    prefix: &str,
    out_dir: &Path,
    start: &mut StartSumo,
    bar: &indicatif::ProgressBar,
) -> Result<RunReport, RunError> {
    let wall = Instant::now();
    let net_file = sc.network(v.junction);
    let net = NetInfo::read(&net_file, "C").map_err(|e| RunError::Input(e.to_string()))?;
    std::fs::create_dir_all(out_dir)
        .map_err(|e| RunError::Input(format!("creating {}: {e}", out_dir.display())))?;
    let xml = routes_xml(sc, &net);
    let routes = out_dir.join("routes.rou.xml");
    std::fs::write(&routes, xml)
        .map_err(|e| RunError::Input(format!("writing {}: {e}", routes.display())))?;
    let launch = SumoLaunch {
        net: net_file.clone(),
        routes: vec![routes],
        step_s: sc.step_s,
        seed: sc.seed,
        end_s: sc.duration_s,
        out_dir: out_dir.to_path_buf(),
    };
    let sumo_err = |t: f64| {
        move |source: SumoError| RunError::Sumo {
            run: v.name.clone(),
            t,
            source,
        }
    };
    let mut sim = start(&launch).map_err(sumo_err(0.0))?;
    let sched = scheduler_for(sc, v.policy)?;
    let ix = sched.intersection().clone();
    let cfg = sched.config().clone();
    let scale = if sc.scale == Scale::Lab { 10.0 } else { 1.0 };
    let frames = net.frames(scale);
    let range = sc
        .perception_range_m
        .unwrap_or(if sc.scale == Scale::Lab { 3.0 } else { 60.0 });
    let check_radius = ix.spec.half()
        + if ix.spec.crosswalks {
            ix.spec.crosswalk_width
        } else {
            0.0
        }
        + 0.3 * ix.spec.arm_length;
    let buildings = if sc.buildings {
        corner_buildings(&ix, if sc.scale == Scale::Lab { 0.1 } else { 3.0 })
    } else {
        Vec::new()
    };
    let store = LeaseStore::new(
        kv.clone(),
        Layout {
            prefix: prefix.to_string(),
        },
        ix.clone(),
    );
    // The lease table as etcd's watch delivers it: each step starts from this copy
    // instead of reading the table (the agents' own commits are noted in it at once).
    let mut table_watch: Option<leaseway_store::TableWatch> = None;
    let leaseway = v.junction == Junction::Leaseway && v.communication;
    // Lab scale at a leaseway junction: the connected cars are simulated QCars.
    let mut fleet = if v.junction == Junction::Leaseway {
        sc.simulated_qcars()
            .map(|q| QcarFleet::new(q, &buildings, sc.seed))
    } else {
        None
    };
    let mut physics_pairs: BTreeMap<(String, String), f64> = BTreeMap::new();
    // Simulated sensors, for the connected cars of a leaseway junction.
    let k = if sc.scale == Scale::Lab { 1.0 } else { 10.0 };
    let mut sensing = (sc.perception.mode == PerceptionMode::Sensors && leaseway)
        .then(|| Sensing::new(&sc.perception, k, range, sc.seed));
    let v2v_head = cfg.v2v_footprint.head;
    // Physical cars (hardware in the loop): the bridge, and pacing to the wall clock.
    let mut bridge = if sc.physical.is_empty() || !leaseway {
        None
    } else {
        let b = crate::physical::PhysicalBridge::start(sc, v.policy, &store, &ix, k)
            .map_err(|e| RunError::Input(format!("starting the HIL bridge: {e}")))?;
        bar.println(format!(
            "{}: waiting for physical cars {} (leaseway agent --prefix {prefix} --id ...); intersection clock at udp://{}",
            v.name,
            sc.physical.iter().map(|p| p.id.as_str()).collect::<Vec<_>>().join(", "),
            b.clock_addr()
        ));
        Some(b)
    };
    let mut pacer =
        (sc.realtime || bridge.is_some()).then(|| crate::physical::Pacer::new(sc.step_s));
    let nv_head = cfg.non_v2v_footprint.head;

    // Looked up several times per vehicle per step (a hash: the ordered map's string
    // comparisons were a tenth of the step's own time). Only ever iterated for
    // order-independent totals.
    let mut tracked: rustc_hash::FxHashMap<String, Tracked> = Default::default();
    let mut ops = OpCounts::default();
    let mut leases = LeaseCounts::default();
    let mut overlap_set: BTreeSet<(u16, String, String)> = BTreeSet::new();
    // Colliding pairs and when each was first seen.
    let (mut sumo_pairs, mut footprint_pairs): (
        BTreeMap<(String, String), f64>,
        BTreeMap<(String, String), f64>,
    ) = (BTreeMap::new(), BTreeMap::new());
    // Footprint contacts with walkers on the pavement (see `world::kerb_contact`): not
    // collisions, reported beside them.
    let mut kerb_pairs: BTreeMap<(String, String), f64> = BTreeMap::new();
    let mut trails = crate::world::Trails::default();
    // Connected cars' hardest braking, against the scheduler's emergency limit.
    let mut braking = crate::report::Braking::default();
    // Each colliding pair's standing still at first contact (a, b), from the speeds of
    // this step and the one before.
    let mut contact: BTreeMap<(String, String), (bool, bool)> = BTreeMap::new();
    let mut obs_before: (Vec<VehicleObs>, Vec<PersonObs>) = (Vec::new(), Vec::new());
    // LEASEWAY_TRACE: each connected car's blocks along its path, once.
    let mut spans_traced: BTreeSet<String> = BTreeSet::new();
    let mut latencies: Vec<f64> = Vec::new();
    let mut agent_seconds = 0.0;
    let mut peak_approaching = 0;
    let mut pedestrians_seen = BTreeSet::new();
    let steps = (sc.duration_s / sc.step_s).round() as u64;
    bar.set_length(steps);
    bar.set_position(0);
    bar.set_message(v.name.clone());
    let mut t = 0.0;
    // LEASEWAY_TRACE=1: every agent's decision on stderr, for debugging a scenario.
    let trace = std::env::var_os("LEASEWAY_TRACE").is_some_and(|v| !v.is_empty() && v != "0");
    // LEASEWAY_TRACE_STEPS=MS: where the time went in every step whose work took longer.
    let trace_steps: Option<f64> = std::env::var("LEASEWAY_TRACE_STEPS")
        .ok()
        .and_then(|x| x.parse().ok());
    for step in 1..=steps {
        if let Some(p) = pacer.as_mut() {
            p.begin();
        }
        let step_began = Instant::now();
        t = sim.step().map_err(sumo_err(t))?;
        let sumo_stepped = Instant::now();
        let now = Time::from_secs(t);
        let vehicles = sim.vehicles().map_err(sumo_err(t))?;
        let persons = sim.persons().map_err(sumo_err(t))?;
        for c in sim.collisions().map_err(sumo_err(t))? {
            sumo_pairs.entry(pair(&c.collider, &c.victim)).or_insert(t);
        }
        for p in &persons {
            if !pedestrians_seen.contains(&p.id) {
                pedestrians_seen.insert(p.id.clone());
            }
        }
        // New vehicles: kind, movement, and who drives them.
        for veh in &vehicles {
            if tracked.contains_key(&veh.id) {
                continue;
            }
            if veh.vtype == "physical" {
                let route = sim.route(&veh.id).map_err(sumo_err(t))?;
                tracked.insert(
                    veh.id.clone(),
                    Tracked {
                        pid: ParticipantId::from(veh.id.as_str()),
                        kind: VehicleKind::V2v,
                        owner: Owner::Physical,
                        movement: net.movement(&route),
                        agent: None,
                        entered: None,
                        exited: None,
                        released: false,
                        last_speed: None,
                        last_mode: -1,
                        prev: None,
                        prev_speed: None,
                        lane_kept: true,
                    },
                );
                continue;
            }
            let kind = kind_of_vtype(&veh.vtype).ok_or_else(|| {
                RunError::Input(format!(
                    "vehicle {} has vType {} that leaseway did not write",
                    veh.id, veh.vtype
                ))
            })?;
            let route = sim.route(&veh.id).map_err(sumo_err(t))?;
            let movement = net.movement(&route);
            let owner = if kind == VehicleKind::V2v && leaseway {
                Owner::LeasewaySpeed
            } else {
                Owner::Sumo
            };
            let pid = ParticipantId::from(veh.id.as_str());
            let agent = match movement {
                Some((from, turn)) if kind == VehicleKind::V2v => {
                    Some(LeaseAgent::new(pid.clone(), Some(from), turn))
                }
                _ => None,
            };
            let mut tr = Tracked {
                pid,
                kind,
                owner,
                movement,
                agent,
                entered: None,
                exited: None,
                released: false,
                last_speed: None,
                last_mode: -1,
                prev: None,
                prev_speed: None,
                lane_kept: false,
            };
            let ignores_rules = kind == VehicleKind::Blind
                || (kind == VehicleKind::V2v && v.junction == Junction::Leaseway);
            if ignores_rules {
                sim.set_speed_mode(&veh.id, SPEED_MODE_IGNORE_JUNCTION)
                    .map_err(sumo_err(t))?;
                tr.last_mode = SPEED_MODE_IGNORE_JUNCTION;
            }
            tracked.insert(veh.id.clone(), tr);
        }
        // The lease table as read this step (by the bridge), for the agents to start from.
        let mut step_table: Option<leaseway_core::LeaseTable> = None;
        // What perception can see this step.
        let mut seen: Vec<Seen> = Vec::new();
        // A car queued behind another on its approach lane cannot reach the box first:
        // only the first in each lane is given a priority lease (else a non-V2V car
        // stuck behind a connected car would hold the blocks that car waits for).
        // (The nearest distance to the centre on each approach lane, once per step: some
        // other car in the lane is nearer exactly when that minimum is below one's own.)
        let mut lane_nearest: rustc_hash::FxHashMap<(&str, i32), f64> = Default::default();
        for o in vehicles
            .iter()
            .filter(|o| net.incoming.contains_key(&o.road))
        {
            let d = frames.net_to_ix(o.x, o.y).norm();
            lane_nearest
                .entry((o.road.as_str(), o.lane))
                .and_modify(|m| *m = m.min(d))
                .or_insert(d);
        }
        let queued = |x: &leaseway_sumo::VehicleObs| {
            lane_nearest
                .get(&(x.road.as_str(), x.lane))
                .is_some_and(|&m| m < frames.net_to_ix(x.x, x.y).norm())
        };
        for veh in vehicles
            .iter()
            .filter(|x| tracked[&x.id].kind != VehicleKind::V2v && !queued(x))
        {
            let (pos, dir) = frames.vehicle_to_ix(veh.x, veh.y, veh.angle, nv_head);
            seen.push(Seen {
                id: veh.id.clone(),
                kind: ParticipantKind::NonV2v,
                pos,
                dir,
                speed: frames.speed_to_ix(veh.speed),
                obstacle: false,
            });
        }
        for p in &persons {
            seen.push(Seen {
                id: p.id.clone(),
                kind: ParticipantKind::Pedestrian,
                pos: frames.net_to_ix(p.x, p.y),
                dir: dir_from_sumo_angle(p.angle),
                speed: frames.speed_to_ix(p.speed),
                obstacle: false,
            });
        }
        for (i, o) in sc.obstacle.iter().enumerate() {
            if t >= o.appears_s && t < o.clears_s {
                seen.push(Seen {
                    id: format!("obstacle{i}"),
                    kind: ParticipantKind::Obstacle,
                    pos: Vec2::new(o.x, o.y),
                    dir: Vec2::new(1.0, 0.0),
                    speed: 0.0,
                    obstacle: true,
                });
            }
        }
        if trace {
            for x in persons.iter() {
                let at = frames.net_to_ix(x.x, x.y);
                if at.norm() < check_radius {
                    eprintln!(
                        "person t={t:.1} {} {} v={:.2} at ({:.2}, {:.2})",
                        x.id, x.road, x.speed, at.x, at.y
                    );
                }
            }
            for x in vehicles
                .iter()
                .filter(|x| tracked[&x.id].kind != VehicleKind::V2v)
            {
                eprintln!(
                    "human t={t:.1} {} {} lane {} v={:.2} at {:?} queued={}",
                    x.id,
                    x.road,
                    x.lane,
                    x.speed,
                    frames.net_to_ix(x.x, x.y),
                    queued(x)
                );
            }
        }
        // Every footprint this step (vehicles, then persons) and the obstacles present: the
        // sensors' scene, the physics' mirror and the collision check all read these.
        let mut footprints: Vec<crate::world::Shape> =
            vehicles.iter().map(|x| vehicle_shape(x, &frames)).collect();
        footprints.extend(persons.iter().map(|p| person_shape(p, &frames)));
        trails.update(&mut footprints, check_radius);
        let obstacles_now: Vec<crate::world::Shape> = sc
            .obstacle
            .iter()
            .enumerate()
            .filter(|(_, o)| t >= o.appears_s && t < o.clears_s)
            .map(|(i, o)| obstacle_shape(i, o))
            .collect();
        // Simulated sensors: what the connected cars near the crossroads perceive replaces
        // the ground truth (obstacles stay: the sensors do not model them).
        let mut observed_by: Option<BTreeMap<String, BTreeSet<usize>>> = None;
        if let Some(sn) = sensing.as_mut() {
            let (scene, index) = Sensing::scene(&footprints, &buildings, k);
            // The cars that decide: near the box (as the agents' `far` below) and first in
            // their lane (a queued car follows the one ahead; it needs no surroundings).
            let reach = ix.spec.half()
                + 1.25 * cfg.apply_distance
                + 0.5 * (cfg.v2v_footprint.head + cfg.v2v_footprint.tail);
            let observers: Vec<Observer> = vehicles
                .iter()
                .filter(|x| {
                    tracked[&x.id].kind == VehicleKind::V2v
                        && !tracked[&x.id].released
                        && !queued(x)
                })
                .filter_map(|x| index.get(&x.id).map(|&i| (x, &scene.bodies[i].obb)))
                .filter(|(_, b)| b.center.norm() <= reach)
                .map(|(x, b)| Observer {
                    id: &x.id,
                    centre: b.center,
                    heading: b.axis.y.atan2(b.axis.x),
                })
                .collect();
            let connected: BTreeSet<&str> = vehicles
                .iter()
                .filter(|x| tracked[&x.id].kind == VehicleKind::V2v)
                .map(|x| x.id.as_str())
                .collect();
            let targets: BTreeSet<&str> = vehicles
                .iter()
                .filter(|x| tracked[&x.id].kind != VehicleKind::V2v)
                .map(|x| x.id.as_str())
                .chain(persons.iter().map(|p| p.id.as_str()))
                .collect();
            let (mut objs, mut by) = sn.step(
                t, &scene, &index, &observers, &connected, &targets, &ix, &cfg,
            );
            // Obstacles: from the truth, seen by whoever has them in line of sight.
            let first_obstacle = objs.len();
            objs.extend(seen.iter().filter(|o| o.obstacle).cloned());
            for o in &observers {
                for (j, ob) in objs.iter().enumerate().skip(first_obstacle) {
                    if visible(o.centre, ob.pos, range, &buildings) {
                        by.entry(o.id.to_string()).or_default().insert(j);
                    }
                }
            }
            seen = objs;
            observed_by = Some(by);
        }
        let perceived = Instant::now();
        if let Some(b) = bridge.as_mut() {
            // Physical cars into SUMO; a stale one becomes an obstacle every simulated
            // agent sees; the traffic their agents must see into the store.
            let store_err = |source: StoreError| RunError::Store {
                run: v.name.clone(),
                t,
                source,
            };
            let mut table = store
                .table_watched(&mut table_watch, &mut ops)
                .map_err(store_err)?;
            let lost = b
                .step(
                    t,
                    &mut *sim,
                    &vehicles,
                    &store,
                    &sched,
                    &frames,
                    Some(&table),
                )
                .map_err(|e| match e {
                    crate::physical::BridgeError::Sumo(source) => RunError::Sumo {
                        run: v.name.clone(),
                        t,
                        source,
                    },
                    crate::physical::BridgeError::Store(source) => RunError::Store {
                        run: v.name.clone(),
                        t,
                        source,
                    },
                    crate::physical::BridgeError::Clock(m) => RunError::Input(m),
                })?;
            let back = b.take_hand_overs();
            if !back.is_empty() {
                let now = Time::from_secs(t);
                // (Applied again to a fresh read after a lost race: what counts is the last.)
                let mut changed = Vec::new();
                table = store
                    .update_watched(&mut table_watch, 20, &mut ops, |tb| {
                        changed.clear();
                        for (id, blocks) in &back {
                            let prefix = leaseway_agent::stand_in_prefix(&id.0);
                            if tb.hand_over(&prefix, id, blocks, now) {
                                changed.push(id.clone());
                            }
                        }
                    })
                    .map_err(store_err)?;
                for id in changed {
                    b.handed_over(&id);
                }
            }
            // A lost car's stand-in holds what lies ahead of it from where it stopped, from
            // when the car's own windows end: registered here every step it is lost, as an
            // agent that sees it would. (Left to the connected cars' agents, nobody held the
            // block a physical car stood in once its dead agent's window there ran out, when
            // no connected car was deciding nearby: HIL agent-restart run.)
            if !lost.is_empty() {
                let now = Time::from_secs(t);
                let parts: Vec<Participant> =
                    lost.iter().flat_map(|o| participants(&ix, o)).collect();
                table = store
                    .update_watched(&mut table_watch, 20, &mut ops, |tb| {
                        *tb = sched.decide(now, &parts, tb).table;
                    })
                    .map_err(store_err)?;
            }
            step_table = Some(table);
            for o in lost {
                let j = seen.len();
                seen.push(o);
                if let Some(by) = observed_by.as_mut() {
                    for x in vehicles.iter().filter(|x| {
                        tracked
                            .get(&x.id)
                            .is_some_and(|tr| tr.kind == VehicleKind::V2v)
                    }) {
                        by.entry(x.id.clone()).or_default().insert(j);
                    }
                }
            }
            b.publish_traffic(t, &seen, &store).map_err(store_err)?;
        }
        // Each object's candidate paths, once per step (not once per observer), and only
        // for objects some deciding agent sees.
        let bridged = Instant::now();
        let seen_parts: Vec<std::cell::OnceCell<Vec<Participant>>> =
            seen.iter().map(|_| std::cell::OnceCell::new()).collect();
        let mut table_dumped = false;
        // The agents take turns: each starts from the table as the previous one left it
        // (a guarded commit still catches a physical car's agent writing in between).
        let mut table_cache = match step_table.take() {
            Some(t) => Some(t),
            None if vehicles.iter().any(|x| {
                tracked
                    .get(&x.id)
                    .is_some_and(|tr| tr.owner == Owner::LeasewaySpeed)
            }) =>
            {
                Some(
                    store
                        .table_watched(&mut table_watch, &mut ops)
                        .map_err(|source| RunError::Store {
                            run: v.name.clone(),
                            t,
                            source,
                        })?,
                )
            }
            None => None,
        };
        // Paced to the wall clock, the simulated cars' states go out together at the end of
        // the step (same bytes, a few requests instead of one per car).
        let mut batch: Vec<(VehicleState, Vec<(String, SurroundingObject)>)> = Vec::new();
        let approaching = vehicles
            .iter()
            .filter(|x| {
                net.incoming.contains_key(&x.road)
                    && frames.net_to_ix(x.x, x.y).norm()
                        <= cfg.apply_distance + ix.spec.half() + 10.0 / frames.scale
            })
            .count();
        peak_approaching = peak_approaching.max(approaching);
        // Each connected car's agent, in id order.
        for veh in &vehicles {
            let tr = tracked.get_mut(&veh.id).expect("tracked above");
            if tr.owner == Owner::Physical {
                continue;
            }
            let Some(agent) = tr.agent.as_mut() else {
                continue;
            };
            let (pos, dir) = frames.vehicle_to_ix(veh.x, veh.y, veh.angle, v2v_head);
            let truth_fix = Fix {
                pos,
                dir,
                speed: frames.speed_to_ix(veh.speed),
                at: now,
                s: None,
            };
            let Some(truth) = agent.place(&sched, now, truth_fix, queued(veh)) else {
                continue;
            };
            let (path, s) = (truth.path, truth.s_measured);
            if let Some(f) = fleet.as_mut() {
                // It becomes a QCar where SUMO inserted it, once, before its zone.
                if tr.owner != Owner::Qcar
                    && !tr.released
                    && tr.entered.is_none()
                    && truth.phase == Phase::Planning
                {
                    f.spawn(
                        &veh.id,
                        &ix.paths[path.0 as usize].line,
                        pos,
                        dir,
                        truth.fix.speed,
                        (cfg.limits.accel, f64::INFINITY),
                    );
                    tr.owner = Owner::Qcar;
                    // A QCar drives the path it was spawned on.
                    agent.keep_path();
                }
            }
            let qcar = tr.owner == Owner::Qcar;
            let (true_phase, true_speed) = (truth.phase, truth.fix.speed);
            {
                // Zone entry and exit times, interpolated between steps (a 0.1 s step would
                // otherwise quantize a 6 s crossing by up to 3%).
                let sp = sched.spans(ParticipantKind::V2v, path);
                let first = sp.iter().map(|b| b.s_enter).fold(f64::INFINITY, f64::min);
                let last = sp
                    .iter()
                    .map(|b| b.s_exit)
                    .fold(f64::NEG_INFINITY, f64::max);
                let at = |line: f64| -> Time {
                    match tr.prev {
                        Some((t0, s0)) if s > s0 && s0 < line => Time::from_secs(
                            t0 + (t - t0) * ((line - s0) / (s - s0)).clamp(0.0, 1.0),
                        ),
                        _ => now,
                    }
                };
                if true_phase != Phase::Planning && tr.entered.is_none() {
                    tr.entered = Some(at(first));
                }
                if true_phase == Phase::PostCrossing && tr.exited.is_none() {
                    tr.exited = Some(at(last));
                }
                // How hard it braked since the last step (consecutive steps only).
                if let (Some((t0, _)), Some(v0)) = (tr.prev, tr.prev_speed) {
                    if (t - t0 - sc.step_s).abs() < 1e-6 {
                        let decel = (v0 - truth.fix.speed) / sc.step_s;
                        braking.max_decel = braking.max_decel.max(decel);
                        if decel > cfg.limits.emergency_brake * 1.01 {
                            braking.steps_over += 1;
                        }
                    }
                }
                tr.prev_speed = Some(truth.fix.speed);
                tr.prev = Some((t, s));
            }
            if qcar && !v.communication {
                // No communication: it drives through at its speed, trusting nobody comes;
                // handed back to SUMO once through.
                let f = fleet.as_mut().expect("a QCar has a fleet");
                f.command(&veh.id, cfg.limits.v_max, false);
                if true_phase == Phase::PostCrossing {
                    f.release(&veh.id);
                    tr.owner = Owner::Sumo;
                    tr.released = true;
                    sim.set_speed(&veh.id, -1.0).map_err(sumo_err(t))?;
                }
                continue;
            }
            if tr.owner != Owner::LeasewaySpeed && !qcar {
                if !v.communication && tr.last_speed.is_none() {
                    // No communication: it drives through at its speed, trusting nobody comes.
                    sim.set_speed(&veh.id, frames.speed_to_net(cfg.limits.v_max))
                        .map_err(sumo_err(t))?;
                    tr.last_speed = Some(cfg.limits.v_max);
                }
                continue;
            }
            if tr.released {
                continue;
            }
            agent_seconds += sc.step_s;
            // A QCar's agent knows only its odometry; the metrics above use the truth.
            let period = match fleet.as_ref().and_then(|f| f.estimate(&veh.id)) {
                Some((s_est, v_est)) if qcar => {
                    agent.with_own_estimate(&sched, &truth, s_est, v_est)
                }
                _ => truth,
            };
            // Within its apply distance it keeps its lane: a lease is for one lane's blocks,
            // and SUMO moved cars waiting at the line to the free lane beside them (speed
            // gain), whose blocks they then crossed on their old lane's lease, into a car
            // holding them. Strategic changes (a lane its route needs) stay allowed.
            if !tr.lane_kept && period.to_zone() <= cfg.apply_distance {
                sim.set_lane_change_mode(&veh.id, LANE_CHANGE_STRATEGIC_ONLY)
                    .map_err(sumo_err(t))?;
                tr.lane_kept = true;
            }
            let mut mine: Vec<Perceived> = Vec::new();
            if period.wants_surroundings() {
                let mine_idx = observed_by
                    .as_ref()
                    .map(|b| b.get(&veh.id).cloned().unwrap_or_default());
                let sees = |j: usize, o: &Seen| match &mine_idx {
                    Some(set) => set.contains(&j),
                    None => visible(pos, o.pos, range, &buildings),
                };
                for (_, (o, parts)) in seen
                    .iter()
                    .zip(&seen_parts)
                    .enumerate()
                    .filter(|(j, (o, _))| sees(*j, o))
                {
                    mine.push(Perceived {
                        object: o,
                        participants: parts.get_or_init(|| participants(&ix, o)),
                    });
                }
            }
            let started = Instant::now();
            let ready = agent.ready(&sched, &period, &mine, &[]);
            let store_err = |source: StoreError| RunError::Store {
                run: v.name.clone(),
                t,
                source,
            };
            if pacer.is_some() {
                batch.push((
                    ready.state,
                    ready
                        .surroundings
                        .iter()
                        .map(|(id, o)| (id.to_string(), o.clone()))
                        .collect(),
                ));
            } else {
                store
                    .publish(&ready.state, &ready.surroundings, &mut ops)
                    .map_err(store_err)?;
            }
            let ps = match ready.next {
                Next::Lease(ps) => ps,
                Next::Command(command) => {
                    // Nothing to lease yet: SUMO drives it (car following at its top
                    // speed), capped so that it can stop at the line if it is still
                    // without a lease.
                    let cap = match command {
                        SpeedCommand::AtMost(cap) => cap,
                        _ => 0.0,
                    };
                    if qcar {
                        fleet.as_mut().expect("a QCar has a fleet").command(
                            &veh.id,
                            cap.min(cfg.limits.v_max),
                            false,
                        );
                        latencies.push(started.elapsed().as_secs_f64() * 1e3);
                        continue;
                    }
                    let want = if cap < cfg.limits.v_max {
                        Some(cap)
                    } else {
                        None
                    };
                    if want != tr.last_speed {
                        sim.set_speed(&veh.id, want.map_or(-1.0, |x| frames.speed_to_net(x)))
                            .map_err(sumo_err(t))?;
                        tr.last_speed = want;
                    }
                    latencies.push(started.elapsed().as_secs_f64() * 1e3);
                    continue;
                }
            };
            let d = store
                .step_cached(&mut table_cache, &sched, now, &ps, 20, &mut ops)
                .map_err(store_err)?;
            latencies.push(started.elapsed().as_secs_f64() * 1e3);
            for e in &d.events {
                leases.count(e.kind);
            }
            for (b, x, y) in d.table.overlaps() {
                overlap_set.insert((b.0, x.owner.0.to_string(), y.owner.0.to_string()));
            }
            if trace {
                let traced = Traced {
                    t,
                    id: &veh.id,
                    period: &period,
                    true_s: s,
                    true_speed,
                };
                trace_decision(&sched, &traced, &d, &mut table_dumped, &mut spans_traced);
            }
            let command = agent.decided(&period, &d);
            if command == SpeedCommand::Released {
                // Lease cancelled after crossing: hand the car back to SUMO.
                tr.released = true;
                if qcar {
                    fleet.as_mut().expect("a QCar has a fleet").release(&veh.id);
                    tr.owner = Owner::Sumo;
                }
                sim.set_speed(&veh.id, -1.0).map_err(sumo_err(t))?;
                continue;
            }
            if qcar {
                let (speed, emergency) = match command {
                    SpeedCommand::Cruise => (cfg.limits.v_max, false),
                    SpeedCommand::Emergency(v) => (v, true),
                    SpeedCommand::Follow(v) | SpeedCommand::AtMost(v) => (v, false),
                    SpeedCommand::Released => unreachable!("handled above"),
                };
                fleet
                    .as_mut()
                    .expect("a QCar has a fleet")
                    .command(&veh.id, speed, emergency);
                continue;
            }
            let mode = if matches!(command, SpeedCommand::Emergency(_)) {
                SPEED_MODE_EMERGENCY
            } else {
                SPEED_MODE_IGNORE_JUNCTION
            };
            if mode != tr.last_mode {
                sim.set_speed_mode(&veh.id, mode).map_err(sumo_err(t))?;
                tr.last_mode = mode;
            }
            let want = match command {
                SpeedCommand::Cruise | SpeedCommand::Released => None,
                // SUMO would stop it within the step (its deceleration limit is off for an
                // emergency stop): brake it at the limit the scheduler counts on instead.
                SpeedCommand::Emergency(v) if sc.emergency_stops == EmergencyStops::Physical => {
                    Some(v.max(true_speed - cfg.limits.emergency_brake * sc.step_s))
                }
                SpeedCommand::Emergency(v) | SpeedCommand::Follow(v) | SpeedCommand::AtMost(v) => {
                    Some(v)
                }
            };
            if want != tr.last_speed {
                sim.set_speed(&veh.id, want.map_or(-1.0, |x| frames.speed_to_net(x)))
                    .map_err(sumo_err(t))?;
                tr.last_speed = want;
            }
        }
        let decided = Instant::now();
        if let (Some(w), Some(tb)) = (table_watch.as_mut(), table_cache.as_ref()) {
            w.note_table(&store, tb);
        }
        if !batch.is_empty() {
            store
                .publish_many(&batch, &mut ops)
                .map_err(|source| RunError::Store {
                    run: v.name.clone(),
                    t,
                    source,
                })?;
        }
        if let Some(f) = fleet.as_mut() {
            // What SUMO moves (and the obstacles present) into rapier; physics one step;
            // each QCar's pose back into SUMO, keeping its route.
            let others: Vec<_> = footprints
                .iter()
                .filter(|s| !f.has(&s.id))
                .chain(&obstacles_now)
                .cloned()
                .collect();
            f.mirror(&others);
            for (a, b, _) in f.step(sc.step_s) {
                physics_pairs.entry(pair(&a, &b)).or_insert(t);
            }
            for id in f.ids() {
                let (pos, dir) = f.pose(&id).expect("a QCar in the fleet has a pose");
                let (x, y, angle) = frames.ix_to_vehicle(pos, dir, v2v_head);
                sim.move_to_xy(&id, "", 0, x, y, angle, 1)
                    .map_err(sumo_err(t))?;
            }
        }
        // leaseway's own collision check: every footprint against every other, around the
        // crossroads (at the network's dead ends SUMO's walking areas overlap the road).
        let near = |s: &crate::world::Shape| s.obb.center.norm() <= check_radius;
        let shapes: Vec<_> = footprints
            .iter()
            .filter(|s| near(s))
            .chain(&obstacles_now)
            .cloned()
            .collect();
        let overlaps = overlapping_pairs(&shapes);
        for p in overlaps.kerb {
            kerb_pairs.entry(p).or_insert(t);
        }
        for p in overlaps.collisions {
            if trace && !footprint_pairs.contains_key(&p) {
                // Where the two footprints were when they first touched.
                for s in shapes.iter().filter(|s| s.id == p.0 || s.id == p.1) {
                    let o = &s.obb;
                    eprintln!(
                        "footprint t={t:.1} {} centre ({:.2}, {:.2}) axis ({:.3}, {:.3}) half {:.2} x {:.2}",
                        s.id, o.center.x, o.center.y, o.axis.x, o.axis.y, o.half_len, o.half_width
                    );
                }
            }
            footprint_pairs.entry(p).or_insert(t);
        }
        // Who stood still when a pair first touched: this step's speeds and the last
        // step's (looked up only for a new pair; unknown, e.g. an obstacle, is moving).
        let speed_in = |obs: &(Vec<VehicleObs>, Vec<PersonObs>), id: &str| {
            obs.0
                .iter()
                .find(|v| v.id == id)
                .map(|v| v.speed)
                .or_else(|| obs.1.iter().find(|p| p.id == id).map(|p| p.speed))
        };
        let now_obs = (vehicles, persons);
        for k in sumo_pairs
            .keys()
            .chain(footprint_pairs.keys())
            .chain(physics_pairs.keys())
        {
            if !contact.contains_key(k) {
                let stood = |id: &str| {
                    [speed_in(&now_obs, id), speed_in(&obs_before, id)]
                        .iter()
                        .all(|v| v.is_some_and(|v| v.abs() < 0.1))
                };
                contact.insert(k.clone(), (stood(&k.0), stood(&k.1)));
            }
        }
        obs_before = now_obs;
        if let Some(limit) = trace_steps {
            let ms = |a: Instant, b: Instant| b.duration_since(a).as_secs_f64() * 1e3;
            let end = Instant::now();
            if ms(step_began, end) > limit {
                eprintln!("step t={t:.1}: {:.3} ms: sumo {:.3}, reads+perception {:.3}, bridge {:.3}, agents {:.3}, publish+physics+checks {:.3}", ms(step_began, end), ms(step_began, sumo_stepped), ms(sumo_stepped, perceived), ms(perceived, bridged), ms(bridged, decided), ms(decided, end));
            }
        }
        // Every 16th step (a bar update cost 1% of a fast run); the bar draws at 20 Hz anyway.
        if step % 16 == 0 {
            bar.set_position(step);
        }
        if let Some(p) = pacer.as_mut() {
            p.end();
        }
        if t > 1.0 && sim.min_expected().map_err(sumo_err(t))? == 0 {
            break;
        }
    }
    let final_table = if bridge.is_some() {
        store.read(&mut ops).ok()
    } else {
        None
    };
    let physical = bridge
        .as_mut()
        .map(|b| b.finish(t, &store, final_table.as_ref()))
        .unwrap_or_default();
    sim.close().map_err(sumo_err(t))?;
    drop(sim);
    let trips =
        leaseway_sumo::tripinfo::read(&out_dir.join("tripinfo.xml")).map_err(RunError::Input)?;
    let veh_trips: Vec<_> = trips.iter().filter(|x| !x.person).collect();
    let mean_delay_s = if veh_trips.is_empty() {
        0.0
    } else {
        veh_trips.iter().map(|x| x.time_loss).sum::<f64>() / veh_trips.len() as f64
    };
    let v2v: Vec<&Tracked> = tracked
        .values()
        .filter(|x| x.kind == VehicleKind::V2v)
        .collect();
    let first = v2v.iter().filter_map(|x| x.entered).min();
    let last = v2v.iter().filter_map(|x| x.exited).max();
    let crossing_time_s = match (first, last) {
        (Some(a), Some(b)) if v2v.iter().all(|x| x.exited.is_some()) => Some((b - a).secs()),
        _ => None,
    };
    let mut all_pairs = footprint_pairs.clone();
    for (k, v) in sumo_pairs.iter().chain(&physics_pairs) {
        let e = all_pairs.entry(k.clone()).or_insert(*v);
        *e = e.min(*v);
    }
    let mut physical = physical;
    for p in &mut physical {
        p.collisions = all_pairs
            .keys()
            .filter(|(a, b)| *a == p.id || *b == p.id)
            .count();
    }
    latencies.sort_by(f64::total_cmp);
    let pct = |q: f64| {
        if latencies.is_empty() {
            0.0
        } else {
            latencies[((latencies.len() - 1) as f64 * q).round() as usize]
        }
    };
    leases.overlaps = overlap_set.len();
    let bytes = ops.bytes_read + ops.bytes_written;
    Ok(RunReport {
        name: v.name.clone(),
        junction: v.junction,
        policy: if v.junction == Junction::Leaseway {
            Some(v.policy.as_str().to_string())
        } else {
            None
        },
        communication: v.communication,
        backend: String::new(),
        sim_seconds: t,
        wall_seconds: wall.elapsed().as_secs_f64(),
        // Vehicles that entered the network during the run, by kind.
        vehicles: Vehicles {
            v2v: v2v.len(),
            non_v2v: tracked.len() - v2v.len(),
            total: tracked.len(),
        },
        pedestrians: pedestrians_seen.len(),
        arrived: veh_trips.len(),
        demand_served: veh_trips.len() as f64 / tracked.len().max(1) as f64,
        peak_vehicles_approaching: peak_approaching,
        collisions: all_pairs.len(),
        collisions_sumo: sumo_pairs.len(),
        collisions_footprint: footprint_pairs.len(),
        collisions_physics: physics_pairs.len(),
        collisions_into_standing: all_pairs
            .keys()
            .filter(|k| matches!(contact.get(*k), Some((true, false) | (false, true))))
            .count(),
        qcars: fleet.as_ref().map(|f| f.reports()).unwrap_or_default(),
        perception: sensing.as_ref().map(|s| s.report()),
        physical,
        realtime: pacer.as_ref().map(|p| p.report()),
        braking: crate::report::Braking {
            limit: cfg.limits.emergency_brake,
            ..braking
        },
        kerb_contacts: kerb_pairs
            .iter()
            .filter(|(k, _)| !sumo_pairs.contains_key(*k) && !footprint_pairs.contains_key(*k))
            .map(|((a, b), at)| format!("{a} x {b} at {at:.1} s"))
            .collect(),
        colliding_pairs: all_pairs
            .into_iter()
            .map(|((a, b), at)| {
                let k = (a.clone(), b.clone());
                let by: Vec<&str> = [
                    ("sumo", &sumo_pairs),
                    ("footprint", &footprint_pairs),
                    ("physics", &physics_pairs),
                ]
                .iter()
                .filter(|(_, m)| m.contains_key(&k))
                .map(|(n, _)| *n)
                .collect();
                let by = by.join("+");
                let stood = match contact.get(&k) {
                    Some((true, false)) => format!("; {a} standing"),
                    Some((false, true)) => format!("; {b} standing"),
                    Some((true, true)) => "; both standing".to_string(),
                    _ => String::new(),
                };
                format!("{a} x {b} at {at:.1} s ({by}{stood})")
            })
            .collect(),
        mean_delay_s,
        throughput_veh_per_h: if t > 0.0 {
            veh_trips.len() as f64 * 3600.0 / t
        } else {
            0.0
        },
        crossing_time_s,
        first_entry_s: first.map(|x| x.secs()),
        last_exit_s: last.map(|x| x.secs()),
        leases,
        comm: Comm {
            bytes_per_vehicle_per_s: if agent_seconds > 0.0 {
                bytes as f64 / agent_seconds
            } else {
                0.0
            },
            etcd_ops: ops.total(),
            txns: ops.txns,
            conflicts: ops.conflicts,
            latency_ms: Latency {
                p50: pct(0.5),
                p99: pct(0.99),
            },
        },
        lease_saving_vs_lock: None,
    })
}

/// One agent's decision, for `LEASEWAY_TRACE`.
struct Traced<'a> {
    t: f64,
    id: &'a str,
    period: &'a Period,
    true_s: f64,
    true_speed: f64,
}

/// `LEASEWAY_TRACE`: an agent's decision on stderr; once per car its blocks along its
/// path; with `LEASEWAY_TRACE_TABLE=T[@ID]`, the table after the first (or ID's)
/// decision at T.
fn trace_decision(
    sched: &Scheduler,
    x: &Traced,
    d: &Decision,
    table_dumped: &mut bool,
    spans_traced: &mut BTreeSet<String>,
) {
    let (ix, me, t) = (sched.intersection(), &x.period.me, x.t);
    if std::env::var("LEASEWAY_TRACE_TABLE").is_ok_and(|x| {
        let (at, who) = x.split_once('@').unwrap_or((&x, ""));
        at.parse::<f64>().is_ok_and(|at| (t - at).abs() < 0.05)
            && (who.is_empty() || who == &*me.id.0)
    }) && !std::mem::replace(table_dumped, true)
    {
        for (bi, b) in d.table.blocks.iter().enumerate() {
            let ls: Vec<String> = b
                .leases
                .iter()
                .map(|l| {
                    format!(
                        "{}{}[{:.2},{:.2}]",
                        l.owner.0,
                        if l.committed { "*" } else { "" },
                        l.window.start.secs(),
                        l.window.end.secs()
                    )
                })
                .collect();
            eprintln!("table {} {}", ix.blocks[bi].name, ls.join(" "));
        }
    }
    if spans_traced.insert(me.id.0.to_string()) {
        let sp: Vec<String> = sched
            .spans(me.kind, me.path)
            .iter()
            .map(|b| {
                format!(
                    "{}({}):{:.1}-{:.1}",
                    b.block.0, ix.blocks[b.block.0 as usize].name, b.s_enter, b.s_exit
                )
            })
            .collect();
        eprintln!("spans {} {:?} {}", me.id, me.path, sp.join(" "));
    }
    if let Some(cmd) = d.commands.iter().find(|c| c.id == me.id) {
        eprintln!(
            "trace t={t:.1} {} s={:.3} v={:.3} (true s={:.3} v={:.3}) cmd={:.3} {:?} {:?} {:?} events {:?}",
            x.id,
            me.s,
            me.speed,
            x.true_s,
            x.true_speed,
            cmd.speed,
            cmd.reason,
            x.period.phase,
            d.table.windows_of(&me.id),
            d.events
                .iter()
                .map(|e| format!("{}:{:?}", e.owner.0, e.kind))
                .collect::<Vec<_>>()
        );
    }
}
