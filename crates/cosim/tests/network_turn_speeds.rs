//! The city crossroads' turn speeds in the scheduler are SUMO's: each committed network's
//! junction lanes for right and left turns have exactly the top speed
//! `IntersectionSpec::city` gives those movements (regenerating the networks with other
//! turn speeds fails here, rather than letting turning cars overstay their windows).

use leaseway_core::{BlockLayout, IntersectionSpec};
use std::collections::BTreeMap;

fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let i = tag.find(&key)? + key.len();
    Some(&tag[i..i + tag[i..].find('"')?])
}

#[test]
fn every_city_network_caps_turns_at_the_schedulers_speeds() {
    let spec = IntersectionSpec::city(BlockLayout::Grid { n: 4 });
    let want = [
        ("r", spec.right_turn_speed.unwrap()),
        ("l", spec.left_turn_speed.unwrap()),
    ];
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sumo/city");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if !path.to_string_lossy().ends_with(".net.xml") {
            continue;
        }
        let xml = std::fs::read_to_string(&path).unwrap();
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
        checked += 1;
    }
    assert!(
        checked >= 4,
        "the four junction variants: {checked} checked"
    );
}
