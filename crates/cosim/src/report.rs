//! `report.json`, the expectations, and the summary table.

use crate::scenario::{Expectation, Junction};
use leaseway_core::EventKind;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write;

/// Vehicles by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Vehicles {
    /// Connected.
    pub v2v: usize,
    /// Not connected (yielding or blind).
    pub non_v2v: usize,
    /// Both.
    pub total: usize,
}

/// The demand as SUMO met it (from tripinfo.xml, which holds a trip for every vehicle
/// generated up to the end of the run).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct DemandReport {
    /// Vehicles the demand generated up to the end of the run.
    pub generated: usize,
    /// Of those, inserted into the network by SUMO.
    pub inserted: usize,
    /// Of those, arrived.
    pub arrived: usize,
    /// Inserted, still driving at the end.
    pub unfinished: usize,
    /// Never inserted (no room at their entry).
    pub undeparted: usize,
    /// Mean over every generated vehicle of the time lost on the road and waited for
    /// insertion (SUMO's `timeLoss + departDelay`, up to the end for those not arrived), s.
    pub mean_delay_all_s: f64,
    /// Stops per arrived vehicle (SUMO's `waitingCount`).
    pub stops_per_vehicle: f64,
    /// Fuel per vehicle-km over the arrived vehicles, g/km (SUMO's emissions device, its
    /// default HBEFA passenger-car class; `None` without the device).
    pub fuel_g_per_km: Option<f64>,
    /// The longest time with vehicles in the network or waiting to enter it and none
    /// arriving, s: a standstill shows as a value near the run's length.
    pub longest_without_arrival_s: f64,
}

/// Lease events over a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LeaseCounts {
    /// New leases.
    pub applied: usize,
    /// Placed or moved later.
    pub postponed: usize,
    /// Moved earlier.
    pub brought_forward: usize,
    /// Lengthened while crossing.
    pub extended: usize,
    /// Given up.
    pub cancelled: usize,
    /// Priority (non-V2V, pedestrian, obstacle) leases created or refreshed.
    pub observed: usize,
    /// Distinct pairs of leases on one block that overlapped in time in a committed table.
    pub overlaps: usize,
    /// Connected car-steps with the car's body on a block and no lease of its own in force
    /// there in the table as the step left it (`timeline.svg` marks them red).
    pub outside_lease_steps: usize,
    /// Of those, the steps on a block a priority participant held then (clearing it).
    pub clearing_steps: usize,
    /// The block-time connected cars' leases held in force, s, by how the car used it.
    pub block_time: crate::timeline::LeaseUse,
}

impl LeaseCounts {
    /// Counts one event.
    pub fn count(&mut self, k: EventKind) {
        match k {
            EventKind::Applied => self.applied += 1,
            EventKind::Postponed => self.postponed += 1,
            EventKind::BroughtForward => self.brought_forward += 1,
            EventKind::Extended => self.extended += 1,
            EventKind::Cancelled => self.cancelled += 1,
            EventKind::Observed => self.observed += 1,
        }
    }
}

/// Store latency of an agent's step (state, surroundings, lease), wall clock at the edge.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Latency {
    /// Median, ms.
    pub p50: f64,
    /// 99th percentile, ms.
    pub p99: f64,
}

/// Communication.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Comm {
    /// Bytes to and from the store per connected car per second it was active.
    pub bytes_per_vehicle_per_s: f64,
    /// The same, by what the bytes were.
    pub bytes_by_kind: BytesByKind,
    /// Requests to the store (reads, transactions, puts).
    pub etcd_ops: u64,
    /// Lease transactions.
    pub txns: u64,
    /// Transactions that lost a race and were retried.
    pub conflicts: u64,
    /// Latency of one agent step.
    pub latency_ms: Latency,
}

/// [`Comm::bytes_per_vehicle_per_s`] split by what the bytes were: the lease table's
/// keys (written by guarded transactions; read by reads and the table's watch) and
/// everything else (cars' states and surroundings written; the clock, the traffic and
/// physical cars' states read).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct BytesByKind {
    /// Lease table written.
    pub leases_written: f64,
    /// Lease table read.
    pub leases_read: f64,
    /// Everything else written.
    pub other_written: f64,
    /// Everything else read.
    pub other_read: f64,
}

impl BytesByKind {
    /// `ops`' bytes per second of `seconds` (nothing for none).
    pub fn of(ops: &leaseway_store::OpCounts, seconds: f64) -> BytesByKind {
        let per = |b: u64| {
            if seconds > 0.0 {
                b as f64 / seconds
            } else {
                0.0
            }
        };
        BytesByKind {
            leases_written: per(ops.lease_bytes_written),
            leases_read: per(ops.lease_bytes_read),
            other_written: per(ops.bytes_written - ops.lease_bytes_written),
            other_read: per(ops.bytes_read - ops.lease_bytes_read),
        }
    }
}

/// One run's results.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunReport {
    /// Run name.
    pub name: String,
    /// Junction control.
    pub junction: Junction,
    /// leaseway policy (leaseway junctions).
    pub policy: Option<String>,
    /// Whether connected cars communicated.
    pub communication: bool,
    /// SUMO backend.
    pub backend: String,
    /// Simulated seconds.
    pub sim_seconds: f64,
    /// Wall seconds.
    pub wall_seconds: f64,
    /// Vehicles that entered the network.
    pub vehicles: Vehicles,
    /// Pedestrians that walked.
    pub pedestrians: usize,
    /// Vehicles that arrived.
    pub arrived: usize,
    /// Arrived vehicles over the vehicles the demand generated up to the end of the run
    /// (`demand.generated`; those SUMO could not insert count as not served).
    pub demand_served: f64,
    /// The demand as SUMO met it: generated, inserted, arrived; delay over every
    /// generated vehicle; stops and fuel.
    pub demand: DemandReport,
    /// Where the connected cars' delay went, s per connected car: each step's time lost
    /// against free flow, put to what governed the car's speed then.
    pub delay_budget: crate::budget::DelayBudgetReport,
    /// Most vehicles at once on the approaches within the scheduler's apply distance.
    pub peak_vehicles_approaching: usize,
    /// Distinct colliding pairs, SUMO's and leaseway's checks together.
    pub collisions: usize,
    /// Pairs SUMO reported.
    pub collisions_sumo: usize,
    /// Pairs whose footprints overlapped.
    pub collisions_footprint: usize,
    /// Contacts between bodies in the QCar physics (lab scale).
    pub collisions_physics: usize,
    /// Pairs of which one stood still (under 0.1 m/s this step and the one before) when they
    /// first touched and the other moved into it: most often a SUMO pedestrian walking into
    /// a car that stands on its crossing (SUMO's walkers do not avoid a car there).
    pub collisions_into_standing: usize,
    /// Who collided with whom, when, which checks saw it, and who stood still then.
    pub colliding_pairs: Vec<String>,
    /// How hard the connected cars braked.
    pub braking: Braking,
    /// A vehicle's footprint touching a walker on the pavement at a corner, its centre
    /// outside the vehicle's body bent along its lane as SUMO has it (a turning car's
    /// chord rectangle over the kerb edge; SUMO reported none of them): not collisions.
    /// Who, and when first.
    pub kerb_contacts: Vec<String>,
    /// Mean SUMO time loss of arrived vehicles, s (SUMO's own mean; `demand.mean_delay_all_s`
    /// counts every generated vehicle).
    pub mean_delay_s: f64,
    /// Arrived vehicles per hour.
    pub throughput_veh_per_h: f64,
    /// First connected car into its zone to the last one out (None: one never crossed).
    pub crossing_time_s: Option<f64>,
    /// When the first connected car entered its zone, simulation s.
    pub first_entry_s: Option<f64>,
    /// When the last connected car left its zone, simulation s.
    pub last_exit_s: Option<f64>,
    /// Lease events.
    pub leases: LeaseCounts,
    /// Communication.
    pub comm: Comm,
    /// 1 - crossing time / the lock's, when the scenario also ran the lock.
    pub lease_saving_vs_lock: Option<f64>,
    /// Each simulated QCar (lab scale): speed tracking and odometry against the truth.
    pub qcars: Vec<crate::qcars::QcarReport>,
    /// Simulated perception (scenarios with `[perception] mode = "sensors"`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub perception: Option<crate::sensing::PerceptionReport>,
    /// Physical cars (hardware in the loop).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub physical: Vec<crate::physical::PhysicalReport>,
    /// Real-time pacing (runs with physical cars, or `realtime = true`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub realtime: Option<crate::physical::RealtimeReport>,
    /// Values under the lease prefix that could not be trusted (they did not decode, or
    /// broke the table's invariants): each block held for nobody until the run's guarded
    /// write replaced it with the leases as last read there.
    pub store_faults: Vec<leaseway_store::StoreFault>,
    /// What the run's store requests met (etcd members down, paused, restarting, a leader
    /// election): tries made again, moves to another member, time waited. The simulation
    /// waits with them: no car moves while the table is unreachable.
    pub store_outages: leaseway_store::Outages,
}

/// An evaluated expectation.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ExpectationResult {
    /// What it checks.
    pub name: String,
    /// The metric's path.
    pub metric: String,
    /// Whether it holds.
    pub holds: bool,
    /// The value found (None: the metric is missing or not a number).
    pub value: Option<f64>,
    /// Lower bound.
    pub min: Option<f64>,
    /// Upper bound.
    pub max: Option<f64>,
}

/// Looks up a dotted path (`runs.lock.collisions`) in a JSON value.
pub fn lookup(v: &serde_json::Value, path: &str) -> Option<f64> {
    let mut cur = v;
    for part in path.split('.') {
        // `physical.0.lost_s`: a number indexes an array.
        cur = match (cur, part.parse::<usize>()) {
            (serde_json::Value::Array(a), Ok(i)) => a.get(i)?,
            _ => cur.get(part)?,
        };
    }
    match cur {
        serde_json::Value::Bool(b) => Some(if *b { 1.0 } else { 0.0 }),
        other => other.as_f64(),
    }
}

/// Evaluates expectations against a report as JSON.
pub fn evaluate(report: &serde_json::Value, expect: &[Expectation]) -> Vec<ExpectationResult> {
    expect
        .iter()
        .map(|e| {
            let value = lookup(report, &e.metric);
            let holds =
                value.is_some_and(|x| e.min.is_none_or(|m| x >= m) && e.max.is_none_or(|m| x <= m));
            ExpectationResult {
                name: e.name.clone(),
                metric: e.metric.clone(),
                holds,
                value,
                min: e.min,
                max: e.max,
            }
        })
        .collect()
}

/// The whole report: the first run's numbers at the top level, every run under `runs`.
#[derive(Clone, Debug, Serialize)]
pub struct ScenarioReport {
    /// Scenario name.
    pub scenario: String,
    /// The first run's policy (or junction).
    pub policy: String,
    /// Store description.
    pub store: String,
    /// SUMO backend.
    pub backend: String,
    /// Seed.
    pub seed: u64,
    /// The first run's results.
    #[serde(flatten)]
    pub primary: RunReport,
    /// Savings of each lease run against the lock run.
    pub lease_saving_vs_lock: BTreeMap<String, f64>,
    /// Every run by name.
    pub runs: BTreeMap<String, RunReport>,
    /// Expectations.
    pub expectations: Vec<ExpectationResult>,
    /// The runs in the scenario's order (for the summary).
    #[serde(skip)]
    pub order: Vec<String>,
}

impl ScenarioReport {
    /// The summary table, the notes on each run and the expectations, as printed.
    pub fn summary(&self) -> String {
        let (r, order) = (self, &self.order);
        let mut out = String::new();
        let _ = writeln!(out);
        let _ = writeln!(
            out,
            "scenario {} (seed {}, store {}, backend {})",
            r.scenario, r.seed, r.store, r.backend
        );
        let _ = writeln!(
            out,
            "{:<18} {:>7} {:>8} {:>6} {:>9} {:>9} {:>8} {:>8} {:>6} {:>8} {:>8} {:>9}",
            "run",
            "sim s",
            "arrived",
            "coll.",
            "delay s",
            "veh/h",
            "cross s",
            "saving",
            "overl.",
            "applied",
            "postp.",
            "p99 ms"
        );
        for name in order {
            let x = &r.runs[name];
            let saving = r
                .lease_saving_vs_lock
                .get(name)
                .map_or("-".to_string(), |s| format!("{:.0}%", 100.0 * s));
            let cross = x
                .crossing_time_s
                .map_or("-".to_string(), |c| format!("{c:.2}"));
            let _ = writeln!(
                out,
                "{:<18} {:>7.1} {:>8} {:>6} {:>9.2} {:>9.0} {:>8} {:>8} {:>6} {:>8} {:>8} {:>9.3}",
                name,
                x.sim_seconds,
                x.arrived,
                x.collisions,
                x.mean_delay_s,
                x.throughput_veh_per_h,
                cross,
                saving,
                x.leases.overlaps,
                x.leases.applied,
                x.leases.postponed,
                x.comm.latency_ms.p99
            );
        }
        for name in order {
            let x = &r.runs[name];
            let b = &x.braking;
            if b.steps_over > 0 {
                let _ = writeln!(
        out,
                "  {name}: connected cars braked up to {:.1} m/s^2, {} car-steps harder than the scheduler's emergency limit ({:.1} m/s^2; emergency_stops = \"instant\": SUMO applies an emergency stop at once)",
                b.max_decel, b.steps_over, b.limit
            );
            }
            if !x.kerb_contacts.is_empty() {
                let _ = writeln!(
        out,
                "  {name}: {} kerb contacts, not counted as collisions (a turning car's body over the kerb edge where a walker stood on the pavement): {}",
                x.kerb_contacts.len(),
                x.kerb_contacts.join(", ")
            );
            }
            let o = &x.store_outages;
            if o.retries > 0 {
                let _ = writeln!(
                    out,
                    "  {name}: the store was unreachable for {:.1} s in all (longest {:.1} s): {} requests tried again, {} moves to another etcd member (store_outages)",
                    o.waited_s, o.longest_s, o.retries, o.failovers
                );
            }
            if !x.store_faults.is_empty() {
                let repaired = x
                    .store_faults
                    .iter()
                    .filter(|f| f.repaired_at.is_some())
                    .count();
                let _ = writeln!(
                    out,
                    "  {name}: {} value(s) under the lease prefix could not be trusted (store_faults), {repaired} repaired: {}",
                    x.store_faults.len(),
                    x.store_faults
                        .iter()
                        .map(|f| format!("{} ({})", f.key, f.why))
                        .collect::<Vec<_>>()
                        .join("; ")
                );
            }
            if let Some(rt) = &x.realtime {
                let _ = writeln!(
        out,
                "  {name}: real time, {} steps, {} late ({} from their own work, {} from the machine's stalls of the process; latest {:.1} ms past its deadline), step work p99 {:.1} ms, woke up to {:.1} ms late; the machine stalled a sleeping thread {} times (up to {:.0} ms)",
                rt.steps, rt.late_steps, rt.late_from_work, rt.late_from_machine, rt.max_late_ms, rt.step_work_ms_p99, rt.max_wake_delay_ms, rt.machine_stalls, rt.machine_stall_max_ms
            );
            }
            if let Some(p) = &x.perception {
                let m = &p.tracking;
                let per = |n: u64| n as f64 / m.frames.max(1) as f64;
                let _ = writeln!(
        out,
                "  {name}: perception (sensors), {} car-frames: missed {:.1}% of {} objects, position RMSE {:.2} m, {} ID switches, false tracks {:.2} per car-frame ({:.3} phantoms: nothing there), {:.2} ms per car-frame",
                m.frames, 100.0 * m.miss_rate(), m.truth, m.position_rmse_m, m.id_switches, per(m.false_tracks), per(m.phantom_tracks), p.ms_per_car_frame
            );
            }
            for p in &x.physical {
                let _ = writeln!(
        out,
                "  {name}: physical {}: {} states, age p50 {:.0} ms p99 {:.0} ms, mirror drift p50 {:.2} m (max {:.2}), lost {:.1} s (stand-in's blocks handed back {}, SUMO cars held behind it {}), in a block without its lease {} of {} steps (clearing on a priority window {}), {:.0} B/s",
                p.id, p.states, p.state_age_ms_p50, p.state_age_ms_p99, p.mirror_drift_m_p50, p.mirror_drift_m_max, p.lost_s, p.hand_overs, p.followers_held, p.outside_lease_steps, p.steps_in_box, p.clearing_steps, p.bytes_per_s
            );
            }
        }
        if !r.expectations.is_empty() {
            let _ = writeln!(out);
            for e in &r.expectations {
                let v = e.value.map_or("missing".to_string(), |v| format!("{v:.3}"));
                let bounds = match (e.min, e.max) {
                    (Some(a), Some(b)) => format!("in [{a}, {b}]"),
                    (Some(a), None) => format!(">= {a}"),
                    (None, Some(b)) => format!("<= {b}"),
                    (None, None) => String::new(),
                };
                let _ = writeln!(
                    out,
                    "  [{}] {} ({} = {v}, want {bounds})",
                    if e.holds { "ok" } else { "FAIL" },
                    e.name,
                    e.metric
                );
            }
        }
        out
    }
}

/// The connected cars' hardest braking, step to step (intersection frame, m/s^2).
/// With `emergency_stops = "instant"` SUMO applies an emergency speed command (its
/// deceleration limit off) within one step, so a stop the scheduler asks for late can exceed
/// what a car can brake: counted here. (The default, physical, brakes at the limit.)
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Braking {
    /// The hardest, m/s^2.
    pub max_decel: f64,
    /// The scheduler's emergency braking limit (`limits.emergency_brake`), m/s^2.
    pub limit: f64,
    /// Car-steps braking harder than the limit (by over 1%).
    pub steps_over: usize,
}
