//! `leaseway agent` against a car service that misbehaves (error status, malformed
//! JSON, stale tracks, a jump in position), over a real etcd: each fault is reported
//! with its cause, the car is commanded to stop, nothing from a bad reading reaches
//! etcd, and the lease stays. Then the emulator: the HTTP link drives it, its watchdog
//! stops it.

use leaseway_hil::agent::{Agent, Tick};
use leaseway_hil::emulator::{Emulator, EmulatorConfig};
use leaseway_hil::frame::IntersectionFile;
use leaseway_hil::link::{CarLink, HttpCar, LinkError};
use leaseway_store::{Layout, OpCounts, VehicleState};
use std::time::Duration;

mod common;
use common::*;

#[test]
fn a_misbehaving_car_is_stopped_and_nothing_bad_reaches_etcd() {
    // Bound by name, not `..`: the etcd and the clock must live to the end of the test.
    let HilStore {
        _etcd,
        _clock,
        base: _,
        kv,
        layout,
        store,
    } = hil_store();
    let mut ops = OpCounts::default();
    let (server, car) = fake_car();
    let mut agent = agent_for(&server, &kv);
    let state = |ops: &mut OpCounts| published_state(&store, &layout, ops);

    // Good readings: a state in etcd, a lease applied (1 m from the box), a speed commanded.
    for _ in 0..3 {
        assert!(matches!(agent.tick(), Tick::Drove(..)), "a good car drives");
        std::thread::sleep(Duration::from_millis(50));
    }
    let good = state(&mut ops);
    let leases = store.read(&mut ops).unwrap();
    assert!(
        !leases.windows_of(&"qcar1".into()).is_empty(),
        "the car applied for a lease"
    );
    let before = car.lock().unwrap().speeds.len();

    for (mode, kind) in [
        (Mode::Status500, "error-status"),
        (Mode::Malformed, "malformed"),
        (Mode::Stale, "stale"),
        (Mode::Jump, "jump"),
    ] {
        car.lock().unwrap().mode = mode;
        std::thread::sleep(Duration::from_millis(50));
        let t = agent.tick();
        assert!(
            matches!(&t, Tick::Fault(e) if e.kind() == kind),
            "{mode:?}: {t:?}"
        );
        assert_eq!(
            *car.lock().unwrap().speeds.last().unwrap(),
            0.0,
            "{mode:?}: the car is commanded to stop"
        );
        assert_eq!(
            agent.report().faults.get(kind),
            Some(&1),
            "{mode:?}: counted as {kind}"
        );
        // Only the last good state: the bad reading never reached etcd.
        let st = state(&mut ops);
        assert_eq!(
            (st.location, st.time),
            (good.location, good.time),
            "{mode:?}"
        );
        assert_eq!(st.speed, [0.0, 0.0], "{mode:?}: published at a standstill");
        assert!(
            !store
                .read(&mut ops)
                .unwrap()
                .windows_of(&"qcar1".into())
                .is_empty(),
            "{mode:?}: the lease stays"
        );
    }
    assert!(car.lock().unwrap().speeds.len() > before);
    // Good again: it drives on.
    car.lock().unwrap().mode = Mode::Good;
    std::thread::sleep(Duration::from_millis(50));
    assert!(matches!(agent.tick(), Tick::Drove(..)));
    assert!(state(&mut ops).time > good.time);
}

/// The published record says where the car was when measured, and its stage is that
/// position's. Once the link is cut the agent dead-reckons for `lost_after_s` (for its own
/// decision) while the record's location stands still: a stage taken from dead reckoning
/// said "crossing" for a car last seen before the line, then went back to "planning".
#[test]
fn a_cut_link_publishes_the_stage_of_the_last_measured_position() {
    // Bound by name, not `..`: the etcd and the clock must live to the end of the test.
    let HilStore {
        _etcd,
        _clock,
        base: _,
        kv,
        layout,
        store,
    } = hil_store();
    let sched = IntersectionFile::default().scheduler(None).unwrap();
    let mut ops = OpCounts::default();
    let state = |ops: &mut OpCounts| published_state(&store, &layout, ops);
    // Where the zone begins on the car's path, from a first look at it.
    let (server, _car) = fake_car();
    let mut agent = agent_for(&server, &kv);
    assert!(matches!(agent.tick(), Tick::Drove(..)));
    let first = state(&mut ops);
    let path = sched
        .intersection()
        .paths
        .iter()
        .position(|p| p.name == first.path)
        .expect("a path of the intersection");
    let (zone_start, _) = sched.zone(
        leaseway_core::ParticipantKind::V2v,
        leaseway_core::PathId(path as u16),
    );
    drop((agent, server));

    // 0.1 m before the line at 1 m/s.
    let y = 0.6 + (zone_start - first.s) - 0.1;
    let (server, _car) = fake_car_at(y, 1.0);
    let mut agent = agent_for(&server, &kv);
    assert!(matches!(agent.tick(), Tick::Drove(..) | Tick::Fault(_)));
    let seen = state(&mut ops);
    assert!(
        (seen.s - (zone_start - 0.1)).abs() < 1e-6,
        "s {} (zone from {zone_start})",
        seen.s
    );
    assert_eq!(seen.stage, leaseway_core::Phase::Planning);
    // The link goes; 0.3 s later (dead reckoning: 0.2 m past the line) the record is the same place and stage.
    drop(server);
    std::thread::sleep(Duration::from_millis(300));
    let t = agent.tick();
    assert!(
        matches!(&t, Tick::Fault(e) if e.kind() == "unreachable"),
        "{t:?}"
    );
    let cut = state(&mut ops);
    assert_eq!(
        (cut.location, cut.s, cut.time),
        (seen.location, seen.s, seen.time)
    );
    assert_eq!(
        cut.stage,
        leaseway_core::Phase::Planning,
        "the stage of where it was last seen"
    );
}

#[test]
fn an_intersection_other_than_the_published_one_is_refused() {
    let (_etcd, kv) = etcd_kv();
    let layout = Layout {
        prefix: "/test-hil".into(),
    };
    let city = leaseway_core::IntersectionSpec::city(leaseway_core::BlockLayout::Grid { n: 4 });
    kv.put(
        &layout.intersection_key(),
        &serde_json::to_vec(&city).unwrap(),
    )
    .unwrap();
    let (server, _car) = fake_car();
    let link = HttpCar::new(
        &format!("http://{}", server.addr()),
        Duration::from_millis(500),
    )
    .unwrap();
    let e = Agent::new(config(), Box::new(link), kv)
        .err()
        .expect("refused");
    assert!(
        matches!(e, leaseway_hil::agent::AgentError::OtherIntersection(_)),
        "{e}"
    );
    let e = e.to_string();
    assert!(
        e.contains("\"city\"") && e.contains("--intersection"),
        "{e}"
    );
}

#[test]
fn the_emulator_follows_commands_over_http_and_its_watchdog_stops_it() {
    let mut emu = Emulator::start(EmulatorConfig {
        watchdog_s: 0.5,
        ..Default::default()
    });
    let addr = emu.serve_http("127.0.0.1:0").unwrap();
    let mut car = HttpCar::new(&format!("http://{addr}"), Duration::from_millis(500)).unwrap();
    for _ in 0..25 {
        car.command(0.3).unwrap();
        std::thread::sleep(Duration::from_millis(100));
    }
    let r = car.read().unwrap();
    assert!((r.vel[1] - 0.3).abs() < 0.05, "holds 0.3 m/s: {r:?}");
    assert!(r.pos[1] > 0.3, "drove north from (1.8, 0): {r:?}");
    assert!((r.heading - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    // Silence: the watchdog brings it to a stop.
    std::thread::sleep(Duration::from_millis(1500));
    let v = emu.view();
    assert!(v.watchdog_tripped && v.true_speed.abs() < 0.01, "{v:?}");
    // A bad command body is refused with a clear status.
    let bad = leaseway_hil::http::request(
        &addr.to_string(),
        "POST",
        "/control/setSelfSpeed",
        Some(b"{\"speed\": \"fast\"}"),
        Duration::from_millis(500),
    )
    .unwrap();
    assert_eq!(bad.status, 400);
    assert!(HttpCar::new("ftp://x", Duration::from_millis(1)).is_err());
    let _ = LinkError::Unreachable(String::new());
}

/// Back after the co-simulation counted it lost, the car waits (commanded to stop, its
/// state published) while its stand-in still holds blocks, and drives once the run has
/// handed them over: deciding before, it yielded to itself.
#[test]
fn a_car_back_from_lost_waits_for_its_stand_ins_blocks() {
    // Bound by name, not `..`: the etcd and the clock must live to the end of the test.
    let HilStore {
        _etcd,
        _clock,
        base: _,
        kv,
        layout,
        store,
    } = hil_store();
    let mut ops = OpCounts::default();
    let read = store.read(&mut ops).unwrap();
    let mut with = read.clone();
    let stand_in = leaseway_core::Lease::new(
        "lost:qcar1~s_0_straight".into(),
        leaseway_core::ParticipantKind::Obstacle,
        leaseway_core::Window::new(leaseway_core::Time(0), leaseway_core::Time(3_600_000)),
    );
    with.block_mut(leaseway_core::BlockId(0)).insert(stand_in);
    store.commit(&read, &with, &mut ops).unwrap();
    let (server, car) = fake_car();
    let mut agent = agent_for(&server, &kv);
    for _ in 0..2 {
        assert_eq!(agent.tick(), Tick::StandIn);
        assert_eq!(car.lock().unwrap().speeds.last(), Some(&0.0), "held");
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(store
        .get_json::<VehicleState>(&layout.state_key("qcar1"), &mut ops)
        .unwrap()
        .is_some());
    assert_eq!(agent.report().stand_in_periods, 2);
    // Handed over (here: the stand-in's lease simply gone).
    let read = store.read(&mut ops).unwrap();
    let mut without = read.clone();
    without.remove_owner(&"lost:qcar1~s_0_straight".into());
    store.commit(&read, &without, &mut ops).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    assert!(
        matches!(agent.tick(), Tick::Drove(..)),
        "drives once handed over"
    );
    // A stand-in for another car whose name starts the same does not hold it.
    let read = store.read(&mut ops).unwrap();
    let mut other = read.clone();
    other
        .block_mut(leaseway_core::BlockId(0))
        .insert(leaseway_core::Lease::new(
            "lost:qcar10~s_0_straight".into(),
            leaseway_core::ParticipantKind::Obstacle,
            // (Long after the car's own lease: a table never holds overlapping leases.)
            leaseway_core::Window::new(
                leaseway_core::Time(3_000_000),
                leaseway_core::Time(3_600_000),
            ),
        ));
    store.commit(&read, &other, &mut ops).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let t = agent.tick();
    assert!(matches!(t, Tick::Drove(..)), "{t:?}");
}

/// The run's time base stands still while its process stalls, and a clock sample taken then
/// moves the agent's estimate back: the agent's time (and its car's states') does not go
/// back for under a second. A larger step back is a new run, which it follows.
#[test]
fn the_agents_time_does_not_step_back_for_the_clocks_noise_but_follows_a_new_run() {
    // Bound by name, not `..`: the etcd and the clock must live to the end of the test.
    let HilStore {
        _etcd,
        _clock,
        base,
        kv,
        layout,
        store,
    } = hil_store();
    let mut ops = OpCounts::default();
    let (server, _car) = fake_car();
    let mut agent = agent_for(&server, &kv);
    let state_time = |ops: &mut OpCounts| published_state(&store, &layout, ops).time;
    agent.tick();
    base.set(base.now() + 50.0);
    for _ in 0..10 {
        agent.tick();
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut last = state_time(&mut ops);
    // Half a second back: noise. (Ten exchanges replace every sample the estimate has.)
    base.set(base.now() - 0.5);
    for _ in 0..12 {
        agent.tick();
        // (A measurement is stamped half-way through its request: that jitters by half a
        // request's time, 25 ms once under load, not by the half-second step.)
        let t = state_time(&mut ops);
        assert!(
            t.secs() >= last.secs() - 0.25,
            "state time went back: {t:?} after {last:?}"
        );
        last = last.max(t);
        std::thread::sleep(Duration::from_millis(20));
    }
    // Forty seconds back: a new run; the agent follows.
    base.set(base.now() - 40.0);
    for _ in 0..12 {
        agent.tick();
        std::thread::sleep(Duration::from_millis(20));
    }
    let t = state_time(&mut ops);
    assert!(t.secs() < last.secs() - 30.0, "{t:?} still near {last:?}");
}

#[test]
fn an_agent_that_ends_commands_its_car_to_stop() {
    let (_etcd, kv) = etcd_kv();
    let (server, car) = fake_car();
    let agent = agent_for(&server, &kv);
    car.lock().unwrap().speeds.clear();
    drop(agent);
    assert_eq!(car.lock().unwrap().speeds, [0.0]);
}

#[test]
fn while_the_table_is_unreachable_the_car_is_commanded_to_stop_every_period() {
    let HilStore {
        mut _etcd,
        _clock,
        base: _,
        kv: _,
        layout: _,
        store: _,
    } = hil_store();
    // The agent's own client, as `leaseway agent` makes it: three periods per request.
    let etcd = std::sync::Arc::new(
        leaseway_store::EtcdKv::connect(
            leaseway_store::shared_runtime().unwrap(),
            std::slice::from_ref(&_etcd.client_url),
        )
        .unwrap(),
    );
    let kv: std::sync::Arc<dyn leaseway_store::Kv> = etcd.clone();
    let (server, car) = fake_car_at(0.6, 0.3);
    let mut agent = agent_for(&server, &kv);
    etcd.set_retry_budget(Duration::from_millis(300));
    for _ in 0..3 {
        assert!(matches!(agent.tick(), Tick::Drove(..)), "a good car drives");
        std::thread::sleep(Duration::from_millis(50));
    }
    // etcd goes away: every period still ends within its budget, and stops the car.
    _etcd.stop();
    car.lock().unwrap().speeds.clear();
    for _ in 0..5 {
        let began = std::time::Instant::now();
        agent.tick();
        assert!(
            began.elapsed() < Duration::from_secs(2),
            "a period took {:?} with etcd gone",
            began.elapsed()
        );
    }
    let speeds = car.lock().unwrap().speeds.clone();
    assert!(!speeds.is_empty(), "no command while etcd was gone");
    assert!(speeds.iter().all(|v| *v == 0.0), "{speeds:?}");
}
