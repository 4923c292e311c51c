//! A car's perception on real frames (the paper's section 4.2, end to end): the four
//! camera frames tiled into one image, one inference, boxes back to each camera, COCO
//! classes to car / person, then the same pixel -> angle -> lidar fusion and Kalman
//! tracking the simulated sensors feed ([`leaseway_perception`]).
//!
//! [`DetectorThread`] runs it beside the sensor loop, as the paper argues: the sensor side
//! offers each frame through a one-slot mailbox and never waits; a frame that arrives
//! while the model is busy replaces the one waiting (counted as dropped); the newest
//! result is read without waiting. A slow detector lowers the perception rate, it never
//! stalls the control loop.

use crate::model::{DetectError, Detector};
use crate::tile::{tile_frames, untile};
use image::RgbImage;
use leaseway_core::{OrientedBox, Vec2};
use leaseway_perception::fusion::FusionStats;
use leaseway_perception::pipeline::Mailbox;
use leaseway_perception::{
    fuse, CameraDetection, CameraRig, FusedObject, FusionConfig, ObjectClass, Scan, ScanError,
    Tracker, TrackerConfig,
};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

/// The perception class of a COCO name: what the scheduler gives way to. Anything else
/// the model finds (a dog, a bicycle on its own) is not a participant.
pub fn class_of(name: &str) -> Option<ObjectClass> {
    match name {
        "car" | "truck" | "bus" | "motorbike" | "motorcycle" => Some(ObjectClass::Car),
        "person" => Some(ObjectClass::Person),
        _ => None,
    }
}

/// One perception frame of a car: its four camera frames (the rig's order: front, left,
/// rear, right), its lidar scan and where it was, all at time `t`.
#[derive(Clone, Debug)]
pub struct CarFrame {
    /// Time of the frame, seconds (the intersection's clock, not the wall clock).
    pub t: f64,
    /// Camera frames, one per camera of the rig, in its order.
    pub frames: Vec<RgbImage>,
    /// The lidar scan (world frame).
    pub scan: Scan,
    /// The car's position (its lidar).
    pub pos: Vec2,
    /// Its heading, radians.
    pub heading: f64,
    /// Footprints of cars that publish their own state (their boxes find no range).
    pub known: Vec<OrientedBox>,
}

/// A confirmed track after a frame.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TrackOut {
    /// Track id (unique within the pipeline).
    pub id: u64,
    /// car or person.
    pub class: ObjectClass,
    /// Position, world frame.
    pub pos: [f64; 2],
    /// Velocity.
    pub vel: [f64; 2],
}

/// What one frame gave.
#[derive(Clone, Debug)]
pub struct FrameResult {
    /// The frame's time.
    pub t: f64,
    /// The model's boxes that are cars or persons, per camera.
    pub detections: Vec<CameraDetection>,
    /// Boxes of other classes (not participants).
    pub ignored: usize,
    /// Fused, positioned objects.
    pub objects: Vec<FusedObject>,
    /// Confirmed tracks.
    pub tracks: Vec<TrackOut>,
    /// What fusion did.
    pub stats: FusionStats,
    /// Lidar points rejected (NaN, infinite, negative).
    pub lidar_rejected: usize,
    /// Inference time (tiling, letterbox, model, decode), wall-clock milliseconds: for
    /// the report, never for a decision.
    pub inference_ms: f64,
}

/// Why a frame could not be perceived (the frame is skipped; the pipeline goes on).
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    /// Wrong number or size of camera frames.
    #[error("camera frames: {0}")]
    Frames(String),
    /// A scan that cannot be used.
    #[error("lidar scan: {0}")]
    Scan(#[from] ScanError),
    /// A pose that is not finite.
    #[error("car pose ({0}, {1}, heading {2}) is not finite")]
    Pose(f64, f64, f64),
    /// The model failed.
    #[error("{0}")]
    Detect(#[from] DetectError),
}

/// The real-frame pipeline of one car.
pub struct FramePipeline {
    detector: Detector,
    rig: CameraRig,
    fusion: FusionConfig,
    tracker: Tracker,
    /// One tiled inference for the four frames (the paper), or one per frame (four times
    /// the cost, objects seen at twice the resolution).
    pub tile: bool,
}

impl FramePipeline {
    /// A pipeline for a car with `rig`'s cameras, believing `fusion`'s pixel lines.
    pub fn new(
        detector: Detector,
        rig: CameraRig,
        fusion: FusionConfig,
        tracker: TrackerConfig,
        tile: bool,
    ) -> FramePipeline {
        FramePipeline {
            detector,
            rig,
            fusion,
            tracker: Tracker::new(tracker),
            tile,
        }
    }

    /// The model's car and person boxes in each camera's pixels, and how many boxes of
    /// other classes it found.
    pub fn detect(
        &mut self,
        frames: &[RgbImage],
    ) -> Result<(Vec<CameraDetection>, usize), FrameError> {
        let n = self.rig.cameras.len();
        if frames.len() != n {
            return Err(FrameError::Frames(format!(
                "{} frames for a rig of {n} cameras",
                frames.len()
            )));
        }
        for (i, (f, c)) in frames.iter().zip(&self.rig.cameras).enumerate() {
            if f.dimensions() != (c.width, c.height) {
                return Err(FrameError::Frames(format!(
                    "frame {i} ({}) is {}x{}, the camera's is {}x{}",
                    c.name,
                    f.width(),
                    f.height(),
                    c.width,
                    c.height
                )));
            }
        }
        let mut raw = Vec::new();
        if self.tile && n <= 4 {
            let tiled = tile_frames(frames).map_err(|e| FrameError::Frames(e.to_string()))?;
            let (w, h) = (frames[0].width() as f32, frames[0].height() as f32);
            for d in untile(self.detector.detect(&tiled)?, w, h, n) {
                raw.push((d.camera, d.det));
            }
        } else {
            for (i, f) in frames.iter().enumerate() {
                raw.extend(self.detector.detect(f)?.into_iter().map(|d| (i, d)));
            }
        }
        let mut ignored = 0;
        let dets = raw
            .into_iter()
            .filter_map(|(camera, d)| {
                let Some(class) = class_of(&d.name) else {
                    ignored += 1;
                    return None;
                };
                Some(CameraDetection {
                    camera,
                    class,
                    score: d.score as f64,
                    bbox: d.bbox.map(|x| x as f64),
                    truth: None,
                })
            })
            .collect();
        Ok((dets, ignored))
    }

    /// One frame: detect, fuse with the scan, track.
    pub fn frame(&mut self, f: CarFrame) -> Result<FrameResult, FrameError> {
        if !(f.pos.x.is_finite() && f.pos.y.is_finite() && f.heading.is_finite()) {
            return Err(FrameError::Pose(f.pos.x, f.pos.y, f.heading));
        }
        let mut scan = f.scan;
        scan.sanitize()?;
        let started = Instant::now();
        let (detections, ignored) = self.detect(&f.frames)?;
        let inference_ms = started.elapsed().as_secs_f64() * 1e3;
        let mut stats = FusionStats::default();
        let objects = fuse(
            &detections,
            &scan,
            &self.rig,
            f.pos,
            f.heading,
            &f.known,
            &self.fusion,
            &mut stats,
        );
        let meas: Vec<(ObjectClass, Vec2)> = objects.iter().map(|o| (o.class, o.pos)).collect();
        self.tracker.update(f.t, &meas);
        let tracks = self
            .tracker
            .confirmed()
            .map(|tr| TrackOut {
                id: tr.id,
                class: tr.class,
                pos: [tr.pos().x, tr.pos().y],
                vel: [tr.vel().x, tr.vel().y],
            })
            .collect();
        Ok(FrameResult {
            t: f.t,
            detections,
            ignored,
            objects,
            tracks,
            stats,
            lidar_rejected: scan.rejected,
            inference_ms,
        })
    }
}

/// Counts of a [`DetectorThread`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct ThreadCounts {
    /// Frames offered by the sensor side.
    pub offered: u64,
    /// Frames replaced before the detector took them.
    pub dropped: u64,
    /// Frames perceived.
    pub perceived: u64,
    /// Frames skipped for bad input (counted, logged once each by the caller).
    pub failed: u64,
}

struct Shared {
    latest: Option<FrameResult>,
    last_error: Option<String>,
    perceived: u64,
    failed: u64,
}

/// The pipeline on a thread of its own, fed through a one-slot mailbox with what
/// `prepare` turns into a [`CarFrame`] on that thread (a recorded frame's images are
/// decoded there, not on the sensor side).
pub struct DetectorThread<T: Send + 'static = CarFrame> {
    mailbox: Mailbox<T>,
    shared: Arc<Mutex<Shared>>,
    worker: Option<JoinHandle<()>>,
}

impl DetectorThread<CarFrame> {
    /// Starts the worker on car frames.
    pub fn start(pipeline: FramePipeline) -> DetectorThread<CarFrame> {
        DetectorThread::start_with(pipeline, Ok)
    }
}

impl<T: Send + 'static> DetectorThread<T> {
    /// Starts the worker; each frame taken goes through `prepare`, then the pipeline.
    pub fn start_with<P>(mut pipeline: FramePipeline, mut prepare: P) -> DetectorThread<T>
    where
        P: FnMut(T) -> Result<CarFrame, FrameError> + Send + 'static,
    {
        let mailbox = Mailbox::new();
        let shared = Arc::new(Mutex::new(Shared {
            latest: None,
            last_error: None,
            perceived: 0,
            failed: 0,
        }));
        let out = shared.clone();
        let worker = mailbox.spawn_worker(move |f: T| {
            let r = prepare(f).and_then(|f| pipeline.frame(f));
            let mut s = out.lock().unwrap_or_else(|p| p.into_inner());
            match r {
                Ok(r) => {
                    s.perceived += 1;
                    s.latest = Some(r);
                }
                Err(e) => {
                    s.failed += 1;
                    s.last_error = Some(e.to_string());
                }
            }
        });
        DetectorThread {
            mailbox,
            shared,
            worker: Some(worker),
        }
    }

    /// Offers a frame; never waits for the detector.
    pub fn offer(&self, f: T) {
        self.mailbox.offer(f);
    }

    /// The newest result, if one came since the last call; never waits.
    pub fn take_latest(&self) -> Option<FrameResult> {
        self.shared
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .latest
            .take()
    }

    /// The last frame that could not be perceived, and why (taken).
    pub fn take_error(&self) -> Option<String> {
        self.shared
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .last_error
            .take()
    }

    /// Counts so far.
    pub fn counts(&self) -> ThreadCounts {
        let (offered, dropped) = self.mailbox.counts();
        let s = self.shared.lock().unwrap_or_else(|p| p.into_inner());
        ThreadCounts {
            offered,
            dropped,
            perceived: s.perceived,
            failed: s.failed,
        }
    }

    /// Lets the detector finish the frame waiting (if any) and stops it: the counts, and
    /// the newest result not yet taken.
    pub fn finish(mut self) -> (ThreadCounts, Option<FrameResult>) {
        self.mailbox.close();
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
        (self.counts(), self.take_latest())
    }
}

impl<T: Send + 'static> Drop for DetectorThread<T> {
    fn drop(&mut self) {
        self.mailbox.close();
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coco_vehicles_are_cars_people_are_persons_and_the_rest_is_not_a_participant() {
        for n in ["car", "truck", "bus", "motorbike"] {
            assert_eq!(class_of(n), Some(ObjectClass::Car), "{n}");
        }
        assert_eq!(class_of("person"), Some(ObjectClass::Person));
        for n in ["dog", "bicycle", "traffic light", ""] {
            assert_eq!(class_of(n), None, "{n}");
        }
    }
}
