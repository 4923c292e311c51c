//! What leaseway reads from a SUMO network: its offset, the junction, and which edges
//! approach and leave it from which side.

use crate::frames::Frames;
use leaseway_core::{Approach, Turn, Vec2};
use std::collections::BTreeMap;
use std::path::Path;

/// Facts about one crossroads network.
#[derive(Clone, Debug, PartialEq)]
pub struct NetInfo {
    /// netconvert's offset.
    pub net_offset: Vec2,
    /// The junction's centre, source coordinates.
    pub centre: Vec2,
    /// Edges into the junction, by the side they come from.
    pub incoming: BTreeMap<String, Approach>,
    /// Edges out of the junction, by the side they lead to.
    pub outgoing: BTreeMap<String, Approach>,
    /// The junction's type (`priority`, `traffic_light`, `allway_stop`, ...).
    pub junction_type: String,
    /// Length of each normal edge (its first lane), metres.
    pub edge_length: BTreeMap<String, f64>,
    /// Speed limit of each normal edge (its fastest lane), m/s.
    pub edge_speed: BTreeMap<String, f64>,
}

/// Why a network could not be used.
pub type NetError = crate::FileError;

impl NetInfo {
    /// Reads `file`, taking `junction` as the crossroads.
    pub fn read(file: &Path, junction: &str) -> Result<NetInfo, NetError> {
        NetInfo::parse(&NetError::read(file)?, junction).map_err(NetError::invalid(file))
    }

    /// Parses network XML.
    pub fn parse(text: &str, junction: &str) -> Result<NetInfo, crate::Invalid> {
        let doc = roxmltree::Document::parse(text).map_err(|e| format!("not valid XML: {e}"))?;
        let root = doc.root_element();
        if root.tag_name().name() != "net" {
            return Err(format!(
                "root element is <{}>, not <net>: not a SUMO network",
                root.tag_name().name()
            )
            .into());
        }
        let num = |n: &roxmltree::Node, a: &str| -> Result<f64, String> {
            let v = n.attribute(a).ok_or_else(|| {
                format!(
                    "<{}> at byte {} has no {a}",
                    n.tag_name().name(),
                    n.range().start
                )
            })?;
            v.parse()
                .map_err(|_| format!("<{}> {a}=\"{v}\" is not a number", n.tag_name().name()))
        };
        let loc = root
            .children()
            .find(|n| n.has_tag_name("location"))
            .ok_or("no <location> element")?;
        let off = loc
            .attribute("netOffset")
            .ok_or("<location> has no netOffset")?;
        let (ox, oy) = off
            .split_once(',')
            .ok_or_else(|| format!("netOffset \"{off}\" is not x,y"))?;
        let parse = |s: &str| {
            s.trim()
                .parse::<f64>()
                .map_err(|_| format!("netOffset \"{off}\" is not x,y"))
        };
        let net_offset = Vec2::new(parse(ox)?, parse(oy)?);
        let mut nodes = BTreeMap::new();
        let mut jtype = None;
        for j in root.children().filter(|n| n.has_tag_name("junction")) {
            let id = j.attribute("id").unwrap_or_default();
            if id.starts_with(':') {
                continue;
            }
            let p = Vec2::new(num(&j, "x")?, num(&j, "y")?) - net_offset;
            if id == junction {
                jtype = Some(j.attribute("type").unwrap_or("unknown").to_string());
            }
            nodes.insert(id.to_string(), p);
        }
        let junction_type =
            jtype.ok_or_else(|| format!("no junction \"{junction}\" in the network"))?;
        let centre = nodes[junction];
        let side = |p: Vec2| -> Approach {
            let d = p - centre;
            if d.y.abs() >= d.x.abs() {
                if d.y < 0.0 {
                    Approach::South
                } else {
                    Approach::North
                }
            } else if d.x > 0.0 {
                Approach::East
            } else {
                Approach::West
            }
        };
        let (mut incoming, mut outgoing, mut edge_length, mut edge_speed) = (
            BTreeMap::new(),
            BTreeMap::new(),
            BTreeMap::new(),
            BTreeMap::new(),
        );
        for e in root.children().filter(|n| n.has_tag_name("edge")) {
            if e.attribute("function").is_some() {
                continue; // internal edges, crossings, walking areas
            }
            let (id, from, to) = (
                e.attribute("id").unwrap_or_default(),
                e.attribute("from").unwrap_or_default(),
                e.attribute("to").unwrap_or_default(),
            );
            if let Some(lane) = e.children().find(|n| n.has_tag_name("lane")) {
                edge_length.insert(id.to_string(), num(&lane, "length")?);
            }
            // (netconvert writes every lane's speed; a network without any has none here.)
            for lane in e.children().filter(|n| n.has_tag_name("lane")) {
                if lane.attribute("speed").is_some() {
                    let v = num(&lane, "speed")?;
                    let fastest = edge_speed.entry(id.to_string()).or_insert(v);
                    *fastest = v.max(*fastest);
                }
            }
            if to == junction {
                let p = nodes
                    .get(from)
                    .ok_or_else(|| format!("edge {id} starts at unknown node {from}"))?;
                incoming.insert(id.to_string(), side(*p));
            } else if from == junction {
                let p = nodes
                    .get(to)
                    .ok_or_else(|| format!("edge {id} ends at unknown node {to}"))?;
                outgoing.insert(id.to_string(), side(*p));
            }
        }
        if incoming.len() != 4 || outgoing.len() != 4 {
            return Err(format!("junction {junction} has {} incoming and {} outgoing edges; leaseway needs a four-arm crossroads", incoming.len(), outgoing.len()).into());
        }
        Ok(NetInfo {
            net_offset,
            centre,
            incoming,
            outgoing,
            junction_type,
            edge_length,
            edge_speed,
        })
    }

    /// Frames for this network at `scale` network metres per intersection metre.
    pub fn frames(&self, scale: f64) -> Frames {
        Frames {
            net_offset: self.net_offset,
            centre: self.centre,
            scale,
        }
    }

    /// The incoming edge from side `a`.
    pub fn incoming_from(&self, a: Approach) -> &str {
        self.incoming
            .iter()
            .find(|(_, &s)| s == a)
            .map(|(e, _)| e.as_str())
            .expect("four arms, checked on parse")
    }

    /// The outgoing edge towards side `a`.
    pub fn outgoing_to(&self, a: Approach) -> &str {
        self.outgoing
            .iter()
            .find(|(_, &s)| s == a)
            .map(|(e, _)| e.as_str())
            .expect("four arms, checked on parse")
    }

    /// The movement of a route through the junction: where it comes from and what it does.
    pub fn movement(&self, route: &[String]) -> Option<(Approach, Turn)> {
        let i = route.iter().position(|e| self.incoming.contains_key(e))?;
        let from = self.incoming[&route[i]];
        let to = *self.outgoing.get(route.get(i + 1)?)?;
        Some((from, turn_between(from, to)))
    }
}

/// The turn from approach side `from` to exit side `to` (right-hand traffic).
pub fn turn_between(from: Approach, to: Approach) -> Turn {
    let ix = |a: Approach| {
        Approach::ALL
            .iter()
            .position(|&x| x == a)
            .expect("one of four")
    };
    match (ix(to) + 4 - ix(from)) % 4 {
        1 => Turn::Right,
        2 => Turn::Straight,
        3 => Turn::Left,
        _ => Turn::Straight, // a U-turn: not generated (--no-turnarounds)
    }
}

/// The exit side of a movement.
pub fn exit_side(from: Approach, turn: Turn) -> Approach {
    let i = Approach::ALL
        .iter()
        .position(|&x| x == from)
        .expect("one of four");
    let d = match turn {
        Turn::Right => 1,
        Turn::Left => 3,
        _ => 2,
    };
    Approach::ALL[(i + d) % 4]
}
