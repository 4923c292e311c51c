//! What the co-simulation knows about each participant, and the footprint-overlap
//! collision check that runs beside SUMO's own.

use crate::scenario::{ObstacleSpec, VehicleKind};
use leaseway_core::{Approach, OrientedBox, PathId, Time, Turn, Vec2};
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
    /// Its kind (from its vType).
    pub kind: VehicleKind,
    /// Who moves it.
    pub owner: Owner,
    /// Its movement through the junction, from its route.
    pub movement: Option<(Approach, Turn)>,
    /// The core path it follows (connected cars, once on the approach).
    pub path: Option<PathId>,
    /// When it entered its zone.
    pub entered: Option<Time>,
    /// When it left its zone.
    pub exited: Option<Time>,
    /// Its agent has cancelled its lease after crossing and handed the car back.
    pub released: bool,
    /// The last speed sent to SUMO (None: SUMO's own).
    pub last_speed: Option<f64>,
    /// The last speed mode sent.
    pub last_mode: i32,
    /// Time and arc length at the previous step (connected cars).
    pub prev: Option<(f64, f64)>,
    /// Speed at the previous step (connected cars), m/s in the intersection frame.
    pub prev_speed: Option<f64>,
    /// Its lane is kept from here on (a connected car near its zone: a lease is per lane).
    pub lane_kept: bool,
}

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
/// covering its centre. A turning car's body is a rectangle along the chord of its curved
/// lane, so it sweeps the first decimetres of road inside the curve; SUMO's walkers, at the
/// kerb edge of the walking area, have half their 0.5 m square there. Every footprint
/// contact with a pedestrian over seeds 1-96 of city-60 was of this kind, and SUMO's own
/// check reported none of them: they are kept apart from collisions (and listed in the
/// report), a walker on a crossing or with its centre under a car is a collision.
pub fn kerb_contact(walker: &Shape, vehicle: &Shape) -> bool {
    if !walker.on_pavement || vehicle.person {
        return false;
    }
    let o = &vehicle.obb;
    let d = walker.obb.center - o.center;
    let inside = d.dot(o.axis).abs() <= o.half_len && d.dot(o.axis.perp()).abs() <= o.half_width;
    !inside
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
}
