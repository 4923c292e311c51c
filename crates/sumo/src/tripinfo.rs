//! SUMO's `tripinfo.xml`, read back for the report.

use crate::{FileError, Invalid};
use std::path::Path;

/// One finished trip.
#[derive(Clone, Debug, PartialEq)]
pub struct Trip {
    /// Vehicle or person id.
    pub id: String,
    /// vType (empty for persons).
    pub vtype: String,
    /// Depart time, s.
    pub depart: f64,
    /// Arrival time, s.
    pub arrival: f64,
    /// Time lost against free flow, s (vehicles: SUMO's `timeLoss`; persons: `timeLoss` of their walks).
    pub time_loss: f64,
    /// True for a person.
    pub person: bool,
}

/// Reads every finished trip (vehicles and persons).
pub fn read(file: &Path) -> Result<Vec<Trip>, FileError> {
    parse(&FileError::read(file)?).map_err(FileError::invalid(file))
}

/// Parses tripinfo XML.
pub fn parse(text: &str) -> Result<Vec<Trip>, Invalid> {
    let doc = roxmltree::Document::parse(text).map_err(|e| e.to_string())?;
    let num = |n: &roxmltree::Node, a: &str| {
        n.attribute(a)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    let mut out = Vec::new();
    for n in doc.root_element().children().filter(|n| n.is_element()) {
        match n.tag_name().name() {
            "tripinfo" => out.push(Trip {
                id: n.attribute("id").unwrap_or_default().into(),
                vtype: n.attribute("vType").unwrap_or_default().into(),
                depart: num(&n, "depart"),
                arrival: num(&n, "arrival"),
                time_loss: num(&n, "timeLoss"),
                person: false,
            }),
            "personinfo" => {
                let loss = n
                    .children()
                    .filter(|c| c.has_tag_name("walk"))
                    .map(|w| num(&w, "timeLoss"))
                    .sum();
                let arrival = n
                    .children()
                    .filter(|c| c.has_tag_name("walk"))
                    .map(|w| num(&w, "arrival"))
                    .fold(0.0, f64::max);
                out.push(Trip {
                    id: n.attribute("id").unwrap_or_default().into(),
                    vtype: String::new(),
                    depart: num(&n, "depart"),
                    arrival,
                    time_loss: loss,
                    person: true,
                });
            }
            _ => {}
        }
    }
    Ok(out)
}
