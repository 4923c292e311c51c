//! How an agent reaches its car: read its state and what it perceives, command a speed.
//! Two links: [`HttpCar`] (the lab's existing QCar service, `seed-code.md`) and
//! [`crate::protocol::UdpCar`] (leaseway's own on-car agent in `hil/`).

use crate::http::{request, HttpError};
use serde_json::Value;
use std::time::Duration;

/// One reading of the car, in its mat frame.
#[derive(Clone, Debug, PartialEq)]
pub struct CarReading {
    /// Position, mat metres.
    pub pos: [f64; 2],
    /// Velocity, m/s.
    pub vel: [f64; 2],
    /// Heading, radians counter-clockwise from the mat's +x.
    pub heading: f64,
    /// How old the reading was when it arrived, when the link can tell (seconds).
    pub age_s: Option<f64>,
    /// Objects the car tracks.
    pub objects: Vec<CarObject>,
}

/// One object the car tracks.
#[derive(Clone, Debug, PartialEq)]
pub struct CarObject {
    /// The car's id for it.
    pub id: String,
    /// Position, mat metres.
    pub pos: [f64; 2],
    /// Velocity, m/s.
    pub vel: [f64; 2],
}

/// A car's address that cannot be used (`--qcar-http`, `--qcar-udp`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct AddressError(pub String);

impl From<String> for AddressError {
    fn from(s: String) -> Self {
        AddressError(s)
    }
}

/// Why a reading or a command failed. Each is counted by kind in the agent's report.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinkError {
    /// No answer (refused, timed out, reset).
    #[error("car unreachable: {0}")]
    Unreachable(String),
    /// An answer with an error status.
    #[error("car answered {status} to {what}")]
    Status {
        /// HTTP status.
        status: u16,
        /// The request.
        what: String,
    },
    /// An answer that does not parse or makes no sense.
    #[error("malformed answer to {what}: {why}")]
    Malformed {
        /// The request.
        what: String,
        /// What is wrong.
        why: String,
    },
    /// A reading older than the agent accepts.
    #[error("stale reading from {what}: {age_s:.2} s old (limit {limit_s:.2} s)")]
    Stale {
        /// The request.
        what: String,
        /// Its age.
        age_s: f64,
        /// The limit.
        limit_s: f64,
    },
    /// The car claims to have moved further than it can.
    #[error("position jumped {jump_m:.2} m in {dt_s:.2} s (at most {limit_m:.2} m possible)")]
    Jump {
        /// Distance from where it could be.
        jump_m: f64,
        /// Since the last good reading.
        dt_s: f64,
        /// What the agent allows.
        limit_m: f64,
    },
    /// A protocol message of the wrong version, out of order or otherwise unusable.
    #[error("protocol: {0}")]
    Protocol(String),
}

impl LinkError {
    /// A short name for counting.
    pub fn kind(&self) -> &'static str {
        match self {
            LinkError::Unreachable(_) => "unreachable",
            LinkError::Status { .. } => "error-status",
            LinkError::Malformed { .. } => "malformed",
            LinkError::Stale { .. } => "stale",
            LinkError::Jump { .. } => "jump",
            LinkError::Protocol(_) => "protocol",
        }
    }
}

/// A link to one car.
pub trait CarLink: Send {
    /// Reads the car's state and surroundings.
    fn read(&mut self) -> Result<CarReading, LinkError>;
    /// Commands a speed (m/s, mat frame; 0 holds the car still).
    fn command(&mut self, speed: f64) -> Result<(), LinkError>;
    /// Bytes sent and received so far.
    fn wire_bytes(&self) -> (u64, u64);
    /// For logs.
    fn describe(&self) -> String;
}

/// The lab's QCar service: JSON over HTTP, `GET /perception/...`, `POST /control/setSelfSpeed`.
pub struct HttpCar {
    addr: String,
    timeout: Duration,
    /// Reported object times older than this are stale (seconds).
    pub stale_s: f64,
    wire: (u64, u64),
}

impl HttpCar {
    /// A link to `url` (`http://host:port` or `host:port`).
    pub fn new(url: &str, timeout: Duration) -> Result<HttpCar, AddressError> {
        let addr = url
            .strip_prefix("http://")
            .unwrap_or(url)
            .trim_end_matches('/');
        if addr.is_empty() || addr.contains('/') || !addr.contains(':') {
            return Err(format!("--qcar-http wants http://HOST:PORT, got {url:?}").into());
        }
        Ok(HttpCar {
            addr: addr.to_string(),
            timeout,
            stale_s: 1.0,
            wire: (0, 0),
        })
    }

    fn call(&mut self, method: &str, path: &str, body: Option<&[u8]>) -> Result<Value, LinkError> {
        let (v, wire) = fetch(&self.addr, method, path, body, self.timeout);
        self.wire.0 += wire.0;
        self.wire.1 += wire.1;
        v
    }
}

/// One request: its `data`, and the bytes it took on the wire.
fn fetch(
    addr: &str,
    method: &str,
    path: &str,
    body: Option<&[u8]>,
    timeout: Duration,
) -> (Result<Value, LinkError>, (u64, u64)) {
    let r = match request(addr, method, path, body, timeout) {
        Ok(r) => r,
        Err(HttpError::Io(m)) => return (Err(LinkError::Unreachable(m)), (0, 0)),
        Err(HttpError::Malformed(m)) => {
            return (
                Err(LinkError::Malformed {
                    what: path.into(),
                    why: m,
                }),
                (0, 0),
            )
        }
    };
    let wire = r.wire;
    if r.status != 200 {
        return (
            Err(LinkError::Status {
                status: r.status,
                what: format!("{method} {path}"),
            }),
            wire,
        );
    }
    let v = serde_json::from_slice::<Value>(&r.body)
        .map_err(|e| LinkError::Malformed {
            what: path.into(),
            why: format!("not JSON ({e})"),
        })
        .and_then(|v| {
            v.get("data").cloned().ok_or_else(|| LinkError::Malformed {
                what: path.into(),
                why: "no \"data\" field".into(),
            })
        });
    (v, wire)
}

/// A `[x, y]` of finite numbers.
pub fn pair(v: &Value, what: &str) -> Result<[f64; 2], LinkError> {
    let bad = |why: &str| LinkError::Malformed {
        what: what.into(),
        why: why.into(),
    };
    let a = v.as_array().ok_or_else(|| bad("expected [x, y]"))?;
    if a.len() != 2 {
        return Err(bad(&format!("expected 2 numbers, got {}", a.len())));
    }
    let x = a[0].as_f64().ok_or_else(|| bad("x is not a number"))?;
    let y = a[1].as_f64().ok_or_else(|| bad("y is not a number"))?;
    if !(x.is_finite() && y.is_finite()) || x.abs() > 1e4 || y.abs() > 1e4 {
        return Err(bad("coordinates out of range"));
    }
    Ok([x, y])
}

fn unix_now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

impl CarLink for HttpCar {
    fn read(&mut self) -> Result<CarReading, LinkError> {
        // The service answers one quantity per request: the four go out at once, so a
        // reading costs one round trip, not four.
        const PATHS: [&str; 4] = [
            "/perception/getSelfLocation",
            "/perception/getSelfSpeed",
            "/perception/getSelfHeading",
            "/perception/getSurrounding",
        ];
        let (addr, timeout) = (self.addr.as_str(), self.timeout);
        let answers: Vec<(Result<Value, LinkError>, (u64, u64))> = std::thread::scope(|sc| {
            let hs: Vec<_> = PATHS
                .iter()
                .map(|p| sc.spawn(move || fetch(addr, "GET", p, None, timeout)))
                .collect();
            hs.into_iter()
                .map(|h| {
                    h.join().unwrap_or_else(|_| {
                        (
                            Err(LinkError::Unreachable("request thread panicked".into())),
                            (0, 0),
                        )
                    })
                })
                .collect()
        });
        let mut vals = Vec::with_capacity(4);
        for (v, w) in answers {
            self.wire.0 += w.0;
            self.wire.1 += w.1;
            vals.push(v);
        }
        let mut vals = vals.into_iter();
        let mut next = || vals.next().expect("four answers");
        let (loc, spd, hdg, sur) = (next(), next(), next(), next());
        let pos = pair(&loc?, "getSelfLocation")?;
        let vel = pair(&spd?, "getSelfSpeed")?;
        let h = pair(&hdg?, "getSelfHeading")?;
        let norm = (h[0] * h[0] + h[1] * h[1]).sqrt();
        if !(0.5..=1.5).contains(&norm) {
            return Err(LinkError::Malformed {
                what: "getSelfHeading".into(),
                why: format!("[{}, {}] is not a direction (cos, sin)", h[0], h[1]),
            });
        }
        let sur = sur?;
        let map = sur.as_object().ok_or_else(|| LinkError::Malformed {
            what: "getSurrounding".into(),
            why: "expected an object of tracks".into(),
        })?;
        let mut objects = Vec::new();
        // The service stamps tracks with the car's Unix time: compared with ours only to
        // refuse stale ones (lease windows never use either wall clock).
        let now = unix_now();
        for (id, o) in map {
            let what = format!("getSurrounding[{id}]");
            let p = pair(o.get("location").unwrap_or(&Value::Null), &what)?;
            let v = pair(o.get("speed").unwrap_or(&Value::Null), &what)?;
            let t = o
                .get("time")
                .and_then(Value::as_f64)
                .ok_or_else(|| LinkError::Malformed {
                    what: what.clone(),
                    why: "no numeric \"time\"".into(),
                })?;
            // Milliseconds or seconds since the epoch.
            let t = if t > 1e11 { t / 1000.0 } else { t };
            let age = now - t;
            if age > self.stale_s || age < -self.stale_s {
                return Err(LinkError::Stale {
                    what,
                    age_s: age,
                    limit_s: self.stale_s,
                });
            }
            objects.push(CarObject {
                id: id.clone(),
                pos: p,
                vel: v,
            });
        }
        Ok(CarReading {
            pos,
            vel,
            heading: h[1].atan2(h[0]),
            age_s: None,
            objects,
        })
    }

    fn command(&mut self, speed: f64) -> Result<(), LinkError> {
        let body = serde_json::json!({ "speed": speed }).to_string();
        let v = self.call("POST", "/control/setSelfSpeed", Some(body.as_bytes()))?;
        if v.as_str() == Some("success") {
            Ok(())
        } else {
            Err(LinkError::Malformed {
                what: "setSelfSpeed".into(),
                why: format!("answer {v} is not \"success\""),
            })
        }
    }

    fn wire_bytes(&self) -> (u64, u64) {
        self.wire
    }

    fn describe(&self) -> String {
        format!("http://{}", self.addr)
    }
}
