//! How much of its demand a run served, from SUMO's trips: every generated vehicle
//! counts, arrived or not, so a junction that leaves part of its demand queued is not
//! credited with the delay of the vehicles it let through.

use crate::report::DemandReport;
use leaseway_sumo::tripinfo::{Trip, TripEnd};

/// The demand report of a run that ended at `end_s` (simulated seconds).
pub fn demand_report(trips: &[Trip], end_s: f64) -> DemandReport {
    let veh: Vec<&Trip> = trips.iter().filter(|t| !t.person).collect();
    let count = |e: TripEnd| veh.iter().filter(|t| t.end == e).count();
    let arrived: Vec<&Trip> = veh
        .iter()
        .copied()
        .filter(|t| t.end == TripEnd::Arrived)
        .collect();
    let mean = |xs: &mut dyn Iterator<Item = f64>, n: usize| {
        if n == 0 {
            0.0
        } else {
            xs.sum::<f64>() / n as f64
        }
    };
    let km: f64 = arrived.iter().map(|t| t.route_length_m).sum::<f64>() / 1000.0;
    let fuel: Option<f64> = arrived.iter().map(|t| t.fuel_mg).sum();
    DemandReport {
        generated: veh.len(),
        inserted: veh.len() - count(TripEnd::Undeparted),
        arrived: arrived.len(),
        unfinished: count(TripEnd::Unfinished),
        undeparted: count(TripEnd::Undeparted),
        mean_delay_all_s: mean(&mut veh.iter().map(|t| t.delay_all()), veh.len()),
        stops_per_vehicle: mean(
            &mut arrived.iter().map(|t| f64::from(t.stops)),
            arrived.len(),
        ),
        fuel_g_per_km: fuel.filter(|_| km > 0.0).map(|mg| mg / 1000.0 / km),
        longest_without_arrival_s: longest_without_arrival(&veh, end_s),
    }
}

/// The longest stretch of time in which some vehicle was in the network (or due in it)
/// and none arrived. Trips sorted by when they end (the run's end for those that did
/// not); a stretch between two arrivals counts from the later of the first arrival and
/// the earliest due time among the vehicles still to end.
fn longest_without_arrival(veh: &[&Trip], end_s: f64) -> f64 {
    let mut ends: Vec<(f64, f64)> = veh
        .iter()
        .map(|t| {
            let due = match t.end {
                TripEnd::Undeparted => end_s - t.depart_delay,
                _ => t.depart,
            };
            (t.arrival.unwrap_or(end_s), due)
        })
        .collect();
    ends.sort_by(|a, b| a.0.total_cmp(&b.0));
    // The earliest due time among trips ending at or after each one.
    let mut earliest_due = vec![f64::INFINITY; ends.len() + 1];
    for i in (0..ends.len()).rev() {
        earliest_due[i] = earliest_due[i + 1].min(ends[i].1);
    }
    let mut longest = 0.0f64;
    let mut last_arrival = f64::NEG_INFINITY;
    for (i, (end, _)) in ends.iter().enumerate() {
        let from = last_arrival.max(earliest_due[i]);
        longest = longest.max(end - from);
        if *end < end_s {
            last_arrival = *end;
        }
    }
    longest
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trip(depart: f64, end: TripEnd, arrival: Option<f64>, loss: f64, wait: f64) -> Trip {
        Trip {
            id: String::new(),
            vtype: "v2v".into(),
            depart,
            end,
            arrival,
            time_loss: loss,
            depart_delay: wait,
            stops: 1,
            route_length_m: 250.0,
            fuel_mg: Some(12_500.0),
            person: false,
        }
    }

    #[test]
    fn every_generated_vehicle_counts() {
        let trips = [
            trip(0.0, TripEnd::Arrived, Some(20.0), 2.0, 0.0),
            trip(5.0, TripEnd::Arrived, Some(30.0), 4.0, 0.0),
            trip(40.0, TripEnd::Unfinished, None, 50.0, 10.0),
            trip(-1.0, TripEnd::Undeparted, None, 0.0, 30.0),
        ];
        let r = demand_report(&trips, 100.0);
        assert_eq!(
            (
                r.generated,
                r.inserted,
                r.arrived,
                r.unfinished,
                r.undeparted
            ),
            (4, 3, 2, 1, 1)
        );
        assert!((r.mean_delay_all_s - 96.0 / 4.0).abs() < 1e-9);
        assert_eq!(r.stops_per_vehicle, 1.0);
        assert!((r.fuel_g_per_km.unwrap() - 50.0).abs() < 1e-9);
        // Nothing arrived after 30 s while a vehicle was in the network from 40 s: 60 s.
        assert!((r.longest_without_arrival_s - 60.0).abs() < 1e-9, "{r:?}");
    }

    #[test]
    fn an_empty_network_is_no_standstill() {
        let trips = [
            trip(0.0, TripEnd::Arrived, Some(20.0), 2.0, 0.0),
            trip(90.0, TripEnd::Arrived, Some(110.0), 2.0, 0.0),
        ];
        let r = demand_report(&trips, 600.0);
        assert!((r.longest_without_arrival_s - 20.0).abs() < 1e-9, "{r:?}");
        assert_eq!(r.undeparted, 0);
    }
}
