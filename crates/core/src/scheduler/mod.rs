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

mod crossing;
mod following;
mod placement;
mod planning;
mod priority;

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
    /// The connected car directly ahead of it in its approach lane, for a connected car
    /// queued behind one: it cannot enter before that car, so its lease is placed behind
    /// that car's (see `SchedulerConfig::platoon_headway`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub follows: Option<ParticipantId>,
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
    /// Queued behind a car in its lane that holds no lease (yet): follow it, no faster
    /// than stops it at the line.
    Queued,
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

/// The scheduler for one intersection. Holds only derived data (the occupancy spans of
/// every path) and a memo of one pure computation, so `decide` is a function of its
/// arguments.
#[derive(Clone, Debug)]
pub struct Scheduler {
    ix: Intersection,
    cfg: SchedulerConfig,
    /// By kind (see `kind_index`), then path.
    spans: [Vec<Vec<BlockSpan>>; 4],
    /// The zone of each of those span lists (asked several times per participant per
    /// decision).
    zones: [Vec<(f64, f64)>; 4],
    swept: SweptPaths,
    /// How long a car follows another out of the box by the same exit.
    exit_gaps: following::ExitGaps,
    /// The last arrival plan asked for, keyed by its exact arguments. One decision asks
    /// for the same plan two or three times (placing or checking the lease, then
    /// commanding the speed), each a bisection; the plan is a pure function of the
    /// arguments, so a hit gives the same bits as computing it again.
    arrival_memo: ArrivalMemo,
}

/// The last arrival plan a scheduler computed, by its arguments' bits. Shared by the
/// threads that share the scheduler; one that finds it busy computes the plan itself.
#[derive(Debug, Default)]
struct ArrivalMemo(std::sync::Mutex<Option<([u64; 5], ArrivalPlan)>>);

impl ArrivalMemo {
    fn get(&self, key: [u64; 5]) -> Option<ArrivalPlan> {
        match *self.0.try_lock().ok()? {
            Some((k, plan)) if k == key => Some(plan),
            _ => None,
        }
    }

    fn set(&self, key: [u64; 5], plan: ArrivalPlan) {
        if let Ok(mut m) = self.0.try_lock() {
            *m = Some((key, plan));
        }
    }
}

// A copy of a scheduler starts with an empty memo.
impl Clone for ArrivalMemo {
    fn clone(&self) -> Self {
        ArrivalMemo::default()
    }
}

fn kind_index(k: ParticipantKind) -> usize {
    match k {
        ParticipantKind::V2v => 0,
        ParticipantKind::NonV2v => 1,
        ParticipantKind::Pedestrian => 2,
        // A non-V2V car's footprint, on the paths as connected cars drive them (it is
        // placed on the paths through it, where it stands).
        ParticipantKind::Obstacle => 3,
    }
}

impl Scheduler {
    /// Builds the scheduler, precomputing spans for every path and footprint.
    pub fn new(ix: Intersection, cfg: SchedulerConfig) -> Result<Scheduler, crate::Error> {
        cfg.validate()?;
        let of = |fp: &Footprint| ix.paths.iter().map(|p| ix.spans(p.id, fp)).collect();
        let spans: [Vec<Vec<BlockSpan>>; 4] = [
            of(&cfg.v2v_footprint),
            ix.paths
                .iter()
                .map(|p| ix.non_v2v_spans(p.id, &cfg.non_v2v_footprint))
                .collect(),
            of(&cfg.pedestrian_footprint),
            of(&cfg.non_v2v_footprint),
        ];
        let swept = SweptPaths::new(&ix, &cfg.v2v_footprint);
        let exit_gaps = following::ExitGaps::new(&cfg, ix.blocks.len(), &spans[0]);
        let zones = spans
            .each_ref()
            .map(|by_path| by_path.iter().map(|sp| zone(sp)).collect::<Vec<_>>());
        Ok(Scheduler {
            ix,
            cfg,
            spans,
            zones,
            swept,
            exit_gaps,
            arrival_memo: ArrivalMemo::default(),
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
        self.zones[kind_index(kind)][path.0 as usize]
    }

    /// The phase of a participant.
    pub fn phase(&self, p: &Participant) -> Phase {
        let (first, last) = self.zone(p.kind, p.path);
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
        t.remove_owners(|o| prio.iter().any(|p| &p.id == o));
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
                Phase::Planning if p.s >= self.zone(p.kind, p.path).0 => self.committed_blocks(p),
                _ => Vec::new(),
            })
            .collect();
        for p in prio {
            self.observe_priority(now, p, &committed, table, &mut t, &mut events);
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
        // A non-V2V car's body where perception sees it (else where its path puts it).
        let body = |p: &Participant| {
            let (pos, dir) = p.seen_at.unwrap_or_else(|| {
                self.ix.paths_of(p.kind)[p.path.0 as usize]
                    .line
                    .pose_at(p.s)
            });
            self.cfg.non_v2v_footprint.at(pos, dir, 0.0)
        };
        let stood: Vec<OrientedBox> = participants
            .iter()
            .filter(|p| p.kind == ParticipantKind::NonV2v && p.speed <= self.cfg.stationary_speed)
            .map(body)
            .collect();
        // Non-V2V cars pulling away slowly (from their line, or from a stop in the box).
        let starting: Vec<&Participant> = participants
            .iter()
            .filter(|p| {
                p.kind == ParticipantKind::NonV2v
                    && p.speed > self.cfg.stationary_speed
                    && p.speed < STARTING_SPEED
            })
            .collect();
        // Bodies of non-V2V cars standing or pulling away slowly, where they are now: a
        // crossing car does not drive into one (see `cross`).
        let slow: Vec<OrientedBox> = starting
            .iter()
            .map(|p| body(p))
            .chain(stood.iter().copied())
            .collect();
        let on_paths: Vec<&Participant> = participants
            .iter()
            .filter(|p| p.kind == ParticipantKind::NonV2v)
            .collect();
        let occupied = Occupied {
            walked: &walked,
            stood: &stood,
            starting: &starting,
            slow: &slow,
            on_paths: &on_paths,
        };
        let mut cars: Vec<(f64, &Participant)> = participants
            .iter()
            .filter(|p| !p.kind.has_priority())
            .map(|p| {
                let (first, _) = self.zone(p.kind, p.path);
                let l = &self.cfg.limits;
                (earliest_time(first - p.s, p.speed, l.accel, l.v_max), p)
            })
            .collect();
        cars.sort_by(|a, b| a.0.total_cmp(&b.0).then_with(|| a.1.id.cmp(&b.1.id)));
        let commands = cars
            .into_iter()
            .map(|(_, p)| {
                let c = self.drive(now, p, &occupied, &mut t, &mut events);
                self.mark_commitment(p, &mut t);
                c
            })
            .collect();
        Decision {
            table: t,
            events,
            commands,
        }
    }
}

impl Scheduler {
    /// Marks `p`'s leases committed on the blocks it can no longer stop before. A moving car
    /// that cannot stop before its zone is committed to its whole lease; one standing (at
    /// the line, or held in the zone), or pulling away from a stop, only to the blocks it is
    /// in or cannot stop before: it can wait for the others. (Committed to its whole lease
    /// from its line on, a car at 0.9 m/s, 7 m from a block, had a car braking hard in the
    /// box for a pedestrian refused the hold of that block, where it stopped; the slow car
    /// drove into it: city-60 seed 103.) Before its zone the marks are this decision's
    /// alone: a car that could not stop on its approach and then did, at its line, can wait
    /// again. (Kept, a left-turner crept to its line for 5 s with its whole lease marked,
    /// and pulled away into the box: a car braking there was refused its hold on the blocks
    /// it stopped in, and the turner drove into it: city-60 seed 59.) Regression tests:
    /// `a_car_marks_its_lease_committed_once_it_cannot_stop`,
    /// `a_car_that_stopped_at_its_line_after_all_clears_its_commitment`.
    fn mark_commitment(&self, p: &Participant, t: &mut LeaseTable) {
        let cannot_stop = self.cannot_stop(p);
        let spans = self.spans(p.kind, p.path);
        let marked: Vec<BlockId> =
            if p.speed <= self.cfg.stationary_speed || (cannot_stop && p.speed < STARTING_SPEED) {
                self.committed_blocks(p)
            } else if cannot_stop {
                spans.iter().map(|b| b.block).collect()
            } else {
                Vec::new()
            };
        let afresh = self.phase(p) == Phase::Planning;
        for b in spans {
            if marked.contains(&b.block) {
                t.block_mut(b.block).commit(&p.id);
            } else if afresh {
                t.block_mut(b.block).set_committed(&p.id, false);
            }
        }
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

/// Below this share of the top speed, an arrival is a crawl: wait at the line instead.
const CRAWL_SHARE: f64 = 0.25;
/// A car in a crosswalk block with a pedestrian on it stops, instead of clearing the block,
/// when it can stop within this share of a lane's width (0.5 m in the city).
const CRAWL_STOP_LANES: f64 = 0.15;

/// Speed at which `d` metres take at least `secs` seconds.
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
    /// Non-V2V cars standing or pulling away slowly.
    slow: &'a [OrientedBox],
    /// The non-V2V cars pulling away slowly.
    starting: &'a [&'a Participant],
    /// The non-V2V cars on each path they may take.
    on_paths: &'a [&'a Participant],
}

/// Below this speed (m/s) a moving car is pulling away: a non-V2V one may reach the blocks
/// ahead far sooner than its speed says; a connected one can still stop for the others.
const STARTING_SPEED: f64 = 3.0;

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
