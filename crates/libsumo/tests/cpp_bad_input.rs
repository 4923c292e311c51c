//! SUMO's C++ library refusing a network (or a command) is an error leaseway reports, not
//! an abort of the process; and after a refused start a good one still works.

use leaseway_libsumo::LibsumoCppBackend;
use leaseway_sumo::{find_sumo_home, Speed, SumoBackend, SumoError, SumoLaunch};
use std::path::PathBuf;

fn launch(dir: &std::path::Path, net: PathBuf) -> SumoLaunch {
    let routes = dir.join("routes.rou.xml");
    std::fs::write(
        &routes,
        r#"<routes>
  <vType id="car" length="5" width="1.8" tau="1"/>
  <route id="sn" edges="S2C C2N"/>
  <vehicle id="v0" type="car" route="sn" depart="0"/>
</routes>"#,
    )
    .unwrap();
    SumoLaunch {
        net,
        routes: vec![routes],
        step_s: 0.1,
        seed: 1,
        end_s: 20.0,
        out_dir: dir.to_path_buf(),
    }
}

#[test]
fn a_broken_network_is_an_error_and_sumo_can_start_again() {
    let home = find_sumo_home().expect("SUMO from the project venv (run scripts/setup.sh)");
    let dir = std::env::temp_dir().join(format!("leaseway-cpp-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("broken.net.xml");
    std::fs::write(&bad, "<net version=\"1.20\"><edge id=\"x\" from=").unwrap();
    match LibsumoCppBackend::start(&launch(&dir, bad), &home) {
        Err(SumoError::Start(m)) => assert!(!m.is_empty(), "says why"),
        Err(e) => panic!("wrong kind of error: {e}"),
        Ok(_) => panic!("a broken network started"),
    }
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut sumo = LibsumoCppBackend::start(
        &launch(&dir, repo.join("sumo/city/leaseway.net.xml")),
        &home,
    )
    .expect("a good network starts after a refused one");
    let t = sumo.step().unwrap();
    assert!((t - 0.1).abs() < 1e-9, "one step is 0.1 s, got {t}");
    assert_eq!(sumo.vehicles().unwrap().len(), 1, "v0 departed");
    // A command SUMO refuses is a Refused error naming the command.
    match sumo.set_speed("no-such-car", Speed::Set(3.0)) {
        Err(SumoError::Refused { command, .. }) => assert!(command.contains("no-such-car")),
        other => panic!("expected a refusal, got {other:?}"),
    }
    sumo.close().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}
