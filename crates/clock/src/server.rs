//! The UDP time server and client. Every request and reply is sealed with the run's clock
//! key ([`leaseway_seal`]): a reply without the seal is not the intersection's time (a
//! forged one would shift a physical car's every lease), and the server answers nobody
//! who does not hold the key.

use crate::estimate::{OffsetEstimator, Sample};
use leaseway_seal::Key;
use serde::{Deserialize, Serialize};
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Version of the exchange's wire format.
pub const PROTOCOL_VERSION: u32 = 2;

/// Why a clock exchange failed.
#[derive(Debug, thiserror::Error)]
pub enum ClockError {
    /// Socket trouble.
    #[error("clock {addr}: {why}")]
    Io {
        /// The server.
        addr: String,
        /// What failed.
        why: String,
    },
    /// No reply in time.
    #[error("clock {addr}: no reply within {ms} ms")]
    Timeout {
        /// The server.
        addr: String,
        /// How long we waited.
        ms: u64,
    },
}

#[derive(Serialize, Deserialize)]
struct Request {
    v: u32,
    t0: f64,
}

#[derive(Serialize, Deserialize)]
struct Reply {
    v: u32,
    t0: f64,
    t1: f64,
    t2: f64,
}

/// The intersection's time base as its owner advances it: the time of the current step,
/// and the monotonic instant the step began. Between steps it runs on at the wall rate,
/// never more than `max_ahead` seconds past the step (a stalled simulation stalls its
/// clock instead of running away from it).
#[derive(Clone)]
pub struct TimeBase {
    inner: Arc<Mutex<(f64, Instant)>>,
    max_ahead: f64,
}

impl TimeBase {
    /// A time base at `t` seconds now.
    pub fn new(t: f64, max_ahead: f64) -> TimeBase {
        TimeBase {
            inner: Arc::new(Mutex::new((t, Instant::now()))),
            max_ahead,
        }
    }
    /// The owner's step: the base is `t` now.
    pub fn set(&self, t: f64) {
        *self.inner.lock().unwrap_or_else(|e| e.into_inner()) = (t, Instant::now());
    }
    /// Seconds on the time base now.
    pub fn now(&self) -> f64 {
        let (t, at) = *self.inner.lock().unwrap_or_else(|e| e.into_inner());
        t + at.elapsed().as_secs_f64().min(self.max_ahead)
    }
}

/// Serves a [`TimeBase`] over UDP until dropped.
pub struct TimeServer {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl TimeServer {
    /// Binds `bind` (port 0: any free port) and serves `base` to whoever seals its
    /// requests with `key`.
    pub fn start(bind: &str, base: TimeBase, key: Key) -> Result<TimeServer, ClockError> {
        let io = |why: std::io::Error| ClockError::Io {
            addr: bind.to_string(),
            why: why.to_string(),
        };
        let sock = UdpSocket::bind(bind).map_err(io)?;
        sock.set_read_timeout(Some(Duration::from_millis(100)))
            .map_err(io)?;
        let addr = sock.local_addr().map_err(io)?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("time-server".into())
            .spawn(move || {
                let mut buf = [0u8; 512];
                while !flag.load(Ordering::Relaxed) {
                    let Ok((n, from)) = sock.recv_from(&mut buf) else {
                        continue;
                    };
                    let t1 = base.now();
                    // Anything that is not a sealed request of this version is ignored:
                    // a client of another version, or without the key, times out.
                    let Ok(body) = key.open(&buf[..n]) else {
                        continue;
                    };
                    let Ok(req) = serde_json::from_slice::<Request>(body) else {
                        continue;
                    };
                    if req.v != PROTOCOL_VERSION {
                        continue;
                    }
                    let reply = Reply {
                        v: PROTOCOL_VERSION,
                        t0: req.t0,
                        t1,
                        t2: base.now(),
                    };
                    let _ = sock.send_to(
                        &key.seal(&serde_json::to_vec(&reply).expect("replies serialize")),
                        from,
                    );
                }
            })
            .map_err(io)?;
        Ok(TimeServer {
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

impl Drop for TimeServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// An agent's view of the intersection's clock.
pub struct ClockClient {
    sock: UdpSocket,
    addr: String,
    epoch: Instant,
    est: OffsetEstimator,
    timeout: Duration,
    key: Key,
    /// Replies dropped for want of the key's seal.
    pub unsealed: u64,
}

impl ClockClient {
    /// A client of the server at `addr` whose key is `key`, waiting at most `timeout` for
    /// each reply.
    pub fn new(addr: &str, timeout: Duration, key: Key) -> Result<ClockClient, ClockError> {
        let io = |why: std::io::Error| ClockError::Io {
            addr: addr.to_string(),
            why: why.to_string(),
        };
        let target = addr
            .to_socket_addrs()
            .map_err(io)?
            .next()
            .ok_or_else(|| ClockError::Io {
                addr: addr.into(),
                why: "no address".into(),
            })?;
        let bind = if target.is_ipv4() {
            "0.0.0.0:0"
        } else {
            "[::]:0"
        };
        let sock = UdpSocket::bind(bind).map_err(io)?;
        sock.connect(target).map_err(io)?;
        Ok(ClockClient {
            sock,
            addr: addr.to_string(),
            epoch: Instant::now(),
            est: OffsetEstimator::new(8),
            timeout,
            key,
            unsealed: 0,
        })
    }

    fn local(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }

    /// One exchange; on success the estimate includes it.
    pub fn sync(&mut self) -> Result<Sample, ClockError> {
        let io = |why: std::io::Error| ClockError::Io {
            addr: self.addr.clone(),
            why: why.to_string(),
        };
        let t0 = self.local();
        let request = serde_json::to_vec(&Request {
            v: PROTOCOL_VERSION,
            t0,
        })
        .expect("requests serialize");
        self.sock.send(&self.key.seal(&request)).map_err(io)?;
        let deadline = Instant::now() + self.timeout;
        let mut buf = [0u8; 512];
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(ClockError::Timeout {
                    addr: self.addr.clone(),
                    ms: self.timeout.as_millis() as u64,
                });
            }
            self.sock.set_read_timeout(Some(left)).map_err(io)?;
            match self.sock.recv(&mut buf) {
                Ok(n) => {
                    let t3 = self.local();
                    let Ok(body) = self.key.open(&buf[..n]) else {
                        self.unsealed += 1;
                        continue;
                    };
                    // A late reply to an earlier request is not this exchange.
                    match serde_json::from_slice::<Reply>(body) {
                        Ok(r) if r.v == PROTOCOL_VERSION && r.t0 == t0 => {
                            let s = Sample {
                                t0,
                                t1: r.t1,
                                t2: r.t2,
                                t3,
                            };
                            self.est.add(s);
                            return Ok(s);
                        }
                        _ => continue,
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    continue
                }
                Err(e) => return Err(io(e)),
            }
        }
    }

    /// The intersection's time now, once at least one exchange succeeded.
    pub fn now(&self) -> Option<f64> {
        self.est.offset().map(|o| self.local() + o)
    }

    /// The estimator (offset, error bound).
    pub fn estimate(&self) -> &OffsetEstimator {
        &self.est
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_client_learns_the_servers_time_base() {
        let base = TimeBase::new(1000.0, 1.0);
        let server = TimeServer::start("127.0.0.1:0", base.clone(), key()).unwrap();
        let mut c = ClockClient::new(
            &server.addr().to_string(),
            Duration::from_millis(500),
            key(),
        )
        .unwrap();
        assert!(c.now().is_none(), "no estimate before an exchange");
        for _ in 0..4 {
            c.sync().unwrap();
        }
        let err = (c.now().unwrap() - base.now()).abs();
        assert!(err < 0.01, "offset error {err} s on loopback");
        assert!(c.estimate().error_bound().unwrap() < 0.01);
        // The owner steps its clock back (a new run): the client follows on its next syncs.
        base.set(0.0);
        for _ in 0..8 {
            c.sync().unwrap();
        }
        assert!((c.now().unwrap() - base.now()).abs() < 0.01);
    }

    #[test]
    fn the_base_does_not_run_away_from_a_stalled_owner() {
        let base = TimeBase::new(5.0, 0.05);
        std::thread::sleep(Duration::from_millis(120));
        let t = base.now();
        assert!((5.0..=5.05 + 1e-9).contains(&t), "{t}");
    }

    #[test]
    fn no_server_is_a_timeout_not_a_hang() {
        // A bound socket that never answers.
        let silent = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut c = ClockClient::new(
            &silent.local_addr().unwrap().to_string(),
            Duration::from_millis(50),
            key(),
        )
        .unwrap();
        assert!(matches!(c.sync(), Err(ClockError::Timeout { .. })));
        assert!(c.now().is_none());
    }

    #[test]
    fn without_the_key_there_is_no_time_and_a_forged_reply_is_not_taken() {
        let base = TimeBase::new(1000.0, 1.0);
        let server = TimeServer::start("127.0.0.1:0", base.clone(), key()).unwrap();
        let other = Key::new(vec![9; 32]).unwrap();
        let mut stranger = ClockClient::new(
            &server.addr().to_string(),
            Duration::from_millis(100),
            other,
        )
        .unwrap();
        assert!(matches!(stranger.sync(), Err(ClockError::Timeout { .. })));
        // A forger answers a real client's request first, unsealed, 500 s off.
        let forger = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut c = ClockClient::new(
            &forger.local_addr().unwrap().to_string(),
            Duration::from_millis(200),
            key(),
        )
        .unwrap();
        let mut buf = [0u8; 512];
        let t = std::thread::spawn(move || {
            let (n, from) = forger.recv_from(&mut buf).unwrap();
            let body = key().open(&buf[..n]).unwrap().to_vec();
            let req: Request = serde_json::from_slice(&body).unwrap();
            let lie = Reply {
                v: PROTOCOL_VERSION,
                t0: req.t0,
                t1: 1500.0,
                t2: 1500.0,
            };
            forger
                .send_to(&serde_json::to_vec(&lie).unwrap(), from)
                .unwrap();
        });
        assert!(matches!(c.sync(), Err(ClockError::Timeout { .. })));
        t.join().unwrap();
        assert_eq!(c.unsealed, 1);
        assert!(c.now().is_none());
    }

    fn key() -> Key {
        Key::new(vec![3; 32]).unwrap()
    }
}
