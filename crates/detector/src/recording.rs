//! Recorded car frames: what a QCar's cameras and lidar gave, frame by frame, so the
//! perception can be run on a real car's data after the drive (`leaseway perceive DIR`),
//! or on a demo recording made here from composited frames (`--make-demo`).
//!
//! Layout: `DIR/frames.jsonl`, one JSON object a line:
//! `{"t": 0.1, "pose": [x, y, heading], "scan": {"start": rad, "step": rad, "ranges": [m, ...]},
//! "cameras": ["000001/front.jpg", "000001/left.jpg", "000001/rear.jpg", "000001/right.jpg"]}`
//! with `t` in seconds, the pose in the mat frame (metres, radians counter-clockwise from
//! +x), the scan's bearings in the same frame (point k at `start + k * step`; 0 = no
//! return) and the camera images (JPEG or PNG, relative to DIR) in the rig's order
//! front, left, rear, right. `hil/qcar_agent.py --record DIR` writes it on the car.

use crate::model::Detector;
use crate::pipeline::{CarFrame, FrameError};
use crate::render::{blank_frame, paste, Sprites};
use leaseway_core::{OrientedBox, Vec2};
use leaseway_perception::{CameraRig, LidarSpec, ObjectClass, Scan, Scene, SceneBody};
use rand::SeedableRng;
use std::io::Write;
use std::path::{Path, PathBuf};

/// One line of `frames.jsonl`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordedFrame {
    /// Seconds.
    pub t: f64,
    /// x, y, heading.
    pub pose: [f64; 3],
    /// The lidar scan.
    pub scan: RecordedScan,
    /// Camera images, relative to the recording's directory.
    pub cameras: Vec<PathBuf>,
}

/// A scan as recorded.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordedScan {
    /// Bearing of point 0, radians.
    pub start: f64,
    /// Between points, radians.
    pub step: f64,
    /// Metres; 0 = no return. `null` (NaN written by a sensor) is kept as NaN and
    /// rejected by the scan's check, counted.
    pub ranges: Vec<Option<f64>>,
}

/// Why a recording cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The index file.
    #[error("{path}: {why}")]
    Io { path: PathBuf, why: String },
    /// A line that is not a frame.
    #[error("{path}:{line}: {why}")]
    Line {
        path: PathBuf,
        line: usize,
        why: String,
    },
}

/// Reads `DIR/frames.jsonl`; blank lines are skipped. Times must not go back.
pub fn read_index(dir: &Path) -> Result<Vec<RecordedFrame>, RecordingError> {
    let path = dir.join("frames.jsonl");
    let text = std::fs::read_to_string(&path).map_err(|e| RecordingError::Io {
        path: path.clone(),
        why: e.to_string(),
    })?;
    let mut out: Vec<RecordedFrame> = Vec::new();
    for (i, l) in text.lines().enumerate() {
        if l.trim().is_empty() {
            continue;
        }
        let err = |why: String| RecordingError::Line {
            path: path.clone(),
            line: i + 1,
            why,
        };
        let f: RecordedFrame = serde_json::from_str(l).map_err(|e| err(e.to_string()))?;
        if !f.t.is_finite() {
            return Err(err(format!("time {} is not finite", f.t)));
        }
        if let Some(prev) = out.last() {
            if f.t < prev.t {
                return Err(err(format!(
                    "time {} goes back (previous frame {})",
                    f.t, prev.t
                )));
            }
        }
        out.push(f);
    }
    if out.is_empty() {
        return Err(RecordingError::Io {
            path,
            why: "no frames".into(),
        });
    }
    Ok(out)
}

/// Loads one frame's images and scan (an image that does not decode is that frame's
/// error; the caller skips the frame and counts it).
pub fn load_frame(dir: &Path, f: &RecordedFrame) -> Result<CarFrame, FrameError> {
    let mut frames = Vec::with_capacity(f.cameras.len());
    for c in &f.cameras {
        frames.push(Detector::read_image(&dir.join(c))?);
    }
    let [x, y, heading] = f.pose;
    let pos = Vec2::new(x, y);
    Ok(CarFrame {
        t: f.t,
        frames,
        scan: Scan {
            origin: pos,
            start: f.scan.start,
            step: f.scan.step,
            ranges: f
                .scan
                .ranges
                .iter()
                .map(|r| r.unwrap_or(f64::NAN))
                .collect(),
            rejected: 0,
        },
        pos,
        heading,
        known: Vec::<OrientedBox>::new(),
    })
}

/// Writes a demo recording into `dir`: a QCar standing at the origin heading +x, a
/// person walking across in front of it from left to right 1 m ahead, a car parked 1.5 m
/// to its left; `n` frames at 10 Hz. Returns where the person was in each frame (the
/// truth to compare the tracks with).
pub fn write_demo(dir: &Path, sprites: &Sprites, n: usize) -> Result<Vec<Vec2>, String> {
    let rig = CameraRig::qcar(1.0);
    let io = |p: &Path, e: &dyn std::fmt::Display| format!("{}: {e}", p.display());
    std::fs::create_dir_all(dir).map_err(|e| io(dir, &e))?;
    let index = dir.join("frames.jsonl");
    let mut out = std::fs::File::create(&index).map_err(|e| io(&index, &e))?;
    let spec = LidarSpec {
        noise_m: 0.005,
        ..LidarSpec::default()
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let (front_cam, _) = rig.pose(0, Vec2::new(0.0, 0.0), 0.0);
    let (left_cam, left_axis) = rig.pose(1, Vec2::new(0.0, 0.0), 0.0);
    let car = left_cam + Vec2::from_heading(left_axis - 10f64.to_radians()) * 1.5;
    let mut truth = Vec::new();
    for k in 0..n {
        let t = k as f64 * 0.1;
        // Walking at 0.3 m/s from 0.6 m left of the axis to the right.
        let person = front_cam + Vec2::new(1.0, 0.6 - 0.3 * t);
        truth.push(person);
        let facing = |p: Vec2, across: f64, deep: f64| OrientedBox {
            center: p,
            axis: p * (1.0 / p.norm()),
            half_len: deep,
            half_width: across,
        };
        let body = |id: &str, class, obb| SceneBody {
            id: id.into(),
            class: Some(class),
            obb,
            height: 0.15,
        };
        let scene = Scene {
            bodies: vec![
                body("person", ObjectClass::Person, facing(person, 0.1, 0.02)),
                body("car", ObjectClass::Car, facing(car, 0.7, 0.1)),
            ],
        };
        let scan = Scan::simulate(&spec, &scene, Vec2::new(0.0, 0.0), 0.0, None, &mut rng);
        let mut frames: Vec<_> = rig.cameras.iter().map(blank_frame).collect();
        let rel = person - front_cam;
        let bearing_cw = -rel.y.atan2(rel.x).to_degrees();
        paste(
            &mut frames[0],
            &rig.cameras[0],
            &sprites.person,
            bearing_cw,
            200,
        );
        paste(&mut frames[1], &rig.cameras[1], &sprites.car, 10.0, 150);
        let sub = format!("{k:06}");
        std::fs::create_dir_all(dir.join(&sub)).map_err(|e| io(dir, &e))?;
        let mut cameras = Vec::new();
        for (c, f) in rig.cameras.iter().zip(&frames) {
            let rel = PathBuf::from(&sub).join(format!("{}.jpg", c.name));
            let p = dir.join(&rel);
            f.save(&p).map_err(|e| io(&p, &e))?;
            cameras.push(rel);
        }
        let line = RecordedFrame {
            t,
            pose: [0.0, 0.0, 0.0],
            scan: RecordedScan {
                start: scan.start,
                step: scan.step,
                ranges: scan.ranges.iter().map(|&r| Some(r)).collect(),
            },
            cameras,
        };
        let json = serde_json::to_string(&line).map_err(|e| e.to_string())?;
        writeln!(out, "{json}").map_err(|e| io(&index, &e))?;
    }
    Ok(truth)
}
