//! Composited camera frames for tests, demos and recordings without a car: photo crops of
//! a car and a person (from Debian's darknet sample photos, which `scripts/model.sh` puts
//! in `.cache/darknet/data`) pasted onto a plain road-and-sky frame at a chosen bearing.
//! Not a camera simulation: the real model decides what it finds in them, which is what
//! the pipeline's tests need (a real detector on a known scene).

use crate::model::{DetectError, Detector};
use image::{imageops, Rgb, RgbImage};
use leaseway_core::{OrientedBox, Vec2};
use leaseway_perception::{CameraModel, CameraRig, ObjectClass, Scene, SceneBody};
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

/// An object of a composited scene: its class, centre, and its footprint's half extents
/// across and along the line of sight from the car (it faces the car).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placed {
    /// car or person.
    pub class: ObjectClass,
    /// Centre, world frame.
    pub pos: Vec2,
    /// Half its extent across the line of sight, metres.
    pub across: f64,
    /// Half its depth along it, metres.
    pub deep: f64,
}

impl Placed {
    /// Its footprint, facing a car at `from`.
    pub fn footprint(&self, from: Vec2) -> OrientedBox {
        let d = self.pos - from;
        OrientedBox {
            center: self.pos,
            axis: d * (1.0 / d.norm().max(1e-9)),
            half_len: self.deep,
            half_width: self.across,
        }
    }
}

/// The scene the lidar of a car at `from` sees: the objects' footprints.
pub fn scene_of(objects: &[Placed], from: Vec2) -> Scene {
    Scene {
        bodies: objects
            .iter()
            .enumerate()
            .map(|(i, o)| SceneBody {
                id: format!("object{i}"),
                class: Some(o.class),
                obb: o.footprint(from),
                height: 0.15,
            })
            .collect(),
    }
}

/// The four frames of a car at `pos` heading `heading`: each object pasted into every
/// camera whose view holds its centre (a person 200 pixels tall, a car 150: big enough for
/// the model after tiling; not the size the camera would see it at).
pub fn compose(
    rig: &CameraRig,
    pos: Vec2,
    heading: f64,
    objects: &[Placed],
    sprites: &Sprites,
) -> Vec<RgbImage> {
    let mut frames: Vec<RgbImage> = rig.cameras.iter().map(blank_frame).collect();
    for (i, cam) in rig.cameras.iter().enumerate() {
        let (cpos, axis) = rig.pose(i, pos, heading);
        for o in objects {
            let rel = o.pos - cpos;
            let ccw = leaseway_perception::wrap(rel.y.atan2(rel.x) - axis).to_degrees();
            if ccw.abs() < 0.5 * cam.hfov_deg - 10.0 {
                let h = match o.class {
                    ObjectClass::Person => 200,
                    ObjectClass::Car => 150,
                };
                paste(&mut frames[i], cam, sprites.of(o.class), -ccw, h);
            }
        }
    }
    frames
}
