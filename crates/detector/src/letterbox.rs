//! Letterbox: scale an image to fit the model's input keeping its aspect ratio, pad with
//! grey (as Darknet and YOLOv5 do), and map boxes back.

use image::RgbImage;

/// How an image was placed in the model input.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Letterbox {
    /// Input pixels per image pixel.
    pub scale: f32,
    /// Left padding, input pixels.
    pub pad_x: f32,
    /// Top padding, input pixels.
    pub pad_y: f32,
}

impl Letterbox {
    /// A box in input pixels back to image pixels.
    pub fn unmap(&self, b: [f32; 4]) -> [f32; 4] {
        [
            (b[0] - self.pad_x) / self.scale,
            (b[1] - self.pad_y) / self.scale,
            (b[2] - self.pad_x) / self.scale,
            (b[3] - self.pad_y) / self.scale,
        ]
    }
}

/// The image as a CHW float tensor of `w` x `h`, RGB in 0..1, grey (0.5) padding.
/// Bilinear resampling, written out so the result does not depend on a resize crate.
pub fn letterbox(img: &RgbImage, w: usize, h: usize) -> (Vec<f32>, Letterbox) {
    let (iw, ih) = (img.width() as usize, img.height() as usize);
    let scale = (w as f32 / iw as f32).min(h as f32 / ih as f32);
    let (nw, nh) = (
        ((iw as f32 * scale).round() as usize).clamp(1, w),
        ((ih as f32 * scale).round() as usize).clamp(1, h),
    );
    let (px, py) = ((w - nw) / 2, (h - nh) / 2);
    let mut out = vec![0.5f32; 3 * w * h];
    let raw = img.as_raw();
    let at = |x: usize, y: usize, c: usize| raw[(y * iw + x) * 3 + c] as f32 / 255.0;
    for y in 0..nh {
        let sy = ((y as f32 + 0.5) / scale - 0.5).clamp(0.0, (ih - 1) as f32);
        let (y0, fy) = (sy.floor() as usize, sy - sy.floor());
        let y1 = (y0 + 1).min(ih - 1);
        for x in 0..nw {
            let sx = ((x as f32 + 0.5) / scale - 0.5).clamp(0.0, (iw - 1) as f32);
            let (x0, fx) = (sx.floor() as usize, sx - sx.floor());
            let x1 = (x0 + 1).min(iw - 1);
            for c in 0..3 {
                let v = (at(x0, y0, c) * (1.0 - fx) + at(x1, y0, c) * fx) * (1.0 - fy)
                    + (at(x0, y1, c) * (1.0 - fx) + at(x1, y1, c) * fx) * fy;
                out[c * w * h + (y + py) * w + (x + px)] = v;
            }
        }
    }
    (
        out,
        Letterbox {
            scale,
            pad_x: px as f32,
            pad_y: py as f32,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wide_image_is_padded_top_and_bottom_and_boxes_map_back() {
        let img = RgbImage::from_pixel(800, 400, image::Rgb([255, 0, 0]));
        let (t, lb) = letterbox(&img, 416, 416);
        assert_eq!(lb.scale, 0.52);
        assert_eq!((lb.pad_x, lb.pad_y), (0.0, 104.0));
        // Red inside, grey padding above.
        assert_eq!(t[208 * 416 + 208], 1.0);
        assert_eq!(t[416 * 416 + 208 * 416 + 208], 0.0);
        assert_eq!(t[10 * 416 + 208], 0.5);
        let b = lb.unmap([52.0, 104.0 + 52.0, 104.0, 104.0 + 104.0]);
        assert_eq!(b, [100.0, 100.0, 200.0, 200.0]);
    }
}
