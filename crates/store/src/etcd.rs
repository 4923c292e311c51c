//! The etcd store (crate `etcd-client`), and starting / stopping an etcd of our own.

use crate::kv::{Guard, KeyValue, Kv, Outages, WatchEvent};
use crate::StoreError;
use etcd_client::{Client, Compare, CompareOp, EventType, GetOptions, Txn, TxnOp, WatchOptions};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::runtime::Runtime;

/// How long a request keeps trying (every member, with backoff) before the store counts
/// as unavailable: longer than a leader election and a member's restart, so a run rides
/// them out; a step waits meanwhile (simulated time does not advance).
pub const RETRY_BUDGET: Duration = Duration::from_secs(20);
const FIRST_BACKOFF: Duration = Duration::from_millis(50);
const MAX_BACKOFF: Duration = Duration::from_millis(1000);
/// One request to one member: a paused member is given up on after this.
const REQUEST_TIMEOUT: Duration = Duration::from_secs(2);

/// A connection to an etcd cluster, with a blocking interface over a shared runtime
/// (the scheduler and the co-simulation loop are synchronous). One client per member:
/// requests go to the member that answered last; a member that fails is left for the
/// next (a member that is down, paused or restarting is not asked again and again, and a
/// member down at the start is connected to once it is back).
pub struct EtcdKv {
    rt: Arc<Runtime>,
    members: Vec<Member>,
    /// The member requests go to.
    current: std::sync::atomic::AtomicUsize,
    endpoints: Vec<String>,
    access: Access,
    outages: std::sync::Mutex<Outages>,
    /// How long one request keeps trying, ms ([`RETRY_BUDGET`] unless told).
    budget_ms: std::sync::atomic::AtomicU64,
}

/// One member's endpoint and its client, once connected.
struct Member {
    endpoint: String,
    client: tokio::sync::Mutex<Option<Client>>,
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

/// An etcd user and its password (for an etcd with authentication on). Its `Debug`
/// shows the user only.
#[derive(Clone)]
pub struct Credentials {
    /// The user.
    pub user: String,
    /// Its password.
    pub password: String,
}

impl std::fmt::Debug for Credentials {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Credentials({}, password hidden)", self.user)
    }
}

impl Credentials {
    /// `user` with the password in the first line of `file` (a file, not an argument:
    /// command lines are visible to every user of the machine).
    pub fn from_file(user: &str, file: &std::path::Path) -> Result<Credentials, String> {
        let text = std::fs::read_to_string(file).map_err(|e| format!("{}: {e}", file.display()))?;
        let password = text.lines().next().unwrap_or_default().to_string();
        if password.is_empty() {
            return Err(format!("{}: no password in its first line", file.display()));
        }
        Ok(Credentials {
            user: user.to_string(),
            password,
        })
    }
}

/// TLS to etcd: the CA that signed its certificate, and this client's certificate and
/// key where etcd asks for one (`--client-cert-auth`). PEM files.
#[derive(Clone)]
pub struct Tls {
    ca: Vec<u8>,
    identity: Option<(Vec<u8>, Vec<u8>)>,
}

impl std::fmt::Debug for Tls {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Tls(client certificate: {})", self.identity.is_some())
    }
}

impl Tls {
    /// From PEM files: the CA, and the client's certificate and key (both or neither).
    pub fn from_files(
        ca: &std::path::Path,
        identity: Option<(&std::path::Path, &std::path::Path)>,
    ) -> Result<Tls, String> {
        let read =
            |p: &std::path::Path| std::fs::read(p).map_err(|e| format!("{}: {e}", p.display()));
        Ok(Tls {
            ca: read(ca)?,
            identity: match identity {
                Some((cert, key)) => Some((read(cert)?, read(key)?)),
                None => None,
            },
        })
    }
}

/// The certificates leaseway's own etcd serves with, in one directory as
/// `scripts/etcd-certs.sh DIR` makes them: `ca.pem`, `server.pem` and `server.key` for
/// etcd (to its clients, and each member to the others: the server certificate is for
/// both ends), `client.pem` and `client.key` for leaseway's own connection. Clients must
/// show a certificate the CA signed, and so must peers.
#[derive(Clone, Debug)]
pub struct ServerTls {
    dir: PathBuf,
}

impl ServerTls {
    /// The certificates in `dir`; an error naming the first file missing.
    pub fn from_dir(dir: &std::path::Path) -> Result<ServerTls, String> {
        for f in [
            "ca.pem",
            "server.pem",
            "server.key",
            "client.pem",
            "client.key",
        ] {
            if !dir.join(f).is_file() {
                return Err(format!(
                    "{}: no {f} (scripts/etcd-certs.sh {} makes them)",
                    dir.display(),
                    dir.display()
                ));
            }
        }
        Ok(ServerTls {
            dir: dir.to_path_buf(),
        })
    }

    /// TLS for a client of this etcd, with the directory's client certificate.
    pub fn client(&self) -> Result<Tls, String> {
        let f = |n: &str| self.dir.join(n);
        Tls::from_files(&f("ca.pem"), Some((&f("client.pem"), &f("client.key"))))
    }

    /// etcd's arguments for serving its clients and peers over TLS.
    fn args(&self) -> Vec<std::ffi::OsString> {
        let f = |n: &str| self.dir.join(n).into_os_string();
        let mut a = Vec::new();
        for (prefix, auth) in [
            ("--", "--client-cert-auth"),
            ("--peer-", "--peer-client-cert-auth"),
        ] {
            for (flag, file) in [
                ("cert-file", "server.pem"),
                ("key-file", "server.key"),
                ("trusted-ca-file", "ca.pem"),
            ] {
                a.push(format!("{prefix}{flag}").into());
                a.push(f(file));
            }
            a.push(auth.into());
        }
        a
    }

    /// A loopback URL on `port`: `https://` with TLS, else `http://`.
    pub(crate) fn url(tls: Option<&ServerTls>, port: u16) -> String {
        let scheme = if tls.is_some() { "https" } else { "http" };
        format!("{scheme}://127.0.0.1:{port}")
    }
}

/// How to reach an etcd that asks for more than a connection: a user, TLS, or both.
#[derive(Clone, Debug, Default)]
pub struct Access {
    /// The user to act as.
    pub user: Option<Credentials>,
    /// TLS (endpoints then are `https://`).
    pub tls: Option<Tls>,
}

pub(crate) fn options(access: &Access) -> etcd_client::ConnectOptions {
    let mut o = etcd_client::ConnectOptions::new()
        .with_connect_timeout(REQUEST_TIMEOUT)
        .with_timeout(REQUEST_TIMEOUT);
    if let Some(c) = &access.user {
        o = o.with_user(c.user.clone(), c.password.clone());
    }
    if let Some(t) = &access.tls {
        let mut tls = etcd_client::TlsOptions::new()
            .ca_certificate(etcd_client::Certificate::from_pem(&t.ca));
        if let Some((cert, key)) = &t.identity {
            tls = tls.identity(etcd_client::Identity::from_pem(cert, key));
        }
        o = o.with_tls(tls);
    }
    o
}

/// Errors no retry changes: the request itself is refused.
pub(crate) fn refused(e: &etcd_client::Error) -> bool {
    // InvalidArgument ("user name is empty"), PermissionDenied, Unauthenticated.
    let code =
        matches!(e, etcd_client::Error::GRpcStatus(s) if matches!(s.code() as i32, 3 | 7 | 16));
    // A TLS handshake etcd or we refused (no client certificate, an unknown CA): rustls
    // says so only in the transport error's text.
    let text = e.to_string();
    code || [
        "CertificateRequired",
        "UnknownCA",
        "BadCertificate",
        "invalid peer certificate",
    ]
    .iter()
    .any(|w| text.contains(w))
}

impl EtcdKv {
    /// Connects to `endpoints` (e.g. `http://127.0.0.1:2379`, one per member): at least
    /// one must answer now; the others are connected to when first needed.
    pub fn connect(rt: Arc<Runtime>, endpoints: &[String]) -> Result<EtcdKv, StoreError> {
        EtcdKv::connect_as(rt, endpoints, Access::default())
    }

    /// As [`EtcdKv::connect`], with `access`' user and TLS.
    pub fn connect_as(
        rt: Arc<Runtime>,
        endpoints: &[String],
        access: Access,
    ) -> Result<EtcdKv, StoreError> {
        let members: Vec<Member> = endpoints
            .iter()
            .map(|e| Member {
                endpoint: e.clone(),
                client: tokio::sync::Mutex::new(None),
            })
            .collect();
        let mut why = Vec::new();
        let mut first = None;
        for (i, m) in members.iter().enumerate() {
            match rt.block_on(Client::connect(
                [m.endpoint.as_str()],
                Some(options(&access)),
            )) {
                Ok(c) => {
                    *m.client.blocking_lock() = Some(c);
                    first.get_or_insert(i);
                }
                Err(e) if refused(&e) => {
                    return Err(StoreError::Refused {
                        endpoint: m.endpoint.clone(),
                        why: e.to_string(),
                    })
                }
                Err(e) => why.push(format!("{}: {e}", m.endpoint)),
            }
        }
        let Some(first) = first else {
            return Err(StoreError::Unavailable {
                endpoint: endpoints.join(","),
                why: why.join("; "),
            });
        };
        for w in &why {
            tracing::warn!(member = %w, "an etcd member is not reachable; its peers serve meanwhile");
        }
        Ok(EtcdKv {
            rt,
            members,
            current: std::sync::atomic::AtomicUsize::new(first),
            endpoints: endpoints.to_vec(),
            access,
            outages: Default::default(),
            budget_ms: std::sync::atomic::AtomicU64::new(RETRY_BUDGET.as_millis() as u64),
        })
    }

    /// From now on each request gives up after `budget` (a physical car's agent, which
    /// must command its car every period, stops the car instead of waiting out an
    /// election; its set-up waits as long as a run's).
    pub fn set_retry_budget(&self, budget: Duration) {
        self.budget_ms.store(
            budget.as_millis() as u64,
            std::sync::atomic::Ordering::Relaxed,
        );
    }

    fn budget(&self) -> Duration {
        Duration::from_millis(self.budget_ms.load(std::sync::atomic::Ordering::Relaxed))
    }

    /// Member `i`'s client, connecting to it if need be.
    async fn client(&self, i: usize) -> Result<Client, etcd_client::Error> {
        let mut held = self.members[i].client.lock().await;
        if let Some(c) = held.as_ref() {
            return Ok(c.clone());
        }
        let c = Client::connect(
            [self.members[i].endpoint.as_str()],
            Some(options(&self.access)),
        )
        .await?;
        *held = Some(c.clone());
        Ok(c)
    }

    /// Runs `f` against the current member; on an error, against the next one, with
    /// backoff, until it succeeds or [`RETRY_BUDGET`] has passed. Reads are idempotent; a
    /// guarded transaction tried again after it was in fact applied fails its guards, and
    /// the caller's re-read finds its own write; an unguarded put applied twice writes the
    /// same value.
    fn retry<T, F, Fut>(&self, what: &str, f: F) -> Result<T, StoreError>
    where
        F: Fn(Client) -> Fut,
        Fut: std::future::Future<Output = Result<T, etcd_client::Error>>,
    {
        use std::sync::atomic::Ordering;
        let began = Instant::now();
        let budget = self.budget();
        let mut wait = FIRST_BACKOFF;
        let mut failures = 0u64;
        loop {
            let i = self.current.load(Ordering::Relaxed);
            let r = self.rt.block_on(async {
                let limit = REQUEST_TIMEOUT.min(budget);
                let tried = async {
                    let c = self.client(i).await?;
                    f(c).await
                };
                match tokio::time::timeout(limit, tried).await {
                    Ok(r) => r,
                    Err(_) => Err(etcd_client::Error::IoError(std::io::Error::new(
                        std::io::ErrorKind::TimedOut,
                        format!("no answer within {} ms", limit.as_millis()),
                    ))),
                }
            });
            let e = match r {
                Ok(v) => {
                    if failures > 0 {
                        self.note_outage(failures, began.elapsed());
                    }
                    return Ok(v);
                }
                Err(e) if refused(&e) => {
                    return Err(StoreError::Refused {
                        endpoint: self.members[i].endpoint.clone(),
                        why: format!("{what}: {e}"),
                    })
                }
                Err(e) => e,
            };
            failures += 1;
            let m = &self.members[i].endpoint;
            if failures == 1 || failures.is_power_of_two() {
                tracing::warn!(member = %m, op = what, failures, error = %e, "etcd request failed; trying the next member");
            }
            if began.elapsed() >= budget {
                self.note_outage(failures, began.elapsed());
                return Err(StoreError::Unavailable {
                    endpoint: self.endpoints.join(","),
                    why: format!(
                        "{what}: no member answered within {:.1} s ({failures} tries; last, {m}: {e})",
                        budget.as_secs_f64()
                    ),
                });
            }
            let next = (i + 1) % self.members.len();
            if next != i
                && self
                    .current
                    .compare_exchange(i, next, Ordering::Relaxed, Ordering::Relaxed)
                    .is_ok()
            {
                self.outages
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .failovers += 1;
            }
            // A member whose request failed is connected to afresh when next asked.
            *self.members[i].client.blocking_lock() = None;
            // Each member once at full speed, then with backoff.
            if failures as usize >= self.members.len() {
                std::thread::sleep(wait);
                wait = (wait * 2).min(MAX_BACKOFF);
            }
        }
    }

    fn note_outage(&self, failures: u64, waited: Duration) {
        let mut o = self.outages.lock().unwrap_or_else(|p| p.into_inner());
        o.retries += failures;
        o.waited_s += waited.as_secs_f64();
        o.longest_s = o.longest_s.max(waited.as_secs_f64());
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
                    Ok(Some(resp)) if resp.canceled() => {
                        // A start revision etcd has compacted away (or a watch it
                        // dropped): the watcher reads afresh.
                        tracing::warn!(%endpoint, compacted = resp.compact_revision(), reason = resp.cancel_reason(), "etcd cancelled a watch");
                        return;
                    }
                    Ok(Some(resp)) => {
                        // etcd sends a revision's events in one response (it splits
                        // responses only between revisions), so the last event of each
                        // revision in it is the last of that revision.
                        let events = resp.events();
                        let revision_of = |i: usize| {
                            events
                                .get(i)
                                .and_then(|e| e.kv())
                                .map(|kv| kv.mod_revision())
                        };
                        for (i, ev) in events.iter().enumerate() {
                            let Some(kv) = ev.kv() else { continue };
                            let value =
                                (ev.event_type() == EventType::Put).then(|| kv.value().to_vec());
                            let we = WatchEvent {
                                key: String::from_utf8_lossy(kv.key()).into_owned(),
                                value,
                                revision: kv.mod_revision(),
                                last_of_revision: revision_of(i + 1) != Some(kv.mod_revision()),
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

    fn outages(&self) -> Outages {
        *self.outages.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// An etcd of our own: a single member on free loopback ports with a temporary data
/// directory (on tmpfs where there is one), stopped by pid and removed when dropped.
pub struct EtcdServer {
    child: Child,
    data_dir: PathBuf,
    /// Its client URL.
    pub client_url: String,
    /// Where its `/metrics` page is served over plain HTTP: the client URL, or under TLS
    /// a loopback port of its own.
    pub metrics_url: String,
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
pub(crate) fn sweep_dead_data_dirs(base: &std::path::Path) {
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

/// How to start one etcd member.
pub(crate) struct EtcdMember<'a> {
    pub name: &'a str,
    pub data_dir: &'a std::path::Path,
    pub client_url: &'a str,
    pub peer_url: &'a str,
    /// Every member's `name=peer_url`.
    pub initial_cluster: &'a str,
    /// TLS to its clients and peers (its URLs are then `https://`).
    pub tls: Option<&'a ServerTls>,
    /// Where it serves `/metrics` over plain HTTP: its client URL, or under TLS (whose
    /// client URL's page wants a client certificate) a port of its own.
    pub metrics_url: &'a str,
}

/// Starts member `m` ([`etcd_binary`], [`BOUNDED`], loopback URLs, quiet).
pub(crate) fn spawn_member(m: &EtcdMember) -> Result<Child, StoreError> {
    let bin = etcd_binary();
    Command::new(&bin)
        .args(["--name", m.name, "--data-dir"])
        .arg(m.data_dir)
        .args(["--listen-client-urls", m.client_url])
        .args(["--advertise-client-urls", m.client_url])
        .args(["--listen-peer-urls", m.peer_url])
        .args(["--initial-advertise-peer-urls", m.peer_url])
        .args(["--initial-cluster", m.initial_cluster])
        .args([
            "--initial-cluster-token",
            "leaseway",
            "--log-level",
            "error",
        ])
        .args(BOUNDED)
        .args(m.tls.map(ServerTls::args).unwrap_or_default())
        .args(
            m.tls
                .map(|_| ["--listen-metrics-urls", m.metrics_url])
                .into_iter()
                .flatten(),
        )
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| StoreError::Unavailable {
            endpoint: bin.clone(),
            why: format!("cannot start etcd ({e}); run scripts/setup.sh"),
        })
}

/// A data directory of this process's for a new etcd member (on tmpfs where there is
/// one), the dead predecessors' swept away first.
pub(crate) fn new_data_dir() -> PathBuf {
    let base = if std::path::Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    sweep_dead_data_dirs(&base);
    static SEQ: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = SEQ.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    base.join(format!("leaseway-etcd-{}-{n}", std::process::id()))
}

/// Where a member with client URL `client_url` serves `/metrics` over plain HTTP: that
/// URL without TLS; with it, loopback `port` (given to etcd as `--listen-metrics-urls`).
pub(crate) fn metrics_url(tls: Option<&ServerTls>, client_url: &str, port: u16) -> String {
    match tls {
        None => client_url.to_string(),
        Some(_) => format!("http://127.0.0.1:{port}"),
    }
}

/// `N` distinct free loopback ports (all probed before any is released): a member's
/// client, peer and metrics ports.
pub(crate) fn free_ports<const N: usize>() -> Result<[u16; N], StoreError> {
    let err = |e: std::io::Error| StoreError::Unavailable {
        endpoint: "127.0.0.1:0".into(),
        why: e.to_string(),
    };
    let held = (0..N)
        .map(|_| std::net::TcpListener::bind("127.0.0.1:0").map_err(err))
        .collect::<Result<Vec<_>, _>>()?;
    let mut ports = [0; N];
    for (p, l) in ports.iter_mut().zip(&held) {
        *p = l.local_addr().map_err(err)?.port();
    }
    Ok(ports)
}

impl EtcdServer {
    /// Starts `etcd` (from PATH, or `$LEASEWAY_ETCD`) and waits until it answers.
    pub fn start() -> Result<EtcdServer, StoreError> {
        EtcdServer::start_with(None)
    }

    /// As [`EtcdServer::start`], serving over TLS with `tls`' certificates if given.
    pub fn start_with(tls: Option<&ServerTls>) -> Result<EtcdServer, StoreError> {
        // A free port can be taken by another process between the probe and etcd's bind
        // (tests start etcds in parallel): etcd then exits at once. Try fresh ports then.
        let mut tries = 0;
        loop {
            match Self::start_once(tls) {
                Err(StoreError::Unavailable { why, .. })
                    if why.starts_with("etcd exited at start") && tries < 2 =>
                {
                    tries += 1;
                }
                r => return r,
            }
        }
    }

    fn start_once(tls: Option<&ServerTls>) -> Result<EtcdServer, StoreError> {
        let data_dir = new_data_dir();
        let [cp, pp, mp] = free_ports()?;
        let client_url = ServerTls::url(tls, cp);
        let peer_url = ServerTls::url(tls, pp);
        let metrics_url = metrics_url(tls, &client_url, mp);
        let child = spawn_member(&EtcdMember {
            name: "leaseway",
            data_dir: &data_dir,
            client_url: &client_url,
            peer_url: &peer_url,
            initial_cluster: &format!("leaseway={peer_url}"),
            tls,
            metrics_url: &metrics_url,
        })?;
        let mut server = EtcdServer {
            child,
            data_dir,
            client_url,
            metrics_url,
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
