//! The per-car lease agent, shared by every connected car: a simulated one in the
//! co-simulation and a physical one behind `leaseway agent`. Pure (no I/O, no clock, no
//! environment): the car's edge feeds it and carries out what it returns. Beside it, what
//! both edges need of the car's world: perceived objects as priority participants, the
//! mat frame a physical car reports in, the names of a lost car's stand-in, percentiles.
#![deny(missing_docs)]
// `!(x > 0.0)` is how the checks here reject NaN as well as non-positive values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod agent;
pub mod matframe;
mod perceived;
mod stand_in;
pub mod stats;

pub use agent::{
    approach_of, path_for, Fix, LeaseAgent, Next, Perceived, Period, Ready, SpeedCommand,
};
pub use matframe::{FrameError, IntersectionFile, IxScale, MatFrame, SchedulerOverrides};
pub use perceived::{participants, seen_of, Seen};
pub use stand_in::{stand_in_name, stand_in_prefix};
