//! The TraCI client against a real SUMO 1.28 from the project virtualenv, and the
//! committed networks against the core's geometry. Needs `scripts/setup.sh` (fails
//! loudly without SUMO).

use leaseway_core::{Approach, BlockLayout, Intersection, IntersectionSpec, Turn};
use leaseway_sumo::netfile::NetInfo;
use leaseway_sumo::{find_sumo_home, Speed, SumoBackend, SumoLaunch};
use std::path::PathBuf;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn routes(dir: &std::path::Path) -> PathBuf {
    let f = dir.join("routes.rou.xml");
    std::fs::write(
        &f,
        r#"<routes>
  <vType id="car" length="4.25" width="1.92" maxSpeed="3" accel="5" decel="6" sigma="0" tau="1"/>
  <route id="sn" edges="S2C C2N"/>
  <route id="we" edges="W2C C2E"/>
  <vehicle id="a" type="car" route="sn" depart="0" departSpeed="3"/>
  <vehicle id="b" type="car" route="we" depart="0" departSpeed="3"/>
</routes>"#,
    )
    .unwrap();
    f
}

#[test]
fn traci_steps_reads_commands_and_sees_the_collision() {
    let dir = std::env::temp_dir().join(format!("leaseway-traci-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let home = find_sumo_home().expect("SUMO from the project venv (run scripts/setup.sh)");
    let launch = SumoLaunch {
        net: repo().join("sumo/lab/leaseway.net.xml"),
        routes: vec![routes(&dir)],
        step_s: 0.1,
        seed: 1,
        end_s: 60.0,
        out_dir: dir.clone(),
    };
    let mut sumo = launch.start_traci(&home).expect("sumo starts");
    let t = sumo.step().unwrap();
    assert!((t - 0.1).abs() < 1e-9, "{t}");
    let v = sumo.vehicles().unwrap();
    assert_eq!(
        v.iter().map(|v| v.id.as_str()).collect::<Vec<_>>(),
        ["a", "b"]
    );
    assert_eq!(v[0].road, "S2C");
    assert!((v[0].length - 4.25).abs() < 1e-9 && (v[0].width - 1.92).abs() < 1e-9);
    assert_eq!(sumo.route("a").unwrap(), ["S2C", "C2N"]);
    // Both ignore the junction: they meet in the box and SUMO reports it.
    for id in ["a", "b"] {
        sumo.set_speed_mode(id, leaseway_sumo::SPEED_MODE_IGNORE_JUNCTION)
            .unwrap();
        sumo.set_speed(id, Speed::Set(3.0)).unwrap();
    }
    let mut seen = Vec::new();
    for _ in 0..200 {
        sumo.step().unwrap();
        seen.extend(sumo.collisions().unwrap());
        if sumo.min_expected().unwrap() == 0 {
            break;
        }
    }
    assert!(
        !seen.is_empty(),
        "two cars driving through each other must collide"
    );
    // Setters travel with the next request; an error names the command that failed.
    sumo.set_speed("nobody", Speed::Set(1.0)).unwrap();
    let err = sumo.step().unwrap_err().to_string();
    assert!(err.contains("setSpeed(nobody)"), "{err}");
    sumo.close().unwrap();
    assert!(dir.join("tripinfo.xml").is_file());
    let trips = leaseway_sumo::tripinfo::read(&dir.join("tripinfo.xml")).unwrap();
    assert_eq!(trips.len(), 2);
}

#[test]
fn committed_networks_match_the_core_geometry() {
    for (scale, spec, factor) in [
        ("lab", IntersectionSpec::lab(BlockLayout::Single), 10.0),
        ("city", IntersectionSpec::city(BlockLayout::Single), 1.0),
    ] {
        for variant in [
            "leaseway",
            "priority",
            "traffic_light",
            "actuated",
            "allway_stop",
        ] {
            let f = repo().join(format!("sumo/{scale}/{variant}.net.xml"));
            let net = NetInfo::read(&f, "C").unwrap();
            let want = match variant {
                "leaseway" => "priority",
                "actuated" => "traffic_light",
                v => v,
            };
            assert_eq!(net.junction_type, want, "{}", f.display());
            assert_eq!(net.incoming_from(Approach::South), "S2C");
            assert_eq!(net.outgoing_to(Approach::West), "C2W");
            // The approaches' speed limit, which SUMO's drivers signal their turns by.
            let limit = if scale == "lab" { 3.0 } else { 13.89 };
            assert_eq!(net.edge_speed.get("S2C"), Some(&limit), "{}", f.display());
            let text = std::fs::read_to_string(&f).unwrap();
            if want == "traffic_light" {
                // The program netconvert generates, with an all-red clearance after each yellow.
                let kind = if variant == "actuated" {
                    "actuated"
                } else {
                    "static"
                };
                assert!(
                    text.contains(&format!("type=\"{kind}\"")),
                    "{}",
                    f.display()
                );
                assert!(
                    text.contains("duration=\"2\"  state=\"rrrrrrrrrrrr"),
                    "no all-red phase in {}",
                    f.display()
                );
            }
            // The kerb lane of the south approach ends at the stop line where the core's path enters.
            let ix = Intersection::build(spec.clone()).unwrap();
            let p = ix.find_path(Approach::South, 0, Turn::Straight).unwrap();
            let kerb_x = p.line.points()[0].x * factor;
            let stop_y = -(spec.half()
                + if spec.crosswalks {
                    spec.crosswalk_width
                } else {
                    0.0
                })
                * factor;
            let needle = format!("{:.2},{:.2}\"", kerb_x, stop_y);
            assert!(
                text.lines()
                    .any(|l| l.contains("<lane id=\"S2C_") && l.contains(&needle)),
                "{}: no S2C lane ending at {needle}",
                f.display()
            );
        }
    }
}

#[test]
fn a_broken_network_names_the_file_and_the_problem() {
    let dir = std::env::temp_dir();
    let f = dir.join(format!("leaseway-bad-{}.net.xml", std::process::id()));
    std::fs::write(
        &f,
        "<net><location netOffset=\"0,0\"/><junction id=\"X\" x=\"0\" y=\"0\"/></net>",
    )
    .unwrap();
    let e = NetInfo::read(&f, "C").unwrap_err().to_string();
    assert!(
        e.contains(&f.display().to_string()) && e.contains("no junction \"C\""),
        "{e}"
    );
    std::fs::write(&f, "<net><location").unwrap();
    let e = NetInfo::read(&f, "C").unwrap_err().to_string();
    assert!(e.contains("not valid XML"), "{e}");
    let _ = std::fs::remove_file(&f);
}
