//! `leaseway perceive` end to end: a recording (the demo's composited frames, the format
//! `hil/qcar_agent.py --record` writes) through the real model on its detector thread.
//! Needs `scripts/model.sh` (CI runs it).

mod common;
use common::{leaseway, text, tmp};
use std::path::Path;

/// `leaseway perceive REC ARGS... --json REC.json`: must succeed; its JSON and its output.
fn perceive(rec: &Path, args: &[&str]) -> (serde_json::Value, String) {
    let json = rec.with_extension("json");
    let mut all = vec!["perceive", rec.to_str().unwrap()];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--json", json.to_str().unwrap()]);
    let o = leaseway(&all);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("| recording | frames |"), "{}", text(&o));
    let v = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    (v, text(&o))
}

#[test]
fn the_demo_recording_is_perceived_and_the_walking_person_is_tracked_where_it_walks() {
    let rec = tmp("perceive-demo").join("rec");
    let (v, _) = perceive(&rec, &["--make-demo", "--demo-frames", "12"]);
    let c = &v["counts"];
    assert_eq!(c["offered"], 12, "{c}");
    let (perceived, dropped) = (
        c["perceived"].as_u64().unwrap(),
        c["dropped"].as_u64().unwrap(),
    );
    assert_eq!(perceived + dropped, 12, "{c}");
    assert!(perceived >= 2, "{c}");
    // The person walks 1 m ahead of the front camera (x = 1.2), from y = 0.6 to the right
    // at 0.3 m/s; the car stands 1.5 m off the left camera.
    let frames = v["perceived"].as_array().unwrap();
    let last = frames.last().unwrap();
    let t = last["t"].as_f64().unwrap();
    let tracks = last["tracks"].as_array().unwrap();
    let person = tracks
        .iter()
        .find(|x| x["class"] == "person")
        .unwrap_or_else(|| panic!("no person track at t = {t}: {last}"));
    let (x, y) = (
        person["pos"][0].as_f64().unwrap(),
        person["pos"][1].as_f64().unwrap(),
    );
    let want_y = 0.6 - 0.3 * t;
    assert!(
        (x - 1.2).abs() < 0.15 && (y - want_y).abs() < 0.15,
        "person at ({x}, {y}), truth (1.2, {want_y}) at t = {t}"
    );
    assert!(tracks.iter().any(|x| x["class"] == "car"), "{last}");
}

#[test]
fn as_fast_as_it_loads_every_frame_is_perceived_or_dropped_and_the_newest_is_perceived() {
    let rec = tmp("perceive-fast").join("rec");
    let (v, _) = perceive(
        &rec,
        &["--make-demo", "--demo-frames", "20", "--speed", "0"],
    );
    let c = &v["counts"];
    assert_eq!(c["offered"], 20, "{c}");
    // How many are dropped depends on how fast frames load against the model (a debug
    // build decodes JPEGs slower than ONNX Runtime infers): the mailbox's own test pins
    // the dropping down; here every frame is accounted for.
    let (p, dr) = (
        c["perceived"].as_u64().unwrap(),
        c["dropped"].as_u64().unwrap(),
    );
    assert_eq!(p + dr, 20, "{c}");
    // The newest frame is always perceived.
    let last = v["perceived"].as_array().unwrap().last().unwrap()["t"]
        .as_f64()
        .unwrap();
    assert!((last - 1.9).abs() < 1e-9, "last perceived frame at {last}");
}

#[test]
fn a_bad_recording_is_refused_with_the_line_and_a_bad_image_skips_its_frame() {
    let d = tmp("perceive-bad");
    let rec = d.join("rec");
    let o = leaseway(&[
        "perceive",
        rec.to_str().unwrap(),
        "--make-demo",
        "--demo-frames",
        "3",
        "--speed",
        "0",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let index = rec.join("frames.jsonl");
    let good = std::fs::read_to_string(&index).unwrap();
    // A line that is not a frame: refused, naming the file and line.
    std::fs::write(&index, format!("{good}{{\"t\": 1.0, \"pose\": [0, 0]}}\n")).unwrap();
    let o = leaseway(&["perceive", rec.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("frames.jsonl:4:"), "{}", text(&o));
    // An image that does not decode: that frame is skipped and said, the others perceived.
    std::fs::write(&index, &good).unwrap();
    std::fs::write(rec.join("000001/front.jpg"), b"not a jpeg").unwrap();
    let (v, out) = perceive(&rec, &[]);
    assert!(out.contains("skipped frame at t = 0.100 s"), "{out}");
    assert_eq!(v["counts"]["offered"], 2, "{}", v["counts"]);
}
