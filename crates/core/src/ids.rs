//! The names of things the scheduler tells apart: blocks, paths, participants and their
//! kinds. A leaf: the intersection and the lease table both name them.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::Arc;

/// Index of a block in its intersection.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct BlockId(pub u16);

/// Index of a path in its intersection.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct PathId(pub u16);

/// Who holds a lease: a connected car's name, or the canonical name of a perceived
/// non-V2V participant.
///
/// Equal when the names are; the co-simulation hands each participant one shared name
/// for its whole run, so that the table's leases and the participant share it and the
/// lookups of a car's own leases (many per decision) compare a pointer, not the bytes.
#[derive(Clone, Debug, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct ParticipantId(pub Arc<str>);

impl PartialEq for ParticipantId {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0) || *self.0 == *other.0
    }
}

// By the name, as equality is.
impl std::hash::Hash for ParticipantId {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.0.hash(state)
    }
}

impl fmt::Display for ParticipantId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl From<&str> for ParticipantId {
    fn from(s: &str) -> Self {
        ParticipantId(s.into())
    }
}

impl From<String> for ParticipantId {
    fn from(s: String) -> Self {
        ParticipantId(s.into())
    }
}

impl ParticipantId {
    /// The id as text.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

/// What kind of traffic participant it is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ParticipantKind {
    /// A connected car that applies for its own leases.
    V2v,
    /// A car without V2V, known only through perception.
    NonV2v,
    /// A pedestrian, known only through perception.
    Pedestrian,
    /// An obstacle that appeared on the road (it never yields; it holds what is ahead of it).
    Obstacle,
}

impl ParticipantKind {
    /// True for participants that get priority: their leases are never postponed.
    pub fn has_priority(self) -> bool {
        !matches!(self, ParticipantKind::V2v)
    }
}
