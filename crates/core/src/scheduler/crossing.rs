//! A connected car in its zone: extending its windows, stopping when preempted, holding the
//! blocks it will stand in, and the kinematic bounds these use.

use super::*;

/// One crossing decision's car: where it is, and how far it needs to stop.
struct Crosser<'a> {
    now: Time,
    p: &'a Participant,
    /// The priority participants following it on its own path, wholly behind it.
    followers: Vec<&'a ParticipantId>,
    /// Barely moving.
    standing: bool,
    /// How far it needs to stop, braking as hard as it can.
    stop: f64,
}

/// What a crossing car must stop for, found block by block.
struct Stops {
    /// It must stop for someone.
    preempted: bool,
    /// It clears a block it is in instead (too close to stop before it).
    clearing: bool,
    /// It must stop before a crosswalk block a pedestrian is on now.
    before_pedestrian: bool,
    /// It must stop before a block ahead that a committed car holds next.
    before_committed: bool,
    /// It must stop before a block ahead that a priority participant holds now, or
    /// before it could be through: it cannot clear a block it is in by driving on.
    before_priority: bool,
    /// It must stop before a non-V2V car standing or pulling away on its swept path.
    before_car: bool,
    /// Distance to the nearest block it must stop before.
    stop_room: f64,
    /// A window of its was extended.
    extended: bool,
    /// When the participants it yields to will have left (if it stops for them).
    hold_until: Time,
}

impl Stops {
    fn new(now: Time) -> Stops {
        Stops {
            preempted: false,
            clearing: false,
            before_pedestrian: false,
            before_committed: false,
            before_priority: false,
            before_car: false,
            stop_room: f64::INFINITY,
            extended: false,
            hold_until: now,
        }
    }
}

impl Scheduler {
    /// Crossing-phase upkeep: extend windows that are about to run out on blocks not yet
    /// left (postponing later connected leases), and stop if preempted.
    pub(super) fn cross(
        &self,
        now: Time,
        p: &Participant,
        occupied: &Occupied,
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
        phase: Phase,
    ) -> Command {
        let (walked, slow) = (occupied.walked, occupied.slow);
        let l = self.cfg.limits;
        let sp = self.spans(p.kind, p.path);
        let remaining: Vec<&BlockSpan> = sp.iter().filter(|b| b.s_exit > p.s).collect();
        let rear = p.s - self.cfg.v2v_footprint.tail - self.cfg.non_v2v_footprint.head;
        let c = Crosser {
            now,
            p,
            followers: occupied
                .on_paths
                .iter()
                .filter(|f| f.path == p.path && f.s <= rear)
                .map(|f| &f.id)
                .collect(),
            standing: p.speed <= self.cfg.stationary_speed,
            stop: p.speed * p.speed / (2.0 * l.emergency_brake),
        };
        let mut st = Stops::new(now);
        for &b in &remaining {
            self.keep_block(&c, b, t, events, &mut st);
        }
        self.stop_for_walkers(&c, &remaining, walked, t, &mut st);
        self.stop_for_slow_cars(&c, slow, &mut st);
        self.stand_clear_of_priority(&c, &remaining, t, &mut st);
        let stop = c.stop;
        let tp = self.cfg.control_period.secs();
        // The stop: braking normally to just before the block it must not enter if that is
        // gentle enough, else as hard as it can from here (the co-simulation brakes it at the
        // emergency limit, as a car would).
        let room = st.stop_room - self.cfg.stop_buffer;
        let v_stop = self.stop_speed(room);
        let gentle = v_stop >= p.speed - l.brake * tp && v_stop > 0.05 * l.v_max;
        // Where it will stand.
        let stop_s = p.s
            + if gentle {
                room.max(0.0)
            } else {
                (p.speed * tp + stop).min(room.max(0.0))
            };
        self.hold_where_stopping(&c, sp, stop_s, t, events, &mut st);
        self.give_up_beyond_the_wait(&c, sp, &st, t, events);
        if st.extended {
            events.push(Event {
                owner: p.id.clone(),
                kind: EventKind::Extended,
            });
        }
        if st.preempted
            && (!st.clearing
                || st.before_pedestrian
                || st.before_committed
                || st.before_priority
                || st.before_car)
        {
            // (Also when it clears a block it is in for a priority participant, if a
            // pedestrian is on the crosswalk block it would have to enter to clear it. A car
            // held for a pedestrian on the crosswalk ahead, whose block in the box a non-V2V
            // car behind it in its lane was then given, drove on "clearing" it, into the
            // pedestrian: seed 12 of city-60. And if a committed car holds the block ahead
            // next: clearing the block it stands in for a non-V2V car, a car held in the box
            // drove into the car crossing ahead of it, city-60 seed 28; standing, it is in
            // the non-V2V driver's sight. And if a priority participant holds the block
            // ahead now or before it could be through: a car held in the box, clearing the
            // block it stood in for a non-V2V car predicted through both, drove into the
            // block ahead and the connected car booked there next, city-60 seed 22.)
            // Stop right before the block it must not enter, not where it is: stopping at
            // once in the middle of the box would leave it on blocks it was about to clear
            // and that others hold next.
            let v = v_stop;
            Command {
                id: p.id.clone(),
                speed: if gentle { v.min(l.v_max) } else { 0.0 },
                emergency: !gentle,
                reason: Reason::Preempted,
                phase,
            }
        } else {
            Command {
                id: p.id.clone(),
                speed: l.v_max,
                emergency: false,
                reason: Reason::FollowLease,
                phase,
            }
        }
    }

    /// One block still ahead or under the car: its window extended, capped at the first
    /// priority window, or the car stopped before it.
    fn keep_block(
        &self,
        c: &Crosser,
        b: &BlockSpan,
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
        st: &mut Stops,
    ) {
        let (now, p, standing) = (c.now, c.p, c.standing);
        let l = self.cfg.limits;
        let cur = t.block(b.block).of(&p.id).map(|l| l.window);
        let inside_now = b.s_enter <= p.s;
        let need_until = now + self.extend_horizon();
        // When it will be out of this block at its current speed (or speeding up).
        let out_by = now + self.time_to_cover(p.path, b.s_exit - p.s, p.speed);
        // The earliest it can reach this block from here.
        let reach = now
            + Dur(
                (earliest_time(b.s_enter - p.s, p.speed, l.accel, l.v_max) * 1000.0).floor() as i64,
            );
        let w = match cur {
            // A block ahead whose window opens later than the car can be there (the
            // table changed under it since it entered): claim it from now, as a block it
            // has no window on. Driving on at the limit took it into the block seconds
            // before its window, and into the car that held the block then.
            Some(w) if !inside_now && w.start > reach => w,
            // A car standing in the zone (preempted) keeps every block it still needs a
            // full extension beyond the time it needs to be out from standstill, renewed
            // every step: others then book far enough behind it that they can still be
            // postponed when it is held longer (extending only when its window was about
            // to run out let a car book right behind it that could no longer stop).
            Some(w) if standing && w.end < out_by + self.cfg.extend_by => w,
            Some(w) if w.end > need_until && (!inside_now || w.start <= now) => return,
            // About to run out, but it will be out in time: no extension needed.
            Some(w) if out_by <= w.end && (!inside_now || w.start <= now) => return,
            Some(w) => w,
            // Inside the zone without a window on this block (lease lost or never
            // granted): claim it from now.
            None => Window::new(now, now),
        };
        // A block it is in is claimed from now; one ahead from the earliest it can be
        // there. (Claimed from now, a car following another through the box at a
        // headway asked for the block the other was still leaving, was refused its
        // extension for those milliseconds, and braked hard in the box: city-60 with
        // platoons, seed 121.)
        let from = if inside_now {
            now
        } else {
            (reach - self.cfg.v2v_margin).max(now)
        };
        let want = Window::new(
            w.start.min(from),
            (w.end.max(now) + self.cfg.extend_by).max(if standing {
                out_by + self.cfg.extend_by
            } else {
                now
            }),
        );
        // Priority windows are never moved: cap the extension at the first one. Not at a
        // follower's: it cannot be on the block before this car has left it, and its
        // window goes after the extension. (Capped there, a car standing in the box could
        // never extend past the windows of the non-V2V drivers queued behind it on its
        // path, each placed right after its own, and stood there for minutes: the demand
        // study at 600 vehicles/h per approach, 80% connected, seed 2.)
        self.move_followers_after(c, b.block, want, t);
        let cap = t
            .block(b.block)
            .leases
            .iter()
            .filter(|x| {
                x.kind.has_priority() && x.window.end > want.start && x.window.start < want.end
            })
            .map(|x| x.window.start)
            .min();
        let Some(want) = self.within_priority(c, b, want, cap, out_by, need_until, t, st) else {
            return;
        };
        let held = if inside_now && standing {
            Held::In
        } else {
            Held::No
        };
        st.extended |= self.extend(now, p, b.block, want, held, t, events);
        let got = t.block(b.block).of(&p.id).map(|l| l.window);
        // Extended less than asked (a committed car's lease comes next) and not enough
        // to be out of a block it has not entered: as good as refused. (Kept, a car
        // released from a stop 2 m before the box drove on with windows that ended
        // before it could be through, found itself too close to stop when they did,
        // and "cleared" the block into the committed car: city-60 seeds 10 and 12.)
        // (Short by less than half a margin is not short: the window is padded by a
        // margin, and so is the next car's. Stopping for a few milliseconds' overstay
        // made most of the crossing cars' emergency stops, and a car braking to a stop
        // overstays the blocks it is in by far more than it would have driving on:
        // city-60 seed 10, 28 ms short, stopped in a block a committed car then crossed.)
        self.note_refusal(c, b, got, want, out_by, reach, t, st);
    }

    /// The windows on `block` of the priority participants following the crossing car,
    /// moved to begin after `want` (dropped where nothing is left of them).
    fn move_followers_after(&self, c: &Crosser, block: BlockId, want: Window, t: &mut LeaseTable) {
        if c.followers.is_empty() {
            return;
        }
        let bl = t.block_mut(block);
        let behind = |x: &Lease| {
            x.kind.has_priority() && c.followers.contains(&&x.owner) && x.window.overlaps(&want)
        };
        if !bl.leases.iter().any(behind) {
            return;
        }
        let moved: Vec<Lease> = bl.leases.iter().filter(|x| behind(x)).cloned().collect();
        bl.leases_mut().retain(|x| !behind(x));
        for mut x in moved {
            x.window = Window::new(x.window.start.max(want.end), x.window.end);
            if !x.window.is_empty() && bl.first_conflict(&x.window, None).is_none() {
                bl.insert(x);
            }
        }
    }

    /// `want` capped at the first priority window on the block (`cap`), or `None` when
    /// the car stops before the block (or clears it and needs nothing more there).
    #[allow(clippy::too_many_arguments)]
    fn within_priority(
        &self,
        c: &Crosser,
        b: &BlockSpan,
        want: Window,
        cap: Option<Time>,
        out_by: Time,
        need_until: Time,
        t: &mut LeaseTable,
        st: &mut Stops,
    ) -> Option<Window> {
        let (now, p, standing, stop) = (c.now, c.p, c.standing, c.stop);
        let inside_now = b.s_enter <= p.s;
        match cap {
            Some(c) if c <= now => {
                // Stop if it still can before this block; a car already in it, or too
                // close to stop, clears it instead: stopping in the box would trap the
                // participant it yields to (who waits for the box to clear).
                if b.s_enter - p.s > stop {
                    st.preempted = true;
                    st.before_priority = true;
                    st.stop_room = st.stop_room.min(b.s_enter - p.s);
                    let prio_end = self.priority_end(now, b.block, t);
                    st.hold_until = st.hold_until.max(prio_end);
                    if standing {
                        // Standing in the zone, it books the block from when the priority
                        // window ends, marked committed: the table then says a car in the
                        // zone waits for it, which every agent's give-way rule for a
                        // participant that stops sees (not only this car's own).
                        let w = Window::new(
                            prio_end,
                            prio_end
                                + self.time_to_cover(p.path, b.s_exit - p.s, 0.0)
                                + self.cfg.v2v_margin,
                        );
                        if t.block(b.block).of(&p.id).is_none()
                            && t.block(b.block).first_conflict(&w, Some(&p.id)).is_none()
                        {
                            t.block_mut(b.block).insert(Lease {
                                committed: true,
                                ..Lease::new(p.id.clone(), ParticipantKind::V2v, w)
                            });
                        }
                    }
                    return None;
                }
                st.clearing = true;
                // It will still be in the block when the priority window ends: hold the
                // block from then on, so no connected car is let in behind it.
                let prio_end = self.priority_end(now, b.block, t);
                let until = out_by + self.cfg.v2v_margin;
                let later_prio = t.block(b.block).leases.iter().any(|x| {
                    x.kind.has_priority() && x.window.start >= prio_end && x.window.start < until
                });
                if until <= prio_end || later_prio {
                    return None;
                }
                Some(Window::new(prio_end, until))
            }
            Some(c) => {
                st.preempted |= c < need_until;
                // It cannot be out before the priority window opens: it stops before
                // the block if it still can. (Stopping only before the block where
                // its own window ran out, a car restarted standing at the box's edge
                // rolled into a block it would still be in when a non-V2V car, which
                // does not know of it, drove through: HIL agent-restart run.)
                if !inside_now && out_by > c && b.s_enter - p.s > stop {
                    st.stop_room = st.stop_room.min(b.s_enter - p.s);
                    let prio_end = t
                        .block(b.block)
                        .leases
                        .iter()
                        .filter(|x| x.kind.has_priority() && x.window.start == c)
                        .map(|x| x.window.end)
                        .max()
                        .unwrap_or(c);
                    st.hold_until = st.hold_until.max(prio_end);
                    st.preempted = true;
                    st.before_priority = true;
                    return None;
                }
                Some(Window::new(want.start, c))
            }
            None => Some(want),
        }
    }

    /// After extending: a window got shorter than asked, or none, or one that opens after
    /// the car can be there, is as good as refused; short by under half a margin is not
    /// short. From traced collisions (city-60 seeds 10 and 12); regression tests
    /// `a_crossing_car_whose_claim_on_a_block_ahead_is_refused_stops_before_it` and
    /// `a_crossing_car_a_few_milliseconds_short_on_a_block_ahead_drives_on_not_brakes`.
    #[allow(clippy::too_many_arguments)]
    fn note_refusal(
        &self,
        c: &Crosser,
        b: &BlockSpan,
        got: Option<Window>,
        want: Window,
        out_by: Time,
        reach: Time,
        t: &LeaseTable,
        st: &mut Stops,
    ) {
        let (p, stop) = (c.p, c.stop);
        let inside_now = b.s_enter <= p.s;
        let tolerance = Dur(self.cfg.v2v_margin.0 / 2);
        let short =
            got.is_some_and(|g| !inside_now && g.end < want.end && g.end + tolerance < out_by);
        // Its window there still opens after it can be there (the claim from now above
        // was refused: another car holds the block now): a crossing car is driven at
        // the limit or stopped, so it stops before the block as for a refusal. (Kept, it
        // drove on at the limit towards a block it had a window on only 15 s later,
        // into the car standing there: city-60 at 450/h, seed 3.)
        let early = got.is_some_and(|g| !inside_now && g.start > reach);
        if got.is_none() || short || early {
            // Refused (a committed car holds it): stop before it if it still can, as for
            // a priority window; else clear it.
            if b.s_enter - p.s > stop {
                st.preempted = true;
                st.before_committed = true;
                st.stop_room = st.stop_room.min(b.s_enter - p.s);
                // Until the lease that refused it ends: one that has begun, or a
                // committed one. (Every lease on the block counted, so the cars it had
                // postponed there with its own hold pushed the hold further, and it
                // them: seed 1 of city-60 had a hold grow 9 s a step, and a car wait
                // 250 s at the line.)
                st.hold_until = st.hold_until.max(self.refused_until(c, b, t));
            } else if got.is_none() {
                st.clearing = true;
            }
        }
    }

    /// Until when the leases that refuse a crossing car a block keep it out: the others'
    /// leases there in force now, then each committed one that follows before the car,
    /// starting from a standstill, could be through the block in the gap. (Counting every
    /// committed lease on the block, however late, made a runaway: the car's hold on the
    /// blocks it stood in postponed a committed car's lease behind it, which moved the
    /// hold later, which postponed that lease again, 7 s a step: city-60 at 1,000
    /// vehicles/h per approach, seed 1, a car held 70 s for a car that had passed.)
    fn refused_until(&self, c: &Crosser, b: &BlockSpan, t: &LeaseTable) -> Time {
        let need =
            self.time_to_cover(c.p.path, b.s_exit - c.p.s, 0.0) + Dur(2 * self.cfg.v2v_margin.0);
        let mut until = c.now;
        // (Leases on a block are sorted by start.)
        for x in t
            .block(b.block)
            .leases
            .iter()
            .filter(|x| x.owner != c.p.id && x.window.end > c.now)
        {
            if x.window.start >= until + need {
                break;
            }
            if x.window.start <= c.now || x.committed {
                until = until.max(x.window.end);
            }
        }
        until
    }

    /// Walkers on crosswalk blocks still ahead. From a traced HIL run (a car stopped for a
    /// walker stood in a block without a lease when its agent died); regression test
    /// `a_pedestrian_on_a_crosswalk_block_ahead_stops_a_car_whose_lease_holds_it`.
    fn stop_for_walkers(
        &self,
        c: &Crosser,
        remaining: &[&BlockSpan],
        walked: &[BlockId],
        t: &LeaseTable,
        st: &mut Stops,
    ) {
        let (now, p, stop) = (c.now, c.p, c.stop);
        // A pedestrian on a crosswalk block still ahead of it (by where they are, whatever
        // the table says: a car that had the block first keeps it there) stops it before
        // the block if it can; inside the block already, it stops only when barely moving.
        for b in remaining.iter().filter(|b| walked.contains(&b.block)) {
            if b.s_enter - p.s > stop {
                st.stop_room = st.stop_room.min(b.s_enter - p.s);
            } else if stop < CRAWL_STOP_LANES * self.ix.spec.lane_width {
                st.stop_room = 0.0;
            } else {
                continue;
            }
            st.preempted = true;
            st.before_pedestrian = true;
            // Until the walker's window there ends (at least a standing hold): the blocks it
            // will stand in are held that long now, not only renewed step by step. (Held
            // only while its agent renewed them, a physical car stopped for a walker on its
            // exit crosswalk stood 1 s in a block without a lease when its agent died:
            // HIL agent-restart run.)
            st.hold_until = st
                .hold_until
                .max(self.priority_end(now, b.block, t))
                .max(now + self.cfg.stationary_hold);
        }
    }

    /// Non-V2V cars standing or pulling away slowly on its swept path. From a traced
    /// collision (city-60 seed 160); regression test
    /// `a_crossing_car_stops_before_a_non_v2v_car_standing_across_its_path`.
    fn stop_for_slow_cars(&self, c: &Crosser, slow: &[OrientedBox], st: &mut Stops) {
        let (now, p, stop) = (c.now, c.p, c.stop);
        // A non-V2V car standing, or pulling away slowly, where this car's footprint would
        // touch it further on: it stops before it if it still can, whatever the table says
        // (the table says blocks, and a car standing may wait for anyone, this car too).
        // (Given the block the driver's tail was in, a car crossing from its line drove
        // into a driver stopped for walkers in the middle of its left turn: city-60 seed
        // 160.)
        if let Some(touch) = self.swept.first_touch(p.path.0 as usize, p.s, slow) {
            if touch - p.s > stop {
                st.stop_room = st.stop_room.min(touch - p.s);
                st.hold_until = st.hold_until.max(now + self.cfg.stationary_hold);
                st.preempted = true;
                st.before_car = true;
            }
        }
    }

    /// Where it would stand, clear of the blocks priority participants need. From traced
    /// collisions (city-60 seeds 79 and 111); regression test
    /// `a_preempted_car_does_not_stop_in_a_block_a_priority_participant_needs_next`.
    fn stand_clear_of_priority(
        &self,
        c: &Crosser,
        remaining: &[&BlockSpan],
        t: &LeaseTable,
        st: &mut Stops,
    ) {
        let (now, p, stop) = (c.now, c.p, c.stop);
        let l = self.cfg.limits;
        // Where it would stand, it must not stand in a block a priority participant holds
        // before the car could be out of it again (after those it yields to have left): it
        // stops before that block instead, if it still can gently. (Moving up to the block
        // it had to stop before, a car just off its line stood in the block before it, where
        // the turning driver it had given way to passed next and met its corner: city-60
        // seeds 79 and 111. Braking hard for it from speed, a car stood in the middle of
        // the box, in the way of the cars booked there next: seed 9.)
        let tp = self.cfg.control_period.secs();
        if st.preempted && st.stop_room.is_finite() {
            let stand_at = p.s + st.stop_room;
            for b in remaining
                .iter()
                .filter(|b| b.s_enter - p.s > stop && b.s_enter < stand_at && b.s_exit > stand_at)
            {
                let free_by = st.hold_until + self.time_to_cover(p.path, b.s_exit - stand_at, 0.0);
                let needed = t.block(b.block).leases.iter().any(|x| {
                    x.kind.has_priority() && x.window.end > now && x.window.start < free_by
                });
                let room = b.s_enter - p.s - self.cfg.stop_buffer;
                if needed && room > 0.0 && self.stop_speed(room) >= p.speed - l.brake * tp {
                    st.stop_room = st.stop_room.min(b.s_enter - p.s);
                }
            }
        }
    }

    /// The blocks it will stand in, held until those it yields to are gone. From traced
    /// collisions and a standstill (city-60 seeds 19 and 27); regression tests
    /// `a_car_braking_to_a_stop_in_the_box_holds_the_blocks_it_will_stand_in` and
    /// `a_car_braking_to_a_stop_holds_only_the_blocks_up_to_where_it_will_stand`.
    fn hold_where_stopping(
        &self,
        c: &Crosser,
        sp: &[BlockSpan],
        stop_s: f64,
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
        st: &mut Stops,
    ) {
        let (now, p, standing) = (c.now, c.p, c.standing);
        // A car that stops inside the zone stands on the blocks before the one it yields
        // to until that participant is gone: hold them that long now, while whoever
        // booked them next can still stop (extending step by step once it stands let a
        // car book right behind it that no longer could).
        if st.preempted && !st.clearing && st.hold_until > now {
            // (Only the blocks it will stand in or pass, not those in the stop buffer beyond:
            // a car standing before two blocks held both, the one it waited for and the one
            // before it, which a car held facing it needed; each waited for the other for the
            // rest of the run: city-60 seed 27.)
            for b in sp.iter().filter(|b| b.s_exit > p.s && b.s_enter <= stop_s) {
                let out = st.hold_until
                    + self.time_to_cover(p.path, b.s_exit - stop_s, 0.0)
                    + self.cfg.v2v_margin;
                let cur = t.block(b.block).of(&p.id).map(|l| l.window);
                if cur.is_some_and(|w| w.end >= out) {
                    continue;
                }
                // A block it will still be in once stopped is one it stands in: its hold
                // there comes before a committed car that has not begun to cross (see
                // `extend`). (Held only as firmly as a car still driving through, a car
                // braking for a pedestrian on its exit crosswalk stopped on two blocks whose
                // hold a car waiting at its line, committed, had refused; that car drove off
                // into it: city-60 seed 19, once stops were braked at the car's limit.)
                // (A car brakes to within a few centimetres of where it aims: one that was
                // to stop right at a block's exit, 6 cm short, stood in it while the car
                // booked there next, committed, drove through: city-60 with platoons,
                // seed 94.)
                let held = if standing && b.s_enter <= p.s {
                    Held::In
                } else if b.s_exit > stop_s - 0.5 * self.cfg.stop_buffer {
                    Held::Stopping
                } else {
                    Held::No
                };
                let start = cur.map_or(now, |w| w.start.min(now));
                let cap = t
                    .block(b.block)
                    .leases
                    .iter()
                    .filter(|x| {
                        x.kind.has_priority() && x.window.end > start && x.window.start < out
                    })
                    .map(|x| x.window.start)
                    .min();
                let want = Window::new(start, cap.map_or(out, |c| c.min(out)));
                if want.end > cur.map_or(start, |w| w.end) {
                    st.extended |= self.extend(now, p, b.block, want, held, t, events);
                }
            }
        }
    }

    /// A car standing in its zone that waits for a connected car's lease on a block ahead
    /// gives up the blocks from that one on that it has not entered: it cannot use them
    /// before the other car is through, and that car may need them to get through. It
    /// claims them again from the moment it can go (a car in its zone without a window
    /// on a block claims it from now). (Kept, two cars held each other: one standing at
    /// the box's edge kept the block the other needed next, renewed every step, while
    /// waiting for the block the other stood in; neither moved for the rest of the run:
    /// city-60 at 800 vehicles/h per approach, 80% connected, seed 2. The same wait had
    /// come about with the stop buffer's blocks: city-60 seed 27.)
    fn give_up_beyond_the_wait(
        &self,
        c: &Crosser,
        sp: &[BlockSpan],
        st: &Stops,
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
    ) {
        let p = c.p;
        if !(c.standing && st.preempted && st.before_committed && !st.clearing) {
            return;
        }
        let wait_at = p.s + st.stop_room;
        let mut gave_up = false;
        for b in sp
            .iter()
            .filter(|b| b.s_enter > p.s && b.s_enter >= wait_at)
        {
            gave_up |= t.block_mut(b.block).remove(&p.id).is_some();
        }
        if gave_up {
            events.push(Event {
                owner: p.id.clone(),
                kind: EventKind::Cancelled,
            });
        }
    }

    /// The speed from which a car stops within `room` braking normally, after one control
    /// period of reaction (0 without room).
    fn stop_speed(&self, room: f64) -> f64 {
        if room <= 0.0 {
            return 0.0;
        }
        let b = self.cfg.limits.brake;
        let tp = self.cfg.control_period.secs();
        -b * tp + ((b * tp).powi(2) + 2.0 * b * room).sqrt()
    }

    /// Time for a crossing car on `path` to cover `d` from speed `v0` (reduced
    /// acceleration, no faster than its movement allows).
    pub(super) fn time_to_cover(&self, path: PathId, d: f64, v0: f64) -> Dur {
        let l = self.cfg.limits;
        let cap = self.v_cap(path);
        Dur::from_secs_ceil(
            self.slowing_delay(v0, cap)
                + earliest_time(
                    d,
                    v0.min(cap),
                    l.accel * self.cfg.crossing_accel_factor,
                    cap,
                ),
        )
    }

    /// How far ahead a crossing car makes sure its windows last until it is out: at least
    /// the moment a car booked behind it becomes committed (its stopping time at the speed
    /// limit, one control period, both margins), so that one can still be postponed. An
    /// extension asked for only 0.5 s ahead found the car behind committed at city speeds,
    /// and a car that ran late cleared the block outside its lease.
    pub(super) fn extend_horizon(&self) -> Dur {
        let l = &self.cfg.limits;
        let commit = Dur::from_secs_ceil(l.v_max / l.brake)
            + self.cfg.control_period
            + self.cfg.v2v_margin
            + self.cfg.v2v_margin;
        Dur(self.cfg.extend_threshold.0.max(commit.0))
    }

    /// A movement's top speed through the box: its turn's, or the cars' own limit.
    pub(super) fn v_cap(&self, path: PathId) -> f64 {
        self.cfg
            .limits
            .v_max
            .min(self.ix.paths[path.0 as usize].v_limit)
    }

    /// Seconds a car at `v` loses slowing to `cap` (braking at its limit, as late as it
    /// can) against holding `v` over the same distance: it enters that much later.
    pub(super) fn slowing_delay(&self, v: f64, cap: f64) -> f64 {
        if v <= cap {
            0.0
        } else {
            (v - cap).powi(2) / (2.0 * self.cfg.limits.brake * v)
        }
    }

    /// How far a car moves before it can stop (one control period, then braking).
    pub(super) fn stopping_distance(&self, p: &Participant) -> f64 {
        // A car standing before its zone has stopped: it needs no room, not even the stop
        // buffer (which is where to stop, not what braking needs). Counted, a car that had crept into the
        // buffer at its line (its window opening as it got there) kept a lease that a
        // non-V2V car had just cut blocks out of, "could not stop", rolled into the box and
        // stood in that car's way (city-60 seed 21, 229 s).
        if p.speed <= self.cfg.stationary_speed && p.s < self.zone(p.kind, p.path).0 {
            return 0.0;
        }
        p.speed * self.cfg.control_period.secs()
            + p.speed * p.speed / (2.0 * self.cfg.limits.brake)
            + self.cfg.stop_buffer
    }

    /// True when a connected car can no longer stop before its zone (or is in it).
    pub(super) fn cannot_stop(&self, p: &Participant) -> bool {
        let (first, last) = self.zone(p.kind, p.path);
        p.s < last && first - p.s < self.stopping_distance(p)
    }

    /// The blocks a connected car is in, or can no longer stop before: its leases on
    /// them are marked committed in the table, for every other car to respect.
    pub(super) fn committed_blocks(&self, p: &Participant) -> Vec<BlockId> {
        let d = self.stopping_distance(p);
        self.spans(p.kind, p.path)
            .iter()
            .filter(|b| b.s_exit > p.s && b.s_enter - p.s < d)
            .map(|b| b.block)
            .collect()
    }

    /// When the priority windows on `block` that hold it now end.
    pub(super) fn priority_end(&self, now: Time, block: BlockId, t: &LeaseTable) -> Time {
        t.block(block)
            .leases
            .iter()
            .filter(|x| x.kind.has_priority() && x.window.start <= now && x.window.end > now)
            .map(|x| x.window.end)
            .max()
            .unwrap_or(now)
    }

    /// Gives `p` the window `want` on `block` (an extension), postponing the connected
    /// cars in the way. A committed car (in the zone, or too close to stop before it)
    /// cannot be postponed (it would enter anyway): the extension stops at its window.
    /// Returns whether the table changed.
    ///
    /// A car standing in the block it extends (`Held::In`) also postpones a
    /// committed lease that has not begun: it will not be out in time whatever the table
    /// says, and the mark can be stale (a car that could not stop on its approach and then
    /// did, at the line, keeps it). Kept against such a mark, the held car's window ran
    /// out while it stood in the block and the car from the line drove into it. (A car
    /// still moving through the block does not: it may well be out in time.) A car braking
    /// to a stop in the block (`Held::Stopping`) does the same to a car that has not begun
    /// to cross.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn extend(
        &self,
        now: Time,
        p: &Participant,
        block: BlockId,
        want: Window,
        held: Held,
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
    ) -> bool {
        let crossing_other = t
            .block(block)
            .leases
            .iter()
            .filter(|x| {
                x.owner != p.id
                    && !x.kind.has_priority()
                    && x.committed
                    && match held {
                        Held::No => true,
                        Held::In => x.window.start <= now,
                        // Not one that is crossing already (its lease has begun elsewhere):
                        // it may be about to reach the block. (Moved, two cars braking in
                        // the box took each other's next blocks and stood facing each
                        // other for the rest of the run.)
                        Held::Stopping => x.window.start <= now || t.has_begun(&x.owner, now),
                    }
                    && x.window.overlaps(&want)
            })
            .map(|x| x.window.start)
            .min();
        let want = match crossing_other {
            Some(c) if c <= want.start => return false,
            Some(c) => Window::new(want.start, c),
            None => want,
        };
        let was = t.block_mut(block).remove(&p.id);
        let others: Vec<ParticipantId> = t
            .block(block)
            .leases
            .iter()
            .filter(|x| x.window.overlaps(&want))
            .map(|x| x.owner.clone())
            .collect();
        let committed = was.is_some_and(|l| l.committed);
        t.block_mut(block).insert(Lease {
            committed,
            ..Lease::new(p.id.clone(), ParticipantKind::V2v, want)
        });
        for o in others {
            self.postpone(now, &o, t, events);
        }
        true
    }
}
