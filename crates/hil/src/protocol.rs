//! leaseway's on-car agent protocol, version 3: JSON datagrams over UDP between
//! `leaseway agent --qcar-udp HOST:PORT` and the agent on the car (`hil/qcar_agent.py`, or
//! the emulator), each sealed with HMAC-SHA256 under the car's own key ([`crate::auth`]).
//! Documented for other implementations in `hil/PROTOCOL.md`.
//!
//! - agent -> car `{"v":3,"type":"poll","session":A,"seq":N,"t_agent":S}`: asks for a state.
//! - agent -> car `{"v":3,"type":"command","session":A,"seq":N,"t_agent":S,"car":C,"speed":V}`:
//!   the speed to hold (m/s), for the car's session `C` (learned from its states); each
//!   command is also the heartbeat the car's watchdog waits for.
//! - car -> agent `{"v":3,"type":"state","session":C,"seq":M,"t_car":S,"pos":[x,y],
//!   "vel":[vx,vy],"heading":RAD,"echo":N,"held_s":H}`: answers every poll and command;
//!   `echo` is the request's seq, `held_s` how long the car held it before answering.
//! - car -> agent `{"v":3,"type":"error","echo":N,"why":"..."}`: a request it refused.
//!
//! A datagram without a valid seal is dropped unanswered and counted. Within a session
//! sequence numbers only grow: a command older than the newest one is refused by the car, a
//! state answering an older request ignored by the agent (UDP reorders, and anyone can
//! replay a datagram). A session is one run of a side (its start, microseconds since the
//! Unix epoch): a restarted agent starts a newer one and the car follows it at once; an
//! older session is never followed again, and a command naming another car session (one
//! from before the car's agent restarted) is refused, so no recorded datagram drives the
//! car again. (Version 2 had no seals: a datagram with the largest session number took the
//! car from its agent.)

use crate::auth::CarKey;
use crate::link::AddressError;
use crate::link::{CarLink, CarReading, LinkError};
use serde::{Deserialize, Serialize};
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The protocol's version.
pub const VERSION: u32 = 3;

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
        /// The car's session it is for.
        car: u64,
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
    dropped: Arc<Dropped>,
    thread: Option<JoinHandle<()>>,
}

/// Reads (pos, vel, heading) of the car.
pub type ReadFn = Box<dyn Fn() -> ([f64; 2], [f64; 2], f64) + Send>;
/// Applies a commanded speed.
pub type CommandFn = Box<dyn Fn(f64) + Send>;

/// Which agent a car follows: the session it takes commands from and the newest command
/// it applied. A command from a newer session (a restarted agent) is taken; an older
/// session's never is (a second agent on one car, or a replay of a dead one's).
#[derive(Clone, Debug, Default)]
pub struct Follow {
    session: u64,
    last_seq: u64,
}

impl Follow {
    /// Whether to apply command `seq` of `session`; the reason when not.
    pub fn accept(&mut self, session: u64, seq: u64) -> Result<(), Refusal> {
        if session != self.session {
            if session < self.session {
                return Err(format!(
                    "session {session} is older than the agent this car follows ({}); ignored",
                    self.session
                )
                .into());
            }
            *self = Follow {
                session,
                last_seq: 0,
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
        Ok(())
    }
}

/// Datagrams a side dropped or refused, for its log.
#[derive(Debug, Default)]
pub struct Dropped {
    /// Without a valid seal (unanswered).
    pub unsealed: AtomicU64,
    /// Sealed but refused: replayed, out of order, for another session.
    pub refused: AtomicU64,
}

impl Dropped {
    /// (unsealed, refused) so far.
    pub fn counts(&self) -> (u64, u64) {
        (
            self.unsealed.load(Ordering::Relaxed),
            self.refused.load(Ordering::Relaxed),
        )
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
    /// Serves on `bind`, taking only datagrams sealed with `key` (the car's own watchdog,
    /// holding still when commands stop, is the caller's: the emulator's model).
    pub fn start(
        bind: &str,
        key: CarKey,
        read: ReadFn,
        command: CommandFn,
    ) -> std::io::Result<CarEndpoint> {
        let sock = UdpSocket::bind(bind)?;
        sock.set_read_timeout(Some(Duration::from_millis(50)))?;
        let addr = sock.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let dropped = Arc::new(Dropped::default());
        let mut car = Car {
            key,
            epoch: Instant::now(),
            me: new_session(),
            seq: 0,
            follow: Follow::default(),
            read,
            command,
            dropped: dropped.clone(),
        };
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("qcar-udp".into())
            .spawn(move || {
                let mut buf = [0u8; 2048];
                while !flag.load(Ordering::Relaxed) {
                    let Ok((n, from)) = sock.recv_from(&mut buf) else {
                        continue;
                    };
                    if let Some(reply) = car.answer(&buf[..n], Instant::now()) {
                        let _ = sock.send_to(&reply, from);
                    }
                }
            })?;
        Ok(CarEndpoint {
            addr,
            stop,
            dropped,
            thread: Some(thread),
        })
    }

    /// Where it listens.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// What it dropped so far.
    pub fn dropped(&self) -> &Dropped {
        &self.dropped
    }
}

/// The car's side of the protocol, one datagram at a time.
struct Car {
    key: CarKey,
    epoch: Instant,
    /// The car's session.
    me: u64,
    seq: u64,
    follow: Follow,
    read: ReadFn,
    command: CommandFn,
    dropped: Arc<Dropped>,
}

impl Car {
    /// The sealed reply to datagram `d` received at `got`; `None` for one not sealed with
    /// the car's key (dropped, counted, unanswered).
    fn answer(&mut self, d: &[u8], got: Instant) -> Option<Vec<u8>> {
        let Ok(body) = self.key.open(d) else {
            self.dropped.unsealed.fetch_add(1, Ordering::Relaxed);
            return None;
        };
        let reply = match decode(body) {
            Err(why) => Message::Error {
                echo: 0,
                why: why.0,
            },
            Ok(Message::Command {
                session,
                seq,
                car,
                speed,
                ..
            }) => match self.take(session, seq, car, speed) {
                Ok(()) => self.state(seq, got),
                Err(why) => {
                    self.dropped.refused.fetch_add(1, Ordering::Relaxed);
                    Message::Error {
                        echo: seq,
                        why: format!("{why}; speed {speed} not applied"),
                    }
                }
            },
            Ok(Message::Poll { seq, .. }) => self.state(seq, got),
            Ok(other) => Message::Error {
                echo: 0,
                why: format!("a car does not take {other:?}"),
            },
        };
        Some(self.key.seal(&encode(&reply)))
    }

    /// Applies a command, if it is for this car's session, of the agent it follows (or a
    /// newer one), newer than the last, and a number.
    fn take(&mut self, session: u64, seq: u64, car: u64, speed: f64) -> Result<(), Refusal> {
        if !speed.is_finite() {
            return Err("speed is not a number".into());
        }
        if car != self.me {
            return Err(format!("for car session {car}, this car's is {}", self.me).into());
        }
        self.follow.accept(session, seq)?;
        (self.command)(speed);
        Ok(())
    }

    fn state(&mut self, echo: u64, got: Instant) -> Message {
        let (pos, vel, heading) = (self.read)();
        self.seq += 1;
        Message::State {
            session: self.me,
            seq: self.seq,
            t_car: self.epoch.elapsed().as_secs_f64(),
            pos,
            vel,
            heading,
            echo,
            held_s: got.elapsed().as_secs_f64(),
        }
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
    key: CarKey,
    /// Datagrams without a valid seal (dropped).
    pub unsealed: u64,
}

impl UdpCar {
    /// A link to the car agent at `addr` (`host:port`) whose key is `key`.
    pub fn new(addr: &str, timeout: Duration, key: CarKey) -> Result<UdpCar, AddressError> {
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
            key,
            unsealed: 0,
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
                car: self.car_session,
                speed,
            },
            None => Message::Poll {
                session: self.session,
                seq: self.seq,
                t_agent,
            },
        };
        let bytes = self.key.seal(&encode(&m));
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
            let Ok(body) = self.key.open(&buf[..n]) else {
                self.unsealed += 1;
                continue;
            };
            match decode(body).map_err(|r| LinkError::Protocol(r.0))? {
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
        if self.car_session == 0 {
            // A command names the car's session: learn it first.
            self.read()?;
        }
        self.seq += 1;
        self.last_command = self.seq;
        let t_agent = self.epoch.elapsed().as_secs_f64();
        // (For the car's session as last read: a command to a car whose agent restarted
        // since is refused, and the next read learns its new session.)
        let bytes = self.key.seal(&encode(&Message::Command {
            session: self.session,
            seq: self.seq,
            t_agent,
            car: self.car_session,
            speed,
        }));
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

    fn key() -> CarKey {
        CarKey::new(vec![7; 32]).unwrap()
    }

    /// A car endpoint that records the speeds it applied.
    fn car_recording() -> (CarEndpoint, Arc<std::sync::Mutex<Vec<f64>>>) {
        let applied = Arc::new(std::sync::Mutex::new(Vec::new()));
        let a2 = applied.clone();
        let ep = CarEndpoint::start(
            "127.0.0.1:0",
            key(),
            Box::new(|| ([1.0, 2.0], [0.0, 0.3], 1.57)),
            Box::new(move |v| a2.lock().unwrap().push(v)),
        )
        .unwrap();
        (ep, applied)
    }

    #[test]
    fn versions_are_checked_before_anything_else() {
        let m = Message::Poll {
            session: 9,
            seq: 3,
            t_agent: 1.5,
        };
        assert_eq!(decode(&encode(&m)).unwrap(), m);
        let v2 = br#"{"v":2,"type":"poll","seq":1,"t_agent":0}"#;
        assert!(decode(v2)
            .unwrap_err()
            .to_string()
            .contains("version 2, this side speaks 3"));
        assert!(decode(br#"{"type":"poll","seq":1,"t_agent":0}"#)
            .unwrap_err()
            .to_string()
            .contains("no protocol version"));
        assert!(decode(br#"{"v":3,"type":"teleport"}"#)
            .unwrap_err()
            .to_string()
            .contains("bad message"));
        assert!(
            decode(br#"{"v":3,"type":"poll","seq":1,"t_agent":0}"#)
                .unwrap_err()
                .to_string()
                .contains("session"),
            "a poll without a session"
        );
    }

    #[test]
    fn a_car_follows_one_agent_and_a_restarted_one_takes_over() {
        let mut f = Follow::default();
        assert!(f.accept(100, 1).is_ok());
        assert!(f.accept(100, 2).is_ok());
        assert!(f
            .accept(100, 2)
            .unwrap_err()
            .to_string()
            .contains("out of order"));
        // A restarted agent (newer session) starts again at 1: taken at once.
        assert!(f.accept(200, 1).is_ok());
        // The old one, still sending (or its datagrams replayed): refused, for good.
        assert!(f
            .accept(100, 3)
            .unwrap_err()
            .to_string()
            .contains("older than the agent"));
    }

    #[test]
    fn the_car_ignores_old_commands_and_the_agent_gets_its_state() {
        let (ep, applied) = car_recording();
        let mut car =
            UdpCar::new(&ep.addr().to_string(), Duration::from_millis(500), key()).unwrap();
        let r = car.read().unwrap();
        assert_eq!(r.pos, [1.0, 2.0]);
        car.command(0.25).unwrap();
        // A replayed, older command of the same session: refused by the car.
        let raw = UdpSocket::bind("127.0.0.1:0").unwrap();
        raw.set_read_timeout(Some(Duration::from_millis(500)))
            .unwrap();
        let old = Message::Command {
            session: car.session,
            seq: 1,
            t_agent: 0.0,
            car: car.car_session,
            speed: 2.0,
        };
        raw.send_to(&key().seal(&encode(&old)), ep.addr()).unwrap();
        let mut buf = [0u8; 1024];
        let n = raw.recv(&mut buf).unwrap();
        let reply = key().open(&buf[..n]).unwrap().to_vec();
        assert!(matches!(decode(&reply).unwrap(), Message::Error { .. }));
        assert_eq!(*applied.lock().unwrap(), vec![0.25]);
        // A message of another version: the car says why.
        raw.send_to(
            &key().seal(br#"{"v":7,"type":"command","seq":99,"t_agent":0,"speed":1}"#),
            ep.addr(),
        )
        .unwrap();
        let n = raw.recv(&mut buf).unwrap();
        match decode(key().open(&buf[..n]).unwrap()).unwrap() {
            Message::Error { why, .. } => assert!(why.contains("version 7"), "{why}"),
            m => panic!("{m:?}"),
        }
        assert_eq!(applied.lock().unwrap().len(), 1);
    }

    #[test]
    fn a_datagram_without_the_cars_seal_never_drives_it_nor_is_answered() {
        let (ep, applied) = car_recording();
        let mut agent =
            UdpCar::new(&ep.addr().to_string(), Duration::from_millis(500), key()).unwrap();
        agent.read().unwrap();
        agent.command(0.0).unwrap();
        agent.read().unwrap();
        // The attack on version 2: the largest session, at 2 m/s; unsealed, sealed with
        // another key, and sealed for the car session with a forged seal.
        let raw = UdpSocket::bind("127.0.0.1:0").unwrap();
        raw.set_read_timeout(Some(Duration::from_millis(300)))
            .unwrap();
        let take_over = encode(&Message::Command {
            session: u64::MAX,
            seq: 1,
            t_agent: 0.0,
            car: agent.car_session,
            speed: 2.0,
        });
        let other_key = CarKey::new(vec![8; 32]).unwrap();
        let mut forged = key().seal(&take_over);
        let last = forged.len() - 1;
        forged[last] = if forged[last] == b'0' { b'1' } else { b'0' };
        for d in [take_over.clone(), other_key.seal(&take_over), forged] {
            raw.send_to(&d, ep.addr()).unwrap();
            let mut buf = [0u8; 1024];
            assert!(
                raw.recv(&mut buf).is_err(),
                "an unsealed datagram was answered"
            );
        }
        assert_eq!(ep.dropped().counts(), (3, 0));
        // The real agent still drives the car.
        agent.command(0.3).unwrap();
        agent.read().unwrap();
        assert_eq!(*applied.lock().unwrap(), vec![0.0, 0.3]);
        // A recorded command of the real agent, replayed: refused and counted.
        let replay = key().seal(&encode(&Message::Command {
            session: agent.session,
            seq: 2,
            t_agent: 0.0,
            car: agent.car_session,
            speed: 2.0,
        }));
        raw.send_to(&replay, ep.addr()).unwrap();
        let mut buf = [0u8; 1024];
        let n = raw.recv(&mut buf).unwrap();
        assert!(matches!(
            decode(key().open(&buf[..n]).unwrap()).unwrap(),
            Message::Error { .. }
        ));
        assert_eq!(ep.dropped().counts(), (3, 1));
        assert_eq!(*applied.lock().unwrap(), vec![0.0, 0.3]);
    }

    #[test]
    fn a_command_for_an_earlier_car_session_is_refused() {
        let (ep, applied) = car_recording();
        let mut agent =
            UdpCar::new(&ep.addr().to_string(), Duration::from_millis(500), key()).unwrap();
        agent.read().unwrap();
        // As if the car's agent had restarted since the agent last read it.
        agent.car_session -= 1;
        agent.command(0.4).unwrap();
        let e = agent.read().unwrap_err();
        assert!(
            matches!(&e, LinkError::Protocol(w) if w.contains("for car session")),
            "{e:?}"
        );
        assert!(applied.lock().unwrap().is_empty());
        // Its next read learned the car's session: its commands count again.
        agent.read().unwrap();
        agent.command(0.4).unwrap();
        agent.read().unwrap();
        assert_eq!(*applied.lock().unwrap(), vec![0.4]);
    }

    #[test]
    fn a_restarted_agent_drives_the_car_at_once_and_a_refused_command_is_reported() {
        let (ep, applied) = car_recording();
        let addr = ep.addr().to_string();
        let mut first = UdpCar::new(&addr, Duration::from_millis(500), key()).unwrap();
        first.read().unwrap();
        for _ in 0..50 {
            first.command(0.1).unwrap();
            first.read().unwrap();
        }
        // The agent dies; a new one starts (a later session) and its first command counts,
        // though its sequence numbers are far below the first one's.
        let mut second = UdpCar::new(&addr, Duration::from_millis(500), key()).unwrap();
        assert!(second.session > first.session);
        second.read().unwrap();
        second.command(0.4).unwrap();
        second.read().unwrap();
        assert_eq!(applied.lock().unwrap().last(), Some(&0.4));
        // The first one, had it not died, is now refused, and learns it on its next read.
        first.command(0.2).unwrap();
        let e = first.read().unwrap_err();
        assert!(
            matches!(&e, LinkError::Protocol(w) if w.contains("refused command") && w.contains("older than the agent")),
            "{e:?}"
        );
        assert_eq!(applied.lock().unwrap().last(), Some(&0.4));
    }
}
