//! Multi-object tracking: a constant-velocity Kalman filter per object (state x, y, vx,
//! vy), gated greedy association by distance (nearest pairs first, deterministic), track
//! birth, confirmation after `min_hits` updates, deletion when unseen for `max_age_s`
//! (the paper's code: 0.5 s).

use crate::scene::ObjectClass;
use leaseway_core::Vec2;
use nalgebra::{Matrix2, Matrix2x4, Matrix4, Vector2, Vector4};

/// Tracker parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackerConfig {
    /// Association gate, metres.
    pub gate_m: f64,
    /// Process noise: acceleration standard deviation, m/s^2.
    pub accel_sd: f64,
    /// Measurement noise standard deviation, metres.
    pub meas_sd: f64,
    /// A track unseen this long is deleted, seconds.
    pub max_age_s: f64,
    /// Updates before a track is reported.
    pub min_hits: u32,
}

impl TrackerConfig {
    /// Lab-scale defaults, lengths x `k`.
    pub fn scaled(k: f64) -> TrackerConfig {
        TrackerConfig {
            gate_m: 0.25 * k,
            accel_sd: 0.5 * k,
            // What fusion's positions actually scatter by (RMSE 0.11 m in the lab, 1.2 m at
            // city scale). At 0.03 the filter followed every jitter: noisy velocities made
            // noisy priority windows (city-60 with sensors, seeds 1-8: 631 arrivals against
            // 737 at 0.1, same collisions, a fifth fewer ID switches).
            meas_sd: 0.1 * k,
            max_age_s: 0.5,
            min_hits: 2,
        }
    }
}

/// One track.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// Id, unique within its tracker.
    pub id: u64,
    /// Class.
    pub class: ObjectClass,
    /// State (x, y, vx, vy).
    pub x: Vector4<f64>,
    /// Covariance.
    pub p: Matrix4<f64>,
    /// Updates so far.
    pub hits: u32,
    /// Time of the last update (and of the state), seconds.
    pub seen_s: f64,
    /// Time the state was predicted to.
    pub t_s: f64,
}

impl Track {
    /// Position.
    pub fn pos(&self) -> Vec2 {
        Vec2::new(self.x[0], self.x[1])
    }
    /// Velocity.
    pub fn vel(&self) -> Vec2 {
        Vec2::new(self.x[2], self.x[3])
    }
}

/// The tracks of one car.
#[derive(Clone, Debug)]
pub struct Tracker {
    /// Parameters.
    pub cfg: TrackerConfig,
    /// Live tracks.
    pub tracks: Vec<Track>,
    next: u64,
}

impl Tracker {
    /// An empty tracker.
    pub fn new(cfg: TrackerConfig) -> Tracker {
        Tracker {
            cfg,
            tracks: Vec::new(),
            next: 1,
        }
    }

    fn predict(&mut self, t: f64) {
        let q = self.cfg.accel_sd * self.cfg.accel_sd;
        for tr in &mut self.tracks {
            let dt = t - tr.t_s;
            if dt <= 0.0 {
                continue;
            }
            let f = Matrix4::new(
                1.0, 0.0, dt, 0.0, 0.0, 1.0, 0.0, dt, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
            );
            let (d2, d3, d4) = (dt * dt, dt * dt * dt / 2.0, dt * dt * dt * dt / 4.0);
            let qm = Matrix4::new(
                d4, 0.0, d3, 0.0, 0.0, d4, 0.0, d3, d3, 0.0, d2, 0.0, 0.0, d3, 0.0, d2,
            ) * q;
            tr.x = f * tr.x;
            tr.p = f * tr.p * f.transpose() + qm;
            tr.t_s = t;
        }
    }

    /// One frame of measurements `(class, position)` at time `t`: predict, associate,
    /// update, birth, delete. Returns the number of new tracks.
    pub fn update(&mut self, t: f64, meas: &[(ObjectClass, Vec2)]) -> usize {
        self.predict(t);
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (j, (c, z)) in meas.iter().enumerate() {
            for (i, tr) in self.tracks.iter().enumerate() {
                let d = (tr.pos() - *z).norm();
                if tr.class == *c && d <= self.cfg.gate_m {
                    pairs.push((d, i, j));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let (mut used_t, mut used_m) = (vec![false; self.tracks.len()], vec![false; meas.len()]);
        let h = Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        let r = Matrix2::identity() * (self.cfg.meas_sd * self.cfg.meas_sd);
        for (_, i, j) in pairs {
            if used_t[i] || used_m[j] {
                continue;
            }
            used_t[i] = true;
            used_m[j] = true;
            let tr = &mut self.tracks[i];
            let z = Vector2::new(meas[j].1.x, meas[j].1.y);
            let s = h * tr.p * h.transpose() + r;
            let Some(si) = s.try_inverse() else { continue };
            let k = tr.p * h.transpose() * si;
            tr.x += k * (z - h * tr.x);
            tr.p = (Matrix4::identity() - k * h) * tr.p;
            tr.hits += 1;
            tr.seen_s = t;
        }
        let mut born = 0;
        for (j, (c, z)) in meas.iter().enumerate() {
            if used_m[j] {
                continue;
            }
            let (pv, vv) = (
                self.cfg.meas_sd * self.cfg.meas_sd,
                (2.0 * self.cfg.gate_m).powi(2),
            );
            self.tracks.push(Track {
                id: self.next,
                class: *c,
                x: Vector4::new(z.x, z.y, 0.0, 0.0),
                p: Matrix4::from_diagonal(&Vector4::new(pv, pv, vv, vv)),
                hits: 1,
                seen_s: t,
                t_s: t,
            });
            self.next += 1;
            born += 1;
        }
        let max_age = self.cfg.max_age_s;
        self.tracks.retain(|tr| t - tr.seen_s <= max_age + 1e-9);
        born
    }

    /// Tracks confirmed (at least `min_hits` updates).
    pub fn confirmed(&self) -> impl Iterator<Item = &Track> {
        self.tracks.iter().filter(|t| t.hits >= self.cfg.min_hits)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_moving_object_is_tracked_with_its_velocity_and_dropped_after_half_a_second_unseen() {
        let mut tr = Tracker::new(TrackerConfig::scaled(1.0));
        for k in 0..20 {
            let t = k as f64 * 0.1;
            // 0.3 m/s along x, with a little alternating measurement error.
            let z = Vec2::new(0.3 * t + if k % 2 == 0 { 0.01 } else { -0.01 }, 1.0);
            tr.update(t, &[(ObjectClass::Car, z)]);
        }
        let t: Vec<&Track> = tr.confirmed().collect();
        assert_eq!(t.len(), 1);
        assert!(
            (t[0].vel().x - 0.3).abs() < 0.05 && t[0].vel().y.abs() < 0.02,
            "{:?}",
            t[0].vel()
        );
        assert!((t[0].pos().x - 0.3 * 1.9).abs() < 0.02);
        let id = t[0].id;
        tr.update(2.3, &[]);
        assert_eq!(tr.tracks.len(), 1, "unseen 0.4 s: kept");
        tr.update(2.5, &[]);
        assert!(tr.tracks.is_empty(), "unseen 0.6 s: deleted");
        tr.update(2.6, &[(ObjectClass::Car, Vec2::new(0.0, 0.0))]);
        assert!(tr.tracks[0].id > id, "a new object gets a new id");
    }

    #[test]
    fn two_objects_keep_their_ids_and_classes_do_not_mix() {
        let mut tr = Tracker::new(TrackerConfig::scaled(1.0));
        for k in 0..10 {
            let t = k as f64 * 0.1;
            tr.update(
                t,
                &[
                    (ObjectClass::Person, Vec2::new(1.0, 0.1 * t)),
                    (ObjectClass::Car, Vec2::new(1.05, 0.0)),
                ],
            );
        }
        assert_eq!(tr.tracks.len(), 2);
        assert_eq!(tr.tracks.iter().map(|t| t.id).collect::<Vec<_>>(), [1, 2]);
    }
}
