//! `leaseway qcar-emulator`: a QCar in rapier2d (leaseway-qcar: drive train, the paper's
//! speed controller at 100 Hz, encoder odometry) run in real time, behind both car
//! interfaces: the lab's HTTP service and leaseway's on-car agent protocol. It drives a
//! straight lane from its start pose along its heading, as the lab's cars do, and stops
//! at the end of the mat. It holds still when it hears no command for `watchdog_s`.

use crate::http::{Handler, Incoming, Server};
use leaseway_qcar::{Lane, Pose, QcarParams, QcarWorld, SimQcar, SpeedGains};
use serde_json::json;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How to run the emulator.
#[derive(Clone, Debug)]
pub struct EmulatorConfig {
    /// Start pose on the mat (metres), the car's reference point.
    pub start: [f64; 2],
    /// Heading, degrees (0 = +x, 90 = +y), as the lab's service takes it.
    pub heading_deg: f64,
    /// Length of the straight lane it drives, metres (it stops `stop_margin_m` before its end).
    pub lane_length_m: f64,
    /// Held back from the lane's end.
    pub stop_margin_m: f64,
    /// Holds still after this long without a command (0: never).
    pub watchdog_s: f64,
    /// Seed of the encoder's noise.
    pub seed: u64,
    /// Physics and control period, seconds.
    pub period_s: f64,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        EmulatorConfig {
            start: [1.8, 0.0],
            heading_deg: 90.0,
            lane_length_m: 3.2,
            stop_margin_m: 0.3,
            watchdog_s: 1.0,
            seed: 1,
            period_s: 0.01,
        }
    }
}

/// What the emulated car is doing (for the interfaces and for tests).
#[derive(Clone, Debug, PartialEq)]
pub struct CarView {
    /// Reported position (start pose plus odometry along the heading), mat metres.
    pub pos: [f64; 2],
    /// Reported speed (tach), m/s.
    pub speed: f64,
    /// The nominal heading's unit vector.
    pub dir: [f64; 2],
    /// Ground truth position, mat metres.
    pub true_pos: [f64; 2],
    /// Ground truth speed.
    pub true_speed: f64,
    /// The speed last commanded.
    pub target: f64,
    /// The watchdog has stopped the car since the last command.
    pub watchdog_tripped: bool,
    /// Commands received.
    pub commands: u64,
    /// Seconds since it started.
    pub t: f64,
}

struct State {
    world: QcarWorld,
    cfg: EmulatorConfig,
    dir: [f64; 2],
    target: f64,
    last_command: Instant,
    tripped: bool,
    commands: u64,
    started: Instant,
}

impl State {
    fn view(&self) -> CarView {
        let car = self.world.cars().next().expect("the emulator's car");
        let pose = self.world.pose("qcar").expect("the emulator's car");
        let s = car.odometry.s;
        CarView {
            pos: [
                self.cfg.start[0] + s * self.dir[0],
                self.cfg.start[1] + s * self.dir[1],
            ],
            speed: car.odometry.speed,
            dir: self.dir,
            true_pos: [pose.x, pose.y],
            true_speed: car.true_speed,
            target: self.target,
            watchdog_tripped: self.tripped,
            commands: self.commands,
            t: self.started.elapsed().as_secs_f64(),
        }
    }

    fn set_speed(&mut self, v: f64) {
        self.target = v.clamp(0.0, 2.0);
        self.last_command = Instant::now();
        self.tripped = false;
        self.commands += 1;
    }

    fn step(&mut self) {
        if self.cfg.watchdog_s > 0.0
            && self.last_command.elapsed().as_secs_f64() > self.cfg.watchdog_s
        {
            self.tripped = true;
        }
        let end = self.cfg.lane_length_m - self.cfg.stop_margin_m;
        let period = self.cfg.period_s;
        let target = self.target;
        let tripped = self.tripped;
        let car = self.world.car_mut("qcar").expect("the emulator's car");
        let s = car.odometry.s;
        // The end of the mat: a lab car's own program stops it there.
        car.target_speed = if tripped || s >= end {
            0.0
        } else {
            target.min(leaseway_core::stop_speed(end - s, 0.6))
        };
        self.world.step(period);
    }
}

/// A running emulator; stops when dropped.
pub struct Emulator {
    state: Arc<Mutex<State>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    http: Option<Server>,
    udp: Option<crate::protocol::CarEndpoint>,
}

impl Emulator {
    /// Starts the car and its physics loop; interfaces are added with `serve_*`.
    pub fn start(cfg: EmulatorConfig) -> Emulator {
        let h = cfg.heading_deg.to_radians();
        let dir = [h.cos(), h.sin()];
        let lane = Lane::new(vec![
            cfg.start,
            [
                cfg.start[0] + cfg.lane_length_m * dir[0],
                cfg.start[1] + cfg.lane_length_m * dir[1],
            ],
        ]);
        let mut world = QcarWorld::new();
        let mut car = SimQcar::new(
            "qcar",
            QcarParams::default(),
            lane,
            0.0,
            SpeedGains::default(),
            cfg.seed,
        );
        car.ramp = Some((leaseway_core::Limits::QCAR.accel, f64::INFINITY));
        world.add_qcar(
            car,
            Pose {
                x: cfg.start[0],
                y: cfg.start[1],
                heading: h,
            },
        );
        let state = Arc::new(Mutex::new(State {
            world,
            dir,
            target: 0.0,
            last_command: Instant::now(),
            tripped: false,
            commands: 0,
            started: Instant::now(),
            cfg: cfg.clone(),
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let (st, flag) = (state.clone(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("qcar-emulator".into())
            .spawn(move || {
                // Paced to the wall clock: step k runs at start + k * period.
                let t0 = Instant::now();
                let mut k: u64 = 0;
                while !flag.load(Ordering::Relaxed) {
                    k += 1;
                    let due = t0 + Duration::from_secs_f64(k as f64 * cfg.period_s);
                    if let Some(wait) = due.checked_duration_since(Instant::now()) {
                        std::thread::sleep(wait);
                    }
                    st.lock().unwrap_or_else(|e| e.into_inner()).step();
                }
            })
            .expect("spawning the emulator's loop");
        Emulator {
            state,
            stop,
            thread: Some(thread),
            http: None,
            udp: None,
        }
    }

    /// What the car is doing now.
    pub fn view(&self) -> CarView {
        self.state.lock().unwrap_or_else(|e| e.into_inner()).view()
    }

    /// Serves the lab's HTTP interface on `bind`; returns its address.
    pub fn serve_http(&mut self, bind: &str) -> std::io::Result<std::net::SocketAddr> {
        let st = self.state.clone();
        let handler: Handler = Arc::new(move |r: &Incoming| handle(&st, r));
        let s = Server::start(bind, handler)?;
        let a = s.addr();
        self.http = Some(s);
        Ok(a)
    }

    /// Serves leaseway's on-car protocol on `bind` (what `hil/qcar_agent.py` serves on a
    /// real car), taking datagrams sealed with `key` only; returns its address.
    pub fn serve_udp(
        &mut self,
        bind: &str,
        key: crate::auth::CarKey,
    ) -> std::io::Result<std::net::SocketAddr> {
        let st = self.state.clone();
        let read = {
            let st = st.clone();
            move || {
                let v = st.lock().unwrap_or_else(|e| e.into_inner()).view();
                (
                    v.pos,
                    [v.speed * v.dir[0], v.speed * v.dir[1]],
                    v.dir[1].atan2(v.dir[0]),
                )
            }
        };
        let command = move |speed: f64| {
            st.lock()
                .unwrap_or_else(|e| e.into_inner())
                .set_speed(speed)
        };
        let e = crate::protocol::CarEndpoint::start(bind, key, Box::new(read), Box::new(command))?;
        let a = e.addr();
        self.udp = Some(e);
        Ok(a)
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        self.http = None;
        self.udp = None;
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn handle(st: &Arc<Mutex<State>>, r: &Incoming) -> (u16, String) {
    let mut s = st.lock().unwrap_or_else(|e| e.into_inner());
    let v = s.view();
    // Integer cos and sin, as the lab's service reports a heading along the mat's axes.
    let round = |x: f64| if x.abs() < 1e-9 { 0.0 } else { x.round() };
    match (r.method.as_str(), r.path.as_str()) {
        ("GET", "/perception/getSelfLocation") => (200, json!({ "data": v.pos }).to_string()),
        ("GET", "/perception/getSelfSpeed") => (200, json!({ "data": [v.speed * v.dir[0], v.speed * v.dir[1]] }).to_string()),
        ("GET", "/perception/getSelfHeading") => (200, json!({ "data": [round(v.dir[0]) as i64, round(v.dir[1]) as i64] }).to_string()),
        ("GET", "/perception/getSurrounding") => (200, json!({ "data": {} }).to_string()),
        ("GET", "/emulator/truth") => (
            200,
            json!({ "data": { "position": v.true_pos, "speed": v.true_speed, "target": v.target, "watchdog_tripped": v.watchdog_tripped, "commands": v.commands, "t": v.t } }).to_string(),
        ),
        ("POST", "/control/setSelfSpeed") => {
            let speed = serde_json::from_slice::<serde_json::Value>(&r.body).ok().and_then(|b| b.get("speed").and_then(|x| x.as_f64())).filter(|x| x.is_finite());
            match speed {
                Some(x) => {
                    s.set_speed(x);
                    (200, json!({ "data": "success" }).to_string())
                }
                None => (400, json!({ "error": "body must be {\"speed\": <finite number>}" }).to_string()),
            }
        }
        _ => (404, json!({ "error": format!("no {} {}", r.method, r.path) }).to_string()),
    }
}
