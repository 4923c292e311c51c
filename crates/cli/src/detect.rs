//! `leaseway detect`: the real detector on image files.

use crate::cli::DetectArgs;
use anyhow::Context;
use image::{Rgb, RgbImage};
use leaseway_detector::{tile_frames, untile, Detection, Detector, DetectorConfig};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

pub fn run(a: DetectArgs) -> anyhow::Result<ExitCode> {
    let root = std::env::current_dir()?;
    let mut cfg = DetectorConfig::project(&root);
    if let Some(m) = a.model {
        cfg.model = m;
    }
    cfg.names = a.names;
    cfg.min_score = a.min_score;
    cfg.iou = a.iou;
    cfg.threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut det = Detector::load(&cfg)?;
    let mut imgs = Vec::new();
    for p in &a.images {
        imgs.push((p.clone(), Detector::read_image(p)?));
    }
    let mut results: Vec<(PathBuf, Vec<Detection>, f64)> = Vec::new();
    if a.tile {
        let frames: Vec<RgbImage> = imgs.iter().map(|(_, i)| i.clone()).collect();
        let tiled = tile_frames(&frames)
            .map_err(anyhow::Error::msg)
            .context("--tile")?;
        let (w, h) = (frames[0].width() as f32, frames[0].height() as f32);
        let t0 = Instant::now();
        let dets = det.detect(&tiled)?;
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let per = untile(dets, w, h, frames.len());
        for (i, (p, _)) in imgs.iter().enumerate() {
            results.push((
                p.clone(),
                per.iter()
                    .filter(|t| t.camera == i)
                    .map(|t| t.det.clone())
                    .collect(),
                ms,
            ));
        }
    } else {
        for (p, img) in &imgs {
            let t0 = Instant::now();
            let dets = det.detect(img)?;
            results.push((p.clone(), dets, t0.elapsed().as_secs_f64() * 1e3));
        }
    }
    if a.json {
        let v: Vec<serde_json::Value> = results
            .iter()
            .map(|(p, d, ms)| serde_json::json!({"image": p, "inference_ms": ms, "detections": d}))
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{:<28} {:<14} {:>6}  {:>28}",
            "image", "class", "score", "box (left top right bottom)"
        );
        for (p, d, ms) in &results {
            let name = p.file_name().map_or_else(
                || p.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            );
            if d.is_empty() {
                println!("{name:<28} {:<14}", "(nothing)");
            }
            for x in d {
                println!(
                    "{name:<28} {:<14} {:>6.3}  {:>6.0} {:>6.0} {:>6.0} {:>6.0}",
                    x.name, x.score, x.bbox[0], x.bbox[1], x.bbox[2], x.bbox[3]
                );
            }
            println!(
                "{name:<28} inference {ms:.1} ms{}",
                if a.tile { " (one tiled frame)" } else { "" }
            );
        }
    }
    if let Some(dir) = &a.annotate {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        for ((p, img), (_, d, _)) in imgs.iter().zip(&results) {
            let out = annotated_path(dir, p);
            let mut img = img.clone();
            for x in d {
                draw_box(&mut img, x.bbox, colour(x.class), 3);
            }
            img.save(&out)
                .with_context(|| format!("writing {}", out.display()))?;
            eprintln!("wrote {}", out.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn annotated_path(dir: &Path, img: &Path) -> PathBuf {
    let stem = img
        .file_stem()
        .map_or_else(|| "image".into(), |s| s.to_string_lossy().into_owned());
    dir.join(format!("{stem}.detections.png"))
}

/// A fixed colour per class, so the same class looks the same in every image.
fn colour(class: usize) -> Rgb<u8> {
    const P: [[u8; 3]; 6] = [
        [230, 25, 75],
        [60, 180, 75],
        [255, 225, 25],
        [0, 130, 200],
        [245, 130, 48],
        [145, 30, 180],
    ];
    Rgb(P[class % P.len()])
}

fn draw_box(img: &mut RgbImage, b: [f32; 4], c: Rgb<u8>, thick: u32) {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let (x0, y0, x1, y1) = (b[0] as i64, b[1] as i64, b[2] as i64, b[3] as i64);
    for t in 0..thick as i64 {
        for x in x0..=x1 {
            for y in [y0 + t, y1 - t] {
                if (0..w).contains(&x) && (0..h).contains(&y) {
                    img.put_pixel(x as u32, y as u32, c);
                }
            }
        }
        for y in y0..=y1 {
            for x in [x0 + t, x1 - t] {
                if (0..w).contains(&x) && (0..h).contains(&y) {
                    img.put_pixel(x as u32, y as u32, c);
                }
            }
        }
    }
}
