//! The co-simulation of leaseway's scheduler with SUMO: scenario files, the demand
//! leaseway writes for SUMO, the per-car agents, collision checks and reports.
#![deny(missing_docs)]
// `!(x > 0.0)` is how the checks here reject NaN as well as non-positive values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod budget;
pub mod demand;
pub mod monitor;
pub mod pacing;
pub mod perception;
pub mod physical;
pub mod qcars;
pub mod report;
pub mod run;
pub mod scenario;
pub mod sensing;
pub mod served;
pub mod spec;
mod tally;
pub mod timeline;
pub mod world;

use leaseway_store::Kv;
use monitor::{Monitor, TraceOptions};
use report::{evaluate, ScenarioReport};
use run::{CoSim, RunEdges, RunError, StartSumo};
use scenario::{PolicyName, Scenario};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// How to run a scenario.
pub struct RunOptions<'a> {
    /// The store.
    pub kv: Arc<dyn Kv>,
    /// Key prefix for this invocation.
    pub prefix: String,
    /// Output directory.
    pub out: &'a Path,
    /// Overrides the scenario's runs with one run of this policy.
    pub policy: Option<PolicyName>,
    /// Name of the SUMO backend, for the report.
    pub backend: String,
    /// Progress, notices and traces.
    pub monitor: &'a dyn Monitor,
    /// Which traces the monitor gets.
    pub trace: TraceOptions,
    /// What to do with an earlier run's keys under a run's prefix.
    pub leftovers: Leftovers,
}

pub use leaseway_store::Leftovers;

/// Applies `what` to the keys under `prefix`.
fn leftovers(kv: &dyn Kv, prefix: &str, what: Leftovers) -> Result<(), RunError> {
    leaseway_store::leftovers(kv, prefix, what).map_err(|e| match e {
        leaseway_store::LeftoversError::Store(source) => RunError::Store {
            run: prefix.to_string(),
            t: 0.0,
            source,
        },
        found => RunError::Input(found.to_string()),
    })
}

/// Runs every variant of `sc`, evaluates the expectations, writes `report.json`
/// (each run's SUMO outputs in `out/{run}/`).
pub fn run_scenario(
    sc: &Scenario,
    opt: &RunOptions,
    start: &mut StartSumo,
) -> Result<ScenarioReport, RunError> {
    let variants = sc.variants(opt.policy);
    let mut runs = BTreeMap::new();
    let mut order = Vec::new();
    let dir_of = |v: &scenario::Variant| {
        if variants.len() == 1 {
            opt.out.to_path_buf()
        } else {
            opt.out.join(&v.name)
        }
    };
    for v in &variants {
        let dir = dir_of(v);
        let prefix = format!("{}/{}", opt.prefix, v.name);
        leftovers(&*opt.kv, &prefix, opt.leftovers)?;
        let edges = RunEdges {
            kv: opt.kv.clone(),
            prefix: &prefix,
            out_dir: &dir,
            start: &mut *start,
            monitor: opt.monitor,
            trace: &opt.trace,
        };
        let mut r = CoSim::start(sc, v, edges)?.run()?;
        r.backend = opt.backend.clone();
        order.push(v.name.clone());
        runs.insert(v.name.clone(), r);
    }
    let lock = variants
        .iter()
        .find(|v| {
            v.junction == scenario::Junction::Leaseway
                && v.policy == PolicyName::Lock
                && v.communication
        })
        .map(|v| v.name.clone());
    let mut savings = BTreeMap::new();
    if let Some(l) = lock.and_then(|l| runs[&l].crossing_time_s) {
        for v in variants.iter().filter(|v| {
            v.junction == scenario::Junction::Leaseway
                && v.policy != PolicyName::Lock
                && v.communication
        }) {
            if let Some(c) = runs[&v.name].crossing_time_s {
                let s = 1.0 - c / l;
                savings.insert(v.name.clone(), s);
                runs.get_mut(&v.name).expect("run").lease_saving_vs_lock = Some(s);
            }
        }
    }
    let primary = runs[&order[0]].clone();
    let mut report = ScenarioReport {
        scenario: sc.name.clone(),
        policy: primary
            .policy
            .clone()
            .unwrap_or_else(|| primary.name.clone()),
        store: opt.kv.describe(),
        backend: opt.backend.clone(),
        seed: sc.seed,
        primary,
        lease_saving_vs_lock: savings,
        runs,
        expectations: Vec::new(),
        order,
    };
    let json = serde_json::to_value(&report).expect("reports serialize");
    report.expectations = evaluate(&json, &sc.expect);
    let path = opt.out.join("report.json");
    std::fs::create_dir_all(opt.out)
        .map_err(|e| RunError::Input(format!("creating {}: {e}", opt.out.display())))?;
    std::fs::write(
        &path,
        serde_json::to_string_pretty(&report).expect("reports serialize"),
    )
    .map_err(|e| RunError::Input(format!("writing {}: {e}", path.display())))?;
    let read = |p: std::path::PathBuf| {
        std::fs::read_to_string(&p)
            .map_err(|e| RunError::Input(format!("reading {}: {e}", p.display())))
    };
    let mut pictures = Vec::new();
    for v in &variants {
        pictures.push(timeline::RunPictures {
            run: v.name.clone(),
            timeline: read(dir_of(v).join("timeline.svg"))?,
            delays: read(dir_of(v).join("delays.svg"))?,
        });
    }
    let html = timeline::report_html(
        &format!("leaseway: {} (seed {})", sc.name, sc.seed),
        &report.summary(),
        &pictures,
    );
    let page = opt.out.join("report.html");
    std::fs::write(&page, html)
        .map_err(|e| RunError::Input(format!("writing {}: {e}", page.display())))?;
    Ok(report)
}

/// SUMO alone on the scenario's demand and its first run's network: SUMO steps, nothing
/// else. Returns (simulated seconds, wall seconds). The baseline of the co-simulation
/// benchmark.
/// With `read`, every vehicle and person is also read each step (what any coupling must do).
pub fn sumo_alone(
    sc: &Scenario,
    out: &Path,
    start: &mut StartSumo,
    read: bool,
) -> Result<(f64, f64), RunError> {
    // Timed over the same span as a co-simulated run's wall_seconds (network read and
    // demand written included), so the ratio measures the coupling alone.
    let wall = std::time::Instant::now();
    let v = &sc.variants(None)[0];
    let net_file = sc.network(v.junction);
    let net = leaseway_sumo::netfile::NetInfo::read(&net_file, "C")
        .map_err(|e| RunError::Input(e.to_string()))?;
    std::fs::create_dir_all(out)
        .map_err(|e| RunError::Input(format!("creating {}: {e}", out.display())))?;
    let routes = out.join("routes.rou.xml");
    std::fs::write(&routes, demand::routes_xml(sc, &net, v.junction))
        .map_err(|e| RunError::Input(e.to_string()))?;
    let launch = leaseway_sumo::SumoLaunch {
        net: net_file,
        routes: vec![routes],
        step_s: sc.step_s,
        seed: sc.seed,
        end_s: sc.duration_s,
        out_dir: out.to_path_buf(),
    };
    let err = |t: f64| {
        move |source| RunError::Sumo {
            run: "sumo-alone".into(),
            t,
            source,
        }
    };
    let mut sim = start(&launch).map_err(err(0.0))?;
    let steps = (sc.duration_s / sc.step_s).round() as u64;
    let mut t = 0.0;
    for _ in 0..steps {
        t = sim.step().map_err(err(t))?;
        if read {
            std::hint::black_box(sim.vehicles().map_err(err(t))?);
            std::hint::black_box(sim.persons().map_err(err(t))?);
        }
        if t > 1.0 && sim.min_expected().map_err(err(t))? == 0 {
            break;
        }
    }
    sim.close().map_err(err(t))?;
    Ok((t, wall.elapsed().as_secs_f64()))
}
