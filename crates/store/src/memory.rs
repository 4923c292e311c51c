//! An in-memory store with etcd's transaction and revision semantics.

use crate::kv::{Guard, KeyValue, Kv, WatchEvent};
use crate::StoreError;
use rustc_hash::FxHashMap;
use std::collections::BTreeSet;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Mutex;

#[derive(Default)]
struct Inner {
    revision: i64,
    /// Value and mod revision by key: a hash map, because most writes replace a key's
    /// value (a car's state every step) and long keys with a shared prefix made every
    /// ordered lookup a dozen long comparisons. (Fx: SipHash of the long keys cost more
    /// than the rest of the lookup.)
    data: FxHashMap<String, (Vec<u8>, i64)>,
    /// The same keys in order, for prefix reads (changed only when a key comes or goes).
    order: BTreeSet<String>,
    watchers: Vec<(String, Sender<WatchEvent>)>,
}

/// A store in this process: for unit tests and fast studies.
#[derive(Default)]
pub struct MemoryKv {
    inner: Mutex<Inner>,
}

impl MemoryKv {
    /// An empty store at revision 1 (etcd starts there too).
    pub fn new() -> MemoryKv {
        MemoryKv {
            inner: Mutex::new(Inner {
                revision: 1,
                ..Inner::default()
            }),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        // A panic elsewhere while holding the lock leaves consistent data: every
        // mutation below completes before it can panic.
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Inner {
    /// The keys under `prefix` in order, with value and mod revision.
    fn under<'a>(
        &'a self,
        prefix: &'a str,
    ) -> impl Iterator<Item = (&'a String, &'a (Vec<u8>, i64))> + 'a {
        self.order
            .range::<str, _>((
                std::ops::Bound::Included(prefix),
                std::ops::Bound::Unbounded,
            ))
            .take_while(move |k| k.starts_with(prefix))
            .map(|k| (k, &self.data[k]))
    }

    /// Whether every guard holds now.
    fn holds(&self, guards: &[Guard]) -> bool {
        guards.iter().all(|gd| match gd {
            Guard::ModRevision(k, r) => self.data.get(k).is_some_and(|(_, m)| m == r),
            Guard::Absent(k) => !self.data.contains_key(k),
        })
    }

    /// Removes `deletes` that are there (one revision with the puts, as etcd: a delete of
    /// a key that is not there changes nothing).
    fn apply_with_deletes(&mut self, puts: Vec<(String, Vec<u8>)>, deletes: &[String]) -> i64 {
        let present: Vec<String> = deletes
            .iter()
            .filter(|k| self.data.contains_key(*k))
            .cloned()
            .collect();
        if !deletes.is_empty() && puts.is_empty() && present.is_empty() {
            return self.revision;
        }
        self.revision += 1;
        let rev = self.revision;
        // The keys changed, in order; a put's value is read back from the data when sent.
        let mut changed: Vec<String> = Vec::with_capacity(puts.len() + present.len());
        for (k, v) in puts {
            match self.data.get_mut(&k) {
                Some(held) => *held = (v, rev),
                None => {
                    self.order.insert(k.clone());
                    self.data.insert(k.clone(), (v, rev));
                }
            }
            changed.push(k);
        }
        for k in present {
            self.data.remove(&k);
            self.order.remove(&k);
            changed.push(k);
        }
        let data = &self.data;
        // Each watcher gets the changes under its prefix, in order, the last one marked
        // (a watcher whose receiver is gone is dropped).
        self.watchers.retain(|(p, tx)| {
            let under = |k: &String| k.starts_with(p.as_str());
            let last = changed.iter().rposition(under);
            changed
                .iter()
                .enumerate()
                .filter(|(_, k)| under(k))
                .all(|(i, k)| {
                    tx.send(WatchEvent {
                        key: k.clone(),
                        value: data.get(k).map(|(v, _)| v.clone()),
                        revision: rev,
                        last_of_revision: Some(i) == last,
                    })
                    .is_ok()
                })
        });
        rev
    }
}

impl Kv for MemoryKv {
    fn get_prefix(&self, prefix: &str) -> Result<(Vec<KeyValue>, i64), StoreError> {
        let g = self.lock();
        let kvs = g
            .under(prefix)
            .map(|(k, (v, r))| KeyValue {
                key: k.clone(),
                value: v.clone(),
                mod_revision: *r,
            })
            .collect();
        Ok((kvs, g.revision))
    }

    fn txn_with_deletes(
        &self,
        guards: &[Guard],
        puts: &[(String, Vec<u8>)],
        deletes: &[String],
    ) -> Result<Option<i64>, StoreError> {
        self.txn_owned(guards, puts.to_vec(), deletes)
    }

    fn txn_owned(
        &self,
        guards: &[Guard],
        puts: Vec<(String, Vec<u8>)>,
        deletes: &[String],
    ) -> Result<Option<i64>, StoreError> {
        let mut g = self.lock();
        if !g.holds(guards) {
            return Ok(None);
        }
        Ok(Some(g.apply_with_deletes(puts, deletes)))
    }

    fn put(&self, key: &str, value: &[u8]) -> Result<i64, StoreError> {
        Ok(self
            .lock()
            .apply_with_deletes(vec![(key.to_string(), value.to_vec())], &[]))
    }

    fn watch_prefix(&self, prefix: &str, after: i64) -> Result<Receiver<WatchEvent>, StoreError> {
        let (tx, rx) = channel();
        let mut g = self.lock();
        // As etcd: every change after revision `after`. This store keeps no history, so
        // a key changed since then is sent once, as it is now (etcd would send each
        // change; the last one, which is what a mirror keeps, is the same).
        for (k, (v, r)) in g.under(prefix) {
            if *r > after {
                let _ = tx.send(WatchEvent {
                    key: k.clone(),
                    value: Some(v.clone()),
                    revision: *r,
                    last_of_revision: true,
                });
            }
        }
        g.watchers.push((prefix.to_string(), tx));
        Ok(rx)
    }

    fn describe(&self) -> String {
        "memory store".into()
    }
}
