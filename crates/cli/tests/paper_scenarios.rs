//! The paper's four experiments, end to end: `leaseway run` with its own etcd and the
//! default SUMO backend; every expectation of each scenario must hold.

mod common;
use common::*;

const FIELDS: [&str; 17] = [
    "scenario",
    "policy",
    "store",
    "backend",
    "seed",
    "sim_seconds",
    "wall_seconds",
    "vehicles",
    "pedestrians",
    "arrived",
    "collisions",
    "mean_delay_s",
    "throughput_veh_per_h",
    "leases",
    "comm",
    "expectations",
    "runs",
];

fn run_paper(name: &str) -> serde_json::Value {
    let out = tmp(name);
    let o = leaseway(&[
        "run",
        scenario(name).to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{name} failed:\n{}", text(&o));
    let r = report(&out);
    for f in FIELDS {
        assert!(r.get(f).is_some(), "{name}: report.json lacks {f}");
    }
    for f in [
        "applied",
        "postponed",
        "brought_forward",
        "extended",
        "cancelled",
        "overlaps",
    ] {
        assert!(r["leases"].get(f).is_some(), "{name}: leases.{f}");
    }
    assert!(r["comm"]["latency_ms"]["p99"].as_f64().is_some());
    assert!(
        r["store"].as_str().unwrap().contains("etcd"),
        "default store is a real etcd: {}",
        r["store"]
    );
    let exps = r["expectations"].as_array().unwrap();
    assert!(!exps.is_empty());
    for e in exps {
        assert_eq!(e["holds"], true, "{name}: {e}");
    }
    // The connected cars are simulated QCars (rapier2d), each reported against the truth.
    for (run, x) in r["runs"].as_object().unwrap() {
        let qcars = x["qcars"].as_array().unwrap();
        assert!(!qcars.is_empty(), "{name}/{run}: no simulated QCars");
        // A crash (the run without communication) knocks the cars off their tracks.
        if x["collisions"] != 0 {
            continue;
        }
        // A simulated QCar brakes through its motor model: never harder than the limit the
        // scheduler plans stops with (in the report for every run; SUMO-driven city cars can
        // exceed it, see the README).
        let b = &x["braking"];
        assert_eq!(b["steps_over"], 0, "{name}/{run}: {b}");
        assert!(
            b["max_decel"].as_f64().unwrap() <= b["limit"].as_f64().unwrap() * 1.01
                && b["max_decel"].as_f64().unwrap() > 0.1,
            "{name}/{run}: they braked, within the limit: {b}"
        );
        for q in qcars {
            let drift = q["odometry_drift_m"].as_f64().unwrap();
            let rms = q["speed_rms_error_mps"].as_f64().unwrap();
            assert!(drift.abs() < 0.05, "{name}/{run}: {q}");
            assert!(rms < 0.05, "{name}/{run}: {q}");
            assert!(
                q["distance_m"].as_f64().unwrap() > 1.0,
                "{name}/{run}: it drove: {q}"
            );
        }
    }
    // SUMO's own outputs beside the report.
    let dir = if r["runs"].as_object().unwrap().len() > 1 {
        out.join(r["runs"].as_object().unwrap().keys().next().unwrap())
    } else {
        out.clone()
    };
    assert!(
        dir.join("tripinfo.xml").is_file() && dir.join("collisions.xml").is_file(),
        "{}",
        dir.display()
    );
    r
}

#[test]
fn paper_1_grid_lease_saves_30_percent_against_the_lock() {
    let r = run_paper("paper-1-efficiency");
    let grid = r["lease_saving_vs_lock"]["lease-grid"].as_f64().unwrap();
    assert!(grid >= 0.30, "{grid}");
    let lock = r["runs"]["lock"]["crossing_time_s"].as_f64().unwrap();
    let g = r["runs"]["lease-grid"]["crossing_time_s"].as_f64().unwrap();
    assert!(g < lock);
}

#[test]
fn paper_2_two_cars_never_collide() {
    let r = run_paper("paper-2-safety");
    assert_eq!(r["collisions"], 0);
    assert_eq!(r["leases"]["overlaps"], 0);
}

#[test]
fn paper_3_blind_car_crashes_without_v2v_and_not_with_it() {
    let r = run_paper("paper-3-non-v2v");
    assert!(
        r["runs"]["no-communication"]["collisions"]
            .as_u64()
            .unwrap()
            >= 1
    );
    assert_eq!(r["runs"]["lease"]["collisions"], 0);
}

#[test]
fn paper_3_with_perception_on_the_sensors_find_the_blind_car() {
    let r = run_paper("paper-3-perception");
    assert_eq!(r["runs"]["lease"]["collisions"], 0);
    let p = &r["runs"]["lease"]["perception"];
    assert_eq!(p["mode"], "sensors", "{p}");
    let t = &p["tracking"];
    let (truth, matched) = (t["truth"].as_u64().unwrap(), t["matched"].as_u64().unwrap());
    assert!(truth > 50 && matched as f64 >= 0.9 * truth as f64, "{t}");
    // At lab scale the QCar is 0.425 m long: within a quarter of it.
    assert!(t["position_rmse_m"].as_f64().unwrap() < 0.15, "{t}");
    assert!(
        p["boxes"].as_u64().unwrap() > 0 && p["boxes_merged"].as_u64().unwrap() > 0,
        "adjacent cameras overlap: {p}"
    );
    // Without communication nobody perceives for the lease table.
    assert!(r["runs"]["no-communication"].get("perception").is_none());
}

#[test]
fn paper_4_cars_stop_for_the_obstacle_and_recover() {
    let r = run_paper("paper-4-obstacle");
    assert!(r["first_entry_s"].as_f64().unwrap() >= 9.0);
    assert_eq!(r["arrived"], 2);
}

#[test]
fn compare_writes_a_table_and_a_plot_for_every_junction() {
    let out = tmp("compare");
    let o = leaseway(&[
        "compare",
        scenario("paper-2-safety").to_str().unwrap(),
        "--store",
        "memory",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    for j in [
        "lease-grid",
        "lock",
        "traffic-light",
        "actuated",
        "allway-stop",
        "priority",
    ] {
        assert!(
            md.lines().any(|l| l.starts_with(&format!("| {j} |"))),
            "{j} missing:\n{md}"
        );
    }
    let svg = std::fs::read_to_string(out.join("compare.svg")).unwrap();
    // Background plus one bar per junction in each of the two panels.
    assert_eq!(svg.matches("<rect").count(), 1 + 2 * 6, "{svg}");
    assert_pictured(&out.join("compare.svg"));
    let rows: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("compare.json")).unwrap()).unwrap();
    assert_eq!(rows.as_array().unwrap().len(), 6);
    assert!(rows
        .as_array()
        .unwrap()
        .iter()
        .all(|r| r["collisions"] == 0));
}

#[test]
fn a_run_draws_its_leases_and_delays_and_puts_them_on_one_page() {
    let out = tmp("pictures");
    let o = leaseway(&[
        "run",
        scenario("paper-1-efficiency").to_str().unwrap(),
        "--store",
        "memory",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let r = report(&out);
    for run in ["lock", "lease", "lease-grid"] {
        for pic in ["timeline.svg", "delays.svg"] {
            let svg = std::fs::read_to_string(out.join(run).join(pic)).unwrap();
            let doc = roxmltree::Document::parse(&svg)
                .unwrap_or_else(|e| panic!("{run}/{pic} is not well-formed: {e}"));
            assert_eq!(doc.root_element().tag_name().name(), "svg");
            assert_renders(&out.join(run).join(pic));
        }
        let tl = std::fs::read_to_string(out.join(run).join("timeline.svg")).unwrap();
        // Both cars held blocks and drove over them, each inside its own lease.
        assert!(
            tl.contains(">qcar-s ") && tl.contains(">qcar-w "),
            "{run}: {tl:.300}"
        );
        assert!(!tl.contains("without its lease"), "{run}");
        let arrived = r["runs"][run]["arrived"].as_u64().unwrap();
        let delays = std::fs::read_to_string(out.join(run).join("delays.svg")).unwrap();
        assert!(delays.contains(&format!("{arrived} vehicles")), "{run}");
    }
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    // The summary table's numbers, and each run's pictures, are on the page.
    let cross = r["runs"]["lease-grid"]["crossing_time_s"].as_f64().unwrap();
    assert!(page.contains(&format!("{cross:.2}")), "{page:.500}");
    assert!(page.contains("30%"));
    assert_eq!(page.matches("<svg").count(), 6);
    // As a browser shows it: the numbers are in the page's text, and the page is drawn.
    let (dom, shot) = open_in_chromium(&out.join("report.html"));
    assert!(
        dom.contains(&format!("{cross:.2}")) && dom.contains("30%"),
        "{dom:.500}"
    );
    assert_eq!((shot.width(), shot.height()), (1280, 1600));
    let drawn = drawn_share(&shot);
    assert!(drawn > 0.02, "the page's screenshot is {drawn} drawn");
}
