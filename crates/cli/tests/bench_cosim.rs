//! `leaseway bench --cosim`: the coupling-cost table, SUMO alone and leaseway on the same
//! demand (real SUMO over TraCI, memory store), the fast runs in interleaved rounds.

mod common;
use common::*;

#[test]
fn the_cosim_bench_prints_each_row_against_sumo_alone() {
    let o = leaseway(&[
        "bench",
        "--cosim",
        scenario("city-60").to_str().unwrap(),
        "--duration",
        "20",
        "--no-etcd",
        "--backend",
        "traci",
        "--rounds",
        "2",
    ]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    let row = |name: &str| {
        out.lines()
            .find(|l| l.starts_with(name))
            .unwrap_or_else(|| panic!("no row {name:?} in\n{out}"))
            .split_whitespace()
            .map(str::to_string)
            .collect::<Vec<_>>()
    };
    // The baseline is the first row: 1.00x against itself.
    let alone = row("SUMO alone (traci)");
    assert_eq!(alone[alone.len() - 3], "1.00x", "{out}");
    let lw = row("leaseway, Memory store (traci)");
    let ratio: f64 = lw[lw.len() - 3].trim_end_matches('x').parse().unwrap();
    assert!(ratio > 0.0 && ratio.is_finite(), "{out}");
    // Simulated seconds: the 20 asked for, or less when the demand is done.
    let sim: f64 = lw[lw.len() - 7].parse().unwrap();
    assert!(sim > 0.0 && sim <= 20.0 + 1e-9, "{out}");
    // Each row's wall s is its best round, so never above the median round.
    let (best, median): (f64, f64) = (
        lw[lw.len() - 6].parse().unwrap(),
        lw[lw.len() - 5].parse().unwrap(),
    );
    assert!(best > 0.0 && best <= median, "{out}");
    row("SUMO + reading all (traci)");
    assert!(!out.contains("Etcd store"), "--no-etcd ran etcd:\n{out}");
    assert!(out.contains("best of 2 interleaved rounds"), "{out}");
}

#[test]
fn the_cosim_bench_refuses_zero_rounds() {
    let o = leaseway(&[
        "bench",
        "--cosim",
        scenario("city-60").to_str().unwrap(),
        "--rounds",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--rounds"), "{}", text(&o));
}
