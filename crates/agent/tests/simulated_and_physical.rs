//! A simulated car's agent (its approach known from its SUMO route) and a physical car's
//! (its approach read from its heading, its path kept from the first fix) fed the same
//! inputs give the same outputs, period by period, through a real guarded lease step on
//! the in-memory table, while two cars cross the lab intersection at right angles.

use leaseway_agent::{Fix, LeaseAgent, Next, Perceived, Ready, SpeedCommand};
use leaseway_core::{
    Approach, BlockLayout, Intersection, IntersectionSpec, ParticipantId, Policy, Scheduler,
    SchedulerConfig, Time, Turn,
};
use leaseway_store::{Layout, LeaseStore, MemoryKv, OpCounts};
use std::sync::Arc;

/// One period's outputs of one car's agent.
#[derive(Debug, PartialEq)]
struct Out {
    ready: Ready<'static>,
    command: SpeedCommand,
}

/// Two cars from the south and the west, each driven at what its agent commands; the
/// fixes are 50 ms old (a physical car's reading), so the agent dead-reckons.
fn run(make: impl Fn(&str, Approach) -> LeaseAgent) -> Vec<Out> {
    let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Grid { n: 2 })).unwrap();
    let sched = Scheduler::new(ix.clone(), SchedulerConfig::lab(Policy::Lease)).unwrap();
    let store = LeaseStore::new(
        Arc::new(MemoryKv::new()),
        Layout {
            prefix: "/t".into(),
        },
        ix.clone(),
    );
    let mut ops = OpCounts::default();
    let cars = [("s", Approach::South), ("w", Approach::West)];
    let mut agents: Vec<LeaseAgent> = cars.iter().map(|(id, a)| make(id, *a)).collect();
    let paths: Vec<_> = cars
        .iter()
        .map(|(_, a)| ix.find_path(*a, 0, Turn::Straight).unwrap().clone())
        .collect();
    let mut s = [0.2, 0.3];
    let mut v = [0.3, 0.3];
    let dt = 0.1;
    let mut out = Vec::new();
    for step in 0..400 {
        let now = Time::from_secs(step as f64 * dt);
        for (i, agent) in agents.iter_mut().enumerate() {
            if agent.released() {
                continue;
            }
            let (pos, dir) = paths[i].line.pose_at(s[i]);
            let fix = Fix {
                pos,
                dir,
                speed: v[i],
                at: Time::from_secs(now.secs() - 0.05),
                s: None,
            };
            let period = agent.place(&sched, now, fix, None).expect("on its path");
            let perceived: [Perceived; 0] = [];
            let ready = agent.ready(&sched, &period, &perceived, &[]);
            let command = match &ready.next {
                Next::Command(c) => *c,
                Next::Lease(ps) => {
                    let d = store.step(&sched, now, ps, 20, &mut ops).unwrap();
                    agent.decided(&period, &d)
                }
            };
            let v_max = sched.config().limits.v_max;
            v[i] = match command {
                SpeedCommand::Cruise | SpeedCommand::Released => v_max,
                SpeedCommand::AtMost(x) => x.min(v_max),
                SpeedCommand::Follow(x) | SpeedCommand::Emergency(x) => x,
            };
            s[i] += v[i] * dt;
            out.push(Out {
                ready: Ready {
                    surroundings: Vec::new(),
                    ..ready
                },
                command,
            });
        }
    }
    assert!(
        agents.iter().all(|a| a.released()),
        "both cars cross and release their leases within 40 s"
    );
    out
}

#[test]
fn a_simulated_and_a_physical_cars_agent_decide_alike() {
    let simulated =
        run(|id, from| LeaseAgent::new(ParticipantId::from(id), Some(from), Turn::Straight));
    let physical = run(|id, _| {
        let mut a = LeaseAgent::new(ParticipantId::from(id), None, Turn::Straight);
        a.keep_path();
        a
    });
    assert_eq!(simulated.len(), physical.len());
    for (i, (a, b)) in simulated.iter().zip(&physical).enumerate() {
        assert_eq!(a, b, "period {i}");
    }
    // The run exercised every part of the agent: leases followed, then released.
    assert!(simulated
        .iter()
        .any(|o| matches!(o.command, SpeedCommand::Follow(_))));
    assert!(simulated
        .iter()
        .any(|o| o.command == SpeedCommand::Released));
    // One car slowed for the other: their leases were contended.
    assert!(simulated
        .iter()
        .any(|o| matches!(o.command, SpeedCommand::Follow(x) if x < 0.29)));
}
