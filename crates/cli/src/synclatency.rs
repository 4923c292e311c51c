//! Sync latency for the scaling study: how long a lease change takes from the moment its
//! writer sends it to the moment a watcher of the table has it. The study's store is
//! wrapped so that each guarded write that commits notes when it was sent; a watch of
//! the same table, on a thread of its own, notes when each revision arrived.

use leaseway_store::{Guard, KeyValue, Kv, Outages, StoreError, WatchEvent};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A store that notes when each committed transaction was sent.
pub struct Timed {
    kv: Arc<dyn Kv>,
    sent: Mutex<Vec<(i64, Instant)>>,
}

impl Timed {
    pub fn new(kv: Arc<dyn Kv>) -> Timed {
        Timed {
            kv,
            sent: Mutex::new(Vec::new()),
        }
    }

    fn note(
        &self,
        t0: Instant,
        r: Result<Option<i64>, StoreError>,
    ) -> Result<Option<i64>, StoreError> {
        if let Ok(Some(rev)) = r {
            self.sent
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .push((rev, t0));
        }
        r
    }
}

impl Kv for Timed {
    fn get_prefix(&self, prefix: &str) -> Result<(Vec<KeyValue>, i64), StoreError> {
        self.kv.get_prefix(prefix)
    }
    fn txn_with_deletes(
        &self,
        guards: &[Guard],
        puts: &[(String, Vec<u8>)],
        deletes: &[String],
    ) -> Result<Option<i64>, StoreError> {
        let t0 = Instant::now();
        self.note(t0, self.kv.txn_with_deletes(guards, puts, deletes))
    }
    fn txn_owned(
        &self,
        guards: &[Guard],
        puts: Vec<(String, Vec<u8>)>,
        deletes: &[String],
    ) -> Result<Option<i64>, StoreError> {
        let t0 = Instant::now();
        self.note(t0, self.kv.txn_owned(guards, puts, deletes))
    }
    fn put(&self, key: &str, value: &[u8]) -> Result<i64, StoreError> {
        self.kv.put(key, value)
    }
    fn watch_prefix(&self, prefix: &str, after: i64) -> Result<Receiver<WatchEvent>, StoreError> {
        self.kv.watch_prefix(prefix, after)
    }
    fn describe(&self) -> String {
        self.kv.describe()
    }
    fn outages(&self) -> Outages {
        self.kv.outages()
    }
}

/// A watch of one prefix noting when each revision first arrived.
pub struct Watcher {
    stop: Arc<AtomicBool>,
    seen: Arc<Mutex<HashMap<i64, Instant>>>,
    thread: std::thread::JoinHandle<()>,
}

impl Watcher {
    /// Watches `prefix` of `kv` from its present revision on.
    pub fn start(kv: &dyn Kv, prefix: &str) -> Result<Watcher, StoreError> {
        let (_, rev) = kv.get_prefix(prefix)?;
        let rx = kv.watch_prefix(prefix, rev)?;
        let stop = Arc::new(AtomicBool::new(false));
        let seen = Arc::new(Mutex::new(HashMap::new()));
        let (s, m) = (stop.clone(), seen.clone());
        let thread = std::thread::spawn(move || loop {
            match rx.recv_timeout(Duration::from_millis(50)) {
                Ok(ev) => {
                    let now = Instant::now();
                    m.lock()
                        .unwrap_or_else(|p| p.into_inner())
                        .entry(ev.revision)
                        .or_insert(now);
                }
                Err(RecvTimeoutError::Timeout) if !s.load(Ordering::Relaxed) => {}
                Err(_) => return,
            }
        });
        Ok(Watcher { stop, seen, thread })
    }

    /// Waits until the watch has every revision `timed` committed (for at most `patience`:
    /// a watch that ended early leaves revisions unseen, which the result counts), stops
    /// it, and pairs each commit with its arrival.
    pub fn finish(self, timed: &Timed, patience: Duration) -> SyncLatency {
        let sent = std::mem::take(&mut *timed.sent.lock().unwrap_or_else(|p| p.into_inner()));
        let last = sent.iter().map(|(r, _)| *r).max();
        let deadline = Instant::now() + patience;
        while let Some(last) = last {
            let has = self
                .seen
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .contains_key(&last);
            if has || Instant::now() > deadline || self.thread.is_finished() {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        self.stop.store(true, Ordering::Relaxed);
        let _ = self.thread.join();
        let seen = self.seen.lock().unwrap_or_else(|p| p.into_inner());
        let mut ms: Vec<f64> = sent
            .iter()
            .filter_map(|(rev, t0)| {
                seen.get(rev)
                    .map(|t| t.saturating_duration_since(*t0).as_secs_f64() * 1e3)
            })
            .collect();
        ms.sort_by(f64::total_cmp);
        SyncLatency {
            committed: sent.len(),
            seen: ms.len(),
            p50_ms: quantile(&ms, 0.5),
            p99_ms: quantile(&ms, 0.99),
        }
    }
}

/// Sent-to-seen times of one run's lease commits.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct SyncLatency {
    /// Transactions that committed.
    pub committed: usize,
    /// Of them, those the watch delivered.
    pub seen: usize,
    /// Median sent-to-seen time, ms.
    pub p50_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
}

/// The `q` quantile of sorted `xs` (nearest rank); 0 for none.
fn quantile(xs: &[f64], q: f64) -> f64 {
    if xs.is_empty() {
        return 0.0;
    }
    let i = ((q * xs.len() as f64).ceil() as usize).clamp(1, xs.len()) - 1;
    xs[i]
}

#[cfg(test)]
mod tests {
    use super::*;
    use leaseway_store::MemoryKv;

    #[test]
    fn every_commit_is_paired_with_its_arrival_at_the_watch() {
        let timed = Timed::new(Arc::new(MemoryKv::new()));
        let w = Watcher::start(&timed, "/p/").unwrap();
        for i in 0..20 {
            let key = format!("/p/{i}");
            timed
                .txn(&[Guard::Absent(key.clone())], &[(key, b"x".to_vec())])
                .unwrap();
        }
        // A lost race is not a commit.
        let lost = timed.txn(
            &[Guard::Absent("/p/0".into())],
            &[("/p/0".into(), b"y".to_vec())],
        );
        assert_eq!(lost.unwrap(), None);
        // A plain put (a state, not a lease change) is not timed.
        timed.put("/q/1", b"z").unwrap();
        let s = w.finish(&timed, Duration::from_secs(10));
        assert_eq!((s.committed, s.seen), (20, 20));
        assert!(s.p50_ms >= 0.0 && s.p99_ms >= s.p50_ms, "{s:?}");
    }

    #[test]
    fn quantiles_are_nearest_rank() {
        let xs: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile(&xs, 0.5), 50.0);
        assert_eq!(quantile(&xs, 0.99), 99.0);
        assert_eq!(quantile(&[], 0.5), 0.0);
    }
}
