//! SUMO at the edge of leaseway. One trait ([`SumoBackend`]) with the verbs the
//! co-simulation needs, implemented over TraCI here ([`traci::TraciBackend`]) and over
//! libsumo in the `leaseway-libsumo` crate; the launcher ([`launch::SumoLaunch`]) that
//! builds SUMO's command line for both; the frame transforms between SUMO's network
//! and leaseway's intersection frame ([`frames`]); and what leaseway reads from SUMO's
//! files ([`netfile`], [`tripinfo`]).
#![deny(missing_docs)]

pub mod backend;
mod error;
pub mod frames;
pub mod launch;
pub mod netfile;
pub mod traci;
pub mod tripinfo;

pub use backend::{
    lane_to_sumo, CollisionObs, FixedInfo, PersonObs, Speed, SumoBackend, SumoError, VehicleObs,
    LANE_CHANGE_STRATEGIC_ONLY, SPEED_MODE_DEFAULT, SPEED_MODE_EMERGENCY,
    SPEED_MODE_IGNORE_JUNCTION,
};
pub use error::{FileError, Invalid};
pub use frames::Frames;
pub use launch::{find_sumo_home, SumoLaunch};
