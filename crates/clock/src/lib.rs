//! One clock for leases. The co-simulation (or whoever runs the intersection) serves its
//! time base over UDP ([`TimeServer`]); every agent estimates its offset to it with an
//! NTP-style exchange ([`ClockClient`], [`OffsetEstimator`]) and stamps lease windows
//! and states with the intersection's time, never its own wall clock (the original's
//! leases relied on the cars' wall clocks agreeing).
//!
//! Wire format (JSON, one datagram each way, version 1):
//! request `{"v":1,"t0":<client secs>}`, reply `{"v":1,"t0":..,"t1":<server secs at
//! receipt>,"t2":<server secs at reply>}`. Server time is seconds on the intersection's
//! time base (simulation time in a co-simulation).
#![deny(missing_docs)]

mod estimate;
mod server;

pub use estimate::{OffsetEstimator, Sample};
pub use server::{ClockClient, ClockError, TimeBase, TimeServer, PROTOCOL_VERSION};
