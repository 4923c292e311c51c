//! Dead-reckoned publishing of states and surrounding objects, as a V2V beacon does it:
//! a value is sent again only when a reader dead-reckoning the last one sent (its
//! position plus its velocity times the time since) would be further off than a
//! tolerance, when what it is changes (a car's stage or path), or when a heartbeat has
//! passed. Readers already dead-reckon (the co-simulation's bridge, the referee), so they
//! see every car within the tolerance while the store carries a fraction of the bytes.
//! Pure: what was sent and what is now in; whether to send out.

use leaseway_core::{Dur, ParticipantKind, Phase, Time, Vec2};

/// When to send again.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Beacon {
    /// Largest dead-reckoning error let stand, metres.
    pub tolerance_m: f64,
    /// Longest time between two sends of one value.
    pub heartbeat: Dur,
}

/// What was last sent for one key.
#[derive(Clone, Debug, PartialEq)]
pub struct Sent {
    /// Position.
    pub pos: Vec2,
    /// Velocity.
    pub vel: Vec2,
    /// When it was measured.
    pub time: Time,
    /// What it is, beyond where: a change is always sent.
    pub what: What,
}

/// What a sent value is, beyond where it is.
#[derive(Clone, Debug, PartialEq)]
pub enum What {
    /// A car's state: its kind, stage and path.
    Car {
        /// Its kind.
        kind: ParticipantKind,
        /// Its stage.
        stage: Phase,
        /// Its path.
        path: String,
    },
    /// An object a car perceives, of this kind.
    Object(ParticipantKind),
}

impl Beacon {
    /// A tolerance of 2 cm on the lab mat, scaled by `k` (intersection metres per mat
    /// metre: 20 cm at a city crossroads, a tenth of a lane), and a heartbeat of a second.
    pub fn at_scale(k: f64) -> Beacon {
        Beacon {
            tolerance_m: 0.02 * k,
            heartbeat: Dur::ms(1000),
        }
    }

    /// Whether `now` is to be sent, the last send being `last`.
    pub fn due(&self, last: Option<&Sent>, now: &Sent) -> bool {
        let Some(last) = last else { return true };
        if last.what != now.what || now.time < last.time {
            return true;
        }
        let dt = Dur(now.time.0 - last.time.0);
        if dt >= self.heartbeat {
            return true;
        }
        let reckoned = last.pos + last.vel * dt.secs();
        (reckoned - now.pos).norm() > self.tolerance_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sent(x: f64, v: f64, ms: i64, stage: &str) -> Sent {
        Sent {
            pos: Vec2::new(x, 0.0),
            vel: Vec2::new(v, 0.0),
            time: Time(ms),
            what: What::Car {
                kind: ParticipantKind::V2v,
                stage: if stage == "planning" {
                    Phase::Planning
                } else {
                    Phase::Crossing
                },
                path: "s0-straight".into(),
            },
        }
    }

    #[test]
    fn a_car_at_constant_speed_is_sent_once_a_heartbeat_and_a_change_at_once() {
        let b = Beacon::at_scale(10.0);
        let first = sent(0.0, 10.0, 0, "planning");
        assert!(b.due(None, &first));
        // Where dead reckoning puts it: not sent, until the heartbeat.
        assert!(!b.due(Some(&first), &sent(5.0, 10.0, 500, "planning")));
        assert!(!b.due(Some(&first), &sent(9.9, 10.0, 990, "planning")));
        assert!(b.due(Some(&first), &sent(10.0, 10.0, 1000, "planning")));
        // Braking: off the reckoning by more than 20 cm.
        assert!(b.due(Some(&first), &sent(4.7, 8.0, 500, "planning")));
        assert!(!b.due(Some(&first), &sent(4.85, 9.0, 500, "planning")));
        // A new stage, or an older measurement (a restarted writer), is sent.
        assert!(b.due(Some(&first), &sent(5.0, 10.0, 500, "crossing")));
        assert!(b.due(Some(&sent(5.0, 10.0, 500, "planning")), &first));
    }
}
