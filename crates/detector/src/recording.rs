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
use crate::render::{compose, scene_of, Placed, Sprites};
use leaseway_core::{OrientedBox, Vec2};
use leaseway_perception::{CameraRig, LidarSpec, ObjectClass, Scan};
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

/// Writes one composited frame (see [`crate::render::compose`]) of a car at `pose` among
/// `objects` as frame `k` of the recording in `dir`, appending its line to `index`.
#[allow(clippy::too_many_arguments)]
pub fn write_frame(
    dir: &Path,
    index: &mut std::fs::File,
    k: usize,
    t: f64,
    pose: [f64; 3],
    objects: &[Placed],
    sprites: &Sprites,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> Result<(), RecordingError> {
    let rig = CameraRig::qcar(1.0);
    let io = |p: &Path, e: &dyn std::fmt::Display| RecordingError::Io {
        path: p.to_path_buf(),
        why: e.to_string(),
    };
    let spec = LidarSpec {
        noise_m: 0.005,
        ..LidarSpec::default()
    };
    let pos = Vec2::new(pose[0], pose[1]);
    let scan = Scan::simulate(&spec, &scene_of(objects, pos), pos, pose[2], None, rng);
    let frames = compose(&rig, pos, pose[2], objects, sprites);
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
        pose,
        scan: RecordedScan {
            start: scan.start,
            step: scan.step,
            ranges: scan.ranges.iter().map(|&r| Some(r)).collect(),
        },
        cameras,
    };
    let json = serde_json::to_string(&line).map_err(|e| io(&dir.join("frames.jsonl"), &e))?;
    // One write per line: a reader following the file never sees half a line as whole.
    index
        .write_all(format!("{json}\n").as_bytes())
        .map_err(|e| io(&dir.join("frames.jsonl"), &e))
}

/// Writes a demo recording into `dir`: a QCar standing at the origin heading +x, a
/// person walking across in front of it from left to right 1 m ahead, a car parked 1.5 m
/// to its left; `n` frames at 10 Hz. Returns where the person was in each frame (the
/// truth to compare the tracks with).
pub fn write_demo(dir: &Path, sprites: &Sprites, n: usize) -> Result<Vec<Vec2>, RecordingError> {
    let rig = CameraRig::qcar(1.0);
    let io = |p: &Path, e: &dyn std::fmt::Display| RecordingError::Io {
        path: p.to_path_buf(),
        why: e.to_string(),
    };
    std::fs::create_dir_all(dir).map_err(|e| io(dir, &e))?;
    let path = dir.join("frames.jsonl");
    let mut index = std::fs::File::create(&path).map_err(|e| io(&path, &e))?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let (front_cam, _) = rig.pose(0, Vec2::new(0.0, 0.0), 0.0);
    let (left_cam, left_axis) = rig.pose(1, Vec2::new(0.0, 0.0), 0.0);
    let car = Placed {
        class: ObjectClass::Car,
        pos: left_cam + Vec2::from_heading(left_axis - 10f64.to_radians()) * 1.5,
        across: 0.7,
        deep: 0.1,
    };
    let mut truth = Vec::new();
    for k in 0..n {
        let t = k as f64 * 0.1;
        // Walking at 0.3 m/s from 0.6 m left of the axis to the right.
        let person = Placed {
            class: ObjectClass::Person,
            pos: front_cam + Vec2::new(1.0, 0.6 - 0.3 * t),
            across: 0.1,
            deep: 0.02,
        };
        truth.push(person.pos);
        write_frame(
            dir,
            &mut index,
            k,
            t,
            [0.0, 0.0, 0.0],
            &[person, car],
            sprites,
            &mut rng,
        )?;
    }
    Ok(truth)
}

/// Follows a recording that is being written (on the car, `qcar_agent.py --record`):
/// each [`Follower::poll`] reads the lines added since the last and gives the newest
/// frame; older ones are skipped (counted), as a sensor's stale frames are.
pub struct Follower {
    dir: PathBuf,
    read: u64,
    partial: String,
    /// Frames skipped because a newer one had come.
    pub skipped: u64,
    /// Lines that were not frames.
    pub bad_lines: u64,
    line_no: usize,
}

impl Follower {
    /// Follows `dir/frames.jsonl` from its current end (frames already there are old).
    pub fn new(dir: &Path) -> Follower {
        let old = std::fs::read(dir.join("frames.jsonl")).unwrap_or_default();
        // (Lines after the last newline are a frame being written: read them next time.)
        let end = old.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        Follower {
            dir: dir.to_path_buf(),
            read: end as u64,
            partial: String::new(),
            skipped: 0,
            bad_lines: 0,
            line_no: old[..end].iter().filter(|&&b| b == b'\n').count(),
        }
    }

    /// The directory followed.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The newest complete frame added since the last poll, if any, and the lines that
    /// were not frames (file:line: why). A missing file is no frame yet.
    pub fn poll(&mut self) -> (Option<RecordedFrame>, Vec<String>) {
        use std::io::{Read, Seek, SeekFrom};
        let path = self.dir.join("frames.jsonl");
        let mut errors = Vec::new();
        let Ok(mut f) = std::fs::File::open(&path) else {
            return (None, errors);
        };
        let len = f.metadata().map_or(0, |m| m.len());
        if len < self.read {
            // Truncated or replaced: a new recording, from its start.
            self.read = 0;
            self.line_no = 0;
            self.partial.clear();
        }
        let mut buf = Vec::new();
        if f.seek(SeekFrom::Start(self.read)).is_err() || f.read_to_end(&mut buf).is_err() {
            return (None, errors);
        }
        self.read += buf.len() as u64;
        self.partial.push_str(&String::from_utf8_lossy(&buf));
        let mut newest = None;
        while let Some(nl) = self.partial.find('\n') {
            let line: String = self.partial.drain(..=nl).collect();
            self.line_no += 1;
            if line.trim().is_empty() {
                continue;
            }
            match serde_json::from_str::<RecordedFrame>(&line) {
                Ok(fr) => {
                    if newest.replace(fr).is_some() {
                        self.skipped += 1;
                    }
                }
                Err(e) => {
                    self.bad_lines += 1;
                    errors.push(format!("{}:{}: {e}", path.display(), self.line_no));
                }
            }
        }
        (newest, errors)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(t: f64) -> String {
        let f = RecordedFrame {
            t,
            pose: [0.0, 0.0, 0.0],
            scan: RecordedScan {
                start: 0.0,
                step: 0.1,
                ranges: vec![Some(1.0), None],
            },
            cameras: vec![PathBuf::from("000000/front.jpg")],
        };
        serde_json::to_string(&f).unwrap() + "\n"
    }

    #[test]
    fn a_follower_gives_the_newest_whole_frame_and_counts_what_it_skips() {
        let dir = std::env::temp_dir().join(format!("leaseway-follow-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("frames.jsonl");
        // What is there when it starts is old; a missing file is no frame yet.
        let mut fl = Follower::new(&dir);
        assert_eq!(fl.poll().0, None);
        std::fs::write(&path, line(0.0)).unwrap();
        let mut fl = Follower::new(&dir);
        assert_eq!(fl.poll().0, None);
        // Two new lines and half of a third: the second, one skipped; then the third once whole.
        let (l1, l2, l3) = (line(0.1), line(0.2), line(0.3));
        let (a, b) = l3.split_at(20);
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .unwrap();
        write!(f, "{l1}{l2}{a}").unwrap();
        let (got, errs) = fl.poll();
        assert_eq!(got.map(|x| x.t), Some(0.2));
        assert!(errs.is_empty());
        assert_eq!(fl.skipped, 1);
        writeln!(f, "{b}not json").unwrap();
        let (got, errs) = fl.poll();
        assert_eq!(got.map(|x| x.t), Some(0.3));
        assert_eq!(errs.len(), 1);
        assert!(errs[0].contains("frames.jsonl:5:"), "{errs:?}");
        // A new recording (the file replaced by a shorter one): read from its start.
        std::fs::write(&path, line(9.0)).unwrap();
        assert_eq!(fl.poll().0.map(|x| x.t), Some(9.0));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_bad_index_names_the_file_and_line() {
        let dir = std::env::temp_dir().join(format!("leaseway-index-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("frames.jsonl"),
            format!("{}\n{}", line(1.0), line(0.5)),
        )
        .unwrap();
        let e = read_index(&dir).unwrap_err().to_string();
        assert!(e.contains("frames.jsonl:3: time 0.5 goes back"), "{e}");
        std::fs::write(dir.join("frames.jsonl"), "").unwrap();
        assert!(read_index(&dir)
            .unwrap_err()
            .to_string()
            .contains("no frames"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
