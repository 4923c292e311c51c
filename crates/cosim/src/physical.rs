//! Physical cars in a co-simulation (hardware in the loop). A physical car's agent
//! (`leaseway agent`) publishes its state in the store; each step the bridge reads it,
//! dead-reckons it to the step time, and moves the car's mirror in SUMO there, so SUMO's
//! traffic and pedestrians react to it. The traffic the agents of physical cars cannot
//! see on their mat (non-V2V cars, pedestrians, obstacles) is published for them in
//! `{prefix}/traffic`; connected cars they know through their leases and states. The
//! intersection's time base is served by a `leaseway-clock` server named in
//! `{prefix}/clock`. A car whose state goes stale (link lost, agent gone) stays in SUMO,
//! stopped where it was last seen, and is given to the simulated agents as an obstacle
//! until it is heard from again; it is never removed.

pub use crate::pacing::{Pacer, RealtimeReport};
use crate::scenario::Scenario;
pub use crate::spec::PhysicalSpec;
use leaseway_agent::stats::percentile;
use leaseway_agent::{stand_in_name, stand_in_prefix, Seen};
use leaseway_clock::{TimeBase, TimeServer};
use leaseway_core::{
    BlockId, Cover, Footprint, Intersection, LeaseTable, ParticipantId, ParticipantKind, Phase,
    Scheduler, Time, Vec2,
};
use leaseway_store::{
    ClockDoc, LeaseStore, OpCounts, StoreError, TrafficDoc, TrafficObject, VehicleState,
};
use leaseway_sumo::frames::Frames;
use leaseway_sumo::{Speed, SumoBackend, SumoError, VehicleObs};
use serde::Serialize;
use std::collections::BTreeSet;

/// One physical car in `report.json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PhysicalReport {
    /// Its name.
    pub id: String,
    /// States used.
    pub states: u64,
    /// Age of the state each step used (its measurement to the step time), median ms:
    /// car -> agent -> etcd -> SUMO.
    pub state_age_ms_p50: f64,
    /// Same, 99th percentile.
    pub state_age_ms_p99: f64,
    /// Distance between the car's estimated pose and its SUMO mirror, median, intersection metres.
    pub mirror_drift_m_p50: f64,
    /// Same, largest.
    pub mirror_drift_m_max: f64,
    /// Seconds its state was stale (it stood in SUMO as a stopped obstacle).
    pub lost_s: f64,
    /// Steps it occupied a block without holding a lease on it whose window contains the
    /// step, and without a priority participant's window there either.
    pub outside_lease_steps: u64,
    /// Steps it occupied a block on a priority participant's window instead of its own: a
    /// pedestrian or non-V2V car was seen to step in while the car could no longer stop,
    /// and it clears the block (the scheduler's preemption; see README).
    pub clearing_steps: u64,
    /// Steps it occupied a block.
    pub steps_in_box: u64,
    /// Entered its zone, simulation s.
    pub entered_s: Option<f64>,
    /// Left its zone.
    pub exited_s: Option<f64>,
    /// Bytes of its agent's states read per second.
    pub bytes_per_s: f64,
    /// Collisions it was part of (SUMO's, footprint and physics checks).
    pub collisions: usize,
    /// Its link was lost while it was in its zone (crossing).
    pub lost_in_zone: bool,
    /// It held a lease when the run ended.
    pub lease_at_end: bool,
    /// Times its states came back after it was lost while its stand-in held blocks,
    /// which were then handed back to it.
    pub hand_overs: u64,
    /// Its mirror was still in SUMO when the run ended (never silently removed).
    pub in_sumo_at_end: bool,
    /// SUMO-driven cars held behind it while it stood lost (see [`followers_behind`]).
    pub followers_held: u64,
}

struct Car {
    spec: PhysicalSpec,
    in_sumo: bool,
    last: Option<VehicleState>,
    /// Its state key, kept by watch.
    state_watch: Option<leaseway_store::Mirror>,
    /// Where the mirror was put last step (SUMO moves it there during its step).
    placed: Option<Vec2>,
    lost_since: Option<f64>,
    /// Its states came back this step after it was lost: its stand-in's blocks go back
    /// to it.
    back: bool,
    released: bool,
    in_sumo_last: bool,
    ages: Vec<f64>,
    drift: Vec<f64>,
    bytes: u64,
    report: PhysicalReport,
}

/// Why a bridge step failed.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// SUMO refused a command.
    #[error("{0}")]
    Sumo(#[from] SumoError),
    /// The store failed.
    #[error("{0}")]
    Store(#[from] StoreError),
    /// The time server could not start.
    #[error("{0}")]
    Clock(String),
}

/// The bridge of one run.
pub struct PhysicalBridge {
    cars: Vec<Car>,
    base: TimeBase,
    server: TimeServer,
    /// The run's clock key, published in `{prefix}/clock`.
    clock_key: leaseway_seal::Key,
    step_s: f64,
    head: f64,
    footprint: Footprint,
    /// SUMO lanes below the first driving lane (city edges start with a sidewalk).
    sidewalk: u16,
    ops: OpCounts,
    /// Cars back from lost this step, with the blocks they are in.
    hand_overs: Vec<(ParticipantId, Vec<BlockId>)>,
    /// SUMO-driven cars held (speed 0) behind a lost physical car.
    held: BTreeSet<String>,
    /// What the person running it should hear of since the last `take_notices` (a car
    /// lost, outside its lease, a bad state).
    notices: Vec<String>,
}

/// A stand-in (position, heading) and SUMO's view of one vehicle (its front, its heading,
/// both in the intersection frame): whether that vehicle is behind the stand-in in its
/// lane. `net_per_ix` scales the thresholds, which are in network metres.
///
/// Why: a lost physical car's mirror stands where the car stopped, often just inside the
/// box on its own internal lane. A SUMO driver behind it that turns another way takes
/// another internal lane and sees no leader there (SUMO's leaders are per lane), so it
/// drives on through the standing car where the two lanes diverge (HIL CI: a non-V2V car
/// turning left clipped the lost QCar at the entry crosswalk). A real driver waits behind
/// it; the bridge holds such a car until the physical car is back or out of its way.
pub fn is_behind(stand_in: (Vec2, Vec2), front: Vec2, dir: Vec2, net_per_ix: f64) -> bool {
    let (pos, sdir) = stand_in;
    let d = (front - pos) * net_per_ix;
    let along = d.dot(sdir);
    let lateral = (d.x * sdir.y - d.y * sdir.x).abs();
    // Up to 30 m back (it stops from 50 km/h), within half a lane of its line (the next
    // lane's cars are 3.2 m over), heading its way within 50 degrees.
    (-30.0..0.0).contains(&along) && lateral < 1.6 && dir.dot(sdir) > 0.64
}

impl PhysicalBridge {
    /// Starts the time server and publishes the clock and the intersection. `k` is the
    /// intersection metres per QCar metre (1 in the lab, 10 at city scale).
    pub fn start(
        sc: &Scenario,
        policy: crate::scenario::PolicyName,
        store: &LeaseStore,
        ix: &Intersection,
        k: f64,
    ) -> Result<PhysicalBridge, BridgeError> {
        let base = TimeBase::new(0.0, sc.step_s);
        let bind = sc
            .clock_bind
            .clone()
            .unwrap_or_else(|| "127.0.0.1:0".into());
        let key = leaseway_seal::Key::generate()
            .map_err(|e| BridgeError::Clock(format!("a clock key: {e}")))?;
        let server = TimeServer::start(&bind, base.clone(), key.clone())
            .map_err(|e| BridgeError::Clock(e.to_string()))?;
        let mut ops = OpCounts::default();
        // Frames first, the clock last: an agent that sees the clock takes it that its
        // frame, if the scenario gives one, is there.
        for p in &sc.physical {
            if let Some(frame) = &p.frame {
                let file = leaseway_agent::matframe::IntersectionFile {
                    intersection: if sc.scale == crate::scenario::Scale::City {
                        leaseway_agent::matframe::IxScale::City
                    } else {
                        leaseway_agent::matframe::IxScale::Lab
                    },
                    policy: policy.as_str().to_string(),
                    grid: sc.grid,
                    frame: frame.clone(),
                    scheduler: sc.scheduler.clone(),
                };
                store.put_json(
                    &format!("{}/car/{}/frame", store.layout().prefix, p.id),
                    &file,
                    &mut ops,
                )?;
            }
        }
        store.put_json(&store.layout().intersection_key(), &ix.spec, &mut ops)?;
        store.put_json(
            &store.layout().clock_key(),
            &ClockDoc {
                addr: server.addr().to_string(),
                running: true,
                step_s: sc.step_s,
                key: key.clone(),
            },
            &mut ops,
        )?;
        let q = Footprint::QCAR;
        let cars = sc
            .physical
            .iter()
            .map(|s| Car {
                spec: s.clone(),
                in_sumo: false,
                last: None,
                state_watch: None,
                placed: None,
                lost_since: None,
                back: false,
                released: false,
                in_sumo_last: false,
                ages: Vec::new(),
                drift: Vec::new(),
                bytes: 0,
                report: PhysicalReport {
                    id: s.id.clone(),
                    ..Default::default()
                },
            })
            .collect();
        Ok(PhysicalBridge {
            notices: Vec::new(),
            cars,
            base,
            server,
            clock_key: key,
            step_s: sc.step_s,
            head: q.head * k,
            footprint: Footprint {
                head: q.head * k,
                tail: q.tail * k,
                width: q.width * k,
            },
            sidewalk: if sc.scale == crate::scenario::Scale::City {
                1
            } else {
                0
            },
            ops,
            hand_overs: Vec::new(),
            held: BTreeSet::new(),
        })
    }

    /// The time server's address.
    /// What happened since the last call that the person running it should hear of.
    pub fn take_notices(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notices)
    }

    /// The intersection clock's address.
    pub fn clock_addr(&self) -> String {
        self.server.addr().to_string()
    }

    /// The cars whose states came back since the last call, each with the blocks it is
    /// in or has ahead on its path: the caller gives it its stand-in's leases there in the store
    /// ([`LeaseTable::hand_over`]) before anyone decides on the table again. Without that
    /// the car's restarted agent found its blocks held by its own stand-in, with priority.
    pub fn take_hand_overs(&mut self) -> Vec<(ParticipantId, Vec<BlockId>)> {
        std::mem::take(&mut self.hand_overs)
    }

    /// Counts a hand-over that changed the table for car `id`.
    pub fn handed_over(&mut self, id: &ParticipantId) {
        if let Some(c) = self.cars.iter_mut().find(|c| *c.spec.id == *id.0) {
            c.report.hand_overs += 1;
        }
    }

    /// Whether `id` is a physical car's mirror.
    pub fn is_physical(&self, id: &str) -> bool {
        self.cars.iter().any(|c| c.spec.id == id)
    }

    /// One step at simulation time `t`: the time base, the physical cars' states into
    /// SUMO, the checks. Returns the obstacles that stand for cars whose state is stale.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        t: f64,
        sim: &mut dyn SumoBackend,
        vehicles: &[VehicleObs],
        store: &LeaseStore,
        sched: &Scheduler,
        frames: &Frames,
        table: Option<&LeaseTable>,
    ) -> Result<Vec<Seen>, BridgeError> {
        self.base.set(t);
        let mut obstacles = Vec::new();
        let ix = sched.intersection();
        for car in &mut self.cars {
            if car.released {
                continue;
            }
            let key = store.layout().state_key(&car.spec.id);
            let before = self.ops.bytes_read;
            let st: Option<VehicleState> =
                match store.get_json_watched(&mut car.state_watch, &key, &mut self.ops) {
                    Ok(s) => s,
                    // A state that does not decode is the agent's bug: keep the last good one.
                    Err(StoreError::Decode { key, why }) => {
                        self.notices.push(format!(
                            "leaseway: physical car {}: {key}: {why}; using its last good state",
                            car.spec.id
                        ));
                        None
                    }
                    Err(e) => return Err(e.into()),
                };
            car.bytes += self.ops.bytes_read - before;
            if let Some(s) = st {
                if car.last.as_ref().is_none_or(|l| s.time >= l.time) {
                    car.last = Some(s);
                }
            }
            let Some(s) = car.last.clone() else { continue };
            let in_sumo_now = vehicles.iter().find(|v| v.id == car.spec.id);
            car.in_sumo_last = in_sumo_now.is_some();
            if !car.in_sumo {
                let route = format!("{}-{}", &car.spec.from[..1], car.spec.turn);
                sim.add_vehicle(
                    &car.spec.id,
                    &route,
                    "physical",
                    &(car.spec.lane + self.sidewalk).to_string(),
                    "0",
                )?;
                car.in_sumo = true;
                continue;
            }
            let Some(obs) = in_sumo_now else { continue };
            let age = t - s.time.secs();
            let lost = age > car.spec.lost_after_s;
            match (lost, car.lost_since) {
                (true, None) => {
                    car.report.lost_in_zone |= s.stage == Phase::Crossing;
                    self.notices.push(format!("leaseway: physical car {}: no state for {age:.1} s (the last one: {:?} at s = {:.1} m); it stands in SUMO as a stopped obstacle", car.spec.id, s.stage, s.s));
                    car.lost_since = Some(t);
                }
                (false, Some(since)) => {
                    car.report.lost_s += t - since;
                    car.lost_since = None;
                    car.back = true;
                    // Its speed is SUMO's reckoning from the moves again, not the 0 it was
                    // held at: kept at 0, SUMO's drivers took the car crossing the box
                    // after its agent restarted for one standing there (HIL CI, a
                    // collision with a non-V2V car reported as "qcar1 standing").
                    sim.set_speed(&car.spec.id, Speed::HandBack)?;
                }
                _ => {}
            }
            let dir = Vec2::new(s.heading.cos(), s.heading.sin());
            let loc = Vec2::new(s.location[0], s.location[1]);
            let vel = Vec2::new(s.speed[0], s.speed[1]);
            // Dead reckoning to the step time (a stale state is not extrapolated: the car
            // was told to stop).
            let pos = if lost { loc } else { loc + vel * age.max(0.0) };
            if !lost {
                car.ages.push(age * 1e3);
                car.report.states += 1;
            }
            // Drift: where SUMO has the mirror now against where we put it.
            if let Some(p) = car.placed {
                let (front, _) = frames.vehicle_to_ix(obs.x, obs.y, obs.angle, 0.0);
                let mirror_ref = front - dir * self.head;
                car.drift.push((mirror_ref - p).norm());
            }
            let (x, y, angle) = frames.ix_to_vehicle(pos, dir, self.head);
            sim.move_to_xy(&car.spec.id, None, x, y, angle, 1)?;
            car.placed = Some(pos);
            if lost {
                sim.set_speed(&car.spec.id, Speed::Set(0.0))?;
                obstacles.push(Seen {
                    id: stand_in_name(&car.spec.id),
                    kind: ParticipantKind::Obstacle,
                    pos,
                    dir,
                    speed: 0.0,
                    obstacle: true,
                    signalled: None,
                });
            }
            if let Some(table) = table {
                let w = Watch {
                    ix,
                    footprint: &self.footprint,
                    notices: &mut self.notices,
                    hand_overs: &mut self.hand_overs,
                };
                w.blocks(car, &s, pos, t, lost, table, sim)?;
            }
        }
        self.hold_followers(sim, vehicles, frames, &obstacles)?;
        Ok(obstacles)
    }

    /// Holds the SUMO-driven cars behind a lost physical car (see [`is_behind`]) and lets
    /// go of those no longer behind one. Connected cars are not touched: their agents see
    /// the stand-in and its leases.
    fn hold_followers(
        &mut self,
        sim: &mut dyn SumoBackend,
        vehicles: &[VehicleObs],
        frames: &Frames,
        stand_ins: &[Seen],
    ) -> Result<(), SumoError> {
        let mut now = BTreeSet::new();
        for v in vehicles {
            if !matches!(v.vtype.as_str(), "non-v2v" | "blind") {
                continue;
            }
            let (front, dir) = frames.vehicle_to_ix(v.x, v.y, v.angle, 0.0);
            for o in stand_ins {
                if is_behind((o.pos, o.dir), front, dir, frames.scale) {
                    now.insert(v.id.clone());
                    if !self.held.contains(&v.id) {
                        sim.set_speed(&v.id, Speed::Set(0.0))?;
                        let name = o.id.trim_start_matches("lost:");
                        if let Some(c) = self.cars.iter_mut().find(|c| c.spec.id == name) {
                            c.report.followers_held += 1;
                        }
                    }
                    break;
                }
            }
        }
        let present: BTreeSet<&str> = vehicles.iter().map(|v| v.id.as_str()).collect();
        for id in self.held.difference(&now) {
            // (One that left SUMO meanwhile has nothing to let go of.)
            if present.contains(id.as_str()) {
                sim.set_speed(id, Speed::HandBack)?;
            }
        }
        self.held = now;
        Ok(())
    }

    /// Publishes what the physical cars' agents must give way to.
    pub fn publish_traffic(
        &mut self,
        t: f64,
        seen: &[Seen],
        store: &LeaseStore,
    ) -> Result<(), StoreError> {
        let objects = seen
            .iter()
            .filter(|o| !o.id.starts_with("lost:"))
            .map(|o| TrafficObject {
                id: o.id.clone(),
                kind: o.kind,
                location: [o.pos.x, o.pos.y],
                speed: [o.dir.x * o.speed, o.dir.y * o.speed],
            })
            .collect();
        store.put_json(
            &store.layout().traffic_key(),
            &TrafficDoc {
                time: Time::from_secs(t),
                objects,
            },
            &mut self.ops,
        )
    }

    /// Ends the run: agents see `running = false`. Returns each car's report.
    pub fn finish(
        &mut self,
        t: f64,
        store: &LeaseStore,
        table: Option<&LeaseTable>,
    ) -> Vec<PhysicalReport> {
        let _ = store.put_json(
            &store.layout().clock_key(),
            &ClockDoc {
                addr: self.clock_addr(),
                running: false,
                step_s: self.step_s,
                key: self.clock_key.clone(),
            },
            &mut self.ops,
        );
        self.cars
            .iter_mut()
            .map(|c| {
                if let Some(s) = c.lost_since.take() {
                    c.report.lost_s += t - s;
                }
                let mut r = c.report.clone();
                r.in_sumo_at_end = c.in_sumo_last && !c.released;
                r.lease_at_end = table.is_some_and(|tb| {
                    !tb.windows_of(&ParticipantId::from(c.spec.id.clone()))
                        .is_empty()
                });
                r.state_age_ms_p50 = percentile(&c.ages, 0.5);
                r.state_age_ms_p99 = percentile(&c.ages, 0.99);
                r.mirror_drift_m_p50 = percentile(&c.drift, 0.5);
                r.mirror_drift_m_max = c.drift.iter().cloned().fold(0.0, f64::max);
                r.bytes_per_s = if t > 0.0 { c.bytes as f64 / t } else { 0.0 };
                r
            })
            .collect()
    }
}

/// What the bridge checks a physical car's blocks with, and where it notes what it finds.
struct Watch<'a> {
    ix: &'a Intersection,
    footprint: &'a Footprint,
    notices: &'a mut Vec<String>,
    hand_overs: &'a mut Vec<(ParticipantId, Vec<BlockId>)>,
}

impl Watch<'_> {
    /// The car inside a block only with a lease on it now; its zone entry and exit; the
    /// blocks handed back to it when it is back from lost; released once it is through.
    #[allow(clippy::too_many_arguments)]
    fn blocks(
        self,
        car: &mut Car,
        s: &VehicleState,
        pos: Vec2,
        t: f64,
        lost: bool,
        table: &LeaseTable,
        sim: &mut dyn SumoBackend,
    ) -> Result<(), SumoError> {
        let Some(path) = self.ix.path_by_name(&s.path) else {
            return Ok(());
        };
        let ix = self.ix;
        {
            let sp = ix.spans(path.id, self.footprint);
            let me = ParticipantId::from(car.spec.id.clone());
            let sn = path.line.project(pos).0;
            let now = Time::from_secs(t);
            // The blocks it is in.
            let inside: Vec<BlockId> = sp
                .iter()
                .filter(|b| sn > b.s_enter && sn < b.s_exit)
                .map(|b| b.block)
                .collect();
            // Its own lease, or (while its link is lost) the obstacle standing for it.
            let stand_in = stand_in_prefix(&car.spec.id);
            for b in &inside {
                let name = &ix.blocks[b.0 as usize].name;
                let mine = |o: &ParticipantId| *o == me || o.0.starts_with(&stand_in);
                match table.cover(*b, now, mine) {
                    Cover::Own => {}
                    Cover::Clearing(p) => {
                        car.report.clearing_steps += 1;
                        self.notices.push(format!("leaseway: physical car {} clears block {name} at t = {t:.1} s inside {}'s priority window", car.spec.id, p.0));
                    }
                    Cover::Outside => {
                        car.report.outside_lease_steps += 1;
                        self.notices.push(format!("leaseway: physical car {} in block {name} at t = {t:.1} s without a lease on it", car.spec.id));
                    }
                }
            }
            if std::mem::take(&mut car.back) {
                // The blocks it is in, and those ahead of it on its path: its stand-in
                // held them from where the car was last seen, and the car may be further
                // on than that by now. (Handed only the blocks it was in, a car that came
                // back a hair before a block its stand-in held lost that block and was
                // in it a step later, before its agent had claimed it: HIL
                // agent-restart run.) The stand-in's windows there are short (its
                // standing hold): the car's agent extends or gives them up.
                let near: Vec<BlockId> = sp
                    .iter()
                    .filter(|b| sn < b.s_exit)
                    .map(|b| b.block)
                    .collect();
                self.hand_overs.push((me.clone(), near));
            }
            if !inside.is_empty() {
                car.report.steps_in_box += 1;
                car.report.entered_s.get_or_insert(t);
            }
            let last = sp
                .iter()
                .map(|b| b.s_exit)
                .fold(f64::NEG_INFINITY, f64::max);
            if car.report.entered_s.is_some() && sn >= last {
                car.report.exited_s.get_or_insert(t);
            }
            // Crossed and its lease released: SUMO drives the mirror on (the real car
            // stops at the end of its mat).
            if s.stage == Phase::PostCrossing && table.windows_of(&me).is_empty() && !lost {
                car.released = true;
                sim.set_speed(&car.spec.id, Speed::HandBack)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stand-in at the origin heading +x; a vehicle's front at (x, y), heading `deg`.
    fn behind(x: f64, y: f64, deg: f64, net_per_ix: f64) -> bool {
        let a = deg.to_radians();
        let stand_in = (Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0));
        is_behind(
            stand_in,
            Vec2::new(x, y),
            Vec2::new(a.cos(), a.sin()),
            net_per_ix,
        )
    }

    #[test]
    fn a_car_behind_in_the_lost_cars_lane_is_held_and_others_are_not() {
        // Right behind it, and one already turning off its line where the lanes diverge.
        assert!(behind(-6.0, 0.0, 0.0, 1.0));
        assert!(behind(-2.0, 0.7, 25.0, 1.0));
        // The next lane over, ahead of it, far back, crossing, oncoming.
        assert!(!behind(-6.0, 3.2, 0.0, 1.0));
        assert!(!behind(3.0, 0.0, 0.0, 1.0));
        assert!(!behind(-40.0, 0.0, 0.0, 1.0));
        assert!(!behind(-3.0, 0.5, 90.0, 1.0));
        assert!(!behind(-6.0, 0.0, 180.0, 1.0));
    }

    #[test]
    fn the_thresholds_are_network_metres_whatever_the_intersection_frames_scale() {
        // A lab network is the mat at scale 10: 0.6 mat metres back is 6 m in SUMO.
        assert!(behind(-0.6, 0.0, 0.0, 10.0));
        assert!(!behind(-0.6, 0.32, 0.0, 10.0));
        assert!(!behind(-6.0, 0.0, 0.0, 10.0));
    }
}
