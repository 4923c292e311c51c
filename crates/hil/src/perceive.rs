//! Live perception for `leaseway agent --frames DIR`: the real detector on the car's own
//! frames while it drives. The car records them (`hil/qcar_agent.py --record DIR`; the
//! agent reads that directory where it runs, on the car or over a mount); each period the
//! agent offers the newest new frame to a detector thread (decoding included) and takes
//! the newest result without waiting. Its tracks join the objects the car reports
//! (published as the car's surroundings, priority participants for its leases).

use leaseway_detector::recording::{load_frame, Follower, RecordedFrame};
use leaseway_detector::{
    Detector, DetectorConfig, DetectorThread, FramePipeline, ThreadCounts, TrackOut,
};
use leaseway_perception::{CameraRig, FusionConfig, TrackerConfig};
use std::path::Path;
use std::time::{Duration, Instant};

/// Tracks from a result this old (wall clock, the agent's side) no longer count: the
/// recording stopped or the detector stalls, and what it saw then is not there now.
const STALE: Duration = Duration::from_secs(1);

/// What live perception did (the agent's report).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct LiveCounts {
    /// Frames offered to the detector, dropped while it was busy, perceived, skipped
    /// (a frame that could not be loaded or used).
    pub detector: ThreadCounts,
    /// Frames the recording had already superseded when the agent polled.
    pub superseded: u64,
    /// Lines of the recording that were not frames.
    pub bad_lines: u64,
    /// Periods that used tracks (a fresh result held).
    pub periods_with_tracks: u64,
    /// Most tracks held at once.
    pub max_tracks: usize,
}

/// The car's live perception.
pub struct LivePerception {
    follower: Follower,
    thread: DetectorThread<RecordedFrame>,
    tracks: Vec<TrackOut>,
    got_at: Option<Instant>,
    counts: LiveCounts,
}

impl LivePerception {
    /// Loads the model (`model`: an ONNX file; None: the project's) and follows `dir`
    /// from its current end.
    pub fn start(
        dir: &Path,
        root: &Path,
        model: Option<&Path>,
        tile: bool,
    ) -> Result<LivePerception, leaseway_detector::DetectError> {
        let mut cfg = DetectorConfig::project(root);
        if let Some(m) = model {
            cfg.model = m.to_path_buf();
        }
        let det = Detector::load(&cfg)?;
        let rig = CameraRig::qcar(1.0);
        let fusion = FusionConfig::nominal(&rig, 1.0);
        let pipeline = FramePipeline::new(det, rig, fusion, TrackerConfig::scaled(1.0), tile);
        let base = dir.to_path_buf();
        let thread =
            DetectorThread::start_with(pipeline, move |f: RecordedFrame| load_frame(&base, &f));
        Ok(LivePerception {
            follower: Follower::new(dir),
            thread,
            tracks: Vec::new(),
            got_at: None,
            counts: LiveCounts::default(),
        })
    }

    /// One period: the newest new frame to the detector, the newest result from it.
    /// Returns the tracks that hold now (mat frame), and problems to log.
    pub fn poll(&mut self) -> (&[TrackOut], Vec<String>) {
        let (frame, mut problems) = self.follower.poll();
        if let Some(f) = frame {
            self.thread.offer(f);
        }
        if let Some(r) = self.thread.take_latest() {
            self.tracks = r.tracks;
            self.got_at = Some(Instant::now());
        }
        if let Some(e) = self.thread.take_error() {
            problems.push(format!("frame skipped: {e}"));
        }
        if self.got_at.is_some_and(|t| t.elapsed() > STALE) {
            self.tracks.clear();
            self.got_at = None;
        }
        if !self.tracks.is_empty() {
            self.counts.periods_with_tracks += 1;
            self.counts.max_tracks = self.counts.max_tracks.max(self.tracks.len());
        }
        (&self.tracks, problems)
    }

    /// Counts so far.
    pub fn counts(&self) -> LiveCounts {
        LiveCounts {
            detector: self.thread.counts(),
            superseded: self.follower.skipped,
            bad_lines: self.follower.bad_lines,
            ..self.counts.clone()
        }
    }
}
