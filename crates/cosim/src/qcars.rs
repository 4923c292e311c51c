//! Simulated QCars in a lab-scale run: connected cars whose bodies live in rapier2d
//! (leaseway-qcar) and are mirrored into SUMO each step, while what SUMO moves
//! (other vehicles, persons) and the scenario's obstacles and buildings are mirrored
//! into rapier, so that rapier sees every contact. Each car's agent sees only its
//! odometry, never the ground truth.

pub use crate::spec::QcarSpec;
use crate::world::Shape;
use leaseway_core::{Polyline, Rect, Vec2};
use leaseway_qcar::{calibrate_trim, Lane, Pose, QcarWorld, SimQcar};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};

/// One simulated QCar in `report.json`.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct QcarReport {
    /// The vehicle's id.
    pub id: String,
    /// RMS speed error while a target speed was held (the target unchanged for 0.5 s),
    /// m/s; 0 when it never held one.
    pub speed_rms_error_mps: f64,
    /// Odometry estimate minus ground truth along the path at the end, m.
    pub odometry_drift_m: f64,
    /// Distance it drove, m.
    pub distance_m: f64,
}

#[derive(Default)]
struct Stats {
    held_since: f64,
    last_target: f64,
    sq_err: f64,
    n: u64,
}

/// Every simulated QCar of a run and the rapier world they drive in.
pub struct QcarFleet {
    spec: QcarSpec,
    trim: f64,
    world: QcarWorld,
    lines: BTreeMap<String, Polyline>,
    stats: BTreeMap<String, Stats>,
    done: Vec<QcarReport>,
    seed: u64,
}

impl QcarFleet {
    /// A fleet with the scenario's buildings as static bodies.
    pub fn new(spec: QcarSpec, buildings: &[Rect], seed: u64) -> QcarFleet {
        let trim = if spec.trim {
            calibrate_trim(&spec.params, spec.speed).0
        } else {
            0.0
        };
        let mut world = QcarWorld::new();
        for (i, r) in buildings.iter().enumerate() {
            let c = (r.min + r.max) * 0.5;
            world.add_static_box(
                &format!("building{i}"),
                Pose {
                    x: c.x,
                    y: c.y,
                    heading: 0.0,
                },
                0.5 * (r.max.x - r.min.x),
                0.5 * (r.max.y - r.min.y),
            );
        }
        QcarFleet {
            spec,
            trim,
            world,
            lines: BTreeMap::new(),
            stats: BTreeMap::new(),
            done: Vec::new(),
            seed,
        }
    }

    /// Whether `id` is a QCar now in the physics.
    pub fn has(&self, id: &str) -> bool {
        self.lines.contains_key(id)
    }

    /// A connected car becomes a QCar where SUMO put it: reference point `pos`, heading
    /// `dir`, on `line` (its path through the crossroads, intersection frame).
    /// `ramp`: acceleration and braking limits the car's speed set-point follows (the
    /// run passes the scheduler's acceleration, and no limit on braking: stopping
    /// sooner than planned is always safe, later is not).
    pub fn spawn(
        &mut self,
        id: &str,
        line: &Polyline,
        pos: Vec2,
        dir: Vec2,
        speed: f64,
        ramp: (f64, f64),
    ) {
        let pts: Vec<[f64; 2]> = line.points().iter().map(|p| [p.x, p.y]).collect();
        let s0 = line.project(pos).0;
        let n = self.lines.len() as u64 + self.done.len() as u64;
        let mut car = SimQcar::new(
            id,
            self.spec.params.clone(),
            Lane::new(pts),
            s0,
            self.spec.speed,
            self.seed.wrapping_mul(1000).wrapping_add(n),
        );
        car.trim = self.trim;
        car.target_speed = speed;
        car.ramp = Some(ramp);
        self.world.add_qcar_moving(
            car,
            Pose {
                x: pos.x,
                y: pos.y,
                heading: dir.y.atan2(dir.x),
            },
            speed,
        );
        self.lines.insert(id.to_string(), line.clone());
        self.stats.insert(id.to_string(), Stats::default());
    }

    /// What the car's agent knows of itself: arc length and speed from odometry.
    pub fn estimate(&self, id: &str) -> Option<(f64, f64)> {
        self.world
            .cars()
            .find(|c| c.id == id)
            .map(|c| (c.odometry.s, c.odometry.speed))
    }

    /// The agent's command.
    pub fn command(&mut self, id: &str, speed: f64, emergency: bool) {
        if let Some(c) = self.world.car_mut(id) {
            c.target_speed = speed;
            c.emergency = emergency;
        }
    }

    /// Ground-truth reference point and heading (to mirror into SUMO).
    pub fn pose(&self, id: &str) -> Option<(Vec2, Vec2)> {
        self.world.pose(id).map(|p| {
            (
                Vec2::new(p.x, p.y),
                Vec2::new(p.heading.cos(), p.heading.sin()),
            )
        })
    }

    /// The QCars now in the physics, by id.
    pub fn ids(&self) -> Vec<String> {
        self.lines.keys().cloned().collect()
    }

    /// Mirrors what SUMO moves (and the obstacles present now) into rapier.
    pub fn mirror(&mut self, others: &[Shape]) {
        let keep: BTreeSet<&str> = others.iter().map(|s| s.id.as_str()).collect();
        for name in self.world.kinematic_names() {
            if !keep.contains(name.as_str()) {
                self.world.remove_kinematic(&name);
            }
        }
        for s in others {
            let o = &s.obb;
            let pose = Pose {
                x: o.center.x,
                y: o.center.y,
                heading: o.axis.y.atan2(o.axis.x),
            };
            self.world
                .set_kinematic(&s.id, pose, 2.0 * o.half_len, 2.0 * o.half_width);
        }
    }

    /// Advances the physics by one co-simulation step; returns contacts that began.
    pub fn step(&mut self, dt: f64) -> Vec<(String, String, f64)> {
        let before = self.world.contacts.len();
        self.world.step(dt);
        let t = self.world.time;
        for c in self.world.cars() {
            let Some(st) = self.stats.get_mut(&c.id) else {
                continue;
            };
            if c.target_speed != st.last_target || c.emergency {
                st.last_target = c.target_speed;
                st.held_since = t;
            } else if t - st.held_since >= 0.5 {
                st.sq_err += (c.true_speed - c.target_speed).powi(2);
                st.n += 1;
            }
        }
        self.world.contacts[before..]
            .iter()
            .map(|c| (c.a.clone(), c.b.clone(), c.t))
            .collect()
    }

    /// The car leaves the physics (handed back to SUMO after crossing); its report.
    pub fn release(&mut self, id: &str) {
        if let Some(r) = self.report(id) {
            self.done.push(r);
        }
        self.world.remove_qcar(id);
        self.lines.remove(id);
        self.stats.remove(id);
    }

    fn report(&self, id: &str) -> Option<QcarReport> {
        let c = self.world.cars().find(|c| c.id == id)?;
        let line = self.lines.get(id)?;
        let st = self.stats.get(id)?;
        let (pos, _) = self.pose(id)?;
        Some(QcarReport {
            id: id.to_string(),
            speed_rms_error_mps: if st.n > 0 {
                (st.sq_err / st.n as f64).sqrt()
            } else {
                0.0
            },
            odometry_drift_m: c.odometry.s - line.project(pos).0,
            distance_m: c.true_distance,
        })
    }

    /// Every QCar's report: those released, then those still driving, by id.
    pub fn reports(&self) -> Vec<QcarReport> {
        let mut out = self.done.clone();
        out.extend(self.lines.keys().filter_map(|id| self.report(id)));
        out.sort_by(|a, b| a.id.cmp(&b.id));
        out
    }
}
