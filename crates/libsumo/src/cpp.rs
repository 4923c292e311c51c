//! SUMO in-process through its own C++ library (`libsumocpp.so`, shipped in the eclipse-sumo
//! wheel), no Python in between: every verb is the shim's (see `shim.rs`).

use crate::shim::{self, Over, ShimSumo};
use leaseway_sumo::{
    CollisionObs, PersonObs, Speed, SumoBackend, SumoError, SumoLaunch, VehicleObs,
};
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
    shim::shim_verbs!(sumo);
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
