//! `leaseway bench --perception`: simulated sensing + fusion + tracking per car per
//! 10 Hz frame in a city-scale scene of 60 cars and 20 pedestrians, against the same
//! lidar scan cast ray by ray against every body (the baseline, measured in the same
//! run); and the real detector's latency per tiled four-camera frame, when the model is
//! there (scripts/model.sh).

use anyhow::Result;
use leaseway_core::{OrientedBox, Rect, Vec2};
use leaseway_detector::{tile_frames, Detector, DetectorConfig};
use leaseway_perception::fusion::FusionStats;
use leaseway_perception::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

fn city_scene(rng: &mut ChaCha8Rng) -> Scene {
    let mut bodies = Vec::new();
    for i in 0..60 {
        // Cars queued on the four approaches, two lanes each.
        let arm = i % 4;
        let lane = (i / 4) % 2;
        let back = 12.0 + 7.0 * (i / 8) as f64;
        let (x, y) = (1.6 + 3.2 * lane as f64, -back);
        let a = arm as f64 * std::f64::consts::FRAC_PI_2;
        let p = Vec2::new(x, y).rotated(a);
        bodies.push(SceneBody {
            id: format!("c{i}"),
            class: Some(ObjectClass::Car),
            obb: OrientedBox {
                center: p,
                axis: Vec2::new(0.0, 1.0).rotated(a),
                half_len: 2.25,
                half_width: 0.9,
            },
            height: 1.5,
        });
    }
    for i in 0..20 {
        let p = Vec2::new(rng.gen_range(-12.0..12.0), rng.gen_range(-12.0..12.0));
        bodies.push(SceneBody {
            id: format!("p{i}"),
            class: Some(ObjectClass::Person),
            obb: OrientedBox {
                center: p,
                axis: Vec2::new(1.0, 0.0),
                half_len: 0.25,
                half_width: 0.25,
            },
            height: 1.7,
        });
    }
    for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
        bodies.push(SceneBody::wall(
            "b".into(),
            &Rect::from_corners(
                Vec2::new(sx * 11.0, sy * 11.0),
                Vec2::new(sx * 60.0, sy * 60.0),
            ),
            10.0,
        ));
    }
    Scene { bodies }
}

pub fn run() -> Result<()> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let scene = city_scene(&mut rng);
    let k = 10.0;
    let mut rig = CameraRig::qcar(k);
    rig.range_m = 60.0;
    let fusion = FusionConfig::nominal(&rig, k);
    let sensors = Sensors {
        lidar: LidarSpec::default().scaled(k),
        rig,
        fusion,
    };
    let lidar = &sensors.lidar;
    let frames = 30;
    let observers: Vec<usize> = (0..60).collect();
    // Every observer is connected: each one's footprint is known to the others.
    let known: Vec<_> = observers.iter().map(|&i| scene.bodies[i].obb).collect();
    // The pipeline: one fan of rays, the lidar scan, the cameras, fusion, tracking.
    let mut trackers: Vec<Tracker> = observers
        .iter()
        .map(|_| Tracker::new(TrackerConfig::scaled(k)))
        .collect();
    let mut stats = FusionStats::default();
    let mut tracks = 0usize;
    let t0 = Instant::now();
    for f in 0..frames {
        for (n, &i) in observers.iter().enumerate() {
            let b = &scene.bodies[i].obb;
            let heading = b.axis.y.atan2(b.axis.x);
            let frame = sensors.frame(
                &scene,
                b.center,
                heading,
                Some(i),
                &known,
                &mut rng,
                &mut stats,
            )?;
            let meas: Vec<(ObjectClass, Vec2)> =
                frame.objects.iter().map(|o| (o.class, o.pos)).collect();
            trackers[n].update(f as f64 * 0.1, &meas);
            tracks += trackers[n].confirmed().count();
        }
    }
    let pipeline_ms = t0.elapsed().as_secs_f64() * 1e3 / (frames * observers.len()) as f64;
    // Baseline: the scan alone, each of the 800 rays cast against every body.
    let t0 = Instant::now();
    let mut hits = 0usize;
    for _ in 0..frames.min(5) {
        for &i in &observers {
            let b = &scene.bodies[i].obb;
            for r in 0..lidar.points {
                let d = Vec2::from_heading(r as f64 * lidar.step());
                hits += scene.cast(b.center, d, lidar.range_m, Some(i)).is_some() as usize;
            }
        }
    }
    let brute_ms = t0.elapsed().as_secs_f64() * 1e3 / (frames.min(5) * observers.len()) as f64;
    println!("Simulated perception, city scale: {} bodies (60 cars, 20 pedestrians, 4 buildings), 60 observers, {frames} frames", scene.bodies.len());
    println!("| what | ms per car per frame | vs brute-force scan |");
    println!("|---|---:|---:|");
    println!("| lidar scan, every ray against every body (baseline) | {brute_ms:.3} | 1.00 |");
    println!(
        "| lidar + 4 cameras + fusion + tracking (leaseway) | {pipeline_ms:.3} | {:.2} |",
        pipeline_ms / brute_ms
    );
    println!("60 cars at 10 Hz need {:.1} ms of sensing per 100 ms of simulated time ({:.1}x real time on one core; target: faster than real time)", pipeline_ms * 60.0, 100.0 / (pipeline_ms * 60.0));
    println!("({} boxes, {} merged, {} without range, {tracks} confirmed track-frames, {hits} baseline hits)", stats.boxes, stats.merged, stats.no_range);
    // The real detector, one tiled frame of four 820 x 410 camera frames.
    let root = std::env::current_dir()?;
    match Detector::load(&DetectorConfig::project(&root)) {
        Ok(mut det) => {
            let frame = image::RgbImage::from_fn(820, 410, |x, y| {
                image::Rgb([(x % 256) as u8, (y % 256) as u8, ((x + y) % 256) as u8])
            });
            let tiled = tile_frames(&[frame.clone(), frame.clone(), frame.clone(), frame])
                .map_err(anyhow::Error::msg)?;
            det.detect(&tiled)?; // warm-up
            let n = 10;
            let t0 = Instant::now();
            for _ in 0..n {
                det.detect(&tiled)?;
            }
            let ms = t0.elapsed().as_secs_f64() * 1e3 / n as f64;
            println!("\nDetector ({:?}, ONNX Runtime CPU, 1 thread): {ms:.1} ms per tiled 1640 x 820 frame ({:.1} frames/s; the paper's loop: 10)", det.input, 1e3 / ms);
        }
        Err(e) => println!("\nDetector: not measured ({e})"),
    }
    Ok(())
}
