//! SUMO in-process through its own C++ library (`libsumocpp.so`, shipped in the eclipse-sumo
//! wheel), no Python in between: every verb is the shim's (see `shim.rs`).

use crate::shim::{Over, ShimSumo};
use leaseway_sumo::{CollisionObs, PersonObs, SumoBackend, SumoError, SumoLaunch, VehicleObs};
use std::path::Path;

/// A running SUMO inside this process through libsumo's C++ API. One per process (libsumo
/// is a singleton).
pub struct LibsumoCppBackend {
    sumo: ShimSumo,
    closed: bool,
}

impl LibsumoCppBackend {
    /// Starts SUMO in this process with the launch's options.
    pub fn start(launch: &SumoLaunch, sumo_home: &Path) -> Result<LibsumoCppBackend, SumoError> {
        launch.check_files()?;
        let sumo = ShimSumo::load(Over::Cpp)?;
        sumo.start(launch, sumo_home)?;
        Ok(LibsumoCppBackend {
            sumo,
            closed: false,
        })
    }
}

impl SumoBackend for LibsumoCppBackend {
    fn name(&self) -> &'static str {
        "libsumo-cpp"
    }
    fn step(&mut self) -> Result<f64, SumoError> {
        self.sumo.step()
    }
    fn vehicles(&mut self) -> Result<Vec<VehicleObs>, SumoError> {
        self.sumo.vehicles()
    }
    fn persons(&mut self) -> Result<Vec<PersonObs>, SumoError> {
        self.sumo.persons()
    }
    fn route(&mut self, vehicle: &str) -> Result<Vec<String>, SumoError> {
        self.sumo.route(vehicle)
    }
    fn add_vehicle(
        &mut self,
        id: &str,
        route: &str,
        vtype: &str,
        depart_lane: &str,
        depart_speed: &str,
    ) -> Result<(), SumoError> {
        self.sumo
            .add_vehicle(id, route, vtype, depart_lane, depart_speed)
    }
    fn set_speed(&mut self, vehicle: &str, speed: f64) -> Result<(), SumoError> {
        self.sumo.set_speed(vehicle, speed)
    }
    fn set_speed_mode(&mut self, vehicle: &str, mode: i32) -> Result<(), SumoError> {
        self.sumo.set_speed_mode(vehicle, mode)
    }
    fn set_lane_change_mode(&mut self, vehicle: &str, mode: i32) -> Result<(), SumoError> {
        self.sumo.set_lane_change_mode(vehicle, mode)
    }
    fn move_to_xy(
        &mut self,
        vehicle: &str,
        edge: &str,
        lane: i32,
        x: f64,
        y: f64,
        angle: f64,
        keep_route: i32,
    ) -> Result<(), SumoError> {
        self.sumo
            .move_to_xy(vehicle, edge, lane, x, y, angle, keep_route)
    }
    fn collisions(&mut self) -> Result<Vec<CollisionObs>, SumoError> {
        self.sumo.collisions()
    }
    fn min_expected(&mut self) -> Result<i32, SumoError> {
        self.sumo.min_expected()
    }
    fn close(&mut self) -> Result<(), SumoError> {
        if std::mem::replace(&mut self.closed, true) {
            return Ok(());
        }
        self.sumo.close()
    }
}

impl Drop for LibsumoCppBackend {
    fn drop(&mut self) {
        let _ = self.close();
    }
}
