//! Frame transforms, all in one place:
//! - SUMO network coordinates: metres, shifted by the network offset netconvert applied;
//!   a vehicle's position is its front bumper; angles are degrees clockwise from north.
//! - leaseway's intersection frame: the core's frame (`leaseway_core::Intersection`),
//!   centre of the box at the origin, x east, y north, the participant's reference point.
//!
//! Lab networks are the QCar mat at scale 10 (as Quanser's virtual QCar). A physical
//! car's mat frame is `leaseway_agent::matframe`.

use leaseway_core::Vec2;

/// The transforms for one network.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frames {
    /// netconvert's `netOffset`: network = source + offset.
    pub net_offset: Vec2,
    /// The junction's centre in source coordinates (before the offset).
    pub centre: Vec2,
    /// Network metres per intersection-frame metre (10 for the lab, 1 for the city).
    pub scale: f64,
}

/// A heading as a unit vector from SUMO's angle.
pub fn dir_from_sumo_angle(deg: f64) -> Vec2 {
    let r = deg.to_radians();
    Vec2::new(r.sin(), r.cos())
}

/// SUMO's angle from a heading.
pub fn sumo_angle_from_dir(d: Vec2) -> f64 {
    let a = d.x.atan2(d.y).to_degrees();
    if a < 0.0 {
        a + 360.0
    } else {
        a
    }
}

impl Frames {
    /// Network point -> intersection frame point.
    pub fn net_to_ix(&self, x: f64, y: f64) -> Vec2 {
        Vec2::new(
            (x - self.net_offset.x - self.centre.x) / self.scale,
            (y - self.net_offset.y - self.centre.y) / self.scale,
        )
    }

    /// Intersection frame point -> network point.
    pub fn ix_to_net(&self, p: Vec2) -> (f64, f64) {
        (
            p.x * self.scale + self.centre.x + self.net_offset.x,
            p.y * self.scale + self.centre.y + self.net_offset.y,
        )
    }

    /// A SUMO vehicle's front bumper and angle -> its reference point and heading in the
    /// intersection frame, for a footprint whose head (reference point to front) is
    /// `head` intersection-frame metres.
    pub fn vehicle_to_ix(&self, x: f64, y: f64, angle: f64, head: f64) -> (Vec2, Vec2) {
        let dir = dir_from_sumo_angle(angle);
        (self.net_to_ix(x, y) - dir * head, dir)
    }

    /// The inverse of [`Frames::vehicle_to_ix`]: where SUMO wants the front bumper.
    pub fn ix_to_vehicle(&self, reference: Vec2, dir: Vec2, head: f64) -> (f64, f64, f64) {
        let (x, y) = self.ix_to_net(reference + dir * head);
        (x, y, sumo_angle_from_dir(dir))
    }

    /// Speed in the network (m/s) -> intersection frame (m/s).
    pub fn speed_to_ix(&self, v: f64) -> f64 {
        v / self.scale
    }

    /// Speed in the intersection frame -> network.
    pub fn speed_to_net(&self, v: f64) -> f64 {
        v * self.scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Vec2, b: Vec2) -> bool {
        (a - b).norm() < 1e-9
    }

    #[test]
    fn angles_round_trip_and_point_the_right_way() {
        assert!(close(dir_from_sumo_angle(0.0), Vec2::new(0.0, 1.0)));
        assert!(close(dir_from_sumo_angle(90.0), Vec2::new(1.0, 0.0)));
        for a in [0.0, 10.0, 90.0, 181.0, 270.0, 359.0] {
            assert!(
                (sumo_angle_from_dir(dir_from_sumo_angle(a)) - a).abs() < 1e-9,
                "{a}"
            );
        }
    }

    #[test]
    fn offset_and_scale_are_applied_and_inverted() {
        let f = Frames {
            net_offset: Vec2::new(200.0, 150.0),
            centre: Vec2::new(10.0, -5.0),
            scale: 10.0,
        };
        let p = f.net_to_ix(200.0 + 10.0 + 2.0, 150.0 - 5.0 - 40.0);
        assert!(close(p, Vec2::new(0.2, -4.0)), "{p:?}");
        let (x, y) = f.ix_to_net(p);
        assert!((x - 212.0).abs() < 1e-9 && (y - 105.0).abs() < 1e-9);
    }

    #[test]
    fn front_bumper_becomes_reference_point() {
        // Lab: a QCar heading north with its bumper at the box edge; reference 0.23 m behind.
        let f = Frames {
            net_offset: Vec2::new(0.0, 0.0),
            centre: Vec2::new(0.0, 0.0),
            scale: 10.0,
        };
        let (r, d) = f.vehicle_to_ix(2.0, -4.0, 0.0, 0.23);
        assert!(close(r, Vec2::new(0.2, -0.63)), "{r:?}");
        let (x, y, a) = f.ix_to_vehicle(r, d, 0.23);
        assert!((x - 2.0).abs() < 1e-9 && (y + 4.0).abs() < 1e-9 && a.abs() < 1e-9);
        assert!((f.speed_to_ix(3.0) - 0.3).abs() < 1e-12);
    }
}
