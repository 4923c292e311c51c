//! Values under the lease prefix that cannot be trusted.
//!
//! A block whose document does not decode, or whose leases break the table's invariants
//! (out of order, overlapping, a window that ends before it starts, lasts longer than any
//! lease can, or lies beyond any time base), is *quarantined*: the table this process
//! reads holds the block's leases as it last read them there, and every gap between them
//! is filled by a lease of [`QUARANTINE_OWNER`], so nobody is given any part of the block.
//! Nothing is dropped: a car that held a window there keeps it.
//!
//! Those fillers are never written. The next guarded write of the block (a car's change
//! to its lease there, or the co-simulation's repair, [`crate::LeaseStore::repair`])
//! writes the leases as last read, guarded by the bad value's revision: if anyone wrote
//! the block since, the write loses its race and nothing is overwritten.

use leaseway_core::{BlockLeases, Dur, Lease, ParticipantId, ParticipantKind, Time, Window};
use serde::Serialize;
use std::sync::Arc;

/// The holder of a quarantined block's gaps (not a participant's name: a document that
/// names it is itself quarantined).
pub const QUARANTINE_OWNER: &str = "(quarantined)";

/// No time base a run uses comes near this (about 31,700 years in ms); the fillers
/// end here, and a window beyond it is refused.
pub const TIME_BOUND: Time = Time(1_000_000_000_000_000);

/// What a block's leases must satisfy to be taken as they are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Screen {
    /// The longest window a lease may have (a car standing in a block extends its lease
    /// as long as it stands: far longer than any crossing, far shorter than a forged
    /// "for ever").
    pub max_window: Dur,
}

impl Default for Screen {
    fn default() -> Self {
        Screen {
            max_window: Dur::ms(3_600_000),
        }
    }
}

impl Screen {
    /// Why `leases` cannot be taken as a block's list, if they cannot.
    pub fn check(&self, leases: &[Lease]) -> Result<(), String> {
        for l in leases {
            let w = l.window;
            if l.owner.as_str().is_empty() || l.owner.as_str() == QUARANTINE_OWNER {
                return Err(format!("a lease names owner `{}`", l.owner.as_str()));
            }
            if w.end < w.start {
                return Err(format!(
                    "{}'s window ends before it starts",
                    l.owner.as_str()
                ));
            }
            if w.start.0.abs() >= TIME_BOUND.0 || w.end.0.abs() >= TIME_BOUND.0 {
                return Err(format!(
                    "{}'s window [{}, {}) ms lies beyond any time base",
                    l.owner.as_str(),
                    w.start.0,
                    w.end.0
                ));
            }
            if w.end.0 - w.start.0 > self.max_window.0 {
                return Err(format!(
                    "{}'s window lasts {} s, longer than any lease ({} s)",
                    l.owner.as_str(),
                    (w.end.0 - w.start.0) / 1000,
                    self.max_window.0 / 1000
                ));
            }
        }
        if !leases
            .windows(2)
            .all(|p| p[0].window.end <= p[1].window.start)
        {
            return Err("leases overlap or are out of order".into());
        }
        Ok(())
    }
}

/// One value found untrustworthy, for the run's log and report.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct StoreFault {
    /// The key.
    pub key: String,
    /// The value's mod revision.
    pub revision: i64,
    /// What was wrong with it.
    pub why: String,
    /// The revision of the guarded write that replaced it (`None`: not yet).
    pub repaired_at: Option<i64>,
}

/// A quarantined block: the bad value's revision and the leases last read there.
#[derive(Clone, Debug)]
pub(crate) struct Quarantined {
    pub revision: i64,
    pub last_read: Arc<Vec<Lease>>,
}

impl Quarantined {
    /// The block as the table holds it while quarantined: the leases last read, every
    /// gap filled.
    pub fn held(&self) -> BlockLeases {
        let owner = ParticipantId::from(QUARANTINE_OWNER);
        let filler = |start: Time, end: Time| Lease {
            owner: owner.clone(),
            kind: ParticipantKind::Obstacle,
            window: Window::new(start, end),
            committed: true,
        };
        let mut leases = Vec::with_capacity(2 * self.last_read.len() + 1);
        let mut from = Time(-TIME_BOUND.0);
        for l in self.last_read.iter() {
            if l.window.start > from {
                leases.push(filler(from, l.window.start));
            }
            leases.push(l.clone());
            from = from.max(l.window.end);
        }
        leases.push(filler(from, TIME_BOUND));
        BlockLeases::new(leases, self.revision)
    }
}

/// Whether `l` is a quarantined block's filler.
pub fn is_filler(l: &Lease) -> bool {
    l.owner.as_str() == QUARANTINE_OWNER
}

/// `leases` without the fillers: what is written, and what a write leaves in force.
pub(crate) fn written(leases: &Arc<Vec<Lease>>) -> Arc<Vec<Lease>> {
    if leases.iter().any(is_filler) {
        Arc::new(leases.iter().filter(|l| !is_filler(l)).cloned().collect())
    } else {
        leases.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lease(owner: &str, start: i64, end: i64) -> Lease {
        Lease::new(
            owner.into(),
            ParticipantKind::V2v,
            Window {
                start: Time(start),
                end: Time(end),
            },
        )
    }

    #[test]
    fn the_screen_refuses_what_no_run_writes() {
        let s = Screen::default();
        assert!(s
            .check(&[lease("a", 0, 1000), lease("b", 1000, 2000)])
            .is_ok());
        for (bad, why) in [
            (
                vec![lease("a", 0, 1_000_000_000_000)],
                "longer than any lease",
            ),
            (vec![lease("a", 2000, 1000)], "ends before it starts"),
            (vec![lease("a", 0, i64::MAX)], "beyond any time base"),
            (vec![lease("a", 0, 1000), lease("b", 500, 2000)], "overlap"),
            (vec![lease(QUARANTINE_OWNER, 0, 1000)], "names owner"),
        ] {
            let e = s.check(&bad).unwrap_err();
            assert!(e.contains(why), "{e}");
        }
    }

    #[test]
    fn a_quarantined_block_keeps_its_leases_and_leaves_no_gap() {
        let q = Quarantined {
            revision: 7,
            last_read: Arc::new(vec![lease("a", 1000, 2000), lease("b", 3000, 4000)]),
        };
        let held = q.held();
        assert!(held.is_consistent());
        assert_eq!(held.version, 7);
        assert_eq!(held.of(&"a".into()).unwrap().window.start, Time(1000));
        for t in [-5_000_000, 0, 1500, 2500, 3500, 9_000_000_000_000] {
            let w = Window::new(Time(t), Time(t + 1));
            assert!(held.first_conflict(&w, None).is_some(), "free at {t}");
        }
        assert_eq!(*written(&held.leases), *q.last_read);
    }
}
