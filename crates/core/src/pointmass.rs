//! A deterministic point-mass world: participants moving along their paths with
//! bounded acceleration. Used to drive the scheduler in closed loop in tests, property
//! tests and quick studies without SUMO; the co-simulation uses SUMO or rapier instead.

use crate::intersection::{Intersection, PathId};
use crate::kinematics::Limits;
use crate::lease::{ParticipantId, ParticipantKind};
use crate::path::Footprint;
use crate::scheduler::{Command, Participant};
use crate::time::{Dur, Time};

/// One moving participant.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// Its participant record (path, s, speed).
    pub p: Participant,
    /// Its limits.
    pub limits: Limits,
    /// Its footprint, for the collision check.
    pub footprint: Footprint,
    /// The speed it wants when nobody commands it (non-V2V, pedestrians).
    pub free_speed: f64,
    /// When it entered the world.
    pub spawned: Time,
    /// When its reference point passed the end of its path.
    pub finished: Option<Time>,
}

/// A world of bodies on one intersection's paths.
#[derive(Clone, Debug)]
pub struct PointMassWorld {
    /// The bodies, in spawn order.
    pub bodies: Vec<Body>,
    /// Current time.
    pub now: Time,
}

impl PointMassWorld {
    /// An empty world at time zero.
    pub fn new() -> PointMassWorld {
        PointMassWorld {
            bodies: Vec::new(),
            now: Time(0),
        }
    }

    /// Adds a body at arc length `s` on `path`.
    #[allow(clippy::too_many_arguments)]
    pub fn spawn(
        &mut self,
        id: &str,
        kind: ParticipantKind,
        path: PathId,
        s: f64,
        speed: f64,
        limits: Limits,
        footprint: Footprint,
    ) {
        let p = Participant {
            id: ParticipantId(id.into()),
            kind,
            path,
            s,
            speed,
            seen_at: None,
            follows: None,
        };
        self.bodies.push(Body {
            p,
            limits,
            footprint,
            free_speed: speed.max(limits.v_max),
            spawned: self.now,
            finished: None,
        });
    }

    /// Participants still on their paths.
    pub fn active(&self) -> Vec<Participant> {
        self.bodies
            .iter()
            .filter(|b| b.finished.is_none())
            .map(|b| b.p.clone())
            .collect()
    }

    /// Advances by `dt`: commanded bodies move toward their command's speed at their
    /// accel / brake limits; uncommanded ones toward their free speed.
    pub fn step(&mut self, ix: &Intersection, dt: Dur, commands: &[Command]) {
        let h = dt.secs();
        for b in self.bodies.iter_mut().filter(|b| b.finished.is_none()) {
            let cmd = commands.iter().find(|c| c.id == b.p.id);
            let (target, brake) = match cmd {
                Some(c) if c.emergency => (c.speed, b.limits.emergency_brake),
                Some(c) => (c.speed, b.limits.brake),
                None => (b.free_speed, b.limits.brake),
            };
            let v0 = b.p.speed;
            let v1 = if target >= v0 {
                (v0 + b.limits.accel * h).min(target)
            } else {
                (v0 - brake * h).max(target).max(0.0)
            };
            b.p.s += 0.5 * (v0 + v1) * h;
            b.p.speed = v1;
            if b.p.s >= ix.paths[b.p.path.0 as usize].line.length() {
                b.finished = Some(self.now + dt);
            }
        }
        self.now = self.now + dt;
    }

    /// Pairs of bodies whose footprints overlap now.
    pub fn collisions(&self, ix: &Intersection) -> Vec<(ParticipantId, ParticipantId)> {
        let boxes: Vec<_> = self
            .bodies
            .iter()
            .filter(|b| b.finished.is_none())
            .map(|b| {
                let (pos, dir) = ix.paths[b.p.path.0 as usize].line.pose_at(b.p.s);
                (&b.p.id, b.footprint.at(pos, dir, 0.0))
            })
            .collect();
        let mut out = Vec::new();
        for i in 0..boxes.len() {
            for j in i + 1..boxes.len() {
                if boxes[i].1.overlaps(&boxes[j].1) {
                    out.push((boxes[i].0.clone(), boxes[j].0.clone()));
                }
            }
        }
        out
    }
}

impl Default for PointMassWorld {
    fn default() -> Self {
        Self::new()
    }
}
