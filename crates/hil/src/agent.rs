//! `leaseway agent`: the same lease agent a simulated car runs, for a physical car. Each
//! period it reads the car (its link), stamps the reading with the intersection's time
//! (the clock server, never its own wall clock), checks it, publishes the car's state,
//! keeps its lease through the store's transactions and commands the car's speed.
//!
//! Anything wrong with the car's answers (no answer, an error status, malformed JSON, a
//! stale or impossible reading) is logged with its cause and counted; the car is
//! commanded to stop; nothing from a bad reading reaches etcd; the lease stays, held by
//! the last good state at a standstill (a car inside the box keeps extending its lease
//! until it is seen out; the co-simulation shows a car whose state goes stale as a
//! stopped obstacle).

use crate::frame::IntersectionFile;
use crate::link::{CarLink, CarReading, LinkError};
use leaseway_agent::stats::percentile;
use leaseway_agent::{participants, Fix, LeaseAgent, Next, Perceived, Period, Seen, SpeedCommand};
use leaseway_clock::ClockClient;
use leaseway_core::{
    Intersection, Participant, ParticipantId, ParticipantKind, Phase, Scheduler, Time, Turn, Vec2,
};
use leaseway_store::{ClockDoc, Kv, Layout, LeaseStore, OpCounts, StoreError, TrafficDoc};
use serde::Serialize;
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How the agent runs.
#[derive(Clone, Debug)]
pub struct AgentConfig {
    /// The car's name in the lease table.
    pub id: String,
    /// Key prefix of the intersection's store.
    pub prefix: String,
    /// Intersection and mat frame.
    pub file: IntersectionFile,
    /// The movement it makes.
    pub turn: Turn,
    /// Control period, s (the paper: 100 ms).
    pub period_s: f64,
    /// Without a good reading for this long the car counts as lost, s.
    pub lost_after_s: f64,
    /// Fastest the car can go, mat m/s (a reading further than this from the last is a jump).
    pub max_speed: f64,
    /// A reading older than this is stale, s.
    pub stale_s: f64,
    /// Holds the car at its start until this intersection time, s.
    pub depart_at: Option<f64>,
    /// Traffic from the co-simulation within this range counts, intersection metres.
    pub range_m: f64,
    /// Cruising speed on the mat, m/s (default: the paper's 0.3).
    pub v_max: Option<f64>,
}

/// What one period did.
#[derive(Clone, Debug, PartialEq)]
pub enum Tick {
    /// No intersection clock yet: the car is held.
    NoClock,
    /// Waiting for its departure time.
    Waiting,
    /// Back after the co-simulation counted it lost: the car is held until the run has
    /// handed it the blocks its stand-in held for it (a step or two).
    StandIn,
    /// The car answered badly; it was commanded to stop.
    Fault(LinkError),
    /// A normal period: speed commanded (mat m/s), phase.
    Drove(f64, Phase),
    /// Crossed and its lease released.
    Done,
}

/// The agent's report (`agent.json`, and the table it prints).
#[derive(Clone, Debug, Default, Serialize)]
pub struct AgentReport {
    /// Its name.
    pub id: String,
    /// The link.
    pub link: String,
    /// Periods run.
    pub periods: u64,
    /// Faults by kind (unreachable, error-status, malformed, stale, jump, protocol, store, clock).
    pub faults: BTreeMap<String, u64>,
    /// Seconds the car was lost (no good reading for `lost_after_s`).
    pub lost_s: f64,
    /// Periods it was held after coming back, until the run had handed it its
    /// stand-in's blocks.
    pub stand_in_periods: u64,
    /// Car read -> state in etcd -> lease step -> command acknowledged, ms.
    pub loop_ms_p50: f64,
    /// Same, 99th percentile.
    pub loop_ms_p99: f64,
    /// Clock offset error bound at the end, ms.
    pub clock_error_ms: Option<f64>,
    /// Bytes per second to and from etcd.
    pub etcd_bytes_per_s: f64,
    /// Bytes per second to and from the car.
    pub car_bytes_per_s: f64,
    /// Lease events of its own decisions by kind.
    pub lease_events: BTreeMap<String, u64>,
    /// Entered the box at (intersection time, s).
    pub entered_s: Option<f64>,
    /// Left its last block at.
    pub exited_s: Option<f64>,
    /// Whether it released its lease after crossing.
    pub released: bool,
    /// Padding of its windows when it applied, ms: the paper's 200 ms plus the link's
    /// loop latency (p99) measured while it waited, so a slow link cannot make the car
    /// late for its own lease.
    pub margin_ms: i64,
    /// Live perception on the car's frames (`--frames`), when on.
    pub perception: Option<crate::perceive::LiveCounts>,
}

struct Good {
    reading: CarReading,
    /// Intersection time of the measurement.
    t: f64,
}

/// Why an agent cannot start, or a published frame cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    /// The intersection file or its scheduler settings.
    #[error(transparent)]
    Frame(#[from] Box<leaseway_agent::FrameError>),
    /// The scheduler refuses the settings.
    #[error(transparent)]
    Scheduler(#[from] leaseway_core::Error),
    /// The store could not be read.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// A published frame that does not decode.
    #[error("{key}: {source}")]
    Published {
        /// Its key.
        key: String,
        /// Why.
        source: serde_json::Error,
    },
    /// A published frame out of range.
    #[error("{key}: {why}")]
    PublishedInvalid {
        /// Its key.
        key: String,
        /// What is wrong.
        why: Box<leaseway_agent::FrameError>,
    },
    /// The store holds another intersection than the agent's file describes.
    #[error("{0}")]
    OtherIntersection(String),
}

/// The frame a co-simulation publishes for car `id` from its scenario (`Ok(None)`: none).
pub fn published_file(
    kv: Arc<dyn Kv>,
    prefix: &str,
    id: &str,
) -> Result<Option<IntersectionFile>, AgentError> {
    let key = format!("{prefix}/car/{id}/frame");
    let (kvs, _) = kv.get_prefix(&key)?;
    let Some(v) = kvs.into_iter().find(|x| x.key == key) else {
        return Ok(None);
    };
    let f: IntersectionFile =
        serde_json::from_slice(&v.value).map_err(|source| AgentError::Published {
            key: key.clone(),
            source,
        })?;
    f.check().map_err(|why| AgentError::PublishedInvalid {
        key,
        why: Box::new(why),
    })?;
    Ok(Some(f))
}

/// Whether a run serves a clock under `prefix`.
pub fn run_published(kv: Arc<dyn Kv>, prefix: &str) -> bool {
    kv.get_prefix(&format!("{prefix}/clock"))
        .is_ok_and(|(v, _)| !v.is_empty())
}

/// A physical car's agent.
pub struct Agent {
    cfg: AgentConfig,
    link: Box<dyn CarLink>,
    store: LeaseStore,
    sched: Scheduler,
    clock: Option<ClockClient>,
    clock_addr: Option<String>,
    last: Option<Good>,
    /// Its lease agent (the same a simulated car runs).
    agent: LeaseAgent,
    /// `LEASEWAY_TRACE`: each decision on stderr (read once, at the start).
    trace: bool,
    /// Its windows after the last lease step (for the trace).
    windows: Vec<String>,
    ops: OpCounts,
    report: AgentReport,
    loop_ms: Vec<f64>,
    started: Instant,
    last_fault: Option<&'static str>,
    lost_since: Option<f64>,
    has_lease: bool,
    /// Whether its padding has been set from its measured lag yet.
    adapted: bool,
    base_margin: leaseway_core::Dur,
    logged: BTreeMap<&'static str, Instant>,
    /// The intersection time of the latest period.
    last_t: f64,
    /// The intersection time the clock last gave.
    last_now: f64,
    /// When the last good command went out, and the intervals between good commands
    /// beyond the period (what lost datagrams and timeouts cost the car), ms.
    last_good_cmd: Option<Instant>,
    cmd_excess_ms: Vec<f64>,
    /// The lease table, the clock document and the traffic, kept by etcd watch: a
    /// period reads none of them (each is started on first use, again after etcd drops it).
    table_watch: Option<leaseway_store::TableWatch>,
    /// The intersection, shared (a period borrows it while the agent changes itself).
    ix: Arc<Intersection>,
    clock_watch: Option<leaseway_store::Mirror>,
    traffic_watch: Option<leaseway_store::Mirror>,
    /// The real detector on the car's frames (`--frames`).
    perception: Option<crate::perceive::LivePerception>,
}

/// The scheduler's reaction time for a car commanded every `period_s` over a link that
/// lags by `lag`: it reacts a period plus the lag after it is told (at least 100 ms).
fn control_period(period_s: f64, lag: leaseway_core::Dur) -> leaseway_core::Dur {
    leaseway_core::Dur::ms(((period_s * 1e3) as i64).max(100)) + lag
}

impl Agent {
    /// An agent for the car behind `link`, on the store `kv`. Checks that the
    /// intersection the store holds (if a co-simulation published one) is the file's.
    pub fn new(
        cfg: AgentConfig,
        link: Box<dyn CarLink>,
        kv: Arc<dyn Kv>,
    ) -> Result<Agent, AgentError> {
        let sched = cfg.file.scheduler(cfg.v_max).map_err(Box::new)?;
        // Until it has measured its lag (`adapt_margin`, after ten periods) it assumes the
        // worst its link allows: a command that holds until the car counts as lost. A
        // restarted agent whose first second stalled left its car on a creeping command
        // for 0.5 s, too fast to stop at the box's edge (HIL agent-restart run).
        let sched = {
            let mut c = sched.config().clone();
            c.control_period = control_period(
                cfg.period_s,
                leaseway_core::Dur::ms((cfg.lost_after_s * 1e3) as i64),
            );
            Scheduler::new(sched.intersection().clone(), c)?
        };
        let ix = sched.intersection().clone();
        let layout = Layout {
            prefix: cfg.prefix.clone(),
        };
        let store = LeaseStore::new(kv, layout.clone(), ix.clone());
        let mut ops = OpCounts::default();
        let published: Option<leaseway_core::IntersectionSpec> =
            store.get_json(&layout.intersection_key(), &mut ops)?;
        if let Some(p) = published {
            if p != ix.spec {
                return Err(AgentError::OtherIntersection(format!(
                    "the store at {} holds intersection {:?} ({:?}, lanes {}, lane width {} m) but --intersection describes {:?} ({:?}, lanes {}, lane width {} m): pass the file the co-simulation uses",
                    cfg.prefix, p.name, p.layout, p.lanes, p.lane_width, ix.spec.name, ix.spec.layout, ix.spec.lanes, ix.spec.lane_width
                )));
            }
        }
        let report = AgentReport {
            id: cfg.id.clone(),
            link: link.describe(),
            ..Default::default()
        };
        let base_margin = sched.config().v2v_margin;
        let mut report = report;
        report.margin_ms = base_margin.0;
        // A physical car, like a simulated QCar, steers itself along the path it is first
        // placed on; its approach is read from its heading.
        let mut agent = LeaseAgent::new(ParticipantId::from(cfg.id.clone()), None, cfg.turn);
        agent.keep_path();
        Ok(Agent {
            cfg,
            link,
            store,
            sched,
            clock: None,
            clock_addr: None,
            last: None,
            agent,
            trace: std::env::var_os("LEASEWAY_TRACE").is_some_and(|v| !v.is_empty() && v != "0"),
            windows: Vec::new(),
            ops,
            report,
            loop_ms: Vec::new(),
            started: Instant::now(),
            last_fault: None,
            lost_since: None,
            has_lease: false,
            adapted: false,
            base_margin,
            logged: BTreeMap::new(),
            last_t: 0.0,
            last_now: f64::NEG_INFINITY,
            last_good_cmd: None,
            cmd_excess_ms: Vec::new(),
            table_watch: None,
            ix: Arc::new(ix),
            clock_watch: None,
            traffic_watch: None,
            perception: None,
        })
    }

    /// Adds live perception: its tracks join the objects the car reports.
    pub fn with_perception(mut self, p: crate::perceive::LivePerception) -> Agent {
        self.perception = Some(p);
        self
    }

    fn fault(&mut self, kind: &'static str, why: &str) {
        *self.report.faults.entry(kind.to_string()).or_default() += 1;
        // Logged when the cause changes, and at most every 5 s for one cause (the
        // report counts every one).
        let quiet = self
            .logged
            .get(kind)
            .is_some_and(|t| t.elapsed() < Duration::from_secs(5));
        if self.last_fault != Some(kind) && !quiet {
            self.logged.insert(kind, Instant::now());
            let then = if kind == "unreachable" {
                "the last command holds until the car counts as lost"
            } else {
                "car commanded to stop"
            };
            eprintln!("leaseway agent {}: {why}; {then}", self.cfg.id);
            self.last_fault = Some(kind);
        }
    }

    /// The intersection's time: (re)connects to the clock the store names, one exchange.
    fn now(&mut self) -> Option<f64> {
        let key = self.store.layout().clock_key();
        let doc: Option<ClockDoc> =
            match self
                .store
                .get_json_watched(&mut self.clock_watch, &key, &mut self.ops)
            {
                Ok(d) => d,
                Err(e) => {
                    self.fault("store", &format!("reading {key}: {e}"));
                    None
                }
            };
        if let Some(d) = &doc {
            if self.clock_addr.as_deref() != Some(d.addr.as_str()) {
                self.clock =
                    ClockClient::new(&d.addr, Duration::from_millis(100), d.key.clone()).ok();
                self.clock_addr = Some(d.addr.clone());
            }
        }
        let c = self.clock.as_mut()?;
        let res = c.sync();
        let now = c.now();
        if let (Err(e), None) = (res, now) {
            self.fault("clock", &e.to_string());
        }
        now
    }

    /// Whether the intersection's run has ended (its clock says so).
    pub fn run_ended(&mut self) -> bool {
        let key = self.store.layout().clock_key();
        matches!(self.store.get_json_watched::<ClockDoc>(&mut self.clock_watch, &key, &mut self.ops), Ok(Some(d)) if !d.running)
    }

    fn check(&self, r: &CarReading, t: f64) -> Result<(), LinkError> {
        if let Some(age) = r.age_s {
            if age > self.cfg.stale_s {
                return Err(LinkError::Stale {
                    what: "state".into(),
                    age_s: age,
                    limit_s: self.cfg.stale_s,
                });
            }
        }
        if let Some(g) = &self.last {
            let dt = (t - g.t).max(0.0);
            let predicted = [
                g.reading.pos[0] + g.reading.vel[0] * dt,
                g.reading.pos[1] + g.reading.vel[1] * dt,
            ];
            let jump =
                ((r.pos[0] - predicted[0]).powi(2) + (r.pos[1] - predicted[1]).powi(2)).sqrt();
            // What it could have done besides its velocity: speed up or slow down to the limit.
            let limit = self.cfg.max_speed * dt + 0.1;
            if jump > limit {
                return Err(LinkError::Jump {
                    jump_m: jump,
                    dt_s: dt,
                    limit_m: limit,
                });
            }
        }
        Ok(())
    }

    fn stop_car(&mut self) {
        let _ = self.link.command(0.0);
    }
}

// However the agent ends (its duration, the run's end, Ctrl-C, an error), its car is
// commanded to stop: the last command would otherwise hold until the car's watchdog.
impl Drop for Agent {
    fn drop(&mut self) {
        self.stop_car();
    }
}

impl Agent {
    /// One period.
    pub fn tick(&mut self) -> Tick {
        self.report.periods += 1;
        let Some(t) = self.now() else {
            self.stop_car();
            return Tick::NoClock;
        };
        // The run's time base stands still while its process stalls, and a sample taken then
        // moves the estimate back: under a second back is that, and its time does not go
        // back for it (the car's states would, and the run ignores a state older than the
        // last). A larger step back is a new run.
        let t = if t < self.last_now && self.last_now - t < 1.0 {
            self.last_now
        } else {
            t
        };
        self.last_now = t;
        let started = Instant::now();
        let (t, fault) = self.read_car(t, started);
        let lost = self.note_lost(t);
        let Some(g) = &self.last else {
            return Tick::Fault(fault.unwrap_or(LinkError::Unreachable("no reading yet".into())));
        };
        let frame = &self.cfg.file.frame;
        let k = frame.scale;
        let pos = frame.to_ix(g.reading.pos);
        let h = frame.heading_to_ix(g.reading.heading);
        let dir = Vec2::new(h.cos(), h.sin());
        // The last good state; at a standstill unless this period's reading is good.
        // A missed answer keeps the last speed (the command holds) until the car is lost.
        let moving = fault.is_none() || (matches!(fault, Some(LinkError::Unreachable(_))) && !lost);
        let speed = if moving {
            frame.vec_to_ix(g.reading.vel).norm()
        } else {
            0.0
        };
        let t_meas = g.t;
        let ix = self.ix.clone();
        let fix = Fix {
            pos,
            dir,
            speed,
            at: Time::from_secs(t_meas),
            s: None,
        };
        let Some(period) = self.agent.place(&self.sched, Time::from_secs(t), fix, None) else {
            self.fault(
                "off-map",
                &format!(
                    "no {:?} path from mat position {:?} heading {:.0} deg",
                    self.cfg.turn,
                    g.reading.pos,
                    g.reading.heading.to_degrees()
                ),
            );
            self.stop_car();
            return Tick::Fault(LinkError::Malformed {
                what: "position".into(),
                why: "not on an approach of the intersection".into(),
            });
        };
        // Entry and exit are stamped with the measurement's time, so they use its stage.
        if period.stage != Phase::Planning && self.report.entered_s.is_none() {
            self.report.entered_s = Some(t_meas);
        }
        if period.stage == Phase::PostCrossing && self.report.exited_s.is_none() {
            self.report.exited_s = Some(t_meas);
        }
        // Everyone it must give way to: its own detections, and the co-simulation's traffic.
        let objects = self.own_objects(dir);
        let own_parts: Vec<Vec<Participant>> =
            objects.iter().map(|o| participants(&ix, o)).collect();
        let own: Vec<Perceived> = objects
            .iter()
            .zip(&own_parts)
            .map(|(object, participants)| Perceived {
                object,
                participants,
            })
            .collect();
        let traffic = if period.wants_surroundings() {
            match self.traffic(t, pos) {
                Ok(tr) => tr,
                // Without the co-simulation's traffic it would decide blind to the
                // non-V2V cars and pedestrians: it stops instead (and, the store being
                // down, spends no more of the period on it).
                Err(e) => {
                    self.fault("store", &format!("reading traffic: {e}"));
                    self.stop_car();
                    return Tick::Fault(LinkError::Unreachable(e.to_string()));
                }
            }
        } else {
            Vec::new()
        };
        let traffic_parts: Vec<Vec<Participant>> =
            traffic.iter().map(|o| participants(&ix, o)).collect();
        let relayed: Vec<Perceived> = traffic
            .iter()
            .zip(&traffic_parts)
            .map(|(object, participants)| Perceived {
                object,
                participants,
            })
            .collect();
        let ready = self.agent.ready(&self.sched, &period, &own, &relayed);
        if let Err(e) = self
            .store
            .publish(&ready.state, &ready.surroundings, &mut self.ops)
        {
            self.fault("store", &format!("publishing state: {e}"));
            self.stop_car();
            return Tick::Fault(LinkError::Unreachable(e.to_string()));
        }
        let v_max = self.sched.config().limits.v_max;
        if self.agent.released() {
            // Crossed: it drives on to the end of the mat (the car stops itself there).
            if fault.is_none() {
                let _ = self.link.command(v_max / k);
            }
            return Tick::Done;
        }
        if let Some(at) = self.cfg.depart_at {
            if t < at && self.report.entered_s.is_none() {
                if self.link.command(0.0).is_ok() && fault.is_none() {
                    self.loop_ms.push(started.elapsed().as_secs_f64() * 1e3);
                    self.good_command();
                }
                return Tick::Waiting;
            }
        }
        // Its link is back but the co-simulation's stand-in for it (a stopped obstacle, with
        // priority) still holds blocks: deciding now, it would yield to itself, and a car
        // standing in a block its stand-in holds "clears" it at full speed into the next
        // one. The run hands the blocks over as soon as it sees the state just published.
        if !lost && self.stand_in_holds() {
            self.report.stand_in_periods += 1;
            self.stop_car();
            return Tick::StandIn;
        }
        self.command(&period, ready.next, fault, t, started)
    }

    /// The lease step through the store's guarded transaction, from the table as the
    /// watch has it; its own lease events counted.
    fn lease_step(
        &mut self,
        period: &Period,
        ps: &[Participant],
        t: f64,
    ) -> Result<SpeedCommand, StoreError> {
        // Padding is set before it applies; an agent started with the car already past
        // that (restarted mid-crossing) sets it once it has measured its lag: on the
        // defaults (no lag) the restarted agent's car overshot a stop into a crosswalk
        // it had no lease on (HIL agent-restart run).
        if (period.phase == Phase::Planning && !self.has_lease) || !self.adapted {
            self.adapt_margin();
        }
        let d = self.store.step_watched(
            &mut self.table_watch,
            &self.sched,
            Time::from_secs(t),
            ps,
            20,
            &mut self.ops,
        )?;
        let me = self.agent.id().clone();
        self.has_lease = !d.table.windows_of(&me).is_empty();
        for e in d.events.iter().filter(|e| e.owner == me) {
            *self
                .report
                .lease_events
                .entry(format!("{:?}", e.kind).to_lowercase())
                .or_default() += 1;
        }
        if self.trace {
            let ix = &self.ix;
            self.windows = d
                .table
                .windows_of(&me)
                .iter()
                .map(|(b, w)| {
                    format!(
                        "{}[{:.1},{:.1}]",
                        ix.blocks[b.0 as usize].name,
                        w.start.secs(),
                        w.end.secs()
                    )
                })
                .collect();
        }
        Ok(self.agent.decided(period, &d))
    }

    /// The lease step when the agent asks for one, then the speed to the car.
    fn command(
        &mut self,
        period: &Period,
        next: Next,
        fault: Option<LinkError>,
        t: f64,
        started: Instant,
    ) -> Tick {
        let (k, v_max) = (self.cfg.file.frame.scale, self.sched.config().limits.v_max);
        let command = match next {
            Next::Command(c) => c,
            Next::Lease(ps) => match self.lease_step(period, &ps, t) {
                Ok(c) => c,
                Err(e) => {
                    self.fault("store", &format!("lease step: {e}"));
                    self.stop_car();
                    return Tick::Fault(LinkError::Unreachable(e.to_string()));
                }
            },
        };
        self.report.released = self.agent.released();
        if let Some(f) = fault {
            return Tick::Fault(f);
        }
        let v_ix = match command {
            SpeedCommand::Emergency(_) => 0.0,
            SpeedCommand::Cruise | SpeedCommand::Released => v_max,
            SpeedCommand::Follow(v) => v,
            SpeedCommand::AtMost(v) => v.min(v_max),
        };
        let v = v_ix / k;
        if self.trace {
            eprintln!(
                "agent t={t:.1} {} s={:.2} v={:.2} {:?} {command:?} windows {:?}",
                self.cfg.id, period.me.s, period.me.speed, period.phase, self.windows
            );
        }
        if let Err(e) = self.link.command(v) {
            self.fault(e.kind(), &format!("commanding {v:.2} m/s: {e}"));
            self.stop_car();
            return Tick::Fault(e);
        }
        self.loop_ms.push(started.elapsed().as_secs_f64() * 1e3);
        self.good_command();
        Tick::Drove(v, period.phase)
    }

    /// What the car itself perceives (its reading's objects, its live detector's tracks),
    /// intersection frame; `dir`: its own heading, for an object standing still.
    fn own_objects(&mut self, dir: Vec2) -> Vec<Seen> {
        let frame = &self.cfg.file.frame;
        let Some(g) = &self.last else {
            return Vec::new();
        };
        let objects: Vec<Seen> = g
            .reading
            .objects
            .iter()
            .map(|o| {
                let v = frame.vec_to_ix(o.vel);
                let sp = v.norm();
                Seen {
                    id: format!("{}/{}", self.cfg.id, o.id),
                    kind: ParticipantKind::NonV2v,
                    pos: frame.to_ix(o.pos),
                    dir: if sp > 1e-6 { v * (1.0 / sp) } else { dir },
                    speed: sp,
                    obstacle: false,
                    signalled: None,
                }
            })
            .collect();
        let mut objects = objects;
        if let Some(p) = self.perception.as_mut() {
            let (tracks, problems) = p.poll();
            for tr in tracks {
                // As the co-simulation's sensors hand theirs on: a standing car faces
                // its lane (its velocity is noise), a car's reference point is not its centre.
                let f = leaseway_core::PerceivedObject {
                    id: ParticipantId::from(format!("{}/cam{}", self.cfg.id, tr.id)),
                    kind: match tr.class {
                        leaseway_perception::ObjectClass::Person => ParticipantKind::Pedestrian,
                        leaseway_perception::ObjectClass::Car => ParticipantKind::NonV2v,
                    },
                    pos: frame.to_ix(tr.pos),
                    vel: frame.vec_to_ix(tr.vel),
                    observers: Vec::new(),
                };
                objects.push(leaseway_agent::seen_of(
                    &f,
                    &self.ix,
                    self.sched.config(),
                    frame.scale,
                ));
            }
            for m in problems {
                eprintln!("leaseway agent {}: perception: {m}", self.cfg.id);
            }
        }
        objects
    }

    /// Reads the car and checks the reading: the time it is in (the decision's time)
    /// and what was wrong with it, if anything.
    fn read_car(&mut self, t: f64, started: Instant) -> (f64, Option<LinkError>) {
        let read = self.link.read();
        // Measured when the answer came back (less its age when the link knows it), or
        // half-way through the request when it does not.
        let t_back = t + started.elapsed().as_secs_f64();
        let reading = read.and_then(|r| {
            let t_meas = match r.age_s {
                Some(a) => t_back - a,
                None => 0.5 * (t + t_back),
            };
            self.check(&r, t_meas).map(|_| (r, t_meas))
        });
        // Decisions are taken at the time the reading is in.
        let t = t_back;
        self.last_t = t;
        let fault = match reading {
            Ok((r, tm)) => {
                self.last = Some(Good { reading: r, t: tm });
                self.last_fault = None;
                None
            }
            Err(e) => {
                self.fault(e.kind(), &e.to_string());
                // A wrong answer stops the car at once. A missing one (a lost datagram, a
                // timeout) leaves the last command in force, for at most `lost_after_s`
                // (then it is stopped below) and the car's own watchdog.
                if !matches!(e, LinkError::Unreachable(_)) {
                    self.stop_car();
                }
                Some(e)
            }
        };
        (t, fault)
    }

    /// Whether the car is lost (no good reading for `lost_after_s`), counting the time
    /// it was; a lost car is commanded to stop.
    fn note_lost(&mut self, t: f64) -> bool {
        let lost = self
            .last
            .as_ref()
            .is_none_or(|g| t - g.t > self.cfg.lost_after_s);
        match (lost, self.lost_since) {
            (true, None) => self.lost_since = Some(t),
            (false, Some(s)) => {
                self.report.lost_s += t - s;
                self.lost_since = None;
            }
            _ => {}
        }
        if lost {
            self.stop_car();
        }
        lost
    }

    /// Whether a stand-in for this car holds any lease in the table (as the watch has it).
    fn stand_in_holds(&mut self) -> bool {
        let prefix = leaseway_agent::stand_in_prefix(&self.cfg.id);
        match self
            .store
            .table_watched(&mut self.table_watch, &mut self.ops)
        {
            Ok(t) => t
                .blocks
                .iter()
                .any(|b| b.leases.iter().any(|l| l.owner.0.starts_with(&prefix))),
            // The lease step reads it again and reports the error.
            Err(_) => false,
        }
    }

    fn good_command(&mut self) {
        let now = Instant::now();
        if let Some(prev) = self.last_good_cmd.replace(now) {
            self.cmd_excess_ms
                .push(((now - prev).as_secs_f64() - self.cfg.period_s).max(0.0) * 1e3);
        }
    }

    /// Before it applies: pads its windows by the lag it has seen (p99 of the loop's
    /// latency and of the gaps between good commands over the last 50 periods, rounded up
    /// to 50 ms), and counts that lag in its reaction time.
    fn adapt_margin(&mut self) {
        let n = self.loop_ms.len();
        if n < 10 {
            return;
        }
        self.adapted = true;
        let p99_of = |v: &[f64]| percentile(&v[v.len().saturating_sub(50)..], 0.99);
        // The loop's own latency, plus how much longer than a period the car has had to
        // run on one command (lost datagrams, timeouts).
        let p99 = p99_of(&self.loop_ms) + p99_of(&self.cmd_excess_ms);
        let lag = leaseway_core::Dur::ms(((p99 / 50.0).ceil() * 50.0) as i64);
        let want = self.base_margin + lag;
        if want != self.sched.config().v2v_margin {
            let mut cfg = self.sched.config().clone();
            cfg.v2v_margin = want;
            // It reacts a period plus the link's lag after it is told: it counts as
            // unable to stop (committed, not to be postponed) that much sooner.
            cfg.control_period = control_period(self.cfg.period_s, lag);
            if let Ok(s) = Scheduler::new(self.sched.intersection().clone(), cfg) {
                self.sched = s;
                self.report.margin_ms = want.0;
            }
        }
    }

    /// Non-V2V cars and pedestrians the co-simulation publishes, within range.
    fn traffic(&mut self, t: f64, pos: Vec2) -> Result<Vec<Seen>, StoreError> {
        let key = self.store.layout().traffic_key();
        let Some(doc) = self.store.get_json_watched::<TrafficDoc>(
            &mut self.traffic_watch,
            &key,
            &mut self.ops,
        )?
        else {
            return Ok(Vec::new());
        };
        // A document older than a second is a stalled co-simulation, not traffic now.
        if (t - doc.time.secs()).abs() > 1.0 {
            return Ok(Vec::new());
        }
        Ok(doc
            .objects
            .iter()
            .filter(|o| (Vec2::new(o.location[0], o.location[1]) - pos).norm() <= self.cfg.range_m)
            .map(|o| {
                let v = Vec2::new(o.speed[0], o.speed[1]);
                let sp = v.norm();
                Seen {
                    id: o.id.clone(),
                    kind: o.kind,
                    pos: Vec2::new(o.location[0], o.location[1]),
                    dir: if sp > 1e-6 {
                        v * (1.0 / sp)
                    } else {
                        Vec2::new(1.0, 0.0)
                    },
                    speed: sp,
                    obstacle: o.kind == ParticipantKind::Obstacle,
                    signalled: None,
                }
            })
            .collect())
    }

    /// The report so far.
    pub fn report(&self) -> AgentReport {
        let mut r = self.report.clone();
        if let Some(s) = self.lost_since {
            r.lost_s += (self.last_t - s).max(0.0);
        }
        r.loop_ms_p50 = percentile(&self.loop_ms, 0.5);
        r.loop_ms_p99 = percentile(&self.loop_ms, 0.99);
        r.clock_error_ms = self
            .clock
            .as_ref()
            .and_then(|c| c.estimate().error_bound())
            .map(|x| x * 1e3);
        let secs = self.started.elapsed().as_secs_f64().max(1e-3);
        r.etcd_bytes_per_s = (self.ops.bytes_read + self.ops.bytes_written) as f64 / secs;
        let (a, b) = self.link.wire_bytes();
        r.car_bytes_per_s = (a + b) as f64 / secs;
        r.perception = self.perception.as_ref().map(|p| p.counts());
        r
    }

    /// The configuration.
    pub fn config(&self) -> &AgentConfig {
        &self.cfg
    }
}
