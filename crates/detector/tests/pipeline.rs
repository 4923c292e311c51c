//! The whole perception on frames through the real model: composited frames (photo crops
//! at known bearings) and a lidar scan of the same scene go in; positioned, tracked cars
//! and persons must come out where the scene has them. Needs `scripts/model.sh` (CI runs
//! it): a missing model, runtime or photo fails these tests.

use image::RgbImage;
use leaseway_core::{OrientedBox, Vec2};
use leaseway_detector::pipeline::FrameError;
use leaseway_detector::render::{blank_frame, paste, Sprites};
use leaseway_detector::{CarFrame, Detector, DetectorConfig, DetectorThread, FramePipeline};
use leaseway_perception::{
    CameraRig, FusionConfig, LidarSpec, ObjectClass, Scan, Scene, SceneBody, TrackerConfig,
};
use rand::SeedableRng;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn pipeline(tile: bool) -> FramePipeline {
    let det = Detector::load(&DetectorConfig::project(&root()))
        .expect("the project's model (run scripts/model.sh)");
    let rig = CameraRig::qcar(1.0);
    let fusion = FusionConfig::nominal(&rig, 1.0);
    FramePipeline::new(det, rig, fusion, TrackerConfig::scaled(1.0), tile)
}

/// A car at the origin heading +x; a person 1 m from its front camera, 15 degrees to the
/// left; a car 1.5 m from its left camera, 10 degrees right of that camera's axis.
struct World {
    frames: Vec<RgbImage>,
    scan: Scan,
    person: Vec2,
    car: Vec2,
}

fn world() -> World {
    let rig = CameraRig::qcar(1.0);
    let sprites = Sprites::from_darknet_photos(&root().join(".cache/darknet/data"))
        .expect("Debian's darknet photos (run scripts/model.sh)");
    let at = |cam: usize, ccw_deg: f64, range: f64| {
        let (p, axis) = rig.pose(cam, Vec2::new(0.0, 0.0), 0.0);
        p + Vec2::from_heading(axis + ccw_deg.to_radians()) * range
    };
    let (person, car) = (at(0, 15.0, 1.0), at(1, -10.0, 1.5));
    let mut frames: Vec<RgbImage> = rig.cameras.iter().map(blank_frame).collect();
    // Bearings on the frames are clockwise, as the paper's pixel line.
    paste(&mut frames[0], &rig.cameras[0], &sprites.person, -15.0, 200);
    paste(&mut frames[1], &rig.cameras[1], &sprites.car, 10.0, 150);
    // The lidar sees the same two bodies: a person 0.2 m across, a car broadside (1.4 m
    // of it facing the camera, as wide as its sprite's box).
    let facing = |p: Vec2, half_across: f64, half_deep: f64| {
        let towards = (p - Vec2::new(0.0, 0.0)) * (1.0 / p.norm());
        OrientedBox {
            center: p,
            axis: towards,
            half_len: half_deep,
            half_width: half_across,
        }
    };
    let body = |id: &str, class, obb| SceneBody {
        id: id.into(),
        class: Some(class),
        obb,
        height: 0.15,
    };
    let scene = Scene {
        bodies: vec![
            body("person", ObjectClass::Person, facing(person, 0.1, 0.02)),
            body("car", ObjectClass::Car, facing(car, 0.7, 0.1)),
        ],
    };
    let spec = LidarSpec {
        noise_m: 0.0,
        dropout: 0.0,
        ..LidarSpec::default()
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let scan = Scan::simulate(&spec, &scene, Vec2::new(0.0, 0.0), 0.0, None, &mut rng);
    World {
        frames,
        scan,
        person,
        car,
    }
}

fn car_frame(w: &World, t: f64) -> CarFrame {
    CarFrame {
        t,
        frames: w.frames.clone(),
        scan: w.scan.clone(),
        pos: Vec2::new(0.0, 0.0),
        heading: 0.0,
        known: Vec::new(),
    }
}

#[test]
fn a_person_and_a_car_on_real_frames_come_out_positioned_and_tracked_where_they_are() {
    let w = world();
    let mut p = pipeline(true);
    let mut last = None;
    for i in 0..3 {
        last = Some(p.frame(car_frame(&w, i as f64 * 0.1)).unwrap());
    }
    let r = last.unwrap();
    // The model saw the person in the front camera and the car in the left one.
    assert!(
        r.detections
            .iter()
            .any(|d| d.camera == 0 && d.class == ObjectClass::Person),
        "{:?}",
        r.detections
    );
    assert!(
        r.detections
            .iter()
            .any(|d| d.camera == 1 && d.class == ObjectClass::Car),
        "{:?}",
        r.detections
    );
    // Fusion put them where they are (the near surface plus the class's depth), and the
    // model's doubles were merged: one object of each.
    let of = |c: ObjectClass| r.objects.iter().filter(move |o| o.class == c);
    assert_eq!(of(ObjectClass::Person).count(), 1, "{:?}", r.objects);
    assert_eq!(of(ObjectClass::Car).count(), 1, "{:?}", r.objects);
    let person = of(ObjectClass::Person).next().unwrap().pos;
    let car = of(ObjectClass::Car).next().unwrap().pos;
    assert!(
        (person - w.person).norm() < 0.1,
        "person at {person:?}, truth {:?}",
        w.person
    );
    assert!(
        (car - w.car).norm() < 0.15,
        "car at {car:?}, truth {:?}",
        w.car
    );
    // Three frames: both are confirmed tracks, standing still.
    assert_eq!(r.tracks.len(), 2, "{:?}", r.tracks);
    for t in &r.tracks {
        assert!(t.vel[0].hypot(t.vel[1]) < 0.2, "{t:?}");
    }
    assert!(r.inference_ms > 0.0);
}

#[test]
fn one_inference_per_camera_finds_the_same_objects_as_the_tiled_one() {
    let w = world();
    let mut p = pipeline(false);
    let r = p.frame(car_frame(&w, 0.0)).unwrap();
    let mut classes: Vec<ObjectClass> = r.objects.iter().map(|o| o.class).collect();
    classes.sort();
    assert_eq!(classes, vec![ObjectClass::Car, ObjectClass::Person]);
}

#[test]
fn bad_frames_are_refused_with_the_reason_and_the_pipeline_goes_on() {
    let w = world();
    let mut p = pipeline(true);
    let mut f = car_frame(&w, 0.0);
    f.frames.pop();
    let e = p.frame(f).unwrap_err();
    assert!(matches!(e, FrameError::Frames(_)), "{e}");
    assert!(e.to_string().contains("3 frames for a rig of 4"), "{e}");
    let mut f = car_frame(&w, 0.0);
    f.frames[2] = RgbImage::new(640, 480);
    let e = p.frame(f).unwrap_err().to_string();
    assert!(e.contains("frame 2 (rear) is 640x480"), "{e}");
    let mut f = car_frame(&w, 0.0);
    f.scan.ranges.clear();
    assert!(p
        .frame(f)
        .unwrap_err()
        .to_string()
        .contains("empty lidar scan"));
    let mut f = car_frame(&w, 0.0);
    f.heading = f64::NAN;
    assert!(matches!(p.frame(f).unwrap_err(), FrameError::Pose(..)));
    // NaN ranges are dropped and counted; the frame is perceived.
    let mut f = car_frame(&w, 0.1);
    f.scan.ranges[0] = f64::NAN;
    f.scan.ranges[1] = -1.0;
    let r = p.frame(f).unwrap();
    assert_eq!(r.lidar_rejected, 2);
    assert_eq!(r.objects.len(), 2);
}

#[test]
fn the_detector_thread_never_holds_up_the_sensor_side_and_perceives_the_newest_frame() {
    let w = world();
    let th = DetectorThread::start(pipeline(true));
    // Thirty frames back to back (a 42 ms model cannot keep up): none waits.
    for i in 0..30 {
        th.offer(car_frame(&w, i as f64 * 0.1));
    }
    // And one it cannot use: skipped and counted, the thread goes on.
    let mut bad = car_frame(&w, 3.0);
    bad.frames.clear();
    th.offer(bad);
    th.offer(car_frame(&w, 3.1));
    let (counts, last) = th.finish();
    assert_eq!(counts.offered, 32);
    assert!(counts.dropped > 0, "{counts:?}");
    assert_eq!(
        counts.perceived + counts.failed + counts.dropped,
        32,
        "{counts:?}"
    );
    // The last frame is always perceived (the detector takes the newest).
    let last = last.expect("a result");
    assert!((last.t - 3.1).abs() < 1e-9, "newest result at {}", last.t);
    assert_eq!(last.objects.len(), 2);
}
