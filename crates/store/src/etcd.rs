//! The etcd store (crate `etcd-client`), and starting / stopping an etcd of our own.

use crate::kv::{Guard, KeyValue, Kv, WatchEvent};
use crate::StoreError;
use etcd_client::{Client, Compare, CompareOp, EventType, GetOptions, Txn, TxnOp, WatchOptions};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::runtime::Runtime;

/// How often and how patiently a failed request is retried.
const ATTEMPTS: u32 = 4;
const FIRST_BACKOFF: Duration = Duration::from_millis(50);

/// A connection to an etcd cluster, with a blocking interface over a shared runtime
/// (the scheduler and the co-simulation loop are synchronous).
pub struct EtcdKv {
    rt: Arc<Runtime>,
    client: Client,
    endpoints: Vec<String>,
}

/// A runtime to share between many connections (one per simulated car).
pub fn shared_runtime() -> Result<Arc<Runtime>, StoreError> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map(Arc::new)
        .map_err(|e| StoreError::Unavailable {
            endpoint: "runtime".into(),
            why: e.to_string(),
        })
}

impl EtcdKv {
    /// Connects to `endpoints` (e.g. `http://127.0.0.1:2379`).
    pub fn connect(rt: Arc<Runtime>, endpoints: &[String]) -> Result<EtcdKv, StoreError> {
        let opts = etcd_client::ConnectOptions::new()
            .with_connect_timeout(Duration::from_secs(2))
            .with_timeout(Duration::from_secs(5));
        let client = rt
            .block_on(Client::connect(endpoints, Some(opts)))
            .map_err(|e| StoreError::Unavailable {
                endpoint: endpoints.join(","),
                why: e.to_string(),
            })?;
        Ok(EtcdKv {
            rt,
            client,
            endpoints: endpoints.to_vec(),
        })
    }

    /// Runs `f` with retries and exponential backoff on transport errors.
    fn retry<T, F, Fut>(&self, what: &str, f: F) -> Result<T, StoreError>
    where
        F: Fn(Client) -> Fut,
        Fut: std::future::Future<Output = Result<T, etcd_client::Error>>,
    {
        let mut wait = FIRST_BACKOFF;
        let mut last = String::new();
        for attempt in 1..=ATTEMPTS {
            match self.rt.block_on(f(self.client.clone())) {
                Ok(v) => return Ok(v),
                Err(e) => {
                    last = e.to_string();
                    tracing::warn!(endpoint = %self.endpoints.join(","), attempt, op = what, error = %last, "etcd request failed; retrying");
                    if attempt < ATTEMPTS {
                        std::thread::sleep(wait);
                        wait *= 2;
                    }
                }
            }
        }
        Err(StoreError::Unavailable {
            endpoint: self.endpoints.join(","),
            why: format!("{what}: {last}"),
        })
    }
}

impl Kv for EtcdKv {
    fn get_prefix(&self, prefix: &str) -> Result<(Vec<KeyValue>, i64), StoreError> {
        let p = prefix.to_string();
        let resp = self.retry("get", |mut c| {
            let p = p.clone();
            async move { c.get(p, Some(GetOptions::new().with_prefix())).await }
        })?;
        let rev = resp.header().map_or(0, |h| h.revision());
        let kvs = resp
            .kvs()
            .iter()
            .map(|kv| KeyValue {
                key: String::from_utf8_lossy(kv.key()).into_owned(),
                value: kv.value().to_vec(),
                mod_revision: kv.mod_revision(),
            })
            .collect();
        Ok((kvs, rev))
    }

    fn txn_with_deletes(
        &self,
        guards: &[Guard],
        puts: &[(String, Vec<u8>)],
        deletes: &[String],
    ) -> Result<Option<i64>, StoreError> {
        let cmps: Vec<Compare> = guards
            .iter()
            .map(|g| match g {
                Guard::ModRevision(k, r) => Compare::mod_revision(k.clone(), CompareOp::Equal, *r),
                Guard::Absent(k) => Compare::create_revision(k.clone(), CompareOp::Equal, 0),
            })
            .collect();
        let ops: Vec<TxnOp> = puts
            .iter()
            .map(|(k, v)| TxnOp::put(k.clone(), v.clone(), None))
            .chain(deletes.iter().map(|k| TxnOp::delete(k.clone(), None)))
            .collect();
        // A retried transaction that had in fact been applied fails its guards the
        // second time; the caller then re-reads and finds its own write.
        let resp = self.retry("txn", |mut c| {
            let txn = Txn::new().when(cmps.clone()).and_then(ops.clone());
            async move { c.txn(txn).await }
        })?;
        Ok(resp
            .succeeded()
            .then(|| resp.header().map_or(0, |h| h.revision())))
    }

    fn put(&self, key: &str, value: &[u8]) -> Result<i64, StoreError> {
        let (k, v) = (key.to_string(), value.to_vec());
        let resp = self.retry("put", |mut c| {
            let (k, v) = (k.clone(), v.clone());
            async move { c.put(k, v, None).await }
        })?;
        Ok(resp.header().map_or(0, |h| h.revision()))
    }

    fn watch_prefix(&self, prefix: &str, after: i64) -> Result<Receiver<WatchEvent>, StoreError> {
        let p = prefix.to_string();
        let mut stream = self.retry("watch", |mut c| {
            let p = p.clone();
            async move {
                c.watch(
                    p,
                    Some(
                        WatchOptions::new()
                            .with_prefix()
                            .with_start_revision(after + 1),
                    ),
                )
                .await
            }
        })?;
        let (tx, rx) = channel();
        let endpoint = self.endpoints.join(",");
        self.rt.spawn(async move {
            loop {
                match stream.message().await {
                    Ok(Some(resp)) => {
                        for ev in resp.events() {
                            let Some(kv) = ev.kv() else { continue };
                            let value =
                                (ev.event_type() == EventType::Put).then(|| kv.value().to_vec());
                            let we = WatchEvent {
                                key: String::from_utf8_lossy(kv.key()).into_owned(),
                                value,
                                revision: kv.mod_revision(),
                            };
                            if tx.send(we).is_err() {
                                return;
                            }
                        }
                    }
                    Ok(None) => return,
                    Err(e) => {
                        tracing::warn!(%endpoint, error = %e, "etcd watch ended");
                        return;
                    }
                }
            }
        });
        Ok(rx)
    }

    fn describe(&self) -> String {
        format!("etcd at {}", self.endpoints.join(","))
    }
}

/// An etcd of our own: a single member on free loopback ports with a temporary data
/// directory (on tmpfs where there is one), stopped by pid and removed when dropped.
pub struct EtcdServer {
    child: Child,
    data_dir: PathBuf,
    /// Its client URL.
    pub client_url: String,
}

/// The etcd leaseway starts: `$LEASEWAY_ETCD` (e.g. `etcd` for the one on PATH), else the
/// project's etcd 3.5 (`scripts/etcd35.sh`, from Debian trixie's packages), else `etcd` on
/// PATH.
pub fn etcd_binary() -> String {
    if let Ok(b) = std::env::var("LEASEWAY_ETCD") {
        return b;
    }
    let project = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../.cache/etcd-3.5/usr/bin/etcd"
    );
    if std::path::Path::new(project).is_file() {
        return project.to_string();
    }
    "etcd".into()
}

/// What keeps leaseway's own etcd bounded in memory over a long run (its data directory is
/// on tmpfs): history compacted to the last 30 s (a table is rewritten many times a
/// second; nothing reads an older revision: watches start at a fresh read), a snapshot
/// every 10,000 entries with two snapshots and two WAL files kept, and the quota set
/// (etcd's default, said here) so a run that still outgrows it fails loudly.
pub const BOUNDED: &[&str] = &[
    "--auto-compaction-mode",
    "periodic",
    "--auto-compaction-retention",
    "30s",
    "--snapshot-count",
    "10000",
    "--max-snapshots",
    "2",
    "--max-wals",
    "2",
    "--quota-backend-bytes",
    "2147483648",
];

/// Removes the data directories under `base` that etcds of dead processes left (a run
/// killed by SIGKILL or a timeout cannot remove its own; on tmpfs they stay in memory
/// until reboot). A directory is its process's while that process lives: one of a pid
/// now taken by another process is left, which errs on the side of keeping it.
fn sweep_dead_data_dirs(base: &std::path::Path) {
    let Ok(entries) = std::fs::read_dir(base) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(pid) = name
            .to_str()
            .and_then(|n| n.strip_prefix("leaseway-etcd-"))
            .and_then(|rest| rest.split('-').next())
            .and_then(|pid| pid.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !std::path::Path::new(&format!("/proc/{pid}")).exists() {
            match std::fs::remove_dir_all(e.path()) {
                Ok(()) => {
                    tracing::info!(dir = %e.path().display(), "removed a dead run's etcd data directory")
                }
                Err(err) => {
                    tracing::warn!(dir = %e.path().display(), error = %err, "cannot remove a dead run's etcd data directory")
                }
            }
        }
    }
}

/// Two distinct free loopback ports (both probed before either is released).
fn free_ports() -> Result<(u16, u16), StoreError> {
    let bind = || {
        let l = std::net::TcpListener::bind("127.0.0.1:0")?;
        let port = l.local_addr()?.port();
        Ok::<_, std::io::Error>((l, port))
    };
    let err = |e: std::io::Error| StoreError::Unavailable {
        endpoint: "127.0.0.1:0".into(),
        why: e.to_string(),
    };
    let (_a, cp) = bind().map_err(err)?;
    let (_b, pp) = bind().map_err(err)?;
    Ok((cp, pp))
}

impl EtcdServer {
    /// Starts `etcd` (from PATH, or `$LEASEWAY_ETCD`) and waits until it answers.
    pub fn start() -> Result<EtcdServer, StoreError> {
        // A free port can be taken by another process between the probe and etcd's bind
        // (tests start etcds in parallel): etcd then exits at once. Try fresh ports then.
        let mut tries = 0;
        loop {
            match Self::start_once() {
                Err(StoreError::Unavailable { why, .. })
                    if why.starts_with("etcd exited at start") && tries < 2 =>
                {
                    tries += 1;
                }
                r => return r,
            }
        }
    }

    fn start_once() -> Result<EtcdServer, StoreError> {
        let bin = etcd_binary();
        let base = if std::path::Path::new("/dev/shm").is_dir() {
            PathBuf::from("/dev/shm")
        } else {
            std::env::temp_dir()
        };
        sweep_dead_data_dirs(&base);
        static SEQ: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = SEQ.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let data_dir = base.join(format!("leaseway-etcd-{}-{n}", std::process::id()));
        let (cp, pp) = free_ports()?;
        let client_url = format!("http://127.0.0.1:{cp}");
        let peer_url = format!("http://127.0.0.1:{pp}");
        let child = Command::new(&bin)
            .args(["--name", "leaseway", "--data-dir"])
            .arg(&data_dir)
            .args([
                "--listen-client-urls",
                &client_url,
                "--advertise-client-urls",
                &client_url,
            ])
            .args([
                "--listen-peer-urls",
                &peer_url,
                "--initial-advertise-peer-urls",
                &peer_url,
            ])
            .args([
                "--initial-cluster",
                &format!("leaseway={peer_url}"),
                "--log-level",
                "error",
            ])
            .args(BOUNDED)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| StoreError::Unavailable {
                endpoint: bin.clone(),
                why: format!(
                    "cannot start etcd ({e}); run scripts/setup.sh to install Debian's etcd-server"
                ),
            })?;
        let mut server = EtcdServer {
            child,
            data_dir,
            client_url,
        };
        let deadline = Instant::now() + Duration::from_secs(15);
        loop {
            if std::net::TcpStream::connect(("127.0.0.1", cp)).is_ok() {
                return Ok(server);
            }
            if let Ok(Some(status)) = server.child.try_wait() {
                return Err(StoreError::Unavailable {
                    endpoint: server.client_url.clone(),
                    why: format!("etcd exited at start: {status}"),
                });
            }
            if Instant::now() > deadline {
                return Err(StoreError::Unavailable {
                    endpoint: server.client_url.clone(),
                    why: "etcd did not start within 15 s".into(),
                });
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Its pid.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Stops it: SIGTERM, then SIGKILL after 3 s (a leader may ignore SIGTERM a while).
    pub fn stop(&mut self) {
        if let Ok(Some(_)) = self.child.try_wait() {
            return;
        }
        // SAFETY: sending a signal to our own child by pid has no memory effects.
        unsafe {
            libc::kill(self.child.id() as i32, libc::SIGTERM);
        }
        let deadline = Instant::now() + Duration::from_secs(3);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for EtcdServer {
    fn drop(&mut self) {
        self.stop();
        let _ = std::fs::remove_dir_all(&self.data_dir);
    }
}
