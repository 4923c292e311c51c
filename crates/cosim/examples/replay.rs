// Local dev tool (not committed): replays captured decisions, times decide.
use leaseway_core::*;
use std::io::BufRead;
fn main() {
    let cap = std::env::args().nth(1).unwrap();
    let sc =
        leaseway_cosim::scenario::Scenario::load(std::path::Path::new("scenarios/city-60.toml"))
            .unwrap();
    let sched = leaseway_cosim::run::scheduler_for(
        &sc,
        leaseway_cosim::scenario::PolicyName::parse("lease-grid").unwrap(),
    )
    .unwrap();
    let f = std::io::BufReader::new(std::fs::File::open(cap).unwrap());
    let mut items: Vec<(Time, Vec<Participant>, LeaseTable)> = Vec::new();
    for l in f.lines() {
        let v: serde_json::Value = serde_json::from_str(&l.unwrap()).unwrap();
        items.push((
            serde_json::from_value(v["now"].clone()).unwrap(),
            serde_json::from_value(v["ps"].clone()).unwrap(),
            serde_json::from_value(v["table"].clone()).unwrap(),
        ));
    }
    if std::env::var("INTERN").is_ok() {
        let mut pool: std::collections::HashMap<String, ParticipantId> = Default::default();
        let mut intern = |id: &mut ParticipantId| {
            *id = pool
                .entry(id.0.to_string())
                .or_insert_with(|| id.clone())
                .clone();
        };
        for (_, ps, t) in items.iter_mut() {
            for p in ps.iter_mut() {
                intern(&mut p.id);
            }
            for b in t.blocks.iter_mut() {
                for l in b.leases_mut().iter_mut() {
                    intern(&mut l.owner);
                }
            }
        }
    }
    // checksum of results, to verify bit-exactness across changes
    let mut h: u64 = 0;
    for (now, ps, t) in &items {
        let d = sched.decide(*now, ps, t);
        for c in &d.commands {
            h = h.wrapping_mul(31).wrapping_add(c.speed.to_bits()) ^ (c.emergency as u64);
        }
        let s = serde_json::to_string(&d.table).unwrap();
        for b in s.bytes() {
            h = h.wrapping_mul(131).wrapping_add(b as u64);
        }
        h = h.wrapping_add(d.events.len() as u64);
    }
    println!("checksum {h:x}");
    let reps: usize = std::env::var("REPS")
        .ok()
        .and_then(|x| x.parse().ok())
        .unwrap_or(15);
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t0 = std::time::Instant::now();
        for (now, ps, t) in &items {
            std::hint::black_box(sched.decide(*now, ps, t));
        }
        best = best.min(t0.elapsed().as_secs_f64());
    }
    println!(
        "{} decisions, best of {reps}: {:.1} ms total, {:.2} us per decision",
        items.len(),
        best * 1e3,
        best * 1e6 / items.len() as f64
    );
}
