//! The verbs leaseway uses on a running SUMO, whichever way it is attached.

use thiserror::Error;

/// Each vehicle's vType, length and width, read once when it is first seen: they do not
/// change while it drives, and read every step they cost a third of the reading. Both
/// backends keep one.
#[derive(Clone, Debug, Default)]
pub struct FixedInfo(rustc_hash::FxHashMap<String, (String, f64, f64)>);

impl FixedInfo {
    /// What is known of `id`.
    pub fn get(&self, id: &str) -> Option<&(String, f64, f64)> {
        self.0.get(id)
    }
    /// Records what `id` is.
    pub fn insert(&mut self, id: &str, info: (String, f64, f64)) {
        self.0.insert(id.to_string(), info);
    }
    /// Forgets the vehicles that are not in `now` (now and then: it costs a pass).
    pub fn forget_gone(&mut self, now: &[VehicleObs]) {
        if self.0.len() > 2 * now.len() + 64 {
            let here: rustc_hash::FxHashSet<&str> = now.iter().map(|v| v.id.as_str()).collect();
            self.0.retain(|k, _| here.contains(k.as_str()));
        }
    }
}

/// A vehicle as SUMO reports it, in network coordinates. `x, y` is the front bumper.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleObs {
    /// Its id.
    pub id: String,
    /// Its vType id.
    pub vtype: String,
    /// Front bumper, network coordinates, metres.
    pub x: f64,
    /// Front bumper, network coordinates, metres.
    pub y: f64,
    /// SUMO's heading: degrees, clockwise from north.
    pub angle: f64,
    /// Speed, m/s.
    pub speed: f64,
    /// Edge (or internal edge `:C_..`) it is on.
    pub road: String,
    /// Lane index on that edge (0 is the rightmost lane, a sidewalk where there is one).
    pub lane: i32,
    /// SUMO's signal bits (`VEH_SIGNAL_*`: bit 0 the right blinker, bit 1 the left).
    pub signals: i32,
    /// Length, metres.
    pub length: f64,
    /// Width, metres.
    pub width: f64,
}

/// A pedestrian as SUMO reports it, in network coordinates (its centre).
#[derive(Clone, Debug, PartialEq)]
pub struct PersonObs {
    /// Its id.
    pub id: String,
    /// Network coordinates, metres.
    pub x: f64,
    /// Network coordinates, metres.
    pub y: f64,
    /// Degrees, clockwise from north.
    pub angle: f64,
    /// Speed, m/s.
    pub speed: f64,
    /// Edge, crossing (`:C_c..`) or walking area it is on.
    pub road: String,
}

/// A collision SUMO detected in the last step.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct CollisionObs {
    /// The vehicle that caused it.
    pub collider: String,
    /// The vehicle or person hit.
    pub victim: String,
    /// SUMO's collision type (`collision`, `frontal`, `junction`, `sharedLane`, ...).
    pub kind: String,
    /// Where.
    pub lane: String,
}

/// What can go wrong talking to SUMO.
#[derive(Debug, Clone, Error)]
pub enum SumoError {
    /// SUMO could not be found or started.
    #[error("SUMO did not start: {0}")]
    Start(String),
    /// SUMO went away (exited, or the TraCI peer closed the socket).
    #[error("SUMO connection lost: {0}")]
    Closed(String),
    /// SUMO answered a command with an error.
    #[error("SUMO refused {command}: {message}")]
    Refused {
        /// The command, e.g. `vehicle.setSpeed(car3)`.
        command: String,
        /// SUMO's message.
        message: String,
    },
    /// The answer did not follow the protocol.
    #[error("TraCI protocol error: {0}")]
    Protocol(String),
}

/// One running SUMO. Same verbs over libsumo and TraCI, so a scenario gives the same
/// result on both (tested).
pub trait SumoBackend {
    /// `libsumo` or `traci`.
    fn name(&self) -> &'static str;
    /// Advances one step; returns the new simulation time, seconds.
    fn step(&mut self) -> Result<f64, SumoError>;
    /// Every vehicle in the network, sorted by id.
    fn vehicles(&mut self) -> Result<Vec<VehicleObs>, SumoError>;
    /// Every pedestrian in the network, sorted by id.
    fn persons(&mut self) -> Result<Vec<PersonObs>, SumoError>;
    /// The edges of a vehicle's route.
    fn route(&mut self, vehicle: &str) -> Result<Vec<String>, SumoError>;
    /// Adds a vehicle on an existing route, departing now.
    fn add_vehicle(
        &mut self,
        id: &str,
        route: &str,
        vtype: &str,
        depart_lane: &str,
        depart_speed: &str,
    ) -> Result<(), SumoError>;
    /// Commands a speed, or hands the speed back to SUMO's model.
    fn set_speed(&mut self, vehicle: &str, speed: Speed) -> Result<(), SumoError>;
    /// SUMO's speed mode bit set (see SUMO's `setSpeedMode`).
    fn set_speed_mode(&mut self, vehicle: &str, mode: i32) -> Result<(), SumoError>;
    /// SUMO's lane change mode bit set (see SUMO's `setLaneChangeMode`).
    fn set_lane_change_mode(&mut self, vehicle: &str, mode: i32) -> Result<(), SumoError>;
    /// Puts a vehicle at network `x, y` with SUMO heading `angle` (an external vehicle:
    /// a physical car, or a rapier body), on `lane` (edge and index) when given, else
    /// wherever SUMO finds it. `keep_route` as in SUMO's `moveToXY`.
    fn move_to_xy(
        &mut self,
        vehicle: &str,
        lane: Option<(&str, i32)>,
        x: f64,
        y: f64,
        angle: f64,
        keep_route: i32,
    ) -> Result<(), SumoError>;
    /// Collisions SUMO detected in the last step.
    fn collisions(&mut self) -> Result<Vec<CollisionObs>, SumoError>;
    /// Vehicles and persons still in the network or yet to depart.
    fn min_expected(&mut self) -> Result<i32, SumoError>;
    /// Ends the simulation (SUMO writes its output files).
    fn close(&mut self) -> Result<(), SumoError>;
}

/// A speed command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Speed {
    /// This speed, m/s.
    Set(f64),
    /// SUMO's own car-following model decides again.
    HandBack,
}

impl Speed {
    /// As SUMO's `setSpeed` takes it (a negative speed hands back).
    pub fn to_sumo(self) -> f64 {
        match self {
            Speed::Set(v) => v,
            Speed::HandBack => -1.0,
        }
    }
}

/// `moveToXY`'s lane as SUMO takes it: an empty edge lets SUMO choose.
pub fn lane_to_sumo(lane: Option<(&str, i32)>) -> (&str, i32) {
    lane.unwrap_or(("", 0))
}

/// SUMO speed mode for a car that follows its leader and its own accel/decel limits but
/// ignores the junction's right of way and lights (bits 0, 1, 2 and 5): a connected car
/// following its lease, or a blind driver.
pub const SPEED_MODE_IGNORE_JUNCTION: i32 = 0b10_0111;
/// As [`SPEED_MODE_IGNORE_JUNCTION`], but braking harder than the vType's `decel`
/// (bit 2 cleared): an emergency stop.
pub const SPEED_MODE_EMERGENCY: i32 = 0b10_0011;
/// SUMO's default (all checks).
pub const SPEED_MODE_DEFAULT: i32 = 0b01_1111;
/// SUMO lane change mode with only strategic changes (those its route needs), none for
/// speed gain, cooperation or keeping right.
pub const LANE_CHANGE_STRATEGIC_ONLY: i32 = 0b00_0000_0001;
