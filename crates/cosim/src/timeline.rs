//! The pictures of a run: who held which block when (the leases in force, step by step)
//! and where each connected car actually was (the blocks its body covered), as an SVG
//! timeline; the vehicles' delays as an SVG histogram; and `report.html`, the summary
//! table, the expectations and both pictures on one self-contained page.

use leaseway_core::{LeaseTable, ParticipantId, ParticipantKind};
use std::collections::BTreeMap;
use std::fmt::Write;

/// A stretch of time, s.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Span {
    start: f64,
    end: f64,
}

/// Block-time held by connected cars' leases in force, s, by how the car used it
/// (`Timeline::lease_use`): `held_s` is the sum of the others.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct LeaseUse {
    /// All of it.
    pub held_s: f64,
    /// Before the car's body came onto the block.
    pub lead_s: f64,
    /// With the body on the block.
    pub on_s: f64,
    /// Off the block between two times on it.
    pub between_s: f64,
    /// After the body left the block.
    pub tail_s: f64,
    /// Stretches the body never came onto the block in.
    pub unused_s: f64,
}

/// What a run's timeline records, step by step.
#[derive(Clone, Debug, Default)]
pub struct Timeline {
    blocks: Vec<String>,
    step_s: f64,
    /// (block, owner) -> the times a lease of the owner's was in force on the block.
    held: BTreeMap<(u16, ParticipantId), Vec<Span>>,
    kinds: BTreeMap<ParticipantId, ParticipantKind>,
    /// (block, car) -> the times the car's body was on the block.
    occupied: BTreeMap<(u16, ParticipantId), Vec<Span>>,
    end_s: f64,
}

fn extend(spans: &mut Vec<Span>, t: f64, step: f64) {
    match spans.last_mut() {
        Some(last) if (last.end - t).abs() < 1e-6 => last.end = t + step,
        _ => spans.push(Span {
            start: t,
            end: t + step,
        }),
    }
}

impl Timeline {
    /// A timeline of the blocks named `blocks` (in block-id order), sampled every `step_s`.
    pub fn new(blocks: Vec<String>, step_s: f64) -> Timeline {
        Timeline {
            blocks,
            step_s,
            ..Default::default()
        }
    }

    /// The leases in force at `t` (their window contains it).
    pub fn leases(&mut self, t: f64, table: &LeaseTable) {
        let now = leaseway_core::Time::from_secs(t);
        for (b, bl) in table.blocks.iter().enumerate() {
            for l in bl
                .leases
                .iter()
                .filter(|l| l.window.start <= now && now < l.window.end)
            {
                // (Keyed by the shared id: no copy of the name per lease per step.)
                if !self.kinds.contains_key(&l.owner) {
                    self.kinds.insert(l.owner.clone(), l.kind);
                }
                extend(
                    self.held.entry((b as u16, l.owner.clone())).or_default(),
                    t,
                    self.step_s,
                );
            }
        }
        self.end_s = self.end_s.max(t + self.step_s);
    }

    /// Car `id`'s body is on `blocks` at `t`.
    pub fn occupies(&mut self, t: f64, id: &ParticipantId, blocks: impl IntoIterator<Item = u16>) {
        for b in blocks {
            extend(
                self.occupied.entry((b, id.clone())).or_default(),
                t,
                self.step_s,
            );
        }
        self.end_s = self.end_s.max(t + self.step_s);
    }

    /// The car-steps on a block without a lease of its own in force there.
    pub fn outside_lease_steps(&self) -> usize {
        self.outside().len()
    }

    /// Of those, the car-steps on a block a priority participant held then (a car
    /// clearing a block it was already in when the participant took it).
    pub fn clearing_steps(&self) -> usize {
        self.outside()
            .iter()
            .filter(|(b, _, sp)| self.priority_holds(*b, sp.start))
            .count()
    }

    fn priority_holds(&self, b: u16, t: f64) -> bool {
        self.held.iter().any(|((bb, owner), spans)| {
            *bb == b
                && self.kinds.get(owner).is_some_and(|k| k.has_priority())
                && spans
                    .iter()
                    .any(|x| x.start <= t + 1e-6 && t + 1e-6 < x.end)
        })
    }

    /// Where a car was on a block without its own lease in force: (block, car, span).
    fn outside(&self) -> Vec<(u16, &str, Span)> {
        let mut out = Vec::new();
        for ((b, car), spans) in &self.occupied {
            let held = self.held.get(&(*b, car.clone()));
            for s in spans {
                let covered = |t: f64| {
                    held.is_some_and(|h| h.iter().any(|x| x.start <= t + 1e-6 && t + 1e-6 < x.end))
                };
                // Step by step: each sampled step is covered or not.
                let mut t = s.start;
                while t < s.end - 1e-6 {
                    if !covered(t) {
                        out.push((
                            *b,
                            car.as_str(),
                            Span {
                                start: t,
                                end: t + self.step_s,
                            },
                        ));
                    }
                    t += self.step_s;
                }
            }
        }
        out
    }

    /// How connected cars used the block-time their leases held: for each stretch a lease
    /// of a connected car was in force on a block, the time before its body came onto the
    /// block (`lead`), on it (`on`), after it left (`tail`), or the whole stretch when the
    /// body never came (`unused`). What is not `on` is what the windows' margins and
    /// conservative timing cost the other cars.
    pub fn lease_use(&self) -> LeaseUse {
        let mut u = LeaseUse::default();
        for ((b, owner), spans) in &self.held {
            if self.kinds.get(owner) != Some(&ParticipantKind::V2v) {
                continue;
            }
            let body = self.occupied.get(&(*b, owner.clone()));
            for h in spans {
                let inside: Vec<Span> = body
                    .into_iter()
                    .flatten()
                    .filter_map(|o| {
                        let (start, end) = (o.start.max(h.start), o.end.min(h.end));
                        (end > start + 1e-9).then_some(Span { start, end })
                    })
                    .collect();
                let len = h.end - h.start;
                u.held_s += len;
                match (inside.first(), inside.last()) {
                    (Some(first), Some(last)) => {
                        let on: f64 = inside.iter().map(|o| o.end - o.start).sum();
                        u.lead_s += first.start - h.start;
                        u.tail_s += h.end - last.end;
                        u.on_s += on;
                        u.between_s += (last.end - first.start) - on;
                    }
                    _ => u.unused_s += len,
                }
            }
        }
        u
    }

    /// The timeline as an SVG: blocks down the side, time across, each lease in force a bar
    /// coloured by its holder's kind, each car's body on the block a black line over it,
    /// a body on a block without its own lease in red.
    pub fn svg(&self) -> String {
        let (left, top, width, row) = (90.0, 30.0, 1100.0, 16.0);
        let end = self.end_s.max(self.step_s);
        let x = |t: f64| left + width * t / end;
        let h = top + row * self.blocks.len() as f64 + 40.0;
        let mut s = String::new();
        let _ = write!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{h}" font-family="sans-serif" font-size="11">"#,
            left + width + 20.0
        );
        let _ = write!(
            s,
            r#"<rect width="100%" height="100%" fill="white"/><text x="{left}" y="16" font-size="13">Leases in force (bars, by holder's kind) and where each connected car's body was (black; red: without its own lease)</text>"#
        );
        for (i, name) in self.blocks.iter().enumerate() {
            let y = top + row * i as f64;
            let _ = write!(
                s,
                r##"<text x="4" y="{:.1}">{}</text><line x1="{left}" x2="{}" y1="{:.1}" y2="{:.1}" stroke="#eee"/>"##,
                y + 11.0,
                escape(name),
                left + width,
                y + row,
                y + row
            );
        }
        for ((b, owner), spans) in &self.held {
            let fill = colour(self.kinds.get(owner).copied());
            let y = top + row * *b as f64 + 2.0;
            for sp in spans {
                let _ = write!(
                    s,
                    r##"<rect x="{:.2}" y="{y:.1}" width="{:.2}" height="12" fill="{fill}" fill-opacity="0.75" stroke="#fff" stroke-width="1"><title>{} {:.1}-{:.1} s</title></rect>"##,
                    x(sp.start),
                    (x(sp.end) - x(sp.start)).max(0.5),
                    escape(owner.as_str()),
                    sp.start,
                    sp.end
                );
            }
        }
        for ((b, _), spans) in &self.occupied {
            let y = top + row * *b as f64 + 7.0;
            for sp in spans {
                let _ = write!(
                    s,
                    r##"<rect x="{:.2}" y="{y:.1}" width="{:.2}" height="2" fill="#000"/>"##,
                    x(sp.start),
                    (x(sp.end) - x(sp.start)).max(0.5)
                );
            }
        }
        for (b, car, sp) in self.outside() {
            let y = top + row * b as f64;
            let _ = write!(
                s,
                r##"<rect x="{:.2}" y="{y:.1}" width="{:.2}" height="{row}" fill="#d62728"><title>{} without its lease at {:.1} s</title></rect>"##,
                x(sp.start),
                (x(sp.end) - x(sp.start)).max(1.0),
                escape(car),
                sp.start
            );
        }
        let axis = top + row * self.blocks.len() as f64;
        let tick = nice_tick(end);
        let mut t = 0.0;
        while t <= end + 1e-9 {
            let _ = write!(
                s,
                r##"<line x1="{0:.1}" x2="{0:.1}" y1="{axis}" y2="{1}" stroke="#999"/><text x="{0:.1}" y="{2}" text-anchor="middle">{t:.0} s</text>"##,
                x(t),
                axis + 4.0,
                axis + 16.0
            );
            t += tick;
        }
        let mut lx = left;
        for (label, kind) in [
            ("connected", ParticipantKind::V2v),
            ("non-V2V", ParticipantKind::NonV2v),
            ("pedestrian", ParticipantKind::Pedestrian),
            ("obstacle", ParticipantKind::Obstacle),
        ] {
            let _ = write!(
                s,
                r#"<rect x="{lx}" y="{}" width="10" height="10" fill="{}"/><text x="{}" y="{}">{label}</text>"#,
                axis + 24.0,
                colour(Some(kind)),
                lx + 14.0,
                axis + 33.0
            );
            lx += 100.0;
        }
        s.push_str("</svg>\n");
        s
    }
}

fn colour(k: Option<ParticipantKind>) -> &'static str {
    match k {
        Some(ParticipantKind::V2v) => "#4c78a8",
        Some(ParticipantKind::NonV2v) => "#f58518",
        Some(ParticipantKind::Pedestrian) => "#54a24b",
        Some(ParticipantKind::Obstacle) | None => "#7f7f7f",
    }
}

/// A round tick for an axis `end` long (about ten ticks).
fn nice_tick(end: f64) -> f64 {
    let raw = end / 10.0;
    let mag = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|t| *t >= raw)
        .unwrap_or(raw)
}

/// Text as SVG and HTML take it.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The vehicles' delays (SUMO's `timeLoss`, s) as an SVG histogram.
pub fn delay_histogram(delays: &[f64]) -> String {
    let (left, top, width, height) = (50.0, 30.0, 600.0, 200.0);
    let max = delays.iter().copied().fold(0.0_f64, f64::max).max(1.0);
    let bin = nice_tick(max * 2.0) / 2.0;
    let n = ((max / bin).floor() as usize + 1).max(1);
    let mut counts = vec![0usize; n];
    for d in delays {
        counts[((d.max(0.0) / bin) as usize).min(n - 1)] += 1;
    }
    let most = counts.iter().copied().max().unwrap_or(0).max(1) as f64;
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" font-family="sans-serif" font-size="11"><rect width="100%" height="100%" fill="white"/><text x="{left}" y="16" font-size="13">Delay per vehicle (SUMO's timeLoss), {} vehicles</text>"#,
        left + width + 20.0,
        top + height + 40.0,
        delays.len()
    );
    let w = width / n as f64;
    for (i, c) in counts.iter().enumerate() {
        let bh = height * *c as f64 / most;
        let _ = write!(
            s,
            r##"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{bh:.2}" fill="#4c78a8"><title>{:.0}-{:.0} s: {c}</title></rect>"##,
            left + w * i as f64,
            top + height - bh,
            (w - 1.0).max(0.5),
            bin * i as f64,
            bin * (i + 1) as f64
        );
    }
    let _ = write!(
        s,
        r##"<line x1="{left}" x2="{0}" y1="{1}" y2="{1}" stroke="#999"/><text x="{left}" y="{2}">0 s</text><text x="{0}" y="{2}" text-anchor="end">{3:.0} s</text><text x="4" y="{top}">{4}</text>"##,
        left + width,
        top + height,
        top + height + 14.0,
        bin * n as f64,
        most as usize
    );
    s.push_str("</svg>\n");
    s
}

/// One run's pictures for the page: its name, its timeline and its delay histogram (SVG).
pub struct RunPictures {
    /// The run's name.
    pub run: String,
    /// `timeline.svg`.
    pub timeline: String,
    /// `delays.svg`.
    pub delays: String,
}

/// `report.html`: the summary table and the expectations (`summary`, as printed) and each
/// run's pictures, on one page that needs nothing else.
pub fn report_html(title: &str, summary: &str, runs: &[RunPictures]) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{0}</title>\
         <style>body{{font-family:sans-serif;margin:2em}}pre{{background:#f6f6f6;padding:1em;overflow-x:auto}}svg{{max-width:100%;height:auto}}</style>\
         </head><body><h1>{0}</h1><h2>Summary</h2><pre id=\"summary\">{1}</pre>",
        escape(title),
        escape(summary.trim())
    );
    for r in runs {
        let _ = write!(
            s,
            "<h2>Run {0}</h2><h3>Leases and where the cars were</h3>{1}<h3>Delays</h3>{2}",
            escape(&r.run),
            r.timeline,
            r.delays
        );
    }
    s.push_str("</body></html>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use leaseway_core::{Lease, Time, Window};

    /// `owner` (of `kind`) holds block `b` from `from` to `to` seconds.
    fn hold(
        table: &mut LeaseTable,
        b: u16,
        owner: &str,
        kind: ParticipantKind,
        from: f64,
        to: f64,
    ) {
        table
            .block_mut(leaseway_core::BlockId(b))
            .insert(Lease::new(
                owner.into(),
                kind,
                Window::new(Time::from_secs(from), Time::from_secs(to)),
            ));
    }

    #[test]
    fn a_car_on_a_block_without_its_lease_is_marked() {
        let mut tl = Timeline::new(vec!["g0".into(), "g1".into()], 0.1);
        let mut table = LeaseTable::new(2);
        hold(&mut table, 0, "a", ParticipantKind::V2v, 0.0, 1.0);
        for k in 0..15 {
            let t = k as f64 * 0.1;
            tl.leases(t, &table);
            // On g0 from 0.5 s to 1.4 s: the steps from 1.0 s on are past its window.
            if t >= 0.5 - 1e-9 {
                tl.occupies(t, &"a".into(), [0]);
            }
        }
        assert_eq!(tl.outside_lease_steps(), 5);
        let svg = tl.svg();
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>\n"));
        assert_eq!(svg.matches("without its lease at").count(), 5);
        assert!(svg.contains(">g1</text>"));
    }

    #[test]
    fn the_histogram_counts_every_vehicle() {
        let svg = delay_histogram(&[0.0, 1.0, 2.5, 30.0]);
        assert!(svg.contains("4 vehicles"));
        let bars: usize = svg
            .match_indices("s: ")
            .map(|(i, _)| {
                svg[i + 3..]
                    .chars()
                    .take_while(|c| c.is_ascii_digit())
                    .collect::<String>()
                    .parse::<usize>()
                    .unwrap()
            })
            .sum();
        assert_eq!(bars, 4);
    }

    #[test]
    fn the_block_time_a_lease_held_is_split_by_where_the_car_was() {
        let mut tl = Timeline::new(vec!["g0".into(), "g1".into()], 0.1);
        let mut table = LeaseTable::new(2);
        hold(&mut table, 0, "a", ParticipantKind::V2v, 0.0, 1.0);
        hold(&mut table, 1, "a", ParticipantKind::V2v, 0.0, 2.0);
        // A walker's lease is no connected car's block-time.
        hold(&mut table, 1, "ped", ParticipantKind::Pedestrian, 2.0, 3.0);
        for k in 0..30 {
            let t = k as f64 * 0.1;
            tl.leases(t, &table);
            // On g0 from 0.3 s to 0.7 s; never on g1.
            if (0.3 - 1e-9..0.7 - 1e-9).contains(&t) {
                tl.occupies(t, &"a".into(), [0]);
            }
        }
        let u = tl.lease_use();
        let near = |a: f64, b: f64| (a - b).abs() < 1e-6;
        assert!(near(u.held_s, 3.0), "{u:?}");
        assert!(
            near(u.lead_s, 0.3) && near(u.on_s, 0.4) && near(u.tail_s, 0.3),
            "{u:?}"
        );
        assert!(near(u.unused_s, 2.0) && near(u.between_s, 0.0), "{u:?}");
    }
}
