//! What a run counts as it goes, and the report made of it at the end.

use crate::budget::DelayCause;
use crate::monitor::Monitor;
use crate::physical::PhysicalReport;
use crate::qcars::QcarReport;
use crate::report::{Braking, Comm, Latency, LeaseCounts, RunReport, Vehicles};
use crate::scenario::{Junction, Variant, VehicleKind};
use crate::sensing::PerceptionReport;
use crate::world::{overlapping_pairs, pair, Shape, Tracked, Trails};
use leaseway_agent::{stats::percentile, Period};
use leaseway_core::{Decision, ParticipantKind, Phase, Scheduler, Time};
use leaseway_store::OpCounts;
use leaseway_sumo::tripinfo::Trip;
use leaseway_sumo::{PersonObs, VehicleObs};
use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

/// A pair of ids and when they first touched, s.
type Pairs = BTreeMap<(String, String), f64>;

/// The run's counters.
#[derive(Default)]
pub(crate) struct Tally {
    /// Store operations and bytes.
    pub(crate) ops: OpCounts,
    leases: LeaseCounts,
    /// Overlapping leases seen in any decision: block, the two owners.
    overlaps: BTreeSet<(u16, String, String)>,
    /// Colliding pairs by who saw them, and when each was first seen.
    sumo_pairs: Pairs,
    footprint_pairs: Pairs,
    physics_pairs: Pairs,
    /// Footprint contacts with walkers on the pavement (see `world::kerb_contact`): not
    /// collisions, reported beside them.
    kerb_pairs: Pairs,
    /// The turning cars' recent positions (their bodies bend along them).
    pub(crate) trails: Trails,
    /// Connected cars' hardest braking, against the scheduler's emergency limit.
    braking: Braking,
    /// Each colliding pair's standing still at first contact (a, b), from the speeds of
    /// this step and the one before.
    contact: BTreeMap<(String, String), (bool, bool)>,
    obs_before: (Vec<VehicleObs>, Vec<PersonObs>),
    /// Decision latencies, ms (wall clock).
    latencies: Vec<f64>,
    /// Connected cars' time under their agents, s.
    pub(crate) agent_seconds: f64,
    pub(crate) peak_approaching: usize,
    pedestrians: BTreeSet<String>,
    /// Who held which block when, and where the connected cars were.
    pub(crate) timeline: crate::timeline::Timeline,
    /// The connected cars' time lost, by cause.
    pub(crate) budget: crate::budget::DelayBudget,
}

/// What the report needs besides the tally.
pub(crate) struct RunEnds<'a> {
    pub(crate) v: &'a Variant,
    /// The last step's time, s.
    pub(crate) t: f64,
    pub(crate) wall_seconds: f64,
    pub(crate) emergency_brake: f64,
    pub(crate) qcars: Vec<QcarReport>,
    pub(crate) perception: Option<PerceptionReport>,
    pub(crate) physical: Vec<PhysicalReport>,
    pub(crate) realtime: Option<crate::pacing::RealtimeReport>,
    pub(crate) store_faults: Vec<leaseway_store::StoreFault>,
    pub(crate) store_outages: leaseway_store::Outages,
}

impl Tally {
    /// Counting from nothing, with `timeline` to draw the run on.
    pub(crate) fn new(timeline: crate::timeline::Timeline) -> Tally {
        Tally {
            timeline,
            ..Tally::default()
        }
    }

    pub(crate) fn sumo_collision(&mut self, a: &str, b: &str, t: f64) {
        self.sumo_pairs.entry(pair(a, b)).or_insert(t);
    }

    pub(crate) fn physics_contact(&mut self, a: &str, b: &str, t: f64) {
        self.physics_pairs.entry(pair(a, b)).or_insert(t);
    }

    pub(crate) fn pedestrian(&mut self, id: &str) {
        if !self.pedestrians.contains(id) {
            self.pedestrians.insert(id.to_string());
        }
    }

    /// What a connected car's period adds to the accounts, from the truth: its zone
    /// entry and exit and its braking, a step of delay by its cause, the blocks it covers.
    pub(crate) fn connected_period(
        &mut self,
        tr: &mut Tracked,
        sched: &Scheduler,
        truth: &Period,
        t: f64,
        step_s: f64,
    ) {
        self.zone_and_braking(tr, sched, truth, t, step_s);
        let cause = if tr.released {
            DelayCause::After
        } else {
            tr.cause
        };
        let v_max = sched.config().limits.v_max;
        self.budget.add(cause, truth.fix.speed, v_max, step_s);
        self.occupancy(sched, truth, t);
    }

    /// The blocks a connected car's body covers now (from the truth).
    fn occupancy(&mut self, sched: &Scheduler, truth: &Period, t: f64) {
        if truth.phase != Phase::Crossing {
            return;
        }
        let s = truth.s_measured;
        let on = sched
            .spans(ParticipantKind::V2v, truth.path)
            .iter()
            .filter(|b| b.s_enter < s && s < b.s_exit)
            .map(|b| b.block.0);
        self.timeline.occupies(t, &truth.me.id, on);
    }

    pub(crate) fn latency_ms(&mut self, started: Instant) {
        self.latencies.push(started.elapsed().as_secs_f64() * 1e3);
    }

    /// A lease step's events and any overlap in its table.
    pub(crate) fn decision(&mut self, d: &Decision) {
        for e in &d.events {
            self.leases.count(e.kind);
        }
        for (b, x, y) in d.table.overlaps() {
            self.overlaps
                .insert((b.0, x.owner.0.to_string(), y.owner.0.to_string()));
        }
    }

    /// A connected car's zone entry and exit, interpolated between steps (a 0.1 s step
    /// would otherwise quantize a 6 s crossing by up to 3%), and how hard it braked since
    /// the last step; from the truth.
    fn zone_and_braking(
        &mut self,
        tr: &mut Tracked,
        sched: &Scheduler,
        truth: &Period,
        t: f64,
        step_s: f64,
    ) {
        let (s, now) = (truth.s_measured, truth.now);
        let sp = sched.spans(ParticipantKind::V2v, truth.path);
        let first = sp.iter().map(|b| b.s_enter).fold(f64::INFINITY, f64::min);
        let last = sp
            .iter()
            .map(|b| b.s_exit)
            .fold(f64::NEG_INFINITY, f64::max);
        let at = |line: f64| -> Time {
            match tr.prev {
                Some((t0, s0)) if s > s0 && s0 < line => {
                    Time::from_secs(t0 + (t - t0) * ((line - s0) / (s - s0)).clamp(0.0, 1.0))
                }
                _ => now,
            }
        };
        if truth.phase != Phase::Planning && tr.entered.is_none() {
            tr.entered = Some(at(first));
        }
        if truth.phase == Phase::PostCrossing && tr.exited.is_none() {
            tr.exited = Some(at(last));
        }
        // Consecutive steps only.
        if let (Some((t0, _)), Some(v0)) = (tr.prev, tr.prev_speed) {
            if (t - t0 - step_s).abs() < 1e-6 {
                let decel = (v0 - truth.fix.speed) / step_s;
                self.braking.max_decel = self.braking.max_decel.max(decel);
                if decel > sched.config().limits.emergency_brake * 1.01 {
                    self.braking.steps_over += 1;
                }
            }
        }
        tr.prev_speed = Some(truth.fix.speed);
        tr.prev = Some((t, s));
        let standing =
            truth.phase == Phase::Crossing && truth.fix.speed <= sched.config().stationary_speed;
        tr.standing_in_zone_since = standing.then(|| tr.standing_in_zone_since.unwrap_or(t));
        if let Some(since) = tr.standing_in_zone_since {
            self.budget.standing_in_zone(t - since);
        }
    }

    /// leaseway's footprint check over `shapes`; with `trace`, where two footprints were
    /// when they first touched.
    pub(crate) fn footprints(&mut self, shapes: &[Shape], t: f64, trace: Option<&dyn Monitor>) {
        let overlaps = overlapping_pairs(shapes);
        for p in overlaps.kerb {
            self.kerb_pairs.entry(p).or_insert(t);
        }
        for p in overlaps.collisions {
            if let Some(m) = trace.filter(|_| !self.footprint_pairs.contains_key(&p)) {
                for s in shapes.iter().filter(|s| s.id == p.0 || s.id == p.1) {
                    let o = &s.obb;
                    m.trace(&format!(
                        "footprint t={t:.1} {} centre ({:.2}, {:.2}) axis ({:.3}, {:.3}) half {:.2} x {:.2}",
                        s.id, o.center.x, o.center.y, o.axis.x, o.axis.y, o.half_len, o.half_width
                    ));
                }
            }
            self.footprint_pairs.entry(p).or_insert(t);
        }
    }

    /// Who stood still when a pair first touched: this step's speeds and the last step's
    /// (looked up only for a new pair; unknown, e.g. an obstacle, is moving).
    pub(crate) fn contacts(&mut self, vehicles: Vec<VehicleObs>, persons: Vec<PersonObs>) {
        let speed_in = |obs: &(Vec<VehicleObs>, Vec<PersonObs>), id: &str| {
            obs.0
                .iter()
                .find(|v| v.id == id)
                .map(|v| v.speed)
                .or_else(|| obs.1.iter().find(|p| p.id == id).map(|p| p.speed))
        };
        let now_obs = (vehicles, persons);
        for k in self
            .sumo_pairs
            .keys()
            .chain(self.footprint_pairs.keys())
            .chain(self.physics_pairs.keys())
        {
            if !self.contact.contains_key(k) {
                let stood = |id: &str| {
                    [speed_in(&now_obs, id), speed_in(&self.obs_before, id)]
                        .iter()
                        .all(|v| v.is_some_and(|v| v.abs() < 0.1))
                };
                self.contact.insert(k.clone(), (stood(&k.0), stood(&k.1)));
            }
        }
        self.obs_before = now_obs;
    }

    /// Every colliding pair, whoever saw it, with the first time any saw it.
    fn all_pairs(&self) -> Pairs {
        let mut all = self.footprint_pairs.clone();
        for (k, v) in self.sumo_pairs.iter().chain(&self.physics_pairs) {
            let e = all.entry(k.clone()).or_insert(*v);
            *e = e.min(*v);
        }
        all
    }

    /// A colliding pair as the report lists it: who, when, who saw it, who stood.
    fn describe(&self, (a, b): &(String, String), at: f64) -> String {
        let k = (a.clone(), b.clone());
        let by: Vec<&str> = [
            ("sumo", &self.sumo_pairs),
            ("footprint", &self.footprint_pairs),
            ("physics", &self.physics_pairs),
        ]
        .iter()
        .filter(|(_, m)| m.contains_key(&k))
        .map(|(n, _)| *n)
        .collect();
        let stood = match self.contact.get(&k) {
            Some((true, false)) => format!("; {a} standing"),
            Some((false, true)) => format!("; {b} standing"),
            Some((true, true)) => "; both standing".to_string(),
            _ => String::new(),
        };
        format!("{a} x {b} at {at:.1} s ({}{stood})", by.join("+"))
    }

    /// The run's report.
    pub(crate) fn report(
        mut self,
        tracked: &rustc_hash::FxHashMap<String, Tracked>,
        trips: &[Trip],
        ends: RunEnds,
    ) -> RunReport {
        let (v, t) = (ends.v, ends.t);
        let veh_trips: Vec<_> = trips
            .iter()
            .filter(|x| !x.person && x.end == leaseway_sumo::tripinfo::TripEnd::Arrived)
            .collect();
        let demand = crate::served::demand_report(trips, t);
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
        let all_pairs = self.all_pairs();
        let mut physical = ends.physical;
        for p in &mut physical {
            p.collisions = all_pairs
                .keys()
                .filter(|(a, b)| *a == p.id || *b == p.id)
                .count();
        }
        self.leases.overlaps = self.overlaps.len();
        self.leases.outside_lease_steps = self.timeline.outside_lease_steps();
        self.leases.clearing_steps = self.timeline.clearing_steps();
        self.leases.block_time = self.timeline.lease_use();
        let bytes = self.ops.bytes_read + self.ops.bytes_written;
        RunReport {
            name: v.name.clone(),
            junction: v.junction,
            policy: (v.junction == Junction::Leaseway).then(|| v.policy.as_str().to_string()),
            communication: v.communication,
            backend: String::new(),
            sim_seconds: t,
            wall_seconds: ends.wall_seconds,
            // Vehicles that entered the network during the run, by kind.
            vehicles: Vehicles {
                v2v: v2v.len(),
                non_v2v: tracked.len() - v2v.len(),
                total: tracked.len(),
            },
            pedestrians: self.pedestrians.len(),
            arrived: veh_trips.len(),
            demand_served: veh_trips.len() as f64 / demand.generated.max(1) as f64,
            demand,
            delay_budget: self.budget.report(v2v.len()),
            peak_vehicles_approaching: self.peak_approaching,
            collisions: all_pairs.len(),
            collisions_sumo: self.sumo_pairs.len(),
            collisions_footprint: self.footprint_pairs.len(),
            collisions_physics: self.physics_pairs.len(),
            collisions_into_standing: all_pairs
                .keys()
                .filter(|k| matches!(self.contact.get(*k), Some((true, false) | (false, true))))
                .count(),
            qcars: ends.qcars,
            perception: ends.perception,
            physical,
            realtime: ends.realtime,
            store_faults: ends.store_faults,
            store_outages: ends.store_outages,
            braking: Braking {
                limit: ends.emergency_brake,
                ..self.braking
            },
            kerb_contacts: self
                .kerb_pairs
                .iter()
                .filter(|(k, _)| {
                    !self.sumo_pairs.contains_key(*k) && !self.footprint_pairs.contains_key(*k)
                })
                .map(|((a, b), at)| format!("{a} x {b} at {at:.1} s"))
                .collect(),
            colliding_pairs: all_pairs
                .iter()
                .map(|(k, at)| self.describe(k, *at))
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
            leases: self.leases,
            comm: Comm {
                bytes_per_vehicle_per_s: if self.agent_seconds > 0.0 {
                    bytes as f64 / self.agent_seconds
                } else {
                    0.0
                },
                bytes_by_kind: crate::report::BytesByKind::of(&self.ops, self.agent_seconds),
                etcd_ops: self.ops.total(),
                txns: self.ops.txns,
                conflicts: self.ops.conflicts,
                latency_ms: Latency {
                    p50: percentile(&self.latencies, 0.5),
                    p99: percentile(&self.latencies, 0.99),
                },
            },
            lease_saving_vs_lock: None,
        }
    }
}
