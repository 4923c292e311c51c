//! The Rust side of the on-car protocol (`leaseway agent --qcar-udp`) against the Python
//! agent that runs on a car (hil/qcar_agent.py), here over a fake `pal` (the drive model
//! of tests/python/fakepal): both ends of protocol v3 agree (sealed with one key), the car's own watchdog
//! stops it when the commands stop, and a restarted agent drives it again at once.

use leaseway_hil::auth::CarKey;
use leaseway_hil::link::CarLink;
use leaseway_hil::protocol::UdpCar;
use std::path::PathBuf;
use std::process::{Child, Command};
use std::time::Duration;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

struct Kill(Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn the_python_car_agent_speaks_protocol_v3() {
    let venv = root().join(".venv/bin/python");
    let python = if venv.exists() {
        venv
    } else {
        PathBuf::from("python3")
    };
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let key = CarKey::generate().unwrap();
    let key_file = std::env::temp_dir().join(format!("leaseway-car-key-{}", std::process::id()));
    std::fs::write(&key_file, key.to_hex()).unwrap();
    let child = Command::new(&python)
        .arg(root().join("hil/qcar_agent.py"))
        .arg("--key-file")
        .arg(&key_file)
        .args([
            "--bind",
            "127.0.0.1",
            "--port",
            &port.to_string(),
            "--watchdog",
            "0.5",
        ])
        .env("PYTHONPATH", root().join("tests/python/fakepal"))
        .spawn()
        .unwrap_or_else(|e| panic!("python ({}) must be installed: {e}", python.display()));
    let _guard = Kill(child);
    let mut car = UdpCar::new(
        &format!("127.0.0.1:{port}"),
        Duration::from_millis(300),
        key.clone(),
    )
    .unwrap();
    // It takes a moment to start.
    let mut up = false;
    for _ in 0..50 {
        if car.read().is_ok() {
            up = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(up, "hil/qcar_agent.py did not answer on udp {port}");
    for _ in 0..30 {
        car.command(0.3).unwrap();
        std::thread::sleep(Duration::from_millis(100));
    }
    let r = car.read().unwrap();
    assert!((r.vel[1] - 0.3).abs() < 0.05, "holds 0.3 m/s: {r:?}");
    assert!(
        r.pos[1] > 0.4 && (r.pos[0] - 1.8).abs() < 1e-9,
        "odometry along its heading: {r:?}"
    );
    assert!(r.age_s.is_some_and(|a| a < 0.1));
    std::thread::sleep(Duration::from_millis(1500));
    let r = car.read().unwrap();
    assert!(r.vel[1].abs() < 0.01, "its watchdog stopped it: {r:?}");
    // The PC's agent restarts (a new link, a new session, numbering from 1): the car
    // follows it at once.
    let mut again = UdpCar::new(
        &format!("127.0.0.1:{port}"),
        Duration::from_millis(300),
        key.clone(),
    )
    .unwrap();
    for _ in 0..20 {
        again.command(0.3).unwrap();
        std::thread::sleep(Duration::from_millis(100));
    }
    let r = again.read().unwrap();
    assert!(
        (r.vel[1] - 0.3).abs() < 0.05,
        "the restarted agent drives it: {r:?}"
    );
    // An agent with another key gets no answer at all.
    let mut stranger = UdpCar::new(
        &format!("127.0.0.1:{port}"),
        Duration::from_millis(300),
        CarKey::generate().unwrap(),
    )
    .unwrap();
    assert!(stranger.read().is_err());
    let _ = std::fs::remove_file(&key_file);
}
