//! The demand study's tables (Markdown) and plot (SVG).

use super::cell::Cell;
use std::fmt::Write;
use std::path::Path;

pub(crate) const COLOURS: [&str; 6] = [
    "#1f77b4", "#ff7f0e", "#d62728", "#2ca02c", "#9467bd", "#8c564b",
];

/// The distinct values of `f` over the cells, in their first order.
fn distinct<T: PartialEq + Copy>(cells: &[Cell], f: impl Fn(&Cell) -> T) -> Vec<T> {
    let mut out = Vec::new();
    for c in cells {
        if !out.contains(&f(c)) {
            out.push(f(c));
        }
    }
    out
}

fn find<'a>(cells: &'a [Cell], p: f64, d: f64, j: &str) -> Option<&'a Cell> {
    cells
        .iter()
        .find(|c| c.penetration == p && c.demand_veh_per_h_per_approach == d && c.junction == j)
}

/// A table of one figure per demand (rows) and junction (columns), at share `p`.
fn table(md: &mut String, cells: &[Cell], p: f64, head: &str, f: &dyn Fn(&Cell) -> String) {
    let junctions = distinct(cells, |c| c.junction);
    let _ = writeln!(md, "| {head} | {} |", junctions.join(" | "));
    let _ = writeln!(md, "|---:|{}", "---:|".repeat(junctions.len()));
    for d in distinct(cells, |c| c.demand_veh_per_h_per_approach) {
        let row: Vec<String> = junctions
            .iter()
            .map(|j| find(cells, p, d, j).map_or("-".into(), f))
            .collect();
        let _ = writeln!(md, "| {d} | {} |", row.join(" | "));
    }
    md.push('\n');
}

/// Where leaseway's connected cars lost their time, per demand, at share `p`.
fn budget_table(md: &mut String, cells: &[Cell], p: f64) {
    let mine: Vec<&Cell> = cells
        .iter()
        .filter(|c| c.penetration == p && c.junction == "leaseway" && !c.delay_budget.is_empty())
        .collect();
    let Some(first) = mine.first() else {
        return;
    };
    let causes: Vec<&String> = first
        .delay_budget
        .keys()
        .filter(|k| *k != "total_s")
        .collect();
    let _ = writeln!(
        md,
        "| leaseway's connected cars, s per car: veh/h per approach | {} | total_s | leased block-time used |",
        causes
            .iter()
            .map(|k| k.as_str())
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(md, "|---:|{}---:|---:|", "---:|".repeat(causes.len()));
    for c in mine {
        let row: Vec<String> = causes
            .iter()
            .chain(std::iter::once(&&"total_s".to_string()))
            .map(|k| format!("{:.1}", c.delay_budget.get(*k).copied().unwrap_or(f64::NAN)))
            .collect();
        let used = c
            .block_time_used
            .map_or("-".to_string(), |u| format!("{:.0}%", 100.0 * u));
        let _ = writeln!(
            md,
            "| {} | {} | {used} |",
            c.demand_veh_per_h_per_approach,
            row.join(" | ")
        );
    }
    md.push('\n');
}

/// The study's tables.
pub fn markdown(scenario: &Path, seeds: &str, n: usize, cells: &[Cell]) -> String {
    let mut md = format!(
        "# Demand study: {}, seeds {seeds} ({n} per cell)\n\n\
         Delay: the mean over every vehicle the demand generated of the time it lost on the \
         road and waited to be inserted (SUMO's `timeLoss + departDelay`), averaged over the \
         seeds, with their range. Served: arrived of generated. Stops: SUMO's `waitingCount` \
         per arrived vehicle. Fuel: SUMO's emissions device (HBEFA), g per vehicle-km. \
         Leased block-time used: of the time connected cars' leases were in force on a block, \
         the share a car's body was on it (`leases.block_time`); the rest is the windows' \
         margins and their conservative timing.\n\n",
        scenario.display()
    );
    for p in distinct(cells, |c| c.penetration) {
        let _ = writeln!(md, "## {:.0}% connected\n", 100.0 * p);
        let best = |c: &Cell| {
            cells
                .iter()
                .filter(|o| {
                    o.penetration == p
                        && o.demand_veh_per_h_per_approach == c.demand_veh_per_h_per_approach
                })
                .map(|o| o.delay_all_s.mean)
                .fold(f64::INFINITY, f64::min)
                == c.delay_all_s.mean
        };
        table(
            &mut md,
            cells,
            p,
            "veh/h per approach: delay s (range), served",
            &|c| {
                let s = format!(
                    "{:.1} ({:.1}-{:.1}), {:.1}%",
                    c.delay_all_s.mean,
                    c.delay_all_s.min,
                    c.delay_all_s.max,
                    100.0 * c.served
                );
                if best(c) {
                    format!("**{s}**")
                } else {
                    s
                }
            },
        );
        table(&mut md, cells, p, "stops per vehicle, fuel g/km", &|c| {
            format!(
                "{:.2}, {}",
                c.stops_per_vehicle,
                c.fuel_g_per_km.map_or("-".into(), |f| format!("{f:.1}"))
            )
        });
        budget_table(&mut md, cells, p);
        table(
            &mut md,
            cells,
            p,
            "throughput veh/h; colliding pairs (with a connected car)",
            &|c| {
                let mut s = format!(
                    "{:.0}; {} ({})",
                    c.throughput_veh_per_h, c.pairs, c.pairs_with_connected
                );
                if c.overlaps > 0 {
                    let _ = write!(s, "; {} overlaps", c.overlaps);
                }
                if c.longest_without_arrival_s > super::cell::STANDSTILL_S {
                    let _ = write!(s, "; standstill {:.0} s", c.longest_without_arrival_s);
                }
                if c.longest_standing_in_zone_s > super::cell::STUCK_IN_ZONE_S {
                    let _ = write!(
                        s,
                        "; a car stood {:.0} s in its zone",
                        c.longest_standing_in_zone_s
                    );
                }
                s
            },
        );
    }
    md
}

/// A panel's frame in the SVG: where it sits and what it spans.
/// One plot panel: where it is on the page, and the ranges it maps.
pub(crate) struct Panel {
    pub(crate) x: f64,
    pub(crate) y: f64,
    pub(crate) w: f64,
    pub(crate) h: f64,
    pub(crate) x_range: (f64, f64),
    pub(crate) y_max: f64,
}

impl Panel {
    pub(crate) fn at(&self, x: f64, y: f64) -> (f64, f64) {
        let (a, b) = self.x_range;
        let fx = if b > a { (x - a) / (b - a) } else { 0.5 };
        (
            self.x + fx * self.w,
            self.y + self.h - (y / self.y_max).clamp(0.0, 1.0) * self.h,
        )
    }

    pub(crate) fn axes(
        &self,
        s: &mut String,
        title: &str,
        demands: &[f64],
        ticks: &[(f64, String)],
    ) {
        let (x, y, w, h) = (self.x, self.y, self.w, self.h);
        let _ = writeln!(s, "<rect x=\"{x}\" y=\"{y}\" width=\"{w}\" height=\"{h}\" fill=\"none\" stroke=\"#999\"/>");
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{title}</text>",
            x + w / 2.0,
            y - 6.0
        );
        for &d in demands {
            let (px, _) = self.at(d, 0.0);
            let _ = writeln!(
                s,
                "<text x=\"{px:.1}\" y=\"{}\" text-anchor=\"middle\" font-size=\"10\">{d}</text>",
                y + h + 13.0
            );
        }
        for (v, label) in ticks {
            let (_, py) = self.at(self.x_range.0, *v);
            let _ = writeln!(
                s,
                "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\" font-size=\"10\">{label}</text>",
                x - 4.0,
                py + 3.0
            );
            let _ = writeln!(
                s,
                "<line x1=\"{x}\" y1=\"{py:.1}\" x2=\"{}\" y2=\"{py:.1}\" stroke=\"#eee\"/>",
                x + w
            );
        }
    }

    /// One junction's line, with a bar over the seeds' range where `range` gives one.
    pub(crate) fn line(
        &self,
        s: &mut String,
        pts: &[(f64, f64, Option<(f64, f64)>)],
        colour: &str,
    ) {
        let path: Vec<String> = pts
            .iter()
            .filter(|p| p.1.is_finite())
            .map(|&(x, y, _)| {
                let (px, py) = self.at(x, y);
                format!("{px:.1},{py:.1}")
            })
            .collect();
        // (One demand is a point, drawn below: a line needs two.)
        if path.len() >= 2 {
            let _ = writeln!(
                s,
                "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\"/>",
                path.join(" ")
            );
        }
        for &(x, y, range) in pts.iter().filter(|p| p.1.is_finite()) {
            let (px, py) = self.at(x, y);
            let _ = writeln!(
                s,
                "<circle cx=\"{px:.1}\" cy=\"{py:.1}\" r=\"3\" fill=\"{colour}\"/>"
            );
            // (A range of one seed is no bar.)
            if let Some((lo, hi)) =
                range.filter(|r| r.0.is_finite() && r.1.is_finite() && r.1 > r.0)
            {
                let ((_, a), (_, b)) = (self.at(x, lo), self.at(x, hi));
                let _ = writeln!(s, "<line x1=\"{px:.1}\" y1=\"{a:.1}\" x2=\"{px:.1}\" y2=\"{b:.1}\" stroke=\"{colour}\" stroke-opacity=\"0.5\" stroke-width=\"5\"/>");
            }
        }
    }
}

/// Delay and share served against demand: a panel per connected share (columns), a line
/// per junction, the seeds' range of the delay as a bar.
pub fn svg(scenario: &Path, cells: &[Cell]) -> String {
    let shares = distinct(cells, |c| c.penetration);
    let demands = distinct(cells, |c| c.demand_veh_per_h_per_approach);
    let junctions = distinct(cells, |c| c.junction);
    let (pw, ph, left, top) = (300.0, 200.0, 60.0, 70.0);
    let width = left + shares.len() as f64 * (pw + 40.0);
    let height = top + 2.0 * (ph + 50.0);
    let delay_max = cells
        .iter()
        .map(|c| c.delay_all_s.max)
        .filter(|x| x.is_finite())
        .fold(1.0, f64::max)
        * 1.1;
    let x_range = (
        demands.iter().copied().fold(f64::INFINITY, f64::min),
        demands.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let mut s = format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}\" height=\"{height}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n");
    let _ = writeln!(s, "<text x=\"{left}\" y=\"20\" font-size=\"15\">{}: delay over every generated vehicle and share served, against vehicles per hour per approach</text>", scenario.display());
    for (i, j) in junctions.iter().enumerate() {
        let x = left + i as f64 * 120.0;
        let _ = writeln!(s, "<rect x=\"{x}\" y=\"32\" width=\"14\" height=\"4\" fill=\"{}\"/><text x=\"{}\" y=\"38\">{j}</text>", COLOURS[i % COLOURS.len()], x + 18.0);
    }
    for (k, &p) in shares.iter().enumerate() {
        let x = left + k as f64 * (pw + 40.0);
        let delay = Panel {
            x,
            y: top,
            w: pw,
            h: ph,
            x_range,
            y_max: delay_max,
        };
        let served = Panel {
            x,
            y: top + ph + 50.0,
            w: pw,
            h: ph,
            x_range,
            y_max: 1.0,
        };
        let dt: Vec<(f64, String)> = (0..=4)
            .map(|t| {
                (
                    delay_max * t as f64 / 4.0,
                    format!("{:.0} s", delay_max * t as f64 / 4.0),
                )
            })
            .collect();
        let st: Vec<(f64, String)> = (0..=4)
            .map(|t| (t as f64 / 4.0, format!("{}%", 25 * t)))
            .collect();
        delay.axes(
            &mut s,
            &format!("{:.0}% connected: delay", 100.0 * p),
            &demands,
            &dt,
        );
        served.axes(
            &mut s,
            &format!("{:.0}% connected: served", 100.0 * p),
            &demands,
            &st,
        );
        for (i, j) in junctions.iter().enumerate() {
            let mine: Vec<&Cell> = demands
                .iter()
                .filter_map(|&d| find(cells, p, d, j))
                .collect();
            let colour = COLOURS[i % COLOURS.len()];
            let d: Vec<_> = mine
                .iter()
                .map(|c| {
                    (
                        c.demand_veh_per_h_per_approach,
                        c.delay_all_s.mean,
                        Some((c.delay_all_s.min, c.delay_all_s.max)),
                    )
                })
                .collect();
            let sv: Vec<_> = mine
                .iter()
                .map(|c| (c.demand_veh_per_h_per_approach, c.served, None))
                .collect();
            delay.line(&mut s, &d, colour);
            served.line(&mut s, &sv, colour);
        }
    }
    s.push_str("</svg>\n");
    s
}
