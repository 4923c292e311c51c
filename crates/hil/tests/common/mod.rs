//! Shared by the HIL tests: a fake car service (misbehaving on demand), a real etcd with
//! the intersection's clock published, and an agent for the fake car.
#![allow(dead_code)]

use leaseway_clock::{TimeBase, TimeServer};
use leaseway_hil::agent::{Agent, AgentConfig};
use leaseway_hil::frame::IntersectionFile;
use leaseway_hil::http::{Handler, Incoming, Server};
use leaseway_hil::link::HttpCar;
use leaseway_store::{
    shared_runtime, ClockDoc, EtcdKv, EtcdServer, Kv, Layout, LeaseStore, OpCounts, VehicleState,
};
use std::sync::{Arc, Mutex};
use std::time::Duration;

#[derive(Clone, Copy, PartialEq, Debug)]
pub enum Mode {
    Good,
    Status500,
    Malformed,
    Stale,
    Jump,
}

pub struct FakeCar {
    pub mode: Mode,
    pub y: f64,
    /// Its speed north, m/s (what getSelfSpeed says).
    pub vy: f64,
    pub speeds: Vec<f64>,
}

pub fn fake_car() -> (Server, Arc<Mutex<FakeCar>>) {
    fake_car_at(0.6, 0.0)
}

pub fn fake_car_at(y: f64, vy: f64) -> (Server, Arc<Mutex<FakeCar>>) {
    let car = Arc::new(Mutex::new(FakeCar {
        mode: Mode::Good,
        y,
        vy,
        speeds: Vec::new(),
    }));
    let c = car.clone();
    let h: Handler = Arc::new(move |r: &Incoming| {
        let mut c = c.lock().unwrap();
        let unix = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_secs_f64();
        match (c.mode, r.path.as_str()) {
            (_, "/control/setSelfSpeed") => {
                let v: serde_json::Value = serde_json::from_slice(&r.body).unwrap();
                c.speeds.push(v["speed"].as_f64().unwrap());
                (200, r#"{"data":"success"}"#.into())
            }
            (Mode::Status500, _) => (500, r#"{"error":"ros node died"}"#.into()),
            (Mode::Malformed, "/perception/getSelfLocation") => (200, r#"{"data": [1.8, "#.into()),
            (Mode::Jump, "/perception/getSelfLocation") => (200, r#"{"data": [1.8, 2.9]}"#.into()),
            (_, "/perception/getSelfLocation") => (200, format!(r#"{{"data": [1.8, {}]}}"#, c.y)),
            (_, "/perception/getSelfSpeed") => (200, format!(r#"{{"data": [0, {}]}}"#, c.vy)),
            (_, "/perception/getSelfHeading") => (200, r#"{"data": [0, 1]}"#.into()),
            (Mode::Stale, "/perception/getSurrounding") => (
                200,
                format!(
                    r#"{{"data": {{"7": {{"location": [1.4, 2.5], "speed": [0, -0.3], "time": {}}}}}}}"#,
                    unix - 5.0
                ),
            ),
            (_, "/perception/getSurrounding") => (200, r#"{"data": {}}"#.into()),
            _ => (404, "{}".into()),
        }
    });
    (Server::start("127.0.0.1:0", h).unwrap(), car)
}

pub fn config() -> AgentConfig {
    AgentConfig {
        id: "qcar1".into(),
        prefix: "/test-hil".into(),
        file: IntersectionFile::default(),
        turn: leaseway_core::Turn::Straight,
        period_s: 0.1,
        lost_after_s: 0.5,
        max_speed: 2.0,
        stale_s: 1.0,
        depart_at: None,
        range_m: 3.0,
        v_max: None,
    }
}

/// A real etcd with the intersection's clock published under `/test-hil`, as a run does.
pub struct HilStore {
    pub _etcd: EtcdServer,
    pub _clock: TimeServer,
    /// The time base the clock serves (a test may step it).
    pub base: TimeBase,
    pub kv: Arc<dyn Kv>,
    pub layout: Layout,
    pub store: LeaseStore,
}

/// A fresh etcd of the test's own and a client for it.
pub fn etcd_kv() -> (EtcdServer, Arc<dyn Kv>) {
    let etcd = EtcdServer::start().expect("etcd-server must be installed (scripts/setup.sh)");
    let kv: Arc<dyn Kv> = Arc::new(
        EtcdKv::connect(
            shared_runtime().unwrap(),
            std::slice::from_ref(&etcd.client_url),
        )
        .unwrap(),
    );
    (etcd, kv)
}

pub fn hil_store() -> HilStore {
    let (etcd, kv) = etcd_kv();
    let base = TimeBase::new(0.0, 10.0);
    let key = leaseway_seal::Key::generate().unwrap();
    let clock = TimeServer::start("127.0.0.1:0", base.clone(), key.clone()).unwrap();
    let layout = Layout {
        prefix: "/test-hil".into(),
    };
    let ix = IntersectionFile::default()
        .scheduler(None)
        .unwrap()
        .intersection()
        .clone();
    let store = LeaseStore::new(kv.clone(), layout.clone(), ix);
    store
        .put_json(
            &layout.clock_key(),
            &ClockDoc {
                addr: clock.addr().to_string(),
                running: true,
                step_s: 0.1,
                key,
            },
            &mut OpCounts::default(),
        )
        .unwrap();
    HilStore {
        _etcd: etcd,
        _clock: clock,
        base,
        kv,
        layout,
        store,
    }
}

/// The state the agent last published for `qcar1`.
pub fn published_state(store: &LeaseStore, layout: &Layout, ops: &mut OpCounts) -> VehicleState {
    store
        .get_json::<VehicleState>(&layout.state_key("qcar1"), ops)
        .unwrap()
        .expect("a state")
}

/// An agent (`config()`) for the car served by `server`, over HTTP.
pub fn agent_for(server: &Server, kv: &Arc<dyn Kv>) -> Agent {
    let link = HttpCar::new(
        &format!("http://{}", server.addr()),
        Duration::from_millis(500),
    )
    .unwrap();
    Agent::new(config(), Box::new(link), kv.clone()).unwrap()
}
