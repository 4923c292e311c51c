//! Following through an exit: a car is not booked onto its last block so soon after a car
//! from another approach that leaves by the same exit (a turner merging ahead of a car
//! going straight on) that it would catch that car there. Its driver would brake in the
//! box, overstay its windows and stand in blocks booked to others
//! (`SchedulerConfig::exit_follow`).

use super::*;
use crate::config::Following;

/// Speeds are looked up in steps of this, m/s (a leader's rounded down, a follower's up:
/// the longer gap).
const SPEED_STEP: f64 = 0.25;

/// For every block that is the last of some connected car's path, how long a car must
/// follow another leaving by it.
#[derive(Clone, Debug)]
pub(super) struct ExitGaps {
    by_block: Vec<Option<ExitGap>>,
}

#[derive(Clone, Debug)]
struct ExitGap {
    /// The shortest stretch over which a connected car's footprint covers the block on a
    /// path it leaves by, metres.
    span: f64,
    /// By the leader's speed leaving the block, then the follower's entering it (each
    /// index: speed / `SPEED_STEP`): from when the leader's body has left the block to
    /// when the follower may have entered it, ms (its time across the block taken off).
    after_ms: Vec<Vec<i64>>,
}

impl ExitGaps {
    /// Precomputes the gaps for `spans` (a connected car's, by path), or none when the
    /// drivers' following is not checked.
    pub(super) fn new(cfg: &SchedulerConfig, blocks: usize, spans: &[Vec<BlockSpan>]) -> ExitGaps {
        let mut by_block: Vec<Option<ExitGap>> = vec![None; blocks];
        let Some(f) = cfg.exit_follow else {
            return ExitGaps { by_block };
        };
        for last in spans.iter().filter_map(|sp| sp.last()) {
            let span = last.s_exit - last.s_enter;
            let e = by_block[last.block.0 as usize].get_or_insert(ExitGap {
                span,
                after_ms: Vec::new(),
            });
            e.span = e.span.min(span);
        }
        let l = &cfg.limits;
        let steps = (l.v_max / SPEED_STEP).ceil() as usize;
        let speed = |i: usize| (i as f64 * SPEED_STEP).clamp(SPEED_STEP, l.v_max);
        // The same for every block but for the time across it.
        let catch_up: Vec<Vec<f64>> = (0..=steps)
            .map(|i| {
                (0..=steps)
                    .map(|j| catch_up_time(cfg, &f, speed(i), speed(j)))
                    .collect()
            })
            .collect();
        for g in by_block.iter_mut().flatten() {
            g.after_ms = catch_up
                .iter()
                .map(|row| {
                    row.iter()
                        .enumerate()
                        .map(|(j, t)| ((t - g.span / speed(j)) * 1000.0).ceil() as i64)
                        .collect()
                })
                .collect();
        }
        ExitGaps { by_block }
    }

    fn of(&self, b: BlockId) -> Option<&ExitGap> {
        self.by_block[b.0 as usize].as_ref()
    }
}

impl ExitGap {
    /// The gap behind a car whose window on the block is `w`, padded by `margin` each
    /// side, for a follower entering the block at up to `v_follow`. The leader's speed is
    /// taken as the block's stretch over that window's unpadded length: what a car that
    /// came as early and left as late as the window allows would do, slower than any car
    /// that keeps to it (rounded down, the follower's speed up: the longer gap).
    fn after(&self, w: Window, margin: Dur, v_follow: f64) -> Dur {
        let secs = ((w.end - w.start).0 - 2 * margin.0).max(1) as f64 / 1000.0;
        let v_lead = self.span / secs;
        let last = self.after_ms.len() - 1;
        let i = ((v_lead / SPEED_STEP).floor() as usize).min(last);
        let j = ((v_follow / SPEED_STEP).ceil() as usize).min(last);
        Dur(self.after_ms[i][j])
    }
}

/// How long after a leader, leaving a block at `v_leader` and then speeding up at the
/// crossing acceleration, a follower at `vf` may itself have left the block with the
/// following gap still kept: the leader's rear ahead of the follower's front by the
/// standstill gap, a reaction time's travel and the difference in braking distance to the
/// leader's speed (Krauss's safe gap), seconds.
fn catch_up_time(cfg: &SchedulerConfig, f: &Following, v_leader: f64, vf: f64) -> f64 {
    let l = &cfg.limits;
    let a = l.accel * cfg.crossing_accel_factor;
    let length = cfg.v2v_footprint.head + cfg.v2v_footprint.tail;
    let dt = 0.01;
    let (mut t, mut x, mut v) = (0.0, 0.0, v_leader);
    loop {
        let need =
            length + f.min_gap + f.tau.secs() * vf + (vf * vf - v * v).max(0.0) / (2.0 * l.brake);
        if x >= need || t > 60.0 {
            return t;
        }
        let v1 = (v + a * dt).min(l.v_max);
        x += 0.5 * (v + v1) * dt;
        v = v1;
        t += dt;
    }
}

impl Scheduler {
    /// The earliest entry at or after `te` at which `offs`, placed for `owner` (entering
    /// its last block at up to `v_exit`), is followed and follows with the drivers' gap on
    /// that block where another car leaves by the same exit from another approach; `te`
    /// where none does.
    pub(super) fn exit_follow_entry(
        &self,
        owner: &ParticipantId,
        offs: &[Offset],
        v_exit: f64,
        te: Time,
        t: &LeaseTable,
    ) -> Time {
        let Some((before, exit)) = last_two(offs) else {
            return te;
        };
        let Some(gap) = self.exit_gaps.of(exit.block) else {
            return te;
        };
        let v_max = self.cfg.limits.v_max;
        let mine = Window::new(te + exit.start, te + exit.end);
        let m = self.cfg.v2v_margin;
        let mut next = te;
        for x in t.block(exit.block).leases.iter() {
            // Connected cars only: a perceived car's window is a prediction (a hold, while
            // it stands), not a speed it will leave at.
            if x.kind != ParticipantKind::V2v
                || &x.owner == owner
                || !self.merges(&x.owner, x.window, before, offs, t)
            {
                continue;
            }
            // Both windows are padded: the leader may leave as late as its end less the
            // margin, the follower arrive as early as its start plus the margin.
            let behind_it = x.window.end - m - m + gap.after(x.window, m, v_exit);
            let clear = if x.window.start <= mine.start {
                mine.start >= behind_it
            } else {
                // (A car behind it may come at the limit.)
                x.window.start >= mine.end - m - m + gap.after(mine, m, v_max)
            };
            if !clear {
                next = next.max(behind_it - exit.start);
            }
        }
        next
    }

    /// Whether the car holding `on_exit` on the exit block leaves by it from another
    /// approach than the one `offs` are placed for: it crosses `before` (the block the
    /// placed car crosses last but one) first, and does not hold every block of `offs`
    /// (a car on the same path is in the same lane: the platoon headway spaces those).
    fn merges(
        &self,
        other: &ParticipantId,
        on_exit: Window,
        before: &Offset,
        offs: &[Offset],
        t: &LeaseTable,
    ) -> bool {
        let Some(b) = t.block(before.block).of(other) else {
            return false;
        };
        b.window.start < on_exit.start && offs.iter().any(|o| t.block(o.block).of(other).is_none())
    }

    /// The fastest a car entering its zone at `v_entry` on `path` can be entering its last
    /// block: full acceleration from the speed `offsets` takes for its earliest arrival.
    pub(super) fn fastest_at_exit(&self, path: PathId, v_entry: f64) -> f64 {
        let l = &self.cfg.limits;
        let (first, _) = self.zone(ParticipantKind::V2v, path);
        let Some(last) = self.spans(ParticipantKind::V2v, path).last() else {
            return l.v_max;
        };
        let v_in = self.fastest_entry(v_entry);
        (v_in * v_in + 2.0 * l.accel * (last.s_enter - first).max(0.0))
            .sqrt()
            .min(l.v_max)
    }
}

/// The offsets of the block a car enters last (its exit) and the one before it.
fn last_two(offs: &[Offset]) -> Option<(&Offset, &Offset)> {
    let exit = offs.iter().max_by_key(|o| (o.start, o.block))?;
    let before = offs
        .iter()
        .filter(|o| o.block != exit.block)
        .max_by_key(|o| (o.start, o.block))?;
    Some((before, exit))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// SUMO's safe speed behind a leader at `v_leader`, `gap` metres ahead (Krauss).
    fn krauss_safe_speed(f: &Following, b: f64, v_leader: f64, gap: f64) -> f64 {
        let tb = f.tau.secs() * b;
        -tb + (tb * tb + v_leader * v_leader + 2.0 * b * gap).sqrt()
    }

    #[test]
    fn a_follower_leaving_after_the_catch_up_time_is_not_braked_by_krauss() {
        let cfg = SchedulerConfig::city(Policy::Lease);
        let f = cfg.exit_follow.unwrap();
        let l = cfg.limits;
        let a = l.accel * cfg.crossing_accel_factor;
        let length = cfg.v2v_footprint.head + cfg.v2v_footprint.tail;
        for v0 in [2.0, 6.0, 10.0, l.v_max] {
            let t = catch_up_time(&cfg, &f, v0, l.v_max);
            // Where the leader's rear is then, and how fast it goes.
            let t_acc = ((l.v_max - v0) / a).min(t);
            let x = v0 * t_acc + 0.5 * a * t_acc * t_acc + (t - t_acc) * l.v_max;
            let v = (v0 + a * t).min(l.v_max);
            let gap = x - length - f.min_gap;
            let safe = krauss_safe_speed(&f, l.brake, v, gap);
            eprintln!("v0 {v0}: {t:.2} s");
            assert!(safe >= l.v_max - 0.05, "v0 {v0}: {t} s, safe {safe}");
            // And no later than it needs: 0.1 s earlier it would brake.
            let t = t - 0.1;
            let t_acc = ((l.v_max - v0) / a).min(t);
            let x = v0 * t_acc + 0.5 * a * t_acc * t_acc + (t - t_acc) * l.v_max;
            let v = (v0 + a * t).min(l.v_max);
            let safe = krauss_safe_speed(&f, l.brake, v, x - length - f.min_gap);
            assert!(safe < l.v_max, "v0 {v0}: {t} s is enough already");
        }
    }
}
