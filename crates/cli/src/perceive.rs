//! `leaseway perceive DIR`: the real-frame perception on a recording, replayed to a
//! detector thread at the recording's pace.

use crate::cli::PerceiveArgs;
use anyhow::Context;
use leaseway_detector::recording::{load_frame, read_index, write_demo};
use leaseway_detector::render::Sprites;
use leaseway_detector::{Detector, DetectorConfig, DetectorThread, FramePipeline, FrameResult};
use leaseway_perception::{CameraRig, FusionConfig, TrackerConfig};
use std::process::ExitCode;
use std::time::{Duration, Instant};

pub fn run(a: PerceiveArgs) -> anyhow::Result<ExitCode> {
    if !(a.speed >= 0.0 && a.speed.is_finite()) {
        anyhow::bail!("--speed must be >= 0, got {}", a.speed);
    }
    let root = std::env::current_dir()?;
    if a.make_demo {
        let photos = root.join(".cache/darknet/data");
        let sprites = Sprites::from_darknet_photos(&photos)
            .context("the demo's sprites (run scripts/model.sh)")?;
        write_demo(&a.recording, &sprites, a.demo_frames.max(1))
            .map_err(anyhow::Error::msg)
            .context("writing the demo recording")?;
        eprintln!(
            "wrote a demo recording of {} frames to {}",
            a.demo_frames.max(1),
            a.recording.display()
        );
    }
    let index = read_index(&a.recording)?;
    let mut cfg = DetectorConfig::project(&root);
    if let Some(m) = &a.model {
        cfg.model = m.clone();
    }
    let det = Detector::load(&cfg)?;
    let rig = CameraRig::qcar(1.0);
    let fusion = FusionConfig::nominal(&rig, 1.0);
    let th = DetectorThread::start(FramePipeline::new(
        det,
        rig,
        fusion,
        TrackerConfig::scaled(1.0),
        !a.no_tile,
    ));
    let bar = indicatif::ProgressBar::new(index.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} frames {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut results: Vec<FrameResult> = Vec::new();
    let mut skipped: Vec<String> = Vec::new();
    let collect =
        |th: &DetectorThread, results: &mut Vec<FrameResult>, skipped: &mut Vec<String>| {
            if let Some(r) = th.take_latest() {
                bar.suspend(|| println!("{}", line(&r)));
                results.push(r);
            }
            if let Some(e) = th.take_error() {
                skipped.push(e);
            }
        };
    let (t0, started) = (index[0].t, Instant::now());
    for f in &index {
        if a.speed > 0.0 {
            let due = Duration::from_secs_f64(((f.t - t0) / a.speed).max(0.0));
            if let Some(wait) = due.checked_sub(started.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        match load_frame(&a.recording, f) {
            Ok(cf) => th.offer(cf),
            Err(e) => skipped.push(format!("frame at t = {:.3} s: {e}", f.t)),
        }
        collect(&th, &mut results, &mut skipped);
        bar.inc(1);
    }
    let (counts, last) = th.finish();
    if let Some(r) = last {
        bar.suspend(|| println!("{}", line(&r)));
        results.push(r);
    }
    bar.finish_and_clear();
    for e in skipped.iter().take(5) {
        eprintln!("leaseway: skipped {e}");
    }
    let mut ms: Vec<f64> = results.iter().map(|r| r.inference_ms).collect();
    ms.sort_by(f64::total_cmp);
    let pct = |q: f64| {
        if ms.is_empty() {
            0.0
        } else {
            ms[((ms.len() - 1) as f64 * q).round() as usize]
        }
    };
    println!();
    println!("| recording | frames | offered | perceived | dropped (detector busy) | skipped (bad input) | inference p50 ms | p99 ms | tracks at end |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    println!(
        "| {} | {} | {} | {} | {} | {} | {:.1} | {:.1} | {} |",
        a.recording.display(),
        index.len(),
        counts.offered,
        counts.perceived,
        counts.dropped,
        counts.failed as usize + (index.len() - counts.offered as usize),
        pct(0.5),
        pct(0.99),
        results.last().map_or(0, |r| r.tracks.len())
    );
    if let Some(p) = &a.json {
        let frames: Vec<serde_json::Value> = results
            .iter()
            .map(|r| {
                serde_json::json!({
                    "t": r.t,
                    "inference_ms": r.inference_ms,
                    "detections": r.detections,
                    "objects": r.objects.iter().map(|o| serde_json::json!({
                        "class": o.class, "pos": [o.pos.x, o.pos.y], "score": o.score, "cameras": o.cameras,
                    })).collect::<Vec<_>>(),
                    "tracks": r.tracks,
                })
            })
            .collect();
        let doc = serde_json::json!({
            "recording": a.recording,
            "frames": index.len(),
            "counts": counts,
            "skipped": skipped,
            "inference_ms": {"p50": pct(0.5), "p99": pct(0.99)},
            "perceived": frames,
        });
        std::fs::write(p, serde_json::to_string_pretty(&doc)?)
            .with_context(|| format!("writing {}", p.display()))?;
        eprintln!("wrote {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// One perceived frame, one line.
fn line(r: &FrameResult) -> String {
    let tracks: Vec<String> = r
        .tracks
        .iter()
        .map(|t| format!("#{} {:?} ({:.2}, {:.2})", t.id, t.class, t.pos[0], t.pos[1]))
        .collect();
    format!(
        "t = {:6.2} s  {} boxes, {} objects, tracks: {}  ({:.0} ms)",
        r.t,
        r.detections.len(),
        r.objects.len(),
        if tracks.is_empty() {
            "none".into()
        } else {
            tracks.join(", ")
        },
        r.inference_ms
    )
}
