//! The real object detector of the perception pipeline (the paper ran YOLOv5 on the four
//! camera frames tiled into one image). ONNX Runtime is loaded at run time from the
//! project virtualenv's `onnxruntime` wheel (`ort` with `load-dynamic`): nothing is
//! downloaded at build or run time.
//!
//! The model contract is the YOLOv5 ONNX export layout: input `[1, 3, H, W]` RGB 0..1,
//! output `[1, N, 5 + C]` rows of (cx, cy, w, h) in input pixels, objectness, class
//! probabilities. `models/darknet2onnx.py` writes YOLOv3-tiny in that layout.
//!
//! [`pipeline`] runs the whole perception on real frames: tiled inference, boxes to
//! cameras, fusion with the lidar, tracking, on a thread of its own.
//!
//! Pure parts ([`letterbox`], [`decode`], [`tile`]) are unit-tested without a model.
// `!(x > 0.0)` is how the checks here reject NaN as well as non-positive values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod decode;
pub mod letterbox;
pub mod model;
pub mod pipeline;
pub mod recording;
pub mod render;
pub mod tile;

pub use decode::{nms, Detection};
pub use model::{find_runtime, DetectError, Detector, DetectorConfig};
pub use pipeline::{
    class_of, CarFrame, DetectorThread, FramePipeline, FrameResult, ThreadCounts, TrackOut,
};
pub use tile::{tile_frames, untile, TileError, TiledDetection};
