//! `leaseway study`: the point-mass study at city scale (a car at city speed passes the
//! stretch after the box within one step; it still counts as crossed).

mod common;
use common::*;

/// `leaseway study --scale city --cars N --store memory` and `extra`: its report's
/// policies, once it exited 0.
fn city_study(tag: &str, cars: u32, extra: &[&str]) -> Vec<serde_json::Value> {
    let d = tmp(tag);
    let cars = cars.to_string();
    let mut args = vec![
        "study", "--scale", "city", "--cars", &cars, "--store", "memory",
    ];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--out", d.to_str().unwrap()]);
    let o = leaseway(&args);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    assert!(!t.contains("not every car crossed"), "{t}");
    let r = report(&d);
    r["policies"].as_array().expect("policies").clone()
}

#[test]
fn the_city_study_runs_with_more_than_two_cars() {
    let policies = city_study("study-city", 12, &[]);
    assert_eq!(policies.len(), 3, "{policies:?}");
    for p in &policies {
        assert_eq!(p["leases"]["applied"], 12, "every car applied: {p}");
        assert_eq!(p["collisions"], 0, "{p}");
        assert!(p["crossing_time_s"].as_f64().unwrap() > 0.0, "{p}");
    }
}

#[test]
fn the_city_study_sends_its_cars_over_car_paths_only_and_nobody_touches_at_120_cars() {
    // The city's crosswalks are paths too: cars once sent over them at full speed, a metre
    // from their zone, drove into crossing cars (3 contacts at 120 cars, 4 at 240).
    let policies = city_study("study-city-120", 120, &["--policy", "lease-grid"]);
    assert_eq!(policies.len(), 1, "{policies:?}");
    for p in &policies {
        assert_eq!(p["leases"]["applied"], 120, "every car applied: {p}");
        assert_eq!(p["collisions"], 0, "{p}");
        assert_eq!(p["overlaps"], 0, "{p}");
    }
}

/// The scaling mode over a real etcd (started by leaseway): a row per car count, rates
/// per vehicle that a reader can check against the totals, and the plot.
#[test]
fn the_scaling_study_reports_bandwidth_and_throughput_per_car_count() {
    let d = tmp("study-scale");
    let o = leaseway(&[
        "study",
        "scale",
        "--cars",
        "4,12",
        "--out",
        d.to_str().unwrap(),
    ]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("scale.json")).unwrap()).unwrap();
    assert!(r["store"].as_str().unwrap().contains("etcd"), "{r}");
    let rows = r["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 2, "{r}");
    for (row, cars) in rows.iter().zip([4, 12]) {
        assert_eq!(row["cars"], cars);
        let study = &row["study"];
        let car_s = study["car_seconds"].as_f64().unwrap();
        assert!(car_s > 0.0, "{row}");
        let written = study["etcd_ops"]["bytes_written"].as_f64().unwrap();
        let per = row["written_b_per_vehicle_s"].as_f64().unwrap();
        assert!((per - written / car_s).abs() < 1e-6 * per.max(1.0), "{row}");
        assert!(row["read_b_per_vehicle_s"].as_f64().unwrap() > 0.0, "{row}");
        assert_eq!(study["leases"]["applied"], cars, "every car applied: {row}");
        assert!(row["step_ms_p99"].as_f64().unwrap() >= row["step_ms_p50"].as_f64().unwrap());
        assert_eq!(row["overlaps"], 0, "{row}");
        // Every lease change committed reached the watcher of the table.
        let sync = &row["sync"];
        assert!(sync["committed"].as_u64().unwrap() >= cars, "{row}");
        assert_eq!(sync["seen"], sync["committed"], "{row}");
        assert!(sync["p99_ms"].as_f64().unwrap() >= sync["p50_ms"].as_f64().unwrap());
        // etcd's own account: it stored at least the lease changes and served the reads.
        let etcd = &row["etcd"];
        assert!(
            etcd["puts"].as_f64().unwrap() >= sync["committed"].as_f64().unwrap(),
            "{row}"
        );
        assert!(
            etcd["ranges"].as_f64().unwrap() >= study["etcd_ops"]["reads"].as_f64().unwrap(),
            "{row}"
        );
        assert!(etcd["db_bytes"].as_f64().unwrap() > 0.0, "{row}");
        assert!(
            etcd["received_b_per_vehicle_s"].as_f64().unwrap() > 0.0,
            "{row}"
        );
    }
    // Each car reads the whole table each step: more cars, more read per car.
    assert!(
        rows[1]["read_b_per_vehicle_s"].as_f64().unwrap()
            > rows[0]["read_b_per_vehicle_s"].as_f64().unwrap(),
        "{r}"
    );
    let md = std::fs::read_to_string(d.join("scale.md")).unwrap();
    assert!(md.contains("| 12 |") && md.contains("J2735"), "{md}");
    let svg = std::fs::read_to_string(d.join("scale.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.matches("<polyline").count() == 2 + 4 + 1,
        "{svg}"
    );
    assert_pictured(&d.join("scale.svg"));
}

#[test]
fn the_scaling_study_reads_etcds_own_figures_from_an_etcd_it_starts_over_tls() {
    let d = tmp("study-scale-tls");
    let certs = certificates(&d);
    let o = leaseway(&[
        "study",
        "scale",
        "--cars",
        "4",
        "--etcd-tls",
        certs.to_str().unwrap(),
        "--out",
        d.to_str().unwrap(),
    ]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    assert!(!t.contains("metrics before not read"), "{t}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("scale.json")).unwrap()).unwrap();
    assert!(r["store"].as_str().unwrap().contains("https://"), "{r}");
    // etcd's page came over its plain loopback metrics port: it saw the lease changes.
    let row = &r["rows"][0];
    let etcd = &row["etcd"];
    assert!(etcd["db_bytes"].as_f64().unwrap() > 0.0, "{row}");
    assert!(
        etcd["puts"].as_f64().unwrap() >= row["sync"]["committed"].as_f64().unwrap(),
        "{row}"
    );
}
