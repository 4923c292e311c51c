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

#[test]
fn leaseway_starts_the_projects_etcd_3_5_unless_told_otherwise() {
    let bin = leaseway_store::etcd_binary();
    let out = std::process::Command::new(&bin)
        .arg("--version")
        .output()
        .unwrap_or_else(|e| panic!("{bin}: {e} (scripts/setup.sh)"));
    let version = String::from_utf8_lossy(&out.stdout).to_string();
    if std::env::var_os("LEASEWAY_ETCD").is_none() {
        assert!(
            version.starts_with("etcd Version: 3.5."),
            "{bin}: {version} (scripts/etcd35.sh installs 3.5)"
        );
    }
}
