//! The mat frame and the `--intersection` file (defined beside the co-simulation, which
//! publishes each physical car's frame from its scenario).

pub use leaseway_agent::matframe::*;
