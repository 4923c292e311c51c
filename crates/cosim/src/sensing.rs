//! Perception from simulated sensors (scenario `[perception] mode = "sensors"`): each
//! connected car near the crossroads scans with its lidar and cameras the scene that
//! mirrors SUMO (vehicles, persons, corner buildings), fuses boxes with lidar ranges,
//! tracks, and reports its tracks as its surroundings. Tracks of the same object from
//! several cars are fused into one perceived object (one lease per real object).
//! Connected cars publish where they are, so fusion sets aside the lidar points on their
//! footprints (a box on a connected car finds no range of its own; a pedestrian in front
//! of one is ranged by its own points), and a car track next to one is dropped. Tracking is
//! scored against the truth each frame (what each car could have seen).
//!
//! The default (`mode = "truth"`) hands agents SUMO's ground truth within range and line
//! of sight, so the cost of imperfect perception is one scenario switch away.

pub use crate::spec::{PerceptionMode, PerceptionSpec};
use crate::world::Shape;
use leaseway_agent::{seen_of, Seen};
use leaseway_core::{
    fuse_observations, Intersection, Observation, OrientedBox, ParticipantId, ParticipantKind,
    PerceivedObject, SchedulerConfig, Vec2,
};
use leaseway_perception::fusion::FusionStats;
use leaseway_perception::{
    CameraRig, FusionConfig, ObjectClass, Scene, SceneBody, Sensors, Tracker, TrackerConfig,
    TrackingMetrics, TruthObject,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

/// What perception did over a run (report.json `perception`).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct PerceptionReport {
    /// truth or sensors.
    pub mode: PerceptionMode,
    /// Car-frames perceived (one car, one scan + four camera frames).
    pub car_frames: u64,
    /// Boxes from the cameras.
    pub boxes: usize,
    /// Boxes with no lidar return in their angle range.
    pub boxes_without_range: usize,
    /// Boxes merged into another (adjacent cameras, NMS doubles).
    pub boxes_merged: usize,
    /// Boxes on a connected car (their lidar points all on its published footprint:
    /// dropped, it is a peer, not a priority participant).
    pub boxes_on_connected: usize,
    /// Lidar points rejected as invalid (NaN, negative).
    pub lidar_points_rejected: usize,
    /// Tracking accuracy against ground truth.
    pub tracking: TrackingMetrics,
    /// Mean cost of sensing + fusion + tracking per car-frame, milliseconds (wall clock).
    pub ms_per_car_frame: f64,
}

/// Whether a car approaching the box has another car right ahead of it in its lane.
fn queued(s: &Seen, cars: &[Vec2], half: f64, lane_w: f64, len: f64) -> bool {
    let outside = s.pos.x.abs() > half || s.pos.y.abs() > half;
    if !outside || s.dir.dot(s.pos * -1.0) <= 0.0 {
        return false;
    }
    cars.iter().any(|&c| {
        let rel = c - s.pos;
        let along = rel.dot(s.dir);
        along > 0.3 * len && along < 3.0 * len && rel.dot(s.dir.perp()).abs() < 0.5 * lane_w
    })
}

/// One connected car's sensing state.
struct CarSensors {
    tracker: Tracker,
    next_frame_s: f64,
    /// This car's confirmed tracks (id, class, position, velocity) from its last frame.
    tracks: Vec<(u64, ObjectClass, Vec2, Vec2)>,
}

/// The perception of every connected car in a run.
pub struct Sensing {
    spec: PerceptionSpec,
    sensors: Sensors,
    tracker_cfg: TrackerConfig,
    cars: BTreeMap<String, CarSensors>,
    rng: ChaCha8Rng,
    previous: Vec<PerceivedObject>,
    next_object: u64,
    last_t: f64,
    /// Length multiplier from lab to this scale.
    k: f64,
    gate: f64,
    stats: FusionStats,
    report: PerceptionReport,
    cost_s: f64,
    trace: bool,
    /// Trace lines since the last `take_traces`.
    traced: Vec<String>,
}

/// A car observer this step: id, roof centre, heading.
pub struct Observer<'a> {
    /// Vehicle id.
    pub id: &'a str,
    /// Centre of its footprint (the lidar).
    pub centre: Vec2,
    /// Heading, radians.
    pub heading: f64,
}

impl Sensing {
    /// For a run; `k` = 1 at lab scale, 10 at city scale; `range` is the cameras' range
    /// (the same as ground-truth perception's, so the two modes compare).
    pub fn new(spec: &PerceptionSpec, k: f64, range: f64, seed: u64, trace: bool) -> Sensing {
        let mut rig = CameraRig::qcar(k);
        rig.range_m = range;
        rig.miss_rate = spec.miss_rate;
        rig.false_positive_rate = spec.false_positive_rate;
        rig.pixel_noise = spec.pixel_noise;
        for (i, c) in rig.cameras.iter_mut().enumerate() {
            // Alternate the sign so the error does not cancel out over the rig.
            c.line.bias += if i % 2 == 0 {
                spec.camera_bias_error_deg
            } else {
                -spec.camera_bias_error_deg
            };
        }
        let fusion = FusionConfig::nominal(&rig, k);
        Sensing {
            spec: spec.clone(),
            sensors: Sensors {
                lidar: spec.lidar.scaled(k),
                rig,
                fusion,
            },
            tracker_cfg: TrackerConfig::scaled(k),
            cars: BTreeMap::new(),
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5E45_0125),
            previous: Vec::new(),
            next_object: 1,
            last_t: 0.0,
            k,
            gate: 0.3 * k,
            stats: FusionStats::default(),
            report: PerceptionReport {
                mode: PerceptionMode::Sensors,
                ..Default::default()
            },
            cost_s: 0.0,
            trace,
            traced: Vec::new(),
        }
    }

    /// The scene: every footprint (connected cars too: they occlude and are seen) and the
    /// buildings. Returns it with the index of each body by id.
    pub fn scene(
        shapes: &[Shape],
        buildings: &[leaseway_core::Rect],
        k: f64,
    ) -> (Scene, BTreeMap<String, usize>) {
        let mut bodies: Vec<SceneBody> = shapes
            .iter()
            .map(|s| SceneBody {
                id: s.id.clone(),
                class: Some(if s.person {
                    ObjectClass::Person
                } else {
                    ObjectClass::Car
                }),
                obb: s.obb,
                height: if s.person { 0.17 * k } else { 0.15 * k },
            })
            .collect();
        let index = bodies
            .iter()
            .enumerate()
            .map(|(i, b)| (b.id.clone(), i))
            .collect();
        bodies.extend(
            buildings
                .iter()
                .enumerate()
                .map(|(i, r)| SceneBody::wall(format!("building{i}"), r, 1.0 * k)),
        );
        (Scene { bodies }, index)
    }

    /// One step: each observer whose frame is due scans, fuses and tracks; all tracks are
    /// fused across cars. `connected`: ids of connected cars (their tracks are dropped);
    /// `targets`: ids of the non-V2V cars and persons that perception should find.
    /// Returns the perceived objects (intersection frame, reference points as the
    /// ground-truth path gives them) and, per observer, the indices of those it sees.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        t: f64,
        scene: &Scene,
        index: &BTreeMap<String, usize>,
        observers: &[Observer],
        connected: &BTreeSet<&str>,
        targets: &BTreeSet<&str>,
        ix: &Intersection,
        cfg: &SchedulerConfig,
    ) -> (Vec<Seen>, BTreeMap<String, BTreeSet<usize>>) {
        let started = Instant::now();
        let period = 1.0 / self.spec.rate_hz;
        let live: BTreeSet<&str> = observers.iter().map(|o| o.id).collect();
        self.cars.retain(|id, _| live.contains(id.as_str()));
        // Connected cars' footprints (known from their own states).
        let peers: Vec<OrientedBox> = connected
            .iter()
            .filter_map(|id| index.get(*id))
            .map(|&i| scene.bodies[i].obb)
            .collect();
        for o in observers {
            let car = self
                .cars
                .entry(o.id.to_string())
                .or_insert_with(|| CarSensors {
                    tracker: Tracker::new(self.tracker_cfg.clone()),
                    next_frame_s: t,
                    tracks: Vec::new(),
                });
            if t + 1e-9 < car.next_frame_s {
                continue;
            }
            car.next_frame_s = t + period - 1e-9;
            let skip = index.get(o.id).copied();
            let Ok(frame) = self.sensors.frame(
                scene,
                o.centre,
                o.heading,
                skip,
                &peers,
                &mut self.rng,
                &mut self.stats,
            ) else {
                continue; // an unusable scan: the frame is skipped (counted as no frame)
            };
            self.report.lidar_points_rejected += frame.scan.rejected;
            let meas: Vec<(ObjectClass, Vec2)> =
                frame.objects.iter().map(|x| (x.class, x.pos)).collect();
            car.tracker.update(t, &meas);
            let peer_margin = 0.15 * self.k;
            car.tracks = car
                .tracker
                .confirmed()
                // A track coasting on its prediction for more than two frames is not
                // reported (it is kept, for re-association, until 0.5 s unseen): an object
                // that left view stops holding leases within 0.25 s.
                .filter(|tr| t - tr.seen_s <= 2.5 * period)
                // A car track on or next to a connected car's footprint is that car (a
                // camera that sees only its front or back places it off its centre).
                .filter(|tr| {
                    tr.class != ObjectClass::Car
                        || !peers.iter().any(|p| p.distance_to(tr.pos()) < peer_margin)
                })
                .map(|tr| (tr.id, tr.class, tr.pos(), tr.vel()))
                .collect();
            self.report.car_frames += 1;
            let tracks: Vec<(u64, ObjectClass, Vec2)> =
                car.tracks.iter().map(|x| (x.0, x.1, x.2)).collect();
            self.score_frame(t, o, scene, index, targets, &frame, &tracks);
        }
        let (seen, by) = self.fuse(t, &peers, ix, cfg);
        self.cost_s += started.elapsed().as_secs_f64();
        (seen, by)
    }

    /// The trace lines since the last call (`trace` on).
    pub fn take_traces(&mut self) -> Vec<String> {
        std::mem::take(&mut self.traced)
    }

    /// Scores one car's frame against what it could have seen: targets in camera range in
    /// line of sight (the others only tell a phantom from a track of something hidden).
    #[allow(clippy::too_many_arguments)]
    fn score_frame(
        &mut self,
        t: f64,
        o: &Observer,
        scene: &Scene,
        index: &BTreeMap<String, usize>,
        targets: &BTreeSet<&str>,
        frame: &leaseway_perception::Frame,
        tracks: &[(u64, ObjectClass, Vec2)],
    ) {
        let (z, objs) = (&frame.fan, &frame.objects);
        let gate = self.gate;
        // Score against what this car could have seen: targets in camera range in line
        // of sight. The others only tell a phantom from a track of something hidden.
        let (mut truth, mut hidden) = (Vec::new(), Vec::new());
        for (id, i) in targets
            .iter()
            .filter_map(|id| index.get(*id).map(|&i| (id, i)))
        {
            // In camera range and visible enough for a detection.
            let b = &scene.bodies[i];
            let seeable = (b.obb.center - o.centre).norm() - b.radius() <= self.sensors.rig.range_m
                && z.extent(b)
                    .is_some_and(|(lo, hi)| z.visible(i, lo, hi).0 >= self.sensors.rig.min_visible);
            let g = TruthObject {
                id: id.to_string(),
                class: b.class.expect("targets are objects"),
                pos: b.obb.center,
            };
            if seeable {
                truth.push(g)
            } else {
                hidden.push(g)
            }
        }
        if self.trace {
            let ts: Vec<String> = tracks
                .iter()
                .map(|x| format!("t{}:{:?}({:.2},{:.2})", x.0, x.1, x.2.x, x.2.y))
                .collect();
            let gs: Vec<String> = truth
                .iter()
                .map(|x| format!("{}({:.2},{:.2})", x.id, x.pos.x, x.pos.y))
                .collect();
            let ms: Vec<String> = objs
                .iter()
                .map(|x| {
                    format!(
                        "{:?}({:.2},{:.2})<{}>",
                        x.class,
                        x.pos.x,
                        x.pos.y,
                        x.truth.join("+")
                    )
                })
                .collect();
            self.traced.push(format!(
                "perceive t={t:.1} {} truth [{}] tracks [{}] fused [{}]",
                o.id,
                gs.join(" "),
                ts.join(" "),
                ms.join(" ")
            ));
        }
        self.report
            .tracking
            .add_frame(o.id, &truth, &hidden, tracks, 2.0 * gate);
    }

    /// Every car's tracks fused into one object per real object, as the lease core wants
    /// them (queued cars left out), and which cars saw each.
    fn fuse(
        &mut self,
        t: f64,
        peers: &[OrientedBox],
        ix: &Intersection,
        cfg: &SchedulerConfig,
    ) -> (Vec<Seen>, BTreeMap<String, BTreeSet<usize>>) {
        // One object per real object across cars.
        let obs: Vec<Observation> = self
            .cars
            .iter()
            .flat_map(|(id, c)| {
                c.tracks.iter().map(move |x| Observation {
                    observer: ParticipantId::from(id.clone()),
                    track: x.0.to_string(),
                    kind: if x.1 == ObjectClass::Person {
                        ParticipantKind::Pedestrian
                    } else {
                        ParticipantKind::NonV2v
                    },
                    pos: x.2,
                    vel: x.3,
                })
            })
            .collect();
        let fused = fuse_observations(
            &obs,
            &self.previous,
            t - self.last_t,
            2.0 * self.gate,
            &mut self.next_object,
        );
        self.last_t = t;
        let all: Vec<Seen> = fused.iter().map(|f| seen_of(f, ix, cfg, self.k)).collect();
        // As with the ground truth, a car queued behind another on its approach cannot
        // reach the box first and gets no priority lease yet.
        let cars: Vec<Vec2> = peers
            .iter()
            .map(|b| b.center)
            .chain(
                all.iter()
                    .filter(|s| s.kind == ParticipantKind::NonV2v)
                    .map(|s| s.pos),
            )
            .collect();
        let len = cfg.non_v2v_footprint.head + cfg.non_v2v_footprint.tail;
        let mut seen = Vec::with_capacity(fused.len());
        let mut by: BTreeMap<String, BTreeSet<usize>> = BTreeMap::new();
        for (f, s) in fused.iter().zip(all) {
            if s.kind == ParticipantKind::NonV2v
                && queued(&s, &cars, ix.spec.half(), ix.spec.lane_width, len)
            {
                continue;
            }
            let i = seen.len();
            seen.push(s);
            for ob in &f.observers {
                by.entry(ob.0.to_string()).or_default().insert(i);
            }
        }
        self.previous = fused;
        (seen, by)
    }

    /// The run's perception report.
    pub fn report(&self) -> PerceptionReport {
        let mut r = self.report.clone();
        r.boxes = self.stats.boxes;
        r.boxes_without_range = self.stats.no_range;
        r.boxes_merged = self.stats.merged;
        r.boxes_on_connected = self.stats.on_known;
        r.ms_per_car_frame = if r.car_frames > 0 {
            self.cost_s * 1e3 / r.car_frames as f64
        } else {
            0.0
        };
        r
    }
}
