//! Keeping a copy of keys current by watch instead of reading them again.
//!
//! A [`Mirror`] reads a prefix once, then applies the store's watch events for it as
//! they arrive (`sync` drains what is there, never blocks). A [`TableWatch`] is a mirror of
//! one intersection's lease table: an agent starts each decision from it, with no read
//! request. It may lag the store by events still in flight; that is safe, because every
//! commit is guarded by the versions it read: a commit from a lagging copy loses its race
//! and the caller reads again (`LeaseStore::step_cached`).

use crate::kv::WatchEvent;
use crate::table::{LeaseStore, OpCounts};
use crate::StoreError;
use leaseway_core::LeaseTable;
use std::collections::BTreeMap;
use std::sync::mpsc::{Receiver, TryRecvError};

/// The keys under a prefix, as the store has them (value, mod revision), kept by watch.
pub struct Mirror {
    prefix: String,
    values: BTreeMap<String, (Vec<u8>, i64)>,
    rx: Receiver<WatchEvent>,
    /// The newest revision the copy holds every change up to (the read's, then each
    /// event's).
    revision: i64,
    /// The newest write this process noted.
    written: i64,
    /// The watch was started again from `revision` and has delivered nothing since.
    resumed: bool,
    /// It mirrors the lease table: its bytes are counted as the table's.
    leases: bool,
}

impl Mirror {
    /// Reads `prefix` from `store`'s key-value store and watches it from that revision on.
    pub fn start(
        store: &LeaseStore,
        prefix: &str,
        ops: &mut OpCounts,
    ) -> Result<Mirror, StoreError> {
        Mirror::start_counted(store, prefix, false, ops)
    }

    /// As [`Mirror::start`]; `leases`: its bytes are counted as the lease table's.
    fn start_counted(
        store: &LeaseStore,
        prefix: &str,
        leases: bool,
        ops: &mut OpCounts,
    ) -> Result<Mirror, StoreError> {
        let kv = store.kv();
        let (kvs, rev) = kv.get_prefix(prefix)?;
        ops.reads += 1;
        ops.read_bytes(
            kvs.iter().map(|k| k.key.len() + k.value.len()).sum(),
            leases,
        );
        let rx = kv.watch_prefix(prefix, rev)?;
        let values = kvs
            .into_iter()
            .map(|k| (k.key, (k.value, k.mod_revision)))
            .collect();
        Ok(Mirror {
            prefix: prefix.to_string(),
            values,
            rx,
            revision: rev,
            written: 0,
            resumed: false,
            leases,
        })
    }

    /// The newest revision the copy holds every change up to.
    pub fn revision(&self) -> i64 {
        self.revision
    }

    /// Waits until the copy holds every change up to `revision` (for at most `patience`);
    /// whether any changed the copy. For a process that knows the newest write to the
    /// prefix (its own, when it is the only writer) and wants the copy a read would give.
    pub fn wait_for(
        &mut self,
        revision: i64,
        patience: std::time::Duration,
        ops: &mut OpCounts,
    ) -> Result<bool, StoreError> {
        let deadline = std::time::Instant::now() + patience;
        let mut changed = self.sync(ops)?;
        while self.revision < revision {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            match self.rx.recv_timeout(left) {
                Ok(ev) => changed |= self.take(ev, ops),
                Err(e) => {
                    return Err(StoreError::Unavailable {
                        endpoint: "watch".into(),
                        why: format!(
                        "the watch on `{}` did not deliver revision {revision} ({e}; it holds {})",
                        self.prefix, self.revision
                    ),
                    })
                }
            }
        }
        Ok(changed)
    }

    /// As [`Mirror::sync`]; a watch that ended is started again from the revision the
    /// copy holds, with no read: etcd sends every change since, deletes included, while
    /// its history still has them (leaseway's etcd keeps 30 s). An error when that cannot
    /// be done, or when the watch started again ended before it delivered anything (a
    /// revision compacted away): the caller reads afresh.
    pub fn sync_or_resume(
        &mut self,
        kv: &dyn crate::Kv,
        ops: &mut OpCounts,
    ) -> Result<bool, StoreError> {
        match self.sync(ops) {
            Err(StoreError::Unavailable { .. }) if !self.resumed => {
                self.rx = kv.watch_prefix(&self.prefix, self.revision)?;
                self.resumed = true;
                tracing::info!(prefix = %self.prefix, revision = self.revision, "watch started again from the revision held");
                ops.watch_resumes += 1;
                self.sync(ops)
            }
            r => r,
        }
    }

    /// Applies every event that has arrived; whether any changed the copy. An error when
    /// the watch has ended (etcd went away): the caller starts a new mirror.
    pub fn sync(&mut self, ops: &mut OpCounts) -> Result<bool, StoreError> {
        let mut changed = false;
        loop {
            match self.rx.try_recv() {
                Ok(ev) => changed |= self.take(ev, ops),
                Err(TryRecvError::Empty) => return Ok(changed),
                Err(TryRecvError::Disconnected) => {
                    return Err(StoreError::Unavailable {
                        endpoint: "watch".into(),
                        why: format!("the watch on `{}` ended", self.prefix),
                    })
                }
            }
        }
    }

    /// An event as it arrives: counted as read, and applied; whether it changed the copy.
    fn take(&mut self, ev: WatchEvent, ops: &mut OpCounts) -> bool {
        ops.read_bytes(
            ev.key.len() + ev.value.as_ref().map_or(0, |v| v.len()),
            self.leases,
        );
        self.resumed = false;
        self.apply(ev)
    }

    /// Whether it changed the copy.
    fn apply(&mut self, ev: WatchEvent) -> bool {
        let complete = if ev.last_of_revision {
            ev.revision
        } else {
            ev.revision - 1
        };
        self.revision = self.revision.max(complete);
        // A change we already hold (our own commit, noted before its event came) or an
        // older one is not applied again.
        if self
            .values
            .get(&ev.key)
            .is_some_and(|(_, r)| *r >= ev.revision)
        {
            return false;
        }
        match ev.value {
            Some(v) => {
                self.values.insert(ev.key, (v, ev.revision));
                true
            }
            None => self.values.remove(&ev.key).is_some(),
        }
    }

    /// Records a write this process made at `revision` (so the copy does not wait for its
    /// own event).
    pub fn note(&mut self, key: &str, value: Vec<u8>, revision: i64) {
        // Not `self.revision`: changes by others before it may still be on their way.
        self.written = self.written.max(revision);
        match self.values.get_mut(key) {
            Some(held) if held.1 >= revision => {}
            Some(held) => *held = (value, revision),
            None => {
                self.values.insert(key.to_string(), (value, revision));
            }
        }
    }

    /// The value of `key`, with its mod revision.
    pub fn get(&self, key: &str) -> Option<(&[u8], i64)> {
        self.values.get(key).map(|(v, r)| (v.as_slice(), *r))
    }

    /// Every key held, sorted.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &[u8], i64)> {
        self.values
            .iter()
            .map(|(k, (v, r))| (k.as_str(), v.as_slice(), *r))
    }
}

impl LeaseStore {
    /// As [`LeaseStore::get_json`], from a mirror of `key` kept by watch (started on first
    /// use; dropped and read directly when the watch has ended, to start again next time).
    pub fn get_json_watched<T: serde::de::DeserializeOwned>(
        &self,
        mirror: &mut Option<Mirror>,
        key: &str,
        ops: &mut OpCounts,
    ) -> Result<Option<T>, StoreError> {
        if mirror.is_none() {
            *mirror = Some(Mirror::start(self, key, ops)?);
        }
        let m = mirror.as_mut().expect("started above");
        if let Err(e) = m.sync_or_resume(&**self.kv(), ops) {
            tracing::warn!(key, error = %e, "watch ended; reading instead");
            *mirror = None;
            return self.get_json(key, ops);
        }
        match m.get(key) {
            None => Ok(None),
            Some((v, _)) => serde_json::from_slice(v)
                .map(Some)
                .map_err(|e| StoreError::Decode {
                    key: key.to_string(),
                    why: e.to_string(),
                }),
        }
    }

    /// The lease table from `watch` (started on first use; dropped and read directly
    /// when the watch has ended, to start again next time), as [`LeaseStore::read`] gives it.
    pub fn table_watched(
        &self,
        watch: &mut Option<TableWatch>,
        ops: &mut OpCounts,
    ) -> Result<LeaseTable, StoreError> {
        if watch.is_none() {
            *watch = Some(TableWatch::start(self, ops)?);
        }
        match watch.as_mut().expect("started above").table(self, ops) {
            Err(e @ StoreError::Unavailable { .. }) => {
                tracing::warn!(error = %e, "the lease table's watch ended; reading instead");
                *watch = None;
                self.read(ops)
            }
            r => r,
        }
    }
}

/// One intersection's lease table, kept current by watch.
pub struct TableWatch {
    mirror: Mirror,
    /// The mirror's table, decoded, while the mirror holds exactly it (each block at its
    /// version): most steps nobody else wrote, and the table is not decoded again.
    decoded: Option<LeaseTable>,
}

impl TableWatch {
    /// Reads the table once and watches it.
    pub fn start(store: &LeaseStore, ops: &mut OpCounts) -> Result<TableWatch, StoreError> {
        let prefix = store.layout().lease_prefix(&store.intersection().spec.name);
        Ok(TableWatch {
            mirror: Mirror::start_counted(store, &prefix, true, ops)?,
            decoded: None,
        })
    }

    /// The table as the watch has delivered it so far, each block with its version
    /// (values that cannot be trusted quarantined, as for a read).
    pub fn table(
        &mut self,
        store: &LeaseStore,
        ops: &mut OpCounts,
    ) -> Result<LeaseTable, StoreError> {
        if self.mirror.sync_or_resume(&**store.kv(), ops)? {
            self.decoded = None;
        }
        if let Some(t) = &self.decoded {
            return Ok(t.clone());
        }
        let t = store.decode_table(self.mirror.iter());
        self.decoded = Some(t.clone());
        Ok(t)
    }

    /// The newest revision the copy holds every change up to.
    pub fn revision(&self) -> i64 {
        self.mirror.revision()
    }

    /// The revision of the newest commit noted in it (0 for none).
    pub fn written(&self) -> i64 {
        self.mirror.written
    }

    /// Waits until the copy holds every change up to `revision` (see [`Mirror::wait_for`]).
    pub fn wait_for(
        &mut self,
        revision: i64,
        patience: std::time::Duration,
        ops: &mut OpCounts,
    ) -> Result<(), StoreError> {
        if self.mirror.wait_for(revision, patience, ops)? {
            self.decoded = None;
        }
        Ok(())
    }

    /// Records what this process committed at `revision`: the blocks of `new` that
    /// differ from `read`.
    pub fn note_commit(
        &mut self,
        store: &LeaseStore,
        read: &LeaseTable,
        new: &LeaseTable,
        revision: i64,
    ) {
        self.decoded = None;
        for b in read.changed_blocks(new) {
            let (key, bytes) = store.block_doc(b, new);
            self.mirror.note(&key, bytes, revision);
        }
    }

    /// Records `table` as this process last committed it: each block whose version is
    /// newer than the copy's.
    pub fn note_table(&mut self, store: &LeaseStore, table: &LeaseTable) {
        let decoded = self.decoded.take();
        // Only a decoded copy of the same shape can be carried forward.
        let mut exact = decoded
            .as_ref()
            .is_some_and(|d| d.blocks.len() == table.blocks.len());
        for (i, bl) in table.blocks.iter().enumerate() {
            let b = leaseway_core::BlockId(i as u16);
            // The decoded copy has each block at the mirror's revision.
            let held = match &decoded {
                Some(d) => d.blocks.get(i).map_or(0, |x| x.version),
                None => self.mirror.get(store.block_key(b)).map_or(0, |(_, r)| r),
            };
            if bl.version > held {
                let bytes = store.take_doc_as_written(b, table);
                self.mirror.note(store.block_key(b), bytes, bl.version);
            } else if bl.version < held || (held == 0 && !bl.leases.is_empty()) {
                exact = false;
            }
        }
        // Every block now as `table` has it (a block at the same version is the same
        // document): the mirror holds `table`.
        if exact {
            self.decoded = Some(table.clone());
        }
    }
}
