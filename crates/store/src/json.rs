//! The documents written every step (a car's state, what it perceives, a block's lease
//! list), encoded by hand: byte for byte what serde_json writes for them (tested against
//! it below), at a fraction of the cost. Through serde's derive, every field name went
//! through string escaping and the lease's flattened window through a map: most of the
//! co-simulation's publishing time with the in-memory store.
//!
//! Reading them back stays with serde (`BlockDoc`, `VehicleState`, ... derive it).
//! The documents themselves are defined here, beside their encoders.

use leaseway_core::{Lease, ParticipantKind, Phase, Time};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// `{prefix}/clock`: where the intersection's time base is served, and whether the run
/// that serves it is still going.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClockDoc {
    /// UDP address of the time server (`leaseway-clock`).
    pub addr: String,
    /// False once the run has ended: agents stop.
    pub running: bool,
    /// The run's step, s.
    pub step_s: f64,
    /// The run's own clock key (fresh each run): requests and replies are sealed with it,
    /// so only those who may read the store get the intersection's time, and nobody can
    /// forge it. (Its `Debug` shows no bytes.)
    pub key: leaseway_seal::Key,
}

/// `{prefix}/traffic`: the non-V2V cars and pedestrians a co-simulation has in and near
/// the crossroads, for the agents of physical cars (they are in nobody's surroundings
/// on the mat). Rewritten whole each step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrafficDoc {
    /// Step time, ms on the intersection's time base.
    pub time: Time,
    /// The objects.
    pub objects: Vec<TrafficObject>,
}

/// One object of [`TrafficDoc`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrafficObject {
    /// SUMO's id (also the owner of its priority leases).
    pub id: String,
    /// `non-v2v`, `pedestrian` or `obstacle`.
    pub kind: leaseway_core::ParticipantKind,
    /// Reference point, intersection frame, metres.
    pub location: [f64; 2],
    /// Velocity, m/s.
    pub speed: [f64; 2],
}

/// One block's document: its leases, sorted by start, each as a row
/// `[owner, kind, start, end]` with a fifth element `true` when the lease is committed
/// (`[["e12","v2v",41200,43900],["w3","pedestrian",40000,52000,true]]`). Rows, not
/// objects: every commit rewrites the documents of the blocks it changes and every
/// watcher receives them, and field names were half their bytes. The key names the block.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockDoc {
    /// Its leases, sorted by start.
    pub leases: Arc<Vec<Lease>>,
}

impl Serialize for BlockDoc {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeSeq;
        let mut seq = s.serialize_seq(Some(self.leases.len()))?;
        for l in self.leases.iter() {
            let (owner, kind) = (l.owner.as_str(), l.kind);
            let (start, end) = (l.window.start.0, l.window.end.0);
            if l.committed {
                seq.serialize_element(&(owner, kind, start, end, true))?;
            } else {
                seq.serialize_element(&(owner, kind, start, end))?;
            }
        }
        seq.end()
    }
}

impl<'de> Deserialize<'de> for BlockDoc {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let rows: Vec<Row> = Vec::deserialize(d)?;
        Ok(BlockDoc {
            leases: Arc::new(rows.into_iter().map(|r| r.0).collect()),
        })
    }
}

/// One row of [`BlockDoc`]. (The window is taken as written, not through
/// `Window::new`: a window that ends before it starts must reach the screen.)
struct Row(Lease);

impl<'de> Deserialize<'de> for Row {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_seq(RowVisitor)
    }
}

struct RowVisitor;

impl<'de> serde::de::Visitor<'de> for RowVisitor {
    type Value = Row;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a lease [owner, kind, start, end] or [owner, kind, start, end, committed]")
    }

    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Row, A::Error> {
        use serde::de::Error;
        let owner: String = seq
            .next_element()?
            .ok_or_else(|| A::Error::invalid_length(0, &self))?;
        let kind = seq
            .next_element()?
            .ok_or_else(|| A::Error::invalid_length(1, &self))?;
        let start: i64 = seq
            .next_element()?
            .ok_or_else(|| A::Error::invalid_length(2, &self))?;
        let end: i64 = seq
            .next_element()?
            .ok_or_else(|| A::Error::invalid_length(3, &self))?;
        let committed: bool = seq.next_element()?.unwrap_or(false);
        if seq.next_element::<serde::de::IgnoredAny>()?.is_some() {
            return Err(A::Error::invalid_length(6, &self));
        }
        Ok(Row(Lease {
            owner: owner.into(),
            kind,
            window: leaseway_core::Window {
                start: Time(start),
                end: Time(end),
            },
            committed,
        }))
    }
}

/// A car's published state (the paper's `state`: metadata and dynamics).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VehicleState {
    /// Name.
    pub name: String,
    /// `v2v`, `non-v2v` or `pedestrian`.
    pub kind: leaseway_core::ParticipantKind,
    /// Position in the intersection frame, metres.
    pub location: [f64; 2],
    /// Velocity, m/s.
    pub speed: [f64; 2],
    /// Heading, radians counter-clockwise from east.
    pub heading: f64,
    /// Path name.
    pub path: String,
    /// Arc length along the path.
    pub s: f64,
    /// `planning`, `crossing` or `post-crossing`.
    pub stage: leaseway_core::Phase,
    /// When this state was measured, ms on the intersection's time base.
    pub time: Time,
}

/// One object a car perceives.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SurroundingObject {
    /// `non-v2v` or `pedestrian`.
    pub kind: leaseway_core::ParticipantKind,
    /// Position, metres.
    pub location: [f64; 2],
    /// Velocity, m/s.
    pub speed: [f64; 2],
    /// Time of the last detection, ms on the intersection's time base.
    pub time: Time,
}

/// The name serde gives a kind (`rename_all = "kebab-case"`), as a JSON string.
fn kind_name(k: ParticipantKind) -> &'static [u8] {
    match k {
        ParticipantKind::V2v => b"\"v2v\"",
        ParticipantKind::NonV2v => b"\"non-v2v\"",
        ParticipantKind::Pedestrian => b"\"pedestrian\"",
        ParticipantKind::Obstacle => b"\"obstacle\"",
    }
}

/// The name serde gives a phase (`rename_all = "kebab-case"`), as a JSON string.
fn phase_name(p: Phase) -> &'static [u8] {
    match p {
        Phase::Planning => b"\"planning\"",
        Phase::Crossing => b"\"crossing\"",
        Phase::PostCrossing => b"\"post-crossing\"",
    }
}

/// A JSON string, escaped as serde_json escapes: `"`, `\` and the control characters
/// (the usual ones by letter, the others as `\u00xx`).
fn string(out: &mut Vec<u8>, s: &str) {
    const HEX: &[u8; 16] = b"0123456789abcdef";
    out.push(b'"');
    let bytes = s.as_bytes();
    // Ids and names have nothing to escape: one check, one copy.
    if !bytes.iter().any(|&b| b < 0x20 || b == b'"' || b == b'\\') {
        out.extend_from_slice(bytes);
        out.push(b'"');
        return;
    }
    let mut from = 0;
    for (i, &b) in bytes.iter().enumerate() {
        let esc = match b {
            b'"' => b'"',
            b'\\' => b'\\',
            0x08 => b'b',
            0x09 => b't',
            0x0A => b'n',
            0x0C => b'f',
            0x0D => b'r',
            0x00..=0x1F => b'u',
            _ => continue,
        };
        out.extend_from_slice(&bytes[from..i]);
        out.push(b'\\');
        out.push(esc);
        if esc == b'u' {
            out.extend_from_slice(&[b'0', b'0', HEX[(b >> 4) as usize], HEX[(b & 0xF) as usize]]);
        }
        from = i + 1;
    }
    out.extend_from_slice(&bytes[from..]);
    out.push(b'"');
}

/// A number as serde_json writes an `f64` (shortest round-trip form; `null` when not finite).
fn float(out: &mut Vec<u8>, x: f64) {
    if x.is_finite() {
        out.extend_from_slice(zmij::Buffer::new().format_finite(x).as_bytes());
    } else {
        out.extend_from_slice(b"null");
    }
}

/// `x` to the nearest `1 / per_unit` (1000: millimetres): what a state says beyond that
/// is noise no reader uses, and it was a third of the document's bytes. Values too large
/// to scale are kept as they are.
pub(crate) fn rounded(x: f64, per_unit: f64) -> f64 {
    if x.is_finite() && x.abs() < 1e12 {
        (x * per_unit).round() / per_unit
    } else {
        x
    }
}

/// Positions, speeds and arc lengths: to the millimetre (per second).
const MM: f64 = 1e3;
/// Headings: to 0.1 mrad.
const TENTH_MRAD: f64 = 1e4;

fn int(out: &mut Vec<u8>, x: i64) {
    out.extend_from_slice(itoa::Buffer::new().format(x).as_bytes());
}

fn pair_mm(out: &mut Vec<u8>, v: [f64; 2]) {
    out.push(b'[');
    float(out, rounded(v[0], MM));
    out.push(b',');
    float(out, rounded(v[1], MM));
    out.push(b']');
}

/// The `"kind":..,"location":[..],"speed":[..]` fields both documents of a moving thing have.
fn kind_location_speed(out: &mut Vec<u8>, kind: ParticipantKind, at: [f64; 2], v: [f64; 2]) {
    out.extend_from_slice(b"\"kind\":");
    out.extend_from_slice(kind_name(kind));
    out.extend_from_slice(b",\"location\":");
    pair_mm(out, at);
    out.extend_from_slice(b",\"speed\":");
    pair_mm(out, v);
}

/// A car's state document (positions, speeds and `s` to the millimetre, the heading to
/// 0.1 mrad).
pub(crate) fn vehicle_state(st: &VehicleState) -> Vec<u8> {
    let mut out = Vec::with_capacity(160 + st.name.len() + st.path.len());
    out.extend_from_slice(b"{\"name\":");
    string(&mut out, &st.name);
    out.push(b',');
    kind_location_speed(&mut out, st.kind, st.location, st.speed);
    out.extend_from_slice(b",\"heading\":");
    float(&mut out, rounded(st.heading, TENTH_MRAD));
    out.extend_from_slice(b",\"path\":");
    string(&mut out, &st.path);
    out.extend_from_slice(b",\"s\":");
    float(&mut out, rounded(st.s, MM));
    out.extend_from_slice(b",\"stage\":");
    out.extend_from_slice(phase_name(st.stage));
    out.extend_from_slice(b",\"time\":");
    int(&mut out, st.time.0);
    out.push(b'}');
    out
}

/// A surrounding object's document (to the millimetre).
pub(crate) fn surrounding(o: &SurroundingObject) -> Vec<u8> {
    let mut out = Vec::with_capacity(112);
    out.push(b'{');
    kind_location_speed(&mut out, o.kind, o.location, o.speed);
    out.extend_from_slice(b",\"time\":");
    int(&mut out, o.time.0);
    out.push(b'}');
    out
}

/// A block's document ([`BlockDoc`]: its lease rows).
pub(crate) fn block_doc(leases: &[Lease]) -> Vec<u8> {
    let mut out = Vec::with_capacity(2 + 40 * leases.len());
    out.push(b'[');
    for (i, l) in leases.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        out.push(b'[');
        string(&mut out, l.owner.as_str());
        out.push(b',');
        out.extend_from_slice(kind_name(l.kind));
        out.push(b',');
        int(&mut out, l.window.start.0);
        out.push(b',');
        int(&mut out, l.window.end.0);
        if l.committed {
            out.extend_from_slice(b",true");
        }
        out.push(b']');
    }
    out.push(b']');
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use leaseway_core::{ParticipantId, Time, Window};
    use rand::{Rng, SeedableRng};
    use std::sync::Arc;

    const KINDS: [ParticipantKind; 4] = [
        ParticipantKind::V2v,
        ParticipantKind::NonV2v,
        ParticipantKind::Pedestrian,
        ParticipantKind::Obstacle,
    ];
    const PHASES: [Phase; 3] = [Phase::Planning, Phase::Crossing, Phase::PostCrossing];

    fn text(rng: &mut impl Rng) -> String {
        // Plain ids mostly, and every character class the escaping distinguishes.
        let pool = [
            'a', 'Z', '0', '_', '#', '~', '"', '\\', '\n', '\t', '\u{1}', '\u{1f}', '\u{7f}', 'é',
            '€', '🚗', '\u{8}', '\u{c}', '\r', '/',
        ];
        (0..rng.gen_range(0..12))
            .map(|_| pool[rng.gen_range(0..pool.len())])
            .collect()
    }

    fn number(rng: &mut impl Rng) -> f64 {
        match rng.gen_range(0..8) {
            0 => f64::NAN,
            1 => f64::INFINITY * if rng.gen() { 1.0 } else { -1.0 },
            2 => -0.0,
            3 => rng.gen_range(-1e-7..1e-7),
            4 => rng.gen_range(-1e17..1e17),
            5 => rng.gen_range(-100.0..100.0_f64).round(),
            _ => rng.gen_range(-200.0..200.0),
        }
    }

    #[test]
    fn a_state_reads_back_within_half_a_millimetre() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        for _ in 0..3000 {
            let x: f64 = rng.gen_range(-500.0..500.0);
            let h: f64 = rng.gen_range(-4.0..4.0);
            let st = VehicleState {
                name: "c".into(),
                kind: ParticipantKind::V2v,
                location: [x, -x],
                speed: [x / 20.0, 0.0],
                heading: h,
                path: "p".into(),
                s: x.abs(),
                stage: Phase::Crossing,
                time: Time(0),
            };
            let back: VehicleState = serde_json::from_slice(&vehicle_state(&st)).unwrap();
            for (a, b) in [
                (back.location[0], x),
                (back.location[1], -x),
                (back.speed[0], x / 20.0),
                (back.s, x.abs()),
            ] {
                assert!((a - b).abs() <= 0.5e-3 + 1e-12, "{a} for {b}");
            }
            assert!((back.heading - h).abs() <= 0.5e-4 + 1e-12);
            // And no more digits than that: a position on a city map is at most
            // "-500.000" long.
            let text = String::from_utf8(vehicle_state(&st)).unwrap();
            assert!(text.len() < 150, "{text}");
        }
    }

    #[test]
    fn the_documents_are_the_bytes_serde_json_writes() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for i in 0..3000 {
            let st = VehicleState {
                name: text(&mut rng),
                kind: KINDS[i % 4],
                location: [number(&mut rng), number(&mut rng)],
                speed: [number(&mut rng), number(&mut rng)],
                heading: number(&mut rng),
                path: text(&mut rng),
                s: number(&mut rng),
                stage: PHASES[i % 3],
                time: Time(rng.gen_range(-1_000_000_000_000..1_000_000_000_000)),
            };
            let mm = |v: [f64; 2]| v.map(|x| rounded(x, MM));
            let as_sent = VehicleState {
                location: mm(st.location),
                speed: mm(st.speed),
                heading: rounded(st.heading, TENTH_MRAD),
                s: rounded(st.s, MM),
                ..st.clone()
            };
            assert_eq!(
                String::from_utf8(vehicle_state(&st)).unwrap(),
                serde_json::to_string(&as_sent).unwrap()
            );
            let o = SurroundingObject {
                kind: KINDS[(i / 4) % 4],
                location: st.location,
                speed: st.speed,
                time: Time(i64::MIN + i as i64),
            };
            let o_sent = SurroundingObject {
                location: mm(o.location),
                speed: mm(o.speed),
                ..o.clone()
            };
            assert_eq!(
                String::from_utf8(surrounding(&o)).unwrap(),
                serde_json::to_string(&o_sent).unwrap()
            );
            let leases: Vec<Lease> = (0..i % 4)
                .map(|k| Lease {
                    owner: ParticipantId::from(text(&mut rng)),
                    kind: KINDS[k],
                    window: Window::new(Time(k as i64 * 100 - 50), Time(rng.gen())),
                    committed: rng.gen(),
                })
                .collect();
            let doc = BlockDoc {
                leases: Arc::new(leases),
            };
            let bytes = block_doc(&doc.leases);
            assert_eq!(
                String::from_utf8(bytes.clone()).unwrap(),
                serde_json::to_string(&doc).unwrap()
            );
            assert_eq!(serde_json::from_slice::<BlockDoc>(&bytes).unwrap(), doc);
        }
    }
}
