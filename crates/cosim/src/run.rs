//! One run of a scenario variant: SUMO advances, each connected car's lease agent reads
//! its own state and what it perceives, publishes them, maintains its lease through the
//! store, and commands its speed in SUMO. Lockstep, on simulation time. [`CoSim`] holds
//! the run's state; each step is one method per phase (admit, perceive, bridge, agents,
//! physics, check); the [`Tally`] it keeps becomes the report.

use crate::budget::DelayCause;
use crate::demand::{kind_of_vtype, routes_xml};
use crate::monitor::{Monitor, TraceOptions};
use crate::perception::{corner_buildings, visible};
use crate::physical::{BridgeError, Pacer, PhysicalBridge};
use crate::qcars::QcarFleet;
use crate::report::RunReport;
use crate::scenario::{
    EmergencyStops, Junction, PolicyName, Scale, Scenario, Variant, VehicleKind,
};
use crate::sensing::{Observer, PerceptionMode, Sensing};
use crate::tally::Tally;
use crate::world::{
    obstacle_shape, person_shape, signalled, vehicle_shape, Owner, Shape, Tracked,
    SIGNALLING_SHARE, SIGNAL_LEAD_S,
};
use leaseway_agent::{participants, Fix, LeaseAgent, Next, Perceived, Period, Seen, SpeedCommand};
use leaseway_core::*;
use leaseway_store::{
    Kv, Layout, LeaseStore, StoreError, SurroundingObject, TableWatch, VehicleState,
};
use leaseway_sumo::frames::{dir_from_sumo_angle, Frames};
use leaseway_sumo::netfile::NetInfo;
use leaseway_sumo::{
    PersonObs, Speed, SumoBackend, SumoError, SumoLaunch, VehicleObs, LANE_CHANGE_STRATEGIC_ONLY,
    SPEED_MODE_EMERGENCY, SPEED_MODE_IGNORE_JUNCTION,
};
use std::cell::OnceCell;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The network or scenario is unusable.
    #[error("{0}")]
    Input(String),
    /// A SUMO file (the network, the trips SUMO wrote) is unreadable or unusable.
    #[error(transparent)]
    File(#[from] leaseway_sumo::FileError),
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

/// What a run needs from its caller besides the scenario.
pub struct RunEdges<'a> {
    /// The store.
    pub kv: Arc<dyn Kv>,
    /// Key prefix of this run.
    pub prefix: &'a str,
    /// Where SUMO's outputs go.
    pub out_dir: &'a Path,
    /// Starts SUMO.
    pub start: &'a mut StartSumo<'a>,
    /// Progress, notices and traces.
    pub monitor: &'a dyn Monitor,
    /// Which traces to give the monitor.
    pub trace: &'a TraceOptions,
}

/// The scenario's fixed geometry for one run: frames, ranges, buildings.
struct Geometry {
    net: NetInfo,
    frames: Frames,
    /// Perception range, intersection metres.
    range: f64,
    /// leaseway's collision check covers footprints within this of the centre.
    check_radius: f64,
    buildings: Vec<Rect>,
    /// Intersection metres per QCar metre (1 in the lab, 10 at city scale).
    k: f64,
}

/// A co-simulated run in progress.
pub struct CoSim<'a> {
    sc: &'a Scenario,
    v: &'a Variant,
    monitor: &'a dyn Monitor,
    trace: &'a TraceOptions,
    out_dir: PathBuf,
    wall: Instant,
    sim: Box<dyn SumoBackend>,
    sched: Scheduler,
    geo: Geometry,
    store: LeaseStore,
    /// What the store's requests had met when this run began (runs of one scenario share
    /// a store).
    outages_before: leaseway_store::Outages,
    /// The lease table as etcd's watch delivers it: each step starts from this copy
    /// instead of reading the table (the agents' own commits are noted in it at once).
    table_watch: Option<TableWatch>,
    /// Connected cars at a leaseway junction with communication.
    leaseway: bool,
    /// Lab scale at a leaseway junction: the connected cars are simulated QCars.
    fleet: Option<QcarFleet>,
    /// Simulated sensors, for the connected cars of a leaseway junction.
    sensing: Option<Sensing>,
    /// Physical cars (hardware in the loop).
    bridge: Option<PhysicalBridge>,
    /// Pacing to the wall clock.
    pacer: Option<Pacer>,
    /// Looked up several times per vehicle per step (a hash: the ordered map's string
    /// comparisons were a tenth of the step's own time). Only ever iterated for
    /// order-independent totals.
    tracked: rustc_hash::FxHashMap<String, Tracked>,
    tally: Tally,
    /// `trace.decisions`: each connected car's blocks along its path, once.
    spans_traced: BTreeSet<String>,
    t: f64,
}

/// What one step sees: SUMO's vehicles and persons, and what perception makes of them.
struct StepData {
    now: Time,
    vehicles: Vec<VehicleObs>,
    persons: Vec<PersonObs>,
    /// Per vehicle: the car directly ahead of it in its approach lane (nearer the box).
    ahead: Vec<Option<ParticipantId>>,
    /// Every footprint this step (vehicles, then persons) and the obstacles present.
    footprints: Vec<Shape>,
    obstacles_now: Vec<Shape>,
    /// What perception can see.
    seen: Vec<Seen>,
    /// With simulated sensors: which of `seen` each connected car perceives.
    observed_by: Option<BTreeMap<String, BTreeSet<usize>>>,
    /// The lease table as the bridge read it, for the agents to start from.
    table: Option<LeaseTable>,
    /// `trace.table_at`: the table was dumped this step.
    table_dumped: bool,
}

/// When each phase of a step ended (`trace.steps_over_ms`).
struct StepClock {
    began: Instant,
    sumo: Instant,
    perceived: Instant,
    bridged: Instant,
    decided: Instant,
}

impl<'a> CoSim<'a> {
    /// Writes the demand, starts SUMO and the store's view, and the bridge to physical cars.
    pub fn start(
        sc: &'a Scenario,
        v: &'a Variant,
        edges: RunEdges<'a>,
    ) -> Result<CoSim<'a>, RunError> {
        let wall = Instant::now();
        let net_file = sc.network(v.junction);
        let net = NetInfo::read(&net_file, "C")?;
        let out_dir = edges.out_dir;
        std::fs::create_dir_all(out_dir)
            .map_err(|e| RunError::Input(format!("creating {}: {e}", out_dir.display())))?;
        let routes = out_dir.join("routes.rou.xml");
        std::fs::write(&routes, routes_xml(sc, &net, v.junction))
            .map_err(|e| RunError::Input(format!("writing {}: {e}", routes.display())))?;
        let launch = SumoLaunch {
            net: net_file.clone(),
            routes: vec![routes],
            step_s: sc.step_s,
            seed: sc.seed,
            end_s: sc.duration_s,
            out_dir: out_dir.to_path_buf(),
        };
        let sim = (edges.start)(&launch).map_err(|source| RunError::Sumo {
            run: v.name.clone(),
            t: 0.0,
            source,
        })?;
        let sched = scheduler_for(sc, v.policy)?;
        let geo = Geometry::of(sc, sched.intersection(), net);
        let store = LeaseStore::new(
            edges.kv.clone(),
            Layout {
                prefix: edges.prefix.to_string(),
            },
            sched.intersection().clone(),
        )
        // Nobody reads the simulated cars' states and surroundings back at their rate:
        // sent as a beacon (dead-reckoned, a heartbeat a second).
        .with_beacon(leaseway_store::Beacon::at_scale(geo.k));
        let leaseway = v.junction == Junction::Leaseway && v.communication;
        let fleet = if v.junction == Junction::Leaseway {
            sc.simulated_qcars()
                .map(|q| QcarFleet::new(q, &geo.buildings, sc.seed))
        } else {
            None
        };
        let sensing = (sc.perception.mode == PerceptionMode::Sensors && leaseway).then(|| {
            Sensing::new(
                &sc.perception,
                geo.k,
                geo.range,
                sc.seed,
                edges.trace.perception,
            )
        });
        let bridge = if sc.physical.is_empty() || !leaseway {
            None
        } else {
            let b = PhysicalBridge::start(sc, v.policy, &store, sched.intersection(), geo.k)
                .map_err(|e| RunError::Input(format!("starting the HIL bridge: {e}")))?;
            edges.monitor.notice(&format!(
                "{}: waiting for physical cars {} (leaseway agent --prefix {} --id ...); intersection clock at udp://{}",
                v.name,
                sc.physical.iter().map(|p| p.id.as_str()).collect::<Vec<_>>().join(", "),
                edges.prefix,
                b.clock_addr()
            ));
            Some(b)
        };
        let pacer = (sc.realtime || bridge.is_some()).then(|| Pacer::new(sc.step_s));
        let blocks = sched.intersection().blocks.iter().map(|b| b.name.clone());
        let tally = Tally::new(crate::timeline::Timeline::new(blocks.collect(), sc.step_s));
        Ok(CoSim {
            sc,
            v,
            monitor: edges.monitor,
            trace: edges.trace,
            out_dir: out_dir.to_path_buf(),
            wall,
            sim,
            sched,
            geo,
            outages_before: edges.kv.outages(),
            store,
            table_watch: None,
            leaseway,
            fleet,
            sensing,
            bridge,
            pacer,
            tracked: Default::default(),
            tally,
            spans_traced: BTreeSet::new(),
            t: 0.0,
        })
    }

    /// Every step to the scenario's end (or until SUMO has no vehicle left), then the report.
    pub fn run(mut self) -> Result<RunReport, RunError> {
        let steps = (self.sc.duration_s / self.sc.step_s).round() as u64;
        self.monitor.run_started(&self.v.name, steps);
        for step in 1..=steps {
            let more = match self.step() {
                Ok(more) => more,
                Err(e) => {
                    // The physical cars' agents see the run end at once (and stop their
                    // cars), not at their own --duration.
                    if let Some(b) = self.bridge.as_mut() {
                        b.finish(self.t, &self.store, None);
                    }
                    return Err(e);
                }
            };
            // Every 16th step (a bar update cost 1% of a fast run).
            if step % 16 == 0 {
                self.monitor.progress(step);
            }
            if !more {
                break;
            }
        }
        self.monitor.run_finished();
        self.finish()
    }

    fn sumo_err(&self) -> impl Fn(SumoError) -> RunError + '_ {
        move |source| RunError::Sumo {
            run: self.v.name.clone(),
            t: self.t,
            source,
        }
    }

    fn store_err(&self) -> impl Fn(StoreError) -> RunError + '_ {
        move |source| RunError::Store {
            run: self.v.name.clone(),
            t: self.t,
            source,
        }
    }

    /// One step; false once SUMO expects no more vehicles.
    fn step(&mut self) -> Result<bool, RunError> {
        if let Some(p) = self.pacer.as_mut() {
            p.begin();
        }
        let began = Instant::now();
        self.t = self.sim.step().map_err(self.sumo_err())?;
        let sumo = Instant::now();
        let mut d = self.read()?;
        self.admit(&d.vehicles)?;
        self.perceive(&mut d);
        self.repair_table(&mut d)?;
        let perceived = Instant::now();
        self.bridge(&mut d)?;
        let bridged = Instant::now();
        self.agents(&mut d)?;
        let decided = Instant::now();
        self.physics(&d)?;
        self.check(d);
        if let Some(limit) = self.trace.steps_over_ms {
            let clock = StepClock {
                began,
                sumo,
                perceived,
                bridged,
                decided,
            };
            self.trace_step(&clock, limit);
        }
        if let Some(p) = self.pacer.as_mut() {
            p.end();
        }
        Ok(!(self.t > 1.0 && self.sim.min_expected().map_err(self.sumo_err())? == 0))
    }

    /// This step's vehicles, persons and SUMO's collisions.
    fn read(&mut self) -> Result<StepData, RunError> {
        let t = self.t;
        let vehicles = self.sim.vehicles().map_err(self.sumo_err())?;
        let persons = self.sim.persons().map_err(self.sumo_err())?;
        for c in self.sim.collisions().map_err(self.sumo_err())? {
            self.tally.sumo_collision(&c.collider, &c.victim, t);
        }
        for p in &persons {
            self.tally.pedestrian(&p.id);
        }
        let ahead = ahead_in_lane(&vehicles, &self.geo);
        Ok(StepData {
            now: Time::from_secs(t),
            vehicles,
            persons,
            ahead,
            footprints: Vec::new(),
            obstacles_now: Vec::new(),
            seen: Vec::new(),
            observed_by: None,
            table: None,
            table_dumped: false,
        })
    }

    /// The run keeps the table: a block quarantined since the last step (a value that
    /// could not be trusted) gets the leases last read there back, guarded.
    /// And a connected car's lease that names no car of this run (only a forger writes
    /// one) is removed.
    fn repair_table(&mut self, d: &mut StepData) -> Result<(), RunError> {
        if let Some(t) = self
            .store
            .repair(&mut self.table_watch, &mut self.tally.ops)
            .map_err(self.store_err())?
        {
            d.table = Some(t);
        }
        if !self.leaseway {
            return Ok(());
        }
        let (tracked, physical) = (&self.tracked, &self.sc.physical);
        let known = |o: &ParticipantId| {
            tracked.contains_key(o.as_str()) || physical.iter().any(|p| p.id == o.as_str())
        };
        if let Some(t) = self
            .store
            .evict_strangers(&mut self.table_watch, &mut self.tally.ops, known)
            .map_err(self.store_err())?
        {
            d.table = Some(t);
        }
        Ok(())
    }

    /// New vehicles: kind, movement, and who drives them.
    fn admit(&mut self, vehicles: &[VehicleObs]) -> Result<(), RunError> {
        for veh in vehicles {
            if self.tracked.contains_key(&veh.id) {
                continue;
            }
            let route = self.sim.route(&veh.id).map_err(self.sumo_err())?;
            let movement = self.geo.net.movement(&route);
            let pid = ParticipantId::from(veh.id.as_str());
            if veh.vtype == "physical" {
                let tr = Tracked::new(pid, VehicleKind::V2v, Owner::Physical, movement, None);
                self.tracked.insert(
                    veh.id.clone(),
                    Tracked {
                        lane_kept: true,
                        ..tr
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
            let owner = if kind == VehicleKind::V2v && self.leaseway {
                Owner::LeasewaySpeed
            } else {
                Owner::Sumo
            };
            let agent = match movement {
                Some((from, turn)) if kind == VehicleKind::V2v => {
                    Some(LeaseAgent::new(pid.clone(), Some(from), turn))
                }
                _ => None,
            };
            let mut tr = Tracked::new(pid, kind, owner, movement, agent);
            let ignores_rules = kind == VehicleKind::Blind
                || (kind == VehicleKind::V2v && self.v.junction == Junction::Leaseway);
            if ignores_rules {
                self.sim
                    .set_speed_mode(&veh.id, SPEED_MODE_IGNORE_JUNCTION)
                    .map_err(self.sumo_err())?;
                tr.last_mode = Some(SPEED_MODE_IGNORE_JUNCTION);
            }
            self.tracked.insert(veh.id.clone(), tr);
        }
        Ok(())
    }

    /// Notes what each non-V2V car's turn signals announce while it is on its approach
    /// lane (in the box it keeps what it announced there: SUMO's blinker then speaks of
    /// the junction's internal lanes).
    fn read_signals(&mut self, d: &StepData) {
        let frames = &self.geo.frames;
        for veh in &d.vehicles {
            let Some(limit) = self.geo.net.edge_speed.get(&veh.road) else {
                continue;
            };
            let Some(tr) = self.tracked.get_mut(&veh.id) else {
                continue;
            };
            if tr.kind == VehicleKind::V2v || !self.geo.net.incoming.contains_key(&veh.road) {
                continue;
            }
            let (pos, _) = frames.vehicle_to_ix(veh.x, veh.y, veh.angle, 0.0);
            let range = SIGNALLING_SHARE * SIGNAL_LEAD_S * frames.speed_to_ix(*limit);
            tr.signalled = signalled(veh.signals, pos.norm() < range);
        }
    }

    /// What perception can see: the ground truth, replaced by the simulated sensors'
    /// tracks where they are on (obstacles stay: the sensors do not model them).
    fn perceive(&mut self, d: &mut StepData) {
        if self.sc.perception.turn_signals {
            self.read_signals(d);
        }
        let (t, frames, sc, tracked) = (self.t, &self.geo.frames, self.sc, &self.tracked);
        let nv_head = self.sched.config().non_v2v_footprint.head;
        // A car queued behind another on its approach lane cannot reach the box first:
        // only the first in each lane is given a priority lease (else a non-V2V car
        // stuck behind a connected car would hold the blocks that car waits for).
        for (veh, _) in d
            .vehicles
            .iter()
            .zip(&d.ahead)
            .filter(|(x, q)| tracked[&x.id].kind != VehicleKind::V2v && q.is_none())
        {
            let (pos, dir) = frames.vehicle_to_ix(veh.x, veh.y, veh.angle, nv_head);
            d.seen.push(Seen {
                id: veh.id.clone(),
                kind: ParticipantKind::NonV2v,
                pos,
                dir,
                speed: frames.speed_to_ix(veh.speed),
                obstacle: false,
                signalled: tracked[&veh.id].signalled,
            });
        }
        for p in &d.persons {
            d.seen.push(Seen {
                id: p.id.clone(),
                kind: ParticipantKind::Pedestrian,
                pos: frames.net_to_ix(p.x, p.y),
                dir: dir_from_sumo_angle(p.angle),
                speed: frames.speed_to_ix(p.speed),
                obstacle: false,
                signalled: None,
            });
        }
        for (i, o) in sc.obstacle.iter().enumerate() {
            if t >= o.appears_s && t < o.clears_s {
                d.seen.push(Seen {
                    id: format!("obstacle{i}"),
                    kind: ParticipantKind::Obstacle,
                    pos: Vec2::new(o.x, o.y),
                    dir: Vec2::new(1.0, 0.0),
                    speed: 0.0,
                    obstacle: true,
                    signalled: None,
                });
            }
        }
        if self.trace.decisions {
            self.trace_others(d);
        }
        // The sensors' scene, the physics' mirror and the collision check all read these.
        d.footprints = d
            .vehicles
            .iter()
            .map(|x| vehicle_shape(x, frames))
            .collect();
        d.footprints
            .extend(d.persons.iter().map(|p| person_shape(p, frames)));
        self.tally
            .trails
            .update(&mut d.footprints, self.geo.check_radius);
        d.obstacles_now = sc
            .obstacle
            .iter()
            .enumerate()
            .filter(|(_, o)| t >= o.appears_s && t < o.clears_s)
            .map(|(i, o)| obstacle_shape(i, o))
            .collect();
        if self.sensing.is_some() {
            self.sense(d);
        }
    }

    /// The simulated sensors of the connected cars near the crossroads.
    fn sense(&mut self, d: &mut StepData) {
        let (ix, cfg, geo) = (self.sched.intersection(), self.sched.config(), &self.geo);
        let Some(sn) = self.sensing.as_mut() else {
            return;
        };
        let (scene, index) = Sensing::scene(&d.footprints, &geo.buildings, geo.k);
        // The cars that decide: near the box (as the agents' `far`) and first in their
        // lane (a queued car follows the one ahead; it needs no surroundings).
        let reach = ix.spec.half()
            + 1.25 * cfg.apply_distance
            + 0.5 * (cfg.v2v_footprint.head + cfg.v2v_footprint.tail);
        let tracked = &self.tracked;
        let observers: Vec<Observer> = d
            .vehicles
            .iter()
            .zip(&d.ahead)
            .filter(|(x, q)| {
                tracked[&x.id].kind == VehicleKind::V2v && !tracked[&x.id].released && q.is_none()
            })
            .filter_map(|(x, _)| index.get(&x.id).map(|&i| (x, &scene.bodies[i].obb)))
            .filter(|(_, b)| b.center.norm() <= reach)
            .map(|(x, b)| Observer {
                id: &x.id,
                centre: b.center,
                heading: b.axis.y.atan2(b.axis.x),
            })
            .collect();
        let connected: BTreeSet<&str> = d
            .vehicles
            .iter()
            .filter(|x| tracked[&x.id].kind == VehicleKind::V2v)
            .map(|x| x.id.as_str())
            .collect();
        let targets: BTreeSet<&str> = d
            .vehicles
            .iter()
            .filter(|x| tracked[&x.id].kind != VehicleKind::V2v)
            .map(|x| x.id.as_str())
            .chain(d.persons.iter().map(|p| p.id.as_str()))
            .collect();
        let (mut objs, mut by) = sn.step(
            self.t, &scene, &index, &observers, &connected, &targets, ix, cfg,
        );
        // Obstacles: from the truth, seen by whoever has them in line of sight.
        let first_obstacle = objs.len();
        objs.extend(d.seen.iter().filter(|o| o.obstacle).cloned());
        for o in &observers {
            for (j, ob) in objs.iter().enumerate().skip(first_obstacle) {
                if visible(o.centre, ob.pos, geo.range, &geo.buildings) {
                    by.entry(o.id.to_string()).or_default().insert(j);
                }
            }
        }
        for line in sn.take_traces() {
            self.monitor.trace(&line);
        }
        d.seen = objs;
        d.observed_by = Some(by);
    }

    /// Physical cars into SUMO; a stale one becomes an obstacle every simulated agent
    /// sees; the traffic their agents must see into the store.
    fn bridge(&mut self, d: &mut StepData) -> Result<(), RunError> {
        let Some(b) = self.bridge.as_mut() else {
            return Ok(());
        };
        let (t, now) = (self.t, d.now);
        let (run, ops) = (&self.v.name, &mut self.tally.ops);
        let store_err = |source: StoreError| RunError::Store {
            run: run.clone(),
            t,
            source,
        };
        let mut table = self
            .store
            .table_watched(&mut self.table_watch, ops)
            .map_err(store_err)?;
        let lost = b
            .step(
                t,
                &mut *self.sim,
                &d.vehicles,
                &self.store,
                &self.sched,
                &self.geo.frames,
                Some(&table),
            )
            .map_err(|e| match e {
                BridgeError::Sumo(source) => RunError::Sumo {
                    run: run.clone(),
                    t,
                    source,
                },
                BridgeError::Store(source) => store_err(source),
                BridgeError::Clock(m) => RunError::Input(m),
            })?;
        let back = b.take_hand_overs();
        if !back.is_empty() {
            // (Applied again to a fresh read after a lost race: what counts is the last.)
            let mut changed = Vec::new();
            table = self
                .store
                .update_watched(&mut self.table_watch, 20, ops, |tb| {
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
            let ix = self.sched.intersection();
            let parts: Vec<Participant> = lost.iter().flat_map(|o| participants(ix, o)).collect();
            let sched = &self.sched;
            table = self
                .store
                .update_watched(&mut self.table_watch, 20, ops, |tb| {
                    *tb = sched.decide(now, &parts, tb).table;
                })
                .map_err(store_err)?;
        }
        d.table = Some(table);
        for o in lost {
            let j = d.seen.len();
            d.seen.push(o);
            if let Some(by) = d.observed_by.as_mut() {
                for x in d.vehicles.iter().filter(|x| {
                    self.tracked
                        .get(&x.id)
                        .is_some_and(|tr| tr.kind == VehicleKind::V2v)
                }) {
                    by.entry(x.id.clone()).or_default().insert(j);
                }
            }
        }
        b.publish_traffic(t, &d.seen, &self.store)
            .map_err(store_err)?;
        Ok(())
    }
}

/// What every connected car's agent shares in one step.
struct AgentStep<'s> {
    d: &'s StepData,
    /// Each object's candidate paths, once per step (not once per observer), and only
    /// for objects some deciding agent sees.
    seen_parts: Vec<OnceCell<Vec<Participant>>>,
    /// The agents take turns: each starts from the table as the previous one left it (a
    /// guarded commit still catches a physical car's agent writing in between).
    table: Option<LeaseTable>,
    /// Paced to the wall clock, the simulated cars' states go out together at the end of
    /// the step (same bytes, a few requests instead of one per car).
    batch: Vec<(VehicleState, Vec<(String, SurroundingObject)>)>,
    table_dumped: bool,
}

impl CoSim<'_> {
    /// Each connected car's agent, in id order.
    fn agents(&mut self, d: &mut StepData) -> Result<(), RunError> {
        let table = match d.table.take() {
            Some(t) => Some(t),
            None if d.vehicles.iter().any(|x| {
                self.tracked
                    .get(&x.id)
                    .is_some_and(|tr| tr.owner == Owner::LeasewaySpeed)
            }) =>
            {
                Some(
                    self.store
                        .table_watched(&mut self.table_watch, &mut self.tally.ops)
                        .map_err(self.store_err())?,
                )
            }
            None => None,
        };
        let (ix, cfg) = (self.sched.intersection(), self.sched.config());
        let frames = &self.geo.frames;
        let approaching = d
            .vehicles
            .iter()
            .filter(|x| {
                self.geo.net.incoming.contains_key(&x.road)
                    && frames.net_to_ix(x.x, x.y).norm()
                        <= cfg.apply_distance + ix.spec.half() + 10.0 / frames.scale
            })
            .count();
        self.tally.peak_approaching = self.tally.peak_approaching.max(approaching);
        let mut a = AgentStep {
            d,
            seen_parts: d.seen.iter().map(|_| OnceCell::new()).collect(),
            table,
            batch: Vec::new(),
            table_dumped: d.table_dumped,
        };
        for (i, veh) in d.vehicles.iter().enumerate() {
            self.agent_period(&mut a, veh, d.ahead[i].as_ref())?;
        }
        if let (Some(w), Some(tb)) = (self.table_watch.as_mut(), a.table.as_ref()) {
            w.note_table(&self.store, tb);
        }
        if let Some(tb) = a.table.as_ref() {
            self.tally.timeline.leases(self.t, tb);
        }
        if !a.batch.is_empty() {
            self.store
                .publish_many(&a.batch, &mut self.tally.ops)
                .map_err(self.store_err())?;
        }
        Ok(())
    }

    /// One connected car's period: placed on its path (the truth, for the metrics), its
    /// QCar spawned, then its agent's turn; its speed commanded.
    fn agent_period(
        &mut self,
        a: &mut AgentStep,
        veh: &VehicleObs,
        ahead: Option<&ParticipantId>,
    ) -> Result<(), RunError> {
        let tr = self.tracked.get_mut(&veh.id).expect("tracked on admission");
        if tr.owner == Owner::Physical {
            return Ok(());
        }
        // (Out of its car's record while it decides: both change in its turn.)
        let Some(mut agent) = tr.agent.take() else {
            return Ok(());
        };
        let r = self.agent_turn(&mut agent, a, veh, ahead);
        self.tracked
            .get_mut(&veh.id)
            .expect("tracked on admission")
            .agent = Some(agent);
        r
    }

    fn agent_turn(
        &mut self,
        agent: &mut LeaseAgent,
        a: &mut AgentStep,
        veh: &VehicleObs,
        ahead: Option<&ParticipantId>,
    ) -> Result<(), RunError> {
        let (t, now) = (self.t, a.d.now);
        let tr = self.tracked.get_mut(&veh.id).expect("tracked on admission");
        let sumo_err = sumo_err(&self.v.name, t);
        let (ix, cfg) = (self.sched.intersection(), self.sched.config());
        let frames = &self.geo.frames;
        let (pos, dir) = frames.vehicle_to_ix(veh.x, veh.y, veh.angle, cfg.v2v_footprint.head);
        let truth_fix = Fix {
            pos,
            dir,
            speed: frames.speed_to_ix(veh.speed),
            at: now,
            s: None,
        };
        let Some(truth) = agent.place(&self.sched, now, truth_fix, ahead) else {
            return Ok(());
        };
        if let Some(f) = self.fleet.as_mut() {
            become_qcar(f, tr, agent, &self.sched, &veh.id, &truth, (pos, dir));
        }
        self.tally
            .connected_period(tr, &self.sched, &truth, t, self.sc.step_s);
        let qcar = tr.owner == Owner::Qcar;
        if !self.v.communication {
            // No communication: it drives through at its speed, trusting nobody comes.
            return drive_blind(&mut *self.sim, self.fleet.as_mut(), tr, &truth, cfg, frames)
                .map_err(&sumo_err);
        }
        if tr.owner != Owner::LeasewaySpeed && !qcar || tr.released {
            return Ok(());
        }
        self.tally.agent_seconds += self.sc.step_s;
        // A QCar's agent knows only its odometry; the metrics above use the truth.
        let period = match self.fleet.as_ref().and_then(|f| f.estimate(&veh.id)) {
            Some((s_est, v_est)) if qcar => {
                agent.with_own_estimate(&self.sched, &truth, s_est, v_est)
            }
            _ => truth.clone(),
        };
        // Within its apply distance it keeps its lane: a lease is for one lane's blocks,
        // and SUMO moved cars waiting at the line to the free lane beside them (speed
        // gain), whose blocks they then crossed on their old lane's lease, into a car
        // holding them. Strategic changes (a lane its route needs) stay allowed.
        if !tr.lane_kept && period.to_zone() <= cfg.apply_distance {
            self.sim
                .set_lane_change_mode(&veh.id, LANE_CHANGE_STRATEGIC_ONLY)
                .map_err(&sumo_err)?;
            tr.lane_kept = true;
        }
        let mine = if period.wants_surroundings() {
            perceived_by(&self.geo, ix, a.d, &a.seen_parts, &veh.id, pos)
        } else {
            Vec::new()
        };
        let started = Instant::now();
        let ready = agent.ready(&self.sched, &period, &mine, &[]);
        let (run, ops) = (&self.v.name, &mut self.tally.ops);
        let store_err = |source| RunError::Store {
            run: run.clone(),
            t,
            source,
        };
        let batch = self.pacer.is_some().then_some(&mut a.batch);
        let next = send_state(&self.store, batch, ready, ops).map_err(store_err)?;
        let command = match next {
            Next::Command(command) => {
                self.tally.latency_ms(started);
                tr.cause = DelayCause::of_speed_command(&command, ahead.is_some());
                command
            }
            Next::Lease(ps) => {
                let d = self
                    .store
                    .step_cached(&mut a.table, &self.sched, now, &ps, 20, ops)
                    .map_err(store_err)?;
                self.tally.latency_ms(started);
                self.tally.decision(&d);
                if self.trace.decisions {
                    let traced = Traced {
                        t,
                        id: &veh.id,
                        period: &period,
                        true_s: truth.s_measured,
                        true_speed: truth.fix.speed,
                    };
                    let (dumped, spans) = (&mut a.table_dumped, &mut self.spans_traced);
                    trace_decision(
                        self.monitor,
                        self.trace,
                        &self.sched,
                        &traced,
                        &d,
                        dumped,
                        spans,
                    );
                }
                if let Some(c) = d.commands.iter().find(|c| c.id == tr.pid) {
                    tr.cause = DelayCause::of_command(c.reason, c.phase);
                }
                agent.decided(&period, &d)
            }
        };
        actuate(
            &mut *self.sim,
            self.fleet.as_mut(),
            tr,
            &veh.id,
            command,
            cfg,
            frames,
            self.sc,
            truth.fix.speed,
        )
        .map_err(&sumo_err)
    }

    /// The simulated QCars one step in rapier, with what SUMO moves (and the obstacles
    /// present) mirrored into it; each QCar's pose back into SUMO, keeping its route.
    fn physics(&mut self, d: &StepData) -> Result<(), RunError> {
        let Some(f) = self.fleet.as_mut() else {
            return Ok(());
        };
        let others: Vec<_> = d
            .footprints
            .iter()
            .filter(|s| !f.has(&s.id))
            .chain(&d.obstacles_now)
            .cloned()
            .collect();
        f.mirror(&others);
        for (a, b, _) in f.step(self.sc.step_s) {
            self.tally.physics_contact(&a, &b, self.t);
        }
        let head = self.sched.config().v2v_footprint.head;
        for id in f.ids() {
            let (pos, dir) = f.pose(&id).expect("a QCar in the fleet has a pose");
            let (x, y, angle) = self.geo.frames.ix_to_vehicle(pos, dir, head);
            self.sim
                .move_to_xy(&id, None, x, y, angle, 1)
                .map_err(|source| RunError::Sumo {
                    run: self.v.name.clone(),
                    t: self.t,
                    source,
                })?;
        }
        Ok(())
    }

    /// leaseway's own collision check: every footprint against every other, around the
    /// crossroads (at the network's dead ends SUMO's walking areas overlap the road);
    /// then who stood still when each new pair first touched.
    fn check(&mut self, d: StepData) {
        let radius = self.geo.check_radius;
        let shapes: Vec<_> = d
            .footprints
            .iter()
            .filter(|s| s.obb.center.norm() <= radius)
            .chain(&d.obstacles_now)
            .cloned()
            .collect();
        let trace = self.trace.decisions.then_some(self.monitor);
        self.tally.footprints(&shapes, self.t, trace);
        self.tally.contacts(d.vehicles, d.persons);
    }

    /// Where the time of a step over `limit` ms went.
    fn trace_step(&self, c: &StepClock, limit: f64) {
        let ms = |a: Instant, b: Instant| b.duration_since(a).as_secs_f64() * 1e3;
        let end = Instant::now();
        if ms(c.began, end) > limit {
            self.monitor.trace(&format!(
                "step t={:.1}: {:.3} ms: sumo {:.3}, reads+perception {:.3}, bridge {:.3}, agents+publish {:.3}, physics+checks {:.3}",
                self.t,
                ms(c.began, end),
                ms(c.began, c.sumo),
                ms(c.sumo, c.perceived),
                ms(c.perceived, c.bridged),
                ms(c.bridged, c.decided),
                ms(c.decided, end)
            ));
        }
    }

    /// `trace.decisions`: the pedestrians near the box and the non-V2V cars.
    fn trace_others(&self, d: &StepData) {
        let (t, frames) = (self.t, &self.geo.frames);
        for x in &d.persons {
            let at = frames.net_to_ix(x.x, x.y);
            if at.norm() < self.geo.check_radius {
                self.monitor.trace(&format!(
                    "person t={t:.1} {} {} v={:.2} at ({:.2}, {:.2})",
                    x.id, x.road, x.speed, at.x, at.y
                ));
            }
        }
        for (x, ahead) in d.vehicles.iter().zip(&d.ahead) {
            let q = ahead.is_some();
            if self.tracked[&x.id].kind != VehicleKind::V2v {
                self.monitor.trace(&format!(
                    "human t={t:.1} {} {} lane {} v={:.2} at {:?} queued={q}",
                    x.id,
                    x.road,
                    x.lane,
                    x.speed,
                    frames.net_to_ix(x.x, x.y),
                ));
            }
        }
    }

    /// The physical cars' reports, SUMO closed, its tripinfo read: the report.
    fn finish(mut self) -> Result<RunReport, RunError> {
        let final_table = if self.bridge.is_some() {
            self.store.read(&mut self.tally.ops).ok()
        } else {
            None
        };
        let physical = self
            .bridge
            .as_mut()
            .map(|b| b.finish(self.t, &self.store, final_table.as_ref()))
            .unwrap_or_default();
        self.sim.close().map_err(self.sumo_err())?;
        let trips = leaseway_sumo::tripinfo::read(&self.out_dir.join("tripinfo.xml"))?;
        self.write_pictures(&trips)?;
        let ends = crate::tally::RunEnds {
            v: self.v,
            t: self.t,
            wall_seconds: self.wall.elapsed().as_secs_f64(),
            emergency_brake: self.sched.config().limits.emergency_brake,
            qcars: self.fleet.as_ref().map(|f| f.reports()).unwrap_or_default(),
            perception: self.sensing.as_ref().map(|s| s.report()),
            physical,
            realtime: self.pacer.as_ref().map(|p| p.report()),
            store_faults: self.store.faults(),
            store_outages: outages_since(self.outages_before, self.store.kv().outages()),
        };
        Ok(self.tally.report(&self.tracked, &trips, ends))
    }
}

impl CoSim<'_> {
    /// `timeline.svg` (the leases and the cars' bodies on the blocks) and `delays.svg`
    /// (the vehicles' delays) beside SUMO's outputs.
    fn write_pictures(&self, trips: &[leaseway_sumo::tripinfo::Trip]) -> Result<(), RunError> {
        let write = |name: &str, text: String| {
            let path = self.out_dir.join(name);
            std::fs::write(&path, text)
                .map_err(|e| RunError::Input(format!("writing {}: {e}", path.display())))
        };
        write("timeline.svg", self.tally.timeline.svg())?;
        let delays: Vec<f64> = trips
            .iter()
            .filter(|x| !x.person && x.end == leaseway_sumo::tripinfo::TripEnd::Arrived)
            .map(|x| x.time_loss)
            .collect();
        write("delays.svg", crate::timeline::delay_histogram(&delays))
    }
}

impl Geometry {
    fn of(sc: &Scenario, ix: &Intersection, net: NetInfo) -> Geometry {
        let lab = sc.scale == Scale::Lab;
        let frames = net.frames(if lab { 10.0 } else { 1.0 });
        let crosswalks = if ix.spec.crosswalks {
            ix.spec.crosswalk_width
        } else {
            0.0
        };
        Geometry {
            net,
            frames,
            range: sc
                .perception_range_m
                .unwrap_or(if lab { 3.0 } else { 60.0 }),
            check_radius: ix.spec.half() + crosswalks + 0.3 * ix.spec.arm_length,
            buildings: if sc.buildings {
                corner_buildings(ix, if lab { 0.1 } else { 3.0 })
            } else {
                Vec::new()
            },
            k: if lab { 1.0 } else { 10.0 },
        }
    }
}

/// A SUMO failure of run `run` at `t`.
/// What a store's requests met between two readings of its counters.
fn outages_since(
    before: leaseway_store::Outages,
    now: leaseway_store::Outages,
) -> leaseway_store::Outages {
    leaseway_store::Outages {
        retries: now.retries - before.retries,
        failovers: now.failovers - before.failovers,
        waited_s: now.waited_s - before.waited_s,
        // (The longest wait of the store so far: a run's own is not told apart.)
        longest_s: if now.retries > before.retries {
            now.longest_s
        } else {
            0.0
        },
    }
}

fn sumo_err(run: &str, t: f64) -> impl Fn(SumoError) -> RunError + '_ {
    move |source| RunError::Sumo {
        run: run.to_string(),
        t,
        source,
    }
}

/// Per vehicle on an approach lane: the car directly ahead of it there, the next nearer
/// the centre (ties by order of input, so the result is deterministic).
fn ahead_in_lane(vehicles: &[VehicleObs], geo: &Geometry) -> Vec<Option<ParticipantId>> {
    let mut lanes: rustc_hash::FxHashMap<(&str, i32), Vec<(f64, usize)>> = Default::default();
    for (i, o) in vehicles.iter().enumerate() {
        if geo.net.incoming.contains_key(&o.road) {
            let d = geo.frames.net_to_ix(o.x, o.y).norm();
            lanes
                .entry((o.road.as_str(), o.lane))
                .or_default()
                .push((d, i));
        }
    }
    let mut ahead = vec![None; vehicles.len()];
    for queue in lanes.values_mut() {
        queue.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for pair in queue.windows(2) {
            ahead[pair[1].1] = Some(ParticipantId::from(vehicles[pair[0].1].id.as_str()));
        }
    }
    ahead
}

/// What car `id` at `pos` perceives this step: what its sensors report, or the truth in
/// range and line of sight.
fn perceived_by<'s>(
    geo: &Geometry,
    ix: &Intersection,
    d: &'s StepData,
    seen_parts: &'s [OnceCell<Vec<Participant>>],
    id: &str,
    pos: Vec2,
) -> Vec<Perceived<'s>> {
    let mine_idx = d
        .observed_by
        .as_ref()
        .map(|b| b.get(id).cloned().unwrap_or_default());
    let sees = |j: usize, o: &Seen| match &mine_idx {
        Some(set) => set.contains(&j),
        None => visible(pos, o.pos, geo.range, &geo.buildings),
    };
    d.seen
        .iter()
        .zip(seen_parts)
        .enumerate()
        .filter(|(j, (o, _))| sees(*j, o))
        .map(|(_, (o, parts))| Perceived {
            object: o,
            participants: parts.get_or_init(|| participants(ix, o)),
        })
        .collect()
}

/// A connected car without communication drives through at its speed, trusting nobody
/// comes; a QCar is handed back to SUMO once through.
fn drive_blind(
    sim: &mut dyn SumoBackend,
    fleet: Option<&mut QcarFleet>,
    tr: &mut Tracked,
    truth: &Period,
    cfg: &SchedulerConfig,
    frames: &Frames,
) -> Result<(), SumoError> {
    let id = tr.pid.as_str().to_string();
    match fleet {
        Some(f) if tr.owner == Owner::Qcar => {
            f.command(&id, cfg.limits.v_max, false);
            if truth.phase == Phase::PostCrossing {
                f.release(&id);
                tr.owner = Owner::Sumo;
                tr.released = true;
                sim.set_speed(&id, Speed::HandBack)?;
            }
        }
        _ if tr.last_speed.is_none() => {
            sim.set_speed(&id, Speed::Set(frames.speed_to_net(cfg.limits.v_max)))?;
            tr.last_speed = Some(cfg.limits.v_max);
        }
        _ => {}
    }
    Ok(())
}

/// A connected car's speed command into SUMO or its QCar.
#[allow(clippy::too_many_arguments)]
fn actuate(
    sim: &mut dyn SumoBackend,
    fleet: Option<&mut QcarFleet>,
    tr: &mut Tracked,
    id: &str,
    command: SpeedCommand,
    cfg: &SchedulerConfig,
    frames: &Frames,
    sc: &Scenario,
    true_speed: f64,
) -> Result<(), SumoError> {
    let v_max = cfg.limits.v_max;
    if command == SpeedCommand::Released {
        // Lease cancelled after crossing: hand the car back to SUMO.
        tr.released = true;
        if let (Some(f), Owner::Qcar) = (fleet, tr.owner) {
            f.release(id);
            tr.owner = Owner::Sumo;
        }
        return sim.set_speed(id, Speed::HandBack);
    }
    if let (Some(f), Owner::Qcar) = (fleet, tr.owner) {
        let (speed, emergency) = match command {
            SpeedCommand::Cruise | SpeedCommand::Released => (v_max, false),
            SpeedCommand::AtMost(v) => (v.min(v_max), false),
            SpeedCommand::Emergency(v) => (v, true),
            SpeedCommand::Follow(v) => (v, false),
        };
        f.command(id, speed, emergency);
        return Ok(());
    }
    if !matches!(command, SpeedCommand::AtMost(_)) {
        let mode = if matches!(command, SpeedCommand::Emergency(_)) {
            SPEED_MODE_EMERGENCY
        } else {
            SPEED_MODE_IGNORE_JUNCTION
        };
        if Some(mode) != tr.last_mode {
            sim.set_speed_mode(id, mode)?;
            tr.last_mode = Some(mode);
        }
    }
    let want = match command {
        // Nothing to lease yet: SUMO drives it (car following at its top speed), capped
        // so that it can stop at the line if it is still without a lease.
        SpeedCommand::AtMost(cap) => (cap < v_max).then_some(cap),
        SpeedCommand::Cruise | SpeedCommand::Released => None,
        // SUMO would stop it within the step (its deceleration limit is off for an
        // emergency stop): brake it at the limit the scheduler counts on instead.
        SpeedCommand::Emergency(v) if sc.emergency_stops == EmergencyStops::Physical => {
            Some(v.max(true_speed - cfg.limits.emergency_brake * sc.step_s))
        }
        SpeedCommand::Emergency(v) | SpeedCommand::Follow(v) => Some(v),
    };
    if want != tr.last_speed {
        let speed = want.map_or(Speed::HandBack, |x| Speed::Set(frames.speed_to_net(x)));
        sim.set_speed(id, speed)?;
        tr.last_speed = want;
    }
    Ok(())
}

/// A car's state and surroundings: into the step's batch when the run is paced to the
/// wall clock (published together at the end of the step), else published at once. What
/// the car does next.
fn send_state(
    store: &LeaseStore,
    batch: Option<&mut Vec<(VehicleState, Vec<(String, SurroundingObject)>)>>,
    ready: leaseway_agent::Ready,
    ops: &mut leaseway_store::OpCounts,
) -> Result<Next, StoreError> {
    match batch {
        Some(batch) => {
            let objects = ready
                .surroundings
                .iter()
                .map(|(id, o)| (id.to_string(), o.clone()))
                .collect();
            batch.push((ready.state, objects));
        }
        None => store.publish(&ready.state, &ready.surroundings, ops)?,
    }
    Ok(ready.next)
}

/// A connected car of a run with QCars becomes one where SUMO inserted it, once, before
/// its zone; from then on its agent keeps the path it was spawned on.
fn become_qcar(
    f: &mut QcarFleet,
    tr: &mut Tracked,
    agent: &mut LeaseAgent,
    sched: &Scheduler,
    id: &str,
    truth: &Period,
    (pos, dir): (Vec2, Vec2),
) {
    if tr.owner == Owner::Qcar
        || tr.released
        || tr.entered.is_some()
        || truth.phase != Phase::Planning
    {
        return;
    }
    let accel = sched.config().limits.accel;
    let line = &sched.intersection().paths[truth.path.0 as usize].line;
    f.spawn(id, line, pos, dir, truth.fix.speed, (accel, f64::INFINITY));
    tr.owner = Owner::Qcar;
    agent.keep_path();
}

/// One agent's decision, for `trace.decisions`.
struct Traced<'a> {
    t: f64,
    id: &'a str,
    period: &'a Period,
    true_s: f64,
    true_speed: f64,
}

/// An agent's decision as a trace line; once per car its blocks along its path; with
/// `trace.table_at`, the table after the first (or the named car's) decision at that time.
fn trace_decision(
    monitor: &dyn Monitor,
    opts: &TraceOptions,
    sched: &Scheduler,
    x: &Traced,
    d: &Decision,
    table_dumped: &mut bool,
    spans_traced: &mut BTreeSet<String>,
) {
    let (ix, me, t) = (sched.intersection(), &x.period.me, x.t);
    let dump = opts.table_at.as_ref().is_some_and(|(at, who)| {
        (t - at).abs() < 0.05 && who.as_ref().is_none_or(|w| w == &*me.id.0)
    });
    if dump && !std::mem::replace(table_dumped, true) {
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
            monitor.trace(&format!("table {} {}", ix.blocks[bi].name, ls.join(" ")));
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
        monitor.trace(&format!("spans {} {:?} {}", me.id, me.path, sp.join(" ")));
    }
    if let Some(cmd) = d.commands.iter().find(|c| c.id == me.id) {
        monitor.trace(&format!(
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
        ));
    }
}
