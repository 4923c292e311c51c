//! Where the connected cars' delay goes. Each step, a connected car's time lost against
//! free flow (`dt * (1 - v / v_max)`, as SUMO's `timeLoss` counts it) is put to what
//! governed its speed then: the command its agent last gave it, and why.

use leaseway_core::{Phase, Reason};
use serde::Serialize;

/// What governed a connected car's speed in a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DelayCause {
    /// Before its apply distance, driven by SUMO's car following.
    Approach,
    /// Within its apply distance, queued behind another car in its lane and without a
    /// lease: the car ahead holds none it may follow (a non-V2V driver), or platoons are
    /// off and it applies only once first in its lane.
    Queued,
    /// First in its lane without a usable lease: stopping or standing at its line.
    NoLease,
    /// Following its lease before the zone: slowed to reach its slot, or speeding up
    /// again after a stop.
    Timing,
    /// In its zone, held for a priority participant or a committed car.
    Preempted,
    /// In its zone, following its lease.
    Crossing,
    /// Through and handed back to SUMO.
    After,
}

impl DelayCause {
    /// From an agent's command that took no lease step: `queued`, it follows the car ahead
    /// in its lane.
    pub fn of_speed_command(command: &leaseway_agent::SpeedCommand, queued: bool) -> DelayCause {
        match command {
            leaseway_agent::SpeedCommand::Released => DelayCause::After,
            _ if queued => DelayCause::Queued,
            _ => DelayCause::Approach,
        }
    }

    /// From the scheduler's command for the car.
    pub fn of_command(reason: Reason, phase: Phase) -> DelayCause {
        match (reason, phase) {
            (Reason::WaitAtEdge, _) => DelayCause::NoLease,
            (Reason::Queued, _) => DelayCause::Queued,
            (Reason::Preempted, _) => DelayCause::Preempted,
            (_, Phase::PostCrossing) => DelayCause::After,
            (_, Phase::Crossing) => DelayCause::Crossing,
            (_, Phase::Planning) => DelayCause::Timing,
        }
    }
}

/// The connected cars' time lost, by cause, summed over a run.
#[derive(Clone, Copy, Debug, Default)]
pub struct DelayBudget {
    lost: [f64; 7],
    /// The longest any connected car has stood still in its zone without a break, s.
    longest_standing_in_zone_s: f64,
}

impl DelayBudget {
    /// One car's step of `dt` s at `speed` with `v_max` its free-flow speed.
    pub fn add(&mut self, cause: DelayCause, speed: f64, v_max: f64, dt: f64) {
        if v_max > 0.0 {
            self.lost[cause as usize] += dt * (1.0 - (speed / v_max).clamp(0.0, 1.0));
        }
    }

    /// A connected car has stood still in its zone for `stood_s` so far.
    pub fn standing_in_zone(&mut self, stood_s: f64) {
        self.longest_standing_in_zone_s = self.longest_standing_in_zone_s.max(stood_s);
    }

    /// The means per connected car.
    pub fn report(&self, cars: usize) -> DelayBudgetReport {
        let per = |c: DelayCause| self.lost[c as usize] / cars.max(1) as f64;
        DelayBudgetReport {
            cars,
            approach_s: per(DelayCause::Approach),
            queued_s: per(DelayCause::Queued),
            no_lease_s: per(DelayCause::NoLease),
            timing_s: per(DelayCause::Timing),
            preempted_s: per(DelayCause::Preempted),
            crossing_s: per(DelayCause::Crossing),
            after_s: per(DelayCause::After),
            total_s: self.lost.iter().sum::<f64>() / cars.max(1) as f64,
            longest_standing_in_zone_s: self.longest_standing_in_zone_s,
        }
    }
}

/// Where a connected car's delay went, s per connected car (see [`DelayCause`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct DelayBudgetReport {
    /// Connected cars counted.
    pub cars: usize,
    /// Before the apply distance (SUMO's car following).
    pub approach_s: f64,
    /// Queued behind another car in its lane within the apply distance.
    pub queued_s: f64,
    /// First in its lane with no usable lease.
    pub no_lease_s: f64,
    /// Timing its arrival to its lease, or speeding up again after a stop.
    pub timing_s: f64,
    /// In the zone, held for a priority participant or a committed car.
    pub preempted_s: f64,
    /// In the zone, following its lease.
    pub crossing_s: f64,
    /// Handed back to SUMO after the zone.
    pub after_s: f64,
    /// All of it.
    pub total_s: f64,
    /// The longest any connected car stood still in its zone without a break, s (cars
    /// holding each other in the box stand to the end of the run).
    pub longest_standing_in_zone_s: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_lost_goes_to_its_cause() {
        let mut b = DelayBudget::default();
        b.add(DelayCause::NoLease, 0.0, 10.0, 2.0);
        b.add(DelayCause::Timing, 5.0, 10.0, 2.0);
        b.add(DelayCause::Crossing, 12.0, 10.0, 1.0);
        let r = b.report(2);
        assert_eq!((r.no_lease_s, r.timing_s, r.crossing_s), (1.0, 0.5, 0.0));
        assert_eq!(r.total_s, 1.5);
        assert_eq!(
            DelayCause::of_command(Reason::FollowLease, Phase::Planning),
            DelayCause::Timing
        );
        assert_eq!(
            DelayCause::of_command(Reason::Cruise, Phase::PostCrossing),
            DelayCause::After
        );
    }
}
