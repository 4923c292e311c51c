//! The QCar model against the paper's requirements: it holds a speed (FF+PI faster and
//! closer than FF only), goes straight once trimmed, knows its position, stops short.

use leaseway_qcar::*;

const TARGET: f64 = 0.5;

fn straight() -> Lane {
    Lane::new(vec![[0.0, 0.0], [30.0, 0.0]])
}

fn world(params: QcarParams, gains: SpeedGains, trim: f64) -> QcarWorld {
    let mut car = SimQcar::new("q", params, straight(), 0.0, gains, 7);
    car.trim = trim;
    let mut w = QcarWorld::new();
    w.add_qcar(
        car,
        Pose {
            x: 0.0,
            y: 0.0,
            heading: 0.0,
        },
    );
    w
}

fn ff_only() -> SpeedGains {
    SpeedGains {
        mode: SpeedMode::FeedForward,
        ..SpeedGains::default()
    }
}

/// Time until the speed stays within `band` of the target for good, and the speed
/// error at the end, over `secs`.
fn step_response(
    params: QcarParams,
    gains: SpeedGains,
    secs: f64,
    band: f64,
) -> (Option<f64>, f64) {
    let mut w = world(params, gains, 0.0);
    w.car_mut("q").unwrap().target_speed = TARGET;
    let mut settled: Option<f64> = None;
    while w.time < secs {
        w.step(0.01);
        let v = w.cars().next().unwrap().true_speed;
        if (v - TARGET).abs() <= band {
            settled.get_or_insert(w.time);
        } else {
            settled = None;
        }
    }
    let err = w.cars().next().unwrap().true_speed - TARGET;
    (settled, err)
}

#[test]
fn ff_plus_pi_settles_faster_and_closer_than_feed_forward_only() {
    let band = 0.02;
    let (pi, pi_err) = step_response(QcarParams::default(), SpeedGains::default(), 6.0, band);
    let (ff, ff_err) = step_response(QcarParams::default(), ff_only(), 6.0, band);
    eprintln!("step 0 -> {TARGET} m/s, band {band}: FF+PI settles at {pi:?} s, error {pi_err:+.4} m/s; FF only settles at {ff:?} s, error {ff_err:+.4} m/s");
    let pi = pi.expect("FF+PI settles within 2 cm/s");
    assert!(pi < 1.5, "FF+PI settles in {pi:.2} s (want < 1.5 s)");
    assert!(
        pi_err.abs() < 0.01,
        "FF+PI holds within 1 cm/s, off by {pi_err:.4}"
    );
    // The motor gives 9.5 x duty, not the 10 x that k_ff = 0.1 assumes: FF alone
    // settles off target, or later.
    assert!(
        ff.is_none_or(|t| t > pi),
        "FF only settled at {ff:?}, FF+PI at {pi:.2}"
    );
    assert!(
        ff_err.abs() > 2.0 * pi_err.abs(),
        "FF error {ff_err:.4} vs FF+PI {pi_err:.4}"
    );
}

#[test]
fn speed_is_held_as_the_battery_sags() {
    // A disturbance the feed-forward cannot know: the battery drops 1 V over the run.
    let mut p = QcarParams::default();
    p.imperfections.battery_sag_v_per_s = 0.1;
    let (_, pi_err) = step_response(p.clone(), SpeedGains::default(), 10.0, 0.02);
    let (_, ff_err) = step_response(p, ff_only(), 10.0, 0.02);
    eprintln!("after 10 s of 0.1 V/s sag: FF+PI error {pi_err:+.4} m/s, FF only {ff_err:+.4} m/s");
    assert!(pi_err.abs() < 0.015, "FF+PI under sag off by {pi_err:.4}");
    assert!(
        ff_err < -0.03,
        "FF only loses speed as the battery sags: {ff_err:.4}"
    );
}

#[test]
fn a_drifting_car_goes_straight_once_trimmed() {
    let p = QcarParams {
        imperfections: Imperfections::typical(),
        ..QcarParams::default()
    };
    let gains = SpeedGains::default();
    let (trim, measured) = calibrate_trim(&p, gains);
    assert!(
        (measured - p.imperfections.drift_curvature_per_m).abs() < 0.02,
        "measured drift {measured:.3} 1/m"
    );
    // Across the 4.5 m mat, open loop (wheels fixed at the trim, no lane following).
    let lateral = |trim: f64| {
        let mut w = world(p.clone(), gains, 0.0);
        let c = w.car_mut("q").unwrap();
        c.steer_override = Some(trim);
        c.target_speed = TARGET;
        while w.pose("q").unwrap().x < 4.5 && w.time < 30.0 {
            w.step(0.05);
        }
        w.pose("q").unwrap().y.abs()
    };
    let untrimmed = lateral(0.0);
    let trimmed = lateral(trim);
    eprintln!("over the mat: untrimmed {untrimmed:.3} m, trimmed {trimmed:.3} m lateral");
    assert!(
        untrimmed > 0.5,
        "without trim it drifts {untrimmed:.3} m over the mat"
    );
    assert!(
        trimmed < 0.05,
        "with trim it stays within 5 cm: {trimmed:.3} m"
    );
    // And with lane following plus trim, closer still.
    let mut w = world(p, gains, trim);
    w.car_mut("q").unwrap().target_speed = TARGET;
    let mut worst: f64 = 0.0;
    while w.pose("q").unwrap().x < 4.5 {
        w.step(0.05);
        worst = worst.max(w.pose("q").unwrap().y.abs());
    }
    eprintln!("lane following with trim: worst lateral error {worst:.4} m");
    assert!(worst < 0.02, "lane following with trim: {worst:.3} m");
}

#[test]
fn odometry_over_ten_metres_is_within_two_percent() {
    let p = QcarParams {
        imperfections: Imperfections::typical(),
        ..QcarParams::default()
    };
    let mut w = world(p, SpeedGains::default(), 0.0);
    w.car_mut("q").unwrap().target_speed = TARGET;
    while w.cars().next().unwrap().true_distance < 10.0 {
        w.step(0.05);
    }
    let c = w.cars().next().unwrap();
    let err = c.odometry.s - c.true_distance;
    eprintln!("odometry over {:.2} m: error {err:+.3} m", c.true_distance);
    assert!(
        err.abs() < 0.2,
        "odometry off by {err:.3} m over {:.2} m",
        c.true_distance
    );
    // Worn tires (1.5% smaller) make the nominal-diameter odometry over-count.
    assert!(err > 0.05, "the tire error shows: {err:.3} m");
}

#[test]
fn emergency_stop_from_half_a_metre_per_second_is_short() {
    let mut w = world(QcarParams::default(), SpeedGains::default(), 0.0);
    w.car_mut("q").unwrap().target_speed = TARGET;
    w.step(3.0);
    let x0 = w.pose("q").unwrap().x;
    assert!((w.cars().next().unwrap().true_speed - TARGET).abs() < 0.02);
    w.car_mut("q").unwrap().emergency = true;
    w.step(1.0);
    let c = w.cars().next().unwrap();
    assert_eq!(c.true_speed, 0.0, "stopped");
    let d = w.pose("q").unwrap().x - x0;
    eprintln!("emergency stop from {TARGET} m/s: {d:.3} m");
    assert!(d < 0.06, "stopping distance {d:.3} m (want < 6 cm)");
    assert!(d > 0.01, "a real stop takes some distance: {d:.3} m");
}

#[test]
fn same_seed_same_trajectory() {
    let run = |seed: u64| {
        let p = QcarParams {
            imperfections: Imperfections::typical(),
            ..QcarParams::default()
        };
        let mut car = SimQcar::new("q", p, straight(), 0.0, SpeedGains::default(), seed);
        car.target_speed = TARGET;
        let mut w = QcarWorld::new();
        w.add_qcar(
            car,
            Pose {
                x: 0.0,
                y: 0.0,
                heading: 0.0,
            },
        );
        w.add_static_box(
            "wall",
            Pose {
                x: 3.0,
                y: 0.0,
                heading: 0.0,
            },
            0.1,
            1.0,
        );
        w.step(8.0);
        let c = w.cars().next().unwrap();
        (w.pose("q").unwrap(), c.odometry.s, w.contacts.clone())
    };
    let (a, b) = (run(1), run(1));
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
    assert_eq!(a.2, b.2);
    assert_eq!(a.2.len(), 1, "it hit the wall once: {:?}", a.2);
    assert_eq!((a.2[0].a.as_str(), a.2[0].b.as_str()), ("q", "wall"));
    assert_ne!(run(2).1, a.1, "another seed, another encoder noise");
}

#[test]
fn a_kinematic_vehicle_pushing_into_a_qcar_is_a_collision() {
    let mut w = world(QcarParams::default(), SpeedGains::default(), 0.0);
    for i in 0..100 {
        let x = 2.0 - 0.02 * i as f64;
        w.set_kinematic(
            "sumo.car",
            Pose {
                x,
                y: 0.0,
                heading: std::f64::consts::PI,
            },
            0.45,
            0.2,
        );
        w.step(0.02);
    }
    assert!(
        w.contacts.iter().any(|c| c.a == "q" && c.b == "sumo.car"),
        "{:?}",
        w.contacts
    );
    w.remove_kinematic("sumo.car");
    assert!(w.kinematic_names().is_empty());
}

#[test]
fn out_of_range_parameters_are_rejected_with_the_field() {
    let bad = |f: fn(&mut QcarParams)| {
        let mut p = QcarParams::default();
        f(&mut p);
        p.validate().unwrap_err()
    };
    assert!(QcarParams::default().validate().is_ok());
    assert_eq!(bad(|p| p.mass_kg = -2.7).field, "mass_kg");
    assert_eq!(
        bad(|p| p.steering_limit_deg = 95.0).field,
        "steering_limit_deg"
    );
    assert_eq!(bad(|p| p.wheelbase_m = 0.0).field, "wheelbase_m");
    assert_eq!(bad(|p| p.mass_kg = f64::NAN).field, "mass_kg");
    let e = bad(|p| p.imperfections.battery_start_v = 9.0);
    assert!(
        e.to_string().contains("battery_start_v") && e.to_string().contains("3S LiPo"),
        "{e}"
    );
}

#[test]
fn quanser_encoder_constant() {
    let m = QcarParams::default().metres_per_count();
    assert!((m - 6.87e-6).abs() < 0.01e-6, "{m:e} m per count");
}
