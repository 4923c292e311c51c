//! `leaseway study`: the point-mass study at city scale (a car at city speed passes the
//! stretch after the box within one step; it still counts as crossed).

mod common;
use common::*;

#[test]
fn the_city_study_runs_with_more_than_two_cars() {
    let d = tmp("study-city");
    let o = leaseway(&[
        "study",
        "--scale",
        "city",
        "--cars",
        "12",
        "--store",
        "memory",
        "--out",
        d.to_str().unwrap(),
    ]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    assert!(!t.contains("not every car crossed"), "{t}");
    let r = report(&d);
    let policies = r["policies"].as_array().expect("policies");
    assert_eq!(policies.len(), 3, "{r}");
    for p in policies {
        assert_eq!(p["leases"]["applied"], 12, "every car applied: {p}");
        assert_eq!(p["collisions"], 0, "{p}");
        assert!(p["crossing_time_s"].as_f64().unwrap() > 0.0, "{p}");
    }
}
