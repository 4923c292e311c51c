//! `leaseway study demand SCENARIO`: the scenario's flows at several demands and
//! connected shares, at every junction compared, over several seeds; tables, a plot and
//! every run's outputs. Delay and service count every generated vehicle.

mod cell;
pub(crate) mod plot;

use crate::cli::DemandStudyArgs;
use crate::sweep::{parse_seeds, row, SeedRow};
use anyhow::{bail, Context, Result};
use cell::{Cell, CellKey};

fn run_args(a: &DemandStudyArgs, k: CellKey, seed: u64, dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = vec![
        "run".into(),
        a.scenario.display().to_string(),
        "--out".into(),
        dir.display().to_string(),
        "--store".into(),
        "memory".into(),
        "--seed".into(),
        seed.to_string(),
        "--junction".into(),
        k.junction.name().into(),
        "--demand".into(),
        k.demand.to_string(),
        "--penetration".into(),
        k.penetration.to_string(),
    ];
    if let Some(d) = a.duration {
        v.extend(["--duration".into(), d.to_string()]);
    }
    if let Some(b) = a.backend {
        v.extend(["--backend".into(), b.name()]);
    }
    if a.turn_signals {
        v.push("--turn-signals".into());
    }
    v
}

fn cells(a: &DemandStudyArgs) -> Vec<CellKey> {
    let mut out = Vec::new();
    for &penetration in &a.penetration {
        for &demand in &a.demand {
            for &junction in &a.junction {
                out.push(CellKey {
                    penetration,
                    demand,
                    junction,
                });
            }
        }
    }
    out
}

/// Every cell checked on load once, so that a bad demand fails here, not in every run.
fn check(a: &DemandStudyArgs) -> Result<()> {
    if a.demand.is_empty() || a.penetration.is_empty() || a.junction.is_empty() {
        bail!("--demand, --penetration and --junction each need at least one value");
    }
    for &d in &a.demand {
        for &p in &a.penetration {
            let mut sc = leaseway_cosim::scenario::Scenario::load(&a.scenario)?;
            sc.with_flows(Some(d), Some(p))
                .map_err(|why| anyhow::anyhow!("--demand {d} --penetration {p}: {why}"))?;
        }
    }
    Ok(())
}

pub fn run(a: DemandStudyArgs) -> Result<std::process::ExitCode> {
    let seeds = parse_seeds(&a.seeds)?;
    check(&a)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let keys = cells(&a);
    let mut jobs = Vec::new();
    for &k in &keys {
        for &seed in &seeds {
            let dir = k.dir(&a.out).join(format!("s{seed}"));
            jobs.push(crate::runs::Job {
                args: run_args(&a, k, seed, &dir),
                label: format!(
                    "{} {}/h p{} seed {seed}",
                    k.junction.name(),
                    k.demand,
                    k.penetration
                ),
                dir,
            });
        }
    }
    let bar = crate::runs::bar(jobs.len(), "demand study");
    let exits = crate::runs::run_all(&jobs, crate::runs::threads(a.jobs), &bar)?;
    bar.finish_and_clear();
    let mut all_rows = Vec::new();
    let mut cells = Vec::new();
    for (i, &k) in keys.iter().enumerate() {
        let span = i * seeds.len()..(i + 1) * seeds.len();
        let rows: Vec<SeedRow> = span
            .map(|j| row(seeds[j % seeds.len()], exits[j], &jobs[j].dir))
            .collect();
        cells.push(Cell::of(k, &rows));
        all_rows.push((k, rows));
    }
    write_outputs(&a, &seeds, &cells, &all_rows)?;
    Ok(verdict(&cells))
}

fn verdict(cells: &[Cell]) -> std::process::ExitCode {
    let mut code = 0;
    for c in cells {
        if c.errors > 0 {
            println!(
                "  {} at {}/h, {:.0}% connected: {} runs could not run",
                c.junction,
                c.demand_veh_per_h_per_approach,
                100.0 * c.penetration,
                c.errors
            );
            code = 2;
        } else if let Some(why) = c.unsafe_or_stuck().filter(|_| c.junction == "leaseway") {
            println!(
                "  leaseway at {}/h, {:.0}% connected: {why}",
                c.demand_veh_per_h_per_approach,
                100.0 * c.penetration
            );
            code = code.max(1);
        }
    }
    std::process::ExitCode::from(code)
}

fn write_outputs(
    a: &DemandStudyArgs,
    seeds: &[u64],
    cells: &[Cell],
    rows: &[(CellKey, Vec<SeedRow>)],
) -> Result<()> {
    let md = plot::markdown(&a.scenario, &a.seeds, seeds.len(), cells);
    print!("\n{md}");
    let write = |name: &str, text: String| {
        let f = a.out.join(name);
        std::fs::write(&f, text).with_context(|| format!("writing {}", f.display()))
    };
    write("demand.md", md)?;
    leaseway_picture::write_svg_and_png(&a.out.join("demand.svg"), &plot::svg(&a.scenario, cells))?;
    let runs: Vec<serde_json::Value> = rows
        .iter()
        .flat_map(|(k, rs)| {
            rs.iter().map(move |r| {
                serde_json::json!({"penetration": k.penetration, "demand": k.demand,
                    "junction": k.junction.name(), "run": r})
            })
        })
        .collect();
    write(
        "demand.json",
        serde_json::to_string_pretty(&serde_json::json!({
            "scenario": a.scenario.display().to_string(),
            "seeds": a.seeds,
            "cells": cells,
            "runs": runs,
        }))?,
    )?;
    println!("demand study: {}", a.out.join("demand.md").display());
    Ok(())
}
