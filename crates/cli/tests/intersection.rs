//! `leaseway intersection`: physical cars alone (here an emulated QCar and its real agent),
//! no co-simulation, against a real etcd.

mod common;
use common::*;
use leaseway_store::Kv;
use std::time::{Duration, Instant};

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Waits (up to 30 s) until something accepts connections on `port`.
fn wait_for_port(port: u16) {
    let until = Instant::now() + Duration::from_secs(30);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(Instant::now() < until, "nothing listens on {port}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Waits (up to `within`) for `child` to end; its exit code.
fn wait_exit(child: &mut std::process::Child, within: Duration) -> Option<i32> {
    let until = Instant::now() + within;
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s.code();
        }
        if Instant::now() > until {
            let _ = child.kill();
            panic!("still running after {within:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn one_physical_car_alone_crosses_inside_its_lease_and_its_agent_ends_with_the_run() {
    let etcd = leaseway_store::EtcdServer::start().expect("etcd (scripts/setup.sh)");
    let d = tmp("intersection");
    let prefix = "/leaseway/lab-test";
    let port = free_port();
    let mut emulator = spawn_leaseway(&[
        "qcar-emulator",
        "--http",
        &format!("127.0.0.1:{port}"),
        "--start",
        "1.8,0",
        "--heading",
        "90",
        "--lane-length",
        "4.5",
    ]);
    wait_for_port(port);
    let out = d.join("out");
    let mut ix = spawn_leaseway(&[
        "intersection",
        "--cars",
        "qcar-s",
        "--etcd",
        &etcd.client_url,
        "--prefix",
        prefix,
        "--duration",
        "60",
        "--out",
        out.to_str().unwrap(),
    ]);
    let mut agent = spawn_leaseway(&[
        "agent",
        "--qcar-http",
        &format!("http://127.0.0.1:{port}"),
        "--etcd",
        &etcd.client_url,
        "--prefix",
        prefix,
        "--id",
        "qcar-s",
        "--depart-at",
        "1",
        "--duration",
        "90",
        "--report",
        d.join("agent.json").to_str().unwrap(),
    ]);
    let code = wait_exit(&mut ix, Duration::from_secs(120));
    let ix_out = ix.wait_with_output().unwrap();
    assert_eq!(code, Some(0), "{}", text(&ix_out));
    // The run's end reaches the agent through the clock document: it stops its car and ends.
    assert_eq!(wait_exit(&mut agent, Duration::from_secs(30)), Some(0));
    let _ = emulator.kill();
    let _ = emulator.wait();
    let r = report(&out);
    let car = &r["cars"][0];
    assert_eq!(car["id"], "qcar-s");
    assert_eq!(car["crossed"], true, "{r:#}");
    assert_eq!(car["outside_lease_steps"], 0, "{r:#}");
    // 0.8 m of box and 0.42 m of car at the paper's 0.3 m/s: about 4 s.
    let crossing = car["crossing_s"].as_f64().expect("a crossing time");
    assert!((3.5..6.0).contains(&crossing), "{crossing}");
    assert_eq!(r["overlaps"], 0);
    assert!(r["problems"].as_array().unwrap().is_empty(), "{r:#}");
    // The agent took its frame and policy from what the intersection published.
    let agent_report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("agent.json")).unwrap()).unwrap();
    assert_eq!(agent_report["released"], true);
    let agent_log = String::from_utf8_lossy(&agent.wait_with_output().unwrap().stderr).to_string();
    assert!(
        agent_log.contains("the mat frame of the scenario"),
        "{agent_log}"
    );
}

#[test]
fn an_earlier_run_under_the_prefix_is_refused_and_a_car_that_never_comes_fails_the_run() {
    let etcd = leaseway_store::EtcdServer::start().expect("etcd (scripts/setup.sh)");
    let d = tmp("intersection-leftovers");
    let prefix = "/leaseway/lab-leftovers";
    let kv = leaseway_store::EtcdKv::connect(
        leaseway_store::shared_runtime().unwrap(),
        std::slice::from_ref(&etcd.client_url),
    )
    .unwrap();
    kv.put(&format!("{prefix}/car/old/state"), b"{}").unwrap();
    let out = d.join("out");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "intersection",
            "--cars",
            "nobody",
            "--etcd",
            &etcd.client_url,
            "--prefix",
            prefix,
            "--duration",
            "0.5",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        leaseway(&args)
    };
    let refused = run(&[]);
    assert_eq!(refused.status.code(), Some(2), "{}", text(&refused));
    assert!(text(&refused).contains("--fresh"), "{}", text(&refused));
    let fresh = run(&["--fresh"]);
    assert_eq!(fresh.status.code(), Some(1), "{}", text(&fresh));
    assert!(
        text(&fresh).contains("car nobody did not cross"),
        "{}",
        text(&fresh)
    );
    let (old, _) = kv.get_prefix(&format!("{prefix}/car/old/")).unwrap();
    assert!(old.is_empty(), "--fresh cleared the earlier run's keys");
    // The clock says the run is over, so agents started late end at once.
    let (clock, _) = kv.get_prefix(&format!("{prefix}/clock")).unwrap();
    let doc: serde_json::Value = serde_json::from_slice(&clock[0].value).unwrap();
    assert_eq!(doc["running"], false);
    let r = report(&out);
    assert_eq!(r["cars"][0]["states"], 0);
}

#[test]
fn a_bad_obstacle_or_blind_car_is_refused_naming_the_flag() {
    let o = leaseway(&["intersection", "--cars", "a", "--obstacle", "1,2"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--obstacle 1,2"), "{}", text(&o));
    assert!(text(&o).contains("X,Y,APPEARS"), "{}", text(&o));
    let o = leaseway(&["intersection", "--cars", "a", "--obstacle", "0,0,5,3"]);
    assert!(text(&o).contains("clear after it appears"), "{}", text(&o));
    let o = leaseway(&["intersection", "--cars", "a", "--blind", "up@3"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("south, north, east or west"),
        "{}",
        text(&o)
    );
    let o = leaseway(&["intersection", "--cars", "a", "--blind", "west@NaN"]);
    assert!(text(&o).contains("DEPART_S"), "{}", text(&o));
}
