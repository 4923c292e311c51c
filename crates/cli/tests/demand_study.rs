//! `leaseway study demand`: a scenario's flows at several demands and connected shares,
//! every junction compared over seeds, each cell a real `leaseway run` (real SUMO, memory
//! store); tables, a plot and every run's outputs.

mod common;
use common::*;

fn json(f: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(
        &std::fs::read_to_string(f).unwrap_or_else(|e| panic!("{}: {e}", f.display())),
    )
    .unwrap()
}

#[test]
fn the_demand_study_runs_every_cell_and_leaseway_keeps_serving_at_800_per_hour() {
    // 800 vehicles/h per approach, 80% connected, seed 2: the grid lease once stood still
    // from 517 s to the end of the run (two connected cars in the box, each holding what
    // the other needed next). The study exits 1 on a standstill, a lease overlap or a
    // colliding pair with a connected car in leaseway's cells.
    let out = tmp("demand-study");
    let o = leaseway(&[
        "study",
        "demand",
        scenario("city-60").to_str().unwrap(),
        "--demand",
        "200,800",
        "--penetration",
        "0.8",
        "--seeds",
        "2",
        "--junction",
        "leaseway,actuated",
        "--jobs",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let j = json(&out.join("demand.json"));
    let cells = j["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 4, "{j}");
    for c in cells {
        let served = c["served"].as_f64().unwrap();
        assert!(served > 0.5 && served <= 1.0, "{c}");
        assert!(c["generated"].as_u64().unwrap() >= c["arrived"].as_u64().unwrap());
        assert!(c["delay_all_s"]["mean"].as_f64().unwrap() >= 0.0, "{c}");
        assert!(
            c["longest_without_arrival_s"].as_f64().unwrap() < 120.0,
            "{c}"
        );
        assert!(c["fuel_g_per_km"].as_f64().unwrap() > 0.0, "{c}");
    }
    // Each cell's figures are its runs' own.
    let r = report(&out.join("p0.8/d800/leaseway/s2"));
    let leaseway800 = cells
        .iter()
        .find(|c| c["junction"] == "leaseway" && c["demand_veh_per_h_per_approach"] == 800.0)
        .unwrap();
    assert_eq!(leaseway800["generated"], r["demand"]["generated"], "{r}");
    assert_eq!(leaseway800["arrived"], r["arrived"]);
    assert_eq!(r["leases"]["overlaps"], 0);
    // The block-time its connected leases held: the parts add up, and a car was on the
    // block for some but not all of it (the windows' margins).
    let bt = &r["leases"]["block_time"];
    let part = |k: &str| bt[k].as_f64().unwrap();
    let parts = ["lead_s", "on_s", "between_s", "tail_s", "unused_s"].map(part);
    assert!(
        (parts.iter().sum::<f64>() - part("held_s")).abs() < 1e-6,
        "{bt}"
    );
    let used = part("on_s") / part("held_s");
    assert!(used > 0.0 && used < 1.0, "{bt}");
    assert!((leaseway800["block_time_used"].as_f64().unwrap() - used).abs() < 1e-9);
    // A higher demand generates more vehicles.
    let r200 = report(&out.join("p0.8/d200/leaseway/s2"));
    assert!(r200["demand"]["generated"].as_u64() < r["demand"]["generated"].as_u64());
    let md = std::fs::read_to_string(out.join("demand.md")).unwrap();
    assert!(md.contains("## 80% connected"), "{md}");
    assert!(md.lines().any(|l| l.starts_with("| 800 |")), "{md}");
    let svg = std::fs::read_to_string(out.join("demand.svg")).unwrap();
    // A line per junction in each of the two panels.
    assert_eq!(svg.matches("<polyline").count(), 2 * 2, "{svg}");
    assert_pictured(&out.join("demand.svg"));
}

/// One cell of the demand study on its own: `leaseway run` of city-platoons with `args`
/// (memory store), its report. Exit 1 is allowed: city-platoons expects 97% served, which
/// not every cell gives.
fn one_cell(tag: &str, args: &[&str]) -> serde_json::Value {
    let out = tmp(tag);
    let scenario = scenario("city-platoons");
    let mut all = vec!["run", scenario.to_str().unwrap()];
    all.extend_from_slice(args);
    all.extend(["--store", "memory", "--out", out.to_str().unwrap()]);
    let o = leaseway(&all);
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", text(&o));
    report(&out)
}

#[test]
fn sumos_all_way_stop_serves_city_traffic_with_no_colliding_pair() {
    // At SUMO's own junctions SUMO drives the connected cars. Moved up into the box to
    // wait (SUMO's default), its left-turners stood in the oncoming lane: at 800
    // vehicles/h per approach, every car connected, seed 2, the all-way stop locked up
    // (3% of the demand served) and SUMO's walkers walked into the cars standing on the
    // crosswalks. Waiting at the line, it serves about three quarters.
    let r = one_cell(
        "allway-stop",
        &[
            "--junction",
            "allway-stop",
            "--demand",
            "800",
            "--seed",
            "2",
        ],
    );
    assert_eq!(r["collisions"], 0, "{}", r["colliding_pairs"]);
    let served = r["demand_served"].as_f64().unwrap();
    assert!(served > 0.6, "served {served}");
}

#[test]
fn a_car_standing_in_the_box_is_not_held_there_by_the_drivers_queued_behind_it() {
    // 600 vehicles/h per approach, 80% connected, seed 2: a connected car stopped in the
    // box to turn left could not extend its windows past the predicted windows of the
    // non-V2V drivers behind it on its path, each placed right after its own, and stood
    // there 123 s while the approaches filled (82.5% of the demand served).
    let r = one_cell(
        "queued-behind",
        &["--demand", "600", "--penetration", "0.8", "--seed", "2"],
    );
    assert_eq!(r["collisions"], 0, "{}", r["colliding_pairs"]);
    assert_eq!(r["leases"]["overlaps"], 0);
    let stood = r["delay_budget"]["longest_standing_in_zone_s"]
        .as_f64()
        .unwrap();
    assert!(stood < 60.0, "a connected car stood {stood} s in its zone");
    let served = r["demand_served"].as_f64().unwrap();
    assert!(served > 0.9, "served {served}");
}

#[test]
fn a_demand_study_of_a_scenario_without_flows_is_refused_up_front() {
    let out = tmp("demand-study-bad");
    let o = leaseway(&[
        "study",
        "demand",
        scenario("paper-2-safety").to_str().unwrap(),
        "--seeds",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("no [demand.flows]"), "{}", text(&o));
}
