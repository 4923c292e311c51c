//! Loading the ONNX model into ONNX Runtime and running it on one image.

use crate::decode::{candidates, nms, Detection};
use crate::letterbox::letterbox;
use image::RgbImage;
use ort::session::Session;
use ort::value::Tensor;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// What can go wrong, each with where and why.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    /// No ONNX Runtime library found.
    #[error("ONNX Runtime not found: set ORT_DYLIB_PATH, or run scripts/setup.sh to install the onnxruntime wheel into .venv (looked in: {looked})")]
    NoRuntime { looked: String },
    /// The library would not load.
    #[error("cannot load ONNX Runtime from {path}: {why}")]
    Runtime { path: PathBuf, why: String },
    /// The model file is missing or not a model ONNX Runtime accepts.
    #[error("cannot load model {path}: {why}")]
    Model { path: PathBuf, why: String },
    /// The model's input or output is not the YOLO layout.
    #[error("model {path}: {why}")]
    Shape { path: PathBuf, why: String },
    /// The class names file.
    #[error("cannot read class names {path}: {why}")]
    Names { path: PathBuf, why: String },
    /// An image that does not decode.
    #[error("cannot read image {path}: {why}")]
    Image { path: PathBuf, why: String },
    /// Inference failed.
    #[error("inference failed: {0}")]
    Inference(String),
}

/// Where the model and the runtime are, and how to decode.
#[derive(Clone, Debug)]
pub struct DetectorConfig {
    /// The `.onnx` file.
    pub model: PathBuf,
    /// Class names, one a line (`coco.names`); None: `coco.names` beside the model.
    pub names: Option<PathBuf>,
    /// `libonnxruntime.so`; None: [`find_runtime`].
    pub runtime: Option<PathBuf>,
    /// Intra-op threads (1 leaves the other core to the simulation).
    pub threads: usize,
    /// Minimum confidence (objectness x class).
    pub min_score: f32,
    /// NMS overlap.
    pub iou: f32,
}

impl DetectorConfig {
    /// The project's model (`models/yolov3-tiny.onnx` under `root`) with the usual thresholds.
    pub fn project(root: &Path) -> DetectorConfig {
        DetectorConfig {
            model: root.join("models/yolov3-tiny.onnx"),
            names: None,
            runtime: None,
            threads: 1,
            min_score: 0.25,
            iou: 0.45,
        }
    }
}

/// The ONNX Runtime library: `ORT_DYLIB_PATH`, else the onnxruntime wheel in a `.venv`
/// found from the current directory or the executable upwards.
pub fn find_runtime() -> Result<PathBuf, DetectError> {
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH") {
        return Ok(PathBuf::from(p));
    }
    let mut starts: Vec<PathBuf> = Vec::new();
    if let Ok(d) = std::env::current_dir() {
        starts.push(d);
    }
    if let Some(d) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
    {
        starts.push(d);
    }
    let mut looked = Vec::new();
    for start in starts {
        for dir in start.ancestors() {
            let lib = dir.join(".venv/lib");
            looked.push(lib.display().to_string());
            let Ok(pys) = std::fs::read_dir(&lib) else {
                continue;
            };
            let mut pys: Vec<PathBuf> = pys.flatten().map(|e| e.path()).collect();
            pys.sort();
            for py in pys {
                let capi = py.join("site-packages/onnxruntime/capi");
                let Ok(files) = std::fs::read_dir(&capi) else {
                    continue;
                };
                let mut libs: Vec<PathBuf> = files
                    .flatten()
                    .map(|e| e.path())
                    .filter(|p| {
                        p.file_name()
                            .and_then(|n| n.to_str())
                            .is_some_and(|n| n.starts_with("libonnxruntime.so"))
                    })
                    .collect();
                libs.sort();
                if let Some(l) = libs.pop() {
                    return Ok(l);
                }
            }
        }
    }
    Err(DetectError::NoRuntime {
        looked: looked.join(", "),
    })
}

static ENV: OnceLock<Result<ort::environment::Environment, String>> = OnceLock::new();

fn environment(path: &Path) -> Result<&'static ort::environment::Environment, DetectError> {
    // ONNX Runtime is loaded once per process; the first path wins.
    let r = ENV.get_or_init(|| {
        let b = ort::init_from(path).map_err(|e| e.to_string())?;
        b.with_name("leaseway")
            .with_telemetry(false)
            .build()
            .map_err(|e| e.to_string())
    });
    r.as_ref().map_err(|why| DetectError::Runtime {
        path: path.to_path_buf(),
        why: why.clone(),
    })
}

/// A loaded YOLO model.
pub struct Detector {
    session: Session,
    /// Model input width and height, pixels.
    pub input: (usize, usize),
    /// Class names.
    pub names: Vec<String>,
    cfg: DetectorConfig,
}

impl std::fmt::Debug for Detector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Detector")
            .field("model", &self.cfg.model)
            .field("input", &self.input)
            .field("classes", &self.names.len())
            .finish()
    }
}

impl Detector {
    /// Loads the model and checks its layout: one input `[1, 3, H, W]`, one output
    /// `[1, N, 5 + C]` with C the number of names.
    pub fn load(cfg: &DetectorConfig) -> Result<Detector, DetectError> {
        let runtime = match &cfg.runtime {
            Some(p) => p.clone(),
            None => find_runtime()?,
        };
        let env = environment(&runtime)?;
        let model_err = |why: String| DetectError::Model {
            path: cfg.model.clone(),
            why,
        };
        if !cfg.model.is_file() {
            return Err(model_err(
                "no such file (run scripts/model.sh to fetch and convert the project's model)"
                    .into(),
            ));
        }
        let names_path = cfg
            .names
            .clone()
            .unwrap_or_else(|| cfg.model.with_file_name("coco.names"));
        let names: Vec<String> = std::fs::read_to_string(&names_path)
            .map_err(|e| DetectError::Names {
                path: names_path.clone(),
                why: e.to_string(),
            })?
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .map(String::from)
            .collect();
        let session = Session::builder(env)
            .map_err(|e| model_err(e.to_string()))?
            .with_intra_threads(cfg.threads.max(1))
            .map_err(|e| model_err(e.to_string()))?
            .commit_from_file(&cfg.model)
            .map_err(|e| model_err(e.to_string()))?;
        let shape_err = |why: String| DetectError::Shape {
            path: cfg.model.clone(),
            why,
        };
        let dims = |o: &ort::value::Outlet| -> Vec<i64> {
            o.dtype()
                .tensor_shape()
                .map(|s| s.iter().copied().collect())
                .unwrap_or_default()
        };
        let (ins, outs) = (session.inputs(), session.outputs());
        if ins.len() != 1 || outs.is_empty() {
            return Err(shape_err(format!(
                "expected one input and an output, found {} inputs and {} outputs",
                ins.len(),
                outs.len()
            )));
        }
        let i = dims(&ins[0]);
        if i.len() != 4 || i[1] != 3 || i[2] <= 0 || i[3] <= 0 {
            return Err(shape_err(format!(
                "input {:?} is {i:?}, expected [1, 3, H, W] with fixed H and W",
                ins[0].name()
            )));
        }
        let o = dims(&outs[0]);
        if o.len() != 3 || (o[2] > 0 && o[2] as usize != 5 + names.len()) {
            return Err(shape_err(format!(
                "output {:?} is {o:?}, expected [1, N, {}] (5 + {} classes in {})",
                outs[0].name(),
                5 + names.len(),
                names.len(),
                names_path.display()
            )));
        }
        Ok(Detector {
            session,
            input: (i[3] as usize, i[2] as usize),
            names,
            cfg: cfg.clone(),
        })
    }

    /// Detections in `img`'s pixels.
    pub fn detect(&mut self, img: &RgbImage) -> Result<Vec<Detection>, DetectError> {
        let (w, h) = self.input;
        let (data, lb) = letterbox(img, w, h);
        let tensor = Tensor::from_array(([1usize, 3, h, w], data))
            .map_err(|e| DetectError::Inference(e.to_string()))?;
        let outputs = self
            .session
            .run(ort::inputs![tensor])
            .map_err(|e| DetectError::Inference(e.to_string()))?;
        let (shape, rows) = outputs[0]
            .try_extract_tensor::<f32>()
            .map_err(|e| DetectError::Inference(e.to_string()))?;
        let n = shape.last().copied().unwrap_or(0) as usize;
        if n != 5 + self.names.len() {
            return Err(DetectError::Inference(format!(
                "output rows of {n}, expected {}",
                5 + self.names.len()
            )));
        }
        let mut dets = nms(
            candidates(rows, n - 5, self.cfg.min_score, &self.names),
            self.cfg.iou,
        );
        let (iw, ih) = (img.width() as f32, img.height() as f32);
        for d in &mut dets {
            let b = lb.unmap(d.bbox);
            d.bbox = [
                b[0].clamp(0.0, iw),
                b[1].clamp(0.0, ih),
                b[2].clamp(0.0, iw),
                b[3].clamp(0.0, ih),
            ];
        }
        Ok(dets)
    }

    /// Reads and decodes an image file.
    pub fn read_image(path: &Path) -> Result<RgbImage, DetectError> {
        let err = |e: &dyn std::fmt::Display| DetectError::Image {
            path: path.to_path_buf(),
            why: e.to_string(),
        };
        let img = image::ImageReader::open(path)
            .map_err(|e| err(&e))?
            .with_guessed_format()
            .map_err(|e| err(&e))?
            .decode()
            .map_err(|e| err(&e))?;
        Ok(img.to_rgb8())
    }
}
