//! Composited camera frames for tests, demos and recordings without a car: photo crops of
//! a car and a person (from Debian's darknet sample photos, which `scripts/model.sh` puts
//! in `.cache/darknet/data`) pasted onto a plain road-and-sky frame at a chosen bearing.
//! Not a camera simulation: the real model decides what it finds in them, which is what
//! the pipeline's tests need (a real detector on a known scene).

use crate::model::{DetectError, Detector};
use image::{imageops, Rgb, RgbImage};
use leaseway_perception::{CameraModel, ObjectClass};
use std::path::Path;

/// The two sprites.
#[derive(Clone, Debug)]
pub struct Sprites {
    /// The car at the upper right of `dog.jpg` (side view).
    pub car: RgbImage,
    /// The woman in `person.jpg`.
    pub person: RgbImage,
}

impl Sprites {
    /// Crops the sprites from the photos in `dir` (the boxes the project's model finds
    /// there, see `tests/photos.rs`).
    pub fn from_darknet_photos(dir: &Path) -> Result<Sprites, DetectError> {
        let crop = |name: &str, (x, y, w, h): (u32, u32, u32, u32)| {
            let img = Detector::read_image(&dir.join(name))?;
            if img.width() < x + w || img.height() < y + h {
                return Err(DetectError::Image {
                    path: dir.join(name),
                    why: format!(
                        "{}x{}: not Debian's darknet sample (too small for its crop)",
                        img.width(),
                        img.height()
                    ),
                });
            }
            Ok(imageops::crop_imm(&img, x, y, w, h).to_image())
        };
        Ok(Sprites {
            car: crop("dog.jpg", (465, 74, 213, 98))?,
            person: crop("person.jpg", (188, 107, 88, 272))?,
        })
    }

    /// The sprite of a class.
    pub fn of(&self, class: ObjectClass) -> &RgbImage {
        match class {
            ObjectClass::Car => &self.car,
            ObjectClass::Person => &self.person,
        }
    }
}

/// A frame of `cam`'s size: sky above the horizon (the middle row), road below.
pub fn blank_frame(cam: &CameraModel) -> RgbImage {
    let mid = cam.height / 2;
    RgbImage::from_fn(cam.width, cam.height, |_, y| {
        if y < mid {
            Rgb([150, 160, 170])
        } else {
            Rgb([110, 110, 110])
        }
    })
}

/// Pastes `sprite` scaled to `height` pixels (its aspect kept) with its bottom edge on
/// the row below the horizon and its centre at the pixel column where `cam`'s line
/// puts `bearing_deg` (clockwise from the camera's axis, as the paper's line). Returns
/// the pasted box (left, top, right, bottom), clipped to the frame.
pub fn paste(
    frame: &mut RgbImage,
    cam: &CameraModel,
    sprite: &RgbImage,
    bearing_deg: f64,
    height: u32,
) -> [f64; 4] {
    let w =
        ((sprite.width() as f64 * height as f64 / sprite.height() as f64).round() as u32).max(1);
    let scaled = imageops::resize(sprite, w, height.max(1), imageops::FilterType::Triangle);
    let cx = cam.line.pixel(bearing_deg);
    let bottom = cam.height as f64 / 2.0 + 0.1 * cam.height as f64;
    let (x, y) = (
        (cx - w as f64 / 2.0).round() as i64,
        (bottom - height as f64).round() as i64,
    );
    imageops::overlay(frame, &scaled, x, y);
    let clip = |v: f64, hi: u32| v.clamp(0.0, hi as f64);
    [
        clip(x as f64, cam.width),
        clip(y as f64, cam.height),
        clip(x as f64 + w as f64, cam.width),
        clip(y as f64 + height as f64, cam.height),
    ]
}
