//! SUMO dying mid-run and a TraCI peer closing the socket are errors that say so, not
//! panics or hangs.

use leaseway_sumo::traci::TraciBackend;
use leaseway_sumo::{find_sumo_home, SumoBackend, SumoError, SumoLaunch};
use std::io::{Read, Write};
use std::path::PathBuf;
use std::time::Duration;

#[test]
fn a_peer_that_closes_the_socket_is_reported() {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap().to_string();
    let server = std::thread::spawn(move || {
        let (mut s, _) = l.accept().unwrap();
        let mut buf = [0u8; 64];
        let _ = s.read(&mut buf).unwrap();
        // getVersion answer: status (ok) then the version command, then hang up.
        let mut msg = vec![7, 0x00, 0x00, 0, 0, 0, 0];
        let name = b"fake";
        let mut ver = vec![(1 + 1 + 4 + 4 + name.len()) as u8, 0x00];
        ver.extend_from_slice(&21i32.to_be_bytes());
        ver.extend_from_slice(&(name.len() as i32).to_be_bytes());
        ver.extend_from_slice(name);
        msg.extend_from_slice(&ver);
        let mut out = ((msg.len() + 4) as i32).to_be_bytes().to_vec();
        out.extend_from_slice(&msg);
        s.write_all(&out).unwrap();
    });
    let mut t = TraciBackend::connect(&addr, None, Duration::from_secs(5)).expect("handshake");
    server.join().unwrap();
    match t.step() {
        Err(SumoError::Closed(m)) => assert!(m.contains("closed"), "{m}"),
        other => panic!("expected Closed, got {other:?}"),
    }
}

#[test]
fn sumo_killed_mid_run_is_reported() {
    let dir = std::env::temp_dir().join(format!("leaseway-kill-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let routes = dir.join("r.rou.xml");
    std::fs::write(&routes, "<routes><vType id=\"c\" tau=\"1\"/><route id=\"r\" edges=\"S2C C2N\"/><flow id=\"f\" type=\"c\" route=\"r\" begin=\"0\" end=\"100\" period=\"2\"/></routes>").unwrap();
    let net = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../sumo/lab/leaseway.net.xml");
    let launch = SumoLaunch {
        net,
        routes: vec![routes],
        step_s: 0.1,
        seed: 1,
        end_s: 100.0,
        out_dir: dir,
    };
    let mut t = launch
        .start_traci(&find_sumo_home().expect("SUMO from the venv"))
        .unwrap();
    for _ in 0..10 {
        t.step().unwrap();
    }
    let pid = t.child_pid().unwrap();
    std::process::Command::new("kill")
        .args(["-9", &pid.to_string()])
        .status()
        .unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let e = (0..3)
        .map(|_| t.step())
        .find_map(|r| r.err())
        .expect("an error after SUMO died");
    assert!(matches!(e, SumoError::Closed(_)), "{e:?}");
}

#[test]
fn a_missing_route_file_is_named_before_sumo_starts() {
    let launch = SumoLaunch {
        net: "/nonexistent/x.net.xml".into(),
        routes: vec![],
        step_s: 0.1,
        seed: 1,
        end_s: 1.0,
        out_dir: std::env::temp_dir(),
    };
    let e = launch
        .start_traci(&find_sumo_home().unwrap())
        .err()
        .expect("fails");
    assert!(e.to_string().contains("/nonexistent/x.net.xml"), "{e}");
}
