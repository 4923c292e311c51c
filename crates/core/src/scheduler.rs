//! The lease scheduler: a pure state machine. Snapshots of participants, the time and
//! the lease table go in; the new table, what happened, and a speed for each connected
//! car come out. No I/O, no clock: the store adapter commits the table changes.

use crate::config::{Policy, SchedulerConfig};
use crate::geometry::{OrientedBox, Vec2};
use crate::intersection::{BlockId, BlockSpan, Intersection, PathId};
use crate::kinematics::{earliest_time, plan_arrival, ArrivalPlan};
use crate::lease::{Lease, LeaseTable, ParticipantId, ParticipantKind};
use crate::path::Footprint;
use crate::swept::SweptPaths;
use crate::time::{Dur, Time, Window};
use serde::{Deserialize, Serialize};

/// One participant as the scheduler sees it: on a path, at arc length `s` of its
/// reference point, moving at `speed`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Participant {
    /// Its id (perceived participants: their canonical, de-duplicated id).
    pub id: ParticipantId,
    /// Its kind.
    pub kind: ParticipantKind,
    /// Its path.
    pub path: PathId,
    /// Arc length of its reference point along the path, metres.
    pub s: f64,
    /// Speed along the path, m/s.
    pub speed: f64,
    /// Where perception saw it (reference point, unit heading), for a priority
    /// participant: the checks that need where it is, not where its path puts it (a car
    /// turning off SUMO's lane shape stands up to a metre off its path here).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seen_at: Option<(Vec2, Vec2)>,
}

/// Where a connected car is relative to its zone (the blocks on its path).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    /// Before its first block.
    Planning,
    /// In the zone.
    Crossing,
    /// Past its last block.
    PostCrossing,
}

/// Why a car got the speed it got.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Reason {
    /// No lease needed yet, or already past: drive at the recommended speed.
    Cruise,
    /// Timing the arrival to the lease.
    FollowLease,
    /// No usable lease: stop before the first block.
    WaitAtEdge,
    /// Inside the zone without a valid window (preempted by a priority participant).
    Preempted,
}

/// A speed command for a connected car.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// The car.
    pub id: ParticipantId,
    /// Target speed, m/s.
    pub speed: f64,
    /// Brake as hard as the body allows to reach it.
    pub emergency: bool,
    /// Why.
    pub reason: Reason,
    /// The car's phase.
    pub phase: Phase,
}

/// What happened to a lease, for counters and traces.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EventKind {
    /// A new lease was registered.
    Applied,
    /// A lease was placed later than asked, or moved later by another participant.
    Postponed,
    /// A lease was moved earlier into a freed gap.
    BroughtForward,
    /// A crossing car's window was lengthened.
    Extended,
    /// A lease was given up (after crossing, or because it became unreachable).
    Cancelled,
    /// A perceived participant's lease was created or refreshed.
    Observed,
}

/// One event.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Whose lease.
    pub owner: ParticipantId,
    /// What happened.
    pub kind: EventKind,
}

/// The scheduler's output for one step.
#[derive(Clone, Debug, PartialEq)]
pub struct Decision {
    /// The lease table after this step; commit the blocks that differ from the input.
    pub table: LeaseTable,
    /// What happened.
    pub events: Vec<Event>,
    /// A command for each connected participant in the input.
    pub commands: Vec<Command>,
}

/// Offsets of one block's window from the planned zone entry time.
#[derive(Clone, Copy, Debug)]
struct Offset {
    block: BlockId,
    start: Dur,
    end: Dur,
}

/// The scheduler for one intersection. Holds only derived, immutable data (the
/// occupancy spans of every path), so `decide` is a function of its arguments.
#[derive(Clone, Debug)]
pub struct Scheduler {
    ix: Intersection,
    cfg: SchedulerConfig,
    spans: [Vec<Vec<BlockSpan>>; 3],
    swept: SweptPaths,
}

fn kind_index(k: ParticipantKind) -> usize {
    match k {
        ParticipantKind::V2v => 0,
        ParticipantKind::NonV2v | ParticipantKind::Obstacle => 1,
        ParticipantKind::Pedestrian => 2,
    }
}

impl Scheduler {
    /// Builds the scheduler, precomputing spans for every path and footprint.
    pub fn new(ix: Intersection, cfg: SchedulerConfig) -> Result<Scheduler, crate::Error> {
        cfg.validate()?;
        let fps: [Footprint; 3] = [
            cfg.v2v_footprint,
            cfg.non_v2v_footprint,
            cfg.pedestrian_footprint,
        ];
        let spans = fps.map(|fp| ix.paths.iter().map(|p| ix.spans(p.id, &fp)).collect());
        let swept = SweptPaths::new(&ix, &cfg.v2v_footprint);
        Ok(Scheduler {
            ix,
            cfg,
            spans,
            swept,
        })
    }

    /// The intersection.
    pub fn intersection(&self) -> &Intersection {
        &self.ix
    }

    /// The configuration.
    pub fn config(&self) -> &SchedulerConfig {
        &self.cfg
    }

    /// The spans of `path` for a participant of kind `kind`.
    pub fn spans(&self, kind: ParticipantKind, path: PathId) -> &[BlockSpan] {
        &self.spans[kind_index(kind)][path.0 as usize]
    }

    /// Arc lengths along `path` at which a participant of kind `kind` enters its zone (the
    /// first of its blocks) and has left it.
    pub fn zone(&self, kind: ParticipantKind, path: PathId) -> (f64, f64) {
        zone(self.spans(kind, path))
    }

    /// The phase of a participant.
    pub fn phase(&self, p: &Participant) -> Phase {
        let sp = self.spans(p.kind, p.path);
        let (first, last) = zone(sp);
        // A connected car crept up to its line is not in its zone until it is past it by
        // the line tolerance (see `SchedulerConfig::line_tolerance`).
        let entered = if p.kind == ParticipantKind::V2v {
            first + self.cfg.line_tolerance
        } else {
            first
        };
        if p.s < entered {
            Phase::Planning
        } else if p.s < last {
            Phase::Crossing
        } else {
            Phase::PostCrossing
        }
    }

    /// One step. `participants` holds every connected car this decision is for and
    /// every perceived priority participant; `table` is the lease table as read.
    /// Connected cars decide in order of their earliest arrival (first come, first
    /// served), ties by id, so the result does not depend on input order.
    pub fn decide(&self, now: Time, participants: &[Participant], table: &LeaseTable) -> Decision {
        let mut t = table.clone();
        t.expire(now);
        let mut events = Vec::new();
        let mut prio: Vec<&Participant> = participants
            .iter()
            .filter(|p| p.kind.has_priority())
            .collect();
        prio.sort_by(|a, b| a.id.cmp(&b.id));
        for p in &prio {
            t.remove_owner(&p.id);
        }
        // Blocks a crossing connected car in this decision still has ahead of it: it is
        // physically committed to them. (A car over its line by less than the line
        // tolerance is there physically too: committed to the blocks it is in or cannot
        // stop before.)
        let committed: Vec<BlockId> = participants
            .iter()
            .filter(|p| !p.kind.has_priority())
            .flat_map(|p| match self.phase(p) {
                Phase::Crossing => self
                    .spans(p.kind, p.path)
                    .iter()
                    .filter(|b| b.s_exit > p.s)
                    .map(|b| b.block)
                    .collect(),
                Phase::Planning if p.s >= zone(self.spans(p.kind, p.path)).0 => {
                    self.committed_blocks(p)
                }
                _ => Vec::new(),
            })
            .collect();
        for p in prio {
            self.observe_priority(now, p, &committed, &mut t, &mut events);
        }
        // Crosswalk blocks a pedestrian is on now (by where it is, not by its window).
        let walked: Vec<BlockId> = participants
            .iter()
            .filter(|p| p.kind == ParticipantKind::Pedestrian)
            .flat_map(|p| {
                self.spans(p.kind, p.path)
                    .iter()
                    .filter(|b| b.s_enter <= p.s && p.s < b.s_exit)
                    .map(|b| b.block)
            })
            .filter(|b| self.ix.blocks[b.0 as usize].crosswalk)
            .collect();
        // Where non-V2V cars stand now: a connected car does not leave its line onto a path
        // one of them blocks (see `drive`).
        let stood: Vec<OrientedBox> = participants
            .iter()
            .filter(|p| p.kind == ParticipantKind::NonV2v && p.speed <= self.cfg.stationary_speed)
            .map(|p| {
                let (pos, dir) = p
                    .seen_at
                    .unwrap_or_else(|| self.ix.paths[p.path.0 as usize].line.pose_at(p.s));
                self.cfg.non_v2v_footprint.at(pos, dir, 0.0)
            })
            .collect();
        let occupied = Occupied {
            walked: &walked,
            stood: &stood,
        };
        let mut cars: Vec<(f64, &Participant)> = participants
            .iter()
            .filter(|p| !p.kind.has_priority())
            .map(|p| {
                let (first, _) = zone(self.spans(p.kind, p.path));
                let l = &self.cfg.limits;
                (earliest_time(first - p.s, p.speed, l.accel, l.v_max), p)
            })
            .collect();
        cars.sort_by(|a, b| a.0.total_cmp(&b.0).then_with(|| a.1.id.cmp(&b.1.id)));
        let commands = cars
            .into_iter()
            .map(|(_, p)| {
                let c = self.drive(now, p, &occupied, &mut t, &mut events);
                // A moving car that can no longer stop before its zone is committed to its
                // whole lease; one standing (at the line, or held in the zone) only to the
                // blocks it is in: it can wait for the others.
                if p.speed <= self.cfg.stationary_speed {
                    for b in self.committed_blocks(p) {
                        t.block_mut(b).commit(&p.id);
                    }
                } else if self.cannot_stop(p) {
                    for b in self.spans(p.kind, p.path) {
                        t.block_mut(b.block).commit(&p.id);
                    }
                }
                c
            })
            .collect();
        Decision {
            table: t,
            events,
            commands,
        }
    }

    /// Window offsets of a connected car's blocks from its zone entry: the earliest
    /// start assumes it crosses at the speed limit; the latest exit assumes it enters at
    /// `v_entry` and then speeds up at reduced acceleration. Any crossing in between
    /// stays inside. With `v_entry = 0` this is the standstill bound.
    fn offsets(&self, path: PathId, margin: Dur, v_entry: f64) -> Vec<Offset> {
        let sp = self.spans(ParticipantKind::V2v, path);
        let (first, _) = zone(sp);
        let l = &self.cfg.limits;
        let a_slow = l.accel * self.cfg.crossing_accel_factor;
        // A turn's top speed caps the latest exit: a car arriving faster slows to it before
        // the box (entering that much later than planned), then crosses at no more than it.
        // (Planning turns at the cars' own limit let a turning car, slowed by SUMO's
        // junction lane, overstay its windows into a crossing car's.)
        let cap = self.v_cap(path);
        let late = self.slowing_delay(v_entry, cap);
        sp.iter()
            .map(|b| {
                // Earliest arrival at the block: full acceleration from the entry speed (plus
                // what a car held at the line gains over its stop buffer). A car entering at
                // speed is at v_max already; one starting from the line is seconds later at
                // the far blocks, which is what makes a standing start not hold the whole box.
                let v_in = (v_entry + (2.0 * l.accel * self.cfg.stop_buffer).sqrt()).min(l.v_max);
                let fast = earliest_time(b.s_enter - first, v_in, l.accel, l.v_max);
                let slow = late + earliest_time(b.s_exit - first, v_entry.min(cap), a_slow, cap);
                Offset {
                    block: b.block,
                    start: Dur((fast * 1000.0).floor() as i64 - margin.0),
                    end: Dur((slow * 1000.0).ceil() as i64 + margin.0),
                }
            })
            .collect()
    }

    /// The time a car aims to enter when its lease says `te`: a little into the
    /// allowed range `[te, te + late_tolerance]`, so small delays stay inside it.
    fn aim(&self, te: Time) -> Time {
        te + Dur(self.cfg.late_tolerance.0 / 4)
    }

    /// The speed a car `d` metres from its zone, at `v0`, will enter with when it
    /// times its arrival for entry `te`.
    fn entry_speed(&self, now: Time, d: f64, v0: f64, te: Time) -> f64 {
        self.arrival(now, d, v0, te).entry_speed
    }

    fn arrival(&self, now: Time, d: f64, v0: f64, te: Time) -> ArrivalPlan {
        let l = &self.cfg.limits;
        let args = [d, (self.aim(te) - now).secs(), v0, l.accel, l.v_max];
        // One decision asks for the same plan two or three times (placing or checking the
        // lease, then commanding the speed), and each is a bisection: the last answer is
        // kept, keyed by the exact arguments (a pure function, so the same bits either way).
        thread_local! {
            static LAST: std::cell::Cell<Option<([u64; 5], ArrivalPlan)>> =
                const { std::cell::Cell::new(None) };
        }
        let key = args.map(f64::to_bits);
        if let Some((k, plan)) = LAST.get() {
            if k == key {
                return plan;
            }
        }
        let plan = plan_arrival(args[0], args[1], args[2], args[3], args[4]);
        LAST.set(Some((key, plan)));
        plan
    }

    /// Places a connected car's lease at the earliest feasible entry at or after
    /// `t_min`, with window lengths matched to the speed it will enter with. The later
    /// the entry, the slower the arrival and the longer the windows, so iterate; fall
    /// back to the standstill bound if that does not settle.
    fn place_car(
        &self,
        now: Time,
        p: &Participant,
        d: f64,
        t_min: Time,
        t: &LeaseTable,
    ) -> Option<(Time, Vec<Offset>)> {
        let mut te = t_min;
        for _ in 0..4 {
            let offs = self.offsets(
                p.path,
                self.cfg.v2v_margin,
                self.entry_speed(now, d, p.speed, te),
            );
            let next = self.place(now, &p.id, &offs, te, t)?;
            if next == te {
                return Some((te, offs));
            }
            te = next;
        }
        let offs = self.offsets(p.path, self.cfg.v2v_margin, 0.0);
        self.place(now, &p.id, &offs, te, t).map(|te| (te, offs))
    }

    /// The earliest entry time at or after `t_min` at which every offset window is
    /// free (of leases not held by `owner`), or `None` beyond the horizon.
    fn place(
        &self,
        now: Time,
        owner: &ParticipantId,
        offs: &[Offset],
        t_min: Time,
        t: &LeaseTable,
    ) -> Option<Time> {
        let mut te = t_min;
        let limit = now + self.cfg.max_horizon;
        loop {
            if te > limit {
                return None;
            }
            let mut next = te;
            for o in offs {
                let w = Window::new(te + o.start, te + o.end);
                if let Some(c) = t.block(o.block).first_conflict(&w, Some(owner)) {
                    next = next.max(c.window.end - o.start);
                }
            }
            if next == te {
                return Some(te);
            }
            te = next;
        }
    }

    fn insert_at(&self, owner: &ParticipantId, offs: &[Offset], te: Time, t: &mut LeaseTable) {
        for o in offs {
            let window = Window::new(te + o.start, te + o.end);
            t.block_mut(o.block)
                .insert(Lease::new(owner.clone(), ParticipantKind::V2v, window));
        }
    }

    /// Moves a connected car's lease to the first free slot at or after its current
    /// entry (after something of higher precedence took its place).
    fn postpone(
        &self,
        now: Time,
        owner: &ParticipantId,
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
    ) {
        let old = t.windows_of(owner);
        if t.remove_owner(owner) {
            self.displace(now, owner, old, t, events);
        }
    }

    /// Places `old` (a connected car's windows, already out of the table) at the first
    /// free slot at or after its own start, keeping its shape.
    fn displace(
        &self,
        now: Time,
        owner: &ParticipantId,
        old: Vec<(BlockId, Window)>,
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
    ) {
        let Some(start) = old.iter().map(|(_, w)| w.start).min() else {
            return;
        };
        let offs: Vec<Offset> = old
            .iter()
            .map(|(b, w)| Offset {
                block: *b,
                start: w.start - start,
                end: w.end - start,
            })
            .collect();
        match self.place(now, owner, &offs, start, t) {
            Some(te) => {
                self.insert_at(owner, &offs, te, t);
                events.push(Event {
                    owner: owner.clone(),
                    kind: EventKind::Postponed,
                });
            }
            None => events.push(Event {
                owner: owner.clone(),
                kind: EventKind::Cancelled,
            }),
        }
    }

    /// Registers a perceived participant's predicted windows. They take precedence:
    /// connected leases in the way are postponed; overlapping priority windows are
    /// merged so that the table covers both and stays free of overlaps.
    fn observe_priority(
        &self,
        now: Time,
        p: &Participant,
        committed: &[BlockId],
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
    ) {
        let sp = self.spans(p.kind, p.path);
        let (first, _) = zone(sp);
        if first - p.s > self.cfg.apply_distance {
            return;
        }
        let margin = if p.kind == ParticipantKind::Pedestrian {
            self.cfg.pedestrian_margin
        } else {
            self.cfg.non_v2v_margin
        };
        let cap = now + self.cfg.max_priority_window;
        let moving = p.speed > self.cfg.stationary_speed && p.kind != ParticipantKind::Obstacle;
        let mut any = false;
        for b in sp.iter().filter(|b| b.s_exit > p.s) {
            let w = if moving {
                let t_in = now + Dur::from_secs_ceil((b.s_enter - p.s).max(0.0) / p.speed) - margin;
                let v_out = if p.kind == ParticipantKind::Pedestrian {
                    p.speed.max(self.cfg.pedestrian_exit_speed)
                } else {
                    p.speed
                };
                // A car is assumed to pick up speed gently (its window is re-estimated every
                // step it is seen, so one that does not is still covered).
                let t_exit = if p.kind == ParticipantKind::NonV2v {
                    let cap = self.v_cap(p.path);
                    let slowing = if b.s_enter > p.s {
                        self.slowing_delay(p.speed, cap)
                    } else {
                        0.0
                    };
                    slowing
                        + earliest_time(
                            b.s_exit - p.s,
                            p.speed.min(cap),
                            self.cfg.non_v2v_exit_accel,
                            cap,
                        )
                } else {
                    (b.s_exit - p.s) / v_out
                };
                let t_out = now + Dur::from_secs_ceil(t_exit) + margin;
                Window::new(t_in.max(now), t_out.min(cap))
            } else {
                Window::new(now, now + self.cfg.stationary_hold)
            };
            let w = if moving || p.kind == ParticipantKind::Obstacle {
                w
            } else {
                // A participant standing still does not take the block from a connected car
                // inside the zone with the block ahead of it, nor from one that holds it: it gets the block up to the next connected lease (none if
                // one holds it now). Displacing would deadlock the two when the one standing
                // waits for that car (a driver yielding to a car already in the junction);
                // once it moves it is observed as moving and takes precedence again.
                // (From the table, too: a committed lease of a car already crossing. A car
                // held in the box stood 44 s for a non-V2V car that, stopped, waited for it:
                // the rule applied only in the held car's own decision, which did not see it.)
                let crossing_waits = t.block(b.block).leases.iter().any(|l| {
                    l.kind == ParticipantKind::V2v && l.committed && t.has_begun(&l.owner, now)
                });
                if committed.contains(&b.block) || crossing_waits {
                    continue;
                }
                // A car standing *in* the block holds it against cars that have not
                // entered yet: it is there, whoever it waits for. (Capped at the next
                // connected lease, a non-V2V car stopped in the box to turn left had its
                // blocks given to a car at the line, which drove into it: seed 6.)
                if p.kind == ParticipantKind::NonV2v && b.s_enter <= p.s && p.s < b.s_exit {
                    w
                } else {
                    let next_v2v = t
                        .block(b.block)
                        .leases
                        .iter()
                        .filter(|l| l.kind == ParticipantKind::V2v && l.window.end > w.start)
                        .map(|l| l.window.start)
                        .min();
                    match next_v2v {
                        Some(s) if s <= w.start => continue,
                        Some(s) => Window::new(w.start, w.end.min(s)),
                        None => w,
                    }
                }
            };
            // A car committed to this block (in it, or unable to stop before it) keeps
            // it: the priority window starts when that car's window ends. The table cannot
            // take a block from a car that is physically crossing it (it said both held it,
            // and the car crossed outside its lease).
            // (Only once its window has begun: one that is still outside gives way, braking
            // as hard as it must; keeping its lease against the perceived car, which does not
            // know of it, made more collisions, not fewer.)
            let committed_end = t
                .block(b.block)
                .leases
                .iter()
                .filter(|l| {
                    l.kind == ParticipantKind::V2v
                        && l.committed
                        && l.window.start <= now
                        && l.window.overlaps(&w)
                })
                .map(|l| l.window.end)
                .max();
            let w = match committed_end {
                Some(e) if e >= w.end => continue,
                Some(e) => Window::new(w.start.max(e), w.end),
                None => w,
            };
            if w.is_empty() {
                continue;
            }
            any = true;
            // Connected leases in the way give way: take them out, register this
            // window, then put each back at its first free slot after it.
            let displaced: Vec<(ParticipantId, Vec<(BlockId, Window)>)> = t
                .block(b.block)
                .leases
                .iter()
                .filter(|l| l.kind == ParticipantKind::V2v && l.window.overlaps(&w))
                .map(|l| (l.owner.clone(), t.windows_of(&l.owner)))
                .collect();
            // A car whose lease has begun is crossing: it cannot be postponed. It loses only
            // this block (and so is preempted on it); the rest of its lease stays where it
            // is, so nobody is let into the blocks it is about to cross.
            let (active, displaced): (Vec<_>, Vec<_>) = displaced
                .into_iter()
                .partition(|(_, ws)| ws.iter().any(|(_, w)| w.start <= now));
            for (o, _) in &active {
                t.block_mut(b.block).remove(o);
            }
            for (o, _) in &displaced {
                t.remove_owner(o);
            }
            let bl = t.block_mut(b.block);
            if bl.leases.iter().any(|l| l.window.overlaps(&w)) {
                // Only priority windows remain here: two uncontrolled participants can
                // genuinely conflict, so cover their union instead of overlapping.
                for l in bl.leases_mut().iter_mut().filter(|l| l.window.overlaps(&w)) {
                    l.window = Window::new(l.window.start.min(w.start), l.window.end.max(w.end));
                }
                fold_overlaps(bl);
            } else {
                bl.insert(Lease::new(p.id.clone(), p.kind, w));
            }
            for (o, old) in displaced {
                self.displace(now, &o, old, t, events);
            }
        }
        if any {
            events.push(Event {
                owner: p.id.clone(),
                kind: EventKind::Observed,
            });
        }
    }

    /// Lease maintenance and the speed command for one connected car.
    fn drive(
        &self,
        now: Time,
        p: &Participant,
        occupied: &Occupied,
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
    ) -> Command {
        let sp = self.spans(p.kind, p.path);
        let (first, _) = zone(sp);
        let phase = self.phase(p);
        let l = self.cfg.limits;
        let cmd = |speed: f64, emergency: bool, reason: Reason| Command {
            id: p.id.clone(),
            speed,
            emergency,
            reason,
            phase,
        };
        let d = first - p.s;
        match phase {
            Phase::PostCrossing => {
                if t.remove_owner(&p.id) {
                    events.push(Event {
                        owner: p.id.clone(),
                        kind: EventKind::Cancelled,
                    });
                }
                cmd(l.v_max, false, Reason::Cruise)
            }
            Phase::Crossing => self.cross(now, p, occupied.walked, t, events, phase),
            Phase::Planning => {
                let t_arrive =
                    now + Dur::from_secs_ceil(earliest_time(d, p.speed, l.accel, l.v_max));
                let held = t.windows_of(&p.id);
                let entry = held
                    .iter()
                    .map(|(_, w)| w.start)
                    .min()
                    .map(|s| s + self.cfg.v2v_margin);
                let entry = match (self.cfg.policy, entry) {
                    (Policy::Lock, Some(_)) => return cmd(l.v_max, false, Reason::FollowLease),
                    (Policy::Lock, None) => {
                        if d <= self.cfg.lock_request_distance && self.try_lock(now, p, t, t_arrive)
                        {
                            events.push(Event {
                                owner: p.id.clone(),
                                kind: EventKind::Applied,
                            });
                            return cmd(l.v_max, false, Reason::FollowLease);
                        }
                        None
                    }
                    (Policy::Lease, Some(e)) => {
                        self.maintain(now, p, d, &held, e, t_arrive, t, events)
                    }
                    (Policy::Lease, None) if d <= self.cfg.apply_distance => {
                        let placed = self.place_car(now, p, d, t_arrive, t);
                        placed.map(|(te, offs)| {
                            self.insert_at(&p.id, &offs, te, t);
                            events.push(Event {
                                owner: p.id.clone(),
                                kind: EventKind::Applied,
                            });
                            if te > t_arrive {
                                events.push(Event {
                                    owner: p.id.clone(),
                                    kind: EventKind::Postponed,
                                });
                            }
                            te
                        })
                    }
                    (Policy::Lease, None) => return cmd(self.edge_speed(d), false, Reason::Cruise),
                };
                match entry {
                    Some(te) => {
                        let plan = self.arrival(now, d, p.speed, te);
                        // A long wait would have the car crawl towards the box for tens of
                        // seconds (and block the traffic behind it and SUMO's drivers, who
                        // see it coming). Instead it drives up to the stop line, waits there
                        // and leaves when full acceleration just makes its entry time. The
                        // windows were sized for a slow entry, so the faster start fits them.
                        let v = if plan.entry_speed < CRAWL_SHARE * l.v_max
                            && d > 2.0 * self.cfg.stop_buffer
                        {
                            let slack = (self.aim(te) - now).secs()
                                - earliest_time(d, p.speed, l.accel, l.v_max);
                            if slack <= self.cfg.control_period.secs() {
                                l.v_max
                            } else {
                                self.edge_speed(d)
                            }
                        } else {
                            plan.command
                        };
                        // Never enter before the window opens: keep the stop line unless
                        // the window opens by the time the car gets there.
                        let opens = te - self.cfg.v2v_margin;
                        if now < opens && self.early_even_braking(p, d, (opens - now).secs()) {
                            // Its lease was moved later when it was already too close to stop
                            // normally (a perceived car took the blocks): brake hard if that
                            // still stops it before the zone. Entering at a crawl, seconds
                            // before its windows, put it in the path of the cars holding them.
                            // (Aiming at the normal stop-line speed, with the harder brake
                            // allowed: the speed falls at once, not when it is too late.)
                            if self.edge_speed_with(d, l.emergency_brake) > 0.0 {
                                return cmd(self.edge_speed(d), true, Reason::WaitAtEdge);
                            }
                        }
                        let v = if now >= opens {
                            v
                        } else {
                            v.min(self.edge_speed(d).max(gate_speed(d, (opens - now).secs())))
                        };
                        // Don't block the box: while a non-V2V car stands on its path, it
                        // keeps its stop line (if it still can), whatever its lease says. The
                        // standing car's window is a guess (it may stand on); booked just
                        // behind it, a car drove off the line and, once in the box, had the
                        // block ahead of it, into the car still standing there: seed 2.
                        if !self.cannot_stop(p)
                            && self
                                .swept
                                .first_touch(p.path.0 as usize, p.s, occupied.stood)
                                .is_some()
                        {
                            return cmd(v.min(self.edge_speed(d)), false, Reason::WaitAtEdge);
                        }
                        cmd(v, false, Reason::FollowLease)
                    }
                    None => cmd(self.edge_speed(d), false, Reason::WaitAtEdge),
                }
            }
        }
    }

    /// The fastest speed at which a car `d` metres before its first block can still
    /// stop before it (one control period of reaction, then braking).
    pub fn stop_line_speed(&self, d: f64) -> f64 {
        self.edge_speed(d)
    }

    /// The fastest speed that still stops before the first block.
    fn edge_speed(&self, d: f64) -> f64 {
        self.edge_speed_with(d, self.cfg.limits.brake)
            .min(self.cfg.limits.v_max)
    }

    /// The fastest speed that still stops before the first block braking at `b`.
    fn edge_speed_with(&self, d: f64, b: f64) -> f64 {
        // Largest v with v*T + v^2/(2b) <= distance: one control period at v, then braking.
        let tp = self.cfg.control_period.secs();
        let room = d - self.cfg.stop_buffer;
        let v = if room <= 0.0 {
            0.0
        } else {
            -b * tp + ((b * tp).powi(2) + 2.0 * b * room).sqrt()
        };
        if v < 0.02 * self.cfg.limits.v_max {
            0.0
        } else {
            v
        }
    }

    /// True when a car `d` metres from its zone reaches it within `secs` even braking at
    /// its normal limit from now on.
    fn early_even_braking(&self, p: &Participant, d: f64, secs: f64) -> bool {
        let (v, b) = (p.speed, self.cfg.limits.brake);
        let disc = v * v - 2.0 * b * d;
        // disc < 0: normal braking stops it before the zone.
        disc >= 0.0 && (v - disc.sqrt()) / b < secs
    }

    /// Planning-phase upkeep of a held lease: give it up when it can no longer be met
    /// or no longer covers the crossing the car will make (it was postponed and the car
    /// will now arrive slower), bring it forward into a freed gap. Returns the entry
    /// time to aim at.
    #[allow(clippy::too_many_arguments)]
    fn maintain(
        &self,
        now: Time,
        p: &Participant,
        d: f64,
        held: &[(BlockId, Window)],
        entry: Time,
        t_arrive: Time,
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
    ) -> Option<Time> {
        let need = self.offsets(
            p.path,
            self.cfg.v2v_margin,
            self.entry_speed(now, d, p.speed, entry),
        );
        // Re-estimates wobble step to step; half a margin of slack keeps a lease from
        // being re-placed for noise while the other half still pads it.
        let slack = Dur(self.cfg.v2v_margin.0 / 2);
        let covers = need.iter().all(|o| {
            held.iter().any(|(b, w)| {
                *b == o.block
                    && w.start <= entry + o.start + slack
                    && entry + o.end <= w.end + slack
            })
        });
        let late = t_arrive > entry + self.cfg.late_tolerance;
        // Too close to stop before its zone: it will enter whatever the table says, so it
        // keeps the lease it has (re-placing it later would let it in without one). If it
        // overstays, the crossing phase extends it.
        if self.cannot_stop(p) {
            return Some(entry);
        }
        if late || !covers {
            // Unreachable within the car's limits, or too short: cancel and reapply.
            t.remove_owner(&p.id);
            events.push(Event {
                owner: p.id.clone(),
                kind: EventKind::Cancelled,
            });
            let (te, offs) = self.place_car(
                now,
                p,
                d,
                t_arrive.max(if late { t_arrive } else { entry }),
                t,
            )?;
            self.insert_at(&p.id, &offs, te, t);
            events.push(Event {
                owner: p.id.clone(),
                kind: EventKind::Applied,
            });
            if te > entry {
                events.push(Event {
                    owner: p.id.clone(),
                    kind: EventKind::Postponed,
                });
            }
            return Some(te);
        }
        if t_arrive + self.cfg.bring_forward_min_gain < entry {
            // Try without its own lease (place ignores the owner's windows anyway);
            // keep the held one unless the gain is worth it.
            if let Some((te, offs)) = self.place_car(now, p, d, t_arrive, t) {
                if te + self.cfg.bring_forward_min_gain < entry {
                    t.remove_owner(&p.id);
                    self.insert_at(&p.id, &offs, te, t);
                    events.push(Event {
                        owner: p.id.clone(),
                        kind: EventKind::BroughtForward,
                    });
                    return Some(te);
                }
            }
        }
        Some(entry)
    }

    /// The lock: free only if nobody holds any window from now until this car would be
    /// out; then held as one window from now.
    fn try_lock(&self, now: Time, p: &Participant, t: &mut LeaseTable, t_arrive: Time) -> bool {
        let offs = self.offsets(p.path, self.cfg.v2v_margin, 0.0);
        let end = offs.iter().map(|o| o.end).max().unwrap_or(Dur(0));
        let w = Window::new(now, t_arrive + end);
        if offs
            .iter()
            .any(|o| t.block(o.block).first_conflict(&w, Some(&p.id)).is_some())
        {
            return false;
        }
        for o in &offs {
            t.block_mut(o.block)
                .insert(Lease::new(p.id.clone(), ParticipantKind::V2v, w));
        }
        true
    }

    /// Crossing-phase upkeep: extend windows that are about to run out on blocks not yet
    /// left (postponing later connected leases), and stop if preempted.
    fn cross(
        &self,
        now: Time,
        p: &Participant,
        walked: &[BlockId],
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
        phase: Phase,
    ) -> Command {
        let l = self.cfg.limits;
        let sp = self.spans(p.kind, p.path);
        let remaining: Vec<&BlockSpan> = sp.iter().filter(|b| b.s_exit > p.s).collect();
        let standing = p.speed <= self.cfg.stationary_speed;
        // How far it needs to stop, braking as hard as it can.
        let stop = p.speed * p.speed / (2.0 * l.emergency_brake);
        let mut preempted = false;
        let mut clearing = false;
        // It must stop before a crosswalk block a pedestrian is on now.
        let mut before_pedestrian = false;
        // It must stop before a block ahead that a committed car holds next.
        let mut before_committed = false;
        // It must stop before a block ahead that a priority participant holds now, or
        // before it could be through: it cannot clear a block it is in by driving on.
        let mut before_priority = false;
        // Distance to the nearest block it must stop before.
        let mut stop_room = f64::INFINITY;
        let mut extended = false;
        // When the participants it yields to will have left (if it stops for them).
        let mut hold_until = now;
        for &b in &remaining {
            let cur = t.block(b.block).of(&p.id).map(|l| l.window);
            let inside_now = b.s_enter <= p.s;
            let need_until = now + self.extend_horizon();
            // When it will be out of this block at its current speed (or speeding up).
            let out_by = now + self.time_to_cover(p.path, b.s_exit - p.s, p.speed);
            // The earliest it can reach this block from here.
            let reach = now
                + Dur(
                    (earliest_time(b.s_enter - p.s, p.speed, l.accel, l.v_max) * 1000.0).floor()
                        as i64,
                );
            let w = match cur {
                // A block ahead whose window opens later than the car can be there (the
                // table changed under it since it entered): claim it from now, as a block it
                // has no window on. Driving on at the limit took it into the block seconds
                // before its window, and into the car that held the block then.
                Some(w) if !inside_now && w.start > reach => w,
                // A car standing in the zone (preempted) keeps every block it still needs a
                // full extension beyond the time it needs to be out from standstill, renewed
                // every step: others then book far enough behind it that they can still be
                // postponed when it is held longer (extending only when its window was about
                // to run out let a car book right behind it that could no longer stop).
                Some(w) if standing && w.end < out_by + self.cfg.extend_by => w,
                Some(w) if w.end > need_until && (!inside_now || w.start <= now) => continue,
                // About to run out, but it will be out in time: no extension needed.
                Some(w) if out_by <= w.end && (!inside_now || w.start <= now) => continue,
                Some(w) => w,
                // Inside the zone without a window on this block (lease lost or never
                // granted): claim it from now.
                None => Window::new(now, now),
            };
            let want = Window::new(
                w.start.min(now),
                (w.end.max(now) + self.cfg.extend_by).max(if standing {
                    out_by + self.cfg.extend_by
                } else {
                    now
                }),
            );
            // Priority windows are never moved: cap the extension at the first one.
            let cap = t
                .block(b.block)
                .leases
                .iter()
                .filter(|x| {
                    x.kind.has_priority() && x.window.end > want.start && x.window.start < want.end
                })
                .map(|x| x.window.start)
                .min();
            let want = match cap {
                Some(c) if c <= now => {
                    // Stop if it still can before this block; a car already in it, or too
                    // close to stop, clears it instead: stopping in the box would trap the
                    // participant it yields to (who waits for the box to clear).
                    if b.s_enter - p.s > stop {
                        preempted = true;
                        before_priority = true;
                        stop_room = stop_room.min(b.s_enter - p.s);
                        let prio_end = self.priority_end(now, b.block, t);
                        hold_until = hold_until.max(prio_end);
                        if standing {
                            // Standing in the zone, it books the block from when the priority
                            // window ends, marked committed: the table then says a car in the
                            // zone waits for it, which every agent's give-way rule for a
                            // participant that stops sees (not only this car's own).
                            let w = Window::new(
                                prio_end,
                                prio_end
                                    + self.time_to_cover(p.path, b.s_exit - p.s, 0.0)
                                    + self.cfg.v2v_margin,
                            );
                            if t.block(b.block).of(&p.id).is_none()
                                && t.block(b.block).first_conflict(&w, Some(&p.id)).is_none()
                            {
                                t.block_mut(b.block).insert(Lease {
                                    committed: true,
                                    ..Lease::new(p.id.clone(), ParticipantKind::V2v, w)
                                });
                            }
                        }
                        continue;
                    }
                    clearing = true;
                    // It will still be in the block when the priority window ends: hold the
                    // block from then on, so no connected car is let in behind it.
                    let prio_end = self.priority_end(now, b.block, t);
                    let until = out_by + self.cfg.v2v_margin;
                    let later_prio = t.block(b.block).leases.iter().any(|x| {
                        x.kind.has_priority()
                            && x.window.start >= prio_end
                            && x.window.start < until
                    });
                    if until <= prio_end || later_prio {
                        continue;
                    }
                    Window::new(prio_end, until)
                }
                Some(c) => {
                    preempted |= c < need_until;
                    // It cannot be out before the priority window opens: it stops before
                    // the block if it still can. (Stopping only before the block where
                    // its own window ran out, a car restarted standing at the box's edge
                    // rolled into a block it would still be in when a non-V2V car, which
                    // does not know of it, drove through: HIL agent-restart run.)
                    if !inside_now && out_by > c && b.s_enter - p.s > stop {
                        stop_room = stop_room.min(b.s_enter - p.s);
                        let prio_end = t
                            .block(b.block)
                            .leases
                            .iter()
                            .filter(|x| x.kind.has_priority() && x.window.start == c)
                            .map(|x| x.window.end)
                            .max()
                            .unwrap_or(c);
                        hold_until = hold_until.max(prio_end);
                        preempted = true;
                        before_priority = true;
                        continue;
                    }
                    Window::new(want.start, c)
                }
                None => want,
            };
            let held = if inside_now && standing {
                Held::In
            } else {
                Held::No
            };
            extended |= self.extend(now, p, b.block, want, held, t, events);
            let got = t.block(b.block).of(&p.id).map(|l| l.window);
            // Extended less than asked (a committed car's lease comes next) and not enough
            // to be out of a block it has not entered: as good as refused. (Kept, a car
            // released from a stop 2 m before the box drove on with windows that ended
            // before it could be through, found itself too close to stop when they did,
            // and "cleared" the block into the committed car: city-60 seeds 10 and 12.)
            // (Short by less than half a margin is not short: the window is padded by a
            // margin, and so is the next car's. Stopping for a few milliseconds' overstay
            // made most of the crossing cars' emergency stops, and a car braking to a stop
            // overstays the blocks it is in by far more than it would have driving on:
            // city-60 seed 10, 28 ms short, stopped in a block a committed car then crossed.)
            let tolerance = Dur(self.cfg.v2v_margin.0 / 2);
            let short =
                got.is_some_and(|g| !inside_now && g.end < want.end && g.end + tolerance < out_by);
            // Its window there still opens after it can be there (the claim from now above
            // was refused: another car holds the block now): a crossing car is driven at
            // the limit or stopped, so it stops before the block as for a refusal. (Kept, it
            // drove on at the limit towards a block it had a window on only 15 s later,
            // into the car standing there: city-60 at 450/h, seed 3.)
            let early = got.is_some_and(|g| !inside_now && g.start > reach);
            if got.is_none() || short || early {
                // Refused (a committed car holds it): stop before it if it still can, as for
                // a priority window; else clear it.
                if b.s_enter - p.s > stop {
                    preempted = true;
                    before_committed = true;
                    stop_room = stop_room.min(b.s_enter - p.s);
                    // Until the lease that refused it ends: one that has begun, or a
                    // committed one. (Every lease on the block counted, so the cars it had
                    // postponed there with its own hold pushed the hold further, and it
                    // them: seed 1 of city-60 had a hold grow 9 s a step, and a car wait
                    // 250 s at the line.)
                    let held_until = t
                        .block(b.block)
                        .leases
                        .iter()
                        .filter(|x| x.window.end > now && (x.window.start <= now || x.committed))
                        .map(|x| x.window.end)
                        .max()
                        .unwrap_or(now);
                    hold_until = hold_until.max(held_until);
                } else if got.is_none() {
                    clearing = true;
                }
            }
        }
        // A pedestrian on a crosswalk block still ahead of it (by where they are, whatever
        // the table says: a car that had the block first keeps it there) stops it before
        // the block if it can; inside the block already, it stops only when barely moving.
        for b in remaining.iter().filter(|b| walked.contains(&b.block)) {
            if b.s_enter - p.s > stop {
                stop_room = stop_room.min(b.s_enter - p.s);
            } else if stop < CRAWL_STOP_LANES * self.ix.spec.lane_width {
                stop_room = 0.0;
            } else {
                continue;
            }
            preempted = true;
            before_pedestrian = true;
        }
        // The stop: braking normally to just before the block it must not enter if that is
        // gentle enough, else as hard as it can from here (the co-simulation brakes it at the
        // emergency limit, as a car would).
        let room = stop_room - self.cfg.stop_buffer;
        let tp = self.cfg.control_period.secs();
        let v_stop = if room > 0.0 {
            let b = l.brake;
            -b * tp + ((b * tp).powi(2) + 2.0 * b * room).sqrt()
        } else {
            0.0
        };
        let gentle = v_stop >= p.speed - l.brake * tp && v_stop > 0.05 * l.v_max;
        // Where it will stand.
        let stop_s = p.s
            + if gentle {
                room.max(0.0)
            } else {
                (p.speed * tp + stop).min(room.max(0.0))
            };
        // A car that stops inside the zone stands on the blocks before the one it yields
        // to until that participant is gone: hold them that long now, while whoever
        // booked them next can still stop (extending step by step once it stands let a
        // car book right behind it that no longer could).
        if preempted && !clearing && hold_until > now {
            // (Only the blocks it will stand in or pass, not those in the stop buffer beyond:
            // a car standing before two blocks held both, the one it waited for and the one
            // before it, which a car held facing it needed; each waited for the other for the
            // rest of the run: city-60 seed 27.)
            for b in sp.iter().filter(|b| b.s_exit > p.s && b.s_enter <= stop_s) {
                let out = hold_until
                    + self.time_to_cover(p.path, b.s_exit - stop_s, 0.0)
                    + self.cfg.v2v_margin;
                let cur = t.block(b.block).of(&p.id).map(|l| l.window);
                if cur.is_some_and(|w| w.end >= out) {
                    continue;
                }
                // A block it will still be in once stopped is one it stands in: its hold
                // there comes before a committed car that has not begun to cross (see
                // `extend`). (Held only as firmly as a car still driving through, a car
                // braking for a pedestrian on its exit crosswalk stopped on two blocks whose
                // hold a car waiting at its line, committed, had refused; that car drove off
                // into it: city-60 seed 19, once stops were braked at the car's limit.)
                let held = if standing && b.s_enter <= p.s {
                    Held::In
                } else if b.s_exit > stop_s {
                    Held::Stopping
                } else {
                    Held::No
                };
                let start = cur.map_or(now, |w| w.start.min(now));
                let cap = t
                    .block(b.block)
                    .leases
                    .iter()
                    .filter(|x| {
                        x.kind.has_priority() && x.window.end > start && x.window.start < out
                    })
                    .map(|x| x.window.start)
                    .min();
                let want = Window::new(start, cap.map_or(out, |c| c.min(out)));
                if want.end > cur.map_or(start, |w| w.end) {
                    extended |= self.extend(now, p, b.block, want, held, t, events);
                }
            }
        }
        if extended {
            events.push(Event {
                owner: p.id.clone(),
                kind: EventKind::Extended,
            });
        }
        if preempted && (!clearing || before_pedestrian || before_committed || before_priority) {
            // (Also when it clears a block it is in for a priority participant, if a
            // pedestrian is on the crosswalk block it would have to enter to clear it. A car
            // held for a pedestrian on the crosswalk ahead, whose block in the box a non-V2V
            // car behind it in its lane was then given, drove on "clearing" it, into the
            // pedestrian: seed 12 of city-60. And if a committed car holds the block ahead
            // next: clearing the block it stands in for a non-V2V car, a car held in the box
            // drove into the car crossing ahead of it, city-60 seed 28; standing, it is in
            // the non-V2V driver's sight. And if a priority participant holds the block
            // ahead now or before it could be through: a car held in the box, clearing the
            // block it stood in for a non-V2V car predicted through both, drove into the
            // block ahead and the connected car booked there next, city-60 seed 22.)
            // Stop right before the block it must not enter, not where it is: stopping at
            // once in the middle of the box would leave it on blocks it was about to clear
            // and that others hold next.
            let v = v_stop;
            Command {
                id: p.id.clone(),
                speed: if gentle { v.min(l.v_max) } else { 0.0 },
                emergency: !gentle,
                reason: Reason::Preempted,
                phase,
            }
        } else {
            Command {
                id: p.id.clone(),
                speed: l.v_max,
                emergency: false,
                reason: Reason::FollowLease,
                phase,
            }
        }
    }
    /// Time for a crossing car on `path` to cover `d` from speed `v0` (reduced
    /// acceleration, no faster than its movement allows).
    fn time_to_cover(&self, path: PathId, d: f64, v0: f64) -> Dur {
        let l = self.cfg.limits;
        let cap = self.v_cap(path);
        Dur::from_secs_ceil(
            self.slowing_delay(v0, cap)
                + earliest_time(
                    d,
                    v0.min(cap),
                    l.accel * self.cfg.crossing_accel_factor,
                    cap,
                ),
        )
    }

    /// How far ahead a crossing car makes sure its windows last until it is out: at least
    /// the moment a car booked behind it becomes committed (its stopping time at the speed
    /// limit, one control period, both margins), so that one can still be postponed. An
    /// extension asked for only 0.5 s ahead found the car behind committed at city speeds,
    /// and a car that ran late cleared the block outside its lease.
    fn extend_horizon(&self) -> Dur {
        let l = &self.cfg.limits;
        let commit = Dur::from_secs_ceil(l.v_max / l.brake)
            + self.cfg.control_period
            + self.cfg.v2v_margin
            + self.cfg.v2v_margin;
        Dur(self.cfg.extend_threshold.0.max(commit.0))
    }

    /// A movement's top speed through the box: its turn's, or the cars' own limit.
    fn v_cap(&self, path: PathId) -> f64 {
        self.cfg
            .limits
            .v_max
            .min(self.ix.paths[path.0 as usize].v_limit)
    }

    /// Seconds a car at `v` loses slowing to `cap` (braking at its limit, as late as it
    /// can) against holding `v` over the same distance: it enters that much later.
    fn slowing_delay(&self, v: f64, cap: f64) -> f64 {
        if v <= cap {
            0.0
        } else {
            (v - cap).powi(2) / (2.0 * self.cfg.limits.brake * v)
        }
    }

    /// How far a car moves before it can stop (one control period, then braking).
    fn stopping_distance(&self, p: &Participant) -> f64 {
        // A car standing before its zone has stopped: it needs no room, not even the stop
        // buffer (which is where to stop, not what braking needs). Counted, a car that had crept into the
        // buffer at its line (its window opening as it got there) kept a lease that a
        // non-V2V car had just cut blocks out of, "could not stop", rolled into the box and
        // stood in that car's way (city-60 seed 21, 229 s).
        if p.speed <= self.cfg.stationary_speed && p.s < zone(self.spans(p.kind, p.path)).0 {
            return 0.0;
        }
        p.speed * self.cfg.control_period.secs()
            + p.speed * p.speed / (2.0 * self.cfg.limits.brake)
            + self.cfg.stop_buffer
    }

    /// True when a connected car can no longer stop before its zone (or is in it).
    fn cannot_stop(&self, p: &Participant) -> bool {
        let (first, last) = zone(self.spans(p.kind, p.path));
        p.s < last && first - p.s < self.stopping_distance(p)
    }

    /// The blocks a connected car is in, or can no longer stop before: its leases on
    /// them are marked committed in the table, for every other car to respect.
    fn committed_blocks(&self, p: &Participant) -> Vec<BlockId> {
        let d = self.stopping_distance(p);
        self.spans(p.kind, p.path)
            .iter()
            .filter(|b| b.s_exit > p.s && b.s_enter - p.s < d)
            .map(|b| b.block)
            .collect()
    }

    /// When the priority windows on `block` that hold it now end.
    fn priority_end(&self, now: Time, block: BlockId, t: &LeaseTable) -> Time {
        t.block(block)
            .leases
            .iter()
            .filter(|x| x.kind.has_priority() && x.window.start <= now && x.window.end > now)
            .map(|x| x.window.end)
            .max()
            .unwrap_or(now)
    }

    /// Gives `p` the window `want` on `block` (an extension), postponing the connected
    /// cars in the way. A committed car (in the zone, or too close to stop before it)
    /// cannot be postponed (it would enter anyway): the extension stops at its window.
    /// Returns whether the table changed.
    ///
    /// A car standing in the block it extends (`Held::In`) also postpones a
    /// committed lease that has not begun: it will not be out in time whatever the table
    /// says, and the mark can be stale (a car that could not stop on its approach and then
    /// did, at the line, keeps it). Kept against such a mark, the held car's window ran
    /// out while it stood in the block and the car from the line drove into it. (A car
    /// still moving through the block does not: it may well be out in time.) A car braking
    /// to a stop in the block (`Held::Stopping`) does the same to a car that has not begun
    /// to cross.
    #[allow(clippy::too_many_arguments)]
    fn extend(
        &self,
        now: Time,
        p: &Participant,
        block: BlockId,
        want: Window,
        held: Held,
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
    ) -> bool {
        let crossing_other = t
            .block(block)
            .leases
            .iter()
            .filter(|x| {
                x.owner != p.id
                    && !x.kind.has_priority()
                    && x.committed
                    && match held {
                        Held::No => true,
                        Held::In => x.window.start <= now,
                        // Not one that is crossing already (its lease has begun elsewhere):
                        // it may be about to reach the block. (Moved, two cars braking in
                        // the box took each other's next blocks and stood facing each
                        // other for the rest of the run.)
                        Held::Stopping => x.window.start <= now || t.has_begun(&x.owner, now),
                    }
                    && x.window.overlaps(&want)
            })
            .map(|x| x.window.start)
            .min();
        let want = match crossing_other {
            Some(c) if c <= want.start => return false,
            Some(c) => Window::new(want.start, c),
            None => want,
        };
        let was = t.block_mut(block).remove(&p.id);
        let others: Vec<ParticipantId> = t
            .block(block)
            .leases
            .iter()
            .filter(|x| x.window.overlaps(&want))
            .map(|x| x.owner.clone())
            .collect();
        let committed = was.is_some_and(|l| l.committed);
        t.block_mut(block).insert(Lease {
            committed,
            ..Lease::new(p.id.clone(), ParticipantKind::V2v, want)
        });
        for o in others {
            self.postpone(now, &o, t, events);
        }
        true
    }
}

/// Arc lengths at which the zone (union of the spans) begins and ends.
fn zone(sp: &[BlockSpan]) -> (f64, f64) {
    let first = sp.iter().map(|b| b.s_enter).fold(f64::INFINITY, f64::min);
    let last = sp
        .iter()
        .map(|b| b.s_exit)
        .fold(f64::NEG_INFINITY, f64::max);
    (first, last)
}

/// Speed at which `d` metres take at least `secs` seconds.
/// Below this share of the top speed, an arrival is a crawl: wait at the line instead.
const CRAWL_SHARE: f64 = 0.25;
/// A car in a crosswalk block with a pedestrian on it stops, instead of clearing the block,
/// when it can stop within this share of a lane's width (0.5 m in the city).
const CRAWL_STOP_LANES: f64 = 0.15;

fn gate_speed(d: f64, secs: f64) -> f64 {
    if secs <= 0.0 {
        f64::INFINITY
    } else {
        (d / secs).max(0.0)
    }
}

fn fold_overlaps(bl: &mut crate::lease::BlockLeases) {
    let leases = bl.leases_mut();
    leases.sort_by_key(|l| l.window.start);
    let mut i = 0;
    while i + 1 < leases.len() {
        if leases[i].window.end > leases[i + 1].window.start {
            let end = leases[i].window.end.max(leases[i + 1].window.end);
            leases[i].window.end = end;
            leases[i + 1].window.start = end;
            leases[i + 1].window.end = leases[i + 1].window.end.max(end);
            if leases[i + 1].window.is_empty() {
                leases.remove(i + 1);
                continue;
            }
        }
        i += 1;
    }
}

/// Where participants physically are now, whatever the table says.
struct Occupied<'a> {
    /// Crosswalk blocks a pedestrian is on.
    walked: &'a [BlockId],
    /// The footprints of the non-V2V cars standing still.
    stood: &'a [OrientedBox],
}

/// How firmly a car's extension holds a block against committed cars (see `Scheduler::extend`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Held {
    /// Driving through it: a committed car's lease stops the extension.
    No,
    /// Standing in it: only a committed lease that has begun stops it.
    In,
    /// Braking to a stop it will make in the block: as `In`, and a lease of a car that
    /// is crossing already stops it too.
    Stopping,
}
