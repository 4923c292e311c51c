//! The rapier2d world: simulated QCars as dynamic bodies, vehicles and persons that
//! SUMO moves as kinematic bodies, buildings and obstacles as static colliders. Every
//! contact between two of them is a collision.

use crate::car::SimQcar;
use nalgebra::{Isometry2, Vector2};
use rapier2d::prelude::*;
use std::collections::{BTreeMap, BTreeSet, HashMap};

/// Physics substep (Quanser's default read rate, 500 Hz).
pub const SUBSTEP_S: f64 = 0.002;

/// A pose in the mat frame: position of the reference point (m) and heading (rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    pub heading: f64,
}

/// Two bodies touching at a time.
#[derive(Clone, Debug, PartialEq)]
pub struct Contact {
    pub a: String,
    pub b: String,
    pub t: f64,
}

struct Physics {
    pipeline: PhysicsPipeline,
    params: IntegrationParameters,
    islands: IslandManager,
    broad: DefaultBroadPhase,
    narrow: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    joints: ImpulseJointSet,
    multibody: MultibodyJointSet,
    ccd: CCDSolver,
}

/// The world. Deterministic: same inputs, same trajectory.
pub struct QcarWorld {
    ph: Physics,
    cars: Vec<(SimQcar, RigidBodyHandle)>,
    kinematic: BTreeMap<String, RigidBodyHandle>,
    statics: BTreeMap<String, ColliderHandle>,
    names: HashMap<ColliderHandle, String>,
    touching: BTreeSet<(String, String)>,
    /// Every contact that began, in order.
    pub contacts: Vec<Contact>,
    /// Simulated seconds.
    pub time: f64,
}

impl Default for QcarWorld {
    fn default() -> Self {
        Self::new()
    }
}

fn iso(p: Pose) -> Isometry2<f32> {
    Isometry2::new(Vector2::new(p.x as f32, p.y as f32), p.heading as f32)
}

impl QcarWorld {
    pub fn new() -> QcarWorld {
        let params = IntegrationParameters {
            dt: SUBSTEP_S as f32,
            ..IntegrationParameters::default()
        };
        QcarWorld {
            ph: Physics {
                pipeline: PhysicsPipeline::new(),
                params,
                islands: IslandManager::new(),
                broad: DefaultBroadPhase::new(),
                narrow: NarrowPhase::new(),
                bodies: RigidBodySet::new(),
                colliders: ColliderSet::new(),
                joints: ImpulseJointSet::new(),
                multibody: MultibodyJointSet::new(),
                ccd: CCDSolver::new(),
            },
            cars: Vec::new(),
            kinematic: BTreeMap::new(),
            statics: BTreeMap::new(),
            names: HashMap::new(),
            touching: BTreeSet::new(),
            contacts: Vec::new(),
            time: 0.0,
        }
    }

    /// Adds a QCar at `pose` (its reference point: head 0.23 m ahead, tail 0.19 m behind),
    /// at rest.
    pub fn add_qcar(&mut self, car: SimQcar, pose: Pose) {
        self.add_qcar_moving(car, pose, 0.0);
    }

    /// Adds a QCar already driving at `speed` (taken over from another simulator): its
    /// drive train starts in the steady state for that speed.
    pub fn add_qcar_moving(&mut self, mut car: SimQcar, pose: Pose, speed: f64) {
        car.set_steady(speed);
        let p = &car.params;
        let vel = Vector2::new(
            (speed * pose.heading.cos()) as f32,
            (speed * pose.heading.sin()) as f32,
        );
        let body = RigidBodyBuilder::dynamic()
            .pose(iso(pose))
            .linvel(vel)
            .linear_damping(0.0)
            .angular_damping(0.0)
            .can_sleep(false)
            .build();
        let h = self.ph.bodies.insert(body);
        let (half_l, half_w) = (p.length_m / 2.0, p.width_m / 2.0);
        let area = p.length_m * p.width_m;
        // The reference point sits 0.02 m behind the box centre (0.23 ahead, 0.19 behind
        // on the paper's 0.425 m body).
        let offset = (0.23 - 0.19) / 2.0 * p.length_m / 0.42;
        let col = ColliderBuilder::cuboid(half_l as f32, half_w as f32)
            .translation(Vector2::new(offset as f32, 0.0))
            .density((p.mass_kg / area) as f32)
            .friction(0.3)
            .active_events(ActiveEvents::COLLISION_EVENTS)
            .build();
        let ch = self
            .ph
            .colliders
            .insert_with_parent(col, h, &mut self.ph.bodies);
        self.names.insert(ch, car.id.clone());
        self.cars.push((car, h));
    }

    /// A static box (a building at a corner, an obstacle that appeared), by name.
    pub fn add_static_box(&mut self, name: &str, pose: Pose, half_length: f64, half_width: f64) {
        self.remove_static(name);
        let col = ColliderBuilder::cuboid(half_length as f32, half_width as f32)
            .position(iso(pose))
            .build();
        let ch = self.ph.colliders.insert(col);
        self.names.insert(ch, name.to_string());
        self.statics.insert(name.to_string(), ch);
    }

    pub fn remove_static(&mut self, name: &str) {
        if let Some(ch) = self.statics.remove(name) {
            self.ph
                .colliders
                .remove(ch, &mut self.ph.islands, &mut self.ph.bodies, true);
            self.names.remove(&ch);
        }
    }

    /// Places (or moves) a body that another simulator drives (a SUMO vehicle or
    /// person): kinematic, so it pushes QCars but is not pushed.
    pub fn set_kinematic(&mut self, name: &str, pose: Pose, length: f64, width: f64) {
        if let Some(h) = self.kinematic.get(name) {
            if let Some(b) = self.ph.bodies.get_mut(*h) {
                b.set_next_kinematic_position(iso(pose));
            }
            return;
        }
        let body = RigidBodyBuilder::kinematic_position_based()
            .pose(iso(pose))
            .build();
        let h = self.ph.bodies.insert(body);
        let col = ColliderBuilder::cuboid((length / 2.0) as f32, (width / 2.0) as f32)
            .active_events(ActiveEvents::COLLISION_EVENTS)
            .build();
        let ch = self
            .ph
            .colliders
            .insert_with_parent(col, h, &mut self.ph.bodies);
        self.names.insert(ch, name.to_string());
        self.kinematic.insert(name.to_string(), h);
    }

    pub fn remove_kinematic(&mut self, name: &str) {
        if let Some(h) = self.kinematic.remove(name) {
            self.remove_body(h);
        }
    }

    /// Takes a QCar out of the world (handed back to another simulator).
    pub fn remove_qcar(&mut self, id: &str) {
        if let Some(i) = self.cars.iter().position(|(c, _)| c.id == id) {
            let (_, h) = self.cars.remove(i);
            self.remove_body(h);
        }
    }

    /// Removes a body with its colliders and their names.
    fn remove_body(&mut self, h: RigidBodyHandle) {
        if let Some(b) = self.ph.bodies.get(h) {
            for ch in b.colliders().to_vec() {
                self.names.remove(&ch);
            }
        }
        self.ph.bodies.remove(
            h,
            &mut self.ph.islands,
            &mut self.ph.colliders,
            &mut self.ph.joints,
            &mut self.ph.multibody,
            true,
        );
    }

    /// Names of the kinematic bodies now in the world.
    pub fn kinematic_names(&self) -> Vec<String> {
        self.kinematic.keys().cloned().collect()
    }

    pub fn cars(&self) -> impl Iterator<Item = &SimQcar> {
        self.cars.iter().map(|(c, _)| c)
    }

    pub fn car_mut(&mut self, id: &str) -> Option<&mut SimQcar> {
        self.cars
            .iter_mut()
            .find(|(c, _)| c.id == id)
            .map(|(c, _)| c)
    }

    /// Ground-truth pose of a QCar (for mirroring into SUMO and for reports).
    pub fn pose(&self, id: &str) -> Option<Pose> {
        let (_, h) = self.cars.iter().find(|(c, _)| c.id == id)?;
        let b = &self.ph.bodies[*h];
        let t = b.translation();
        Some(Pose {
            x: t.x as f64,
            y: t.y as f64,
            heading: b.rotation().angle() as f64,
        })
    }

    /// Advances by `dt` seconds in fixed substeps (rounded to whole substeps).
    pub fn step(&mut self, dt: f64) {
        let n = (dt / SUBSTEP_S).round().max(1.0) as usize;
        for _ in 0..n {
            self.substep();
        }
    }

    fn substep(&mut self) {
        let dt = SUBSTEP_S;
        for (car, h) in &mut self.cars {
            let b = &mut self.ph.bodies[*h];
            let th = b.rotation().angle() as f64;
            let (f, n) = ([th.cos(), th.sin()], [-th.sin(), th.cos()]);
            let lv = b.linvel();
            let (vx, vy) = (lv.x as f64, lv.y as f64);
            let (v_long, v_lat) = (vx * f[0] + vy * f[1], vx * n[0] + vy * n[1]);
            let t = b.translation();
            let half_wb = car.params.wheelbase_m / 2.0;
            let rear = [t.x as f64 - half_wb * f[0], t.y as f64 - half_wb * f[1]];
            car.control(self.time, rear, th);
            let (v, lat, yaw) = car.dynamics(dt, v_long, v_lat);
            let nv = Vector2::new(
                (v * f[0] + lat * n[0]) as f32,
                (v * f[1] + lat * n[1]) as f32,
            );
            b.set_linvel(nv, true);
            b.set_angvel(yaw as f32, true);
        }
        let ph = &mut self.ph;
        ph.pipeline.step(
            &vector![0.0, 0.0],
            &ph.params,
            &mut ph.islands,
            &mut ph.broad,
            &mut ph.narrow,
            &mut ph.bodies,
            &mut ph.colliders,
            &mut ph.joints,
            &mut ph.multibody,
            &mut ph.ccd,
            &(),
            &(),
        );
        self.time += dt;
        let mut now = BTreeSet::new();
        for pair in ph
            .narrow
            .contact_pairs()
            .filter(|p| p.has_any_active_contact)
        {
            let (Some(a), Some(b)) = (
                self.names.get(&pair.collider1),
                self.names.get(&pair.collider2),
            ) else {
                continue;
            };
            let key = if a < b {
                (a.clone(), b.clone())
            } else {
                (b.clone(), a.clone())
            };
            now.insert(key);
        }
        for k in now.difference(&self.touching) {
            self.contacts.push(Contact {
                a: k.0.clone(),
                b: k.1.clone(),
                t: self.time,
            });
        }
        self.touching = now;
    }
}
