//! SUMO's `tripinfo.xml`, read back for the report. SUMO is started with
//! `--tripinfo-output.write-unfinished` and `--tripinfo-output.write-undeparted`, so the
//! file holds every vehicle the demand generated up to the end of the run: those that
//! arrived, those still driving, and those still waiting to be inserted.

use crate::{FileError, Invalid};
use std::path::Path;

/// How a trip stood when the run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TripEnd {
    /// Reached the end of its route.
    Arrived,
    /// In the network when the run ended.
    Unfinished,
    /// Never inserted: SUMO had no room for it at its entry before the run ended.
    Undeparted,
}

/// One trip (a vehicle's or a person's).
#[derive(Clone, Debug, PartialEq)]
pub struct Trip {
    /// Vehicle or person id.
    pub id: String,
    /// vType (empty for persons).
    pub vtype: String,
    /// Depart time, s (-1 for an undeparted vehicle: it was due at the run's end less its
    /// `departDelay`).
    pub depart: f64,
    /// How the trip stood at the end.
    pub end: TripEnd,
    /// Arrival time, s (`None` unless arrived).
    pub arrival: Option<f64>,
    /// Time lost against free flow, s (vehicles: SUMO's `timeLoss`, up to the end for an
    /// unfinished trip; persons: `timeLoss` of their walks).
    pub time_loss: f64,
    /// Time waited for insertion, s (SUMO's `departDelay`).
    pub depart_delay: f64,
    /// How often the vehicle came to a stop (SUMO's `waitingCount`).
    pub stops: u32,
    /// Distance driven, m (SUMO's `routeLength`).
    pub route_length_m: f64,
    /// Fuel burnt, mg (the emissions device's `fuel_abs`; `None` without the device).
    pub fuel_mg: Option<f64>,
    /// True for a person.
    pub person: bool,
}

impl Trip {
    /// The delay this trip has been given in all: lost on the road and waited for
    /// insertion (what a driver stuck in a backlog loses too).
    pub fn delay_all(&self) -> f64 {
        self.time_loss + self.depart_delay
    }
}

/// Reads every trip (vehicles and persons).
pub fn read(file: &Path) -> Result<Vec<Trip>, FileError> {
    parse(&FileError::read(file)?).map_err(FileError::invalid(file))
}

/// Parses tripinfo XML.
pub fn parse(text: &str) -> Result<Vec<Trip>, Invalid> {
    let doc = roxmltree::Document::parse(text).map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    for n in doc.root_element().children().filter(|n| n.is_element()) {
        match n.tag_name().name() {
            "tripinfo" => out.push(vehicle_trip(&n)),
            "personinfo" => out.push(person_trip(&n)),
            _ => {}
        }
    }
    Ok(out)
}

fn num(n: &roxmltree::Node, a: &str) -> f64 {
    n.attribute(a)
        .and_then(|v| v.parse::<f64>().ok())
        .unwrap_or(0.0)
}

fn vehicle_trip(n: &roxmltree::Node) -> Trip {
    let (depart, arrival) = (num(n, "depart"), num(n, "arrival"));
    let end = if depart < 0.0 {
        TripEnd::Undeparted
    } else if arrival < 0.0 {
        TripEnd::Unfinished
    } else {
        TripEnd::Arrived
    };
    let fuel_mg = n
        .children()
        .find(|c| c.has_tag_name("emissions"))
        .map(|e| num(&e, "fuel_abs"));
    Trip {
        id: n.attribute("id").unwrap_or_default().into(),
        vtype: n.attribute("vType").unwrap_or_default().into(),
        depart,
        end,
        arrival: (end == TripEnd::Arrived).then_some(arrival),
        time_loss: num(n, "timeLoss"),
        depart_delay: num(n, "departDelay"),
        stops: num(n, "waitingCount") as u32,
        route_length_m: num(n, "routeLength"),
        fuel_mg,
        person: false,
    }
}

fn person_trip(n: &roxmltree::Node) -> Trip {
    let walks = || n.children().filter(|c| c.has_tag_name("walk"));
    let arrival = walks().map(|w| num(&w, "arrival")).fold(f64::MIN, f64::max);
    let arrived = walks().count() > 0 && walks().all(|w| num(&w, "arrival") >= 0.0);
    Trip {
        id: n.attribute("id").unwrap_or_default().into(),
        vtype: String::new(),
        depart: num(n, "depart"),
        end: if arrived {
            TripEnd::Arrived
        } else {
            TripEnd::Unfinished
        },
        arrival: arrived.then_some(arrival),
        time_loss: walks().map(|w| num(&w, "timeLoss")).sum(),
        depart_delay: num(n, "departDelay"),
        stops: 0,
        route_length_m: walks().map(|w| num(&w, "routeLength")).sum(),
        fuel_mg: None,
        person: true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrived_unfinished_and_undeparted_trips_are_told_apart() {
        let xml = r#"<tripinfos>
<tripinfo id="a" depart="0.00" departDelay="0.00" arrival="24.00" routeLength="307.70" waitingCount="2" timeLoss="1.23" vType="car"><emissions fuel_abs="14836.32"/></tripinfo>
<tripinfo id="b" depart="30.00" departDelay="15.50" arrival="-1.00" routeLength="139.90" waitingCount="1" timeLoss="18.19" vType="car" vaporized="end"/>
<tripinfo id="c" depart="-1" departDelay="30.00" arrival="-1.00" routeLength="0.00" waitingCount="0" timeLoss="0.00" vType="car" vaporized="end"/>
<personinfo id="p" depart="3.00"><walk arrival="-1" timeLoss="2.0" routeLength="10"/></personinfo>
</tripinfos>"#;
        let t = parse(xml).unwrap();
        let ends: Vec<TripEnd> = t.iter().map(|x| x.end).collect();
        assert_eq!(
            ends,
            [
                TripEnd::Arrived,
                TripEnd::Unfinished,
                TripEnd::Undeparted,
                TripEnd::Unfinished
            ]
        );
        assert_eq!(t[0].arrival, Some(24.0));
        assert_eq!(t[0].stops, 2);
        assert_eq!(t[0].fuel_mg, Some(14836.32));
        assert_eq!(t[1].arrival, None);
        assert!((t[1].delay_all() - 33.69).abs() < 1e-9);
        assert_eq!(t[2].delay_all(), 30.0);
        assert!(t[3].person && t[3].arrival.is_none());
    }
}
