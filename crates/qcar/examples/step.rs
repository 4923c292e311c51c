//! Step response of the speed controller: `cargo run -p leaseway-qcar --example step -- KP KI TARGET`.
use leaseway_qcar::*;
fn main() {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|x| x.parse().expect("numbers: KP KI TARGET"))
        .collect();
    let gains = SpeedGains {
        k_ff: 0.1,
        k_p: args[0],
        k_i: args[1],
        mode: SpeedMode::FeedForwardPi,
    };
    let mut car = SimQcar::new(
        "q",
        QcarParams::default(),
        Lane::new(vec![[0.0, 0.0], [30.0, 0.0]]),
        0.0,
        gains,
        1,
    );
    car.target_speed = args[2];
    let mut w = QcarWorld::new();
    w.add_qcar(
        car,
        Pose {
            x: 0.0,
            y: 0.0,
            heading: 0.0,
        },
    );
    let (mut peak, mut settle) = (0.0f64, None);
    while w.time < 4.0 {
        w.step(0.01);
        let v = w.cars().next().unwrap().true_speed;
        peak = peak.max(v);
        if (v - args[2]).abs() > 0.02 {
            settle = None
        } else if settle.is_none() {
            settle = Some(w.time)
        }
    }
    println!(
        "kp {} ki {} target {}: peak {:.3} settles {:?} final {:.4}",
        args[0],
        args[1],
        args[2],
        peak,
        settle,
        w.cars().next().unwrap().true_speed
    );
}
