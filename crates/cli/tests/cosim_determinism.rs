//! Same scenario and seed, same report (wall time aside), on libsumo (Python and C++) and on
//! TraCI; and
//! a shortened city-60 with pedestrians and non-V2V cars on a real etcd.

mod common;
use common::*;

fn run(name: &str, tag: &str, extra: &[&str]) -> serde_json::Value {
    let out = tmp(tag);
    let mut args = vec![
        "run",
        scenario(name).to_str().unwrap().to_string().leak() as &str,
        "--out",
        out.to_str().unwrap().to_string().leak(),
    ];
    args.extend_from_slice(extra);
    let o = leaseway(&args);
    assert!(
        o.status.code() == Some(0) || o.status.code() == Some(1),
        "{name} {extra:?}:\n{}",
        text(&o)
    );
    report(&out)
}

#[test]
fn same_report_on_libsumo_and_traci_and_on_a_rerun() {
    // Built without libsumo (plain `cargo test`), TraCI is compared with itself.
    let first = if cfg!(feature = "libsumo") {
        "libsumo"
    } else {
        "traci"
    };
    let lib = run(
        "paper-3-non-v2v",
        "det-lib",
        &["--store", "memory", "--backend", first],
    );
    let tr = run(
        "paper-3-non-v2v",
        "det-traci",
        &["--store", "memory", "--backend", "traci"],
    );
    let again = run(
        "paper-3-non-v2v",
        "det-lib2",
        &["--store", "memory", "--backend", first],
    );
    assert_eq!(lib["backend"], first);
    assert_eq!(tr["backend"], "traci");
    assert!(
        lib["runs"]["no-communication"]["collisions"]
            .as_u64()
            .unwrap()
            > 0,
        "the comparison covers a collision"
    );
    assert_eq!(
        comparable(lib.clone()),
        comparable(tr),
        "{first} and TraCI differ"
    );
    assert_eq!(comparable(lib), comparable(again), "a rerun differs");
}

#[test]
fn simulated_perception_is_deterministic_for_a_seed() {
    let a = run("paper-3-perception", "det-perc-a", &["--store", "memory"]);
    let b = run("paper-3-perception", "det-perc-b", &["--store", "memory"]);
    assert!(
        a["runs"]["lease"]["perception"]["car_frames"]
            .as_u64()
            .unwrap()
            > 0
    );
    assert_eq!(comparable(a.clone()), comparable(b), "a rerun differs");
    // Another seed draws other misses and noise.
    let c = run(
        "paper-3-perception",
        "det-perc-c",
        &["--store", "memory", "--seed", "9"],
    );
    assert_ne!(
        a["runs"]["lease"]["perception"]["tracking"],
        c["runs"]["lease"]["perception"]["tracking"]
    );
}

#[test]
fn a_different_seed_gives_different_city_traffic() {
    let a = run(
        "city-60",
        "seed-a",
        &["--store", "memory", "--duration", "30", "--seed", "1"],
    );
    let b = run(
        "city-60",
        "seed-b",
        &["--store", "memory", "--duration", "30", "--seed", "2"],
    );
    assert_ne!(comparable(a), comparable(b));
}

#[test]
fn shortened_city_60_on_etcd_reports_and_never_overlaps_leases() {
    let r = run("city-60", "city", &["--duration", "150"]);
    assert!(r["store"].as_str().unwrap().contains("etcd"));
    assert!(
        r["vehicles"]["v2v"].as_u64().unwrap() > 50,
        "{}",
        r["vehicles"]
    );
    assert!(
        r["vehicles"]["non_v2v"].as_u64().unwrap() > 5,
        "{}",
        r["vehicles"]
    );
    assert!(
        r["pedestrians"].as_u64().unwrap() > 0,
        "pedestrians walked: {}",
        r["pedestrians"]
    );
    assert_eq!(
        r["leases"]["overlaps"], 0,
        "no two leases on one block overlap"
    );
    assert!(r["leases"]["applied"].as_u64().unwrap() > 10);
    assert!(
        r["leases"]["observed"].as_u64().unwrap() > 0,
        "non-V2V cars and pedestrians got priority leases"
    );
    assert!(r["comm"]["etcd_ops"].as_u64().unwrap() > 1000);
    let comm = &r["comm"];
    let bytes = comm["bytes_per_vehicle_per_s"].as_f64().unwrap();
    assert!(bytes > 0.0);
    // The split by kind adds up to the whole; the lease table is written (every commit)
    // and so are the cars' states.
    let kind = |k: &str| comm["bytes_by_kind"][k].as_f64().unwrap();
    let parts = [
        "leases_written",
        "leases_read",
        "other_written",
        "other_read",
    ];
    let sum: f64 = parts.iter().map(|k| kind(k)).sum();
    assert!((sum - bytes).abs() < 1e-6 * bytes, "{comm}");
    assert!(
        kind("leases_written") > 0.0 && kind("other_written") > 0.0,
        "{comm}"
    );
    assert!(r["sim_seconds"].as_f64().unwrap() >= 149.9);
    // Emergency stops are braked at the car's limit (scenario default `emergency_stops =
    // "physical"`), not made within one SUMO step: some car braked harder than SUMO's
    // normal 4.5 m/s^2, none harder than the limit.
    let b = &r["braking"];
    assert_eq!(b["steps_over"], 0, "{b}");
    let (max, limit) = (
        b["max_decel"].as_f64().unwrap(),
        b["limit"].as_f64().unwrap(),
    );
    assert!(max > 4.6 && max <= limit * 1.01, "{b}");
}

#[test]
fn city_traffic_is_the_same_on_every_backend() {
    let first = if cfg!(feature = "libsumo") {
        "libsumo"
    } else {
        "traci"
    };
    let a = run(
        "city-60",
        "city-lib",
        &["--store", "memory", "--duration", "60", "--backend", first],
    );
    let b = run(
        "city-60",
        "city-traci",
        &[
            "--store",
            "memory",
            "--duration",
            "60",
            "--backend",
            "traci",
        ],
    );
    assert!(
        a["vehicles"]["v2v"].as_u64().unwrap() > 10 && a["pedestrians"].as_u64().unwrap() > 0,
        "non-trivial traffic"
    );
    if cfg!(feature = "libsumo") {
        // SUMO's C++ library without Python: the same SUMO again.
        let c = run(
            "city-60",
            "city-cpp",
            &[
                "--store",
                "memory",
                "--duration",
                "60",
                "--backend",
                "libsumo-cpp",
            ],
        );
        assert_eq!(c["backend"], "libsumo-cpp");
        assert_eq!(
            comparable(c),
            comparable(b.clone()),
            "libsumo-cpp and TraCI differ on city traffic"
        );
    }
    assert_eq!(
        comparable(a),
        comparable(b),
        "{first} and TraCI differ on city traffic"
    );
}

#[test]
fn turning_cars_stay_inside_their_windows_at_the_city_crossroads() {
    // All connected, no pedestrians: any collision is the lease schedule's. Before the
    // scheduler capped each turn's speed through the box, this run had its first
    // collision (a right-turning car, slowed by SUMO's junction lane, still in a block
    // when a straight car's window began) at 32.7 s and three more within 180 s.
    let r = run(
        "city-v2v-turns",
        "turns",
        &["--store", "memory", "--duration", "180"],
    );
    let v2v = r["vehicles"]["v2v"].as_u64().unwrap();
    assert!(v2v >= 60, "a dense run: {v2v} connected cars");
    assert_eq!(
        r["collisions"].as_u64(),
        Some(0),
        "{}",
        r["colliding_pairs"]
    );
    assert_eq!(r["leases"]["overlaps"].as_u64(), Some(0));
}

#[test]
fn emergency_stops_are_braked_at_the_limit_unless_asked_to_be_instant() {
    // The same 150 s of city-60: by default a connected car's emergency stop is braked at
    // the scheduler's limit; `--emergency-stops instant` lets SUMO make it within one step,
    // which some stop then exceeds (the behaviour before session 16, kept to compare).
    let physical = run(
        "city-60",
        "stops-physical",
        &["--store", "memory", "--duration", "150"],
    );
    let instant = run(
        "city-60",
        "stops-instant",
        &[
            "--store",
            "memory",
            "--duration",
            "150",
            "--emergency-stops",
            "instant",
        ],
    );
    let (p, i) = (&physical["braking"], &instant["braking"]);
    assert_eq!(p["steps_over"], 0, "{p}");
    assert!(i["steps_over"].as_u64().unwrap() > 0, "{i}");
    assert!(
        i["max_decel"].as_f64().unwrap() > i["limit"].as_f64().unwrap() * 1.01,
        "{i}"
    );
}
