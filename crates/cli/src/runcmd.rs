//! `leaseway run SCENARIO`: one scenario, its runs, its expectations.

use crate::cli::{BackendArg, RunArgs, SimArgs, StoreArgs, StoreKind};
use anyhow::{Context, Result};
use leaseway_cosim::run::StartSumo;
use leaseway_cosim::scenario::{PolicyName, Scenario};
use leaseway_cosim::{run_scenario, RunOptions};
use leaseway_store::{shared_runtime, EtcdCluster, EtcdKv, EtcdServer, Kv, MemoryKv, ServerTls};
use leaseway_sumo::{find_sumo_home, SumoBackend, SumoLaunch};
use std::sync::Arc;

/// The store for a run: a memory store, an etcd of our own, or a cluster to join.
/// The server (if ours) is stopped when this is dropped.
pub struct Store {
    pub kv: Arc<dyn Kv>,
    /// Where the etcd members serve their `/metrics` page over plain HTTP: their client
    /// URLs, or for an etcd of our own over TLS its own metrics ports (none for the memory
    /// store).
    pub metrics_urls: Vec<String>,
    _server: Option<EtcdServer>,
    _cluster: Option<EtcdCluster>,
}

pub fn open_store(a: &StoreArgs) -> Result<Store> {
    Ok(match a.kind {
        StoreKind::Memory => Store {
            kv: Arc::new(MemoryKv::new()),
            metrics_urls: Vec::new(),
            _server: None,
            _cluster: None,
        },
        StoreKind::Etcd => {
            let (mut server, mut cluster) = (None, None);
            let own_tls = match &a.etcd_tls {
                Some(dir) => {
                    Some(ServerTls::from_dir(dir).map_err(|e| anyhow::anyhow!("--etcd-tls {e}"))?)
                }
                None => None,
            };
            let (urls, metrics_urls) = if !a.etcd.is_empty() {
                (a.etcd.clone(), a.etcd.clone())
            } else if a.etcd_members > 1 {
                let c = EtcdCluster::start_with(a.etcd_members.into(), own_tls.as_ref())
                    .with_context(|| {
                        format!(
                            "starting {} etcd members (run scripts/setup.sh)",
                            a.etcd_members
                        )
                    })?;
                let u = (c.client_urls(), c.metrics_urls());
                cluster = Some(c);
                u
            } else {
                let s = EtcdServer::start_with(own_tls.as_ref())
                    .context("starting etcd (is etcd-server installed? run scripts/setup.sh)")?;
                let u = (vec![s.client_url.clone()], vec![s.metrics_url.clone()]);
                server = Some(s);
                u
            };
            let mut access = a.auth.access()?;
            if let Some(t) = &own_tls {
                access.tls = Some(t.client().map_err(|e| anyhow::anyhow!("--etcd-tls {e}"))?);
            }
            let kv = EtcdKv::connect_as(shared_runtime()?, &urls, access)
                .with_context(|| format!("connecting to etcd at {}", urls.join(",")))?;
            Store {
                kv: Arc::new(kv),
                metrics_urls,
                _server: server,
                _cluster: cluster,
            }
        }
    })
}

pub fn backend_name(a: &SimArgs) -> Result<BackendArg> {
    match a.backend {
        Some(b @ (BackendArg::Libsumo | BackendArg::LibsumoCpp)) if !cfg!(feature = "libsumo") => {
            anyhow::bail!("--backend {}: this leaseway was built without libsumo: build with `cargo build --release --features libsumo` (run.sh does), or pass --backend traci", b.name())
        }
        Some(b) => Ok(b),
        None if cfg!(feature = "libsumo") => Ok(BackendArg::Libsumo),
        None => Ok(BackendArg::Traci),
    }
}

/// A SUMO starter for the chosen backend.
pub fn starter(b: BackendArg) -> Result<Box<StartSumo<'static>>> {
    let home = find_sumo_home().context("finding SUMO")?;
    Ok(match b {
        BackendArg::Traci => Box::new(move |l: &SumoLaunch| {
            l.start_traci(&home)
                .map(|t| Box::new(t) as Box<dyn SumoBackend>)
        }),
        BackendArg::Libsumo => libsumo_starter(home, false),
        BackendArg::LibsumoCpp => libsumo_starter(home, true),
    })
}

#[cfg(feature = "libsumo")]
fn libsumo_starter(home: std::path::PathBuf, cpp: bool) -> Box<StartSumo<'static>> {
    Box::new(move |l: &SumoLaunch| {
        if cpp {
            leaseway_libsumo::LibsumoCppBackend::start(l, &home)
                .map(|t| Box::new(t) as Box<dyn SumoBackend>)
        } else {
            leaseway_libsumo::LibsumoBackend::start(l, &home)
                .map(|t| Box::new(t) as Box<dyn SumoBackend>)
        }
    })
}

#[cfg(not(feature = "libsumo"))]
fn libsumo_starter(_home: std::path::PathBuf, _cpp: bool) -> Box<StartSumo<'static>> {
    Box::new(|_l: &SumoLaunch| {
        Err(leaseway_sumo::SumoError::Start(
            "built without libsumo".into(),
        ))
    })
}

pub fn load(path: &std::path::Path, a: &SimArgs) -> Result<Scenario> {
    let mut sc = Scenario::load(path)?;
    if let Some(s) = a.seed {
        sc.seed = s;
    }
    if let Some(d) = a.duration {
        anyhow::ensure!(
            d > 0.0 && d <= leaseway_cosim::scenario::MAX_DURATION_S,
            "--duration must be a positive number of seconds, at most {} (a week), got {d}",
            leaseway_cosim::scenario::MAX_DURATION_S
        );
        sc.duration_s = d;
    }
    if let Some(e) = a.emergency_stops {
        sc.emergency_stops = match e {
            crate::cli::EmergencyStopsArg::Physical => {
                leaseway_cosim::scenario::EmergencyStops::Physical
            }
            crate::cli::EmergencyStopsArg::Instant => {
                leaseway_cosim::scenario::EmergencyStops::Instant
            }
        };
    }
    if let Some(j) = a.junction {
        sc.at_junction(j.junction())
            .map_err(|why| anyhow::anyhow!("--junction {}: {why}", j.name()))?;
    }
    sc.with_flows(a.demand, a.penetration)
        .map_err(|why| anyhow::anyhow!("--demand/--penetration: {why}"))?;
    if let Some(p) = a.perception {
        sc.perception.mode = match p {
            crate::cli::PerceptionArg::Truth => leaseway_cosim::sensing::PerceptionMode::Truth,
            crate::cli::PerceptionArg::Sensors => leaseway_cosim::sensing::PerceptionMode::Sensors,
        };
    }
    sc.perception.turn_signals |= a.turn_signals;
    Ok(sc)
}

/// `--policy` names leaseway's policy: refused beside `--junction` of SUMO's own.
pub fn policy_needs_leaseway(
    policy: bool,
    junction: Option<crate::cli::JunctionArg>,
) -> Result<()> {
    match junction {
        Some(j) if policy && j != crate::cli::JunctionArg::Leaseway => anyhow::bail!(
            "--policy runs at a leaseway junction, not with --junction {}",
            j.name()
        ),
        _ => Ok(()),
    }
}

pub fn run(a: RunArgs) -> Result<std::process::ExitCode> {
    let policy = a
        .policy
        .as_deref()
        .map(PolicyName::parse)
        .transpose()
        .map_err(anyhow::Error::msg)
        .context("--policy")?;
    policy_needs_leaseway(policy.is_some(), a.sim.junction)?;
    let sc = load(&a.scenario, &a.sim)?;
    let backend = backend_name(&a.sim)?;
    let mut start = starter(backend)?;
    let store = open_store(&a.sim.store)?;
    let opt = RunOptions {
        kv: store.kv.clone(),
        prefix: format!("{}/{}", a.sim.store.prefix, sc.name),
        out: &a.out,
        policy,
        backend: backend.name(),
        monitor: &crate::progress::Bars::new(),
        trace: crate::progress::trace_from_env(),
        leftovers: a.sim.store.leftovers.leftovers(),
    };
    let report = run_scenario(&sc, &opt, &mut *start)
        .with_context(|| format!("scenario {}", a.scenario.display()))?;
    print!("{}", report.summary());
    println!("\nreport: {}", a.out.join("report.json").display());
    let failed: Vec<_> = report
        .expectations
        .iter()
        .filter(|e| !e.holds)
        .map(|e| e.name.as_str())
        .collect();
    if failed.is_empty() {
        Ok(std::process::ExitCode::SUCCESS)
    } else {
        eprintln!(
            "leaseway: {} expectation(s) failed: {}",
            failed.len(),
            failed.join("; ")
        );
        Ok(std::process::ExitCode::from(1))
    }
}
