//! libsumo (Python), libsumo (C++) and TraCI are the same SUMO behind the same trait:
//! driving each with the same commands must give identical vehicles, persons and collisions
//! at every step. One test per binary: libsumo is a process-wide singleton (the Python and
//! the C++ one each; that both live in one process, one after the other, is tested too).

use leaseway_libsumo::{LibsumoBackend, LibsumoCppBackend};
use leaseway_sumo::{find_sumo_home, Speed, SumoBackend, SumoLaunch, SPEED_MODE_IGNORE_JUNCTION};
use std::path::PathBuf;

fn launch(tag: &str) -> SumoLaunch {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dir = std::env::temp_dir().join(format!("leaseway-eq-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let routes = dir.join("routes.rou.xml");
    std::fs::write(
        &routes,
        r#"<routes>
  <vType id="car" length="5" width="1.8" maxSpeed="13.89" accel="2.6" decel="4.5" sigma="0.5" tau="1"/>
  <route id="sn" edges="S2C C2N"/>
  <route id="we" edges="W2C C2E"/>
  <route id="el" edges="E2C C2S"/>
  <flow id="f1" type="car" route="sn" begin="0" end="60" probability="0.3" departLane="best"/>
  <flow id="f2" type="car" route="we" begin="0" end="60" probability="0.3" departLane="best"/>
  <flow id="f3" type="car" route="el" begin="0" end="60" probability="0.2" departLane="best"/>
  <person id="p0" depart="1"><walk from="S2C" to="C2S" departPos="140" arrivalPos="5"/></person>
</routes>"#,
    )
    .unwrap();
    SumoLaunch {
        net: repo.join("sumo/city/leaseway.net.xml"),
        routes: vec![routes],
        step_s: 0.1,
        seed: 7,
        end_s: 90.0,
        out_dir: dir,
    }
}

fn drive(sumo: &mut dyn SumoBackend) -> Vec<String> {
    let mut log = Vec::new();
    let mut left_blinker = false;
    for k in 0..600 {
        let t = sumo.step().unwrap();
        let vs = sumo.vehicles().unwrap();
        // The flow turning left (f3) signals it: SUMO's blinker bits are read.
        left_blinker |= vs
            .iter()
            .any(|v| v.id.starts_with("f3.") && v.road == "E2C" && v.signals & 2 != 0);
        for v in &vs {
            // Every third vehicle ignores the junction and is slowed: commands in the mix.
            if v.id.ends_with(".0") || v.id.ends_with(".3") {
                sumo.set_speed_mode(&v.id, SPEED_MODE_IGNORE_JUNCTION)
                    .unwrap();
                sumo.set_speed(&v.id, Speed::Set(6.0)).unwrap();
            }
        }
        if k == 100 {
            sumo.add_vehicle("extra", "sn", "car", "best", "max")
                .unwrap();
        }
        if k == 120 {
            log.push(format!("{:?}", sumo.route("extra").unwrap()));
            // An external vehicle placed by leaseway (as a physical car would be).
            sumo.move_to_xy("extra", Some(("S2C", 1)), 4.8, -100.0, 0.0, 1)
                .unwrap();
        }
        if k == 121 {
            let v = sumo.vehicles().unwrap();
            let e = v
                .iter()
                .find(|v| v.id == "extra")
                .expect("extra is in the network");
            assert!(
                (e.x - 4.8).abs() < 0.01 && (e.y + 100.0).abs() < 0.5,
                "moved to x/y: {e:?}"
            );
        }
        log.push(format!(
            "{t:.1} {vs:?} {:?} {:?}",
            sumo.persons().unwrap(),
            sumo.collisions().unwrap()
        ));
    }
    sumo.close().unwrap();
    assert!(left_blinker, "no left-turning car showed its left blinker");
    log
}

#[test]
fn libsumo_libsumo_cpp_and_traci_give_identical_runs() {
    let home = find_sumo_home().expect("SUMO from the project venv (run scripts/setup.sh)");
    if std::env::var_os("ONLY_TRACI").is_some() {
        let mut tr = launch("traci").start_traci(&home).unwrap();
        drive(&mut tr);
        return;
    }
    let mut lib = LibsumoBackend::start(&launch("lib"), &home).expect("libsumo starts");
    assert_eq!(lib.name(), "libsumo");
    let a = drive(&mut lib);
    let mut cpp = LibsumoCppBackend::start(&launch("cpp"), &home).expect("libsumo C++ starts");
    assert_eq!(cpp.name(), "libsumo-cpp");
    let c = drive(&mut cpp);
    let mut tr = launch("traci").start_traci(&home).expect("traci starts");
    let b = drive(&mut tr);
    assert!(
        a.iter().any(|l| l.contains("VehicleObs")),
        "vehicles were driven"
    );
    assert!(
        a.iter().any(|l| l.contains("PersonObs")),
        "the person walked"
    );
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        assert_eq!(x, y, "step {i} differs (libsumo, traci)");
    }
    for (i, (x, y)) in c.iter().zip(&b).enumerate() {
        assert_eq!(x, y, "step {i} differs (libsumo-cpp, traci)");
    }
    assert_eq!(a.len(), b.len());
    assert_eq!(c.len(), b.len());
}
