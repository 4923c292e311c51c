//! Where a physical car's mat sits in the intersection the lease table describes: a
//! scenario's `[physical.frame]` (published for the car's agent in
//! `{prefix}/car/{id}/frame`), or `--intersection FILE` of `leaseway agent` (TOML;
//! default: the lab mat, see `hil/lab.toml`). A car reports metres in its mat frame; the lease table and the
//! co-simulation use the intersection frame (centre of the box at the origin, metres of
//! the intersection's scale: the lab's own, or a city's at 10x as in Quanser's QLabs).

use leaseway_core::{
    BlockLayout, Footprint, Intersection, IntersectionSpec, Limits, Policy, Scheduler,
    SchedulerConfig, Vec2,
};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The mat-to-intersection transform.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MatFrame {
    /// The box centre in the mat frame, metres (the paper's code: the box at 1.2..2.0).
    #[serde(default = "lab_centre")]
    pub centre: [f64; 2],
    /// Intersection metres per mat metre (1 in the lab, 10 for a city crossroads).
    #[serde(default = "one")]
    pub scale: f64,
    /// Added after scaling and rotating, intersection metres (lines the mat's lane up
    /// with a city lane).
    #[serde(default)]
    pub offset: [f64; 2],
    /// Rotation, degrees counter-clockwise.
    #[serde(default)]
    pub rotation_deg: f64,
}

fn lab_centre() -> [f64; 2] {
    [1.6, 1.6]
}
fn one() -> f64 {
    1.0
}

impl Default for MatFrame {
    fn default() -> Self {
        MatFrame {
            centre: lab_centre(),
            scale: 1.0,
            offset: [0.0; 2],
            rotation_deg: 0.0,
        }
    }
}

impl MatFrame {
    /// A mat point in the intersection frame.
    pub fn to_ix(&self, p: [f64; 2]) -> Vec2 {
        let local = Vec2::new(p[0] - self.centre[0], p[1] - self.centre[1]) * self.scale;
        local.rotated(self.rotation_deg.to_radians()) + Vec2::new(self.offset[0], self.offset[1])
    }
    /// An intersection point on the mat.
    pub fn to_mat(&self, p: Vec2) -> [f64; 2] {
        let local = (p - Vec2::new(self.offset[0], self.offset[1]))
            .rotated(-self.rotation_deg.to_radians())
            * (1.0 / self.scale);
        [local.x + self.centre[0], local.y + self.centre[1]]
    }
    /// A mat velocity (or any vector) in the intersection frame.
    pub fn vec_to_ix(&self, v: [f64; 2]) -> Vec2 {
        (Vec2::new(v[0], v[1]) * self.scale).rotated(self.rotation_deg.to_radians())
    }
    /// A mat heading (radians) in the intersection frame.
    pub fn heading_to_ix(&self, h: f64) -> f64 {
        h + self.rotation_deg.to_radians()
    }
}

/// Which intersection: the lab's, or a city crossroads.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum IxScale {
    /// The lab mat (`IntersectionSpec::lab`).
    Lab,
    /// A city crossroads (`IntersectionSpec::city`).
    City,
}

/// The `--intersection` file.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct IntersectionFile {
    /// `lab` or `city`.
    #[serde(default = "lab")]
    pub intersection: IxScale,
    /// `lease`, `lease-grid` or `lock`.
    #[serde(default = "lease")]
    pub policy: String,
    /// Grid side for `lease-grid`.
    #[serde(default = "two")]
    pub grid: u16,
    /// The mat's place in it.
    #[serde(default)]
    pub frame: MatFrame,
    /// Scheduler settings that differ from the scale's defaults, as a scenario's
    /// `[scheduler]` (the co-simulation publishes its scenario's with the frame, so a
    /// physical car's agent leases with the same margins as the simulated cars).
    #[serde(default)]
    pub scheduler: SchedulerOverrides,
}

/// `[scheduler]`: the lease scheduler's settings a scenario may change; every one left out
/// keeps the scale's default (`leaseway_core::SchedulerConfig::lab` / `::city`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SchedulerOverrides {
    /// Padding each side of a connected car's window, ms (default 200, the paper's code).
    pub v2v_margin_ms: Option<i64>,
    /// Padding each side of a perceived non-V2V car's window, ms (default 500).
    pub non_v2v_margin_ms: Option<i64>,
    /// Padding each side of a perceived pedestrian's window, ms (default 1000).
    pub pedestrian_margin_ms: Option<i64>,
    /// How long a perceived participant standing still near the zone holds it, ms.
    pub stationary_hold_ms: Option<i64>,
    /// Longest window given to a perceived participant, ms.
    pub max_priority_window_ms: Option<i64>,
    /// Bring a lease forward only if it gains more than this, ms (default 100).
    pub bring_forward_min_gain_ms: Option<i64>,
    /// A perceived participant's window is kept while it covers the new estimate and
    /// exceeds it by at most this, ms (default 100).
    pub priority_tolerance_ms: Option<i64>,
    /// Platoons: a car queued behind a connected car applies for an entry at least this
    /// long after that car's, ms; 0 turns them off (a queued car applies once first in
    /// its lane). Default: off.
    pub platoon_headway_ms: Option<i64>,
    /// The drivers' reaction time behind a car merging ahead of them into their exit
    /// lane, ms: a car is not booked onto its exit so soon after such a car that it would
    /// catch it in the box (`leaseway_core::SchedulerConfig::exit_follow`). 0 turns the
    /// check off. Default: SUMO's 1000 in the city, off on the mat.
    pub exit_follow_tau_ms: Option<i64>,
}

impl SchedulerOverrides {
    /// `cfg` with these applied.
    pub fn apply(&self, mut cfg: leaseway_core::SchedulerConfig) -> leaseway_core::SchedulerConfig {
        use leaseway_core::Dur;
        let set = |d: &mut Dur, v: Option<i64>| {
            if let Some(v) = v {
                *d = Dur::ms(v);
            }
        };
        set(&mut cfg.v2v_margin, self.v2v_margin_ms);
        set(&mut cfg.non_v2v_margin, self.non_v2v_margin_ms);
        set(&mut cfg.pedestrian_margin, self.pedestrian_margin_ms);
        set(&mut cfg.stationary_hold, self.stationary_hold_ms);
        set(&mut cfg.max_priority_window, self.max_priority_window_ms);
        set(&mut cfg.priority_tolerance, self.priority_tolerance_ms);
        set(
            &mut cfg.bring_forward_min_gain,
            self.bring_forward_min_gain_ms,
        );
        if let Some(ms) = self.platoon_headway_ms {
            cfg.platoon_headway = (ms > 0).then_some(Dur::ms(ms));
        }
        match self.exit_follow_tau_ms {
            Some(ms) if ms <= 0 => cfg.exit_follow = None,
            Some(ms) => {
                // On the mat: the lab's SUMO QCars' 1 m minGap at their scale of 10.
                let min_gap = cfg.exit_follow.map_or(0.1, |f| f.min_gap);
                cfg.exit_follow = Some(leaseway_core::Following {
                    tau: Dur::ms(ms),
                    min_gap,
                })
            }
            None => {}
        }
        cfg
    }
}

fn lab() -> IxScale {
    IxScale::Lab
}
fn lease() -> String {
    "lease".into()
}
fn two() -> u16 {
    2
}

impl Default for IntersectionFile {
    fn default() -> Self {
        IntersectionFile {
            intersection: IxScale::Lab,
            policy: lease(),
            grid: 2,
            frame: MatFrame::default(),
            scheduler: Default::default(),
        }
    }
}

/// Why an intersection file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Read {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// It is not valid TOML for an intersection file (the message names line and key).
    #[error("{}: {source}", path.display())]
    Syntax {
        /// The file.
        path: std::path::PathBuf,
        /// What the parser said.
        source: toml::de::Error,
    },
    /// A value is out of range.
    #[error("{0}")]
    Invalid(String),
    /// A value in a named file is out of range.
    #[error("{}: {why}", path.display())]
    InvalidIn {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        why: String,
    },
    /// The scheduler refuses the settings.
    #[error("{0}")]
    Scheduler(#[from] leaseway_core::Error),
}

impl IntersectionFile {
    /// Reads and checks a file; errors name the file and the field.
    pub fn load(path: &Path) -> Result<IntersectionFile, FrameError> {
        let text = std::fs::read_to_string(path).map_err(|source| FrameError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let f: IntersectionFile = toml::from_str(&text).map_err(|source| FrameError::Syntax {
            path: path.to_path_buf(),
            source,
        })?;
        f.check().map_err(|e| FrameError::InvalidIn {
            path: path.to_path_buf(),
            why: e.to_string(),
        })?;
        Ok(f)
    }

    /// Checks the values (positive scale, known policy, finite numbers).
    pub fn check(&self) -> Result<(), FrameError> {
        if !(self.frame.scale.is_finite() && self.frame.scale > 0.0) {
            return Err(FrameError::Invalid(format!(
                "frame.scale must be a positive number, got {}",
                self.frame.scale
            )));
        }
        if !["lease", "lease-grid", "lock"].contains(&self.policy.as_str()) {
            return Err(FrameError::Invalid(format!(
                "policy must be lease, lease-grid or lock, got {:?}",
                self.policy
            )));
        }
        if self.policy == "lease-grid" && !(1..=16).contains(&self.grid) {
            return Err(FrameError::Invalid(format!(
                "grid must be 1..16, got {}",
                self.grid
            )));
        }
        let finite = self
            .frame
            .centre
            .iter()
            .chain(&self.frame.offset)
            .chain([&self.frame.rotation_deg])
            .all(|x| x.is_finite());
        if !finite {
            return Err(FrameError::Invalid(
                "frame.centre, frame.offset and frame.rotation_deg must be finite".into(),
            ));
        }
        Ok(())
    }

    /// The intersection's parameters (what the co-simulation publishes must equal this).
    pub fn spec(&self) -> IntersectionSpec {
        let layout = if self.policy == "lease-grid" {
            BlockLayout::Grid { n: self.grid }
        } else {
            BlockLayout::Single
        };
        match self.intersection {
            IxScale::Lab => IntersectionSpec::lab(layout),
            IxScale::City => IntersectionSpec::city(layout),
        }
    }

    /// The scheduler this car's agent runs: the intersection's rules, with the QCar's
    /// body and limits at the frame's scale (times are the same at every scale);
    /// `v_max`: the car's cruising speed on the mat (default: the paper's 0.3 m/s).
    pub fn scheduler(&self, v_max: Option<f64>) -> Result<Scheduler, FrameError> {
        let ix = Intersection::build(self.spec())?;
        let policy = if self.policy == "lock" {
            Policy::Lock
        } else {
            Policy::Lease
        };
        let mut cfg = self.scheduler.apply(match self.intersection {
            IxScale::Lab => SchedulerConfig::lab(policy),
            IxScale::City => SchedulerConfig::city(policy),
        });
        let k = self.frame.scale;
        let q = Limits::QCAR;
        cfg.limits = Limits {
            v_max: v_max.unwrap_or(q.v_max) * k,
            accel: q.accel * k,
            brake: q.brake * k,
            emergency_brake: q.emergency_brake * k,
        };
        let f = Footprint::QCAR;
        cfg.v2v_footprint = Footprint {
            head: f.head * k,
            tail: f.tail * k,
            width: f.width * k,
        };
        // A physical car is in its zone the moment it is over its line: behind a lossy
        // link it may overshoot its stop point, and must then hold the blocks it is in.
        // (With the city's 5 cm tolerance, 2 of 8 netem-UDP HIL runs counted a step of the
        // car in a block without a lease: a car over its line but within the tolerance is
        // still planning, and its lease there may be one still to come.)
        cfg.line_tolerance = 0.0;
        Ok(Scheduler::new(ix, cfg)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lab_mat_of_the_papers_code_maps_onto_the_lab_intersection() {
        let f = MatFrame::default();
        // The south start pose of the original: x = 1.8 (lane east of the centre line), y = 0.
        let p = f.to_ix([1.8, 0.0]);
        assert!(
            (p.x - 0.2).abs() < 1e-12 && (p.y + 1.6).abs() < 1e-12,
            "{p:?}"
        );
        let back = f.to_mat(p);
        assert!((back[0] - 1.8).abs() < 1e-12 && back[1].abs() < 1e-12);
    }

    #[test]
    fn a_city_frame_scales_rotates_and_offsets() {
        let f = MatFrame {
            centre: [2.25, 2.25],
            scale: 10.0,
            offset: [-0.4, 0.0],
            rotation_deg: 90.0,
        };
        let p = f.to_ix([2.45, 0.25]);
        // (0.2, -2.0) * 10 = (2, -20), rotated 90 deg = (20, 2), offset -> (19.6, 2).
        assert!(
            (p.x - 19.6).abs() < 1e-9 && (p.y - 2.0).abs() < 1e-9,
            "{p:?}"
        );
        let back = f.to_mat(p);
        assert!((back[0] - 2.45).abs() < 1e-9 && (back[1] - 0.25).abs() < 1e-9);
        let v = f.vec_to_ix([0.0, 0.3]);
        assert!((v.x + 3.0).abs() < 1e-9 && v.y.abs() < 1e-9);
    }

    #[test]
    fn bad_files_say_what_is_wrong() {
        let bad = |s: &str| {
            toml::from_str::<IntersectionFile>(s)
                .map_err(|e| e.to_string())
                .and_then(|f| f.check().map(|_| f).map_err(|e| e.to_string()))
        };
        assert!(bad("intersection = \"moon\"")
            .unwrap_err()
            .contains("intersection"));
        assert!(bad("[frame]\nscale = -1")
            .unwrap_err()
            .contains("frame.scale"));
        assert!(bad("policy = \"fcfs\"").unwrap_err().contains("policy"));
        assert!(bad("[frame]\nsacle = 10").unwrap_err().contains("sacle"));
        let ok =
            bad("intersection = \"city\"\npolicy = \"lease-grid\"\ngrid = 4\n[frame]\nscale = 10")
                .unwrap();
        let s = ok.scheduler(None).unwrap();
        assert!((s.config().limits.v_max - 3.0).abs() < 1e-12);
        assert_eq!(ok.spec().name, "city");
        assert_eq!(
            s.config().v2v_margin,
            leaseway_core::Dur::ms(200),
            "the scale's default"
        );
        // A scenario's [scheduler] overrides, as the co-simulation publishes them.
        let f = bad("intersection = \"city\"\n[scheduler]\nv2v_margin_ms = 350").unwrap();
        assert_eq!(
            f.scheduler(None).unwrap().config().v2v_margin,
            leaseway_core::Dur::ms(350)
        );
        // As the run publishes it for the agent (JSON in etcd): the overrides come through.
        let json = serde_json::to_vec(&f).unwrap();
        assert_eq!(
            serde_json::from_slice::<IntersectionFile>(&json).unwrap(),
            f
        );
        assert!(bad("[scheduler]\nv2v_margin = 350")
            .unwrap_err()
            .contains("v2v_margin"));
        let neg = bad("[scheduler]\npedestrian_margin_ms = -5").unwrap();
        assert!(neg.scheduler(None).is_err(), "a negative margin is refused");
    }
}
