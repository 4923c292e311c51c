//! The paper's trick: the four camera frames tiled 2 x 2 into one image, one inference
//! for all four, boxes handed back to the camera whose tile holds their centre.

use crate::decode::Detection;
use image::RgbImage;

/// A detection in one camera's frame.
#[derive(Clone, Debug, PartialEq)]
pub struct TiledDetection {
    /// Index of the frame in the order given to [`tile_frames`].
    pub camera: usize,
    /// The detection, in that camera's pixels (clipped to its frame).
    pub det: Detection,
}

/// Why frames cannot be tiled.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TileError {
    /// Nothing to tile.
    #[error("no frame to tile")]
    NoFrame,
    /// More than four.
    #[error("{0} frames: at most four can be tiled")]
    TooMany(usize),
    /// Frame `index` is `size`, frame 0 is `first`.
    #[error("frame {index} is {}x{}, frame 0 is {}x{}", size.0, size.1, first.0, first.1)]
    Sizes {
        /// Which frame.
        index: usize,
        /// Its size.
        size: (u32, u32),
        /// Frame 0's size.
        first: (u32, u32),
    },
}

/// Tiles up to four frames of one size into a 2 x 2 image (row-major: 0 1 / 2 3).
/// Frames of different sizes are refused.
pub fn tile_frames(frames: &[RgbImage]) -> Result<RgbImage, TileError> {
    let first = frames.first().ok_or(TileError::NoFrame)?;
    if frames.len() > 4 {
        return Err(TileError::TooMany(frames.len()));
    }
    let (w, h) = first.dimensions();
    if let Some((i, f)) = frames
        .iter()
        .enumerate()
        .find(|(_, f)| f.dimensions() != (w, h))
    {
        return Err(TileError::Sizes {
            index: i,
            size: f.dimensions(),
            first: (w, h),
        });
    }
    let mut out = RgbImage::new(2 * w, 2 * h);
    for (i, f) in frames.iter().enumerate() {
        image::imageops::replace(
            &mut out,
            f,
            ((i % 2) as u32 * w) as i64,
            ((i / 2) as u32 * h) as i64,
        );
    }
    Ok(out)
}

/// Detections in the tiled image back to each camera (`w` x `h` frames).
pub fn untile(dets: Vec<Detection>, w: f32, h: f32, frames: usize) -> Vec<TiledDetection> {
    dets.into_iter()
        .filter_map(|mut d| {
            let (cx, cy) = ((d.bbox[0] + d.bbox[2]) / 2.0, (d.bbox[1] + d.bbox[3]) / 2.0);
            let (col, row) = (
                (cx / w).floor().clamp(0.0, 1.0),
                (cy / h).floor().clamp(0.0, 1.0),
            );
            let camera = (row * 2.0 + col) as usize;
            if camera >= frames {
                return None;
            }
            let (ox, oy) = (col * w, row * h);
            d.bbox = [
                (d.bbox[0] - ox).clamp(0.0, w),
                (d.bbox[1] - oy).clamp(0.0, h),
                (d.bbox[2] - ox).clamp(0.0, w),
                (d.bbox[3] - oy).clamp(0.0, h),
            ];
            Some(TiledDetection { camera, det: d })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_go_back_to_the_tile_of_their_centre_clipped() {
        let d = |bbox| Detection {
            class: 2,
            name: "car".into(),
            score: 0.9,
            bbox,
        };
        let out = untile(
            vec![
                d([900.0, 10.0, 1000.0, 100.0]),
                d([800.0, 400.0, 900.0, 460.0]),
            ],
            820.0,
            410.0,
            4,
        );
        assert_eq!(out[0].camera, 1);
        assert_eq!(out[0].det.bbox, [80.0, 10.0, 180.0, 100.0]);
        // Centre (850, 430): bottom right; its left and top edges are clipped to the tile.
        assert_eq!(out[1].camera, 3);
        assert_eq!(out[1].det.bbox, [0.0, 0.0, 80.0, 50.0]);
    }

    #[test]
    fn frames_of_different_sizes_are_refused() {
        let a = RgbImage::new(820, 410);
        let b = RgbImage::new(640, 480);
        assert!(tile_frames(&[a.clone(), b])
            .unwrap_err()
            .to_string()
            .contains("frame 1 is 640x480"));
        let t = tile_frames(&[a.clone(), a.clone(), a.clone(), a]).unwrap();
        assert_eq!(t.dimensions(), (1640, 820));
    }
}
