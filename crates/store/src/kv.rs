//! The key-value primitives both stores offer: prefix reads, guarded transactions,
//! watches. The lease table is written once on top of these, so the etcd and the
//! in-memory store share its semantics by construction.

use crate::StoreError;
use std::sync::mpsc::Receiver;

/// A stored key with its revisions (etcd's meaning).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KeyValue {
    /// The key.
    pub key: String,
    /// The value bytes.
    pub value: Vec<u8>,
    /// Revision of its last change.
    pub mod_revision: i64,
}

/// A guard of a transaction.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Guard {
    /// The key's last change was at this revision.
    ModRevision(String, i64),
    /// The key does not exist.
    Absent(String),
}

/// A change seen by a watch.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WatchEvent {
    /// The key.
    pub key: String,
    /// New value; `None` for a delete.
    pub value: Option<Vec<u8>>,
    /// Revision of the change.
    pub revision: i64,
    /// The last change of its revision under the watched prefix: a copy that has applied
    /// it holds every change up to that revision.
    pub last_of_revision: bool,
}

/// What a store must offer.
pub trait Kv: Send + Sync {
    /// Every key under `prefix`, sorted, and the store revision of the read.
    fn get_prefix(&self, prefix: &str) -> Result<(Vec<KeyValue>, i64), StoreError>;
    /// If every guard holds, apply every put atomically and return the new revision;
    /// `Ok(None)` if a guard failed (nothing written).
    fn txn(&self, guards: &[Guard], puts: &[(String, Vec<u8>)]) -> Result<Option<i64>, StoreError> {
        self.txn_with_deletes(guards, puts, &[])
    }
    /// As [`Kv::txn`], also deleting `deletes` (a key that is not there is no error) in
    /// the same transaction.
    fn txn_with_deletes(
        &self,
        guards: &[Guard],
        puts: &[(String, Vec<u8>)],
        deletes: &[String],
    ) -> Result<Option<i64>, StoreError>;
    /// As [`Kv::txn_with_deletes`], taking the puts by value (a store in this process
    /// keeps them without copying).
    fn txn_owned(
        &self,
        guards: &[Guard],
        puts: Vec<(String, Vec<u8>)>,
        deletes: &[String],
    ) -> Result<Option<i64>, StoreError> {
        self.txn_with_deletes(guards, &puts, deletes)
    }
    /// Unconditional put; returns the new revision.
    fn put(&self, key: &str, value: &[u8]) -> Result<i64, StoreError>;
    /// Changes under `prefix` after revision `after`, in order.
    fn watch_prefix(&self, prefix: &str, after: i64) -> Result<Receiver<WatchEvent>, StoreError>;
    /// Where it lives, for messages.
    fn describe(&self) -> String;
    /// What its requests met so far (a store in this process meets nothing).
    fn outages(&self) -> Outages {
        Outages::default()
    }
}

/// What a store's requests met: failed tries, moves to another member, time waited. For
/// the run's report.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Outages {
    /// Tries that failed and were made again (on the next member, with backoff).
    pub retries: u64,
    /// Times requests moved to another member.
    pub failovers: u64,
    /// Time requests spent waiting for the store, from their first failure to their
    /// answer (or to giving up), s.
    pub waited_s: f64,
    /// The longest such wait, s.
    pub longest_s: f64,
}
