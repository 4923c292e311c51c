//! A small TraCI client of leaseway's own, following SUMO's published protocol
//! (<https://sumo.dlr.de/docs/TraCI/Protocol.html>): only the commands leaseway uses.
//! Every getter of one step goes into one message, so reading 60 vehicles costs one
//! loopback round trip, not 480.

use crate::backend::{CollisionObs, PersonObs, Speed, SumoBackend, SumoError, VehicleObs};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::process::Child;
use std::time::Duration;

const CMD_GETVERSION: u8 = 0x00;
const CMD_SIMSTEP: u8 = 0x02;
const CMD_CLOSE: u8 = 0x7f;
const CMD_GET_VEHICLE: u8 = 0xa4;
const CMD_SET_VEHICLE: u8 = 0xc4;
const CMD_GET_SIM: u8 = 0xab;
const CMD_GET_PERSON: u8 = 0xae;
const ID_LIST: u8 = 0x00;
/// TraCI variable ids (SUMO's `constants.py`) that both backends read.
pub mod var {
    /// Speed.
    pub const SPEED: u8 = 0x40;
    /// Position (front bumper for vehicles).
    pub const POSITION: u8 = 0x42;
    /// Angle, degrees clockwise from north.
    pub const ANGLE: u8 = 0x43;
    /// Length.
    pub const LENGTH: u8 = 0x44;
    /// Width.
    pub const WIDTH: u8 = 0x4d;
    /// vType id.
    pub const TYPE: u8 = 0x4f;
    /// Edge id.
    pub const ROAD_ID: u8 = 0x50;
    /// Lane index.
    pub const LANE_INDEX: u8 = 0x52;
    /// Signal bits (blinkers, brake light).
    pub const SIGNALS: u8 = 0x5b;
    /// What changes as a vehicle moves (read every step).
    pub const VEHICLE_MOVING: [u8; 6] = [POSITION, ANGLE, SPEED, ROAD_ID, LANE_INDEX, SIGNALS];
    /// What stays as it was at departure (read once per vehicle).
    pub const VEHICLE_FIXED: [u8; 3] = [TYPE, LENGTH, WIDTH];
    /// What leaseway reads of a person, in [`crate::PersonObs`] order.
    pub const PERSON: [u8; 4] = [POSITION, ANGLE, SPEED, ROAD_ID];
}
use var::SPEED as VAR_SPEED;
const VAR_EDGES: u8 = 0x54;
const VAR_SPEEDSETMODE: u8 = 0xb3;
const VAR_LANECHANGE_MODE: u8 = 0xb6;
const MOVE_TO_XY: u8 = 0xb4;
const ADD_FULL: u8 = 0x85;
const VAR_COLLISIONS: u8 = 0x23;
const VAR_MIN_EXPECTED: u8 = 0x7d;
const VAR_TIME: u8 = 0x66;
const TYPE_POS2D: u8 = 0x01;
const TYPE_BYTE: u8 = 0x08;
const TYPE_INT: u8 = 0x09;
const TYPE_DOUBLE: u8 = 0x0b;
const TYPE_STRING: u8 = 0x0c;
const TYPE_STRINGLIST: u8 = 0x0e;
const TYPE_COMPOUND: u8 = 0x0f;

/// A typed TraCI value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// A double.
    Double(f64),
    /// An int.
    Int(i32),
    /// A byte.
    Byte(i8),
    /// A string.
    Str(String),
    /// A string list.
    StrList(Vec<String>),
    /// A 2D position.
    Pos(f64, f64),
    /// A compound of values.
    Compound(Vec<Value>),
}

fn put_value(b: &mut Vec<u8>, v: &Value) {
    match v {
        Value::Double(d) => {
            b.push(TYPE_DOUBLE);
            b.extend_from_slice(&d.to_be_bytes());
        }
        Value::Int(i) => {
            b.push(TYPE_INT);
            b.extend_from_slice(&i.to_be_bytes());
        }
        Value::Byte(x) => {
            b.push(TYPE_BYTE);
            b.push(*x as u8);
        }
        Value::Str(s) => {
            b.push(TYPE_STRING);
            put_string(b, s);
        }
        Value::StrList(l) => {
            b.push(TYPE_STRINGLIST);
            b.extend_from_slice(&(l.len() as i32).to_be_bytes());
            for s in l {
                put_string(b, s);
            }
        }
        Value::Pos(x, y) => {
            b.push(TYPE_POS2D);
            b.extend_from_slice(&x.to_be_bytes());
            b.extend_from_slice(&y.to_be_bytes());
        }
        Value::Compound(items) => {
            b.push(TYPE_COMPOUND);
            b.extend_from_slice(&(items.len() as i32).to_be_bytes());
            for i in items {
                put_value(b, i);
            }
        }
    }
}

fn put_string(b: &mut Vec<u8>, s: &str) {
    b.extend_from_slice(&(s.len() as i32).to_be_bytes());
    b.extend_from_slice(s.as_bytes());
}

/// Appends one command (length-prefixed, long form when over 255 bytes).
fn put_command(msg: &mut Vec<u8>, id: u8, body: &[u8]) {
    let len = body.len() + 2;
    if len <= 255 {
        msg.push(len as u8);
    } else {
        msg.push(0);
        msg.extend_from_slice(&((len + 4) as i32).to_be_bytes());
    }
    msg.push(id);
    msg.extend_from_slice(body);
}

/// A cursor over a response.
struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], SumoError> {
        if self.at + n > self.b.len() {
            return Err(SumoError::Protocol(format!(
                "response ended at byte {} of {}, wanted {n} more",
                self.at,
                self.b.len()
            )));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8, SumoError> {
        Ok(self.take(1)?[0])
    }
    fn i32(&mut self) -> Result<i32, SumoError> {
        Ok(i32::from_be_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    fn f64(&mut self) -> Result<f64, SumoError> {
        Ok(f64::from_be_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn string(&mut self) -> Result<String, SumoError> {
        let n = self.i32()?;
        if n < 0 {
            return Err(SumoError::Protocol(format!("negative string length {n}")));
        }
        String::from_utf8(self.take(n as usize)?.to_vec())
            .map_err(|e| SumoError::Protocol(format!("string is not UTF-8: {e}")))
    }
    fn value(&mut self) -> Result<Value, SumoError> {
        let t = self.u8()?;
        Ok(match t {
            TYPE_DOUBLE => Value::Double(self.f64()?),
            TYPE_INT => Value::Int(self.i32()?),
            TYPE_BYTE => Value::Byte(self.u8()? as i8),
            TYPE_STRING => Value::Str(self.string()?),
            TYPE_STRINGLIST => {
                let n = self.i32()?;
                (0..n)
                    .map(|_| self.string())
                    .collect::<Result<_, _>>()
                    .map(Value::StrList)?
            }
            TYPE_POS2D => Value::Pos(self.f64()?, self.f64()?),
            TYPE_COMPOUND => {
                let n = self.i32()?;
                Value::Compound((0..n).map(|_| self.value()).collect::<Result<_, _>>()?)
            }
            other => {
                return Err(SumoError::Protocol(format!(
                    "unsupported value type 0x{other:02x}"
                )))
            }
        })
    }
    /// A command's length prefix; returns the content length after the id byte.
    fn command_len(&mut self) -> Result<usize, SumoError> {
        let l = self.u8()? as usize;
        if l == 0 {
            Ok(self.i32()? as usize - 6)
        } else {
            Ok(l - 2)
        }
    }
}

/// One queued command and how to describe it in an error.
struct Pending {
    id: u8,
    what: String,
    /// Whether a response command (a value) follows the status.
    returns_value: bool,
}

/// A TraCI connection, optionally owning the SUMO process it started.
pub struct TraciBackend {
    stream: TcpStream,
    child: Option<Child>,
    msg: Vec<u8>,
    queue: Vec<Pending>,
    closed: bool,
    /// Each vehicle's vType, length and width, read once.
    fixed: crate::FixedInfo,
}

impl TraciBackend {
    /// Connects to a SUMO listening on `addr` (`host:port`), retrying while it starts.
    pub fn connect(
        addr: &str,
        child: Option<Child>,
        timeout: Duration,
    ) -> Result<TraciBackend, SumoError> {
        let started = std::time::Instant::now();
        let mut child = child;
        loop {
            match TcpStream::connect(addr) {
                Ok(stream) => {
                    stream.set_nodelay(true).ok();
                    let mut t = TraciBackend {
                        stream,
                        child,
                        msg: Vec::new(),
                        queue: Vec::new(),
                        closed: false,
                        fixed: Default::default(),
                    };
                    t.check_version()?;
                    return Ok(t);
                }
                Err(e) => {
                    if let Some(c) = child.as_mut() {
                        if let Ok(Some(status)) = c.try_wait() {
                            return Err(SumoError::Start(format!(
                                "sumo exited with {status} before accepting TraCI on {addr}"
                            )));
                        }
                    }
                    if started.elapsed() > timeout {
                        return Err(SumoError::Start(format!(
                            "no TraCI server on {addr} after {timeout:?}: {e}"
                        )));
                    }
                    std::thread::sleep(Duration::from_millis(20));
                }
            }
        }
    }

    /// The pid of the SUMO this connection started, if it did.
    pub fn child_pid(&self) -> Option<u32> {
        self.child.as_ref().map(|c| c.id())
    }

    fn check_version(&mut self) -> Result<(), SumoError> {
        self.queue_cmd(CMD_GETVERSION, &[], "getVersion", true);
        let r = self.flush()?;
        let mut rd = Reader { b: &r[0], at: 0 };
        let api = rd.i32()?;
        let text = rd.string()?;
        if api < 20 {
            return Err(SumoError::Start(format!(
                "TraCI API {api} ({text}) is too old; leaseway needs SUMO 1.x (API 20+)"
            )));
        }
        Ok(())
    }

    fn queue_cmd(&mut self, id: u8, body: &[u8], what: impl Into<String>, returns_value: bool) {
        put_command(&mut self.msg, id, body);
        self.queue.push(Pending {
            id,
            what: what.into(),
            returns_value,
        });
    }

    fn queue_get(&mut self, domain: u8, var: u8, obj: &str) {
        let mut body = vec![var];
        put_string(&mut body, obj);
        self.queue_cmd(
            domain,
            &body,
            format!("get 0x{domain:02x}/0x{var:02x}({obj})"),
            true,
        );
    }

    fn queue_set(&mut self, var: u8, obj: &str, v: &Value, what: String) {
        let mut body = vec![var];
        put_string(&mut body, obj);
        put_value(&mut body, v);
        self.queue_cmd(CMD_SET_VEHICLE, &body, what, false);
    }

    /// Sends every queued command in one message; returns, per command that returns a
    /// value, the bytes after its response header (variable id and object id skipped
    /// for getters; the whole content for others).
    fn flush(&mut self) -> Result<Vec<Vec<u8>>, SumoError> {
        if self.closed {
            return Err(SumoError::Closed(
                "the TraCI connection is already closed".into(),
            ));
        }
        if self.queue.is_empty() {
            return Ok(Vec::new()); // SUMO does not answer an empty message
        }
        let mut out = ((self.msg.len() + 4) as i32).to_be_bytes().to_vec();
        out.extend_from_slice(&self.msg);
        self.msg.clear();
        let queue = std::mem::take(&mut self.queue);
        let lost = |e: std::io::Error| SumoError::Closed(format!("TraCI peer: {e}"));
        self.stream.write_all(&out).map_err(lost)?;
        let mut len = [0u8; 4];
        self.stream
            .read_exact(&mut len)
            .map_err(|e| SumoError::Closed(format!("TraCI peer closed the socket ({e})")))?;
        let n = i32::from_be_bytes(len) as usize;
        if n < 4 {
            return Err(SumoError::Protocol(format!("message length {n}")));
        }
        let mut buf = vec![0u8; n - 4];
        self.stream.read_exact(&mut buf).map_err(|e| {
            SumoError::Closed(format!("TraCI peer closed the socket mid-message ({e})"))
        })?;
        let mut rd = Reader { b: &buf, at: 0 };
        let mut values = Vec::new();
        for p in &queue {
            let _ = rd.command_len()?;
            let id = rd.u8()?;
            let status = rd.u8()?;
            let text = rd.string()?;
            if id != p.id {
                return Err(SumoError::Protocol(format!(
                    "answer for 0x{id:02x} to command 0x{:02x} ({})",
                    p.id, p.what
                )));
            }
            if status != 0 {
                return Err(SumoError::Refused {
                    command: p.what.clone(),
                    message: text,
                });
            }
            if p.id == CMD_SIMSTEP {
                // Subscription results follow; leaseway subscribes to nothing.
                let subs = rd.i32()?;
                if subs != 0 {
                    return Err(SumoError::Protocol(format!(
                        "{subs} unexpected subscription results"
                    )));
                }
                continue;
            }
            if !p.returns_value {
                continue;
            }
            let len = rd.command_len()?;
            let start = rd.at;
            let _resp_id = rd.u8()?;
            let body = rd.take(len)?;
            let _ = start;
            values.push(body.to_vec());
        }
        Ok(values)
    }
}

/// Parses a getter's answer: variable id, object id, then the value.
fn get_value(body: &[u8]) -> Result<Value, SumoError> {
    let mut rd = Reader { b: body, at: 0 };
    let _var = rd.u8()?;
    let _obj = rd.string()?;
    rd.value()
}

fn as_f64(v: Value, what: &str) -> Result<f64, SumoError> {
    match v {
        Value::Double(d) => Ok(d),
        other => Err(SumoError::Protocol(format!(
            "{what}: expected a double, got {other:?}"
        ))),
    }
}
fn as_i32(v: Value, what: &str) -> Result<i32, SumoError> {
    match v {
        Value::Int(i) => Ok(i),
        other => Err(SumoError::Protocol(format!(
            "{what}: expected an int, got {other:?}"
        ))),
    }
}
fn as_string(v: Value, what: &str) -> Result<String, SumoError> {
    match v {
        Value::Str(s) => Ok(s),
        other => Err(SumoError::Protocol(format!(
            "{what}: expected a string, got {other:?}"
        ))),
    }
}
fn as_list(v: Value, what: &str) -> Result<Vec<String>, SumoError> {
    match v {
        Value::StrList(l) => Ok(l),
        other => Err(SumoError::Protocol(format!(
            "{what}: expected a string list, got {other:?}"
        ))),
    }
}
fn as_pos(v: Value, what: &str) -> Result<(f64, f64), SumoError> {
    match v {
        Value::Pos(x, y) => Ok((x, y)),
        other => Err(SumoError::Protocol(format!(
            "{what}: expected a position, got {other:?}"
        ))),
    }
}

impl TraciBackend {
    fn id_list(&mut self, domain: u8) -> Result<Vec<String>, SumoError> {
        self.queue_get(domain, ID_LIST, "");
        let r = self.flush()?;
        let mut ids = as_list(get_value(&r[0])?, "id list")?;
        ids.sort();
        Ok(ids)
    }
    fn get_one(&mut self, domain: u8, var: u8, obj: &str) -> Result<Value, SumoError> {
        self.queue_get(domain, var, obj);
        let r = self.flush()?;
        get_value(&r[0])
    }
}

impl SumoBackend for TraciBackend {
    fn name(&self) -> &'static str {
        "traci"
    }

    fn step(&mut self) -> Result<f64, SumoError> {
        self.queue_cmd(CMD_SIMSTEP, &0f64.to_be_bytes(), "simulationStep", false);
        self.flush()?;
        as_f64(
            self.get_one(CMD_GET_SIM, VAR_TIME, "")?,
            "simulation.getTime",
        )
    }

    fn vehicles(&mut self) -> Result<Vec<VehicleObs>, SumoError> {
        let ids = self.id_list(CMD_GET_VEHICLE)?;
        for id in &ids {
            if self.fixed.get(id).is_none() {
                for v in var::VEHICLE_FIXED {
                    self.queue_get(CMD_GET_VEHICLE, v, id);
                }
            }
            for v in var::VEHICLE_MOVING {
                self.queue_get(CMD_GET_VEHICLE, v, id);
            }
        }
        let r = self.flush()?;
        let mut vals = r.iter().map(|b| get_value(b));
        let mut next = || {
            vals.next()
                .unwrap_or_else(|| Err(SumoError::Protocol("missing vehicle value".into())))
        };
        let mut out = Vec::with_capacity(ids.len());
        for id in ids {
            let (vtype, length, width) = match self.fixed.get(&id) {
                Some(f) => f.clone(),
                None => {
                    let f = (
                        as_string(next()?, "vehicle type")?,
                        as_f64(next()?, "vehicle length")?,
                        as_f64(next()?, "vehicle width")?,
                    );
                    self.fixed.insert(&id, f.clone());
                    f
                }
            };
            let (x, y) = as_pos(next()?, "vehicle position")?;
            let angle = as_f64(next()?, "vehicle angle")?;
            let speed = as_f64(next()?, "vehicle speed")?;
            let road = as_string(next()?, "vehicle road")?;
            let lane = as_i32(next()?, "vehicle lane index")?;
            let signals = as_i32(next()?, "vehicle signals")?;
            out.push(VehicleObs {
                id,
                vtype,
                x,
                y,
                angle,
                speed,
                road,
                lane,
                signals,
                length,
                width,
            });
        }
        self.fixed.forget_gone(&out);
        Ok(out)
    }

    fn persons(&mut self) -> Result<Vec<PersonObs>, SumoError> {
        let ids = self.id_list(CMD_GET_PERSON)?;
        for id in &ids {
            for v in var::PERSON {
                self.queue_get(CMD_GET_PERSON, v, id);
            }
        }
        let r = self.flush()?;
        let mut vals = r.iter().map(|b| get_value(b));
        let mut next = || {
            vals.next()
                .unwrap_or_else(|| Err(SumoError::Protocol("missing person value".into())))
        };
        let mut out = Vec::with_capacity(ids.len());
        for id in ids {
            let (x, y) = as_pos(next()?, "person position")?;
            let angle = as_f64(next()?, "person angle")?;
            let speed = as_f64(next()?, "person speed")?;
            let road = as_string(next()?, "person road")?;
            out.push(PersonObs {
                id,
                x,
                y,
                angle,
                speed,
                road,
            });
        }
        Ok(out)
    }

    fn route(&mut self, vehicle: &str) -> Result<Vec<String>, SumoError> {
        as_list(
            self.get_one(CMD_GET_VEHICLE, VAR_EDGES, vehicle)?,
            "vehicle route",
        )
    }

    fn add_vehicle(
        &mut self,
        id: &str,
        route: &str,
        vtype: &str,
        depart_lane: &str,
        depart_speed: &str,
    ) -> Result<(), SumoError> {
        let s = |x: &str| Value::Str(x.to_string());
        let v = Value::Compound(vec![
            s(route),
            s(vtype),
            s("now"),
            s(depart_lane),
            s("base"),
            s(depart_speed),
            s("current"),
            s("max"),
            s("current"),
            s(""),
            s(""),
            s(""),
            Value::Int(0),
            Value::Int(0),
        ]);
        self.queue_set(ADD_FULL, id, &v, format!("vehicle.add({id})"));
        self.flush().map(|_| ())
    }

    fn set_speed(&mut self, vehicle: &str, speed: Speed) -> Result<(), SumoError> {
        // Sent with the next command that needs an answer (one round trip per step, not
        // one per car); an error is reported then, naming this command.
        self.queue_set(
            VAR_SPEED,
            vehicle,
            &Value::Double(speed.to_sumo()),
            format!("vehicle.setSpeed({vehicle})"),
        );
        Ok(())
    }

    fn set_speed_mode(&mut self, vehicle: &str, mode: i32) -> Result<(), SumoError> {
        self.queue_set(
            VAR_SPEEDSETMODE,
            vehicle,
            &Value::Int(mode),
            format!("vehicle.setSpeedMode({vehicle})"),
        );
        Ok(())
    }

    fn set_lane_change_mode(&mut self, vehicle: &str, mode: i32) -> Result<(), SumoError> {
        self.queue_set(
            VAR_LANECHANGE_MODE,
            vehicle,
            &Value::Int(mode),
            format!("vehicle.setLaneChangeMode({vehicle})"),
        );
        Ok(())
    }

    fn move_to_xy(
        &mut self,
        vehicle: &str,
        lane: Option<(&str, i32)>,
        x: f64,
        y: f64,
        angle: f64,
        keep_route: i32,
    ) -> Result<(), SumoError> {
        let (edge, lane) = crate::backend::lane_to_sumo(lane);
        let v = Value::Compound(vec![
            Value::Str(edge.into()),
            Value::Int(lane),
            Value::Double(x),
            Value::Double(y),
            Value::Double(angle),
            Value::Byte(keep_route as i8),
        ]);
        self.queue_set(
            MOVE_TO_XY,
            vehicle,
            &v,
            format!("vehicle.moveToXY({vehicle})"),
        );
        self.flush().map(|_| ())
    }

    fn collisions(&mut self) -> Result<Vec<CollisionObs>, SumoError> {
        self.queue_get(CMD_GET_SIM, VAR_COLLISIONS, "");
        let r = self.flush()?;
        // A compound header, a typed count, then nine typed values per collision
        // (the header's item count is not the number of values: read by the count).
        let mut rd = Reader { b: &r[0], at: 0 };
        let _var = rd.u8()?;
        let _obj = rd.string()?;
        if rd.u8()? != TYPE_COMPOUND {
            return Err(SumoError::Protocol(
                "collisions: expected a compound".into(),
            ));
        }
        let _items = rd.i32()?;
        let n = as_i32(rd.value()?, "collision count")?;
        let mut out = Vec::new();
        for _ in 0..n {
            let mut f = (0..9).map(|_| rd.value()).collect::<Result<Vec<_>, _>>()?;
            let lane = as_string(f.remove(7), "collision lane")?;
            let kind = as_string(f.remove(6), "collision type")?;
            let victim = as_string(f.remove(1), "collision victim")?;
            let collider = as_string(f.remove(0), "collision collider")?;
            out.push(CollisionObs {
                collider,
                victim,
                kind,
                lane,
            });
        }
        out.sort();
        Ok(out)
    }

    fn min_expected(&mut self) -> Result<i32, SumoError> {
        as_i32(
            self.get_one(CMD_GET_SIM, VAR_MIN_EXPECTED, "")?,
            "simulation.getMinExpectedNumber",
        )
    }

    fn close(&mut self) -> Result<(), SumoError> {
        if self.closed {
            return Ok(());
        }
        self.queue_cmd(CMD_CLOSE, &[], "close", false);
        let r = self.flush();
        self.closed = true;
        if let Some(mut c) = self.child.take() {
            // SUMO writes its outputs and exits after close; do not leave it behind.
            for _ in 0..200 {
                if let Ok(Some(_)) = c.try_wait() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
        r.map(|_| ())
    }
}

impl Drop for TraciBackend {
    fn drop(&mut self) {
        let _ = self.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_round_trip() {
        let v = Value::Compound(vec![
            Value::Str("e".into()),
            Value::Int(-3),
            Value::Double(1.5),
            Value::Byte(2),
            Value::StrList(vec!["a".into(), "".into()]),
            Value::Pos(1.0, -2.0),
        ]);
        let mut b = Vec::new();
        put_value(&mut b, &v);
        let mut rd = Reader { b: &b, at: 0 };
        assert_eq!(rd.value().unwrap(), v);
        assert_eq!(rd.at, b.len());
    }

    #[test]
    fn long_commands_use_the_extended_length() {
        let mut m = Vec::new();
        put_command(&mut m, 0xc4, &[0u8; 300]);
        assert_eq!(m[0], 0);
        assert_eq!(i32::from_be_bytes(m[1..5].try_into().unwrap()), 306);
        assert_eq!(m[5], 0xc4);
        let mut rd = Reader { b: &m, at: 0 };
        assert_eq!(rd.command_len().unwrap(), 300);
    }

    #[test]
    fn truncated_input_is_an_error_not_a_panic() {
        let mut rd = Reader {
            b: &[TYPE_STRING, 0, 0, 0, 9, b'a'],
            at: 0,
        };
        assert!(matches!(rd.value(), Err(SumoError::Protocol(_))));
        let mut rd = Reader { b: &[0x42], at: 0 };
        assert!(matches!(rd.value(), Err(SumoError::Protocol(_))));
    }
}
