//! leaseway's on-car agent protocol, version 2: JSON datagrams over UDP between
//! `leaseway agent --qcar-udp HOST:PORT` and the agent on the car (`hil/qcar_agent.py`, or
//! the emulator). Documented for other implementations in `hil/PROTOCOL.md`.
//!
//! - agent -> car `{"v":2,"type":"poll","session":A,"seq":N,"t_agent":S}`: asks for a state.
//! - agent -> car `{"v":2,"type":"command","session":A,"seq":N,"t_agent":S,"speed":V}`: the
//!   speed to hold (m/s); each command is also the heartbeat the car's watchdog waits for.
//! - car -> agent `{"v":2,"type":"state","session":C,"seq":M,"t_car":S,"pos":[x,y],
//!   "vel":[vx,vy],"heading":RAD,"echo":N,"held_s":H}`: answers every poll and command;
//!   `echo` is the request's seq, `held_s` how long the car held it before answering.
//! - car -> agent `{"v":2,"type":"error","echo":N,"why":"..."}`: a request it refused.
//!
//! Within a session sequence numbers only grow: a command older than the newest one is
//! ignored by the car, a state answering an older request by the agent (UDP reorders).
//! A session is one run of a side (its start, microseconds since the Unix epoch): a
//! restarted agent starts a new one, and the car follows it (version 1 had no sessions,
//! so a restarted agent's commands were refused until its numbers caught up).

use crate::link::AddressError;
use crate::link::{CarLink, CarReading, LinkError};
use serde::{Deserialize, Serialize};
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The protocol's version.
pub const VERSION: u32 = 2;

/// Every message of the protocol.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum Message {
    /// Agent asks for a state.
    Poll {
        /// The agent's session.
        session: u64,
        /// Sequence number.
        seq: u64,
        /// Agent's monotonic time, s.
        t_agent: f64,
    },
    /// Agent commands a speed.
    Command {
        /// The agent's session.
        session: u64,
        /// Sequence number.
        seq: u64,
        /// Agent's monotonic time, s.
        t_agent: f64,
        /// Speed to hold, m/s.
        speed: f64,
    },
    /// The car's state.
    State {
        /// The car's session.
        session: u64,
        /// The car's sequence number.
        seq: u64,
        /// The car's monotonic time, s.
        t_car: f64,
        /// Position, mat metres.
        pos: [f64; 2],
        /// Velocity, m/s.
        vel: [f64; 2],
        /// Heading, radians.
        heading: f64,
        /// The request answered.
        echo: u64,
        /// Time the car held the request, s.
        held_s: f64,
    },
    /// The car refused a request.
    Error {
        /// The request refused (0 if it could not be read).
        echo: u64,
        /// Why.
        why: String,
    },
}

#[derive(Serialize, Deserialize)]
struct Envelope {
    v: u32,
    #[serde(flatten)]
    msg: Message,
}

/// Encodes a message.
pub fn encode(m: &Message) -> Vec<u8> {
    serde_json::to_vec(&Envelope {
        v: VERSION,
        msg: m.clone(),
    })
    .expect("messages serialize")
}

/// Why a message is refused: its version, its type, its order, or its bytes.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct Refusal(pub String);

impl From<String> for Refusal {
    fn from(s: String) -> Self {
        Refusal(s)
    }
}

impl From<&str> for Refusal {
    fn from(s: &str) -> Self {
        Refusal(s.to_string())
    }
}

/// Decodes a datagram: checks the version first, so that a message of another version
/// is reported as such rather than as garbage.
pub fn decode(b: &[u8]) -> Result<Message, Refusal> {
    let v: serde_json::Value = serde_json::from_slice(b).map_err(|e| format!("not JSON: {e}"))?;
    match v.get("v").and_then(|x| x.as_u64()) {
        Some(x) if x == VERSION as u64 => {}
        Some(x) => return Err(format!("protocol version {x}, this side speaks {VERSION}").into()),
        None => return Err("no protocol version \"v\"".into()),
    }
    let e: Envelope = serde_json::from_value(v).map_err(|e| format!("bad message: {e}"))?;
    Ok(e.msg)
}

/// The car's side, in Rust (the emulator's): answers polls and commands.
pub struct CarEndpoint {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// Reads (pos, vel, heading) of the car.
pub type ReadFn = Box<dyn Fn() -> ([f64; 2], [f64; 2], f64) + Send>;
/// Applies a commanded speed.
pub type CommandFn = Box<dyn Fn(f64) + Send>;

/// Which agent a car follows: the session it takes commands from and the newest command
/// it applied. A command from a newer session (a restarted agent) is taken, and so is one
/// from any session once the followed one has been silent for the watchdog time; an older
/// session's, while the followed one is alive, is refused (two agents on one car).
#[derive(Clone, Debug, Default)]
pub struct Follow {
    session: u64,
    last_seq: u64,
    last_at: Option<f64>,
}

impl Follow {
    /// Whether to apply command `seq` of `session` arriving at car time `now` (s); the
    /// reason when not.
    pub fn accept(
        &mut self,
        session: u64,
        seq: u64,
        now: f64,
        watchdog_s: f64,
    ) -> Result<(), Refusal> {
        let silent = self.last_at.is_none_or(|t| now - t >= watchdog_s);
        if session != self.session {
            if session < self.session && !silent {
                return Err(format!(
                    "session {session} is older than the agent this car follows ({}); ignored",
                    self.session
                )
                .into());
            }
            *self = Follow {
                session,
                last_seq: 0,
                last_at: None,
            };
        }
        if seq <= self.last_seq {
            return Err(format!(
                "command {seq} out of order (newest {}); ignored",
                self.last_seq
            )
            .into());
        }
        self.last_seq = seq;
        self.last_at = Some(now);
        Ok(())
    }
}

/// A new session number: microseconds since the Unix epoch. The wall clock only orders a
/// side's restarts here; no lease or control time is taken from it.
pub fn new_session() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(1, |d| d.as_micros() as u64)
}

impl CarEndpoint {
    /// Serves on `bind`; `watchdog` is the car's (after that long without a command any
    /// agent may take over).
    pub fn start(
        bind: &str,
        watchdog: Duration,
        read: ReadFn,
        command: CommandFn,
    ) -> std::io::Result<CarEndpoint> {
        let sock = UdpSocket::bind(bind)?;
        sock.set_read_timeout(Some(Duration::from_millis(50)))?;
        let addr = sock.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("qcar-udp".into())
            .spawn(move || {
                let epoch = Instant::now();
                let me = new_session();
                let mut seq = 0u64;
                let mut follow = Follow::default();
                let mut buf = [0u8; 2048];
                while !flag.load(Ordering::Relaxed) {
                    let Ok((n, from)) = sock.recv_from(&mut buf) else {
                        continue;
                    };
                    let got = Instant::now();
                    let now = epoch.elapsed().as_secs_f64();
                    let answer = |echo: u64, seq: &mut u64| {
                        let (pos, vel, heading) = read();
                        *seq += 1;
                        Message::State {
                            session: me,
                            seq: *seq,
                            t_car: epoch.elapsed().as_secs_f64(),
                            pos,
                            vel,
                            heading,
                            echo,
                            held_s: got.elapsed().as_secs_f64(),
                        }
                    };
                    let reply = match decode(&buf[..n]) {
                        Err(why) => Message::Error {
                            echo: 0,
                            why: why.0,
                        },
                        Ok(Message::Command { seq: s, speed, .. }) if !speed.is_finite() => {
                            Message::Error {
                                echo: s,
                                why: "speed is not a number".into(),
                            }
                        }
                        Ok(Message::Command {
                            session,
                            seq: s,
                            speed,
                            ..
                        }) => match follow.accept(session, s, now, watchdog.as_secs_f64()) {
                            Ok(()) => {
                                command(speed);
                                answer(s, &mut seq)
                            }
                            Err(why) => Message::Error {
                                echo: s,
                                why: format!("{why}; speed {speed} not applied"),
                            },
                        },
                        Ok(Message::Poll { seq: s, .. }) => answer(s, &mut seq),
                        Ok(other) => Message::Error {
                            echo: 0,
                            why: format!("a car does not take {other:?}"),
                        },
                    };
                    let _ = sock.send_to(&encode(&reply), from);
                }
            })?;
        Ok(CarEndpoint {
            addr,
            stop,
            thread: Some(thread),
        })
    }

    /// Where it listens.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Drop for CarEndpoint {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The agent's side: a [`CarLink`] over the protocol.
pub struct UdpCar {
    sock: UdpSocket,
    addr: String,
    epoch: Instant,
    session: u64,
    seq: u64,
    /// The car's session and the newest state seen in it.
    car_session: u64,
    last_state: u64,
    /// The newest command sent, so that the car's refusal of it is not taken for noise.
    last_command: u64,
    /// Times the car's session changed (the car's agent restarted).
    pub car_restarts: u64,
    timeout: Duration,
    wire: (u64, u64),
    /// States that arrived out of order or answered an older request (dropped).
    pub out_of_order: u64,
}

impl UdpCar {
    /// A link to the car agent at `addr` (`host:port`).
    pub fn new(addr: &str, timeout: Duration) -> Result<UdpCar, AddressError> {
        let target = addr
            .to_socket_addrs()
            .map_err(|e| format!("--qcar-udp {addr}: {e}"))?
            .next()
            .ok_or_else(|| format!("--qcar-udp {addr}: no address"))?;
        let sock = UdpSocket::bind(if target.is_ipv4() {
            "0.0.0.0:0"
        } else {
            "[::]:0"
        })
        .map_err(|e| e.to_string())?;
        sock.connect(target).map_err(|e| e.to_string())?;
        Ok(UdpCar {
            sock,
            addr: addr.into(),
            epoch: Instant::now(),
            session: new_session(),
            seq: 0,
            car_session: 0,
            last_state: 0,
            last_command: 0,
            car_restarts: 0,
            timeout,
            wire: (0, 0),
            out_of_order: 0,
        })
    }

    /// Sends a request (a poll, or a command when `speed` is given) and waits for the
    /// state answering it.
    fn exchange(&mut self, speed: Option<f64>) -> Result<CarReading, LinkError> {
        self.seq += 1;
        let t_agent = self.epoch.elapsed().as_secs_f64();
        let m = match speed {
            Some(speed) => Message::Command {
                session: self.session,
                seq: self.seq,
                t_agent,
                speed,
            },
            None => Message::Poll {
                session: self.session,
                seq: self.seq,
                t_agent,
            },
        };
        let bytes = encode(&m);
        self.wire.0 += bytes.len() as u64;
        self.sock
            .send(&bytes)
            .map_err(|e| LinkError::Unreachable(format!("udp {}: {e}", self.addr)))?;
        let sent = Instant::now();
        let deadline = sent + self.timeout;
        let mut buf = [0u8; 2048];
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(LinkError::Unreachable(format!(
                    "udp {}: no answer to request {} within {} ms",
                    self.addr,
                    self.seq,
                    self.timeout.as_millis()
                )));
            }
            let _ = self.sock.set_read_timeout(Some(left));
            let n = match self.sock.recv(&mut buf) {
                Ok(n) => n,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    continue
                }
                Err(e) => return Err(LinkError::Unreachable(format!("udp {}: {e}", self.addr))),
            };
            self.wire.1 += n as u64;
            match decode(&buf[..n]).map_err(|r| LinkError::Protocol(r.0))? {
                Message::State {
                    session,
                    seq,
                    pos,
                    vel,
                    heading,
                    echo,
                    held_s,
                    ..
                } => {
                    if session != self.car_session && echo == self.seq {
                        // The car's agent (re)started: its numbering starts again.
                        if self.car_session != 0 {
                            self.car_restarts += 1;
                        }
                        self.car_session = session;
                        self.last_state = 0;
                    }
                    if echo != self.seq || session != self.car_session || seq <= self.last_state {
                        // An answer to an earlier request, or overtaken by a newer state.
                        self.out_of_order += 1;
                        continue;
                    }
                    self.last_state = seq;
                    let rtt = sent.elapsed().as_secs_f64() - held_s;
                    for x in pos.iter().chain(&vel).chain([&heading]) {
                        if !x.is_finite() {
                            return Err(LinkError::Malformed {
                                what: "state".into(),
                                why: "a number is not finite".into(),
                            });
                        }
                    }
                    return Ok(CarReading {
                        pos,
                        vel,
                        heading,
                        age_s: Some(0.5 * rtt.max(0.0)),
                        objects: Vec::new(),
                    });
                }
                Message::Error { echo, why } if echo == self.seq || echo == 0 => {
                    return Err(LinkError::Protocol(format!(
                        "car refused request {echo}: {why}"
                    )))
                }
                // The car refused the command sent since the last read: say so now (the
                // car is not doing what the agent thinks it told it).
                Message::Error { echo, why } if echo == self.last_command && echo != 0 => {
                    self.last_command = 0;
                    return Err(LinkError::Protocol(format!(
                        "car refused command {echo}: {why}"
                    )));
                }
                _ => {
                    self.out_of_order += 1;
                    continue;
                }
            }
        }
    }
}

impl CarLink for UdpCar {
    fn read(&mut self) -> Result<CarReading, LinkError> {
        // A lost poll or answer costs half the timeout, then one more try.
        let full = self.timeout;
        self.timeout = full / 2;
        let r = match self.exchange(None) {
            Err(LinkError::Unreachable(_)) => self.exchange(None),
            r => r,
        };
        self.timeout = full;
        r
    }
    fn command(&mut self, speed: f64) -> Result<(), LinkError> {
        // One datagram, not a round trip: the car answers with a state, which the next
        // read skips as an answer to an older request. A lost command is covered by the
        // next period's, and by the car's watchdog.
        self.seq += 1;
        self.last_command = self.seq;
        let t_agent = self.epoch.elapsed().as_secs_f64();
        let bytes = encode(&Message::Command {
            session: self.session,
            seq: self.seq,
            t_agent,
            speed,
        });
        self.wire.0 += bytes.len() as u64;
        self.sock
            .send(&bytes)
            .map(|_| ())
            .map_err(|e| LinkError::Unreachable(format!("udp {}: {e}", self.addr)))
    }
    fn wire_bytes(&self) -> (u64, u64) {
        self.wire
    }
    fn describe(&self) -> String {
        format!("udp://{} (protocol v{VERSION})", self.addr)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn versions_are_checked_before_anything_else() {
        let m = Message::Poll {
            session: 9,
            seq: 3,
            t_agent: 1.5,
        };
        assert_eq!(decode(&encode(&m)).unwrap(), m);
        let v1 = br#"{"v":1,"type":"poll","seq":1,"t_agent":0}"#;
        assert!(decode(v1)
            .unwrap_err()
            .to_string()
            .contains("version 1, this side speaks 2"));
        assert!(decode(br#"{"type":"poll","seq":1,"t_agent":0}"#)
            .unwrap_err()
            .to_string()
            .contains("no protocol version"));
        assert!(decode(br#"{"v":2,"type":"teleport"}"#)
            .unwrap_err()
            .to_string()
            .contains("bad message"));
        assert!(
            decode(br#"{"v":2,"type":"poll","seq":1,"t_agent":0}"#)
                .unwrap_err()
                .to_string()
                .contains("session"),
            "a poll without a session"
        );
    }

    #[test]
    fn a_car_follows_one_agent_and_a_restarted_one_takes_over() {
        let mut f = Follow::default();
        assert!(f.accept(100, 1, 0.0, 0.5).is_ok());
        assert!(f.accept(100, 2, 0.1, 0.5).is_ok());
        assert!(f
            .accept(100, 2, 0.15, 0.5)
            .unwrap_err()
            .to_string()
            .contains("out of order"));
        // A restarted agent (newer session) starts again at 1: taken at once.
        assert!(f.accept(200, 1, 0.2, 0.5).is_ok());
        // The old one, still sending: refused while the new one is alive...
        assert!(f
            .accept(100, 3, 0.3, 0.5)
            .unwrap_err()
            .to_string()
            .contains("older than the agent"));
        // ...taken once the followed one has been silent for the watchdog time (an agent
        // machine whose clock went back between restarts still gets the car).
        assert!(f.accept(100, 4, 0.75, 0.5).is_ok());
    }

    #[test]
    fn the_car_ignores_old_commands_and_the_agent_gets_its_state() {
        let applied = Arc::new(std::sync::Mutex::new(Vec::new()));
        let a2 = applied.clone();
        let ep = CarEndpoint::start(
            "127.0.0.1:0",
            Duration::from_millis(500),
            Box::new(|| ([1.0, 2.0], [0.0, 0.3], 1.57)),
            Box::new(move |v| a2.lock().unwrap().push(v)),
        )
        .unwrap();
        let mut car = UdpCar::new(&ep.addr().to_string(), Duration::from_millis(500)).unwrap();
        let r = car.read().unwrap();
        assert_eq!(r.pos, [1.0, 2.0]);
        car.command(0.25).unwrap();
        // A replayed, older command of the same session: refused by the car.
        let raw = UdpSocket::bind("127.0.0.1:0").unwrap();
        raw.set_read_timeout(Some(Duration::from_millis(500)))
            .unwrap();
        raw.send_to(
            &encode(&Message::Command {
                session: car.session,
                seq: 1,
                t_agent: 0.0,
                speed: 2.0,
            }),
            ep.addr(),
        )
        .unwrap();
        let mut buf = [0u8; 1024];
        let n = raw.recv(&mut buf).unwrap();
        assert!(matches!(decode(&buf[..n]).unwrap(), Message::Error { .. }));
        assert_eq!(*applied.lock().unwrap(), vec![0.25]);
        // A message of another version: the car says why.
        raw.send_to(
            br#"{"v":7,"type":"command","seq":99,"t_agent":0,"speed":1}"#,
            ep.addr(),
        )
        .unwrap();
        let n = raw.recv(&mut buf).unwrap();
        match decode(&buf[..n]).unwrap() {
            Message::Error { why, .. } => assert!(why.contains("version 7"), "{why}"),
            m => panic!("{m:?}"),
        }
        assert_eq!(applied.lock().unwrap().len(), 1);
    }

    #[test]
    fn a_restarted_agent_drives_the_car_at_once_and_a_refused_command_is_reported() {
        let applied = Arc::new(std::sync::Mutex::new(Vec::new()));
        let a2 = applied.clone();
        let ep = CarEndpoint::start(
            "127.0.0.1:0",
            Duration::from_secs(5),
            Box::new(|| ([0.0, 0.0], [0.0, 0.0], 0.0)),
            Box::new(move |v| a2.lock().unwrap().push(v)),
        )
        .unwrap();
        let addr = ep.addr().to_string();
        let mut first = UdpCar::new(&addr, Duration::from_millis(500)).unwrap();
        for _ in 0..50 {
            first.command(0.1).unwrap();
            first.read().unwrap();
        }
        // The agent dies; a new one starts (a later session) and its first command counts,
        // though its sequence numbers are far below the first one's.
        let mut second = UdpCar::new(&addr, Duration::from_millis(500)).unwrap();
        assert!(second.session > first.session);
        second.command(0.4).unwrap();
        second.read().unwrap();
        assert_eq!(applied.lock().unwrap().last(), Some(&0.4));
        // The first one, had it not died, is now refused, and learns it on its next read
        // (the car's watchdog here is 5 s: the second agent is alive).
        first.command(0.2).unwrap();
        let e = first.read().unwrap_err();
        assert!(
            matches!(&e, LinkError::Protocol(w) if w.contains("refused command") && w.contains("older than the agent")),
            "{e:?}"
        );
        assert_eq!(applied.lock().unwrap().last(), Some(&0.4));
    }
}
