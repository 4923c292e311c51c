//! leaseway's pure core: the crossroads model, the lease table and the lease
//! scheduler. Nothing here does I/O or reads a clock; time comes in as [`Time`].
#![deny(missing_docs)]
// `!(x > 0.0)` is how the checks here reject NaN as well as non-positive values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod config;
mod geometry;
mod ids;
mod intersection;
mod kinematics;
mod lease;
mod path;
mod perceived;
mod pointmass;
mod scheduler;
mod swept;
mod time;

pub use config::{Following, Policy, SchedulerConfig};
pub use geometry::{OrientedBox, Rect, RectTest, Vec2};
pub use intersection::{
    Approach, Block, BlockId, BlockLayout, BlockSpan, Intersection, IntersectionSpec, Path, PathId,
    Turn, TurnShape,
};
pub use kinematics::{
    earliest_time, plan_arrival, speed_for_arrival, stop_speed, time_at_speed, ArrivalPlan, Limits,
};
pub use lease::{BlockLeases, Cover, Lease, LeaseTable, ParticipantId, ParticipantKind, Version};
pub use path::{Footprint, Polyline};
pub use perceived::{fuse_observations, Observation, PerceivedObject};
pub use pointmass::{Body, PointMassWorld};
pub use scheduler::{Command, Decision, Event, EventKind, Participant, Phase, Reason, Scheduler};
pub use swept::SweptPaths;
pub use time::{Dur, Time, Window};

/// Errors of the core: only invalid configuration; the scheduler itself cannot fail.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum Error {
    /// A parameter is out of range.
    #[error("invalid `{field}`: {why}")]
    InvalidSpec {
        /// The parameter.
        field: &'static str,
        /// What is wrong with it.
        why: String,
    },
}
