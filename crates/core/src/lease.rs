//! Leases and the lease table: per block, a list of non-overlapping windows.

use crate::ids::BlockId;
pub use crate::ids::{ParticipantId, ParticipantKind};
use crate::time::{Time, Window};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// One participant's window on one block.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Lease {
    /// The holder.
    pub owner: ParticipantId,
    /// The holder's kind.
    pub kind: ParticipantKind,
    /// The window.
    #[serde(flatten)]
    pub window: Window,
    /// Set by a connected car that can no longer stop before the block (or is in the
    /// zone): its lease must not be postponed, whoever asks.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub committed: bool,
}

impl Lease {
    /// A lease that is not (yet) committed.
    pub fn new(owner: ParticipantId, kind: ParticipantKind, window: Window) -> Lease {
        Lease {
            owner,
            kind,
            window,
            committed: false,
        }
    }
}

/// Version of one block's lease list as read from the store (etcd's mod revision;
/// 0 for a block never written). A commit names the versions it read so that it
/// fails if anyone changed those blocks in between.
pub type Version = i64;

/// The lease list of one block, sorted by start, windows pairwise disjoint.
///
/// The list is shared between copies of a table until one of them changes it (a decision
/// works on a copy of the table and changes a few blocks of it; copying every list made
/// that copy a sizeable part of each decision).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct BlockLeases {
    /// The leases (change them through [`BlockLeases::leases_mut`]).
    pub leases: Arc<Vec<Lease>>,
    /// The version it was read at.
    #[serde(skip)]
    pub version: Version,
}

impl BlockLeases {
    /// A block holding `leases` (sorted by start, disjoint), read at `version`.
    pub fn new(leases: Vec<Lease>, version: Version) -> BlockLeases {
        BlockLeases {
            leases: Arc::new(leases),
            version,
        }
    }

    /// The leases, to change: this copy's own list from now on.
    pub fn leases_mut(&mut self) -> &mut Vec<Lease> {
        Arc::make_mut(&mut self.leases)
    }

    /// Whether `self` and `other` hold the same leases (the same shared list, or equal).
    pub fn same_leases(&self, other: &BlockLeases) -> bool {
        Arc::ptr_eq(&self.leases, &other.leases) || self.leases == other.leases
    }

    /// The first lease overlapping `w` not held by `except`. Binary search: since the
    /// list is sorted and disjoint, the ends are sorted too.
    pub fn first_conflict(&self, w: &Window, except: Option<&ParticipantId>) -> Option<&Lease> {
        let i = self.leases.partition_point(|l| l.window.end <= w.start);
        self.leases[i..]
            .iter()
            .take_while(|l| l.window.start < w.end)
            .find(|l| Some(&l.owner) != except)
    }

    /// The same question answered by looking at every lease: the oracle the fast
    /// check is tested against.
    pub fn first_conflict_brute(
        &self,
        w: &Window,
        except: Option<&ParticipantId>,
    ) -> Option<&Lease> {
        self.leases
            .iter()
            .filter(|l| Some(&l.owner) != except && l.window.overlaps(w))
            .min_by_key(|l| l.window.start)
    }

    /// `owner`'s lease here.
    pub fn of(&self, owner: &ParticipantId) -> Option<&Lease> {
        self.leases.iter().find(|l| &l.owner == owner)
    }

    /// Inserts keeping the order. The caller has checked for conflicts.
    pub fn insert(&mut self, lease: Lease) {
        let i = self
            .leases
            .partition_point(|l| l.window.start <= lease.window.start);
        self.leases_mut().insert(i, lease);
    }

    /// Marks `owner`'s lease committed (it can no longer stop before this block).
    pub fn commit(&mut self, owner: &ParticipantId) {
        self.set_committed(owner, true);
    }

    /// Sets or clears the mark of `owner`'s lease here (the list is copied only if it
    /// changes).
    pub fn set_committed(&mut self, owner: &ParticipantId, committed: bool) {
        match self.leases.iter().position(|l| &l.owner == owner) {
            Some(i) if self.leases[i].committed != committed => {
                self.leases_mut()[i].committed = committed
            }
            _ => {}
        }
    }

    /// Removes `owner`'s lease, returning it.
    pub fn remove(&mut self, owner: &ParticipantId) -> Option<Lease> {
        let i = self.leases.iter().position(|l| &l.owner == owner)?;
        Some(self.leases_mut().remove(i))
    }

    /// True when no two leases overlap and the list is sorted.
    pub fn is_consistent(&self) -> bool {
        self.leases
            .windows(2)
            .all(|p| p[0].window.end <= p[1].window.start)
    }
}

/// What covers a participant's body in one block at one time ([`LeaseTable::cover`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Cover {
    /// A lease of its own is in force there.
    Own,
    /// A priority participant's window is (a pedestrian or non-V2V car stepped in while
    /// the car could no longer stop, and it clears the block).
    Clearing(ParticipantId),
    /// Nothing: it is there without a lease.
    Outside,
}

/// The lease table of one intersection: a lease list per block.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LeaseTable {
    /// Indexed by `BlockId`.
    pub blocks: Vec<BlockLeases>,
}

impl LeaseTable {
    /// An empty table of `n` blocks.
    pub fn new(n: usize) -> LeaseTable {
        LeaseTable {
            blocks: vec![BlockLeases::default(); n],
        }
    }

    /// A block's list.
    pub fn block(&self, b: BlockId) -> &BlockLeases {
        &self.blocks[b.0 as usize]
    }

    /// A block's list, mutable.
    pub fn block_mut(&mut self, b: BlockId) -> &mut BlockLeases {
        &mut self.blocks[b.0 as usize]
    }

    /// Every `(block, window)` held by `owner`, in block order.
    pub fn windows_of(&self, owner: &ParticipantId) -> Vec<(BlockId, Window)> {
        self.blocks
            .iter()
            .enumerate()
            .filter_map(|(i, bl)| bl.of(owner).map(|l| (BlockId(i as u16), l.window)))
            .collect()
    }

    /// Whether any of `owner`'s windows has begun by `now` (as `windows_of` would say,
    /// without collecting them).
    pub fn has_begun(&self, owner: &ParticipantId, now: Time) -> bool {
        self.blocks
            .iter()
            .any(|bl| bl.of(owner).is_some_and(|l| l.window.start <= now))
    }

    /// Removes all of `owner`'s leases (an obstacle may hold several pieces of one
    /// block); true if there were any.
    pub fn remove_owner(&mut self, owner: &ParticipantId) -> bool {
        self.remove_owners(|o| o == owner)
    }

    /// Removes the leases of every owner `gone` says, in one pass over the table (a
    /// block's list is copied only if it loses one); true if there were any.
    pub fn remove_owners(&mut self, gone: impl Fn(&ParticipantId) -> bool) -> bool {
        let mut any = false;
        for b in &mut self.blocks {
            if b.leases.iter().any(|l| gone(&l.owner)) {
                b.leases_mut().retain(|l| !gone(&l.owner));
                any = true;
            }
        }
        any
    }

    /// Every owner in the table with its kind, sorted, each once.
    pub fn owners(&self) -> Vec<(ParticipantId, ParticipantKind)> {
        let mut v: Vec<_> = self
            .blocks
            .iter()
            .flat_map(|b| b.leases.iter().map(|l| (l.owner.clone(), l.kind)))
            .collect();
        v.sort();
        v.dedup();
        v
    }

    /// Drops leases that ended at or before `now`; returns how many.
    pub fn expire(&mut self, now: Time) -> usize {
        let mut n = 0;
        for b in &mut self.blocks {
            if b.leases.iter().any(|l| l.window.end <= now) {
                let before = b.leases.len();
                b.leases_mut().retain(|l| l.window.end > now);
                n += before - b.leases.len();
            }
        }
        n
    }

    /// What covers a participant standing in block `b` at `now`: a lease in force there
    /// that `mine` owns (its own, or a stand-in's for it), else a priority participant's
    /// window it is clearing, else nothing. The check every referee of a run makes of a
    /// car's body against the table.
    pub fn cover(&self, b: BlockId, now: Time, mine: impl Fn(&ParticipantId) -> bool) -> Cover {
        let live = || {
            self.block(b)
                .leases
                .iter()
                .filter(|l| l.window.start <= now && now <= l.window.end)
        };
        if live().any(|l| mine(&l.owner)) {
            return Cover::Own;
        }
        match live().find(|l| l.kind.has_priority()) {
            Some(p) => Cover::Clearing(p.owner.clone()),
            None => Cover::Outside,
        }
    }

    /// Pairs of overlapping leases on any block, found by comparing every pair: the
    /// safety invariant is that this is empty.
    pub fn overlaps(&self) -> Vec<(BlockId, Lease, Lease)> {
        let mut out = Vec::new();
        // (A list in which each window ends before the next starts has no overlapping
        // pair; only the others are searched pair by pair.)
        let ordered = |b: &&BlockLeases| {
            b.is_consistent() && b.leases.iter().all(|l| l.window.start <= l.window.end)
        };
        for (i, b) in self.blocks.iter().enumerate().filter(|(_, b)| !ordered(b)) {
            for (x, l1) in b.leases.iter().enumerate() {
                for l2 in &b.leases[x + 1..] {
                    if l1.window.overlaps(&l2.window) {
                        out.push((BlockId(i as u16), l1.clone(), l2.clone()));
                    }
                }
            }
        }
        out
    }

    /// Gives `to` the leases that stand-ins held for it (owners whose id starts with
    /// `prefix`) on `blocks` (the ones the car is in and those ahead of it on its path), as
    /// one committed connected lease per block, joined with `to`'s own where the windows
    /// touch; the stand-ins' other leases are dropped (the car claims those blocks itself,
    /// yielding to whoever has them). Where the windows do not touch, the one holding `now` (else the first
    /// still to come) is kept. Returns whether anything changed.
    ///
    /// A physical car whose link came back: its stand-in (a stopped obstacle, with
    /// priority) held the blocks it stood on, and the car's own leases there ran out.
    /// Left in place, the car yielded to its own stand-in, and "cleared" the block it
    /// stood in at full speed, into the next one's holder.
    pub fn hand_over(
        &mut self,
        prefix: &str,
        to: &ParticipantId,
        blocks: &[BlockId],
        now: Time,
    ) -> bool {
        let mut changed = false;
        for (i, bl) in self.blocks.iter_mut().enumerate() {
            if !bl.leases.iter().any(|l| l.owner.0.starts_with(prefix)) {
                continue;
            }
            let (mut ws, rest): (Vec<Lease>, Vec<Lease>) = std::mem::take(bl.leases_mut())
                .into_iter()
                .partition(|l| l.owner.0.starts_with(prefix));
            *bl.leases_mut() = rest;
            changed = true;
            if !blocks.contains(&BlockId(i as u16)) {
                continue;
            }
            ws.extend(bl.remove(to));
            ws.sort_by_key(|l| l.window.start);
            // Chains of touching windows (disjoint in a consistent table, so a chain's
            // span holds no one else's lease).
            let mut chains: Vec<Window> = Vec::new();
            for l in ws {
                match chains.last_mut() {
                    Some(c) if l.window.start <= c.end => c.end = c.end.max(l.window.end),
                    _ => chains.push(l.window),
                }
            }
            let keep = chains
                .iter()
                .find(|c| c.start <= now && now < c.end)
                .or_else(|| chains.iter().find(|c| c.end > now))
                .copied();
            if let Some(w) = keep {
                bl.insert(Lease {
                    committed: true,
                    ..Lease::new(to.clone(), ParticipantKind::V2v, w)
                });
            }
        }
        changed
    }

    /// The blocks whose lease lists differ between `self` and `other`.
    pub fn changed_blocks(&self, other: &LeaseTable) -> Vec<BlockId> {
        (0..self.blocks.len())
            .filter(|&i| !self.blocks[i].same_leases(&other.blocks[i]))
            .map(|i| BlockId(i as u16))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id(s: &str) -> ParticipantId {
        ParticipantId::from(s)
    }

    #[test]
    fn removing_an_owner_takes_every_piece_it_holds_on_a_block() {
        // An obstacle's window split around another priority window: two pieces on block 0.
        let mut t = LeaseTable::new(2);
        for (o, s, e) in [
            ("obstacle0", 0, 10),
            ("walker", 10, 20),
            ("obstacle0", 20, 30),
        ] {
            t.block_mut(BlockId(0)).insert(Lease::new(
                id(o),
                ParticipantKind::Obstacle,
                Window::new(Time(s), Time(e)),
            ));
        }
        t.block_mut(BlockId(1)).insert(Lease::new(
            id("obstacle0"),
            ParticipantKind::Obstacle,
            Window::new(Time(0), Time(30)),
        ));
        let before = t.clone();
        assert!(t.remove_owner(&id("obstacle0")));
        assert_eq!(t.owners(), vec![(id("walker"), ParticipantKind::Obstacle)]);
        assert!(!t.remove_owner(&id("obstacle0")), "nothing left to remove");
        // The copy it was cloned from keeps its lists (copy on write).
        assert_eq!(before.block(BlockId(0)).leases.len(), 3);
        assert_eq!(before.block(BlockId(1)).leases.len(), 1);
    }

    #[test]
    fn overlapping_pairs_are_found_in_any_list_that_is_not_in_order() {
        let w = |s, e| Window::new(Time(s), Time(e));
        let mut t = LeaseTable::new(3);
        let kind = ParticipantKind::V2v;
        // In order, touching: none.
        *t.block_mut(BlockId(0)).leases_mut() = vec![
            Lease::new(id("a"), kind, w(0, 10)),
            Lease::new(id("b"), kind, w(10, 20)),
        ];
        // Neighbours overlapping.
        *t.block_mut(BlockId(1)).leases_mut() = vec![
            Lease::new(id("a"), kind, w(0, 10)),
            Lease::new(id("b"), kind, w(5, 15)),
        ];
        // Out of order: the first and the last overlap, neighbours do not.
        *t.block_mut(BlockId(2)).leases_mut() = vec![
            Lease::new(id("a"), kind, w(0, 10)),
            Lease::new(id("b"), kind, w(20, 30)),
            Lease::new(id("c"), kind, w(5, 6)),
        ];
        let found: Vec<(u16, String, String)> = t
            .overlaps()
            .into_iter()
            .map(|(b, x, y)| (b.0, x.owner.to_string(), y.owner.to_string()))
            .collect();
        assert_eq!(
            found,
            vec![(1, "a".into(), "b".into()), (2, "a".into(), "c".into())]
        );
    }

    #[test]
    fn ids_are_equal_by_name_whether_or_not_they_share_it() {
        let a = id("car_7");
        assert_eq!(a, a.clone());
        assert_eq!(a, ParticipantId::from(String::from("car_7")));
        assert_ne!(a, id("car_8"));
        let set: std::collections::HashSet<ParticipantId> = [a.clone(), id("car_7")].into();
        assert_eq!(set.len(), 1);
    }
}
