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

/// Certificates made by the project's script (Debian's openssl) in a fresh directory.
fn certificates(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("leaseway-certs-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scripts/etcd-certs.sh");
    let made = std::process::Command::new("bash")
        .arg(script)
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        made.status.success(),
        "{}",
        String::from_utf8_lossy(&made.stderr)
    );
    dir
}

#[test]
fn leaseways_own_cluster_over_tls_serves_only_clients_with_a_certificate_and_its_members_speak_tls()
{
    use leaseway_store::{
        shared_runtime, Access, EtcdCluster, EtcdKv, Kv, ServerTls, StoreError, Tls,
    };
    let dir = certificates("cluster");
    let tls = ServerTls::from_dir(&dir).unwrap();
    // Three members that elect a leader over TLS between them (each asks the others for
    // a certificate its CA signed).
    let cluster = EtcdCluster::start_with(3, Some(&tls)).expect("etcd (scripts/setup.sh)");
    let urls = cluster.client_urls();
    assert!(urls.iter().all(|u| u.starts_with("https://")), "{urls:?}");
    let rt = shared_runtime().unwrap();
    let with_cert = Access {
        user: None,
        tls: Some(tls.client().unwrap()),
    };
    let kv = EtcdKv::connect_as(rt.clone(), &urls, with_cert).unwrap();
    kv.put("/tls/k", b"v").unwrap();
    let (kvs, _) = kv.get_prefix("/tls/").unwrap();
    assert_eq!(kvs.len(), 1);
    assert_eq!(kvs[0].value, b"v");
    // The members know each other by https peer URLs.
    let peers: Vec<String> = rt.block_on(async {
        let opts = etcd_client::ConnectOptions::new().with_tls(
            etcd_client::TlsOptions::new()
                .ca_certificate(etcd_client::Certificate::from_pem(
                    std::fs::read(dir.join("ca.pem")).unwrap(),
                ))
                .identity(etcd_client::Identity::from_pem(
                    std::fs::read(dir.join("client.pem")).unwrap(),
                    std::fs::read(dir.join("client.key")).unwrap(),
                )),
        );
        let mut c = etcd_client::Client::connect([urls[0].as_str()], Some(opts))
            .await
            .unwrap();
        let list = c.member_list().await.unwrap();
        list.members()
            .iter()
            .flat_map(|m| m.peer_urls().to_vec())
            .collect()
    });
    assert_eq!(peers.len(), 3, "{peers:?}");
    assert!(peers.iter().all(|u| u.starts_with("https://")), "{peers:?}");
    // Without a client certificate nothing is written. (etcd refuses the handshake; the
    // client sees that alert, or, when etcd closes the connection first, a closed
    // connection that it retries as an outage: both end the request.)
    let ca_only = Tls::from_files(&dir.join("ca.pem"), None).unwrap();
    let without = EtcdKv::connect_as(
        rt,
        &urls,
        Access {
            user: None,
            tls: Some(ca_only),
        },
    )
    .and_then(|kv| {
        kv.set_retry_budget(std::time::Duration::from_secs(2));
        kv.put("/tls/k", b"forged")
    });
    assert!(
        matches!(
            without,
            Err(StoreError::Refused { .. } | StoreError::Unavailable { .. })
        ),
        "a client without a certificate got {without:?}"
    );
    let (kvs, _) = kv.get_prefix("/tls/").unwrap();
    assert_eq!(
        kvs[0].value, b"v",
        "nothing was written without a certificate"
    );
    drop(cluster);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_certificate_directory_without_its_files_is_named() {
    let dir = std::env::temp_dir().join(format!("leaseway-certs-empty-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let e = leaseway_store::ServerTls::from_dir(&dir).unwrap_err();
    assert!(e.contains("ca.pem") && e.contains("etcd-certs.sh"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
