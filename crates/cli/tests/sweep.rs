//! `leaseway sweep`: one scenario over several seeds, each a real `leaseway run` (real
//! SUMO, memory store), summed up in sweep.json; its exit status says whether every seed
//! passed.

mod common;
use common::*;

fn sweep_json(out: &std::path::Path) -> serde_json::Value {
    let f = out.join("sweep.json");
    serde_json::from_str(
        &std::fs::read_to_string(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display())),
    )
    .unwrap()
}

#[test]
fn a_sweep_runs_every_seed_and_sums_them_up() {
    let out = tmp("sweep");
    // 30 s of city-60: too short for its "dense" expectation, so every seed fails it.
    let o = leaseway(&[
        "sweep",
        scenario("city-60").to_str().unwrap(),
        "--seeds",
        "1-2,4",
        "--jobs",
        "2",
        "--duration",
        "30",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let j = sweep_json(&out);
    let seeds: Vec<u64> = j["seeds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["seed"].as_u64().unwrap())
        .collect();
    assert_eq!(seeds, vec![1, 2, 4], "{j}");
    let s = &j["summary"];
    assert_eq!(s["passing"], 0, "{s}");
    assert_eq!(s["errors"], 0, "{s}");
    let dense = s["failed_expectations"]
        .as_object()
        .unwrap()
        .iter()
        .find(|(k, _)| k.starts_with("dense"))
        .map(|(_, n)| n.as_u64().unwrap());
    assert_eq!(dense, Some(3), "{s}");
    // What each seed's own report says, summed.
    let mut vehicles = 0;
    for seed in [1, 2, 4] {
        let r = report(&out.join(format!("s{seed}")));
        assert_eq!(r["seed"], seed, "the seed reached the run");
        // Every vehicle the demand generated counts, inserted or not.
        let d = &r["demand"];
        assert!(d["generated"].as_u64().unwrap() >= r["vehicles"]["total"].as_u64().unwrap());
        assert_eq!(
            d["generated"],
            d["inserted"].as_u64().unwrap() + d["undeparted"].as_u64().unwrap()
        );
        vehicles += d["generated"].as_u64().unwrap();
    }
    assert!(vehicles > 0);
    assert_eq!(s["vehicles"], vehicles, "{s}");
    assert!(
        text(&o).contains("seeds passing every expectation    0 of 3"),
        "{}",
        text(&o)
    );
}

#[test]
fn a_sweep_of_passing_seeds_exits_0_and_bad_seeds_are_an_error() {
    let out = tmp("sweep-pass");
    let o = leaseway(&[
        "sweep",
        scenario("paper-2-safety").to_str().unwrap(),
        "--seeds",
        "1,2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let j = sweep_json(&out);
    assert_eq!(j["summary"]["passing"], 2, "{j}");
    assert_eq!(j["summary"]["colliding_pairs"], 0, "{j}");
    let bad = leaseway(&[
        "sweep",
        scenario("paper-2-safety").to_str().unwrap(),
        "--seeds",
        "4-x",
    ]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(
        text(&bad).contains("--seeds `4-x`: `x` is not a seed"),
        "{}",
        text(&bad)
    );
}

#[test]
fn a_sweep_at_sumos_junction_runs_the_same_demand_there() {
    let out = tmp("sweep-tl");
    let o = leaseway(&[
        "sweep",
        scenario("city-60").to_str().unwrap(),
        "--seeds",
        "3",
        "--duration",
        "60",
        "--junction",
        "traffic-light",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.code().is_some_and(|c| c < 2), "{}", text(&o));
    assert!(
        text(&o).contains("at a traffic-light junction"),
        "{}",
        text(&o)
    );
    assert_eq!(sweep_json(&out)["junction"], "traffic-light");
    let tl = report(&out.join("s3"));
    assert_eq!(tl["junction"], "traffic_light", "{tl}");
    assert!(tl["policy"].is_null(), "{tl}");
    // The scenario's own junction on the same seed: the same demand.
    let own = tmp("sweep-tl-own");
    let o = leaseway(&[
        "run",
        scenario("city-60").to_str().unwrap(),
        "--seed",
        "3",
        "--duration",
        "60",
        "--store",
        "memory",
        "--out",
        own.to_str().unwrap(),
    ]);
    assert!(o.status.code().is_some_and(|c| c < 2), "{}", text(&o));
    let lw = report(&own);
    assert_eq!(lw["junction"], "leaseway", "{lw}");
    assert!(lw["vehicles"]["total"].as_u64().unwrap() > 0);
    assert_eq!(tl["vehicles"], lw["vehicles"], "same demand");
    // A policy is leaseway's: not with SUMO's junction.
    let bad = leaseway(&[
        "run",
        scenario("city-60").to_str().unwrap(),
        "--junction",
        "priority",
        "--policy",
        "lock",
    ]);
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad));
    assert!(
        text(&bad).contains("--policy runs at a leaseway junction, not with --junction priority"),
        "{}",
        text(&bad)
    );
}
