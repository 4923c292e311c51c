//! The etcd leaseway starts for itself.

use leaseway_store::EtcdServer;

#[test]
fn a_new_etcd_sweeps_away_the_data_directories_of_dead_runs() {
    let base = if std::path::Path::new("/dev/shm").is_dir() {
        std::path::PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    // A process that has ended: its pid names no process (until reused, which the
    // sweep treats as alive: then this test cannot tell and says so).
    let mut gone = std::process::Command::new("true").spawn().unwrap();
    gone.wait().unwrap();
    let dead_pid = gone.id();
    assert!(
        !std::path::Path::new(&format!("/proc/{dead_pid}")).exists(),
        "pid {dead_pid} was reused at once; run again"
    );
    let dead = base.join(format!("leaseway-etcd-{dead_pid}-0"));
    // pid 1 is always alive.
    let alive = base.join(format!("leaseway-etcd-1-{}", std::process::id()));
    for d in [&dead, &alive] {
        std::fs::create_dir_all(d.join("member")).unwrap();
        std::fs::write(d.join("member/db"), b"left behind").unwrap();
    }
    let server = EtcdServer::start().expect("etcd (scripts/setup.sh)");
    assert!(!dead.exists(), "{} left", dead.display());
    assert!(alive.exists(), "a live process's directory was removed");
    std::fs::remove_dir_all(&alive).unwrap();
    drop(server);
}
