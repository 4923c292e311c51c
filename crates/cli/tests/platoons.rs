//! Platoons at a real SUMO crossroads: with `[scheduler] platoon_headway_ms`, the cars
//! queued behind a connected car apply for their own lease behind its, so the queue leaves
//! at speed: the time cars spend queued, and their delay, fall against the same scenario
//! with platoons off, and the leases stay apart.

mod common;
use common::*;

fn run(scenario: &std::path::Path, tag: &str) -> serde_json::Value {
    let out = tmp(tag);
    let o = leaseway(&[
        "run",
        scenario.to_str().unwrap(),
        "--store",
        "memory",
        "--duration",
        "300",
        "--out",
        out.to_str().unwrap(),
    ]);
    // (Exit 1: an expectation failed, as "served" does when the run is cut to 300 s.)
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", text(&o));
    report(&out)
}

#[test]
fn platoons_cut_the_time_cars_spend_queued_and_keep_leases_apart() {
    let on = scenario("city-platoons");
    let text_on = std::fs::read_to_string(&on).unwrap();
    assert!(text_on.contains("platoon_headway_ms = 1600"), "{text_on}");
    // The same scenario with platoons off, beside the committed one (its network is
    // found from the scenario's directory; not `.toml`, so no other test loads it).
    let off = on.with_file_name("city-platoons-off.test-scenario");
    std::fs::write(
        &off,
        text_on.replace("platoon_headway_ms = 1600", "platoon_headway_ms = 0"),
    )
    .unwrap();
    let r_off = run(&off, "platoons-off");
    std::fs::remove_file(&off).ok();
    let r_on = run(&on, "platoons-on");
    for r in [&r_on, &r_off] {
        assert_eq!(r["leases"]["overlaps"], 0, "{r}");
    }
    assert_eq!(r_on["collisions"], 0, "{r_on}");
    let queued = |r: &serde_json::Value| r["delay_budget"]["queued_s"].as_f64().unwrap();
    let delay = |r: &serde_json::Value| r["mean_delay_s"].as_f64().unwrap();
    assert!(
        queued(&r_on) < 0.5 * queued(&r_off),
        "queued {} s with platoons, {} s without",
        queued(&r_on),
        queued(&r_off)
    );
    assert!(
        delay(&r_on) < delay(&r_off),
        "delay {} s with platoons, {} s without",
        delay(&r_on),
        delay(&r_off)
    );
}
