//! Fusing what several cars perceive into one participant per real object, so that a
//! non-V2V car seen by three connected cars gets one lease, not three.

use crate::geometry::Vec2;
use crate::lease::{ParticipantId, ParticipantKind};
use serde::{Deserialize, Serialize};

/// One car's report of one tracked object, in the intersection frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// The observing car.
    pub observer: ParticipantId,
    /// The observer's own track id.
    pub track: String,
    /// Car or pedestrian.
    pub kind: ParticipantKind,
    /// Position, metres.
    pub pos: Vec2,
    /// Velocity, m/s.
    pub vel: Vec2,
}

/// A fused object with a stable id.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PerceivedObject {
    /// Stable canonical id (`obj-N`), kept from step to step while the object is matched.
    pub id: ParticipantId,
    /// Car or pedestrian.
    pub kind: ParticipantKind,
    /// Mean of the fused positions.
    pub pos: Vec2,
    /// Mean of the fused velocities.
    pub vel: Vec2,
    /// Who saw it this step.
    pub observers: Vec<ParticipantId>,
}

/// Fuses this step's observations. Each observation joins the nearest object of the
/// same kind within `gate` metres: first the objects of the previous step (by their
/// position advanced by `dt` seconds, so ids stay stable), then objects formed this
/// step. Greedy by distance, ties by id, so the result is deterministic.
/// `next_id` numbers new objects and is advanced.
pub fn fuse_observations(
    obs: &[Observation],
    previous: &[PerceivedObject],
    dt: f64,
    gate: f64,
    next_id: &mut u64,
) -> Vec<PerceivedObject> {
    struct Acc {
        id: ParticipantId,
        kind: ParticipantKind,
        anchor: Vec2,
        sum_pos: Vec2,
        sum_vel: Vec2,
        n: f64,
        observers: Vec<ParticipantId>,
    }
    let mut accs: Vec<Acc> = previous
        .iter()
        .map(|p| Acc {
            id: p.id.clone(),
            kind: p.kind,
            anchor: p.pos + p.vel * dt,
            sum_pos: Vec2::default(),
            sum_vel: Vec2::default(),
            n: 0.0,
            observers: Vec::new(),
        })
        .collect();
    // All (observation, previous object) pairs within the gate, nearest first.
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, o) in obs.iter().enumerate() {
        for (j, a) in accs.iter().enumerate() {
            let d = (o.pos - a.anchor).norm();
            if a.kind == o.kind && d <= gate {
                pairs.push((d, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut assigned = vec![false; obs.len()];
    // An object takes at most one track per observer: two of one car's tracks are two objects.
    for (_, i, j) in pairs {
        if assigned[i] || accs[j].observers.contains(&obs[i].observer) {
            continue;
        }
        assigned[i] = true;
        let a = &mut accs[j];
        a.sum_pos = a.sum_pos + obs[i].pos;
        a.sum_vel = a.sum_vel + obs[i].vel;
        a.n += 1.0;
        a.observers.push(obs[i].observer.clone());
    }
    let matched_prev = accs.len();
    for (i, o) in obs.iter().enumerate() {
        if assigned[i] {
            continue;
        }
        let near = accs[matched_prev..].iter().position(|a| {
            a.kind == o.kind
                && (o.pos - a.anchor).norm() <= gate
                && !a.observers.contains(&o.observer)
        });
        match near {
            Some(k) => {
                let a = &mut accs[matched_prev + k];
                a.sum_pos = a.sum_pos + o.pos;
                a.sum_vel = a.sum_vel + o.vel;
                a.n += 1.0;
                a.observers.push(o.observer.clone());
            }
            None => {
                let id = ParticipantId::from(format!("obj-{next_id}"));
                *next_id += 1;
                accs.push(Acc {
                    id,
                    kind: o.kind,
                    anchor: o.pos,
                    sum_pos: o.pos,
                    sum_vel: o.vel,
                    n: 1.0,
                    observers: vec![o.observer.clone()],
                });
            }
        }
    }
    accs.into_iter()
        .filter(|a| a.n > 0.0)
        .map(|mut a| {
            a.observers.sort();
            PerceivedObject {
                id: a.id,
                kind: a.kind,
                pos: a.sum_pos * (1.0 / a.n),
                vel: a.sum_vel * (1.0 / a.n),
                observers: a.observers,
            }
        })
        .collect()
}
