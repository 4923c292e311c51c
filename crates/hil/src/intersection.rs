//! An intersection with physical cars only (the paper's own set-up: QCars on the mat
//! negotiating through etcd, no SUMO). The service serves what a co-simulation serves the
//! cars' agents: the intersection's clock, each car's frame and policy, the traffic the
//! cars cannot see (the obstacles and blind cars it is told of); and it referees the run
//! (`crate::referee`): every step it reads the cars' states and the lease table, and
//! checks that no car is on a block without its lease, that no leases overlap and that
//! nothing touches. The agents need nothing else.

use crate::frame::IntersectionFile;
use crate::referee::{BlindCar, Obstacle, Referee, Verdict};
use leaseway_agent::{participants, stand_in_prefix};
use leaseway_clock::{TimeBase, TimeServer};
use leaseway_core::{Participant, Scheduler, Time};
use leaseway_store::{
    ClockDoc, Kv, Layout, LeaseStore, Leftovers, LeftoversError, Mirror, OpCounts, StoreError,
    TableWatch, TrafficDoc, VehicleState,
};
use serde::Serialize;
use std::sync::Arc;

/// What the service runs.
#[derive(Clone, Debug)]
pub struct ServiceConfig {
    /// Key prefix of the intersection (the agents' `--prefix`).
    pub prefix: String,
    /// The intersection, its policy and the mat frame, published for every car.
    pub file: IntersectionFile,
    /// The cars' names (their agents' `--id`): the run ends when each has crossed.
    pub cars: Vec<String>,
    /// Its step, s.
    pub step_s: f64,
    /// Where the clock listens (port 0: any free port).
    pub clock_bind: String,
    /// Obstacles it puts in the box.
    pub obstacles: Vec<Obstacle>,
    /// Blind non-V2V cars it drives.
    pub blind: Vec<BlindCar>,
    /// A car whose newest state is older than this counts as lost, s.
    pub lost_after_s: f64,
    /// What to do with an earlier run's keys under the prefix.
    pub leftovers: Leftovers,
}

/// Why the service cannot start or go on.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// The intersection file's values.
    #[error("{0}")]
    Frame(#[from] crate::frame::FrameError),
    /// The prefix holds an earlier run.
    #[error("{0}")]
    Leftovers(#[from] LeftoversError),
    /// The store failed.
    #[error("{0}")]
    Store(#[from] StoreError),
    /// The clock could not start.
    #[error("the intersection's clock at {bind}: {why}")]
    Clock {
        /// Where it was to listen.
        bind: String,
        /// Why not.
        why: String,
    },
}

/// `report.json` of an intersection run.
#[derive(Clone, Debug, Serialize)]
pub struct IntersectionReport {
    /// `lab` or `city`.
    pub intersection: String,
    /// `lease`, `lease-grid` or `lock`.
    pub policy: String,
    /// The key prefix.
    pub prefix: String,
    /// How long it ran, intersection s.
    pub duration_s: f64,
    /// Its step, ms.
    pub step_ms: f64,
    /// Steps that started more than a step late (the machine was busy).
    pub late_steps: u64,
    /// What the referee found.
    #[serde(flatten)]
    pub verdict: Verdict,
    /// The service's own store traffic.
    pub store: OpCounts,
}

/// The service of one intersection run.
pub struct IntersectionService {
    cfg: ServiceConfig,
    store: LeaseStore,
    base: TimeBase,
    server: TimeServer,
    clock_key: leaseway_seal::Key,
    referee: Referee,
    sched: Scheduler,
    states: Vec<Option<Mirror>>,
    table: Option<TableWatch>,
    ops: OpCounts,
    late_steps: u64,
}

impl IntersectionService {
    /// Clears or refuses what an earlier run left, publishes each car's frame and the
    /// intersection, and starts the clock at 0 (named in `{prefix}/clock` last: an agent
    /// that sees the clock finds its frame there).
    pub fn start(cfg: ServiceConfig, kv: Arc<dyn Kv>) -> Result<IntersectionService, ServiceError> {
        cfg.file.check()?;
        let sched = cfg.file.scheduler(None)?;
        let ix = sched.intersection().clone();
        leaseway_store::leftovers(&*kv, &cfg.prefix, cfg.leftovers)?;
        let store = LeaseStore::new(
            kv,
            Layout {
                prefix: cfg.prefix.clone(),
            },
            ix.clone(),
        );
        let base = TimeBase::new(0.0, cfg.step_s);
        let clock_err = |why: String| ServiceError::Clock {
            bind: cfg.clock_bind.clone(),
            why,
        };
        let key = leaseway_seal::Key::generate().map_err(|e| clock_err(e.to_string()))?;
        let server = TimeServer::start(&cfg.clock_bind, base.clone(), key.clone())
            .map_err(|e| clock_err(e.to_string()))?;
        let mut ops = OpCounts::default();
        for id in &cfg.cars {
            store.put_json(
                &format!("{}/car/{id}/frame", cfg.prefix),
                &cfg.file,
                &mut ops,
            )?;
        }
        store.put_json(&store.layout().intersection_key(), &ix.spec, &mut ops)?;
        let referee = Referee::new(
            ix,
            cfg.file.frame.scale,
            &cfg.cars,
            cfg.obstacles.clone(),
            cfg.blind.clone(),
            cfg.lost_after_s,
        );
        let mut svc = IntersectionService {
            states: cfg.cars.iter().map(|_| None).collect(),
            sched,
            cfg,
            store,
            base,
            server,
            clock_key: key,
            referee,
            table: None,
            ops,
            late_steps: 0,
        };
        svc.publish_traffic(0.0)?;
        svc.publish_clock(true)?;
        Ok(svc)
    }

    /// The clock's address.
    pub fn clock_addr(&self) -> String {
        self.server.addr().to_string()
    }

    /// The referee (the cars' stages, notices).
    pub fn referee(&mut self) -> &mut Referee {
        &mut self.referee
    }

    /// Counts a step that started late.
    pub fn late(&mut self) {
        self.late_steps += 1;
    }

    /// One step at intersection time `t`: the clock, the traffic, the cars' states and
    /// the table to the referee. A state that does not decode is reported and skipped
    /// (that car's last good state stands).
    pub fn step(&mut self, t: f64) -> Result<(), StoreError> {
        self.base.set(t);
        self.publish_traffic(t)?;
        let mut states: Vec<Option<VehicleState>> = Vec::with_capacity(self.states.len());
        for (id, watch) in self.cfg.cars.iter().zip(&mut self.states) {
            let key = self.store.layout().state_key(id);
            match self.store.get_json_watched(watch, &key, &mut self.ops) {
                Ok(s) => states.push(s),
                Err(StoreError::Decode { key, why }) => {
                    self.referee.note(format!(
                        "intersection: car {id}: {key}: {why}; using its last good state"
                    ));
                    states.push(None);
                }
                Err(e) => return Err(e),
            }
        }
        let table = self.store.table_watched(&mut self.table, &mut self.ops)?;
        self.referee.observe(t, &states, &table);
        self.stand_in(Time::from_secs(t))
    }

    /// A lost car's stand-in: its blocks handed back when it is heard from again, and a
    /// stopped obstacle's leases where it was last seen while it is lost (as the
    /// co-simulation's bridge does).
    fn stand_in(&mut self, now: Time) -> Result<(), StoreError> {
        let back = self.referee.take_hand_overs();
        if !back.is_empty() {
            let mut changed = Vec::new();
            self.store
                .update_watched(&mut self.table, 20, &mut self.ops, |tb| {
                    changed.clear();
                    for (id, blocks) in &back {
                        if tb.hand_over(&stand_in_prefix(&id.0), id, blocks, now) {
                            changed.push(id.clone());
                        }
                    }
                })?;
            for id in changed {
                self.referee.handed_over(&id);
            }
        }
        let lost = self.referee.stand_ins();
        if !lost.is_empty() {
            let ix = self.sched.intersection();
            let parts: Vec<Participant> = lost.iter().flat_map(|o| participants(ix, o)).collect();
            let sched = &self.sched;
            self.store
                .update_watched(&mut self.table, 20, &mut self.ops, |tb| {
                    *tb = sched.decide(now, &parts, tb).table;
                })?;
        }
        Ok(())
    }

    /// Ends the run at `t`: the clock says it is over (the agents stop their cars and
    /// end), and the report.
    pub fn finish(&mut self, t: f64) -> IntersectionReport {
        if let Err(e) = self.publish_clock(false) {
            self.referee
                .note(format!("intersection: could not mark the clock ended: {e}"));
        }
        IntersectionReport {
            intersection: format!("{:?}", self.cfg.file.intersection).to_lowercase(),
            policy: self.cfg.file.policy.clone(),
            prefix: self.cfg.prefix.clone(),
            duration_s: t,
            step_ms: self.cfg.step_s * 1e3,
            late_steps: self.late_steps,
            verdict: self.referee.verdict(t),
            store: self.ops,
        }
    }

    fn publish_traffic(&mut self, t: f64) -> Result<(), StoreError> {
        let doc = TrafficDoc {
            time: Time::from_secs(t),
            objects: self.referee.traffic(t),
        };
        self.store
            .put_json(&self.store.layout().traffic_key(), &doc, &mut self.ops)
    }

    fn publish_clock(&mut self, running: bool) -> Result<(), StoreError> {
        let doc = ClockDoc {
            addr: self.clock_addr(),
            running,
            step_s: self.cfg.step_s,
            key: self.clock_key.clone(),
        };
        self.store
            .put_json(&self.store.layout().clock_key(), &doc, &mut self.ops)
    }
}
