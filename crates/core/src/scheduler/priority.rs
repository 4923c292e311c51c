//! Registering a perceived participant's (non-V2V car, pedestrian, obstacle) predicted
//! windows: they take precedence over connected leases, with the exceptions that keep a car
//! that is physically crossing a block in it.

use super::*;

impl Scheduler {
    /// Registers a perceived participant's predicted windows. They take precedence:
    /// connected leases in the way are postponed; overlapping priority windows are
    /// merged so that the table covers both and stays free of overlaps.
    /// `held` is the table as read, with the participant's windows of the last step.
    pub(super) fn observe_priority(
        &self,
        now: Time,
        p: &Participant,
        committed: &[BlockId],
        held: &LeaseTable,
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
    ) {
        let sp = self.spans(p.kind, p.path);
        let (first, _) = self.zone(p.kind, p.path);
        if first - p.s > self.cfg.apply_distance {
            return;
        }
        let margin = if p.kind == ParticipantKind::Pedestrian {
            self.cfg.pedestrian_margin
        } else {
            self.cfg.non_v2v_margin
        };
        let cap = now + self.cfg.max_priority_window;
        let moving = p.speed > self.cfg.stationary_speed && p.kind != ParticipantKind::Obstacle;
        let mut any = false;
        for b in sp.iter().filter(|b| b.s_exit > p.s) {
            let w = self.priority_window(now, p, b, margin, cap, moving);
            let Some(w) = self.standing_window(now, p, b, w, moving, committed, t) else {
                continue;
            };
            let Some(w) = after_committed(now, b, w, t) else {
                continue;
            };
            if w.is_empty() {
                continue;
            }
            any = true;
            let w = if moving {
                self.steady_window(now, p, b.block, w, held, t)
            } else {
                w
            };
            self.take_block(now, p, b, w, t, events);
        }
        if any {
            events.push(Event {
                owner: p.id.clone(),
                kind: EventKind::Observed,
            });
        }
    }

    /// The window to register for moving `p` on `block`, given its estimate `w`: the
    /// window it held there (in `held`) while that covers `w`, exceeds it by at most
    /// `priority_tolerance` at either end, and the time beyond `w` is no connected car's
    /// (in `t`), so that it takes from nobody what `w` would not; else `w`. Registering
    /// every step's estimate, which moves by milliseconds with perception's speed,
    /// rewrote its blocks every step: half of all the table's writes in the city. (A
    /// standing participant's hold moves with the clock; held a little further instead,
    /// it stood still a connected car and a non-V2V driver, city-60 seed 119.)
    fn steady_window(
        &self,
        now: Time,
        p: &Participant,
        block: BlockId,
        w: Window,
        held: &LeaseTable,
        t: &LeaseTable,
    ) -> Window {
        let free = |x: Window| {
            x.is_empty()
                || !t
                    .block(block)
                    .leases
                    .iter()
                    .any(|l| l.kind == ParticipantKind::V2v && l.window.overlaps(&x))
        };
        let slack = self.cfg.priority_tolerance;
        held.block(block)
            .of(&p.id)
            .filter(|l| l.kind == p.kind)
            .map(|l| l.window)
            .filter(|h| {
                let from = h.start.max(now);
                h.start <= w.start
                    && h.end >= w.end
                    && w.start - from <= slack
                    && h.end - w.end <= slack
                    && free(Window::new(from, w.start))
                    && free(Window::new(w.end, h.end))
            })
            .unwrap_or(w)
    }

    /// A perceived participant's window on block `b`: from its position and speed, or a
    /// standing hold.
    fn priority_window(
        &self,
        now: Time,
        p: &Participant,
        b: &BlockSpan,
        margin: Dur,
        cap: Time,
        moving: bool,
    ) -> Window {
        if moving {
            let t_in = now + Dur::from_secs_ceil((b.s_enter - p.s).max(0.0) / p.speed) - margin;
            let v_out = if p.kind == ParticipantKind::Pedestrian {
                p.speed.max(self.cfg.pedestrian_exit_speed)
            } else {
                p.speed
            };
            // A car is assumed to pick up speed gently (its window is re-estimated every
            // step it is seen, so one that does not is still covered).
            let t_exit = if p.kind == ParticipantKind::NonV2v {
                let cap = self.v_cap(p.path);
                let slowing = if b.s_enter > p.s {
                    self.slowing_delay(p.speed, cap)
                } else {
                    0.0
                };
                slowing
                    + earliest_time(
                        b.s_exit - p.s,
                        p.speed.min(cap),
                        self.cfg.non_v2v_exit_accel,
                        cap,
                    )
            } else {
                (b.s_exit - p.s) / v_out
            };
            let t_out = now + Dur::from_secs_ceil(t_exit) + margin;
            Window::new(t_in.max(now), t_out.min(cap))
        } else {
            Window::new(now, now + self.cfg.stationary_hold)
        }
    }

    /// A participant standing still: the part of its window it takes from connected cars.
    /// From traced collisions and a standstill (city-60 seed 6, a car held 44 s);
    /// regression tests `a_non_v2v_car_standing_in_a_block_holds_it_against_a_car_at_the_line`
    /// and `a_stopped_participant_gives_way_to_a_car_crossing_even_in_another_cars_decision`.
    #[allow(clippy::too_many_arguments)]
    fn standing_window(
        &self,
        now: Time,
        p: &Participant,
        b: &BlockSpan,
        w: Window,
        moving: bool,
        committed: &[BlockId],
        t: &LeaseTable,
    ) -> Option<Window> {
        if moving || p.kind == ParticipantKind::Obstacle {
            return Some(w);
        }
        {
            // A participant standing still does not take the block from a connected car
            // inside the zone with the block ahead of it, nor from one that holds it: it gets the block up to the next connected lease (none if
            // one holds it now). Displacing would deadlock the two when the one standing
            // waits for that car (a driver yielding to a car already in the junction);
            // once it moves it is observed as moving and takes precedence again.
            // (From the table, too: a committed lease of a car already crossing. A car
            // held in the box stood 44 s for a non-V2V car that, stopped, waited for it:
            // the rule applied only in the held car's own decision, which did not see it.)
            let crossing_waits = t.block(b.block).leases.iter().any(|l| {
                l.kind == ParticipantKind::V2v && l.committed && t.has_begun(&l.owner, now)
            });
            if committed.contains(&b.block) || crossing_waits {
                return None;
            }
            // A car standing *in* the block holds it against cars that have not
            // entered yet: it is there, whoever it waits for. (Capped at the next
            // connected lease, a non-V2V car stopped in the box to turn left had its
            // blocks given to a car at the line, which drove into it: seed 6.)
            if p.kind == ParticipantKind::NonV2v && b.s_enter <= p.s && p.s < b.s_exit {
                Some(w)
            } else {
                let next_v2v = t
                    .block(b.block)
                    .leases
                    .iter()
                    .filter(|l| l.kind == ParticipantKind::V2v && l.window.end > w.start)
                    .map(|l| l.window.start)
                    .min();
                match next_v2v {
                    Some(s) if s <= w.start => None,
                    Some(s) => Some(Window::new(w.start, w.end.min(s))),
                    None => Some(w),
                }
            }
        }
    }

    /// Registers priority window `w` on block `b`, the connected leases in its way put
    /// back after it; an obstacle takes the free parts in its own name (from a traced HIL
    /// run; regression test `an_obstacles_cover_is_its_own_beside_a_non_v2v_cars_window`).
    fn take_block(
        &self,
        now: Time,
        p: &Participant,
        b: &BlockSpan,
        w: Window,
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
    ) {
        // Connected leases in the way give way: take them out, register this
        // window, then put each back at its first free slot after it.
        let displaced: Vec<(ParticipantId, Vec<(BlockId, Window)>)> = t
            .block(b.block)
            .leases
            .iter()
            .filter(|l| l.kind == ParticipantKind::V2v && l.window.overlaps(&w))
            .map(|l| (l.owner.clone(), t.windows_of(&l.owner)))
            .collect();
        // A car whose lease has begun is crossing: it cannot be postponed. It loses only
        // this block (and so is preempted on it); the rest of its lease stays where it
        // is, so nobody is let into the blocks it is about to cross.
        let (active, displaced): (Vec<_>, Vec<_>) = displaced
            .into_iter()
            .partition(|(_, ws)| ws.iter().any(|(_, w)| w.start <= now));
        for (o, _) in &active {
            t.block_mut(b.block).remove(o);
        }
        for (o, _) in &displaced {
            t.remove_owner(o);
        }
        let bl = t.block_mut(b.block);
        if !bl.leases.iter().any(|l| l.window.overlaps(&w)) {
            bl.insert(Lease::new(p.id.clone(), p.kind, w));
        } else if p.kind == ParticipantKind::Obstacle {
            // Only priority windows remain in the way. An obstacle (a lost physical
            // car's stand-in too) takes the parts of its window the others leave
            // free, in its own name. (Merged into a non-V2V car's lease, its cover
            // went when that car was observed again and re-registered: the block a
            // lost physical car stood in was nobody's, HIL agent-restart run.)
            let mut taken: Vec<Window> = bl
                .leases
                .iter()
                .filter(|l| l.window.overlaps(&w))
                .map(|l| l.window)
                .collect();
            taken.sort_by_key(|x| x.start);
            let mut from = w.start;
            for x in taken
                .iter()
                .chain(std::iter::once(&Window::new(w.end, w.end)))
            {
                if x.start > from {
                    let piece = Window::new(from, x.start.min(w.end));
                    bl.insert(Lease::new(p.id.clone(), p.kind, piece));
                }
                from = from.max(x.end);
                if from >= w.end {
                    break;
                }
            }
        } else {
            // Two uncontrolled participants can genuinely conflict: cover their union
            // instead of overlapping.
            for l in bl.leases_mut().iter_mut().filter(|l| l.window.overlaps(&w)) {
                l.window = Window::new(l.window.start.min(w.start), l.window.end.max(w.end));
            }
            fold_overlaps(bl);
        }
        for (o, old) in displaced {
            self.displace(now, &o, old, t, events);
        }
    }
}

/// `w` starting when a car committed to the block, whose window has begun, is out of it
/// (`None`: not before `w` ends).
fn after_committed(now: Time, b: &BlockSpan, w: Window, t: &LeaseTable) -> Option<Window> {
    // A car committed to this block (in it, or unable to stop before it) keeps
    // it: the priority window starts when that car's window ends. The table cannot
    // take a block from a car that is physically crossing it (it said both held it,
    // and the car crossed outside its lease).
    // (Only once its window has begun: one that is still outside gives way, braking
    // as hard as it must; keeping its lease against the perceived car, which does not
    // know of it, made more collisions, not fewer.)
    let committed_end = t
        .block(b.block)
        .leases
        .iter()
        .filter(|l| {
            l.kind == ParticipantKind::V2v
                && l.committed
                && l.window.start <= now
                && l.window.overlaps(&w)
        })
        .map(|l| l.window.end)
        .max();
    match committed_end {
        Some(e) if e >= w.end => None,
        Some(e) => Some(Window::new(w.start.max(e), w.end)),
        None => Some(w),
    }
}
