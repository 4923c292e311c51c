//! The real model through the real ONNX Runtime on Debian's darknet photos. Needs
//! `scripts/model.sh` (CI runs it): a missing model or runtime fails these tests.

use leaseway_detector::{tile_frames, untile, DetectError, Detector, DetectorConfig};
use std::collections::BTreeSet;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn photo(name: &str) -> PathBuf {
    root().join(".cache/darknet/data").join(name)
}

fn detector() -> Detector {
    Detector::load(&DetectorConfig::project(&root()))
        .expect("the project's model (run scripts/model.sh)")
}

fn classes(d: &[leaseway_detector::Detection]) -> BTreeSet<String> {
    d.iter().map(|d| d.name.clone()).collect()
}

#[test]
fn the_dog_photo_has_a_dog_and_a_car_and_the_person_photo_a_person() {
    let mut det = detector();
    assert_eq!(det.input, (416, 416));
    assert_eq!(det.names.len(), 80);
    let img = Detector::read_image(&photo("dog.jpg")).unwrap();
    let d = det.detect(&img).unwrap();
    let c = classes(&d);
    assert!(c.contains("dog") && c.contains("car"), "{d:?}");
    // The car is in the upper right of dog.jpg (768 x 576).
    let car = d.iter().find(|d| d.name == "car").unwrap();
    assert!(car.bbox[0] > 384.0 && car.bbox[3] < 288.0, "{car:?}");
    let d = det
        .detect(&Detector::read_image(&photo("person.jpg")).unwrap())
        .unwrap();
    assert!(classes(&d).contains("person"), "{d:?}");
}

#[test]
fn four_tiled_camera_frames_give_each_camera_its_own_objects() {
    let mut det = detector();
    let dog = image::imageops::resize(
        &Detector::read_image(&photo("dog.jpg")).unwrap(),
        820,
        410,
        image::imageops::FilterType::Triangle,
    );
    let person = image::imageops::resize(
        &Detector::read_image(&photo("person.jpg")).unwrap(),
        820,
        410,
        image::imageops::FilterType::Triangle,
    );
    let blank = image::RgbImage::from_pixel(820, 410, image::Rgb([128, 128, 128]));
    let tiled = tile_frames(&[dog, blank.clone(), person, blank]).unwrap();
    let per = untile(det.detect(&tiled).unwrap(), 820.0, 410.0, 4);
    let of = |cam: usize| {
        per.iter()
            .filter(|t| t.camera == cam)
            .map(|t| t.det.name.clone())
            .collect::<BTreeSet<_>>()
    };
    // At a quarter of the pixels the dog photo's bicycle is what stands out.
    let dog_photo: BTreeSet<String> = ["bicycle", "dog", "car", "truck"].map(String::from).into();
    assert!(!of(0).is_empty() && of(0).is_subset(&dog_photo), "{per:?}");
    assert!(of(2).contains("person"), "{per:?}");
    assert!(
        of(1).is_empty() && of(3).is_empty(),
        "blank frames: {per:?}"
    );
    assert!(per
        .iter()
        .all(|t| t.det.bbox[2] <= 820.0 && t.det.bbox[3] <= 410.0));
}

#[test]
fn a_missing_or_corrupt_model_or_image_is_a_clear_error() {
    let dir = std::env::temp_dir().join(format!("leaseway-detector-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut cfg = DetectorConfig::project(&root());
    cfg.model = dir.join("none.onnx");
    let e = Detector::load(&cfg).unwrap_err();
    assert!(
        matches!(e, DetectError::Model { .. }) && e.to_string().contains("scripts/model.sh"),
        "{e}"
    );
    std::fs::write(dir.join("bad.onnx"), b"this is not a protobuf").unwrap();
    std::fs::write(dir.join("coco.names"), "person\ncar\n").unwrap();
    cfg.model = dir.join("bad.onnx");
    let e = Detector::load(&cfg).unwrap_err();
    assert!(matches!(e, DetectError::Model { .. }), "{e}");
    // The real model with a names file of two classes: its output does not fit.
    let mut cfg = DetectorConfig::project(&root());
    cfg.names = Some(dir.join("coco.names"));
    let e = Detector::load(&cfg).unwrap_err();
    assert!(
        matches!(e, DetectError::Shape { .. }) && e.to_string().contains("expected [1, N, 7]"),
        "{e}"
    );
    std::fs::write(dir.join("broken.jpg"), b"\xff\xd8\xff\xe0 truncated").unwrap();
    let e = Detector::read_image(&dir.join("broken.jpg")).unwrap_err();
    assert!(matches!(e, DetectError::Image { .. }), "{e}");
    let mut cfg = DetectorConfig::project(&root());
    cfg.runtime = Some(dir.join("libonnxruntime.so.0"));
    // The runtime loads once per process; a bad path is reported only if it is the first.
    let _ = Detector::load(&cfg);
    std::fs::remove_dir_all(&dir).ok();
}
