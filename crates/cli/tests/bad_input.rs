//! Bad input gets a clear error naming the file and the field, a non-zero exit, and no panic.

mod common;
use common::*;

fn write(dir: &std::path::Path, name: &str, body: &str) -> String {
    let f = dir.join(name);
    std::fs::write(&f, body).unwrap();
    f.to_str().unwrap().to_string()
}

const GOOD: &str = "name = \"x\"\nscale = \"lab\"\nduration_s = 10\nnetwork_dir = \"NET\"\n";

fn good() -> String {
    GOOD.replace("NET", repo().join("sumo/lab").to_str().unwrap())
}

#[test]
fn unknown_key_names_file_line_and_key() {
    let d = tmp("bad-key");
    let f = write(&d, "s.toml", &format!("{}durashun = 3\n", good()));
    let o = leaseway(&["run", &f, "--store", "memory", "--out", d.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("s.toml") && t.contains("durashun") && !t.contains("panicked"),
        "{t}"
    );
}

#[test]
fn missing_network_is_named() {
    let d = tmp("bad-net");
    let f = write(
        &d,
        "s.toml",
        "name = \"x\"\nscale = \"lab\"\nduration_s = 10\nnetwork_dir = \"nowhere\"\n",
    );
    let o = leaseway(&["run", &f, "--store", "memory"]);
    assert_eq!(o.status.code(), Some(2));
    let t = text(&o);
    assert!(t.contains("nowhere") && t.contains("does not exist"), "{t}");
}

#[test]
fn unknown_policy_is_rejected() {
    let d = tmp("bad-policy");
    let f = write(&d, "s.toml", &format!("{}policy = \"fastest\"\n", good()));
    let o = leaseway(&["run", &f, "--store", "memory"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("fastest"), "{}", text(&o));
    let o = leaseway(&[
        "run",
        &good_file(&d),
        "--store",
        "memory",
        "--policy",
        "fastest",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).contains("unknown policy \"fastest\""),
        "{}",
        text(&o)
    );
}

fn good_file(d: &std::path::Path) -> String {
    write(d, "good.toml", &good())
}

#[test]
fn out_of_range_values_are_rejected_on_load() {
    let d = tmp("bad-range");
    for (extra, needle) in [
        ("step_s = 0\n", "step_s"),
        ("grid = 40\n", "grid"),
        (
            "[demand.flows]\nveh_per_h_per_approach = 100\npenetration = 1.5\n",
            "penetration",
        ),
        (
            "[demand]\nnon_v2v_impatience = 2\n",
            "demand.non_v2v_impatience",
        ),
        (
            "[demand]\nnon_v2v_advance = -1\n",
            "demand.non_v2v_advance must be a distance >= 0",
        ),
        // Out-of-range QCar parameters fail at load, not at step 10,000.
        (
            "[qcar.params]\nmass_kg = -2.7\n",
            "qcar.params: qcar parameter `mass_kg` = -2.7",
        ),
        (
            "[qcar.params]\nsteering_limit_deg = 95\n",
            "steering_limit_deg",
        ),
        ("[qcar.params]\nwheelbase_m = 0\n", "wheelbase_m"),
        (
            "[qcar.params]\nwheel_base = 0.2\n",
            "unknown field `wheel_base`",
        ),
        // Perception settings the sensors cannot have.
        (
            "[perception]\nmode = \"sensors\"\nmiss_rate = 1.5\n",
            "perception.miss_rate must be in [0, 1]",
        ),
        (
            "[perception]\nmode = \"radar\"\n",
            "unknown variant `radar`",
        ),
        ("[perception]\nrate_hz = 50\n", "perception.rate_hz"),
        ("[perception.lidar]\npoints = 2\n", "perception.lidar"),
        // Scheduler settings: a negative margin, a misspelt one.
        ("[scheduler]\nv2v_margin_ms = -5\n", "v2v_margin"),
        // Numbers that are not numbers, or would make a run endless.
        (
            "[demand.flows]\nveh_per_h_per_approach = 100\npenetration = 1\nend_s = nan\n",
            "demand.flows.end_s must be a number",
        ),
        (
            "[demand.flows]\nveh_per_h_per_approach = 100\npenetration = 1\nend_s = 1e12\n",
            "demand.flows.end_s must be a number within 0..=604800",
        ),
        (
            "[demand.flows]\nveh_per_h_per_approach = 100\npenetration = 1\nturn_shares = [nan, 1, 1]\n",
            "demand.flows.turn_shares",
        ),
        (
            "[[obstacle]]\nx = 0\ny = 0\nsize = 1e308\nappears_s = 1\nclears_s = 2\n",
            "obstacle[0].size must be a number",
        ),
        (
            "[[obstacle]]\nx = nan\ny = 0\nsize = 0.2\nappears_s = 1\nclears_s = 2\n",
            "obstacle[0].x must be a number",
        ),
        (
            "[[obstacle]]\nx = 0\ny = 0\nsize = 0.2\nappears_s = nan\nclears_s = 2\n",
            "obstacle[0].appears_s must be a number",
        ),
        (
            "[[demand.vehicle]]\nid = \"a\"\nkind = \"v2v\"\nfrom = \"south\"\ndepart_s = 0\ndepart_pos_m = nan\n",
            "depart_pos_m must be a number",
        ),
        (
            "[scheduler]\nmargin_ms = 300\n",
            "unknown field `margin_ms`",
        ),
    ] {
        let f = write(&d, "s.toml", &format!("{}{extra}", good()));
        let o = leaseway(&["run", &f, "--store", "memory"]);
        assert_eq!(o.status.code(), Some(2), "{extra}");
        assert!(text(&o).contains(needle), "{extra}: {}", text(&o));
    }
}

#[test]
fn numbers_that_would_make_a_run_endless_are_rejected() {
    let d = tmp("bad-endless");
    let city = GOOD
        .replace("scale = \"lab\"", "scale = \"city\"")
        .replace("NET", repo().join("sumo/city").to_str().unwrap());
    let f = write(
        &d,
        "walkers.toml",
        &format!("{city}[demand.flows]\nveh_per_h_per_approach = 100\npenetration = 1\npedestrians_per_h_per_crossing = 1e9\n"),
    );
    let o = leaseway(&["run", &f, "--store", "memory"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).contains("demand.flows.pedestrians_per_h_per_crossing must be a number"),
        "{}",
        text(&o)
    );
    let f = write(
        &d,
        "long.toml",
        &good().replace("duration_s = 10", "duration_s = 1e308"),
    );
    let o = leaseway(&["run", &f, "--store", "memory"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).contains("duration_s must be a number"),
        "{}",
        text(&o)
    );
    let f = good_file(&d);
    let o = leaseway(&["run", &f, "--store", "memory", "--duration", "1e308"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("--duration"), "{}", text(&o));
}

#[test]
fn a_failed_expectation_exits_1_and_names_it_and_keeps_outputs() {
    let d = tmp("bad-expect");
    let body = format!(
        "{}[[demand.vehicle]]\nid = \"a\"\nkind = \"v2v\"\nfrom = \"south\"\n[[expect]]\nname = \"impossible throughput\"\nmetric = \"throughput_veh_per_h\"\nmin = 1e9\n",
        good()
    );
    let f = write(&d, "s.toml", &body);
    let o = leaseway(&["run", &f, "--store", "memory", "--out", d.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("impossible throughput"));
    assert!(d.join("report.json").is_file() && d.join("tripinfo.xml").is_file());
}

/// True once process `pid` has an established TCP connection (SUMO closes the socket it
/// listened on when it accepts TraCI's).
fn connected(pid: &str) -> bool {
    let inodes: Vec<String> = std::fs::read_dir(format!("/proc/{pid}/fd"))
        .map(|d| {
            d.flatten()
                .filter_map(|e| std::fs::read_link(e.path()).ok())
                .filter_map(|l| {
                    let l = l.to_string_lossy().to_string();
                    l.strip_prefix("socket:[")
                        .and_then(|x| x.strip_suffix(']'))
                        .map(String::from)
                })
                .collect()
        })
        .unwrap_or_default();
    ["/proc/net/tcp", "/proc/net/tcp6"].iter().any(|f| {
        std::fs::read_to_string(f)
            .unwrap_or_default()
            .lines()
            .any(|l| {
                let c: Vec<&str> = l.split_whitespace().collect();
                // (State 01 is ESTABLISHED; the inode is the tenth column.)
                c.len() > 9 && c[3] == "01" && inodes.iter().any(|i| i == c[9])
            })
    })
}

/// Polls `cond` every 20 ms for up to two minutes.
fn wait_for(mut cond: impl FnMut() -> bool) -> bool {
    (0..6000).any(|_| {
        cond() || {
            std::thread::sleep(std::time::Duration::from_millis(20));
            false
        }
    })
}

#[test]
fn sumo_dying_mid_run_is_reported_and_etcd_is_stopped() {
    let d = tmp("sumo-dies");
    let child = spawn_leaseway(&[
        "run",
        scenario("city-60").to_str().unwrap(),
        "--backend",
        "traci",
        "--duration",
        "300",
        "--out",
        d.to_str().unwrap(),
    ]);
    let pid = child.id();
    // Wait for its SUMO (started with our output directory in its arguments), then kill it.
    let needle = d.join("tripinfo.xml").display().to_string();
    let mut killed = false;
    for _ in 0..300 {
        let out = std::process::Command::new("pgrep")
            .args(["-f", &needle])
            .output()
            .unwrap();
        let pids = String::from_utf8_lossy(&out.stdout).to_string();
        if let Some(sumo) = pids.split_whitespace().find(|p| *p != pid.to_string()) {
            // Once SUMO has accepted leaseway's TraCI connection, the run is under way.
            assert!(
                wait_for(|| connected(sumo)),
                "SUMO never accepted the TraCI connection"
            );
            std::process::Command::new("kill")
                .args(["-9", sumo])
                .status()
                .unwrap();
            killed = true;
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    assert!(killed, "SUMO never started");
    let o = child.wait_with_output().unwrap();
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(
        t.contains("SUMO connection lost") && t.contains("run lease-grid at t ="),
        "{t}"
    );
    assert!(!t.contains("panicked"), "{t}");
    // What was written so far is kept, and leaseway's etcd went with it.
    assert!(d.join("routes.rou.xml").is_file());
    let etcd = std::process::Command::new("pgrep")
        .args(["-f", &format!("leaseway-etcd-{pid}-")])
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&etcd.stdout).trim().is_empty(),
        "etcd of pid {pid} still running"
    );
}

#[test]
fn emulator_takes_its_start_pose_as_x_comma_y_and_refuses_a_bad_one() {
    let args = |start: &str| {
        leaseway(&[
            "qcar-emulator",
            "--http",
            "127.0.0.1:0",
            "--udp",
            "127.0.0.1:0",
            "--start",
            start,
            "--heading",
            "0",
            "--duration",
            "0.2",
        ])
    };
    let o = args("0,1.4");
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("start [0.0, 1.4] heading 0"),
        "{}",
        text(&o)
    );
    let o = args("1,2,3");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--start wants X,Y"), "{}", text(&o));
}

#[test]
fn a_prefix_holding_an_earlier_runs_table_is_refused_unless_told() {
    let etcd = leaseway_store::EtcdServer::start().expect("etcd (scripts/setup.sh)");
    let d = tmp("leftovers");
    // Two cars that apply for leases: the run leaves its table and states behind.
    let f = scenario("paper-1-efficiency");
    let f = f.to_str().unwrap();
    let out = d.join("out");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "run",
            f,
            "--etcd",
            &etcd.client_url,
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        leaseway(&args)
    };
    let first = run(&[]);
    assert_eq!(first.status.code(), Some(0), "{}", text(&first));
    let first_report = comparable(report(&out));
    let again = run(&[]);
    assert_eq!(again.status.code(), Some(2), "{}", text(&again));
    assert!(
        text(&again).contains("earlier run") && text(&again).contains("--fresh"),
        "{}",
        text(&again)
    );
    // Cleared first, the same run reports what the first one did.
    let fresh = run(&["--fresh"]);
    assert_eq!(fresh.status.code(), Some(0), "{}", text(&fresh));
    assert_eq!(comparable(report(&out)), first_report);
    // Told to reuse them, it runs (on the leases it finds).
    let reuse = run(&["--reuse"]);
    assert!(!text(&reuse).contains("earlier run"), "{}", text(&reuse));
    assert!(out.join("report.json").is_file());
}

#[test]
fn junk_and_forged_values_written_mid_run_are_quarantined_and_the_run_finishes() {
    use leaseway_store::Kv;
    let etcd = leaseway_store::EtcdServer::start().expect("etcd (scripts/setup.sh)");
    let kv = leaseway_store::EtcdKv::connect(
        leaseway_store::shared_runtime().unwrap(),
        std::slice::from_ref(&etcd.client_url),
    )
    .unwrap();
    let d = tmp("junk-mid-run");
    let child = spawn_leaseway(&[
        "run",
        scenario("city-60").to_str().unwrap(),
        "--duration",
        "60",
        "--etcd",
        &etcd.client_url,
        "--out",
        d.to_str().unwrap(),
    ]);
    // Once the run has written its first lease, anyone with access to etcd writes junk
    // over that block and a lease "for ever" over another.
    let prefix = "/leaseway/city-60/lease-grid/lease/";
    let first = first_lease(std::slice::from_ref(&etcd.client_url));
    kv.put(&first.key, b"{\"block\": 3").unwrap();
    let (ix_prefix, _) = first.key.rsplit_once('/').unwrap();
    let forged_key = format!("{ix_prefix}/g0_0");
    let other = if forged_key == first.key {
        format!("{ix_prefix}/g1_1")
    } else {
        forged_key
    };
    let forged = r#"[["intruder","v2v",0,1000000000000,true]]"#;
    kv.put(&other, forged.as_bytes()).unwrap();
    // And a lease that passes every check but names no car of the run.
    let third = [format!("{ix_prefix}/g2_2"), format!("{ix_prefix}/g3_3")]
        .into_iter()
        .find(|k| *k != first.key && *k != other)
        .unwrap();
    let plausible = r#"[["stranger","v2v",0,3000000,true]]"#;
    kv.put(&third, plausible.as_bytes()).unwrap();
    let o = child.wait_with_output().unwrap();
    let t = text(&o);
    assert!(!t.contains("panicked"), "{t}");
    assert!(
        matches!(o.status.code(), Some(0) | Some(1)),
        "the run ended on the bad values: {t}"
    );
    let r = report(&d);
    let faults = r["store_faults"].as_array().unwrap();
    for key in [&first.key, &other] {
        let f = faults
            .iter()
            .find(|f| f["key"] == key.as_str())
            .unwrap_or_else(|| panic!("no fault for {key}: {faults:?}"));
        assert!(f["repaired_at"].is_i64(), "{f}");
    }
    let evicted = faults
        .iter()
        .find(|f| f["key"] == third.as_str())
        .unwrap_or_else(|| panic!("no fault for {third}: {faults:?}"));
    assert!(
        evicted["why"]
            .as_str()
            .unwrap()
            .contains("stranger, no car of this run"),
        "{evicted}"
    );
    assert!(evicted["repaired_at"].is_i64(), "{evicted}");
    assert!(t.contains("could not be trusted"), "{t}");
    assert_eq!(r["collisions"], 0, "{t}");
    assert_eq!(r["leases"]["overlaps"], 0, "{t}");
    // The intruder's lease is gone from the table the run left.
    let (kvs, _) = kv.get_prefix(prefix).unwrap();
    assert!(kvs.iter().all(|k| {
        let v = String::from_utf8_lossy(&k.value);
        !v.contains("intruder") && !v.contains("stranger")
    }));
}

#[test]
fn an_agent_without_a_run_says_what_it_waits_for() {
    let etcd = leaseway_store::EtcdServer::start().expect("etcd (scripts/setup.sh)");
    let mut emulator = std::process::Command::new(env!("CARGO_BIN_EXE_leaseway"))
        .args(["qcar-emulator", "--http", "127.0.0.1:0", "--duration", "30"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Its HTTP address, from its first line.
    let mut out = std::io::BufReader::new(emulator.stdout.take().unwrap());
    let mut line = String::new();
    std::io::BufRead::read_line(&mut out, &mut line).unwrap();
    let http = line
        .split_whitespace()
        .find(|w| w.starts_with("http://"))
        .unwrap_or_else(|| panic!("{line}"))
        .trim_end_matches(',')
        .to_string();
    let o = leaseway(&[
        "agent",
        "--qcar-http",
        &http,
        "--etcd",
        &etcd.client_url,
        "--intersection",
        "hil/lab.toml",
        "--duration",
        "1",
        "--report",
        tmp("agent-alone").join("agent.json").to_str().unwrap(),
    ]);
    let _ = emulator.kill();
    let _ = emulator.wait();
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("waiting for the intersection's clock under /leaseway/clock")
            && t.contains("nothing serves it"),
        "{t}"
    );
}

#[test]
fn an_etcd_with_authentication_on_is_joined_as_its_user_and_refuses_anyone_else() {
    let etcd = leaseway_store::EtcdServer::start().expect("etcd (scripts/setup.sh)");
    // etcdctl beside the etcd leaseway starts.
    let bin = std::path::PathBuf::from(leaseway_store::etcd_binary());
    let ctl = bin
        .parent()
        .map(|d| d.join("etcdctl"))
        .filter(|p| p.is_file())
        .unwrap_or_else(|| "etcdctl".into());
    let etcdctl = |args: &[&str]| {
        let o = std::process::Command::new(&ctl)
            .args(["--endpoints", &etcd.client_url])
            .args(args)
            .output()
            .unwrap();
        assert!(o.status.success(), "etcdctl {args:?}: {}", text(&o));
    };
    etcdctl(&["user", "add", "root:s3cret"]);
    etcdctl(&["user", "grant-role", "root", "root"]);
    etcdctl(&["auth", "enable"]);
    let d = tmp("etcd-auth");
    let password = d.join("password");
    std::fs::write(&password, "s3cret\n").unwrap();
    let f = scenario("paper-1-efficiency");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "run",
            f.to_str().unwrap(),
            "--etcd",
            &etcd.client_url,
            "--fresh",
            "--out",
            d.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        leaseway(&args)
    };
    let anonymous = run(&[]);
    assert_eq!(anonymous.status.code(), Some(2), "{}", text(&anonymous));
    assert!(
        text(&anonymous).contains("refused") && text(&anonymous).contains("--etcd-user"),
        "{}",
        text(&anonymous)
    );
    let o = run(&[
        "--etcd-user",
        "root",
        "--etcd-password-file",
        password.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(!text(&o).contains("s3cret"), "the password was printed");
}

#[test]
fn an_etcd_over_tls_with_client_certificates_serves_only_clients_with_one() {
    let d = tmp("etcd-tls");
    let certs = certificates(&d);
    // A free port can be taken by another test's process between the probe and this
    // etcd's bind; this etcd then exits, and the port answers for someone else. Such a
    // try is made again on fresh ports.
    let (without, with) = (0..3)
        .find_map(|_| tls_runs(&d, &certs))
        .expect("an etcd over TLS of this test's own served both runs");
    assert_eq!(without.status.code(), Some(2), "{}", text(&without));
    assert!(
        text(&without).contains("refused") && text(&without).contains("--etcd-cert"),
        "{}",
        text(&without)
    );
    assert_eq!(with.status.code(), Some(0), "{}", text(&with));
}

/// `leaseway run` twice against an etcd over TLS started here on fresh ports, requiring
/// client certificates: without one, then with one. `None` when that etcd had exited (its
/// port was taken) by the end.
fn tls_runs(
    d: &std::path::Path,
    certs: &std::path::Path,
) -> Option<(std::process::Output, std::process::Output)> {
    let port = || {
        std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port()
    };
    let (cp, pp) = (port(), port());
    let url = format!("https://127.0.0.1:{cp}");
    let peer = format!("http://127.0.0.1:{pp}");
    let c = |f: &str| certs.join(f).to_str().unwrap().to_string();
    let mut etcd = std::process::Command::new(leaseway_store::etcd_binary())
        .args([
            "--name",
            "tls",
            "--data-dir",
            d.join(format!("data-{cp}")).to_str().unwrap(),
        ])
        .args([
            "--listen-client-urls",
            &url,
            "--advertise-client-urls",
            &url,
        ])
        .args([
            "--listen-peer-urls",
            &peer,
            "--initial-advertise-peer-urls",
            &peer,
        ])
        .args(["--initial-cluster", &format!("tls={peer}")])
        .args([
            "--cert-file",
            &c("server.pem"),
            "--key-file",
            &c("server.key"),
        ])
        .args(["--trusted-ca-file", &c("ca.pem"), "--client-cert-auth"])
        .args(["--log-level", "error"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let up = wait_for(|| {
        std::net::TcpStream::connect(("127.0.0.1", cp)).is_ok()
            || etcd.try_wait().is_ok_and(|s| s.is_some())
    });
    assert!(up, "etcd over TLS did not start");
    if etcd.try_wait().is_ok_and(|s| s.is_some()) {
        return None;
    }
    let f = scenario("paper-1-efficiency");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "run",
            f.to_str().unwrap(),
            "--etcd",
            &url,
            "--fresh",
            "--out",
            d.to_str().unwrap(),
            "--etcd-cacert",
        ];
        let ca = c("ca.pem");
        args.push(&ca);
        args.extend_from_slice(extra);
        leaseway(&args)
    };
    let without = run(&[]);
    let (cert, key) = (c("client.pem"), c("client.key"));
    let with = run(&["--etcd-cert", &cert, "--etcd-key", &key]);
    // Still running: it was this etcd that answered.
    let ours = etcd.try_wait().is_ok_and(|s| s.is_none());
    let _ = etcd.kill();
    let _ = etcd.wait();
    ours.then_some((without, with))
}

#[test]
fn a_run_starts_its_own_etcd_over_tls_between_members_and_to_itself() {
    let d = tmp("own-tls");
    let certs = certificates(&d);
    for members in ["1", "3"] {
        let out = d.join(format!("out-{members}"));
        let o = leaseway(&[
            "run",
            scenario("paper-1-efficiency").to_str().unwrap(),
            "--etcd-members",
            members,
            "--etcd-tls",
            certs.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{members} member(s): {}",
            text(&o)
        );
        let r = report(&out);
        let store = r["store"].as_str().unwrap();
        assert_eq!(
            store.matches("https://").count(),
            members.parse::<usize>().unwrap(),
            "{store}"
        );
        assert_eq!(r["arrived"], 2, "{r}");
    }
    // A directory without the certificates is named, before any etcd starts.
    let o = leaseway(&[
        "run",
        scenario("paper-1-efficiency").to_str().unwrap(),
        "--etcd-tls",
        d.join("nothing").to_str().unwrap(),
        "--out",
        d.join("out-none").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("--etcd-tls") && text(&o).contains("ca.pem"),
        "{}",
        text(&o)
    );
}

#[test]
fn etcd_access_gives_each_car_a_user_and_needs_root_once_authentication_is_on() {
    let etcd = leaseway_store::EtcdServer::start().expect("etcd (scripts/setup.sh)");
    let d = tmp("etcd-access");
    let users = d.join("users");
    let grant = |extra: &[&str]| {
        let mut args = vec![
            "etcd-access",
            "--etcd",
            &etcd.client_url,
            "--prefix",
            "/lab",
            "--cars",
            "s,w",
            "--out",
            users.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        leaseway(&args)
    };
    let o = grant(&[]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    for user in ["intersection", "car-s", "car-w", "root"] {
        let pw = std::fs::read_to_string(users.join(format!("{user}.password"))).unwrap();
        assert!(pw.trim().len() >= 32, "{user}");
        assert!(!t.contains(pw.trim()), "{user}'s password was printed: {t}");
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(users.join(format!("{user}.password")))
            .unwrap()
            .permissions()
            .mode();
        assert_eq!(
            mode & 0o077,
            0,
            "{user}'s password file is readable by others"
        );
    }
    assert!(
        t.contains("/lab/car/s/") && t.contains("authentication turned on"),
        "{t}"
    );
    // Authentication is on now: without root, refused with the reason; with it, new
    // passwords.
    let o = grant(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("refused"), "{}", text(&o));
    // The password it made for root was never set: the file holds the one that works,
    // and nothing staged is left behind.
    let names: Vec<String> = std::fs::read_dir(&users)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| n.ends_with(".password")), "{names:?}");
    let root = d.join("root.password");
    std::fs::copy(users.join("root.password"), &root).unwrap();
    let o = grant(&[
        "--etcd-user",
        "root",
        "--etcd-password-file",
        root.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(
        !text(&o).contains("authentication turned on"),
        "{}",
        text(&o)
    );
    // Revoking needs root; with it, car s's user goes and so does its password file.
    let revoke = |extra: &[&str]| {
        let mut args = vec![
            "etcd-access",
            "--revoke",
            "--etcd",
            &etcd.client_url,
            "--cars",
            "s",
            "--out",
            users.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        leaseway(&args)
    };
    let o = revoke(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--etcd-user"), "{}", text(&o));
    let o = revoke(&[
        "--etcd-user",
        "root",
        "--etcd-password-file",
        root.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("user and role removed"), "{}", text(&o));
    assert!(!users.join("car-s.password").exists());
    assert!(users.join("car-w.password").exists());
}
