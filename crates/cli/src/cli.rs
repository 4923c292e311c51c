//! Command-line arguments: raw flags here, validated into configs by each command.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// leaseway: lease-based scheduling of a cooperative intersection, with its lease
/// table in etcd.
#[derive(Parser, Debug)]
#[command(version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a scenario (scenarios/*.toml) in lockstep with SUMO: SUMO generates the
    /// traffic, each connected car's agent keeps its lease in etcd (started here unless
    /// --etcd is given) and commands its speed. Writes SUMO's tripinfo.xml and
    /// collisions.xml and leaseway's report.json to --out, prints a summary table, and
    /// exits 1 when an expectation of the scenario fails (2 on an error).
    Run(RunArgs),
    /// Run a scenario's demand under leaseway (lease-grid, lock) and SUMO's own junctions
    /// (traffic light, all-way stop, priority); write compare.md, compare.json and
    /// compare.svg (delay and throughput per policy) to --out.
    Compare(CompareArgs),
    /// Run connected cars through the crossroads under lock, lease and grid lease,
    /// with the lease table in etcd (started here unless --etcd is given) or in
    /// memory; prints a summary table and writes report.json.
    Study(StudyArgs),
    /// Print the live lease table of an intersection, per block (--watch: on every change).
    Leases(LeasesArgs),
    /// Benchmarks: scheduler decision time, and lease operations through the etcd
    /// store against raw etcd puts of the same size, at 1, 8 and 60 clients; or
    /// --cosim (coupling cost against SUMO alone), --qcars N (QCar physics against one
    /// car), --perception (sensing per car-frame against a brute-force scan, detector latency).
    Bench(BenchArgs),
    /// Run the object detector (YOLO through ONNX Runtime) on images: prints each
    /// detection (class, score, box in pixels), and with --annotate writes a PNG per
    /// image with the boxes drawn. --tile runs the paper's way: up to four frames tiled
    /// 2 x 2 into one inference, boxes handed back to each frame.
    Detect(DetectArgs),
}

#[derive(Args, Debug)]
pub struct DetectArgs {
    /// Images (JPEG or PNG).
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// ONNX model in the YOLOv5 export layout (default: models/yolov3-tiny.onnx, made by
    /// scripts/model.sh).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Class names, one a line (default: coco.names beside the model).
    #[arg(long)]
    pub names: Option<PathBuf>,
    /// Minimum confidence (objectness x class probability).
    #[arg(long, default_value_t = 0.25)]
    pub min_score: f32,
    /// Non-maximum suppression overlap (IoU).
    #[arg(long, default_value_t = 0.45)]
    pub iou: f32,
    /// Write annotated PNGs into this directory (NAME.detections.png).
    #[arg(long)]
    pub annotate: Option<PathBuf>,
    /// Tile the images (at most four, same size) into one inference, as on the QCar.
    #[arg(long)]
    pub tile: bool,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PerceptionArg {
    /// SUMO's ground truth within range and line of sight.
    Truth,
    /// Simulated sensors, fusion and tracking.
    Sensors,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scale {
    /// The QCar mat: 0.8 m box, QCar footprint, 0.3 m/s.
    Lab,
    /// A city crossroads: two lanes per approach, crosswalks, 50 km/h.
    City,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum StoreKind {
    /// A real etcd.
    Etcd,
    /// In this process, same semantics.
    Memory,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolicyArg {
    /// One car in the intersection at a time.
    Lock,
    /// Single-block lease (the paper).
    Lease,
    /// Lease on a grid of blocks (the paper's "improved lease").
    LeaseGrid,
}

#[derive(Args, Debug)]
pub struct StudyArgs {
    /// Number of connected cars. 2 is the paper's first experiment: two cars from
    /// orthogonal approaches arriving at the same time. More: random arrivals.
    #[arg(long, default_value_t = 2)]
    pub cars: usize,
    /// Lab mat or city crossroads.
    #[arg(long, value_enum, default_value_t = Scale::Lab)]
    pub scale: Scale,
    /// Policies to compare (comma-separated).
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [PolicyArg::Lock, PolicyArg::Lease, PolicyArg::LeaseGrid])]
    pub policy: Vec<PolicyArg>,
    /// Grid side for lease-grid.
    #[arg(long, default_value_t = 2)]
    pub grid: u16,
    #[command(flatten)]
    pub store: StoreArgs,
    /// Seed for random arrivals.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Simulation step, milliseconds.
    #[arg(long, default_value_t = 50)]
    pub step_ms: i64,
    /// Give up after this much simulated time, seconds.
    #[arg(long, default_value_t = 600.0)]
    pub max_seconds: f64,
    /// Output directory for report.json.
    #[arg(long, default_value = "out/study")]
    pub out: PathBuf,
    /// Pace each step to the wall clock (to watch `leaseway leases --watch`).
    #[arg(long)]
    pub realtime: bool,
}

#[derive(Args, Debug)]
pub struct LeasesArgs {
    /// etcd endpoints (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "http://127.0.0.1:2379")]
    pub etcd: Vec<String>,
    /// Key prefix.
    #[arg(long, default_value = "/leaseway")]
    pub prefix: String,
    /// Lab mat or city crossroads (names the intersection and its blocks).
    #[arg(long, value_enum, default_value_t = Scale::Lab)]
    pub scale: Scale,
    /// Block layout: 0 for a single block, N for an N x N grid.
    #[arg(long, default_value_t = 2)]
    pub grid: u16,
    /// Keep printing the table on every change.
    #[arg(long)]
    pub watch: bool,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Lease operations per client and level.
    #[arg(long, default_value_t = 300)]
    pub ops: usize,
    /// Skip the etcd part.
    #[arg(long)]
    pub no_etcd: bool,
    /// Co-simulation benchmark instead: this scenario (e.g. scenarios/city-60.toml) with
    /// SUMO alone, then with leaseway on the memory store and on etcd, libsumo and TraCI.
    #[arg(long)]
    pub cosim: Option<PathBuf>,
    /// Simulated seconds for --cosim (default: the scenario's duration) or --qcars
    /// (default 20).
    #[arg(long)]
    pub duration: Option<f64>,
    /// QCar physics benchmark instead: this many simulated QCars at 500 Hz, against one.
    #[arg(long, conflicts_with = "cosim")]
    pub qcars: Option<usize>,
    /// Perception benchmark instead: simulated sensing + fusion + tracking per car per
    /// frame (60 cars, city scale) against a brute-force scan, and the real detector's
    /// latency per tiled frame.
    #[arg(long, conflicts_with_all = ["cosim", "qcars"])]
    pub perception: bool,
}

/// Where the lease table lives (shared by every command that runs cars).
#[derive(Args, Debug, Clone)]
pub struct StoreArgs {
    /// Where the lease table lives.
    #[arg(long = "store", value_name = "STORE", value_enum, default_value_t = StoreKind::Etcd)]
    pub kind: StoreKind,
    /// Join this etcd cluster (comma-separated client URLs) instead of starting one.
    #[arg(long, value_delimiter = ',')]
    pub etcd: Vec<String>,
    /// Key prefix in the store.
    #[arg(long, default_value = "/leaseway")]
    pub prefix: String,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum BackendArg {
    /// SUMO in this process through pyo3 (fastest; needs a build with --features libsumo).
    Libsumo,
    /// SUMO as a separate process over TCP.
    Traci,
}

#[derive(Args, Debug, Clone)]
pub struct SimArgs {
    #[command(flatten)]
    pub store: StoreArgs,
    /// How to drive SUMO (default: libsumo when built in, else traci).
    #[arg(long, value_enum)]
    pub backend: Option<BackendArg>,
    /// Overrides the scenario's seed (demand and SUMO).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Overrides the scenario's duration, simulated seconds.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Overrides where agents' surroundings come from: `truth` (SUMO's ground truth in
    /// range and line of sight) or `sensors` (simulated lidar + four cameras, fusion,
    /// Kalman tracking; tracking accuracy goes into report.json `perception`).
    #[arg(long, value_enum)]
    pub perception: Option<PerceptionArg>,
}

#[derive(Args, Debug)]
pub struct RunArgs {
    /// The scenario file, e.g. scenarios/city-60.toml.
    pub scenario: PathBuf,
    /// Output directory.
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
    /// Run only this policy at a leaseway junction (lock, lease, lease-grid) instead of
    /// the scenario's runs.
    #[arg(long)]
    pub policy: Option<String>,
    #[command(flatten)]
    pub sim: SimArgs,
}

#[derive(Args, Debug)]
pub struct CompareArgs {
    /// The scenario file whose demand is compared.
    pub scenario: PathBuf,
    /// Output directory.
    #[arg(long, default_value = "out/compare")]
    pub out: PathBuf,
    #[command(flatten)]
    pub sim: SimArgs,
}
