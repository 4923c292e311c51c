//! `leaseway bench --qcars N`: N simulated QCars with 500 Hz physics, their speed
//! controllers and odometry; real-time factor and cost per car per simulated second,
//! against one QCar measured in the same run.

use anyhow::Result;
use leaseway_qcar::*;
use std::time::Instant;

/// Wall seconds to simulate `n` QCars for `secs` simulated seconds.
fn measure(n: usize, secs: f64) -> f64 {
    let mut w = QcarWorld::new();
    for i in 0..n {
        // Parallel lanes 0.4 m apart, cars staggered: every car drives, none collide.
        let y = 0.4 * i as f64;
        let lane = Lane::new(vec![[0.0, y], [100.0, y]]);
        let p = QcarParams {
            imperfections: Imperfections::typical(),
            ..QcarParams::default()
        };
        let mut car = SimQcar::new(
            &format!("q{i}"),
            p,
            lane,
            0.0,
            SpeedGains::default(),
            i as u64,
        );
        car.target_speed = 0.3 + 0.01 * (i % 10) as f64;
        w.add_qcar(
            car,
            Pose {
                x: 0.0,
                y,
                heading: 0.0,
            },
        );
    }
    let t0 = Instant::now();
    // Co-simulation steps of 0.1 s, each 50 physics substeps.
    let mut t = 0.0;
    while t < secs {
        w.step(0.1);
        t += 0.1;
    }
    let wall = t0.elapsed().as_secs_f64();
    assert!(
        w.contacts.is_empty(),
        "bench cars collided: {:?}",
        w.contacts.first()
    );
    wall
}

pub fn run(n: usize, secs: f64) -> Result<()> {
    let one = measure(1, secs);
    let many = measure(n, secs);
    println!(
        "QCar physics ({:.0} Hz substeps, {secs:.0} s simulated)",
        1.0 / SUBSTEP_S
    );
    println!(
        "| cars | wall s | real-time factor | us per car per simulated s | vs 1 car, per car |"
    );
    println!("|---:|---:|---:|---:|---:|");
    for (k, wall) in [(1usize, one), (n, many)] {
        let per = wall / (k as f64 * secs) * 1e6;
        let ratio = (wall / k as f64) / one;
        println!(
            "| {k} | {wall:.3} | {:.1}x | {per:.1} | {ratio:.2}x |",
            secs / wall
        );
    }
    Ok(())
}
