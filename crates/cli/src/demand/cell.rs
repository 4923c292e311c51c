//! A cell of the demand study (a connected share, a demand, a junction) over its seeds.

use crate::cli::JunctionArg;
use crate::sweep::{pair_kind, SeedRow};
use serde::Serialize;
use std::path::PathBuf;

/// A standstill: this long with vehicles about and none arriving, s.
pub const STANDSTILL_S: f64 = 120.0;
/// Cars holding each other: a connected car standing in its zone this long, s.
pub const STUCK_IN_ZONE_S: f64 = 60.0;

/// One cell of the study: a connected share, a demand, a junction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellKey {
    pub penetration: f64,
    pub demand: f64,
    pub junction: JunctionArg,
}

impl CellKey {
    pub fn dir(&self, out: &std::path::Path) -> PathBuf {
        out.join(format!("p{}", self.penetration))
            .join(format!("d{}", self.demand))
            .join(self.junction.name())
    }
}

/// A cell over its seeds.
#[derive(Debug, Serialize)]
pub struct Cell {
    pub penetration: f64,
    pub demand_veh_per_h_per_approach: f64,
    pub junction: &'static str,
    pub seeds: usize,
    pub errors: usize,
    pub generated: u64,
    pub arrived: u64,
    pub undeparted: u64,
    /// Arrived over generated, all seeds together.
    pub served: f64,
    /// Mean over seeds of the mean delay over every generated vehicle, and its spread.
    pub delay_all_s: Spread,
    /// Mean over seeds of SUMO's mean time loss of the arrived vehicles.
    pub delay_arrived_s: f64,
    pub stops_per_vehicle: f64,
    pub fuel_g_per_km: Option<f64>,
    pub throughput_veh_per_h: f64,
    /// Colliding pairs with a connected car among them, all seeds.
    pub pairs_with_connected: usize,
    /// Every colliding pair, all seeds.
    pub pairs: usize,
    pub overlaps: u64,
    /// The longest time any seed had vehicles about and none arriving, s.
    pub longest_without_arrival_s: f64,
    /// The longest any seed's connected car stood still in its zone, s.
    pub longest_standing_in_zone_s: f64,
    /// Where the connected cars' delay went, s per car, mean over seeds (leaseway).
    pub delay_budget: std::collections::BTreeMap<String, f64>,
    /// The share of the block-time connected leases held that a car was on the block,
    /// mean over seeds (leaseway).
    pub block_time_used: Option<f64>,
}

/// A mean with its least and greatest value over seeds.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Spread {
    pub mean: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    pub fn of(xs: &[f64]) -> Spread {
        let xs: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
        if xs.is_empty() {
            return Spread {
                mean: f64::NAN,
                min: f64::NAN,
                max: f64::NAN,
            };
        }
        Spread {
            mean: xs.iter().sum::<f64>() / xs.len() as f64,
            min: xs.iter().copied().fold(f64::INFINITY, f64::min),
            max: xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

/// The seeds' delay budgets, cause by cause (`*_s` fields), averaged.
fn budget(ran: &[&SeedRow]) -> std::collections::BTreeMap<String, f64> {
    let mut sum = std::collections::BTreeMap::new();
    for r in ran {
        for (k, v) in r.delay_budget.as_object().into_iter().flatten() {
            let per_car = k.ends_with("_s") && !k.starts_with("longest");
            if let (true, Some(x)) = (per_car, v.as_f64()) {
                *sum.entry(k.clone()).or_insert(0.0) += x / ran.len() as f64;
            }
        }
    }
    sum
}

impl Cell {
    pub fn of(k: CellKey, rows: &[SeedRow]) -> Cell {
        let ran: Vec<&SeedRow> = rows.iter().filter(|r| r.error.is_none()).collect();
        let mean = |f: &dyn Fn(&SeedRow) -> f64| {
            Spread::of(&ran.iter().map(|r| f(r)).collect::<Vec<_>>()).mean
        };
        let generated: u64 = ran.iter().map(|r| r.vehicles).sum();
        let arrived: u64 = ran.iter().map(|r| r.arrived).sum();
        let fuel: Vec<f64> = ran.iter().filter_map(|r| r.fuel_g_per_km).collect();
        let pairs = || ran.iter().flat_map(|r| r.colliding_pairs.iter());
        Cell {
            penetration: k.penetration,
            demand_veh_per_h_per_approach: k.demand,
            junction: k.junction.name(),
            seeds: rows.len(),
            errors: rows.len() - ran.len(),
            generated,
            arrived,
            undeparted: ran.iter().map(|r| r.undeparted).sum(),
            served: arrived as f64 / (generated as f64).max(1.0),
            delay_all_s: Spread::of(&ran.iter().map(|r| r.mean_delay_all_s).collect::<Vec<_>>()),
            delay_arrived_s: mean(&|r| r.mean_delay_s),
            stops_per_vehicle: mean(&|r| r.stops_per_vehicle),
            fuel_g_per_km: (!fuel.is_empty()).then(|| Spread::of(&fuel).mean),
            throughput_veh_per_h: mean(&|r| r.throughput_veh_per_h),
            pairs_with_connected: pairs()
                .filter(|p| pair_kind(p).contains("connected"))
                .count(),
            pairs: pairs().count(),
            overlaps: ran.iter().map(|r| r.overlaps).sum(),
            longest_without_arrival_s: ran
                .iter()
                .map(|r| r.longest_without_arrival_s)
                .filter(|x| x.is_finite())
                .fold(0.0, f64::max),
            longest_standing_in_zone_s: ran
                .iter()
                .filter_map(|r| r.delay_budget["longest_standing_in_zone_s"].as_f64())
                .fold(0.0, f64::max),
            delay_budget: budget(&ran),
            block_time_used: {
                let used: Vec<f64> = ran.iter().filter_map(|r| r.block_time_used).collect();
                (!used.is_empty()).then(|| Spread::of(&used).mean)
            },
        }
    }

    /// What makes leaseway's cell a failure of the study.
    pub fn unsafe_or_stuck(&self) -> Option<String> {
        let mut why = Vec::new();
        if self.pairs_with_connected > 0 {
            why.push(format!(
                "{} colliding pairs with a connected car",
                self.pairs_with_connected
            ));
        }
        if self.overlaps > 0 {
            why.push(format!("{} lease overlaps", self.overlaps));
        }
        if self.longest_without_arrival_s > STANDSTILL_S {
            why.push(format!(
                "a standstill of {:.0} s",
                self.longest_without_arrival_s
            ));
        }
        if self.longest_standing_in_zone_s > STUCK_IN_ZONE_S {
            why.push(format!(
                "a connected car standing {:.0} s in its zone",
                self.longest_standing_in_zone_s
            ));
        }
        (!why.is_empty()).then(|| why.join(", "))
    }
}
