//! `leaseway compare SCENARIO`: the same demand under leaseway and SUMO's own junctions.

use crate::cli::CompareArgs;
use crate::runcmd::{backend_name, load, open_store, starter};
use anyhow::{Context, Result};
use leaseway_cosim::report::RunReport;
use leaseway_cosim::scenario::{Junction, PolicyName, RunSpec};
use leaseway_cosim::{run_scenario, RunOptions};
use std::fmt::Write;

pub fn run(a: CompareArgs) -> Result<std::process::ExitCode> {
    let mut sc = load(&a.scenario, &a.sim)?;
    let run = |name: &str, junction: Junction, policy: Option<PolicyName>| RunSpec {
        name: Some(name.into()),
        junction: Some(junction),
        policy,
        communication: Some(true),
    };
    sc.run = vec![
        run(
            "lease-grid",
            Junction::Leaseway,
            Some(PolicyName::LeaseGrid),
        ),
        run("lock", Junction::Leaseway, Some(PolicyName::Lock)),
        run("traffic-light", Junction::TrafficLight, None),
        run("actuated", Junction::Actuated, None),
        run("allway-stop", Junction::AllwayStop, None),
        run("priority", Junction::Priority, None),
    ];
    sc.expect.clear();
    let backend = backend_name(&a.sim)?;
    let mut start = starter(backend)?;
    let store = open_store(&a.sim.store)?;
    let opt = RunOptions {
        kv: store.kv.clone(),
        prefix: format!("{}/compare-{}", a.sim.store.prefix, sc.name),
        out: &a.out,
        policy: None,
        backend: backend.name(),
        monitor: &crate::progress::Bars::new(),
        trace: crate::progress::trace_from_env(),
        leftovers: a.sim.store.leftovers.leftovers(),
    };
    let report = run_scenario(&sc, &opt, &mut *start)
        .with_context(|| format!("scenario {}", a.scenario.display()))?;
    print!("{}", report.summary());
    let order = [
        "lease-grid",
        "lock",
        "traffic-light",
        "actuated",
        "allway-stop",
        "priority",
    ];
    let rows: Vec<&RunReport> = order.iter().map(|n| &report.runs[*n]).collect();
    let mut md = format!(
        "# {}: leaseway vs SUMO junctions (seed {}, {} s)\n\n",
        sc.name, sc.seed, sc.duration_s
    );
    md.push_str("| junction | mean delay s (arrived) | delay s (every generated vehicle) | served | throughput veh/h | stops per vehicle | fuel g/km | collisions |\n|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for r in &rows {
        let d = &r.demand;
        let _ = writeln!(
            md,
            "| {} | {:.2} | {:.2} | {} of {} | {:.0} | {:.2} | {} | {} |",
            r.name,
            r.mean_delay_s,
            d.mean_delay_all_s,
            r.arrived,
            d.generated,
            r.throughput_veh_per_h,
            d.stops_per_vehicle,
            d.fuel_g_per_km.map_or("-".into(), |f| format!("{f:.1}")),
            r.collisions
        );
    }
    std::fs::write(a.out.join("compare.md"), &md).context("writing compare.md")?;
    std::fs::write(
        a.out.join("compare.json"),
        serde_json::to_string_pretty(&rows)?,
    )
    .context("writing compare.json")?;
    leaseway_picture::write_svg_and_png(&a.out.join("compare.svg"), &svg(&sc.name, &rows))?;
    println!("\n{md}\ncompare: {}", a.out.join("compare.svg").display());
    Ok(std::process::ExitCode::SUCCESS)
}

/// Two bar charts side by side: mean delay and throughput per junction.
fn svg(title: &str, rows: &[&RunReport]) -> String {
    let (w, h, pad) = (960.0, 380.0, 50.0);
    let mut s = format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n");
    let _ = writeln!(s, "<text x=\"{}\" y=\"22\" text-anchor=\"middle\" font-size=\"15\">{title}: leaseway vs SUMO junctions</text>", w / 2.0);
    let colours = [
        "#1f77b4", "#6baed6", "#ff7f0e", "#d62728", "#2ca02c", "#9467bd",
    ];
    let panels: [(&str, Box<dyn Fn(&RunReport) -> f64>); 2] = [
        ("mean delay (s)", Box::new(|r| r.mean_delay_s)),
        ("throughput (veh/h)", Box::new(|r| r.throughput_veh_per_h)),
    ];
    for (k, (label, f)) in panels.iter().enumerate() {
        let x0 = pad + k as f64 * (w / 2.0);
        let pw = w / 2.0 - 1.5 * pad;
        let ph = h - 2.5 * pad;
        let y0 = 1.5 * pad;
        let max = rows.iter().map(|r| f(r)).fold(0.0, f64::max).max(1e-9) * 1.15;
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{label}</text>",
            x0 + pw / 2.0,
            y0 - 8.0
        );
        let _ = writeln!(
            s,
            "<line x1=\"{x0}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"black\"/>",
            y0 + ph,
            x0 + pw,
            y0 + ph
        );
        let bw = pw / rows.len() as f64;
        for (i, r) in rows.iter().enumerate() {
            let v = f(r);
            let bh = ph * v / max;
            let x = x0 + i as f64 * bw + 0.1 * bw;
            let _ = writeln!(
                s,
                "<rect x=\"{x:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{bh:.1}\" fill=\"{}\"/>",
                y0 + ph - bh,
                0.8 * bw,
                colours[i % colours.len()]
            );
            let _ = writeln!(
                s,
                "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{v:.1}</text>",
                x + 0.4 * bw,
                y0 + ph - bh - 4.0
            );
            let _ = writeln!(
                s,
                "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" font-size=\"10\">{}</text>",
                x + 0.4 * bw,
                y0 + ph + 14.0,
                r.name
            );
        }
    }
    s.push_str("</svg>\n");
    s
}
