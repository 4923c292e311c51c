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
    /// compare.svg with compare.png (delay and throughput per policy) to --out.
    Compare(CompareArgs),
    /// Run connected cars through the crossroads under lock, lease and grid lease,
    /// with the lease table in etcd (started here unless --etcd is given) or in
    /// memory; prints a summary table and writes report.json. `study demand SCENARIO`:
    /// the demand study (delay, service, stops and fuel against demand, per junction and
    /// connected share, over seeds).
    Study(StudyArgs),
    /// Run a scenario over many seeds (--seeds 1-48), each a `leaseway run` of its own,
    /// several at once (memory store unless --store etcd), and sum them up: seeds passing
    /// every expectation, vehicles served, the spread of the mean delay, colliding pairs by
    /// kind of participant, kerb contacts, hard braking. Writes sweep.json and each seed's
    /// outputs (report.json, SUMO's, run.log) under --out/s<seed>. Exits 1 when a seed
    /// failed an expectation, 2 when one could not run.
    Sweep(SweepArgs),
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
    /// The whole perception on a car's recorded frames (hil/qcar_agent.py --record DIR, or
    /// --make-demo): the four camera frames tiled into one inference of the real model,
    /// boxes back to each camera, pixel -> angle -> lidar range, duplicates merged,
    /// Kalman tracks. The recording is replayed at its own pace (--speed) to a detector
    /// on a thread of its own: frames that arrive while the model is busy are dropped,
    /// never waited on, as on the car. Prints the tracks per perceived frame and a summary
    /// (frames offered, perceived, dropped, skipped; inference p50/p99); --json writes
    /// them all.
    Perceive(PerceiveArgs),
    /// Join an intersection's lease table from a physical QCar (hardware in the loop):
    /// the same lease agent as a simulated car, against the same etcd. Reads the car
    /// through the lab's HTTP service (--qcar-http) or leaseway's on-car agent
    /// (--qcar-udp, hil/qcar_agent.py), takes the intersection's time from the clock the
    /// co-simulation publishes, commands the car's speed every period. A car that answers
    /// badly is commanded to stop and keeps its lease. Ends when the run ends
    /// (or --duration, or Ctrl-C); prints a summary and writes --report.
    Agent(AgentArgs),
    /// Serve an intersection of physical cars alone, with no co-simulation (the paper's
    /// lab: QCars on the mat negotiating through etcd): the intersection's clock, each
    /// car's frame and policy, the obstacles and blind non-V2V cars it is told of; and
    /// referee the run: each step it reads the cars' states and the lease table, checks
    /// that no car is on a block without its lease, that no leases overlap and that
    /// nothing touches. Ends when every car has crossed (or --duration); prints a summary
    /// table, writes report.json to --out, exits 1 on a problem. Start it first, then a
    /// `leaseway agent --id NAME` per car with the same --etcd and --prefix.
    Intersection(IntersectionArgs),
    /// A QCar in rapier2d (the paper's speed controller, odometry) behind both car
    /// interfaces, in real time: the lab's HTTP service and leaseway's on-car protocol.
    /// Stands in for a physical car in tests and demos; stops the car when it hears no
    /// command for --watchdog seconds.
    QcarEmulator(EmulatorArgs),
    /// A loopback proxy that delays and drops traffic (TCP or UDP), like `tc netem`
    /// without root: put it between `leaseway agent` and its car.
    Netem(NetemArgs),
    /// Make a new key for one car's on-car protocol link: a file (readable by its owner
    /// only) to give `leaseway agent --car-key` on the PC and `hil/qcar_agent.py --key-file`
    /// on the car (or `leaseway qcar-emulator --car-key`). Every datagram between them is
    /// sealed with it (HMAC-SHA256); nothing else can drive the car.
    CarKey(CarKeyArgs),
    /// Give an intersection's cars etcd users of their own: each car's user (`car-ID`)
    /// may write only its own state and surroundings and the lease table, the
    /// intersection's user (`intersection`) everything under --prefix, and nobody else
    /// anything. Turns authentication on, with a new root, when it is off (root's
    /// credentials are needed when it is on). Writes each user's new password to
    /// --out/USER.password (readable by its owner only), never prints them: give them to
    /// `leaseway agent --etcd-user car-ID --etcd-password-file` and to `leaseway
    /// intersection` (or `run`) `--etcd-user intersection`. Run it again for new passwords;
    /// with --revoke (as root), takes the cars' users away instead.
    EtcdAccess(EtcdAccessArgs),
}

#[derive(Args, Debug)]
pub struct EtcdAccessArgs {
    /// etcd endpoints.
    #[arg(long, value_delimiter = ',', default_value = "http://127.0.0.1:2379")]
    pub etcd: Vec<String>,
    /// root's, when authentication is on already; TLS.
    #[command(flatten)]
    pub auth: EtcdAuthArgs,
    /// Key prefix (the agents' and the intersection's --prefix).
    #[arg(long, default_value = "/leaseway")]
    pub prefix: String,
    /// The cars' names (each agent's --id).
    #[arg(long, value_delimiter = ',', required = true)]
    pub cars: Vec<String>,
    /// Where the password files go (with --revoke: where the cars' are removed from).
    #[arg(long, value_name = "DIR", required_unless_present = "revoke")]
    pub out: Option<PathBuf>,
    /// Take --cars' users and roles away (a car leaving the lab, a password lost): their
    /// agents are refused from their next request on, whatever connection they hold.
    /// Needs root (--etcd-user root --etcd-password-file DIR/root.password).
    #[arg(long, requires = "etcd_user")]
    pub revoke: bool,
}

/// An etcd user, for an etcd with authentication on.
#[derive(Args, Debug, Clone, Default)]
pub struct EtcdAuthArgs {
    /// The etcd user to act as.
    #[arg(
        long,
        value_name = "USER",
        env = "LEASEWAY_ETCD_USER",
        requires = "etcd_password_file"
    )]
    pub etcd_user: Option<String>,
    /// A file whose first line is that user's password (never given on the command line,
    /// never printed).
    #[arg(
        long,
        value_name = "FILE",
        env = "LEASEWAY_ETCD_PASSWORD_FILE",
        requires = "etcd_user"
    )]
    pub etcd_password_file: Option<PathBuf>,
    /// TLS to etcd (`https://` endpoints): the CA that signed etcd's certificate (PEM;
    /// `scripts/etcd-certs.sh DIR` makes a CA, a server and a client certificate).
    #[arg(long, value_name = "FILE", env = "LEASEWAY_ETCD_CACERT")]
    pub etcd_cacert: Option<PathBuf>,
    /// With --etcd-cacert: this client's certificate, for an etcd with `--client-cert-auth`.
    #[arg(long, value_name = "FILE", env = "LEASEWAY_ETCD_CERT", requires_all = ["etcd_key", "etcd_cacert"])]
    pub etcd_cert: Option<PathBuf>,
    /// Its key (PEM).
    #[arg(
        long,
        value_name = "FILE",
        env = "LEASEWAY_ETCD_KEY",
        requires = "etcd_cert"
    )]
    pub etcd_key: Option<PathBuf>,
}

impl EtcdAuthArgs {
    /// The user and TLS to connect with.
    pub fn access(&self) -> anyhow::Result<leaseway_store::Access> {
        let user = match (&self.etcd_user, &self.etcd_password_file) {
            (Some(u), Some(f)) => Some(
                leaseway_store::Credentials::from_file(u, f)
                    .map_err(|e| anyhow::anyhow!("--etcd-password-file {e}"))?,
            ),
            _ => None,
        };
        let tls = match &self.etcd_cacert {
            Some(ca) => Some(
                leaseway_store::Tls::from_files(
                    ca,
                    self.etcd_cert.as_deref().zip(self.etcd_key.as_deref()),
                )
                .map_err(|e| anyhow::anyhow!("etcd TLS: {e}"))?,
            ),
            None => None,
        };
        Ok(leaseway_store::Access { user, tls })
    }
}

#[derive(Args, Debug)]
pub struct CarKeyArgs {
    /// Where to write the key.
    pub file: PathBuf,
    /// Replace a key already there (the car's agent must get the new one too).
    #[arg(long)]
    pub force: bool,
}

#[derive(Args, Debug)]
#[command(group(clap::ArgGroup::new("car").required(true).args(["qcar_http", "qcar_udp"])))]
pub struct AgentArgs {
    /// The car's HTTP service (the lab's QCar service), e.g. http://192.168.2.11:11001.
    #[arg(long, value_name = "URL")]
    pub qcar_http: Option<String>,
    /// The car's leaseway agent (hil/qcar_agent.py, protocol v3), HOST:PORT; needs
    /// --car-key.
    #[arg(long, value_name = "HOST:PORT", requires = "car_key")]
    pub qcar_udp: Option<String>,
    /// With --qcar-udp: the car's key file (`leaseway car-key FILE` makes one; the car's
    /// agent has the same file). Never printed.
    #[arg(long, value_name = "FILE", env = "LEASEWAY_CAR_KEY")]
    pub car_key: Option<PathBuf>,
    /// etcd endpoints.
    #[arg(long, value_delimiter = ',', default_value = "http://127.0.0.1:2379")]
    pub etcd: Vec<String>,
    #[command(flatten)]
    pub auth: EtcdAuthArgs,
    /// Key prefix of the intersection (leaseway run prints it: /leaseway/SCENARIO/RUN).
    #[arg(long, default_value = "/leaseway")]
    pub prefix: String,
    /// The car's name in the lease table.
    #[arg(long, default_value = "qcar")]
    pub id: String,
    /// Intersection and mat frame (TOML, see hil/city.toml); default: the frame the run's
    /// scenario gives this car (`[physical.frame]`), else the lab mat.
    #[arg(long, value_name = "FILE")]
    pub intersection: Option<PathBuf>,
    /// Without --intersection: wait this long for the run to publish the car's frame, s.
    #[arg(long, default_value_t = 60)]
    pub wait: u64,
    /// The movement it makes.
    #[arg(long, default_value = "straight", value_parser = ["straight", "left", "right"])]
    pub turn: String,
    /// Control period, ms.
    #[arg(long, default_value_t = 100)]
    pub period_ms: u64,
    /// Timeout of each request to the car, ms.
    #[arg(long, default_value_t = 400)]
    pub timeout_ms: u64,
    /// Without a good reading for this long the car counts as lost, s.
    #[arg(long, default_value_t = 0.5)]
    pub lost_after: f64,
    /// Readings older than this are stale, s.
    #[arg(long, default_value_t = 1.0)]
    pub stale: f64,
    /// Hold the car at its start until this intersection time, s.
    #[arg(long)]
    pub depart_at: Option<f64>,
    /// Traffic from the co-simulation within this range counts, intersection metres
    /// (default: 3 in the lab, 60 at a city crossroads).
    #[arg(long)]
    pub range: Option<f64>,
    /// Cruising speed on the mat, m/s (default: the paper's 0.3).
    #[arg(long)]
    pub v_max: Option<f64>,
    /// Stop after this many seconds.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Where to write the report.
    #[arg(long, default_value = "out/agent.json")]
    pub report: PathBuf,
    /// Live perception: follow the recording the car writes here (hil/qcar_agent.py
    /// --record DIR) and run the real detector on its newest frames; what it tracks joins
    /// the car's surroundings and gets priority leases.
    #[arg(long, value_name = "DIR")]
    pub frames: Option<PathBuf>,
    /// With --frames: one inference per camera instead of one tiled.
    #[arg(long)]
    pub frames_no_tile: bool,
    /// With --frames: the ONNX model (default: models/yolov3-tiny.onnx).
    #[arg(long)]
    pub model: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct IntersectionArgs {
    /// The intersection, its policy and the mat frame (TOML: hil/lab.toml, hil/city.toml),
    /// published for each car's agent.
    #[arg(long, value_name = "FILE", default_value = "hil/lab.toml")]
    pub intersection: PathBuf,
    /// Instead of the file's policy.
    #[arg(long, value_parser = ["lease", "lease-grid", "lock"])]
    pub policy: Option<String>,
    /// The cars' names (each agent's --id); the run ends when all have crossed.
    #[arg(long, value_delimiter = ',', required = true)]
    pub cars: Vec<String>,
    /// etcd endpoints.
    #[arg(long, value_delimiter = ',', default_value = "http://127.0.0.1:2379")]
    pub etcd: Vec<String>,
    #[command(flatten)]
    pub auth: EtcdAuthArgs,
    /// Key prefix (the agents' --prefix).
    #[arg(long, default_value = "/leaseway")]
    pub prefix: String,
    #[command(flatten)]
    pub leftovers: LeftoversArgs,
    /// Step (clock, traffic, referee), ms.
    #[arg(long, default_value_t = 100)]
    pub step_ms: u64,
    /// Where the intersection's clock listens (UDP; port 0: any free port).
    #[arg(long, default_value = "127.0.0.1:0")]
    pub clock_bind: String,
    /// An obstacle in the box: X,Y (intersection frame, metres from the box's centre),
    /// the second it appears and, optionally, the second it clears. Repeatable.
    #[arg(long, value_name = "X,Y,APPEARS[,CLEARS]", allow_hyphen_values = true)]
    pub obstacle: Vec<String>,
    /// A blind non-V2V car with no agent, driven by the intersection at --blind-speed
    /// from the start of its path: FROM[:TURN]@DEPART_S, e.g. west@2 or east:left@5.
    /// Repeatable.
    #[arg(long, value_name = "FROM[:TURN]@DEPART_S")]
    pub blind: Vec<String>,
    /// The blind cars' speed, intersection m/s.
    #[arg(long, default_value_t = 0.3)]
    pub blind_speed: f64,
    /// A car whose newest state is older than this counts as lost, s.
    #[arg(long, default_value_t = 0.5)]
    pub lost_after: f64,
    /// End after this many seconds even if not every car has crossed (then exit 1).
    #[arg(long, default_value_t = 120.0)]
    pub duration: f64,
    /// Where report.json goes.
    #[arg(long, default_value = "out/intersection")]
    pub out: PathBuf,
}

/// What a run does with an earlier run's keys under its prefix (refused unless told).
#[derive(Args, Debug, Clone, Copy)]
pub struct LeftoversArgs {
    /// The prefix holds an earlier run's table or states: delete them first.
    #[arg(long, conflicts_with = "reuse")]
    pub fresh: bool,
    /// The prefix holds an earlier run's table or states: run on them as they are.
    #[arg(long)]
    pub reuse: bool,
}

impl LeftoversArgs {
    /// What the run does with what it finds under its prefix.
    pub fn leftovers(&self) -> leaseway_store::Leftovers {
        match (self.fresh, self.reuse) {
            (true, _) => leaseway_store::Leftovers::Clear,
            (_, true) => leaseway_store::Leftovers::Keep,
            _ => leaseway_store::Leftovers::Refuse,
        }
    }
}

#[derive(Args, Debug)]
pub struct EmulatorArgs {
    /// Serve the lab's HTTP interface here.
    #[arg(long, default_value = "127.0.0.1:11001")]
    pub http: String,
    /// Serve leaseway's on-car protocol here (with --car-key).
    #[arg(long, default_value = "127.0.0.1:11002")]
    pub udp: String,
    /// The key of the on-car protocol (made there if the file does not exist); without
    /// it only the HTTP interface is served.
    #[arg(long, value_name = "FILE", env = "LEASEWAY_CAR_KEY")]
    pub car_key: Option<PathBuf>,
    /// Start pose on the mat, X,Y metres (the reference point), e.g. --start 0,1.4.
    #[arg(long, value_name = "X,Y", value_delimiter = ',', allow_negative_numbers = true, default_values_t = [1.8, 0.0])]
    pub start: Vec<f64>,
    /// Heading, degrees (0 = +x, 90 = +y).
    #[arg(long, default_value_t = 90.0)]
    pub heading: f64,
    /// Length of its straight lane, m (it stops 0.3 m before the end).
    #[arg(long, default_value_t = 3.2)]
    pub lane_length: f64,
    /// Stop when no command came for this long, s (0: never).
    #[arg(long, default_value_t = 1.0)]
    pub watchdog: f64,
    /// Seed of the encoder noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Stop after this many seconds (default: until killed).
    #[arg(long)]
    pub duration: Option<f64>,
}

#[derive(Args, Debug)]
pub struct NetemArgs {
    /// Listen here.
    #[arg(long)]
    pub listen: String,
    /// Forward to here.
    #[arg(long)]
    pub to: String,
    /// One-way delay added, ms.
    #[arg(long, default_value_t = 50.0)]
    pub delay_ms: f64,
    /// Fraction lost (0..1).
    #[arg(long, default_value_t = 0.05)]
    pub loss: f64,
    /// UDP instead of TCP.
    #[arg(long)]
    pub udp: bool,
    /// Seed of the loss draws.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Stop after this many seconds.
    #[arg(long)]
    pub duration: Option<f64>,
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

#[derive(Args, Debug)]
pub struct PerceiveArgs {
    /// The recording: a directory with frames.jsonl (format: crates/detector/src/recording.rs).
    pub recording: PathBuf,
    /// First write a demo recording into the directory (composited frames: a person
    /// walking across in front of a standing QCar, a car parked to its left), then
    /// perceive it.
    #[arg(long)]
    pub make_demo: bool,
    /// Frames in the demo recording.
    #[arg(long, default_value_t = 30)]
    pub demo_frames: usize,
    /// Replay speed: 1 = the recording's own pace; 0 = as fast as frames load (the
    /// detector then drops most of them, which shows the threading).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// One inference per camera instead of one tiled (four times the cost, twice the
    /// resolution).
    #[arg(long)]
    pub no_tile: bool,
    /// ONNX model in the YOLOv5 export layout (default: models/yolov3-tiny.onnx).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Write every perceived frame (detections, objects, tracks) and the summary as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum JunctionArg {
    /// leaseway's scheduler for the connected cars, SUMO's rules for the others.
    Leaseway,
    /// SUMO's priority junction (right before left on these equal roads).
    Priority,
    /// SUMO's fixed-time traffic light (netconvert's static program).
    TrafficLight,
    /// SUMO's actuated traffic light (netconvert's actuated program: a green ends early
    /// when its detectors see a gap), as a traffic engineer would deploy.
    Actuated,
    /// SUMO's all-way stop.
    AllwayStop,
}

impl JunctionArg {
    /// As written on the command line.
    pub fn name(self) -> &'static str {
        match self {
            JunctionArg::Leaseway => "leaseway",
            JunctionArg::Priority => "priority",
            JunctionArg::TrafficLight => "traffic-light",
            JunctionArg::Actuated => "actuated",
            JunctionArg::AllwayStop => "allway-stop",
        }
    }

    /// The scenario's junction.
    pub fn junction(self) -> leaseway_cosim::scenario::Junction {
        use leaseway_cosim::scenario::Junction;
        match self {
            JunctionArg::Leaseway => Junction::Leaseway,
            JunctionArg::Priority => Junction::Priority,
            JunctionArg::TrafficLight => Junction::TrafficLight,
            JunctionArg::Actuated => Junction::Actuated,
            JunctionArg::AllwayStop => Junction::AllwayStop,
        }
    }
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum EmergencyStopsArg {
    /// Braked at the scheduler's emergency limit (9 m/s^2 in the city), as a car can.
    Physical,
    /// Made within one SUMO step, as SUMO applies a speed with its deceleration limit off
    /// (not physical; to compare with).
    Instant,
}

impl EmergencyStopsArg {
    /// As written on the command line.
    pub fn name(self) -> &'static str {
        match self {
            EmergencyStopsArg::Physical => "physical",
            EmergencyStopsArg::Instant => "instant",
        }
    }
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
#[command(args_conflicts_with_subcommands = true)]
pub struct StudyArgs {
    #[command(subcommand)]
    pub what: Option<StudyKind>,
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

#[derive(Subcommand, Debug)]
pub enum StudyKind {
    /// A scenario's demand raised step by step (--demand, vehicles per hour per approach)
    /// at several connected shares (--penetration), each cell at every junction
    /// (--junction) over several seeds, each a `leaseway run` of its own, several at
    /// once. Writes demand.md (the tables), demand.json (every run and cell) and
    /// demand.svg with demand.png (delay and share served against demand, a line per junction, a panel
    /// per connected share, the spread over seeds as bars) to --out. Delay and service
    /// count every vehicle the demand generated, arrived or not. Exits 1 when leaseway
    /// had a colliding pair with a connected car, a lease overlap or a standstill (120 s
    /// without an arrival, or a connected car standing 60 s in its zone) in any cell, 2
    /// when a run could not run.
    Demand(DemandStudyArgs),
    /// Bandwidth and lease throughput against the number of cars: the point-mass study
    /// (each car's agent keeping its copy of the table by its own watch, brought up to the
    /// newest lease change before each step, and committing its own lease changes) at
    /// each --cars count under one policy. Per count: bytes per vehicle per second written
    /// and read (counted at the client), lease transactions per second and per car,
    /// races, the lease step's wall time and the sync latency (a lease change sent to a
    /// watcher of the table having it) p50/p99, the share of a 6 Mbit/s channel the cars
    /// would use, contacts and overlaps, and over etcd its own figures from its /metrics
    /// (db size, gRPC bytes, raft proposals, puts, range reads); beside the paper's 4 KB per car per 100 ms and a
    /// J2735 basic safety message stream. Writes scale.md, scale.json, scale.svg and scale.png to
    /// --out. Exits 1 on a lease overlap or a count that could not run.
    Scale(ScaleStudyArgs),
}

#[derive(Args, Debug)]
pub struct ScaleStudyArgs {
    /// Car counts (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = [12, 30, 60, 120, 240])]
    pub cars: Vec<usize>,
    /// Lab mat or city crossroads.
    #[arg(long, value_enum, default_value_t = Scale::Lab)]
    pub scale: Scale,
    /// The policy.
    #[arg(long, value_enum, default_value_t = PolicyArg::LeaseGrid)]
    pub policy: PolicyArg,
    /// Grid side for lease-grid.
    #[arg(long, default_value_t = 2)]
    pub grid: u16,
    #[command(flatten)]
    pub store: StoreArgs,
    /// Seed for random arrivals.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Simulation step (the cars' lease period), milliseconds.
    #[arg(long, default_value_t = 100)]
    pub step_ms: i64,
    /// Give up on a count after this much simulated time, seconds.
    #[arg(long, default_value_t = 3000.0)]
    pub max_seconds: f64,
    /// Output directory.
    #[arg(long, default_value = "out/scale")]
    pub out: PathBuf,
}

#[derive(Args, Debug)]
pub struct DemandStudyArgs {
    /// The scenario whose demand is varied (it needs `[demand.flows]`), e.g.
    /// scenarios/city-60.toml.
    pub scenario: PathBuf,
    /// Demands, vehicles per hour per approach (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = [200.0, 400.0, 600.0, 800.0, 1000.0])]
    pub demand: Vec<f64>,
    /// Connected shares of the vehicles, 0..=1 (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = [1.0, 0.8, 0.5])]
    pub penetration: Vec<f64>,
    /// Seeds per cell: a range (`1-4`), a list, or both.
    #[arg(long, default_value = "1-4")]
    pub seeds: String,
    /// Junctions compared (comma-separated).
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [JunctionArg::Leaseway, JunctionArg::TrafficLight, JunctionArg::Actuated, JunctionArg::AllwayStop, JunctionArg::Priority])]
    pub junction: Vec<JunctionArg>,
    /// Runs at once (default: one per core).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Reads the non-V2V drivers' turn signals in every run (as `run --turn-signals`).
    #[arg(long)]
    pub turn_signals: bool,
    /// Overrides the scenario's duration, simulated seconds.
    #[arg(long)]
    pub duration: Option<f64>,
    /// How to drive SUMO (default: libsumo when built in, else traci).
    #[arg(long, value_enum)]
    pub backend: Option<BackendArg>,
    /// Output directory (each run in p<share>/d<demand>/<junction>/s<seed>/).
    #[arg(long, default_value = "out/demand")]
    pub out: PathBuf,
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
    /// Skip the etcd part (with --cosim: the runs on etcd).
    #[arg(long)]
    pub no_etcd: bool,
    /// With --cosim: only these backends (comma-separated; default: all that are built in).
    #[arg(
        long = "backend",
        value_enum,
        value_delimiter = ',',
        requires = "cosim"
    )]
    pub backends: Vec<BackendArg>,
    /// Co-simulation benchmark instead: this scenario (e.g. scenarios/city-60.toml) with
    /// SUMO alone, then with leaseway on the memory store and on etcd, libsumo and TraCI.
    #[arg(long)]
    pub cosim: Option<PathBuf>,
    /// Simulated seconds for --cosim (default: the scenario's duration) or --qcars
    /// (default 20).
    #[arg(long)]
    pub duration: Option<f64>,
    /// With --cosim: rounds of the fast runs (SUMO alone, and leaseway on the memory
    /// store), each round running every one of them once, interleaved so that a slow
    /// spell of the machine hits baseline and co-simulation alike; each row is its best.
    #[arg(long, default_value_t = 3, requires = "cosim", value_parser = clap::value_parser!(u32).range(1..=50))]
    pub rounds: u32,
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
    /// Join this etcd cluster (comma-separated client URLs, one per member) instead of
    /// starting one.
    #[arg(long, value_delimiter = ',')]
    pub etcd: Vec<String>,
    #[command(flatten)]
    pub auth: EtcdAuthArgs,
    /// Without --etcd: how many etcd members to start (3 rides out one member's loss).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=7), conflicts_with = "etcd")]
    pub etcd_members: u8,
    /// Without --etcd: the etcd started here serves over TLS, to its clients and between
    /// its members, with the certificates in DIR (`scripts/etcd-certs.sh DIR` makes them),
    /// and asks every client and member for a certificate its CA signed; this run connects
    /// with DIR/client.pem.
    #[arg(long, value_name = "DIR", env = "LEASEWAY_ETCD_TLS", conflicts_with_all = ["etcd", "etcd_cacert"])]
    pub etcd_tls: Option<PathBuf>,
    /// Key prefix in the store.
    #[arg(long, default_value = "/leaseway")]
    pub prefix: String,
    #[command(flatten)]
    pub leftovers: LeftoversArgs,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum BackendArg {
    /// SUMO in this process, the PyPI libsumo wheel through pyo3, read through the C++
    /// functions that wheel's module exports (needs a build with --features libsumo).
    Libsumo,
    /// SUMO in this process, SUMO's own C++ library (libsumocpp from the eclipse-sumo
    /// wheel) without Python: as fast (needs a build with --features libsumo).
    LibsumoCpp,
    /// SUMO as a separate process over TCP.
    Traci,
}

impl StoreKind {
    /// The name `--store` takes.
    pub fn name(self) -> String {
        self.to_possible_value()
            .expect("no store is skipped")
            .get_name()
            .to_string()
    }
}

impl BackendArg {
    /// The name `--backend` takes, as reports record it.
    pub fn name(self) -> String {
        self.to_possible_value()
            .expect("no backend is skipped")
            .get_name()
            .to_string()
    }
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
    /// Reads the non-V2V drivers' turn signals and takes them at their word (scenario key
    /// `[perception] turn_signals`): a car that announces its movement, or none near the
    /// junction, holds that movement's path alone (ground-truth perception).
    #[arg(long)]
    pub turn_signals: bool,
    /// Overrides how connected cars' emergency stops reach SUMO (scenario key
    /// `emergency_stops`; default physical).
    #[arg(long, value_enum)]
    pub emergency_stops: Option<EmergencyStopsArg>,
    /// Runs the scenario's demand once at this junction instead of the scenario's runs:
    /// SUMO's own (priority, traffic-light, allway-stop), every car by SUMO's rules, or
    /// leaseway's with the scenario's policy. With `sweep`, SUMO's junctions judged by the
    /// same checks over the same seeds.
    #[arg(long, value_enum)]
    pub junction: Option<JunctionArg>,
    /// Overrides the demand: vehicles per hour per approach of the scenario's random
    /// flows (`demand.flows.veh_per_h_per_approach`).
    #[arg(long, value_name = "VEH_PER_H")]
    pub demand: Option<f64>,
    /// Overrides the connected share of the flows' vehicles, 0..=1
    /// (`demand.flows.penetration`).
    #[arg(long)]
    pub penetration: Option<f64>,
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
pub struct SweepArgs {
    /// The scenario file, e.g. scenarios/city-60.toml.
    pub scenario: PathBuf,
    /// Seeds: a range (`1-48`), a list (`1,5,9`), or both (`1-8,12`).
    #[arg(long, default_value = "1-8")]
    pub seeds: String,
    /// Runs at once (default: one per core).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Output directory (each seed in s<seed>/).
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
    /// Where each run's lease table lives (an etcd of its own per run, or in memory).
    #[arg(long = "store", value_name = "STORE", value_enum, default_value_t = StoreKind::Memory)]
    pub store: StoreKind,
    /// How to drive SUMO (default: libsumo when built in, else traci).
    #[arg(long, value_enum)]
    pub backend: Option<BackendArg>,
    /// Overrides the scenario's duration, simulated seconds.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Run only this policy at a leaseway junction (lock, lease, lease-grid).
    #[arg(long)]
    pub policy: Option<String>,
    /// Overrides how connected cars' emergency stops reach SUMO (physical, instant).
    #[arg(long, value_enum)]
    pub emergency_stops: Option<EmergencyStopsArg>,
    /// Every seed at this junction instead of the scenario's runs (priority,
    /// traffic-light, actuated, allway-stop: SUMO's own, judged by the same checks;
    /// leaseway).
    #[arg(long, value_enum)]
    pub junction: Option<JunctionArg>,
    /// Overrides the flows' vehicles per hour per approach.
    #[arg(long, value_name = "VEH_PER_H")]
    pub demand: Option<f64>,
    /// Overrides the flows' connected share, 0..=1.
    #[arg(long)]
    pub penetration: Option<f64>,
    /// Reads the non-V2V drivers' turn signals in every run (as `run --turn-signals`).
    #[arg(long)]
    pub turn_signals: bool,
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
