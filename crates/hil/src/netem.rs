//! `leaseway netem`: a loopback proxy that delays and loses traffic between an agent and
//! its car, as `tc netem` would on a network namespace (which needs root; this does not).
//! UDP: each datagram is delayed by `delay`, a fraction `loss` is dropped. TCP (the HTTP
//! service): each chunk is delayed by `delay`; a lost segment costs TCP a retransmission,
//! so a fraction `loss` of chunks is held one retransmission timeout (200 ms) longer,
//! order kept. Deterministic for a seed.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{channel, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The impairment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Impairment {
    /// One-way delay added, s.
    pub delay_s: f64,
    /// Fraction lost, 0..1.
    pub loss: f64,
    /// Seed of the loss draws.
    pub seed: u64,
}

/// Linux's minimum TCP retransmission timeout.
const RTO_S: f64 = 0.2;

/// What a proxy did.
#[derive(Debug, Default)]
pub struct Counters {
    /// Datagrams or chunks forwarded.
    pub forwarded: AtomicU64,
    /// Datagrams dropped (UDP) or chunks retransmitted (TCP).
    pub lost: AtomicU64,
}

/// A running proxy, stopped when dropped.
pub struct Proxy {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    /// Counts.
    pub counters: Arc<Counters>,
}

impl Proxy {
    /// Where clients connect.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// A TCP proxy from `listen` to `target`.
    pub fn tcp(listen: &str, target: SocketAddr, imp: Impairment) -> std::io::Result<Proxy> {
        let l = TcpListener::bind(listen)?;
        l.set_nonblocking(true)?;
        let addr = l.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let counters = Arc::new(Counters::default());
        let (flag, c) = (stop.clone(), counters.clone());
        let rng = Arc::new(Mutex::new(ChaCha8Rng::seed_from_u64(imp.seed)));
        let thread = std::thread::spawn(move || {
            while !flag.load(Ordering::Relaxed) {
                let Ok((down, _)) = l.accept() else {
                    std::thread::sleep(Duration::from_millis(2));
                    continue;
                };
                let Ok(up) = TcpStream::connect_timeout(&target, Duration::from_secs(1)) else {
                    continue;
                };
                let _ = down.set_nonblocking(false);
                for (from, to) in [
                    (down.try_clone(), up.try_clone()),
                    (up.try_clone(), down.try_clone()),
                ] {
                    if let (Ok(from), Ok(to)) = (from, to) {
                        pump_tcp(from, to, imp, rng.clone(), c.clone());
                    }
                }
            }
        });
        Ok(Proxy {
            addr,
            stop,
            thread: Some(thread),
            counters,
        })
    }

    /// A UDP proxy from `listen` to `target` (each client gets its own upstream socket).
    pub fn udp(listen: &str, target: SocketAddr, imp: Impairment) -> std::io::Result<Proxy> {
        let sock = Arc::new(UdpSocket::bind(listen)?);
        sock.set_read_timeout(Some(Duration::from_millis(50)))?;
        let addr = sock.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let counters = Arc::new(Counters::default());
        let (flag, c) = (stop.clone(), counters.clone());
        let thread = std::thread::spawn(move || {
            let mut rng = ChaCha8Rng::seed_from_u64(imp.seed);
            let mut ups: HashMap<SocketAddr, (Arc<UdpSocket>, Sender<(Instant, Vec<u8>)>)> =
                HashMap::new();
            let mut buf = [0u8; 65536];
            while !flag.load(Ordering::Relaxed) {
                let Ok((n, client)) = sock.recv_from(&mut buf) else {
                    continue;
                };
                let entry = ups.entry(client).or_insert_with(|| {
                    let up = Arc::new(
                        UdpSocket::bind("127.0.0.1:0").expect("binding an upstream socket"),
                    );
                    let _ = up.connect(target);
                    let _ = up.set_read_timeout(Some(Duration::from_millis(50)));
                    let (up2, back, f2, c2) = (up.clone(), sock.clone(), flag.clone(), c.clone());
                    // Downstream: replies, delayed and lossy too.
                    let down = delayed(move |b: Vec<u8>| {
                        let _ = back.send_to(&b, client);
                    });
                    let mut rng2 = ChaCha8Rng::seed_from_u64(imp.seed ^ 0x5eed);
                    std::thread::spawn(move || {
                        let mut buf = [0u8; 65536];
                        while !f2.load(Ordering::Relaxed) {
                            let Ok(n) = up2.recv(&mut buf) else { continue };
                            if rng2.random_bool_compat(imp.loss) {
                                c2.lost.fetch_add(1, Ordering::Relaxed);
                                continue;
                            }
                            c2.forwarded.fetch_add(1, Ordering::Relaxed);
                            let _ = down.send((
                                Instant::now() + Duration::from_secs_f64(imp.delay_s),
                                buf[..n].to_vec(),
                            ));
                        }
                    });
                    let up3 = up.clone();
                    let fwd = delayed(move |b: Vec<u8>| {
                        let _ = up3.send(&b);
                    });
                    (up, fwd)
                });
                if rng.random_bool_compat(imp.loss) {
                    c.lost.fetch_add(1, Ordering::Relaxed);
                    continue;
                }
                c.forwarded.fetch_add(1, Ordering::Relaxed);
                let _ = entry.1.send((
                    Instant::now() + Duration::from_secs_f64(imp.delay_s),
                    buf[..n].to_vec(),
                ));
            }
        });
        Ok(Proxy {
            addr,
            stop,
            thread: Some(thread),
            counters,
        })
    }
}

impl Drop for Proxy {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

trait Bernoulli {
    fn random_bool_compat(&mut self, p: f64) -> bool;
}

impl<R: Rng> Bernoulli for R {
    fn random_bool_compat(&mut self, p: f64) -> bool {
        p > 0.0 && self.gen::<f64>() < p
    }
}

/// A channel whose items are handed to `deliver` at their release time, in order.
fn delayed(deliver: impl Fn(Vec<u8>) + Send + 'static) -> Sender<(Instant, Vec<u8>)> {
    let (tx, rx) = channel::<(Instant, Vec<u8>)>();
    std::thread::spawn(move || {
        for (at, b) in rx {
            if let Some(w) = at.checked_duration_since(Instant::now()) {
                std::thread::sleep(w);
            }
            deliver(b);
        }
    });
    tx
}

fn pump_tcp(
    mut from: TcpStream,
    to: TcpStream,
    imp: Impairment,
    rng: Arc<Mutex<ChaCha8Rng>>,
    c: Arc<Counters>,
) {
    let to = Arc::new(Mutex::new(to));
    let sink = to.clone();
    let tx = delayed(move |b: Vec<u8>| {
        let mut s = sink.lock().unwrap_or_else(|e| e.into_inner());
        if b.is_empty() {
            let _ = s.shutdown(std::net::Shutdown::Write);
        } else {
            let _ = s.write_all(&b);
        }
    });
    std::thread::spawn(move || {
        let mut buf = [0u8; 16384];
        let mut last = Instant::now();
        loop {
            let n = from.read(&mut buf).unwrap_or(0);
            let mut at = Instant::now() + Duration::from_secs_f64(imp.delay_s);
            if n > 0
                && rng
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .random_bool_compat(imp.loss)
            {
                c.lost.fetch_add(1, Ordering::Relaxed);
                at += Duration::from_secs_f64(RTO_S);
            }
            // TCP delivers in order: nothing overtakes a retransmitted chunk.
            at = at.max(last);
            last = at;
            c.forwarded.fetch_add(1, Ordering::Relaxed);
            let _ = tx.send((at, buf[..n].to_vec()));
            if n == 0 {
                break;
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::http::{request, Handler, Incoming, Server};

    #[test]
    fn http_through_the_proxy_is_delayed_and_still_correct() {
        let h: Handler = Arc::new(|r: &Incoming| (200, format!("{{\"data\":\"{}\"}}", r.path)));
        let s = Server::start("127.0.0.1:0", h).unwrap();
        let p = Proxy::tcp(
            "127.0.0.1:0",
            s.addr(),
            Impairment {
                delay_s: 0.05,
                loss: 0.0,
                seed: 1,
            },
        )
        .unwrap();
        let t = Instant::now();
        let r = request(
            &p.addr().to_string(),
            "GET",
            "/x",
            None,
            Duration::from_secs(2),
        )
        .unwrap();
        assert_eq!(r.body, br#"{"data":"/x"}"#);
        // Request and answer each wait 50 ms.
        assert!(
            t.elapsed() >= Duration::from_millis(100),
            "{:?}",
            t.elapsed()
        );
    }

    #[test]
    fn udp_loss_drops_about_the_asked_fraction() {
        let echo = UdpSocket::bind("127.0.0.1:0").unwrap();
        echo.set_read_timeout(Some(Duration::from_millis(50)))
            .unwrap();
        let ea = echo.local_addr().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let f = stop.clone();
        let th = std::thread::spawn(move || {
            let mut b = [0u8; 64];
            while !f.load(Ordering::Relaxed) {
                if let Ok((n, from)) = echo.recv_from(&mut b) {
                    let _ = echo.send_to(&b[..n], from);
                }
            }
        });
        let p = Proxy::udp(
            "127.0.0.1:0",
            ea,
            Impairment {
                delay_s: 0.0,
                loss: 0.2,
                seed: 7,
            },
        )
        .unwrap();
        let c = UdpSocket::bind("127.0.0.1:0").unwrap();
        c.set_read_timeout(Some(Duration::from_millis(30))).unwrap();
        let mut got = 0;
        for i in 0..200u32 {
            c.send_to(&i.to_le_bytes(), p.addr()).unwrap();
            let mut b = [0u8; 8];
            if c.recv(&mut b).is_ok() {
                got += 1;
            }
        }
        stop.store(true, Ordering::Relaxed);
        th.join().unwrap();
        // Each way loses 20%: about 64% come back.
        assert!((90..=160).contains(&got), "{got} of 200 came back");
    }
}
