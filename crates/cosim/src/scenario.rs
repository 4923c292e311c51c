//! Scenario files (`scenarios/*.toml`): network, demand, policy, duration and the
//! expectations a run must meet. Unknown keys are errors, reported with file, line and
//! key; values are range-checked on load, not at step 10,000.

use leaseway_agent::SchedulerOverrides;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Lab mat (networks at scale 10) or city crossroads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scale {
    /// The QCar mat.
    Lab,
    /// Full-size cars.
    City,
}

/// Who controls the junction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Junction {
    /// Connected cars follow leaseway's leases; SUMO's rules stay on for the others.
    Leaseway,
    /// SUMO priority junction, every car by SUMO's rules.
    Priority,
    /// SUMO fixed-time traffic light.
    TrafficLight,
    /// SUMO actuated traffic light (netconvert's actuated program: a green ends early
    /// when its detectors see a gap).
    Actuated,
    /// SUMO all-way stop.
    AllwayStop,
}

/// How a connected car's emergency stop reaches SUMO.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum EmergencyStops {
    /// Braked at the scheduler's emergency limit (`limits.emergency_brake`), as a car can.
    #[default]
    Physical,
    /// As SUMO applies a speed with its deceleration limit off: within one step, whatever
    /// the speed (not physical; kept to compare with).
    Instant,
}

impl Junction {
    /// The network variant's file stem.
    pub fn net_stem(self) -> &'static str {
        match self {
            Junction::Leaseway => "leaseway",
            Junction::Priority => "priority",
            Junction::TrafficLight => "traffic_light",
            Junction::Actuated => "actuated",
            Junction::AllwayStop => "allway_stop",
        }
    }
}

/// leaseway's policy at a leaseway junction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PolicyName {
    /// One car in the box at a time (the baseline).
    Lock,
    /// The paper's single-block lease.
    Lease,
    /// Leases on an N x N grid of blocks.
    LeaseGrid,
}

impl PolicyName {
    /// As written in files and reports.
    pub fn as_str(self) -> &'static str {
        match self {
            PolicyName::Lock => "lock",
            PolicyName::Lease => "lease",
            PolicyName::LeaseGrid => "lease-grid",
        }
    }
    /// Parses `lock`, `lease`, `lease-grid`.
    pub fn parse(s: &str) -> Result<PolicyName, crate::spec::Invalid> {
        match s {
            "lock" => Ok(PolicyName::Lock),
            "lease" => Ok(PolicyName::Lease),
            "lease-grid" => Ok(PolicyName::LeaseGrid),
            _ => Err(format!("unknown policy \"{s}\" (expected lock, lease or lease-grid)").into()),
        }
    }
}

/// A vehicle's kind in the demand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum VehicleKind {
    /// Connected: has an agent and a lease.
    V2v,
    /// Not connected, drives by SUMO's rules (yields).
    NonV2v,
    /// Not connected and ignores right of way (the paper's occluded car).
    Blind,
}

/// One explicitly placed vehicle.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSpec {
    /// Its id.
    pub id: String,
    /// Its kind.
    pub kind: VehicleKind,
    /// `south`, `east`, `north`, `west`.
    pub from: String,
    /// `straight`, `left`, `right`.
    #[serde(default = "straight")]
    pub turn: String,
    /// Depart time, s.
    #[serde(default)]
    pub depart_s: f64,
    /// Depart position of the front bumper along the approach, network metres.
    #[serde(default)]
    pub depart_pos_m: f64,
    /// Depart speed, network m/s (default: the lane's maximum).
    pub depart_speed: Option<f64>,
    /// Approach lane (0 = kerb); default: the lane for the turn.
    pub lane: Option<u16>,
}

fn straight() -> String {
    "straight".into()
}

/// Random flows: vehicles per approach, connected share, turn shares, pedestrians.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlowSpec {
    /// Vehicles per hour per approach.
    pub veh_per_h_per_approach: f64,
    /// Share of connected cars, 0..=1.
    pub penetration: f64,
    /// Shares of straight, left and right (normalised).
    #[serde(default = "default_turns")]
    pub turn_shares: [f64; 3],
    /// How non-connected cars drive: `non-v2v` (SUMO's yielding) or `blind`.
    #[serde(default = "default_human")]
    pub non_v2v_behaviour: VehicleKind,
    /// Pedestrians per hour per crossing (city networks have crossings).
    #[serde(default)]
    pub pedestrians_per_h_per_crossing: f64,
    /// Last departure, s (default: the scenario's duration minus 60 s).
    pub end_s: Option<f64>,
}

fn default_turns() -> [f64; 3] {
    [0.6, 0.2, 0.2]
}
fn default_human() -> VehicleKind {
    VehicleKind::NonV2v
}

/// An obstacle that appears on the mat (the paper's fourth experiment).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// Centre, intersection frame, metres.
    pub x: f64,
    /// Centre, intersection frame, metres.
    pub y: f64,
    /// Side of its square footprint, intersection-frame metres.
    pub size: f64,
    /// When it appears, s.
    pub appears_s: f64,
    /// When it is removed, s.
    pub clears_s: f64,
}

/// One run of the scenario (several give a comparison in one report).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// Name in the report (`runs.{name}`); default: the policy or junction.
    pub name: Option<String>,
    /// Overrides the scenario's junction.
    pub junction: Option<Junction>,
    /// Overrides the scenario's policy.
    pub policy: Option<PolicyName>,
    /// Overrides the scenario's `communication`.
    pub communication: Option<bool>,
}

/// One expectation: a number in the report (dotted path) within bounds.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Expectation {
    /// What it checks, in words.
    pub name: String,
    /// Dotted path into `report.json`, e.g. `collisions` or `runs.lock.crossing_time_s`.
    pub metric: String,
    /// Lower bound (inclusive).
    pub min: Option<f64>,
    /// Upper bound (inclusive).
    pub max: Option<f64>,
}

/// Demand: explicit vehicles, flows, or both.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Demand {
    /// Explicit vehicles.
    #[serde(default)]
    pub vehicle: Vec<VehicleSpec>,
    /// Random flows.
    pub flows: Option<FlowSpec>,
    /// SUMO's `impatience` of the non-V2V (yielding) drivers, 0..=1: how far a driver whose
    /// link yields assumes that a car with right of way will brake for it. Default: 1 at
    /// city scale (a driver goes when such a car stands still at its line, as a connected
    /// car waiting for its lease does), SUMO's own (0) at lab scale. At 0 city drivers wait
    /// for the standing car (README, session 20: 3 pairs with connected cars over seeds
    /// 1-192 against 9, twice the delay).
    #[serde(default)]
    pub non_v2v_impatience: Option<f64>,
    /// SUMO's `jmAdvance` of the non-V2V (yielding) drivers, metres >= 0: how far into the
    /// junction a driver that has to wait moves up. Default: 0 at city scale (it waits at
    /// its stop line), SUMO's own (no limit) at lab scale. Moved up, a city driver waited
    /// in the box with its nose at a connected car's body and pulled away before the car
    /// had passed (SUMO keeps no gap behind a crossing car there; README, session 21).
    #[serde(default)]
    pub non_v2v_advance: Option<f64>,
}

/// A scenario file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Its name.
    pub name: String,
    /// One line on what it shows.
    #[serde(default)]
    pub description: String,
    /// Lab or city.
    pub scale: Scale,
    /// Junction control.
    #[serde(default = "default_junction")]
    pub junction: Junction,
    /// leaseway's policy (at a leaseway junction).
    #[serde(default = "default_policy")]
    pub policy: PolicyName,
    /// Grid side for `lease-grid`.
    #[serde(default = "default_grid")]
    pub grid: u16,
    /// Simulated seconds (the run also ends when every vehicle has arrived).
    pub duration_s: f64,
    /// Co-simulation step, s.
    #[serde(default = "default_step")]
    pub step_s: f64,
    /// Seed for demand and SUMO.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Connected cars use leases and share perception; false: they just drive.
    #[serde(default = "default_true")]
    pub communication: bool,
    /// Range of each connected car's perception, intersection-frame metres.
    pub perception_range_m: Option<f64>,
    /// Buildings on the corners block perception (line of sight).
    #[serde(default)]
    pub buildings: bool,
    /// Network directory override (default `sumo/{scale}`), relative to the scenario file.
    pub network_dir: Option<PathBuf>,
    /// Demand.
    #[serde(default)]
    pub demand: Demand,
    /// Obstacles.
    #[serde(default)]
    pub obstacle: Vec<ObstacleSpec>,
    /// Simulated QCars (lab scale: the connected cars are QCars unless `simulate = false`).
    pub qcar: Option<crate::spec::QcarSpec>,
    /// Where agents' surroundings come from: ground truth (default) or simulated sensors.
    #[serde(default)]
    pub perception: crate::spec::PerceptionSpec,
    /// Physical cars that join through `leaseway agent` (hardware in the loop); a run
    /// with any is paced to the wall clock.
    #[serde(default)]
    pub physical: Vec<crate::spec::PhysicalSpec>,
    /// Pace every step to the wall clock (on whenever there are physical cars).
    #[serde(default)]
    pub realtime: bool,
    /// How connected cars' emergency stops are applied in SUMO (default: physically).
    #[serde(default)]
    pub emergency_stops: EmergencyStops,
    /// The shape of turns through the junction in the scheduler's paths (default: the
    /// scale's, quarter circles; `"sumo"`: SUMO's junction lanes).
    pub turn_shape: Option<leaseway_core::TurnShape>,
    /// The shape of the turns non-V2V cars drive in the scheduler's paths (default: the
    /// scale's: SUMO's junction lanes at city scale, where SUMO's drivers turn along
    /// them; the connected cars' shape at lab scale).
    pub non_v2v_turn_shape: Option<leaseway_core::TurnShape>,
    /// Where the intersection's time server listens (default: 127.0.0.1, any port;
    /// agents find it in `{prefix}/clock`).
    pub clock_bind: Option<String>,
    /// Scheduler settings that differ from the scale's defaults (margins and the like).
    #[serde(default)]
    pub scheduler: SchedulerOverrides,
    /// Runs (default: one run with the fields above).
    #[serde(default)]
    pub run: Vec<RunSpec>,
    /// Expectations.
    #[serde(default)]
    pub expect: Vec<Expectation>,
    /// Where it was loaded from.
    #[serde(skip)]
    pub file: PathBuf,
}

fn default_junction() -> Junction {
    Junction::Leaseway
}
fn default_policy() -> PolicyName {
    PolicyName::LeaseGrid
}
fn default_grid() -> u16 {
    2
}
fn default_step() -> f64 {
    0.1
}
fn default_seed() -> u64 {
    1
}
fn default_true() -> bool {
    true
}

/// A scenario that could not be loaded: which file, and why (with line and key).
#[derive(Debug, thiserror::Error)]
#[error("{file}: {why}")]
pub struct ScenarioError {
    /// The file.
    pub file: String,
    /// What is wrong.
    pub why: String,
}

/// One fully resolved run.
#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    /// Its name in the report.
    pub name: String,
    /// Junction control.
    pub junction: Junction,
    /// leaseway's policy (used when `junction` is leaseway).
    pub policy: PolicyName,
    /// Whether connected cars use leases.
    pub communication: bool,
}

/// The longest run a scenario may ask for, s (a week).
pub const MAX_DURATION_S: f64 = 7.0 * 24.0 * 3600.0;

impl Scenario {
    /// Loads and checks a scenario file.
    pub fn load(file: &Path) -> Result<Scenario, ScenarioError> {
        let err = |why: String| ScenarioError {
            file: file.display().to_string(),
            why,
        };
        let text = std::fs::read_to_string(file).map_err(|e| err(format!("cannot read: {e}")))?;
        let mut s: Scenario =
            toml::from_str(&text).map_err(|e| err(e.to_string().trim_end().to_string()))?;
        s.file = file.to_path_buf();
        s.check().map_err(|e| err(e.0))?;
        Ok(s)
    }

    /// The same demand in one run at junction `j` instead of the scenario's runs (SUMO's
    /// own junctions, to compare with leaseway's over many seeds: `leaseway sweep
    /// --junction`). Checked as a loaded scenario is.
    pub fn at_junction(&mut self, j: Junction) -> Result<(), crate::spec::Invalid> {
        self.junction = j;
        self.run.clear();
        self.check()
    }

    /// The same scenario at another demand (`--demand`, `--penetration`): its random
    /// flows' vehicles per hour per approach, the connected share of them. Refused for a
    /// scenario without `[demand.flows]`; checked as a loaded scenario is.
    pub fn with_flows(
        &mut self,
        veh_per_h_per_approach: Option<f64>,
        penetration: Option<f64>,
    ) -> Result<(), crate::spec::Invalid> {
        if veh_per_h_per_approach.is_none() && penetration.is_none() {
            return Ok(());
        }
        let Some(f) = self.demand.flows.as_mut() else {
            return Err(crate::spec::Invalid(format!(
                "scenario {} has no [demand.flows] to change",
                self.name
            )));
        };
        if let Some(v) = veh_per_h_per_approach {
            f.veh_per_h_per_approach = v;
        }
        if let Some(p) = penetration {
            f.penetration = p;
        }
        self.check()
    }

    /// The network directory.
    pub fn network_dir(&self) -> PathBuf {
        let base = self.file.parent().unwrap_or(Path::new("."));
        match &self.network_dir {
            Some(d) => base.join(d),
            None => base.join("..").join("sumo").join(match self.scale {
                Scale::Lab => "lab",
                Scale::City => "city",
            }),
        }
    }

    /// The network file of a junction variant.
    pub fn network(&self, j: Junction) -> PathBuf {
        self.network_dir().join(format!("{}.net.xml", j.net_stem()))
    }

    /// The runs, resolved; `policy` (from the command line) replaces them with one run.
    pub fn variants(&self, policy: Option<PolicyName>) -> Vec<Variant> {
        let base = Variant {
            name: String::new(),
            junction: self.junction,
            policy: self.policy,
            communication: self.communication,
        };
        let name = |v: &Variant| match (v.junction, v.communication) {
            (_, false) => "no-communication".to_string(),
            (Junction::Leaseway, true) => v.policy.as_str().to_string(),
            (j, true) => j.net_stem().replace('_', "-"),
        };
        if let Some(p) = policy {
            let mut v = Variant {
                policy: p,
                junction: Junction::Leaseway,
                ..base
            };
            v.name = name(&v);
            return vec![v];
        }
        if self.run.is_empty() {
            let mut v = base;
            v.name = name(&v);
            return vec![v];
        }
        self.run
            .iter()
            .map(|r| {
                let mut v = Variant {
                    name: String::new(),
                    junction: r.junction.unwrap_or(self.junction),
                    policy: r.policy.unwrap_or(self.policy),
                    communication: r.communication.unwrap_or(self.communication),
                };
                v.name = r.name.clone().unwrap_or_else(|| name(&v));
                v
            })
            .collect()
    }

    /// The QCar set-up when the connected cars are simulated QCars (lab scale).
    pub fn simulated_qcars(&self) -> Option<crate::spec::QcarSpec> {
        match (&self.qcar, self.scale) {
            (Some(q), _) if !q.simulate => None,
            (Some(q), Scale::Lab) => Some(q.clone()),
            (None, Scale::Lab) => Some(crate::spec::QcarSpec::default()),
            _ => None,
        }
    }

    /// Checks every key: the first bad one is reported, named.
    fn check(&self) -> Result<(), crate::spec::Invalid> {
        self.check_timing()?;
        let base = match self.scale {
            Scale::Lab => leaseway_core::SchedulerConfig::lab(leaseway_core::Policy::Lease),
            Scale::City => leaseway_core::SchedulerConfig::city(leaseway_core::Policy::Lease),
        };
        self.scheduler
            .apply(base)
            .validate()
            .map_err(|e| format!("[scheduler]: {e}"))?;
        if let Some(r) = self.perception_range_m {
            positive(r, "perception_range_m")?;
        }
        self.check_runs()?;
        self.check_listed_vehicles()?;
        self.check_drivers()?;
        if let Some(f) = &self.demand.flows {
            f.check(self.scale)?;
        }
        self.perception.validate(self.step_s)?;
        if let Some(q) = &self.qcar {
            q.check(self.scale)?;
        }
        self.check_physical()?;
        for (i, o) in self.obstacle.iter().enumerate() {
            o.check(i)?;
        }
        for (i, e) in self.expect.iter().enumerate() {
            if e.min.is_none() && e.max.is_none() {
                return Err(format!("expect[{i}] ({}): give min, max or both", e.name).into());
            }
        }
        Ok(())
    }

    fn check_timing(&self) -> Result<(), String> {
        positive(self.duration_s, "duration_s")?;
        // (SUMO takes times to the millisecond in a 64-bit count; a week is plenty.)
        within(self.duration_s, 0.0, MAX_DURATION_S, "duration_s")?;
        positive(self.step_s, "step_s")?;
        if self.step_s > 1.0 {
            return Err(format!("step_s must be at most 1 s, got {}", self.step_s));
        }
        if ((self.step_s * 1000.0).round() - self.step_s * 1000.0).abs() > 1e-9 {
            return Err(format!(
                "step_s must be a whole number of milliseconds, got {}",
                self.step_s
            ));
        }
        if self.grid == 0 || self.grid > 16 {
            return Err(format!("grid must be 1..=16, got {}", self.grid));
        }
        Ok(())
    }

    /// Each run's network exists, and no two runs share a name.
    fn check_runs(&self) -> Result<(), String> {
        for v in self.variants(None) {
            let n = self.network(v.junction);
            if !n.is_file() {
                return Err(format!(
                    "run {}: network {} does not exist (run `bash sumo/generate.sh`?)",
                    v.name,
                    n.display()
                ));
            }
        }
        let mut names: Vec<String> = self.variants(None).into_iter().map(|v| v.name).collect();
        names.sort();
        if names.windows(2).any(|w| w[0] == w[1]) {
            return Err("two runs have the same name; give them `name = ...`".into());
        }
        Ok(())
    }

    fn check_listed_vehicles(&self) -> Result<(), String> {
        for (i, v) in self.demand.vehicle.iter().enumerate() {
            let at = format!("demand.vehicle[{i}] ({})", v.id);
            crate::spec::side(&v.from).map_err(|e| format!("{at}: from: {e}"))?;
            crate::spec::turn(&v.turn).map_err(|e| format!("{at}: turn: {e}"))?;
            within(v.depart_s, 0.0, MAX_DURATION_S, &format!("{at}: depart_s"))?;
            within(
                v.depart_pos_m,
                0.0,
                10_000.0,
                &format!("{at}: depart_pos_m"),
            )?;
            if let Some(sp) = v.depart_speed {
                within(sp, 0.0, 100.0, &format!("{at}: depart_speed"))?;
            }
        }
        let mut ids: Vec<&str> = self.demand.vehicle.iter().map(|v| v.id.as_str()).collect();
        ids.sort();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(format!("demand.vehicle: id \"{}\" is used twice", w[0]));
        }
        Ok(())
    }

    /// The yielding drivers' impatience and advance.
    fn check_drivers(&self) -> Result<(), String> {
        if let Some(i) = self.demand.non_v2v_impatience {
            if !(0.0..=1.0).contains(&i) {
                return Err(format!(
                    "demand.non_v2v_impatience must be within 0..=1, got {i}"
                ));
            }
        }
        if let Some(a) = self.demand.non_v2v_advance {
            if !(a >= 0.0 && a.is_finite()) {
                return Err(format!(
                    "demand.non_v2v_advance must be a distance >= 0 (metres), got {a}"
                ));
            }
        }
        Ok(())
    }

    /// Each physical car, and that they join one run at a leaseway junction.
    fn check_physical(&self) -> Result<(), String> {
        let lanes = if self.scale == Scale::City { 2 } else { 1 };
        for (i, p) in self.physical.iter().enumerate() {
            let at = format!("physical[{i}] ({})", p.id);
            p.check(lanes).map_err(|e| format!("{at}: {e}"))?;
            if self.demand.vehicle.iter().any(|v| v.id == p.id)
                || self.physical[..i].iter().any(|q| q.id == p.id)
            {
                return Err(format!("{at}: id \"{}\" is used twice", p.id));
            }
        }
        if !self.physical.is_empty()
            && (self.variants(None).len() != 1
                || self.junction != Junction::Leaseway
                || !self.communication)
        {
            return Err("physical cars join one run at a leaseway junction with communication: give a single run".into());
        }
        Ok(())
    }
}

/// `Ok` when `v` is a number within `lo..=hi`, else why not, naming `key`. (`!(..)` so
/// that NaN fails too; infinity passes only an infinite bound.)
fn within(v: f64, lo: f64, hi: f64, key: &str) -> Result<(), String> {
    if !(v >= lo && v <= hi) || (v.is_infinite() && hi.is_finite()) {
        Err(format!(
            "{key} must be a number within {lo}..={hi}, got {}",
            shown(v)
        ))
    } else {
        Ok(())
    }
}

/// A number as a message shows it: a huge one in exponent form (`1e308`, not its 309
/// digits).
fn shown(v: f64) -> String {
    if v.is_finite() && v.abs() >= 1e9 {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `Ok` when `v` is a finite positive number, else why not, naming `key`.
fn positive(v: f64, key: &str) -> Result<(), String> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(format!("{key} must be a positive number, got {}", shown(v)))
    }
}

impl FlowSpec {
    fn check(&self, scale: Scale) -> Result<(), String> {
        if !(0.0..=1.0).contains(&self.penetration) {
            return Err(format!(
                "demand.flows.penetration must be within 0..=1, got {}",
                self.penetration
            ));
        }
        if !(self.veh_per_h_per_approach >= 0.0 && self.veh_per_h_per_approach < 3600.0) {
            return Err(format!(
                "demand.flows.veh_per_h_per_approach must be within 0..3600, got {}",
                self.veh_per_h_per_approach
            ));
        }
        if !self.turn_shares.iter().all(|x| x.is_finite() && *x >= 0.0)
            || self.turn_shares.iter().sum::<f64>() <= 0.0
        {
            return Err(
                "demand.flows.turn_shares must be three non-negative numbers, not all zero".into(),
            );
        }
        if self.non_v2v_behaviour == VehicleKind::V2v {
            return Err("demand.flows.non_v2v_behaviour must be non-v2v or blind".into());
        }
        // (A crossing takes a few thousand walkers an hour at most; more only makes the
        // demand file endless.)
        within(
            self.pedestrians_per_h_per_crossing,
            0.0,
            10_000.0,
            "demand.flows.pedestrians_per_h_per_crossing",
        )?;
        // (Beyond the run's end is allowed: a shortened run keeps its demand file.)
        if let Some(e) = self.end_s {
            within(e, 0.0, MAX_DURATION_S, "demand.flows.end_s")?;
        }
        if self.pedestrians_per_h_per_crossing > 0.0 && scale == Scale::Lab {
            return Err(
                "demand.flows.pedestrians_per_h_per_crossing: the lab network has no crossings"
                    .into(),
            );
        }
        Ok(())
    }
}

impl crate::spec::QcarSpec {
    fn check(&self, scale: Scale) -> Result<(), String> {
        if self.simulate && scale == Scale::City {
            return Err("qcar.simulate: simulated QCars drive on the lab mat; use scale = \"lab\" (or simulate = false)".into());
        }
        self.params
            .validate()
            .map_err(|e| format!("qcar.params: {e}"))?;
        let g = self.speed;
        if ![g.k_ff, g.k_p, g.k_i]
            .iter()
            .all(|x| x.is_finite() && *x >= 0.0)
        {
            return Err(format!(
                "qcar.speed: gains must be finite and >= 0, got k_ff {} k_p {} k_i {}",
                g.k_ff, g.k_p, g.k_i
            ));
        }
        Ok(())
    }
}

impl crate::spec::PhysicalSpec {
    /// This car's own keys, on an approach of `lanes` lanes.
    fn check(&self, lanes: u16) -> Result<(), String> {
        crate::spec::side(&self.from).map_err(|e| format!("from: {e}"))?;
        crate::spec::turn(&self.turn).map_err(|e| format!("turn: {e}"))?;
        if !(self.lost_after_s > 0.0 && self.lost_after_s.is_finite()) {
            return Err("lost_after_s must be a positive number of seconds".into());
        }
        if self.lane >= lanes {
            return Err(format!(
                "lane {} does not exist (the approach has {lanes})",
                self.lane
            ));
        }
        if let Some(f) = &self.frame {
            let file = leaseway_agent::matframe::IntersectionFile {
                frame: f.clone(),
                ..Default::default()
            };
            file.check().map_err(|e| e.to_string())?;
        }
        if self.id.is_empty() || self.id.contains('/') {
            return Err("id must be non-empty and without '/'".into());
        }
        Ok(())
    }
}

impl ObstacleSpec {
    /// The `i`th obstacle's keys.
    fn check(&self, i: usize) -> Result<(), String> {
        let at = |k: &str| format!("obstacle[{i}].{k}");
        within(self.x, -1_000.0, 1_000.0, &at("x"))?;
        within(self.y, -1_000.0, 1_000.0, &at("y"))?;
        within(self.size, 0.0, 100.0, &at("size"))?;
        within(self.appears_s, 0.0, MAX_DURATION_S, &at("appears_s"))?;
        within(self.clears_s, 0.0, f64::INFINITY, &at("clears_s"))?;
        if !(self.size > 0.0) || self.clears_s <= self.appears_s {
            return Err(format!(
                "obstacle[{i}]: needs size > 0 and clears_s > appears_s"
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_huge_number_is_shown_in_exponent_form() {
        let e = within(1e308, 0.0, MAX_DURATION_S, "duration_s").unwrap_err();
        assert_eq!(
            e,
            "duration_s must be a number within 0..=604800, got 1e308"
        );
        assert_eq!(
            positive(-2.5, "step_s").unwrap_err(),
            "step_s must be a positive number, got -2.5"
        );
    }

    #[test]
    fn scheduler_overrides_change_only_what_they_name() {
        let base = leaseway_core::SchedulerConfig::city(leaseway_core::Policy::Lease);
        let o: SchedulerOverrides =
            toml::from_str("v2v_margin_ms = 150\npedestrian_margin_ms = 600\n").unwrap();
        let cfg = o.apply(base.clone());
        assert_eq!(cfg.v2v_margin, leaseway_core::Dur::ms(150));
        assert_eq!(cfg.pedestrian_margin, leaseway_core::Dur::ms(600));
        assert_eq!(
            SchedulerConfig {
                v2v_margin: base.v2v_margin,
                pedestrian_margin: base.pedestrian_margin,
                ..cfg
            },
            base
        );
    }
    use leaseway_core::SchedulerConfig;

    #[test]
    fn platoons_are_off_by_default_and_a_headway_turns_them_on() {
        let city = SchedulerConfig::city(leaseway_core::Policy::Lease);
        assert_eq!(city.platoon_headway, None);
        let lab = SchedulerConfig::lab(leaseway_core::Policy::Lease);
        assert_eq!(lab.platoon_headway, None);
        let on: SchedulerOverrides = toml::from_str("platoon_headway_ms = 1600\n").unwrap();
        let cfg = on.apply(city);
        assert_eq!(cfg.platoon_headway, Some(leaseway_core::Dur::ms(1600)));
        let off: SchedulerOverrides = toml::from_str("platoon_headway_ms = 0\n").unwrap();
        assert_eq!(off.apply(cfg).platoon_headway, None);
    }

    #[test]
    fn the_exit_following_check_is_on_in_the_city_and_a_zero_tau_turns_it_off() {
        let city = SchedulerConfig::city(leaseway_core::Policy::Lease);
        let f = city.exit_follow.expect("on in the city");
        assert_eq!((f.tau, f.min_gap), (leaseway_core::Dur::ms(1000), 2.5));
        assert_eq!(
            SchedulerConfig::lab(leaseway_core::Policy::Lease).exit_follow,
            None
        );
        let slower: SchedulerOverrides = toml::from_str("exit_follow_tau_ms = 1500\n").unwrap();
        let cfg = slower.apply(city.clone());
        assert_eq!(
            cfg.exit_follow.map(|f| f.tau),
            Some(leaseway_core::Dur::ms(1500))
        );
        assert_eq!(cfg.exit_follow.map(|f| f.min_gap), Some(2.5));
        let off: SchedulerOverrides = toml::from_str("exit_follow_tau_ms = 0\n").unwrap();
        assert_eq!(off.apply(city).exit_follow, None);
    }

    #[test]
    fn emergency_stops_default_to_physical_and_a_bad_value_is_named() {
        let base = "name = \"x\"\nscale = \"city\"\nduration_s = 10\n";
        let s: Scenario = toml::from_str(base).unwrap();
        assert_eq!(s.emergency_stops, EmergencyStops::Physical);
        let s: Scenario =
            toml::from_str(&format!("{base}emergency_stops = \"instant\"\n")).unwrap();
        assert_eq!(s.emergency_stops, EmergencyStops::Instant);
        let e = toml::from_str::<Scenario>(&format!("{base}emergency_stops = \"soft\"\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("emergency_stops") || e.contains("soft"), "{e}");
        assert!(e.contains("physical") && e.contains("instant"), "{e}");
    }
}
