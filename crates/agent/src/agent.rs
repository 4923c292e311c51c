//! The lease agent of one connected car, simulated or physical, as a pure state machine
//! in the shape of raft's `Ready`: each control period the car's edge hands it the car's
//! own estimate ([`Fix`]); the agent places the car on its path ([`Period`]); the edge
//! hands it what the car perceives when it asks for it; the agent answers with the state
//! and surroundings to publish and either the lease step for the store to carry out
//! ([`Next::Lease`]) or a speed command at once; the store's [`Decision`] comes back and
//! the agent turns it into a typed [`SpeedCommand`]. It does no I/O and reads no clock:
//! time comes in with the fix.

use crate::perceived::Seen;
use leaseway_core::{
    Approach, Decision, Intersection, Participant, ParticipantId, ParticipantKind, PathId, Phase,
    Reason, Scheduler, Time, Turn, Vec2,
};
use leaseway_store::{SurroundingObject, VehicleState};

/// What the car knows of itself this period, intersection frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fix {
    /// Its reference point.
    pub pos: Vec2,
    /// Its heading (unit).
    pub dir: Vec2,
    /// Its speed, m/s.
    pub speed: f64,
    /// When the position was measured (the decision is at [`Period::now`]; a physical
    /// car's reading is older than that and is dead-reckoned forward).
    pub at: Time,
    /// Where it puts itself along its path when it has its own estimate (a QCar's
    /// odometry); `None`: where `pos` projects onto it.
    pub s: Option<f64>,
}

/// The speed the agent commands.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SpeedCommand {
    /// No lease (far from its zone, or queued behind a car whose lease it may not follow):
    /// drive as traffic allows, no faster than this (m/s), so that it can still stop at
    /// the line without a lease.
    AtMost(f64),
    /// Its lease lets it go at its top speed.
    Cruise,
    /// The speed its lease asks for, m/s.
    Follow(f64),
    /// Brake as hard as the body allows, to this speed, m/s.
    Emergency(f64),
    /// Crossed and its lease cancelled: the car is no longer the agent's to drive.
    Released,
}

impl SpeedCommand {
    /// From the scheduler's command for this car.
    pub fn of(cmd: &leaseway_core::Command) -> SpeedCommand {
        if cmd.emergency {
            SpeedCommand::Emergency(cmd.speed)
        } else if cmd.reason == Reason::Cruise {
            SpeedCommand::Cruise
        } else if cmd.reason == Reason::Queued {
            SpeedCommand::AtMost(cmd.speed)
        } else {
            SpeedCommand::Follow(cmd.speed)
        }
    }
}

/// One perceived object and the priority participants it stands for (made by
/// [`crate::participants`]; a caller that shares one object among many cars makes them once).
#[derive(Clone, Copy, Debug)]
pub struct Perceived<'a> {
    /// The object.
    pub object: &'a Seen,
    /// It, on every path it may take.
    pub participants: &'a [Participant],
}

/// Where the car stands this period: its path, its place and phase on it.
#[derive(Clone, Debug, PartialEq)]
pub struct Period {
    /// Decision time.
    pub now: Time,
    /// The fix it was placed from.
    pub fix: Fix,
    /// The path it follows.
    pub path: PathId,
    /// Where `fix.pos` projects onto the path (what the published state says).
    pub s_measured: f64,
    /// The car as the scheduler sees it at `now`.
    pub me: Participant,
    /// Its phase at `now`.
    pub phase: Phase,
    /// Its phase at the measurement (published; the release waits for it).
    pub stage: Phase,
    /// Where its zone begins along the path, m.
    pub zone_start: f64,
    /// No lease step this period: far from its zone, or queued behind another car.
    pub far: bool,
}

impl Period {
    /// Whether the agent wants what the car perceives this period (a car with no lease
    /// step to take does not decide over it).
    pub fn wants_surroundings(&self) -> bool {
        !self.far
    }

    /// Whether another car is ahead of it in its approach lane.
    pub fn queued(&self) -> bool {
        self.me.follows.is_some()
    }

    /// How far it still is from its zone, by its measured place, m.
    pub fn to_zone(&self) -> f64 {
        self.zone_start - self.s_measured
    }
}

/// What the agent hands its edge after placing the car and hearing what it perceives.
#[derive(Clone, Debug, PartialEq)]
pub struct Ready<'a> {
    /// The car's state to publish.
    pub state: VehicleState,
    /// Its own perception, to publish beside it (by object id).
    pub surroundings: Vec<(&'a str, SurroundingObject)>,
    /// What to do next.
    pub next: Next,
}

/// The second half of a period.
#[derive(Clone, Debug, PartialEq)]
pub enum Next {
    /// Carry out a lease step over these participants (the car first) through the
    /// store's guarded transaction, and hand the decision to [`LeaseAgent::decided`].
    Lease(Vec<Participant>),
    /// No lease step: command this.
    Command(SpeedCommand),
}

/// One car's lease agent.
#[derive(Clone, Debug)]
pub struct LeaseAgent {
    id: ParticipantId,
    turn: Turn,
    approach: Option<Approach>,
    path: Option<PathId>,
    /// It steers itself along the path it was placed on (a QCar, a physical car);
    /// a car SUMO steers has its lane read again until it reaches its zone.
    keeps_path: bool,
    released: bool,
}

impl LeaseAgent {
    /// The agent of car `id` making `turn`; from `approach` when known (a simulated car's
    /// route), else from its heading at its first fix.
    pub fn new(id: ParticipantId, approach: Option<Approach>, turn: Turn) -> LeaseAgent {
        LeaseAgent {
            id,
            turn,
            approach,
            path: None,
            keeps_path: false,
            released: false,
        }
    }

    /// From now on the car drives the path it is on by its own controller: its path is no
    /// longer re-read from its lane.
    pub fn keep_path(&mut self) {
        self.keeps_path = true;
    }

    /// Whether it crossed and cancelled its lease.
    pub fn released(&self) -> bool {
        self.released
    }

    /// Its car's id.
    pub fn id(&self) -> &ParticipantId {
        &self.id
    }

    /// The path it follows, once placed.
    pub fn path(&self) -> Option<PathId> {
        self.path
    }

    /// Places the car on its path at `now`: `None` when no path of its movement fits
    /// where it is. `ahead`: the car directly ahead of it in its approach lane, if any.
    pub fn place(
        &mut self,
        sched: &Scheduler,
        now: Time,
        fix: Fix,
        ahead: Option<&ParticipantId>,
    ) -> Option<Period> {
        let ix = sched.intersection();
        let approach = *self.approach.get_or_insert_with(|| approach_of(fix.dir));
        // The approach lane from the lateral offset, read again every period until the
        // car reaches its zone: SUMO may move it to the other lane on the approach, and a
        // path kept from insertion had a car with leases on the kerb lane's blocks cross
        // on the inner lane's (a collision). A changed path no longer matches the lease,
        // which the scheduler then gives up and re-places.
        let kept = self.path.map(|p| (p, project(ix, p, fix.pos)));
        let before_zone = kept.is_none_or(|(p, s)| s < sched.zone(ParticipantKind::V2v, p).0);
        if self.path.is_none() || (before_zone && !self.keeps_path) {
            self.path = path_for(ix, approach, fix.pos, self.turn).or(self.path);
        }
        let path = self.path?;
        let s_measured = match kept {
            Some((p, s)) if p == path => s,
            _ => project(ix, path, fix.pos),
        };
        Some(period_at(
            sched, &self.id, now, fix, path, s_measured, ahead,
        ))
    }

    /// `period` as the car's own estimate of where it is along its path and how fast it
    /// goes (a QCar's odometry) has it, instead of its measured position.
    pub fn with_own_estimate(
        &self,
        sched: &Scheduler,
        period: &Period,
        s: f64,
        speed: f64,
    ) -> Period {
        let fix = Fix {
            s: Some(s),
            speed,
            ..period.fix
        };
        period_at(
            sched,
            &self.id,
            period.now,
            fix,
            period.path,
            period.s_measured,
            period.me.follows.as_ref(),
        )
    }

    /// The state and surroundings to publish, and the lease step to take. `perceived`: its
    /// own perception (published as its surroundings); `relayed`: what others perceived
    /// and the store passed on (given way to, not published again). Both are ignored when
    /// the period does not want them.
    pub fn ready<'a>(
        &self,
        sched: &Scheduler,
        period: &Period,
        perceived: &[Perceived<'a>],
        relayed: &[Perceived<'_>],
    ) -> Ready<'a> {
        let ix = sched.intersection();
        let fix = &period.fix;
        let state = VehicleState {
            name: self.id.0.to_string(),
            kind: ParticipantKind::V2v,
            location: [fix.pos.x, fix.pos.y],
            speed: [fix.dir.x * fix.speed, fix.dir.y * fix.speed],
            heading: fix.dir.y.atan2(fix.dir.x),
            path: ix.paths[period.path.0 as usize].name.clone(),
            s: period.s_measured,
            stage: period.stage,
            time: fix.at,
        };
        let (perceived, relayed) = if period.wants_surroundings() {
            (perceived, relayed)
        } else {
            (&[][..], &[][..])
        };
        let surroundings = perceived
            .iter()
            .map(|p| (p.object.id.as_str(), surrounding(p.object, fix.at)))
            .collect();
        let next = if self.released {
            Next::Command(SpeedCommand::Released)
        } else if period.far {
            Next::Command(SpeedCommand::AtMost(
                sched.stop_line_speed(period.zone_start - period.me.s),
            ))
        } else {
            let mut ps = vec![period.me.clone()];
            for p in perceived.iter().chain(relayed) {
                ps.extend(p.participants.iter().cloned());
            }
            Next::Lease(ps)
        };
        Ready {
            state,
            surroundings,
            next,
        }
    }

    /// The speed command from the store's decision on this period's lease step; the
    /// agent lets its car go once it is past its zone with no lease left.
    pub fn decided(&mut self, period: &Period, d: &Decision) -> SpeedCommand {
        if period.stage == Phase::PostCrossing && d.table.windows_of(&self.id).is_empty() {
            self.released = true;
            return SpeedCommand::Released;
        }
        d.commands
            .iter()
            .find(|c| c.id == self.id)
            // (The scheduler commands every connected participant it is given.)
            .map_or(SpeedCommand::Emergency(0.0), SpeedCommand::of)
    }
}

/// The car placed at `s_measured` on `path` (where `fix.pos` projects).
fn period_at(
    sched: &Scheduler,
    id: &ParticipantId,
    now: Time,
    fix: Fix,
    path: PathId,
    s_measured: f64,
    ahead: Option<&ParticipantId>,
) -> Period {
    let s_own = fix.s.unwrap_or(s_measured);
    // Where it is now: a reading `now - at` old is dead-reckoned forward.
    let s_now = if now > fix.at {
        s_own + fix.speed * (now - fix.at).secs()
    } else {
        s_own
    };
    let me = Participant {
        id: id.clone(),
        kind: ParticipantKind::V2v,
        path,
        s: s_now,
        speed: fix.speed,
        seen_at: None,
        follows: ahead.cloned(),
    };
    let phase = sched.phase(&me);
    // The published record says where the car was at `at`, so its stage is that
    // position's, not the dead-reckoned one the decision uses (with a physical car's
    // link cut, dead reckoning runs on while the location stands still).
    let stage = sched.phase(&Participant {
        s: s_own,
        ..me.clone()
    });
    let zone_start = sched
        .spans(ParticipantKind::V2v, path)
        .iter()
        .map(|b| b.s_enter)
        .fold(f64::INFINITY, f64::min);
    // Queued behind another car in its lane it cannot enter before that car. Where the
    // scheduler forms platoons it applies for an entry behind that car's; elsewhere a
    // lease of its own now would be out of order (FCFS by arrival would hand it a slot
    // its leader blocks): it follows, and applies once it is first.
    let far = phase == Phase::Planning
        && ((ahead.is_some() && !sched.platoons())
            || zone_start - s_measured > sched.config().apply_distance * 1.25);
    Period {
        now,
        fix,
        path,
        s_measured,
        me,
        phase,
        stage,
        zone_start,
        far,
    }
}

fn surrounding(o: &Seen, at: Time) -> SurroundingObject {
    SurroundingObject {
        kind: o.kind,
        location: [o.pos.x, o.pos.y],
        speed: [o.dir.x * o.speed, o.dir.y * o.speed],
        time: at,
    }
}

fn project(ix: &Intersection, path: PathId, pos: Vec2) -> f64 {
    ix.paths[path.0 as usize].line.project(pos).0
}

/// The approach a car heading `dir` comes from: heading north means from the south.
pub fn approach_of(dir: Vec2) -> Approach {
    if dir.y.abs() >= dir.x.abs() {
        if dir.y > 0.0 {
            Approach::South
        } else {
            Approach::North
        }
    } else if dir.x > 0.0 {
        Approach::West
    } else {
        Approach::East
    }
}

/// The path from `from` for `turn` of a car at `pos`: its lane from the lateral offset
/// (lane 0 is the kerb lane), or any lane's when its own has none.
pub fn path_for(ix: &Intersection, from: Approach, pos: Vec2, turn: Turn) -> Option<PathId> {
    let local = pos.rotated(-from.rotation());
    let lanes = ix.spec.lanes as f64;
    let lane = ((lanes - local.x / ix.spec.lane_width - 0.5)
        .round()
        .clamp(0.0, lanes - 1.0)) as u16;
    ix.find_path(from, lane, turn)
        .or_else(|| (0..ix.spec.lanes).find_map(|l| ix.find_path(from, l, turn)))
        .map(|p| p.id)
}
