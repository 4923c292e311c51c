//! `leaseway sweep SCENARIO --seeds 1-48`: one scenario over many seeds, each a `leaseway
//! run` of its own (SUMO's state is per process), several at once; then what a single seed
//! cannot say: how many pass, how many vehicles are served, colliding pairs by kind, kerb
//! contacts, hard braking, the spread of the delay.

use crate::cli::{StoreKind, SweepArgs};
use anyhow::{bail, Context, Result};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Seeds from `1-48`, `1,5,9` or both (`1-8,12`), in order, each once.
pub fn parse_seeds(spec: &str) -> Result<Vec<u64>> {
    let mut out = Vec::new();
    for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let num = |s: &str| {
            s.trim()
                .parse::<u64>()
                .with_context(|| format!("--seeds `{spec}`: `{s}` is not a seed (a whole number)"))
        };
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (num(a)?, num(b)?);
                if a > b {
                    bail!("--seeds `{spec}`: the range {a}-{b} runs backwards");
                }
                out.extend(a..=b);
            }
            None => out.push(num(part)?),
        }
    }
    if out.is_empty() {
        bail!("--seeds `{spec}`: no seeds");
    }
    let mut seen = std::collections::BTreeSet::new();
    out.retain(|s| seen.insert(*s));
    Ok(out)
}

/// Who a participant is, from the ids leaseway's demand writes (`v2v.*`, `non-v2v.*`,
/// `ped.*`; a physical car is connected too).
fn kind(id: &str) -> &'static str {
    if id.starts_with("v2v.") || id.starts_with("qcar") || id.starts_with("physical") {
        "connected"
    } else if id.starts_with("non-v2v.") {
        "non-V2V"
    } else if id.starts_with("ped.") {
        "pedestrian"
    } else {
        "other"
    }
}

/// A colliding pair's kind, e.g. "connected x non-V2V" (kinds in a fixed order).
pub fn pair_kind(line: &str) -> String {
    let mut ids = line.split_whitespace();
    let (a, b) = (ids.next().unwrap_or(""), ids.nth(1).unwrap_or(""));
    let order = ["connected", "non-V2V", "pedestrian", "other"];
    let mut k = [kind(a), kind(b)];
    k.sort_by_key(|x| order.iter().position(|o| o == x));
    format!("{} x {}", k[0], k[1])
}

/// One seed's outcome.
#[derive(Debug, Serialize)]
pub struct SeedRow {
    pub seed: u64,
    /// `run`'s exit status: 0 every expectation held, 1 one failed, 2 an error.
    pub exit: i32,
    /// Why it could not run (exit 2), from its log.
    pub error: Option<String>,
    /// Vehicles the demand generated up to the end of the run.
    pub vehicles: u64,
    /// Of those, never inserted by SUMO.
    pub undeparted: u64,
    pub arrived: u64,
    pub mean_delay_s: f64,
    /// Over every generated vehicle, arrived or not.
    pub mean_delay_all_s: f64,
    /// The longest time with vehicles about and none arriving.
    pub longest_without_arrival_s: f64,
    /// Stops per arrived vehicle.
    pub stops_per_vehicle: f64,
    /// Fuel per vehicle-km, g/km.
    pub fuel_g_per_km: Option<f64>,
    /// Arrived vehicles per hour.
    pub throughput_veh_per_h: f64,
    /// Lease overlaps (0 at SUMO's junctions).
    pub overlaps: u64,
    /// Where the connected cars' delay went (report.json `delay_budget`).
    pub delay_budget: serde_json::Value,
    /// The share of the block-time connected cars' leases held in force that a car's body
    /// was on the block (`leases.block_time`; none without connected leases).
    pub block_time_used: Option<f64>,
    pub colliding_pairs: Vec<String>,
    pub kerb_contacts: usize,
    pub braking_steps_over: u64,
    pub max_decel: f64,
    pub failed: Vec<String>,
}

pub fn row(seed: u64, exit: i32, dir: &Path) -> SeedRow {
    let mut r = SeedRow {
        seed,
        exit,
        error: None,
        vehicles: 0,
        undeparted: 0,
        arrived: 0,
        mean_delay_s: f64::NAN,
        mean_delay_all_s: f64::NAN,
        longest_without_arrival_s: f64::NAN,
        stops_per_vehicle: f64::NAN,
        fuel_g_per_km: None,
        throughput_veh_per_h: f64::NAN,
        overlaps: 0,
        delay_budget: serde_json::Value::Null,
        block_time_used: None,
        colliding_pairs: Vec::new(),
        kerb_contacts: 0,
        braking_steps_over: 0,
        max_decel: 0.0,
        failed: Vec::new(),
    };
    let report = std::fs::read_to_string(dir.join("report.json"))
        .ok()
        .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok());
    let Some(j) = report.filter(|_| exit != 2) else {
        let log = std::fs::read_to_string(dir.join("run.log")).unwrap_or_default();
        r.error = Some(
            log.lines()
                .rev()
                .find(|l| l.contains("error"))
                .unwrap_or("no report.json written")
                .to_string(),
        );
        return r;
    };
    let u = |v: &serde_json::Value| v.as_u64().unwrap_or(0);
    r.vehicles = u(&j["demand"]["generated"]);
    r.undeparted = u(&j["demand"]["undeparted"]);
    r.arrived = u(&j["arrived"]);
    r.mean_delay_s = j["mean_delay_s"].as_f64().unwrap_or(f64::NAN);
    r.mean_delay_all_s = j["demand"]["mean_delay_all_s"].as_f64().unwrap_or(f64::NAN);
    r.longest_without_arrival_s = j["demand"]["longest_without_arrival_s"]
        .as_f64()
        .unwrap_or(f64::NAN);
    r.stops_per_vehicle = j["demand"]["stops_per_vehicle"]
        .as_f64()
        .unwrap_or(f64::NAN);
    r.fuel_g_per_km = j["demand"]["fuel_g_per_km"].as_f64();
    r.throughput_veh_per_h = j["throughput_veh_per_h"].as_f64().unwrap_or(f64::NAN);
    r.overlaps = u(&j["leases"]["overlaps"]);
    r.delay_budget = j["delay_budget"].clone();
    let block_time = &j["leases"]["block_time"];
    r.block_time_used = match (block_time["on_s"].as_f64(), block_time["held_s"].as_f64()) {
        (Some(on), Some(held)) if held > 0.0 => Some(on / held),
        _ => None,
    };
    let strings = |v: &serde_json::Value| -> Vec<String> {
        v.as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|x| x.as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default()
    };
    r.colliding_pairs = strings(&j["colliding_pairs"]);
    r.kerb_contacts = strings(&j["kerb_contacts"]).len();
    r.braking_steps_over = u(&j["braking"]["steps_over"]);
    r.max_decel = j["braking"]["max_decel"].as_f64().unwrap_or(0.0);
    r.failed = j["expectations"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter(|e| e["holds"] != true)
                .filter_map(|e| e["name"].as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default();
    r
}

/// The command line of one seed's run.
fn run_args(a: &SweepArgs, seed: u64, dir: &Path) -> Vec<String> {
    let mut v = vec![
        "run".to_string(),
        a.scenario.display().to_string(),
        "--out".into(),
        dir.display().to_string(),
        "--seed".into(),
        seed.to_string(),
        "--store".into(),
        a.store.name(),
    ];
    if let Some(b) = a.backend {
        v.extend(["--backend".into(), b.name().to_string()]);
    }
    if let Some(d) = a.duration {
        v.extend(["--duration".into(), d.to_string()]);
    }
    if let Some(p) = &a.policy {
        v.extend(["--policy".into(), p.clone()]);
    }
    if let Some(e) = a.emergency_stops {
        v.extend(["--emergency-stops".into(), e.name().to_string()]);
    }
    if let Some(j) = a.junction {
        v.extend(["--junction".into(), j.name().to_string()]);
    }
    if let Some(d) = a.demand {
        v.extend(["--demand".into(), d.to_string()]);
    }
    if let Some(p) = a.penetration {
        v.extend(["--penetration".into(), p.to_string()]);
    }
    if a.turn_signals {
        v.push("--turn-signals".into());
    }
    v
}

pub fn run(a: SweepArgs) -> Result<std::process::ExitCode> {
    let seeds = parse_seeds(&a.seeds)?;
    if !a.scenario.is_file() {
        bail!("scenario {}: no such file", a.scenario.display());
    }
    crate::runcmd::policy_needs_leaseway(a.policy.is_some(), a.junction)?;
    // Checked once here rather than failing in every run.
    crate::runcmd::load(
        &a.scenario,
        &crate::cli::SimArgs {
            store: crate::cli::StoreArgs {
                kind: StoreKind::Memory,
                etcd: vec![],
                etcd_members: 1,
                etcd_tls: None,
                auth: Default::default(),
                prefix: "/leaseway".into(),
                leftovers: crate::cli::LeftoversArgs {
                    fresh: false,
                    reuse: false,
                },
            },
            backend: a.backend,
            seed: None,
            duration: a.duration,
            perception: None,
            turn_signals: a.turn_signals,
            emergency_stops: a.emergency_stops,
            junction: a.junction,
            demand: a.demand,
            penetration: a.penetration,
        },
    )?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let jobs: Vec<crate::runs::Job> = seeds
        .iter()
        .map(|&seed| {
            let dir = a.out.join(format!("s{seed}"));
            crate::runs::Job {
                args: run_args(&a, seed, &dir),
                dir,
                label: format!("seed {seed}"),
            }
        })
        .collect();
    let bar = crate::runs::bar(jobs.len(), "sweep");
    let exits = crate::runs::run_all(&jobs, crate::runs::threads(a.jobs), &bar)?;
    bar.finish_and_clear();
    let rows: Vec<SeedRow> = seeds
        .iter()
        .zip(&jobs)
        .zip(exits)
        .map(|((&seed, job), exit)| row(seed, exit, &job.dir))
        .collect();
    let summary = Summary::of(&rows);
    summary.print(&a, &rows);
    let f = a.out.join("sweep.json");
    std::fs::write(
        &f,
        serde_json::to_vec_pretty(&serde_json::json!({
            "scenario": a.scenario.display().to_string(),
            "junction": a.junction.map(|j| j.name()),
            "summary": summary,
            "seeds": rows,
        }))?,
    )
    .with_context(|| format!("writing {}", f.display()))?;
    println!("sweep: {}", f.display());
    Ok(std::process::ExitCode::from(if summary.errors > 0 {
        2
    } else if summary.passing < rows.len() {
        1
    } else {
        0
    }))
}

/// The median of sorted values (NaN when there are none).
pub fn median(sorted: &[f64]) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => sorted[n / 2],
        n => 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]),
    }
}

/// Over all seeds.
#[derive(Debug, Serialize)]
pub struct Summary {
    seeds: usize,
    passing: usize,
    errors: usize,
    /// Vehicles generated, summed over the seeds.
    vehicles: u64,
    /// Of those, never inserted.
    undeparted: u64,
    arrived: u64,
    /// Arrived over generated.
    served: f64,
    mean_delay_s_median: f64,
    /// Over every generated vehicle, the median over seeds.
    mean_delay_all_s_median: f64,
    /// The longest standstill of any seed (time with vehicles about and none arriving).
    longest_without_arrival_s: f64,
    mean_delay_s_min: f64,
    mean_delay_s_max: f64,
    colliding_pairs: usize,
    seeds_with_collisions: usize,
    pairs_by_kind: BTreeMap<String, usize>,
    kerb_contacts: usize,
    braking_steps_over: u64,
    seeds_braking_over: usize,
    max_decel: f64,
    failed_expectations: BTreeMap<String, usize>,
}

impl Summary {
    fn of(rows: &[SeedRow]) -> Summary {
        let ran: Vec<&SeedRow> = rows.iter().filter(|r| r.error.is_none()).collect();
        let finite = |f: fn(&SeedRow) -> f64| -> Vec<f64> {
            let mut v: Vec<f64> = ran.iter().map(|r| f(r)).filter(|d| d.is_finite()).collect();
            v.sort_by(f64::total_cmp);
            v
        };
        let delays = finite(|r| r.mean_delay_s);
        let median = median(&delays);
        let mut pairs_by_kind = BTreeMap::new();
        let mut failed_expectations = BTreeMap::new();
        for r in &ran {
            for p in &r.colliding_pairs {
                *pairs_by_kind.entry(pair_kind(p)).or_insert(0) += 1;
            }
            for f in &r.failed {
                *failed_expectations.entry(f.clone()).or_insert(0) += 1;
            }
        }
        let vehicles = ran.iter().map(|r| r.vehicles).sum();
        let arrived = ran.iter().map(|r| r.arrived).sum();
        Summary {
            seeds: rows.len(),
            passing: rows.iter().filter(|r| r.exit == 0).count(),
            errors: rows.len() - ran.len(),
            vehicles,
            undeparted: ran.iter().map(|r| r.undeparted).sum(),
            arrived,
            served: arrived as f64 / (vehicles as f64).max(1.0),
            mean_delay_s_median: median,
            mean_delay_all_s_median: crate::sweep::median(&finite(|r| r.mean_delay_all_s)),
            longest_without_arrival_s: finite(|r| r.longest_without_arrival_s)
                .last()
                .copied()
                .unwrap_or(f64::NAN),
            mean_delay_s_min: delays.first().copied().unwrap_or(f64::NAN),
            mean_delay_s_max: delays.last().copied().unwrap_or(f64::NAN),
            colliding_pairs: ran.iter().map(|r| r.colliding_pairs.len()).sum(),
            seeds_with_collisions: ran.iter().filter(|r| !r.colliding_pairs.is_empty()).count(),
            pairs_by_kind,
            kerb_contacts: ran.iter().map(|r| r.kerb_contacts).sum(),
            braking_steps_over: ran.iter().map(|r| r.braking_steps_over).sum(),
            seeds_braking_over: ran.iter().filter(|r| r.braking_steps_over > 0).count(),
            max_decel: ran.iter().map(|r| r.max_decel).fold(0.0, f64::max),
            failed_expectations,
        }
    }

    fn print(&self, a: &SweepArgs, rows: &[SeedRow]) {
        let kinds: Vec<String> = self
            .pairs_by_kind
            .iter()
            .map(|(k, n)| format!("{k} {n}"))
            .collect();
        let failed: Vec<String> = self
            .failed_expectations
            .iter()
            .map(|(k, n)| format!("{n}x {k}"))
            .collect();
        println!();
        println!(
            "sweep {}{} over {} seeds ({}), {} store",
            a.scenario.display(),
            a.junction
                .map(|j| format!(" at a {} junction", j.name()))
                .unwrap_or_default(),
            self.seeds,
            a.seeds,
            a.store.name()
        );
        let line = |k: &str, v: String| println!("  {k:<34} {v}");
        line(
            "seeds passing every expectation",
            format!("{} of {}", self.passing, self.seeds),
        );
        line(
            "vehicles served",
            format!(
                "{} of {} generated ({:.1}%), {} never inserted",
                self.arrived,
                self.vehicles,
                100.0 * self.served,
                self.undeparted
            ),
        );
        line(
            "delay over every generated vehicle",
            format!("{:.1} s (median over seeds)", self.mean_delay_all_s_median),
        );
        line(
            "longest time with none arriving",
            format!("{:.1} s (the worst seed)", self.longest_without_arrival_s),
        );
        line(
            "mean delay, median over seeds",
            format!(
                "{:.1} s (from {:.1} to {:.1})",
                self.mean_delay_s_median, self.mean_delay_s_min, self.mean_delay_s_max
            ),
        );
        line(
            "colliding pairs",
            format!(
                "{} in {} seeds{}",
                self.colliding_pairs,
                self.seeds_with_collisions,
                if kinds.is_empty() {
                    String::new()
                } else {
                    format!(": {}", kinds.join(", "))
                }
            ),
        );
        line(
            "kerb contacts (not collisions)",
            self.kerb_contacts.to_string(),
        );
        line(
            "car-steps braking over the limit",
            format!(
                "{} in {} seeds (hardest {:.1} m/s^2)",
                self.braking_steps_over, self.seeds_braking_over, self.max_decel
            ),
        );
        if !failed.is_empty() {
            line("failed expectations", failed.join(", "));
        }
        for r in rows {
            if let Some(e) = &r.error {
                println!("  seed {}: could not run: {e}", r.seed);
            } else {
                for p in &r.colliding_pairs {
                    println!("  seed {}: {p}", r.seed);
                }
            }
        }
        if self.errors > 0 {
            println!("  {} seeds could not run (see their run.log)", self.errors);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_from_ranges_and_lists() {
        assert_eq!(parse_seeds("1-3,7, 2").unwrap(), vec![1, 2, 3, 7]);
        assert_eq!(parse_seeds("5").unwrap(), vec![5]);
        for bad in ["", "3-1", "1-x", "a", ","] {
            assert!(parse_seeds(bad).is_err(), "{bad}");
        }
        assert!(parse_seeds("1-x")
            .unwrap_err()
            .to_string()
            .contains("`x` is not a seed"));
    }

    #[test]
    fn pairs_by_kind_of_participant() {
        assert_eq!(
            pair_kind("non-v2v.e47 x v2v.s32 at 449.0 s (sumo+footprint)"),
            "connected x non-V2V"
        );
        assert_eq!(
            pair_kind("ped.s2 x v2v.w15 at 210.8 s (footprint)"),
            "connected x pedestrian"
        );
        assert_eq!(
            pair_kind("v2v.e1 x v2v.e2 at 52.5 s (sumo)"),
            "connected x connected"
        );
        assert_eq!(
            pair_kind("non-v2v.s46 x ped.e4 at 426.5 s"),
            "non-V2V x pedestrian"
        );
    }
}
