//! Prints the lease table and commands step by step for the two-car experiment:
//! `cargo run -p leaseway-core --example trace [grid]`.
use leaseway_core::*;
fn main() {
    let grid = std::env::args().nth(1).as_deref() == Some("grid");
    let layout = if grid { BlockLayout::Grid { n: 2 } } else { BlockLayout::Single };
    let ix = Intersection::build(IntersectionSpec::lab(layout)).unwrap();
    let cfg = SchedulerConfig::lab(Policy::Lease);
    let sched = Scheduler::new(ix.clone(), cfg.clone()).unwrap();
    let mut w = PointMassWorld::new();
    let south = ix.find_path(Approach::South, 0, Turn::Straight).unwrap().id;
    let west = ix.find_path(Approach::West, 0, Turn::Straight).unwrap().id;
    w.spawn("car1", ParticipantKind::V2v, south, 0.35, 0.3, cfg.limits, cfg.v2v_footprint);
    w.spawn("car2", ParticipantKind::V2v, west, 0.35, 0.3, cfg.limits, cfg.v2v_footprint);
    let mut table = LeaseTable::new(ix.blocks.len());
    while w.now < Time(12_000) {
        let d = sched.decide(w.now, &w.active(), &table);
        for e in &d.events { println!("{} {:?} {}", w.now, e.kind, e.owner); }
        if !d.events.is_empty() || w.now.0 % 500 == 0 {
            for c in &d.commands { let b = w.bodies.iter().find(|b| b.p.id == c.id).unwrap(); println!("  {} {} s={:.3} v={:.3} cmd={:.3} {:?} {:?}", w.now, c.id, b.p.s, b.p.speed, c.speed, c.reason, c.phase); }
            for (i, bl) in d.table.blocks.iter().enumerate() { for l in &bl.leases { println!("    blk{} {} {}..{}", i, l.owner, l.window.start, l.window.end); } }
        }
        table = d.table;
        w.step(&ix, Dur::ms(50), &d.commands);
    }
}
