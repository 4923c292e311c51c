//! The specs of a scenario's subsystems, as its file gives them: the simulated QCars'
//! `[qcar]`, the sensors' `[perception]`, each `[[physical]]` car, and the names of
//! approaches and turns. A leaf: the scenario and the subsystems both build on it.

use leaseway_core::{Approach, Turn};
use leaseway_perception::{CameraRig, LidarSpec};
use leaseway_qcar::{QcarParams, SpeedGains};
use serde::Deserialize;

/// A scenario value that is not what leaseway can run, and why (the key and the value).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct Invalid(pub String);

impl From<String> for Invalid {
    fn from(s: String) -> Self {
        Invalid(s)
    }
}

impl From<&str> for Invalid {
    fn from(s: &str) -> Self {
        Invalid(s.to_string())
    }
}

/// `south`... -> the approach.
pub fn side(s: &str) -> Result<Approach, Invalid> {
    match s {
        "south" => Ok(Approach::South),
        "east" => Ok(Approach::East),
        "north" => Ok(Approach::North),
        "west" => Ok(Approach::West),
        _ => Err(format!("\"{s}\" is not one of south, east, north, west").into()),
    }
}

/// `straight`... -> the turn.
pub fn turn(s: &str) -> Result<Turn, Invalid> {
    match s {
        "straight" => Ok(Turn::Straight),
        "left" => Ok(Turn::Left),
        "right" => Ok(Turn::Right),
        _ => Err(format!("\"{s}\" is not one of straight, left, right").into()),
    }
}

/// The `[qcar]` table of a scenario.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QcarSpec {
    /// Connected cars are simulated QCars (default at lab scale); false: SUMO drives them.
    #[serde(default = "yes")]
    pub simulate: bool,
    /// Body, drive train and imperfections (defaults: the paper's table, no imperfections).
    #[serde(default)]
    pub params: QcarParams,
    /// Speed controller gains and mode (`feed-forward` or `feed-forward-pi`).
    #[serde(default)]
    pub speed: SpeedGains,
    /// Calibrate each car's steering trim before the run (as a lab would).
    #[serde(default = "yes")]
    pub trim: bool,
}

fn yes() -> bool {
    true
}

impl Default for QcarSpec {
    fn default() -> Self {
        QcarSpec {
            simulate: true,
            params: QcarParams::default(),
            speed: SpeedGains::default(),
            trim: true,
        }
    }
}

/// Where agents' surroundings come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PerceptionMode {
    /// SUMO's ground truth within range and line of sight.
    #[default]
    Truth,
    /// Simulated lidar + cameras, fusion, tracking.
    Sensors,
}

/// The `[perception]` table of a scenario. Lengths are lab-scale (the QCar's sensors)
/// and multiplied by 10 at city scale.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerceptionSpec {
    /// truth or sensors.
    pub mode: PerceptionMode,
    /// Perception frames per second (the paper: 10).
    pub rate_hz: f64,
    /// The lidar.
    pub lidar: LidarSpec,
    /// Chance a visible object is missed by the detector in a frame.
    pub miss_rate: f64,
    /// Expected false boxes per camera per frame.
    pub false_positive_rate: f64,
    /// Box edge noise, pixels.
    pub pixel_noise: f64,
    /// Error of each camera's true pixel line against the nominal one perception uses:
    /// degrees of bias (an uncalibrated camera).
    pub camera_bias_error_deg: f64,
    /// Whether the non-V2V cars' turn signals are read and taken at their word (with the
    /// ground truth: SUMO's blinkers). A car that announces a turn, or none near the
    /// junction, is then a priority participant on that movement's paths alone. Off by
    /// default: every path a car may take is held (see docs/perception.md for what it
    /// gains and what it costs).
    pub turn_signals: bool,
}

impl Default for PerceptionSpec {
    fn default() -> Self {
        let rig = CameraRig::qcar(1.0);
        PerceptionSpec {
            mode: PerceptionMode::Truth,
            rate_hz: 10.0,
            lidar: LidarSpec::default(),
            miss_rate: rig.miss_rate,
            false_positive_rate: rig.false_positive_rate,
            pixel_noise: rig.pixel_noise,
            camera_bias_error_deg: 0.0,
            turn_signals: false,
        }
    }
}

impl PerceptionSpec {
    /// Refuses values the sensors cannot have.
    pub fn validate(&self, step_s: f64) -> Result<(), Invalid> {
        let unit = |name: &str, x: f64| {
            if (0.0..=1.0).contains(&x) {
                Ok(())
            } else {
                Err(format!("perception.{name} must be in [0, 1], got {x}"))
            }
        };
        unit("miss_rate", self.miss_rate)?;
        unit("lidar.dropout", self.lidar.dropout)?;
        if !(self.false_positive_rate >= 0.0 && self.false_positive_rate.is_finite()) {
            return Err(format!(
                "perception.false_positive_rate must be >= 0, got {}",
                self.false_positive_rate
            )
            .into());
        }
        if !(self.rate_hz > 0.0 && self.rate_hz <= 1.0 / step_s + 1e-9) {
            return Err(format!(
                "perception.rate_hz must be in (0, 1/step_s = {}], got {}",
                1.0 / step_s,
                self.rate_hz
            )
            .into());
        }
        if self.lidar.points < 8
            || !(self.lidar.range_m > self.lidar.min_range_m && self.lidar.min_range_m >= 0.0)
        {
            return Err(format!("perception.lidar: need points >= 8 and range_m > min_range_m >= 0, got {} points, {}..{} m", self.lidar.points, self.lidar.min_range_m, self.lidar.range_m).into());
        }
        if !(self.pixel_noise >= 0.0
            && self.lidar.noise_m >= 0.0
            && self.camera_bias_error_deg.is_finite())
        {
            return Err("perception: noise values must be >= 0".into());
        }
        Ok(())
    }
}

/// A `[[physical]]` entry of a scenario: a car that drives on a real mat (or in the
/// emulator) and joins this run through its agent.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PhysicalSpec {
    /// Its name in the lease table (`leaseway agent --id`).
    pub id: String,
    /// Its approach in SUMO: `south`, `east`, `north`, `west`.
    pub from: String,
    /// `straight`, `left` or `right`.
    #[serde(default = "straight")]
    pub turn: String,
    /// Its SUMO lane (0 = kerb lane).
    #[serde(default)]
    pub lane: u16,
    /// A state older than this means the link is lost, s.
    #[serde(default = "lost_after")]
    pub lost_after_s: f64,
    /// Where its mat sits in this intersection (published for its agent; an agent given
    /// `--intersection` uses its file instead).
    pub frame: Option<leaseway_agent::matframe::MatFrame>,
}

fn straight() -> String {
    "straight".into()
}
fn lost_after() -> f64 {
    1.0
}
