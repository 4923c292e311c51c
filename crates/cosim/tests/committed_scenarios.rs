//! Every committed scenario loads and passes its checks, and every physical car's
//! `[physical.frame]` puts the mat lane its emulator starts on (scripts/hil-demo.sh:
//! the lanes 0.2 m right of the mat's centre lines) onto the centre of the SUMO lane the
//! scenario gives the car, heading the approach's way. A frame that put the car on the
//! other lane would have its agent lease one lane's blocks while its mirror drives the other.

use leaseway_core::{BlockLayout, IntersectionSpec, Vec2};
use leaseway_cosim::scenario::{Junction, Scale, Scenario};

/// The direction a car from `side` drives in, towards the box.
fn heading_of(side: &str) -> Vec2 {
    match side {
        "south" => Vec2::new(0.0, 1.0),
        "north" => Vec2::new(0.0, -1.0),
        "west" => Vec2::new(1.0, 0.0),
        "east" => Vec2::new(-1.0, 0.0),
        other => panic!("unknown side {other}"),
    }
}

#[test]
fn every_scenario_loads_and_every_physical_car_sits_on_its_lane() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let (mut loaded, mut cars) = (0, 0);
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
        loaded += 1;
        let spec = match s.scale {
            Scale::City => IntersectionSpec::city(BlockLayout::Grid { n: 4 }),
            Scale::Lab => IntersectionSpec::lab(BlockLayout::Single),
        };
        for p in &s.physical {
            let Some(frame) = &p.frame else { continue };
            let d = heading_of(&p.from);
            let right = Vec2::new(d.y, -d.x);
            // 1 m before the box on the mat, on the lane right of the centre line.
            let c = frame.centre;
            let mat = [
                c[0] + 0.2 * right.x - 1.0 * d.x,
                c[1] + 0.2 * right.y - 1.0 * d.y,
            ];
            let ix = frame.to_ix(mat);
            let lane_x = spec.lane_width * (spec.lanes - p.lane) as f64 - 0.5 * spec.lane_width;
            let lateral = ix.x * right.x + ix.y * right.y;
            assert!(
                (lateral - lane_x).abs() < 1e-6,
                "{}: {} from {}: its mat lane maps {lateral:.3} m right of the centre line, its SUMO lane {} is at {lane_x:.3}",
                path.display(),
                p.id,
                p.from,
                p.lane
            );
            let h = frame.vec_to_ix([d.x, d.y]);
            assert!(
                (h.x * d.x + h.y * d.y) > 0.999 * frame.scale,
                "{}: {}: the frame turns the car off its approach's heading",
                path.display(),
                p.id
            );
            cars += 1;
        }
    }
    assert!(
        loaded >= 10,
        "only {loaded} scenarios found in {}",
        dir.display()
    );
    assert!(cars >= 5, "only {cars} physical cars with frames checked");
}

/// `demand.non_v2v_impatience` and `demand.non_v2v_advance` reach the yielding drivers'
/// vType SUMO loads, and only theirs (connected cars follow their leases; blind drivers
/// ignore right of way anyway).
#[test]
fn the_drivers_impatience_is_the_scenarios() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let routes = |s: &Scenario| {
        let v = &s.variants(None)[0];
        let net = leaseway_sumo::netfile::NetInfo::read(&s.network(v.junction), "C").unwrap();
        leaseway_cosim::demand::routes_xml(s, &net, v.junction)
    };
    let mut s = Scenario::load(&dir.join("city-60.toml")).unwrap();
    let vtype = |xml: &str, id: &str| {
        let at = xml.find(&format!("<vType id=\"{id}\"")).unwrap();
        xml[at..at + xml[at..].find("/>").unwrap()].to_string()
    };
    let xml = routes(&s);
    assert!(vtype(&xml, "non-v2v").contains("impatience=\"1\""), "{xml}");
    // City drivers that must wait do so at their line by default.
    assert!(vtype(&xml, "non-v2v").contains("jmAdvance=\"0\""), "{xml}");
    s.demand.non_v2v_impatience = Some(0.25);
    s.demand.non_v2v_advance = Some(1.5);
    let xml = routes(&s);
    assert!(
        vtype(&xml, "non-v2v").contains("impatience=\"0.25\""),
        "{xml}"
    );
    assert!(
        vtype(&xml, "non-v2v").contains("jmAdvance=\"1.5\""),
        "{xml}"
    );
    for other in ["v2v", "blind"] {
        assert!(!vtype(&xml, other).contains("jmAdvance"), "{xml}");
    }
    assert!(!vtype(&xml, "v2v").contains("impatience"), "{xml}");
    // At SUMO's own junctions SUMO drives the connected cars, and they wait at their line.
    let mut sumos = Scenario::load(&dir.join("city-60.toml")).unwrap();
    for j in [Junction::AllwayStop, Junction::TrafficLight] {
        sumos.at_junction(j).unwrap();
        let xml = routes(&sumos);
        assert!(vtype(&xml, "v2v").contains("jmAdvance=\"0\""), "{xml}");
    }
    // At lab scale SUMO's own unless set.
    let mut lab = Scenario::load(&dir.join("paper-3-non-v2v.toml")).unwrap();
    let xml = routes(&lab);
    assert!(!vtype(&xml, "non-v2v").contains("impatience"), "{xml}");
    assert!(!vtype(&xml, "non-v2v").contains("jmAdvance"), "{xml}");
    lab.demand.non_v2v_impatience = Some(0.5);
    let xml = routes(&lab);
    assert!(
        vtype(&xml, "non-v2v").contains("impatience=\"0.5\""),
        "{xml}"
    );
}
