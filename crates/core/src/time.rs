//! Explicit time. The scheduler never reads a clock: every instant is handed in.
//!
//! Integer milliseconds keep lease arithmetic exact and comparisons total, and match
//! the resolution the paper's lease table used.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::ops::{Add, Sub};

/// An instant on the intersection's time base, in milliseconds (simulation time in
/// simulated runs, the shared clock in real-time runs).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
#[serde(transparent)]
pub struct Time(pub i64);

/// A signed span of time in milliseconds.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
#[serde(transparent)]
pub struct Dur(pub i64);

impl Time {
    /// The instant `secs` seconds after the time base's origin, rounded to the millisecond.
    pub fn from_secs(secs: f64) -> Time {
        Time((secs * 1000.0).round() as i64)
    }
    /// Seconds since the origin.
    pub fn secs(self) -> f64 {
        self.0 as f64 / 1000.0
    }
}

impl Dur {
    /// A span of `secs` seconds, rounded up to the next millisecond so that a
    /// conservative estimate stays conservative.
    pub fn from_secs_ceil(secs: f64) -> Dur {
        Dur((secs * 1000.0).ceil() as i64)
    }
    /// A span of `ms` milliseconds.
    pub const fn ms(ms: i64) -> Dur {
        Dur(ms)
    }
    /// The span in seconds.
    pub fn secs(self) -> f64 {
        self.0 as f64 / 1000.0
    }
}

impl Add<Dur> for Time {
    type Output = Time;
    fn add(self, d: Dur) -> Time {
        Time(self.0.saturating_add(d.0))
    }
}
impl Sub<Dur> for Time {
    type Output = Time;
    fn sub(self, d: Dur) -> Time {
        Time(self.0.saturating_sub(d.0))
    }
}
impl Sub<Time> for Time {
    type Output = Dur;
    fn sub(self, t: Time) -> Dur {
        Dur(self.0.saturating_sub(t.0))
    }
}
impl Add for Dur {
    type Output = Dur;
    fn add(self, d: Dur) -> Dur {
        Dur(self.0.saturating_add(d.0))
    }
}

impl fmt::Display for Time {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:.3}s", self.secs())
    }
}

/// A half-open window `[start, end)` in which a participant may occupy a block.
/// Half-open so that one lease may begin exactly when the previous one ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Window {
    /// First instant of occupancy.
    pub start: Time,
    /// First instant after occupancy.
    pub end: Time,
}

impl Window {
    /// A window; `end` is raised to `start` if it lies before it.
    pub fn new(start: Time, end: Time) -> Window {
        Window {
            start,
            end: end.max(start),
        }
    }
    /// True when the two windows share any instant. Written as the standard interval
    /// test so that containment in either direction counts (the original code missed a
    /// new lease that contained a shorter existing one).
    pub fn overlaps(&self, other: &Window) -> bool {
        self.start < other.end && other.start < self.end
    }
    /// The window moved by `d`.
    pub fn shifted(&self, d: Dur) -> Window {
        Window {
            start: self.start + d,
            end: self.end + d,
        }
    }
    /// Its length.
    pub fn len(&self) -> Dur {
        self.end - self.start
    }
    /// True for a zero-length window.
    pub fn is_empty(&self) -> bool {
        self.end <= self.start
    }
}
