//! etcd faults mid-run, against real etcd processes: the leader killed, a follower
//! killed, a member paused, a member down from the start, a single etcd restarted. Each
//! run of city-60 must finish with its report, no collision, no overlap, and report the
//! outage where its requests met one.

mod common;
use common::*;
use leaseway_store::{EtcdCluster, EtcdKv, Kv};
use std::process::Child;
use std::time::Duration;

/// `leaseway run city-60` for 60 s against `urls` (the first is the member its requests
/// go to first), output in `d`.
fn run(urls: &[String], d: &std::path::Path) -> Child {
    spawn_leaseway(&[
        "run",
        scenario("city-60").to_str().unwrap(),
        "--duration",
        "60",
        "--etcd",
        &urls.join(","),
        "--fresh",
        "--out",
        d.to_str().unwrap(),
    ])
}

/// The run ended with its report, safely; the report.
fn finished_safely(child: Child, d: &std::path::Path) -> serde_json::Value {
    let o = child.wait_with_output().unwrap();
    let t = text(&o);
    assert!(!t.contains("panicked"), "{t}");
    assert!(
        matches!(o.status.code(), Some(0) | Some(1)),
        "the run ended on the fault: {t}"
    );
    let r = report(d);
    assert_eq!(r["collisions"], 0, "{t}");
    assert_eq!(r["leases"]["overlaps"], 0, "{t}");
    assert!(r["arrived"].as_u64().unwrap() > 10, "{t}");
    eprintln!(
        "{}: store_outages {}, arrived {}, collisions {}, overlaps {}",
        d.display(),
        r["store_outages"],
        r["arrived"],
        r["collisions"],
        r["leases"]["overlaps"]
    );
    r
}

/// `urls` with member `first` first.
fn first(urls: &[String], first: usize) -> Vec<String> {
    let mut v = vec![urls[first].clone()];
    v.extend(
        urls.iter()
            .enumerate()
            .filter(|(i, _)| *i != first)
            .map(|(_, u)| u.clone()),
    );
    v
}

fn the_store_failed_over(r: &serde_json::Value) {
    let o = &r["store_outages"];
    assert!(o["retries"].as_u64().unwrap() > 0, "{o}");
    assert!(o["failovers"].as_u64().unwrap() > 0, "{o}");
}

#[test]
fn the_leader_killed_mid_run() {
    let mut c = EtcdCluster::start(3).expect("etcd (scripts/setup.sh)");
    let leader = c.wait_for_leader(Duration::from_secs(30)).unwrap();
    let urls = first(&c.client_urls(), leader);
    let d = tmp("leader-killed");
    let child = run(&urls, &d);
    first_lease(&urls);
    c.kill(leader);
    let r = finished_safely(child, &d);
    the_store_failed_over(&r);
}

#[test]
fn a_follower_killed_mid_run() {
    let mut c = EtcdCluster::start(3).expect("etcd (scripts/setup.sh)");
    let leader = c.wait_for_leader(Duration::from_secs(30)).unwrap();
    let follower = (leader + 1) % 3;
    let urls = first(&c.client_urls(), follower);
    let d = tmp("follower-killed");
    let child = run(&urls, &d);
    first_lease(&urls);
    c.kill(follower);
    let r = finished_safely(child, &d);
    the_store_failed_over(&r);
}

#[test]
fn a_member_paused_mid_run() {
    let c = EtcdCluster::start(3).expect("etcd (scripts/setup.sh)");
    let urls = c.client_urls();
    let d = tmp("member-paused");
    let child = run(&urls, &d);
    first_lease(&urls);
    c.pause(0);
    // Paused until the run has moved its requests to another member and gone on.
    let kv = EtcdKv::connect(leaseway_store::shared_runtime().unwrap(), &urls[1..]).unwrap();
    let (_, before) = kv.get_prefix("/leaseway/city-60").unwrap();
    let went_on = (0..6000).any(|_| {
        let (_, now) = kv.get_prefix("/leaseway/city-60").unwrap();
        now > before + 100 || {
            std::thread::sleep(Duration::from_millis(20));
            false
        }
    });
    c.resume(0);
    assert!(went_on, "the run stood still while a member was paused");
    let r = finished_safely(child, &d);
    the_store_failed_over(&r);
}

#[test]
fn a_member_down_from_the_start() {
    let mut c = EtcdCluster::start(3).expect("etcd (scripts/setup.sh)");
    c.kill(0);
    let d = tmp("member-down");
    let r = finished_safely(run(&c.client_urls(), &d), &d);
    assert_eq!(
        r["store_outages"]["longest_s"], 0.0,
        "a member down at the start costs nothing"
    );
}

#[test]
fn a_single_etcd_restarted_mid_run() {
    let mut c = EtcdCluster::start(1).expect("etcd (scripts/setup.sh)");
    let urls = c.client_urls();
    let d = tmp("single-restart");
    let child = run(&urls, &d);
    first_lease(&urls);
    c.kill(0);
    c.restart(0).unwrap();
    let r = finished_safely(child, &d);
    assert!(r["store_outages"]["retries"].as_u64().unwrap() > 0, "{r}");
}
