//! The city crossroads' turn speeds in the scheduler are SUMO's: each committed network's
//! junction lanes for right and left turns have exactly the top speed
//! `IntersectionSpec::city` gives those movements (regenerating the networks with other
//! turn speeds fails here, rather than letting turning cars overstay their windows), and
//! the scheduler's paths through the junction are the lanes SUMO drives its cars along.

use leaseway_core::{
    Approach, BlockLayout, Intersection, IntersectionSpec, Polyline, Turn, TurnShape, Vec2,
};
use std::collections::BTreeMap;

fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let i = tag.find(&key)? + key.len();
    Some(&tag[i..i + tag[i..].find('"')?])
}

/// Every committed city network (the four junction variants): its path and its text.
fn city_networks() -> Vec<(std::path::PathBuf, String)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sumo/city");
    let nets: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(".net.xml"))
        .map(|p| {
            let xml = std::fs::read_to_string(&p).unwrap();
            (p, xml)
        })
        .collect();
    assert!(
        nets.len() >= 4,
        "the four junction variants: {} found",
        nets.len()
    );
    nets
}

#[test]
fn every_city_network_caps_turns_at_the_schedulers_speeds() {
    let spec = IntersectionSpec::city(BlockLayout::Grid { n: 4 });
    let want = [
        ("r", spec.right_turn_speed.unwrap()),
        ("l", spec.left_turn_speed.unwrap()),
    ];
    for (path, xml) in city_networks() {
        let tags: Vec<&str> = xml.split('<').collect();
        let speeds: BTreeMap<&str, f64> = tags
            .iter()
            .filter(|t| t.starts_with("lane "))
            .filter_map(|t| Some((attr(t, "id")?, attr(t, "speed")?.parse().ok()?)))
            .collect();
        for (d, v) in want {
            let vias: Vec<&str> = tags
                .iter()
                .filter(|t| t.starts_with("connection ") && attr(t, "dir") == Some(d))
                .filter_map(|t| attr(t, "via"))
                .collect();
            assert!(!vias.is_empty(), "{}: no {d} turns", path.display());
            for via in vias {
                let got = speeds
                    .get(via)
                    .copied()
                    .unwrap_or_else(|| panic!("{}: no lane {via}", path.display()));
                assert!(
                    (got - v).abs() < 1e-9,
                    "{}: turn {d} via {via} at {got} m/s, the scheduler plans {v}",
                    path.display()
                );
            }
        }
    }
}

/// The points of a SUMO `shape` attribute.
fn shape(s: &str) -> Vec<Vec2> {
    s.split(' ')
        .map(|xy| {
            let (x, y) = xy.split_once(',').unwrap();
            Vec2::new(x.parse().unwrap(), y.parse().unwrap())
        })
        .collect()
}

#[test]
fn every_city_networks_junction_lanes_are_the_schedulers_paths() {
    // A car's place on its path is its SUMO position projected onto the path: where the
    // two part (quarter-circle turns are up to 1.3 m off SUMO's lanes), its blocks are not
    // the ones it crosses. The paths non-V2V cars are judged on at city scale (SUMO's
    // drivers) are SUMO's junction lanes: each vehicle movement's junction lane and the
    // path agree, both ways, within 5 cm. So are the connected cars' with `TurnShape::Sumo`.
    let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 })).unwrap();
    let sumo_shaped = Intersection::build(IntersectionSpec {
        turn_shape: TurnShape::Sumo,
        ..IntersectionSpec::city(BlockLayout::Grid { n: 4 })
    })
    .unwrap();
    assert_eq!(sumo_shaped.paths, ix.non_v2v_paths);
    assert_ne!(
        ix.paths, ix.non_v2v_paths,
        "connected cars keep the quarter circles"
    );
    for (path, xml) in city_networks() {
        let tags: Vec<&str> = xml.split('<').collect();
        let shapes: BTreeMap<&str, &str> = tags
            .iter()
            .filter(|t| t.starts_with("lane "))
            .filter_map(|t| Some((attr(t, "id")?, attr(t, "shape")?)))
            .collect();
        let mut movements = 0;
        for t in tags.iter().filter(|t| t.starts_with("connection ")) {
            let (Some(from), Some(lane), Some(d), Some(via)) = (
                attr(t, "from"),
                attr(t, "fromLane"),
                attr(t, "dir"),
                attr(t, "via"),
            ) else {
                continue;
            };
            let a = match from {
                "S2C" => Approach::South,
                "N2C" => Approach::North,
                "E2C" => Approach::East,
                "W2C" => Approach::West,
                _ => continue,
            };
            let turn = match d {
                "s" => Turn::Straight,
                "l" => Turn::Left,
                "r" => Turn::Right,
                _ => continue,
            };
            // SUMO's lane 0 is the pavement; its lane 1 is the kerb lane, the scheduler's 0.
            let lane: u16 = lane.parse::<u16>().unwrap() - 1;
            let ours = &ix
                .non_v2v_paths
                .iter()
                .find(|p| p.from == a && p.lane == lane && p.turn == turn)
                .unwrap_or_else(|| panic!("{}: no path for {from} lane {lane} {d}", path.display()))
                .line;
            // The movement's junction lanes: at a traffic light a turn is split where it
            // waits (an internal junction), the next part the connection from the first.
            let mut pts = shape(shapes[via]);
            let mut cur = via;
            while let Some(next) = tags.iter().find_map(|t| {
                let (edge, idx) = cur.rsplit_once('_')?;
                (t.starts_with("connection ")
                    && attr(t, "from") == Some(edge)
                    && attr(t, "fromLane") == Some(idx))
                .then(|| attr(t, "via"))
                .flatten()
            }) {
                pts.extend(shape(shapes[next]));
                cur = next;
            }
            let sumo = Polyline::new(pts);
            let junction = 10.4 + 1e-9;
            for p in sumo.points() {
                let (_, off) = ours.project(*p);
                assert!(
                    off < 0.05,
                    "{}: {via} at {p:?} is {off:.2} m off the path",
                    path.display()
                );
            }
            for p in ours
                .points()
                .iter()
                .filter(|p| p.x.abs() <= junction && p.y.abs() <= junction)
            {
                let (_, off) = sumo.project(*p);
                assert!(
                    off < 0.05,
                    "{}: the path at {p:?} is {off:.2} m off {via}",
                    path.display()
                );
            }
            movements += 1;
        }
        assert_eq!(
            movements,
            12 + 4,
            "{}: every vehicle movement",
            path.display()
        );
    }
}
