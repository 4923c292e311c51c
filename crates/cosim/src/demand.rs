//! The demand file SUMO loads: vTypes for connected, non-V2V and blind cars and for
//! pedestrians, one route per movement, explicit vehicles and seeded random flows.
//! Written by leaseway for every run, so the same scenario and seed give the same file.

use crate::scenario::{FlowSpec, Junction, Scale, Scenario, VehicleKind};
pub use crate::spec::{side, turn};
use leaseway_core::{Approach, Turn};
use leaseway_sumo::netfile::{exit_side, NetInfo};
use rand::{Rng, SeedableRng};
use std::fmt::Write;

/// The vType id of a kind (the co-simulation tells kinds apart by it).
pub fn vtype_of(k: VehicleKind) -> &'static str {
    match k {
        VehicleKind::V2v => "v2v",
        VehicleKind::NonV2v => "non-v2v",
        VehicleKind::Blind => "blind",
    }
}

/// The kind of a vType id.
pub fn kind_of_vtype(t: &str) -> Option<VehicleKind> {
    match t {
        "v2v" => Some(VehicleKind::V2v),
        "non-v2v" => Some(VehicleKind::NonV2v),
        "blind" => Some(VehicleKind::Blind),
        _ => None,
    }
}

fn name(a: Approach) -> &'static str {
    match a {
        Approach::South => "s",
        Approach::East => "e",
        Approach::North => "n",
        Approach::West => "w",
    }
}

fn turn_name(t: Turn) -> &'static str {
    match t {
        Turn::Left => "left",
        Turn::Right => "right",
        _ => "straight",
    }
}

struct Veh {
    id: String,
    kind: VehicleKind,
    from: Approach,
    turn: Turn,
    depart: f64,
    pos: f64,
    speed: Option<f64>,
    lane: u16,
}

/// One line of the demand, with the departure and id it is sorted by.
type Entry = (f64, String, String);

type Rng8 = rand_chacha::ChaCha8Rng;

/// Writes the routes XML for `sc` on `net`.
pub fn routes_xml(sc: &Scenario, net: &NetInfo, junction: Junction) -> String {
    let lanes: u16 = if sc.scale == Scale::City { 2 } else { 1 };
    let sidewalk: u16 = if sc.scale == Scale::City { 1 } else { 0 };
    // One generator for everything, drawn from in this order: the listed vehicles' lanes,
    // each approach's flow, each crossing's walkers.
    let mut rng = Rng8::seed_from_u64(sc.seed);
    let mut vehs = listed_vehicles(sc, lanes, &mut rng);
    let mut entries = Vec::new();
    if let Some(f) = &sc.demand.flows {
        let end = f
            .end_s
            .unwrap_or((sc.duration_s - 60.0).max(sc.duration_s * 0.5));
        vehs.extend(flow_vehicles(f, end, lanes, &mut rng));
        if f.pedestrians_per_h_per_crossing > 0.0 {
            entries = pedestrians(f, end, net, &mut rng);
        }
    }
    let mut x = String::from(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<!-- Written by leaseway for scenario ",
    );
    let _ = writeln!(x, "{} (seed {}). -->\n<routes>", sc.name, sc.seed);
    vtypes(&mut x, sc, junction);
    routes(&mut x, net);
    // Persons and vehicles go into one list sorted by departure (SUMO reads ahead only so far).
    entries.extend(vehs.iter().map(|v| vehicle_entry(v, sidewalk)));
    entries.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    for (_, _, line) in entries {
        x.push_str(&line);
    }
    x.push_str("</routes>\n");
    x
}

/// The lane (0 = rightmost) a car making turn `t` departs on, of `lanes`.
fn lane_for(lanes: u16, t: Turn, rng: &mut Rng8) -> u16 {
    match (lanes, t) {
        (1, _) => 0,
        (_, Turn::Right) => 0,
        (n, Turn::Left) => n - 1,
        (n, _) => rng.gen_range(0..n),
    }
}

/// The scenario's `[[demand.vehicle]]`s.
fn listed_vehicles(sc: &Scenario, lanes: u16, rng: &mut Rng8) -> Vec<Veh> {
    sc.demand
        .vehicle
        .iter()
        .map(|v| {
            let t = turn(&v.turn).expect("checked on load");
            let lane = v.lane.unwrap_or_else(|| lane_for(lanes, t, rng));
            Veh {
                id: v.id.clone(),
                kind: v.kind,
                from: side(&v.from).expect("checked"),
                turn: t,
                depart: v.depart_s,
                pos: v.depart_pos_m,
                speed: v.depart_speed,
                lane,
            }
        })
        .collect()
}

/// A Poisson stream at `rate` per second until `end`: `each(n, t, rng)` for its `n`th
/// arrival, at `t` seconds.
fn poisson(rate: f64, end: f64, rng: &mut Rng8, mut each: impl FnMut(usize, f64, &mut Rng8)) {
    let mut t = 0.0;
    for n in 0.. {
        t += -(1.0 - rng.gen::<f64>()).ln() / rate;
        if t > end {
            break;
        }
        each(n, t, rng);
    }
}

/// The flows' vehicles until `end`: Poisson arrivals on each approach, each connected with
/// the flows' penetration, its turn drawn by the turn shares.
fn flow_vehicles(f: &FlowSpec, end: f64, lanes: u16, rng: &mut Rng8) -> Vec<Veh> {
    let rate = f.veh_per_h_per_approach / 3600.0;
    let mut vehs = Vec::new();
    if rate <= 0.0 {
        return vehs;
    }
    let total: f64 = f.turn_shares.iter().sum();
    for a in Approach::ALL {
        poisson(rate, end, rng, |n, t, rng| {
            let kind = if rng.gen::<f64>() < f.penetration {
                VehicleKind::V2v
            } else {
                f.non_v2v_behaviour
            };
            let u = rng.gen::<f64>() * total;
            let tr = if u < f.turn_shares[0] {
                Turn::Straight
            } else if u < f.turn_shares[0] + f.turn_shares[1] {
                Turn::Left
            } else {
                Turn::Right
            };
            vehs.push(Veh {
                id: format!("{}.{}{n}", vtype_of(kind), name(a)),
                kind,
                from: a,
                turn: tr,
                depart: (t * 10.0).round() / 10.0,
                pos: 0.0,
                speed: None,
                lane: lane_for(lanes, tr, rng),
            });
        });
    }
    vehs
}

/// The flows' walkers until `end`: Poisson arrivals at each arm's crossing, each walking
/// across it one way or the other, between the sidewalks of the arm's two edges 10 m from
/// the corner.
fn pedestrians(f: &FlowSpec, end: f64, net: &NetInfo, rng: &mut Rng8) -> Vec<Entry> {
    let rate = f.pedestrians_per_h_per_crossing / 3600.0;
    let mut entries = Vec::new();
    for a in Approach::ALL {
        poisson(rate, end, rng, |n, t, rng| {
            let (inc, out) = (net.incoming_from(a), net.outgoing_to(a));
            let near_end = net.edge_length.get(inc).copied().unwrap_or(20.0) - 10.0;
            let walk = if rng.gen::<bool>() {
                format!("<walk from=\"{inc}\" to=\"{out}\" departPos=\"{near_end:.1}\" arrivalPos=\"10\"/>")
            } else {
                format!("<walk from=\"{out}\" to=\"{inc}\" departPos=\"10\" arrivalPos=\"{near_end:.1}\"/>")
            };
            let (depart, id) = ((t * 10.0).round() / 10.0, format!("ped.{}{n}", name(a)));
            let line = format!(
                "  <person id=\"{id}\" type=\"ped\" depart=\"{depart:.1}\">{walk}</person>\n"
            );
            entries.push((depart, id, line));
        });
    }
    entries
}

/// The yielding drivers' impatience and how far into the junction they move up when they
/// must wait (jmAdvance), as vType attributes: the scenario's, else the scale's default
/// (none: SUMO's own).
fn driver_attrs(sc: &Scenario, impatience: Option<f64>, advance: Option<f64>) -> String {
    let imp = sc.demand.non_v2v_impatience.or(impatience);
    let adv = sc.demand.non_v2v_advance.or(advance);
    imp.map(|i| format!(" impatience=\"{i}\""))
        .unwrap_or_default()
        + &adv
            .map(|a| format!(" jmAdvance=\"{a}\""))
            .unwrap_or_default()
}

/// The vTypes: connected, non-V2V and blind cars of the scale, a physical car's mirror
/// where the scenario has one, pedestrians.
fn vtypes(x: &mut String, sc: &Scenario, junction: Junction) {
    // tau >= the step, or SUMO reports false collisions.
    let tau = sc.step_s.max(1.0);
    match sc.scale {
        Scale::Lab => lab_vtypes(x, sc, tau),
        Scale::City => city_vtypes(x, sc, junction, tau),
    }
    if !sc.physical.is_empty() {
        // A physical QCar's mirror (at scale 10 in both networks), moved by the bridge.
        let _ = writeln!(x, "  <vType id=\"physical\" length=\"4.25\" width=\"1.92\" minGap=\"1.0\" maxSpeed=\"13.89\" accel=\"5.0\" decel=\"6.0\" emergencyDecel=\"20.0\" sigma=\"0\" tau=\"{tau}\" color=\"0,1,0\"/>");
    }
    let _ = writeln!(x, "  <vType id=\"ped\" vClass=\"pedestrian\"/>");
}

fn lab_vtypes(x: &mut String, sc: &Scenario, tau: f64) {
    // The QCar at scale 10: 0.425 x 0.192 m, 0.3 m/s, 0.5 / 0.6 m/s^2.
    let qcar = "length=\"4.25\" width=\"1.92\" minGap=\"1.0\" maxSpeed=\"3.0\" accel=\"5.0\" decel=\"6.0\" emergencyDecel=\"20.0\" speedFactor=\"1\" speedDev=\"0\" sigma=\"0\"";
    let _ = writeln!(
        x,
        "  <vType id=\"v2v\" {qcar} tau=\"{tau}\" color=\"0,0.4,1\"/>"
    );
    // SUMO's own impatience (0) and advance unless the scenario sets them.
    let imp = driver_attrs(sc, None, None);
    let _ = writeln!(
        x,
        "  <vType id=\"non-v2v\" {qcar} tau=\"{tau}\"{imp} color=\"1,0.6,0\"/>"
    );
    let _ = writeln!(x, "  <vType id=\"blind\" {qcar} tau=\"{tau}\" color=\"1,0,0\" jmIgnoreFoeProb=\"1\" jmIgnoreFoeSpeed=\"100\" jmIgnoreJunctionFoeProb=\"1\"/>");
}

fn city_vtypes(x: &mut String, sc: &Scenario, junction: Junction, tau: f64) {
    let car = "length=\"5.0\" width=\"1.8\" minGap=\"2.5\" maxSpeed=\"13.89\" accel=\"2.6\" decel=\"4.5\" emergencyDecel=\"9.0\"";
    // At SUMO's own junctions SUMO drives the connected cars too, and one that must
    // wait does so at its stop line, as the yielding drivers below do (moved up
    // into the box, a left-turner waiting there for the oncoming cars stood in
    // their lane and SUMO drove them into it). Under leaseway they ignore SUMO's
    // right of way, and the vType is left as it was.
    let wait = if junction == Junction::Leaseway {
        ""
    } else {
        " jmAdvance=\"0\""
    };
    let _ = writeln!(x, "  <vType id=\"v2v\" {car} speedFactor=\"1\" speedDev=\"0\" sigma=\"0\" tau=\"{tau}\"{wait} color=\"0,0.4,1\"/>");
    // impatience (default 1): a driver waiting at the line goes when a car with right
    // of way stands still there (a connected car waiting for its lease), as people
    // do; at 0 it waits, and both wait for each other until the lease table gives
    // the car the blocks (a standing driver does not hold them).
    // jmAdvance 0: a driver that must wait does so at its stop line. (Moved up into
    // the box, it stood with its nose at the body of the connected car crossing in
    // front of it, and SUMO, which keeps no time gap behind a crossing car there,
    // let it pull away 0.1-0.2 s before the car's tail had passed: city-60 seeds 6,
    // 8, 154. Over seeds 1-192, 5 pairs with connected cars instead of 9.)
    let imp = driver_attrs(sc, Some(1.0), Some(0.0));
    let _ = writeln!(
        x,
        "  <vType id=\"non-v2v\" {car} sigma=\"0.5\" tau=\"{tau}\"{imp} color=\"1,0.6,0\"/>"
    );
    let _ = writeln!(x, "  <vType id=\"blind\" {car} sigma=\"0.5\" tau=\"{tau}\" color=\"1,0,0\" jmIgnoreFoeProb=\"1\" jmIgnoreFoeSpeed=\"100\" jmIgnoreJunctionFoeProb=\"1\"/>");
}

/// One route per approach and movement, `{approach}-{movement}` (`s-left`).
fn routes(x: &mut String, net: &NetInfo) {
    for a in Approach::ALL {
        for t in [Turn::Straight, Turn::Left, Turn::Right] {
            let _ = writeln!(
                x,
                "  <route id=\"{}-{}\" edges=\"{} {}\"/>",
                name(a),
                turn_name(t),
                net.incoming_from(a),
                net.outgoing_to(exit_side(a, t))
            );
        }
    }
}

fn vehicle_entry(v: &Veh, sidewalk: u16) -> Entry {
    let speed = v.speed.map_or("max".to_string(), |s| format!("{s}"));
    let line = format!(
        "  <vehicle id=\"{}\" type=\"{}\" route=\"{}-{}\" depart=\"{:.1}\" departLane=\"{}\" departPos=\"{}\" departSpeed=\"{speed}\"/>\n",
        v.id,
        vtype_of(v.kind),
        name(v.from),
        turn_name(v.turn),
        v.depart,
        v.lane + sidewalk,
        v.pos
    );
    (v.depart, v.id.clone(), line)
}
