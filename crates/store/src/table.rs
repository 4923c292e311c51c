//! The lease table and environment pool laid out in a key-value store.
//!
//! Layout under one prefix (default `/leaseway`), JSON values readable with
//! `etcdctl get --prefix /leaseway`:
//! - `{prefix}/lease/{intersection}/{block}`: the block's leases as rows
//!   `[owner, kind, start, end(, true when committed)]` (a [`BlockDoc`]), times in
//!   milliseconds on the intersection's time base;
//! - `{prefix}/car/{id}/state`: a [`VehicleState`];
//! - `{prefix}/car/{id}/surrounding/{object}`: a [`SurroundingObject`], one per object the car
//!   reports now (one it no longer reports is deleted with its next publish);
//! - `{prefix}/clock`: the time base published by the co-simulation.
//!
//! Each block is one key, so every lease change is one transaction that compares the
//! mod revision of every block it read and rewrites: two cars racing for a block can
//! never both win, and nobody's lease is overwritten (the original did get-modify-put).

use crate::beacon::{Beacon, Sent, What};
pub use crate::json::{
    BlockDoc, ClockDoc, SurroundingObject, TrafficDoc, TrafficObject, VehicleState,
};
use crate::kv::{Guard, Kv, WatchEvent};
use crate::quarantine::{written, Quarantined, Screen, StoreFault};
use crate::StoreError;
use leaseway_core::{
    BlockId, BlockLeases, Decision, Intersection, LeaseTable, Participant, Scheduler, Time,
};
use serde::Serialize;
use std::sync::mpsc::Receiver;
use std::sync::Arc;

/// Key names.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Layout {
    /// The prefix every key starts with.
    pub prefix: String,
}

impl Default for Layout {
    fn default() -> Self {
        Layout {
            prefix: "/leaseway".into(),
        }
    }
}

impl Layout {
    /// Prefix of an intersection's lease table.
    pub fn lease_prefix(&self, ix: &str) -> String {
        format!("{}/lease/{ix}/", self.prefix)
    }
    /// Key of one block's lease list.
    pub fn block_key(&self, ix: &str, block: &str) -> String {
        format!("{}{block}", self.lease_prefix(ix))
    }
    /// Key of a car's state.
    pub fn state_key(&self, car: &str) -> String {
        // (Concatenated, not format!: every car's key is built every step.)
        [self.prefix.as_str(), "/car/", car, "/state"].concat()
    }
    /// Key of one object a car perceives.
    pub fn surrounding_key(&self, car: &str, object: &str) -> String {
        [self.prefix.as_str(), "/car/", car, "/surrounding/", object].concat()
    }
    /// Key of the published time base.
    pub fn clock_key(&self) -> String {
        format!("{}/clock", self.prefix)
    }
    /// Key of the published intersection (its parameters, so agents can check theirs).
    pub fn intersection_key(&self) -> String {
        format!("{}/intersection", self.prefix)
    }
    /// Key of the traffic a co-simulation publishes for physical cars' agents.
    pub fn traffic_key(&self) -> String {
        format!("{}/traffic", self.prefix)
    }
}

/// The most operations etcd takes in one transaction (its `--max-txn-ops` default).
pub const MAX_TXN_OPS: usize = 128;

/// What a commit did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CommitOutcome {
    /// Nothing to write.
    Unchanged,
    /// Written at this revision.
    Committed(i64),
    /// Someone changed a block in between; nothing written: read again.
    Conflict,
}

/// Counters of store traffic, for reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct OpCounts {
    /// Reads.
    pub reads: u64,
    /// Transactions tried.
    pub txns: u64,
    /// Transactions that lost a race.
    pub conflicts: u64,
    /// Bytes written.
    pub bytes_written: u64,
    /// Bytes read.
    pub bytes_read: u64,
    /// Of `bytes_written`, those of the lease table's keys.
    pub lease_bytes_written: u64,
    /// Of `bytes_read`, those of the lease table's keys (its reads and its watch).
    pub lease_bytes_read: u64,
    /// Plain puts (state and surroundings).
    pub puts: u64,
    /// Watches that ended and were started again from the revision their copy held.
    pub watch_resumes: u64,
}

impl OpCounts {
    /// Every request sent to the store.
    pub fn total(&self) -> u64 {
        self.reads + self.txns + self.puts
    }
    /// `bytes` read, of the lease table's keys or not.
    pub fn read_bytes(&mut self, bytes: usize, leases: bool) {
        self.bytes_read += bytes as u64;
        if leases {
            self.lease_bytes_read += bytes as u64;
        }
    }
    /// `bytes` of the lease table's keys written.
    fn wrote_leases(&mut self, bytes: usize) {
        self.bytes_written += bytes as u64;
        self.lease_bytes_written += bytes as u64;
    }
    /// Adds another counter.
    pub fn add(&mut self, o: &OpCounts) {
        self.reads += o.reads;
        self.txns += o.txns;
        self.conflicts += o.conflicts;
        self.bytes_written += o.bytes_written;
        self.bytes_read += o.bytes_read;
        self.lease_bytes_written += o.lease_bytes_written;
        self.lease_bytes_read += o.lease_bytes_read;
        self.puts += o.puts;
        self.watch_resumes += o.watch_resumes;
    }
}

/// The lease table of one intersection in a store.
pub struct LeaseStore {
    kv: Arc<dyn Kv>,
    layout: Layout,
    ix: Intersection,
    /// The surrounding object ids this handle last published per car (read from the store
    /// the first time: an agent restarted finds its predecessor's), so the next publish
    /// deletes those no longer seen.
    published: std::sync::Mutex<rustc_hash::FxHashMap<String, std::collections::BTreeSet<String>>>,
    /// Each block as last decoded or committed here, by mod revision: a block that did
    /// not change is not decoded again, nor one this process wrote itself (whose
    /// document is kept too, for the watch to note without serializing it again).
    decoded: std::sync::Mutex<Vec<Option<Cached>>>,
    /// Each block's key, and the block of each name (both asked for every block of
    /// every table read and commit).
    block_keys: Vec<String>,
    block_ids: rustc_hash::FxHashMap<String, BlockId>,
    /// What a block's leases must satisfy.
    screen: Screen,
    /// States and surrounding objects sent only when due (`with_beacon`), and what was
    /// last sent under each key.
    beacon: Option<Beacon>,
    sent: std::sync::Mutex<rustc_hash::FxHashMap<String, Sent>>,
    /// Each block held in quarantine (see [`crate::quarantine`]), and every value found
    /// bad so far.
    quarantine: std::sync::Mutex<Quarantine>,
}

/// [`LeaseStore`]'s quarantined blocks and the faults it has seen.
#[derive(Default)]
struct Quarantine {
    blocks: Vec<Option<Quarantined>>,
    faults: Vec<StoreFault>,
}

impl Quarantine {
    /// Records a bad value (once per key and revision), with a warning in the log.
    fn record(&mut self, key: &str, revision: i64, why: String) {
        if self
            .faults
            .iter()
            .any(|f| f.key == key && f.revision == revision)
        {
            return;
        }
        tracing::warn!(
            key,
            revision,
            why = %why,
            "a value under the lease prefix cannot be trusted: its block is held for nobody until a guarded write replaces it"
        );
        self.faults.push(StoreFault {
            key: key.to_string(),
            revision,
            why,
            repaired_at: None,
        });
    }

    /// Block `b` (key `key`) was written at `revision`: a quarantine of an older value ends.
    fn lift(&mut self, b: BlockId, key: &str, revision: i64) {
        if self.blocks[b.0 as usize]
            .as_ref()
            .is_some_and(|q| q.revision < revision)
        {
            self.blocks[b.0 as usize] = None;
            for f in self
                .faults
                .iter_mut()
                .filter(|f| f.key == key && f.repaired_at.is_none() && f.revision < revision)
            {
                f.repaired_at = Some(revision);
            }
        }
    }
}

/// One block of [`LeaseStore`]'s cache.
#[derive(Clone)]
struct Cached {
    revision: i64,
    block: BlockLeases,
    /// The document, where this process committed it.
    doc: Option<Vec<u8>>,
}

impl LeaseStore {
    /// The table of `ix` in `kv` under `layout`.
    pub fn new(kv: Arc<dyn Kv>, layout: Layout, ix: Intersection) -> LeaseStore {
        let decoded = std::sync::Mutex::new(vec![None; ix.blocks.len()]);
        let block_keys = ix
            .blocks
            .iter()
            .map(|b| layout.block_key(&ix.spec.name, &b.name))
            .collect();
        let block_ids = ix.blocks.iter().map(|b| (b.name.clone(), b.id)).collect();
        LeaseStore {
            kv,
            layout,
            decoded,
            published: Default::default(),
            quarantine: std::sync::Mutex::new(Quarantine {
                blocks: vec![None; ix.blocks.len()],
                faults: Vec::new(),
            }),
            block_keys,
            block_ids,
            screen: Screen::default(),
            beacon: None,
            sent: Default::default(),
            ix,
        }
    }

    /// The same, publishing states and surrounding objects only when `beacon` says they
    /// are due (dead-reckoned; see [`crate::beacon`]). Without it every publish sends all.
    pub fn with_beacon(mut self, beacon: Beacon) -> LeaseStore {
        self.beacon = Some(beacon);
        self
    }

    /// Of `puts` (key, what it says, its document), those the beacon says are due,
    /// encoded and each recorded as sent; all of them without a beacon. (Only what goes is
    /// encoded: most of a simulated car's values do not.)
    fn due(&self, puts: Vec<(String, Sent, Doc<'_>)>) -> Vec<(String, Vec<u8>)> {
        let Some(beacon) = &self.beacon else {
            return puts.into_iter().map(|(k, _, d)| (k, d.encode())).collect();
        };
        let mut sent = self.sent.lock().unwrap_or_else(|p| p.into_inner());
        puts.into_iter()
            .filter_map(|(k, now, d)| {
                if !beacon.due(sent.get(&k), &now) {
                    return None;
                }
                sent.insert(k.clone(), now);
                Some((k, d.encode()))
            })
            .collect()
    }

    /// Forgets what was sent of `car`'s (a failed publish): all of it goes next time.
    fn unsent(&self, car: &str) {
        let state = self.layout.state_key(car);
        let objects = self.layout.surrounding_key(car, "");
        self.sent
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .retain(|k, _| *k != state && !k.starts_with(&objects));
    }

    /// The same, with `screen` instead of the default one.
    pub fn with_screen(mut self, screen: Screen) -> LeaseStore {
        self.screen = screen;
        self
    }

    /// The key of block `b`.
    pub fn block_key(&self, b: BlockId) -> &str {
        &self.block_keys[b.0 as usize]
    }

    /// The underlying store.
    pub fn kv(&self) -> &Arc<dyn Kv> {
        &self.kv
    }

    /// The key layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The intersection whose table this is.
    pub fn intersection(&self) -> &Intersection {
        &self.ix
    }

    /// Reads the whole table with each block's version. A value that cannot be trusted
    /// (it does not decode, or its leases break the table's invariants) quarantines its
    /// block (see [`crate::quarantine`]) and is recorded in [`LeaseStore::faults`]; a key
    /// that names no block of this intersection is recorded and left out.
    pub fn read(&self, ops: &mut OpCounts) -> Result<LeaseTable, StoreError> {
        let (kvs, _rev) = self
            .kv
            .get_prefix(&self.layout.lease_prefix(&self.ix.spec.name))?;
        ops.reads += 1;
        ops.read_bytes(
            kvs.iter().map(|kv| kv.key.len() + kv.value.len()).sum(),
            true,
        );
        Ok(self.decode_table(
            kvs.iter()
                .map(|kv| (kv.key.as_str(), kv.value.as_slice(), kv.mod_revision)),
        ))
    }

    /// The table from its block keys (key, value, mod revision), as a read or a
    /// [`crate::TableWatch`] has them; values that cannot be trusted as for a read.
    pub fn decode_table<'a>(
        &self,
        kvs: impl Iterator<Item = (&'a str, &'a [u8], i64)>,
    ) -> LeaseTable {
        let mut t = LeaseTable::new(self.ix.blocks.len());
        for (key, value, mod_revision) in kvs {
            let name = key.rsplit('/').next().unwrap_or_default();
            match self.block_ids.get(name) {
                Some(&b) => *t.block_mut(b) = self.decode_block(b, key, value, mod_revision),
                None => {
                    let why = format!("no block `{name}` in intersection `{}`", self.ix.spec.name);
                    self.quarantine().record(key, mod_revision, why);
                }
            }
        }
        t
    }

    /// Block `b` from its value at `revision`: as cached when that is unchanged, else
    /// decoded and screened; quarantined when it cannot be trusted.
    fn decode_block(&self, b: BlockId, key: &str, value: &[u8], revision: i64) -> BlockLeases {
        let i = b.0 as usize;
        let mut cache = self.decoded.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(c) = cache[i].as_ref().filter(|c| c.revision == revision) {
            return c.block.clone();
        }
        let mut quarantine = self.quarantine();
        if let Some(q) = quarantine.blocks[i]
            .as_ref()
            .filter(|q| q.revision == revision)
        {
            return q.held();
        }
        match self.trusted(value) {
            Ok(leases) => {
                let block = BlockLeases {
                    leases,
                    version: revision,
                };
                cache[i] = Some(Cached {
                    revision,
                    block: block.clone(),
                    doc: None,
                });
                quarantine.lift(b, key, revision);
                block
            }
            Err(why) => {
                let q = Quarantined {
                    revision,
                    last_read: cache[i]
                        .as_ref()
                        .map_or_else(Default::default, |c| c.block.leases.clone()),
                };
                let held = q.held();
                quarantine.blocks[i] = Some(q);
                quarantine.record(key, revision, why);
                held
            }
        }
    }

    /// A block's leases from its document, if they can be taken as they are.
    fn trusted(&self, value: &[u8]) -> Result<Arc<Vec<leaseway_core::Lease>>, String> {
        let doc: BlockDoc = serde_json::from_slice(value).map_err(|e| e.to_string())?;
        self.screen.check(&doc.leases)?;
        Ok(doc.leases)
    }

    fn quarantine(&self) -> std::sync::MutexGuard<'_, Quarantine> {
        self.quarantine.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Removes every lease of a connected car that `known` does not name (a lease only a
    /// forger could have written: the process that keeps the table knows every car of its
    /// run), in one guarded transaction; each block it changed recorded as a fault,
    /// repaired at that write. The table as committed, or `None` when there was none.
    pub fn evict_strangers(
        &self,
        watch: &mut Option<crate::TableWatch>,
        ops: &mut OpCounts,
        known: impl Fn(&leaseway_core::ParticipantId) -> bool,
    ) -> Result<Option<LeaseTable>, StoreError> {
        let stranger = |l: &leaseway_core::Lease| {
            l.kind == leaseway_core::ParticipantKind::V2v
                && !crate::quarantine::is_filler(l)
                && !known(&l.owner)
        };
        let table = self.table_watched(watch, ops)?;
        let found: Vec<(BlockId, i64, String)> = table
            .blocks
            .iter()
            .enumerate()
            .filter_map(|(i, bl)| {
                let names: Vec<&str> = bl
                    .leases
                    .iter()
                    .filter(|l| stranger(l))
                    .map(|l| l.owner.as_str())
                    .collect();
                (!names.is_empty()).then(|| (BlockId(i as u16), bl.version, names.join(", ")))
            })
            .collect();
        if found.is_empty() {
            return Ok(None);
        }
        let new = self.update_watched(watch, 20, ops, |tb| {
            for bl in &mut tb.blocks {
                if bl.leases.iter().any(&stranger) {
                    bl.leases_mut().retain(|l| !stranger(l));
                }
            }
        })?;
        let mut quarantine = self.quarantine();
        for (b, revision, names) in found {
            let key = self.block_key(b).to_string();
            quarantine.record(
                &key,
                revision,
                format!("leases of {names}, no car of this run: removed"),
            );
            let at = new.block(b).version;
            if let Some(f) = quarantine
                .faults
                .iter_mut()
                .find(|f| f.key == key && f.revision == revision)
            {
                f.repaired_at = Some(at);
            }
        }
        Ok(Some(new))
    }

    /// Every value found untrustworthy so far, in the order found, with the write that
    /// replaced it where one has.
    pub fn faults(&self) -> Vec<StoreFault> {
        self.quarantine().faults.clone()
    }

    /// Replaces every quarantined block's value by the leases this process last read
    /// there, in one transaction guarded by the bad values' revisions (see
    /// [`crate::quarantine`]). The table as committed; `None` when no block is
    /// quarantined. For the process that keeps the table (the co-simulation), once a step.
    pub fn repair(
        &self,
        watch: &mut Option<crate::TableWatch>,
        ops: &mut OpCounts,
    ) -> Result<Option<LeaseTable>, StoreError> {
        if self.quarantine().blocks.iter().all(Option::is_none) {
            return Ok(None);
        }
        let table = self.update_watched(watch, 20, ops, |tb| {
            for bl in &mut tb.blocks {
                bl.leases = written(&bl.leases);
            }
        })?;
        // A block that is no longer in quarantine in the table (rewritten, or gone) is not
        // held for any more.
        let mut quarantine = self.quarantine();
        for (q, bl) in quarantine.blocks.iter_mut().zip(&table.blocks) {
            if q.as_ref().is_some_and(|q| q.revision != bl.version) {
                *q = None;
            }
        }
        Ok(Some(table))
    }

    /// Block `b` of `table` as stored: its key and JSON document.
    pub fn block_doc(&self, b: BlockId, table: &LeaseTable) -> (String, Vec<u8>) {
        let key = self.block_key(b).to_string();
        (
            key,
            crate::json::block_doc(&written(&table.block(b).leases)),
        )
    }

    /// Block `b`'s document as `table` has it: the one this process committed when the
    /// block's version is that commit's (handed over: it is asked for once), else encoded.
    pub fn take_doc_as_written(&self, b: BlockId, table: &LeaseTable) -> Vec<u8> {
        let mut cache = self.decoded.lock().unwrap_or_else(|p| p.into_inner());
        match &mut cache[b.0 as usize] {
            Some(Cached {
                revision,
                doc: doc @ Some(_),
                ..
            }) if *revision == table.block(b).version => doc.take().expect("matched Some"),
            _ => {
                drop(cache);
                self.block_doc(b, table).1
            }
        }
    }

    /// Writes the blocks that differ between `read` and `new` in one transaction
    /// guarded by the versions in `read`.
    pub fn commit(
        &self,
        read: &LeaseTable,
        new: &LeaseTable,
        ops: &mut OpCounts,
    ) -> Result<CommitOutcome, StoreError> {
        let changed = read.changed_blocks(new);
        if changed.is_empty() {
            return Ok(CommitOutcome::Unchanged);
        }
        let mut guards = Vec::with_capacity(changed.len());
        let mut puts = Vec::with_capacity(changed.len());
        for &b in &changed {
            let (key, bytes) = self.block_doc(b, new);
            let v = read.block(b).version;
            guards.push(if v == 0 {
                Guard::Absent(key.clone())
            } else {
                Guard::ModRevision(key.clone(), v)
            });
            ops.wrote_leases(key.len() + bytes.len());
            puts.push((key, bytes));
        }
        ops.txns += 1;
        match self.kv.txn(&guards, &puts)? {
            Some(rev) => {
                // What this process wrote need not be decoded when it reads it back (the
                // key's mod revision is the transaction's).
                let mut cache = self.decoded.lock().unwrap_or_else(|p| p.into_inner());
                let mut quarantine = self.quarantine();
                for (b, (key, doc)) in changed.into_iter().zip(puts) {
                    quarantine.lift(b, &key, rev);
                    let block = BlockLeases {
                        leases: written(&new.block(b).leases),
                        version: rev,
                    };
                    if block.is_consistent() {
                        cache[b.0 as usize] = Some(Cached {
                            revision: rev,
                            block,
                            doc: Some(doc),
                        });
                    }
                }
                Ok(CommitOutcome::Committed(rev))
            }
            None => {
                ops.conflicts += 1;
                Ok(CommitOutcome::Conflict)
            }
        }
    }

    /// One agent step against the store: read, decide, commit; on a lost race read
    /// again and decide again (up to `attempts` times). Returns the decision that was
    /// committed, or an error; nothing is written unless the whole decision is.
    pub fn step(
        &self,
        sched: &Scheduler,
        now: Time,
        participants: &[Participant],
        attempts: u32,
        ops: &mut OpCounts,
    ) -> Result<Decision, StoreError> {
        for _ in 0..attempts.max(1) {
            let read = self.read(ops)?;
            let d = sched.decide(now, participants, &read);
            match self.commit(&read, &d.table, ops)? {
                CommitOutcome::Conflict => continue,
                CommitOutcome::Unchanged | CommitOutcome::Committed(_) => return Ok(d),
            }
        }
        Err(StoreError::Contended { attempts })
    }

    /// As [`LeaseStore::step`], starting from `cache` (the table as this process last
    /// read or wrote it) instead of a fresh read; the cache is updated with what was
    /// committed (new versions) and dropped on a lost race, so the retry reads. Agents
    /// that take turns in one process (the co-simulation's) save a read each; the
    /// guarded commit is the same, so nothing another writer changed is overwritten.
    pub fn step_cached(
        &self,
        cache: &mut Option<LeaseTable>,
        sched: &Scheduler,
        now: Time,
        participants: &[Participant],
        attempts: u32,
        ops: &mut OpCounts,
    ) -> Result<Decision, StoreError> {
        for _ in 0..attempts.max(1) {
            let read = match cache.take() {
                Some(t) => t,
                None => self.read(ops)?,
            };
            let d = sched.decide(now, participants, &read);
            match self.commit(&read, &d.table, ops)? {
                CommitOutcome::Conflict => continue,
                CommitOutcome::Unchanged => {
                    *cache = Some(read);
                    return Ok(d);
                }
                CommitOutcome::Committed(rev) => {
                    // The table read, with the blocks committed replaced (cloning only
                    // those: the decision's table goes back to the caller).
                    let mut t = read;
                    for b in t.changed_blocks(&d.table) {
                        *t.block_mut(b) = BlockLeases {
                            leases: written(&d.table.block(b).leases),
                            version: rev,
                        };
                    }
                    *cache = Some(t);
                    return Ok(d);
                }
            }
        }
        Err(StoreError::Contended { attempts })
    }

    /// As [`LeaseStore::step`], starting from the table as `watch` has delivered it (no
    /// read request; see [`LeaseStore::table_watched`]); what it commits is noted in the
    /// watch at once. A lost race (the watch lagged a writer) reads afresh for the retry.
    pub fn step_watched(
        &self,
        watch: &mut Option<crate::TableWatch>,
        sched: &Scheduler,
        now: Time,
        participants: &[Participant],
        attempts: u32,
        ops: &mut OpCounts,
    ) -> Result<Decision, StoreError> {
        self.commit_watched(
            watch,
            attempts,
            ops,
            |read| sched.decide(now, participants, read),
            |d| &d.table,
        )
        .map(|(_, d, _)| d)
    }

    /// Changes the table by `change` (applied to the table as `watch` has it, and again
    /// to a fresh read after a lost race) in one guarded transaction; returns the table
    /// as committed. For the co-simulation's own edits that are no agent's decision
    /// (a physical car's stand-in handing its blocks back).
    pub fn update_watched(
        &self,
        watch: &mut Option<crate::TableWatch>,
        attempts: u32,
        ops: &mut OpCounts,
        mut change: impl FnMut(&mut LeaseTable),
    ) -> Result<LeaseTable, StoreError> {
        let changed = |read: &LeaseTable| {
            let mut new = read.clone();
            change(&mut new);
            new
        };
        let (read, mut new, rev) = self.commit_watched(watch, attempts, ops, changed, |t| t)?;
        if let Some(rev) = rev {
            for b in read.changed_blocks(&new) {
                let bl = new.block_mut(b);
                bl.leases = written(&bl.leases);
                bl.version = rev;
            }
        }
        Ok(new)
    }

    /// The guarded loop of the watched writers: `decide` on the table as `watch` has it
    /// (on a fresh read after a lost race), commit the table `table_of` its result, note
    /// the commit in the watch. Returns the table it decided on, the result, and the
    /// revision committed at (`None`: nothing to write).
    fn commit_watched<R>(
        &self,
        watch: &mut Option<crate::TableWatch>,
        attempts: u32,
        ops: &mut OpCounts,
        mut decide: impl FnMut(&LeaseTable) -> R,
        table_of: impl Fn(&R) -> &LeaseTable,
    ) -> Result<(LeaseTable, R, Option<i64>), StoreError> {
        let mut read = self.table_watched(watch, ops)?;
        for _ in 0..attempts.max(1) {
            let r = decide(&read);
            match self.commit(&read, table_of(&r), ops)? {
                CommitOutcome::Conflict => read = self.read(ops)?,
                CommitOutcome::Unchanged => return Ok((read, r, None)),
                CommitOutcome::Committed(rev) => {
                    if let Some(w) = watch.as_mut() {
                        w.note_commit(self, &read, table_of(&r), rev);
                    }
                    return Ok((read, r, Some(rev)));
                }
            }
        }
        Err(StoreError::Contended { attempts })
    }

    /// Publishes a car's state.
    pub fn put_state(&self, st: &VehicleState, ops: &mut OpCounts) -> Result<(), StoreError> {
        let key = self.layout.state_key(&st.name);
        let v = crate::json::vehicle_state(st);
        ops.bytes_written += (key.len() + v.len()) as u64;
        ops.puts += 1;
        self.kv.put(&key, &v).map(|_| ())
    }

    /// Publishes a car's state and surroundings in one request (one etcd transaction);
    /// objects it published before and no longer reports are deleted in it (a vanished
    /// object is not left in the store as if still seen).
    pub fn publish(
        &self,
        st: &VehicleState,
        objects: &[(&str, SurroundingObject)],
        ops: &mut OpCounts,
    ) -> Result<(), StoreError> {
        let puts = self.due(self.car_puts(st, objects.iter().map(|(id, o)| (*id, o))));
        let ids: Vec<&str> = objects.iter().map(|(id, _)| *id).collect();
        let gone = self.gone(&st.name, &ids, ops)?;
        if puts.is_empty() && gone.is_empty() {
            return Ok(());
        }
        ops.bytes_written += puts
            .iter()
            .map(|(k, v)| (k.len() + v.len()) as u64)
            .sum::<u64>();
        let sent = if puts.len() + gone.len() <= MAX_TXN_OPS {
            ops.puts += 1;
            self.kv.txn_owned(&[], puts, &gone).map(|_| ())
        } else {
            self.send_chunked(&puts, &gone, ops)
        };
        if sent.is_err() {
            // Not known to be gone, nor known to be there: try them again next time.
            self.forget(&st.name);
            self.unsent(&st.name);
        }
        sent
    }

    /// A car's state and surrounding objects as puts, each with what it says, not yet
    /// encoded.
    fn car_puts<'a>(
        &self,
        st: &'a VehicleState,
        objects: impl Iterator<Item = (&'a str, &'a SurroundingObject)>,
    ) -> Vec<(String, Sent, Doc<'a>)> {
        let v = |a: [f64; 2]| leaseway_core::Vec2::new(a[0], a[1]);
        let mut puts = vec![(
            self.layout.state_key(&st.name),
            Sent {
                pos: v(st.location),
                vel: v(st.speed),
                time: st.time,
                what: What::Car {
                    kind: st.kind,
                    stage: st.stage,
                    path: st.path.clone(),
                },
            },
            Doc::State(st),
        )];
        for (id, o) in objects {
            puts.push((
                self.layout.surrounding_key(&st.name, id),
                Sent {
                    pos: v(o.location),
                    vel: v(o.speed),
                    time: o.time,
                    what: What::Object(o.kind),
                },
                Doc::Object(o),
            ));
        }
        puts
    }

    /// The surrounding keys of `car` published before and not in `now`; records `now`.
    fn gone(&self, car: &str, now: &[&str], ops: &mut OpCounts) -> Result<Vec<String>, StoreError> {
        let mut published = self.published.lock().unwrap_or_else(|p| p.into_inner());
        // Mostly a car sees what it saw a step ago: nothing to delete, nothing to record.
        if let Some(before) = published.get(car) {
            if before.len() == now.len() && now.iter().all(|id| before.contains(*id)) {
                return Ok(Vec::new());
            }
        }
        let now: std::collections::BTreeSet<String> = now.iter().map(|id| id.to_string()).collect();
        let before = match published.remove(car) {
            Some(b) => b,
            None => {
                let prefix = self.layout.surrounding_key(car, "");
                let (kvs, _) = self.kv.get_prefix(&prefix)?;
                ops.reads += 1;
                ops.bytes_read += kvs
                    .iter()
                    .map(|kv| (kv.key.len() + kv.value.len()) as u64)
                    .sum::<u64>();
                kvs.iter()
                    .filter_map(|kv| kv.key.strip_prefix(&prefix).map(String::from))
                    .collect()
            }
        };
        let gone: Vec<String> = before
            .difference(&now)
            .map(|id| self.layout.surrounding_key(car, id))
            .collect();
        published.insert(car.to_string(), now);
        // Deleted: sent in full if it is seen again.
        let mut sent = self.sent.lock().unwrap_or_else(|p| p.into_inner());
        for k in &gone {
            sent.remove(k);
        }
        Ok(gone)
    }

    fn forget(&self, car: &str) {
        self.published
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .remove(car);
    }

    /// Reads one JSON document; `None` if absent; a clear error if it does not decode.
    pub fn get_json<T: serde::de::DeserializeOwned>(
        &self,
        key: &str,
        ops: &mut OpCounts,
    ) -> Result<Option<T>, StoreError> {
        let (kvs, _) = self.kv.get_prefix(key)?;
        ops.reads += 1;
        let Some(kv) = kvs.into_iter().find(|x| x.key == key) else {
            return Ok(None);
        };
        ops.bytes_read += (kv.key.len() + kv.value.len()) as u64;
        serde_json::from_slice(&kv.value)
            .map(Some)
            .map_err(|e| StoreError::Decode {
                key: key.to_string(),
                why: e.to_string(),
            })
    }

    /// Writes one JSON document.
    pub fn put_json<T: Serialize>(
        &self,
        key: &str,
        value: &T,
        ops: &mut OpCounts,
    ) -> Result<(), StoreError> {
        let v = serde_json::to_vec(value).expect("documents serialize");
        ops.bytes_written += (key.len() + v.len()) as u64;
        ops.puts += 1;
        self.kv.put(key, &v).map(|_| ())
    }

    /// Publishes many cars' states and surroundings in as few requests as etcd allows
    /// (128 puts per transaction): what a co-simulation paced to the wall clock does with
    /// its simulated cars, whose one-request-per-car publishes would not fit a 100 ms step.
    pub fn publish_many(
        &self,
        cars: &[(VehicleState, Vec<(String, SurroundingObject)>)],
        ops: &mut OpCounts,
    ) -> Result<(), StoreError> {
        let mut puts = Vec::new();
        let mut gone = Vec::new();
        for (st, objects) in cars {
            puts.extend(
                self.due(self.car_puts(st, objects.iter().map(|(id, o)| (id.as_str(), o)))),
            );
            let ids: Vec<&str> = objects.iter().map(|(id, _)| id.as_str()).collect();
            gone.extend(self.gone(&st.name, &ids, ops)?);
        }
        ops.bytes_written += puts
            .iter()
            .map(|(k, v)| (k.len() + v.len()) as u64)
            .sum::<u64>();
        let sent = self.send_chunked(&puts, &gone, ops);
        if sent.is_err() {
            for (st, _) in cars {
                self.forget(&st.name);
                self.unsent(&st.name);
            }
        }
        sent
    }

    /// Unguarded puts, then deletes, as many transactions as etcd's limit of
    /// [`MAX_TXN_OPS`] operations each needs.
    fn send_chunked(
        &self,
        puts: &[(String, Vec<u8>)],
        gone: &[String],
        ops: &mut OpCounts,
    ) -> Result<(), StoreError> {
        for chunk in puts.chunks(MAX_TXN_OPS) {
            ops.puts += 1;
            self.kv.txn(&[], chunk)?;
        }
        for chunk in gone.chunks(MAX_TXN_OPS) {
            ops.puts += 1;
            self.kv.txn_with_deletes(&[], &[], chunk)?;
        }
        Ok(())
    }

    /// Watches the lease table for changes after revision `after`.
    pub fn watch(&self, after: i64) -> Result<Receiver<WatchEvent>, StoreError> {
        self.kv
            .watch_prefix(&self.layout.lease_prefix(&self.ix.spec.name), after)
    }
}

/// A car's value to put, encoded only when it goes.
enum Doc<'a> {
    State(&'a VehicleState),
    Object(&'a SurroundingObject),
}

impl Doc<'_> {
    fn encode(&self) -> Vec<u8> {
        match self {
            Doc::State(st) => crate::json::vehicle_state(st),
            Doc::Object(o) => crate::json::surrounding(o),
        }
    }
}
