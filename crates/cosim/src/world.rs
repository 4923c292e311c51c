//! What the co-simulation knows about each participant, and the footprint-overlap
//! collision check that runs beside SUMO's own.

use crate::scenario::{ObstacleSpec, VehicleKind};
use leaseway_core::{Approach, OrientedBox, ParticipantId, Time, Turn, Vec2};
use leaseway_sumo::frames::{dir_from_sumo_angle, Frames};
use leaseway_sumo::{PersonObs, VehicleObs};
use std::collections::BTreeSet;

/// Which simulator moves a vehicle. Recorded in one place ([`Tracked::owner`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Owner {
    /// SUMO's own models (non-V2V cars, and connected cars at SUMO-controlled junctions).
    Sumo,
    /// SUMO moves it at the speed leaseway's scheduler commands.
    LeasewaySpeed,
    /// A simulated QCar in rapier2d drives it; SUMO gets its pose each step.
    Qcar,
    /// A physical car (hardware in the loop): its agent drives it; SUMO gets its pose.
    Physical,
}

/// One vehicle the co-simulation has seen.
#[derive(Clone, Debug)]
pub struct Tracked {
    /// Its id as the scheduler knows it, made once: its leases and its every decision
    /// share the one name (see `ParticipantId`'s equality).
    pub pid: ParticipantId,
    /// Its kind (from its vType).
    pub kind: VehicleKind,
    /// Who moves it.
    pub owner: Owner,
    /// Its movement through the junction, from its route.
    pub movement: Option<(Approach, Turn)>,
    /// Its lease agent (a connected car with a movement through the junction).
    pub agent: Option<leaseway_agent::LeaseAgent>,
    /// When it entered its zone.
    pub entered: Option<Time>,
    /// When it left its zone.
    pub exited: Option<Time>,
    /// Its agent has cancelled its lease after crossing and handed the car back.
    pub released: bool,
    /// The last speed sent to SUMO (None: SUMO's own).
    pub last_speed: Option<f64>,
    /// The last speed mode sent (None: SUMO's default, never set).
    pub last_mode: Option<i32>,
    /// Time and arc length at the previous step (connected cars).
    pub prev: Option<(f64, f64)>,
    /// Speed at the previous step (connected cars), m/s in the intersection frame.
    pub prev_speed: Option<f64>,
    /// Its lane is kept from here on (a connected car near its zone: a lease is per lane).
    pub lane_kept: bool,
    /// What governs its speed since its agent's last command (connected cars).
    pub cause: crate::budget::DelayCause,
    /// Since when it has stood still in its zone (connected cars).
    pub standing_in_zone_since: Option<f64>,
    /// The movement its turn signals announced on its approach lane, kept through the box
    /// (non-V2V cars; see [`signalled`]).
    pub signalled: Option<Turn>,
}

impl Tracked {
    /// A vehicle seen for the first time.
    pub fn new(
        pid: ParticipantId,
        kind: VehicleKind,
        owner: Owner,
        movement: Option<(Approach, Turn)>,
        agent: Option<leaseway_agent::LeaseAgent>,
    ) -> Tracked {
        Tracked {
            pid,
            kind,
            owner,
            movement,
            agent,
            entered: None,
            exited: None,
            released: false,
            last_speed: None,
            last_mode: None,
            prev: None,
            prev_speed: None,
            cause: crate::budget::DelayCause::Approach,
            standing_in_zone_since: None,
            lane_kept: false,
            signalled: None,
        }
    }
}

/// The movement SUMO's signal bits announce for a car on its approach lane. SUMO lights a
/// turn's blinker from 7 s at the car's speed limit before the lane's end, and a blinker for
/// a lane change (`MSVehicle::setBlinkerInformation`); `within`: the car is near enough the
/// lane's end that a driver who will turn signals by now, so no blinker means straight on.
/// Both blinkers (hazard lights), or none before then, announce nothing.
pub fn signalled(bits: i32, within: bool) -> Option<Turn> {
    const RIGHT: i32 = 1;
    const LEFT: i32 = 2;
    match (bits & RIGHT != 0, bits & LEFT != 0) {
        (true, false) => Some(Turn::Right),
        (false, true) => Some(Turn::Left),
        (false, false) if within => Some(Turn::Straight),
        _ => None,
    }
}

/// How long before its lane's end, at its speed limit, SUMO's driver signals a turn, s.
pub const SIGNAL_LEAD_S: f64 = 7.0;

/// How near the junction's centre a car must be for [`signalled`]'s `within`, as a share
/// of [`SIGNAL_LEAD_S`] at its lane's speed limit: its lane ends before the centre, and a
/// driver whose speed factor is as low as this share signals from as near.
pub const SIGNALLING_SHARE: f64 = 0.6;

/// An object's footprint for the overlap check, in the intersection frame.
#[derive(Clone, Debug)]
pub struct Shape {
    /// Id (vehicle, person or obstacle).
    pub id: String,
    /// Footprint.
    pub obb: OrientedBox,
    /// Bounding radius around the centre.
    pub radius: f64,
    /// A pedestrian (pedestrians may overlap each other in SUMO's striping model).
    pub person: bool,
    /// A pedestrian on a walking area: the pavement at a corner of the crossroads.
    pub on_pavement: bool,
    /// A vehicle's centre line bent along the way it came, front bumper first, back to its
    /// length (see [`Trails`]); None until it has come that far, or for others.
    pub spine: Option<Vec<Vec2>>,
}

/// A vehicle's footprint: SUMO's position is the front bumper.
pub fn vehicle_shape(v: &VehicleObs, f: &Frames) -> Shape {
    let dir = dir_from_sumo_angle(v.angle);
    let front = f.net_to_ix(v.x, v.y);
    let (len, w) = (v.length / f.scale, v.width / f.scale);
    let obb = OrientedBox {
        center: front - dir * (0.5 * len),
        axis: dir,
        half_len: 0.5 * len,
        half_width: 0.5 * w,
    };
    Shape {
        id: v.id.clone(),
        radius: 0.5 * (len * len + w * w).sqrt(),
        obb,
        person: false,
        on_pavement: false,
        spine: None,
    }
}

/// A pedestrian's footprint (0.5 m square at city scale; SUMO's default person).
pub fn person_shape(p: &PersonObs, f: &Frames) -> Shape {
    let dir = dir_from_sumo_angle(p.angle);
    let h = 0.25 / f.scale;
    Shape {
        id: p.id.clone(),
        obb: OrientedBox {
            center: f.net_to_ix(p.x, p.y),
            axis: dir,
            half_len: h,
            half_width: h,
        },
        radius: h * 1.5,
        person: true,
        on_pavement: on_walking_area(&p.road),
        spine: None,
    }
}

/// Whether a SUMO edge id is a walking area (`:<junction>_w<n>`, the pavement where the
/// sidewalks and crossings of a corner meet).
pub fn on_walking_area(road: &str) -> bool {
    road.starts_with(':')
        && road.rsplit_once('_').is_some_and(|(_, n)| {
            n.len() > 1 && n.starts_with('w') && n[1..].bytes().all(|c| c.is_ascii_digit())
        })
}

/// An obstacle's footprint.
pub fn obstacle_shape(i: usize, o: &ObstacleSpec) -> Shape {
    let h = 0.5 * o.size;
    Shape {
        id: format!("obstacle{i}"),
        obb: OrientedBox {
            center: Vec2::new(o.x, o.y),
            axis: Vec2::new(1.0, 0.0),
            half_len: h,
            half_width: h,
        },
        radius: h * 1.5,
        person: false,
        on_pavement: false,
        spine: None,
    }
}

/// Unordered pairs whose footprints overlap.
pub fn overlapping_pairs(shapes: &[Shape]) -> Overlaps {
    let mut out = Overlaps::default();
    for (i, a) in shapes.iter().enumerate() {
        for b in &shapes[i + 1..] {
            if a.person && b.person {
                continue;
            }
            if (a.obb.center - b.obb.center).norm() > a.radius + b.radius {
                continue;
            }
            if a.obb.overlaps(&b.obb) {
                if kerb_contact(a, b) || kerb_contact(b, a) {
                    out.kerb.insert(pair(&a.id, &b.id));
                } else {
                    out.collisions.insert(pair(&a.id, &b.id));
                }
            }
        }
    }
    out
}

/// Overlapping footprints, by kind of contact.
#[derive(Debug, Default)]
pub struct Overlaps {
    /// Collisions.
    pub collisions: BTreeSet<(String, String)>,
    /// Kerb contacts: see [`kerb_contact`].
    pub kerb: BTreeSet<(String, String)>,
}

/// A pedestrian on the pavement of a corner whose footprint a vehicle's touches without
/// covering its centre. A turning car's footprint is a rectangle along the chord of its
/// curved lane, so it sweeps the first decimetres of road inside the curve; SUMO's walkers,
/// at the kerb edge of the walking area, have half their 0.5 m square there. SUMO's own
/// check reported none of these: they are kept apart from collisions (and listed in the
/// report); a walker on a crossing or with its centre under a car is a collision. "Under"
/// is judged on the car's body as SUMO has it, bent along its lane (its [`Shape::spine`]),
/// where the car has come that far: on a tight right turn the chord rectangle covers up
/// to 0.6 m of the corner that the car's body never reaches (city-60 seed 147, 403.6 s: a
/// walker's centre 0.07 m inside the rectangle, 0.34 m outside the bent body).
pub fn kerb_contact(walker: &Shape, vehicle: &Shape) -> bool {
    if !walker.on_pavement || vehicle.person {
        return false;
    }
    let c = walker.obb.center;
    let o = &vehicle.obb;
    let inside = match vehicle.spine.as_deref() {
        Some(sp) if sp.len() >= 2 => sp
            .windows(2)
            .any(|w| segment_distance(c, w[0], w[1]) <= o.half_width),
        _ => {
            let d = c - o.center;
            d.dot(o.axis).abs() <= o.half_len && d.dot(o.axis.perp()).abs() <= o.half_width
        }
    };
    !inside
}

/// Distance from `p` to the segment `a`-`b`.
fn segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    let ab = b - a;
    let l2 = ab.dot(ab);
    let u = if l2 > 0.0 {
        ((p - a).dot(ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * u)).norm()
}

/// Where each vehicle's front bumper has been, to bend its footprint along its lane as SUMO
/// does (SUMO moves a vehicle along its lane's centre line, so the trail is that line).
#[derive(Debug, Default)]
pub struct Trails {
    /// Per vehicle: the step it was last seen, and its trail, oldest first.
    fronts: std::collections::HashMap<String, (u64, Vec<Vec2>)>,
    step: u64,
}

impl Trails {
    /// Adds this step's front bumpers of the vehicles within `radius` of the crossroads'
    /// centre (grown by two of their lengths, so that a car has its trail when it gets
    /// there) and sets the spines of those within `radius` near a walker on the pavement
    /// (the only contacts a spine decides); forgets vehicles not seen this step. A jump
    /// longer than the car (a vehicle moved to x/y) starts afresh. Points are kept a
    /// fiftieth of the car's length apart (the newest is always the front), so that a car
    /// creeping in a queue does not pile up thousands.
    pub fn update(&mut self, shapes: &mut [Shape], radius: f64) {
        self.step += 1;
        // Only a vehicle that may touch a walker on the pavement needs its spine.
        let walkers: Vec<(Vec2, f64)> = shapes
            .iter()
            .filter(|s| s.on_pavement)
            .map(|s| (s.obb.center, s.radius))
            .collect();
        for s in shapes.iter_mut().filter(|s| !s.person) {
            let o = &s.obb;
            let len = 2.0 * o.half_len;
            let r = o.center.norm();
            if r > radius + 2.0 * len {
                continue;
            }
            let front = o.center + o.axis * o.half_len;
            // (Looked up first: `entry` would clone the id every step.)
            let tr = match self.fronts.get_mut(&s.id) {
                Some(e) => e,
                None => self.fronts.entry(s.id.clone()).or_default(),
            };
            tr.0 = self.step;
            let tr = &mut tr.1;
            if tr.last().is_some_and(|&last| (front - last).norm() > len) {
                tr.clear();
            }
            let n = tr.len();
            if n >= 2 && (front - tr[n - 2]).norm() < len / 50.0 {
                tr[n - 1] = front;
            } else if tr.last() != Some(&front) {
                tr.push(front);
            }
            let near_walker = walkers
                .iter()
                .any(|(c, wr)| (*c - o.center).norm() <= s.radius + wr);
            if r <= radius && near_walker {
                s.spine = spine(tr, len);
            }
        }
        let step = self.step;
        self.fronts.retain(|_, (seen, _)| *seen == step);
    }
}

/// The polyline from the newest point of `trail` back along it for `len`, or None if the
/// trail is shorter; the trail's points beyond that are dropped.
fn spine(trail: &mut Vec<Vec2>, len: f64) -> Option<Vec<Vec2>> {
    let mut out = vec![*trail.last()?];
    let mut left = len;
    for i in (0..trail.len() - 1).rev() {
        let (a, b) = (trail[i + 1], trail[i]);
        let d = (b - a).norm();
        if d >= left {
            out.push(a + (b - a) * (left / d));
            trail.drain(..i);
            return Some(out);
        }
        left -= d;
        out.push(b);
    }
    None
}

/// An unordered pair, smaller id first.
pub fn pair(a: &str, b: &str) -> (String, String) {
    if a <= b {
        (a.to_string(), b.to_string())
    } else {
        (b.to_string(), a.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn veh(id: &str, x: f64, y: f64, angle: f64) -> VehicleObs {
        VehicleObs {
            id: id.into(),
            vtype: "v2v".into(),
            x,
            y,
            angle,
            speed: 0.0,
            road: String::new(),
            lane: 0,
            signals: 0,
            length: 5.0,
            width: 1.8,
        }
    }

    #[test]
    fn crossing_cars_overlap_following_cars_do_not() {
        let f = Frames {
            net_offset: Vec2::new(0.0, 0.0),
            centre: Vec2::new(0.0, 0.0),
            scale: 1.0,
        };
        // a heading north with its front at (0, 2); b heading east through (0, 0).
        let shapes = vec![
            vehicle_shape(&veh("a", 0.0, 2.0, 0.0), &f),
            vehicle_shape(&veh("b", 2.0, 0.0, 90.0), &f),
            vehicle_shape(&veh("c", 0.0, -5.5, 0.0), &f),
        ];
        let p = overlapping_pairs(&shapes).collisions;
        assert!(p.contains(&pair("a", "b")), "{p:?}");
        assert!(!p.contains(&pair("a", "c")), "0.5 m gap behind a: {p:?}");
    }

    fn walker(id: &str, x: f64, y: f64, road: &str) -> PersonObs {
        PersonObs {
            id: id.into(),
            road: road.into(),
            x,
            y,
            angle: 90.0,
            speed: 1.3,
        }
    }

    #[test]
    fn a_walker_brushed_at_the_kerb_is_a_kerb_contact_one_under_a_car_a_collision() {
        let f = Frames {
            net_offset: Vec2::new(0.0, 0.0),
            centre: Vec2::new(0.0, 0.0),
            scale: 1.0,
        };
        // City-60 seed 15, 53.0 s: a right-turning car's body (front at (11.87, -4.80),
        // heading 10.5 degrees north of east) and a walker at the corner's kerb edge.
        let car = vehicle_shape(&veh("car", 11.87, -4.80, 79.5), &f);
        for (road, kerb) in [(":C_w2", true), (":C_c3", false), ("C2E_0", false)] {
            let w = person_shape(&walker("ped", 9.98, -6.36, road), &f);
            let o = overlapping_pairs(&[car.clone(), w]);
            let p = pair("car", "ped");
            assert_eq!(o.kerb.contains(&p), kerb, "{road}: {o:?}");
            assert_eq!(o.collisions.contains(&p), !kerb, "{road}: {o:?}");
        }
        // On the pavement but with its centre under the car: a collision.
        let under = person_shape(&walker("ped", 9.5, -5.4, ":C_w2"), &f);
        let o = overlapping_pairs(&[car, under]);
        assert!(
            o.collisions.contains(&pair("car", "ped")) && o.kerb.is_empty(),
            "{o:?}"
        );
        assert!(on_walking_area(":C_w12") && !on_walking_area(":C_12_0") && !on_walking_area("w2"));
    }

    #[test]
    fn a_turning_cars_body_is_bent_along_the_way_it_came() {
        let f = Frames {
            net_offset: Vec2::new(0.0, 0.0),
            centre: Vec2::new(0.0, 0.0),
            scale: 1.0,
        };
        // A right turn on a circle of 5 m round (5, 0), from heading north at the origin;
        // SUMO's angle is the chord's, from the back bumper to the front.
        let at = |th: f64| Vec2::new(5.0 - 5.0 * th.cos(), 5.0 * th.sin());
        let car_at = |th: f64| {
            let (front, back) = (at(th), at(th - 1.0));
            let d = front - back;
            vehicle_shape(
                &veh("car", front.x, front.y, d.x.atan2(d.y).to_degrees()),
                &f,
            )
        };
        // A walker on the corner's pavement 0.8 m inside the final chord, 1.4 m from the
        // bent body: within the rectangle.
        let (mid, c) = (car_at(1.3).obb.center, Vec2::new(5.0, 0.0));
        let inward = (c - mid) * (1.0 / (c - mid).norm());
        let w = mid + inward * 0.8;
        let corner = person_shape(&walker("ped", w.x, w.y, ":C_w2"), &f);
        let mut trails = Trails::default();
        let mut last = Vec::new();
        for i in 0..=26 {
            last = vec![car_at(0.05 * f64::from(i)), corner.clone()];
            trails.update(&mut last, 10.0);
        }
        let car = last[0].clone();
        let spine = car
            .spine
            .clone()
            .expect("the car has come 6.5 m, near a walker");
        assert!((spine[0] - at(1.3)).norm() < 1e-9, "{spine:?}");
        let arc: f64 = spine.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        assert!((arc - 5.0).abs() < 1e-9, "{arc}");
        assert!(
            (*spine.last().unwrap() - at(0.3)).norm() < 0.02,
            "{spine:?}"
        );
        // Without a walker on the pavement near it, no spine is needed (nor made).
        let mut alone = vec![car_at(1.3)];
        trails.update(&mut alone, 10.0);
        assert!(alone[0].spine.is_none());
        // A kerb contact once the car is bent (a collision while it has no spine, judged
        // on its rectangle as before).
        let p = pair("car", "ped");
        let o = overlapping_pairs(&[car.clone(), corner.clone()]);
        assert!(o.kerb.contains(&p) && o.collisions.is_empty(), "{o:?}");
        let mut straight = car.clone();
        straight.spine = None;
        let o = overlapping_pairs(&[straight, corner.clone()]);
        assert!(o.collisions.contains(&p), "{o:?}");
        // One 0.5 m inside the arc itself is under the car: a collision.
        let q = at(0.8) + (c - at(0.8)) * 0.1;
        let under = person_shape(&walker("ped", q.x, q.y, ":C_w2"), &f);
        let o = overlapping_pairs(&[car.clone(), under]);
        assert!(o.collisions.contains(&p) && o.kerb.is_empty(), "{o:?}");
        // A vehicle moved to x/y (a jump longer than itself) starts its trail afresh.
        let mut jumped = vec![car_at(1.3), corner.clone()];
        for s in &mut jumped {
            s.obb.center = s.obb.center + Vec2::new(6.0, 0.0);
        }
        trails.update(&mut jumped, 10.0);
        assert!(jumped[0].spine.is_none(), "{:?}", jumped[0].spine);
        // Far from the crossroads a vehicle has no trail kept (nor a spine).
        let mut far = vec![car_at(1.3)];
        far[0].obb.center = far[0].obb.center + Vec2::new(100.0, 0.0);
        trails.update(&mut far, 10.0);
        trails.update(&mut far, 10.0);
        assert!(far[0].spine.is_none() && trails.fronts.is_empty());
    }

    #[test]
    fn sumo_s_blinkers_announce_a_turn_and_none_near_the_junction_straight_on() {
        // SUMO's bits: 1 the right blinker, 2 the left, 8 the brake light.
        assert_eq!(signalled(1, false), Some(Turn::Right));
        assert_eq!(signalled(2 | 8, true), Some(Turn::Left));
        assert_eq!(signalled(8, true), Some(Turn::Straight));
        // Too far out for a turning driver to have signalled yet: nothing known.
        assert_eq!(signalled(0, false), None);
        // Hazard lights.
        assert_eq!(signalled(3, true), None);
    }
}
