//! Placing a connected car's lease: window offsets from its planned entry, the earliest
//! free slot, and moving a lease later when something of higher precedence takes its place.

use super::*;

impl Scheduler {
    /// Window offsets of a connected car's blocks from its zone entry: the earliest
    /// start assumes it crosses at the speed limit; the latest exit assumes it enters at
    /// `v_entry` and then speeds up at reduced acceleration. Any crossing in between
    /// stays inside. With `v_entry = 0` this is the standstill bound.
    pub(super) fn offsets(&self, path: PathId, margin: Dur, v_entry: f64) -> Vec<Offset> {
        let sp = self.spans(ParticipantKind::V2v, path);
        let (first, _) = self.zone(ParticipantKind::V2v, path);
        let l = &self.cfg.limits;
        let a_slow = l.accel * self.cfg.crossing_accel_factor;
        // A turn's top speed caps the latest exit: a car arriving faster slows to it before
        // the box (entering that much later than planned), then crosses at no more than it.
        // (Planning turns at the cars' own limit let a turning car, slowed by SUMO's
        // junction lane, overstay its windows into a crossing car's.)
        let cap = self.v_cap(path);
        let late = self.slowing_delay(v_entry, cap);
        // Earliest arrival at a block: full acceleration from the entry speed (plus what a
        // car held at the line gains over its stop buffer). A car entering at speed is at
        // v_max already; one starting from the line is seconds later at the far blocks,
        // which is what makes a standing start not hold the whole box.
        let v_in = self.fastest_entry(v_entry);
        sp.iter()
            .map(|b| {
                let fast = earliest_time(b.s_enter - first, v_in, l.accel, l.v_max);
                let slow = late + earliest_time(b.s_exit - first, v_entry.min(cap), a_slow, cap);
                Offset {
                    block: b.block,
                    start: Dur((fast * 1000.0).floor() as i64 - margin.0),
                    end: Dur((slow * 1000.0).ceil() as i64 + margin.0),
                }
            })
            .collect()
    }

    /// The fastest a car planned to enter at `v_entry` may be entering: what full
    /// acceleration over its stop buffer gains a car held at the line, up to the limit.
    pub(super) fn fastest_entry(&self, v_entry: f64) -> f64 {
        let l = &self.cfg.limits;
        (v_entry + (2.0 * l.accel * self.cfg.stop_buffer).sqrt()).min(l.v_max)
    }

    /// The time a car aims to enter when its lease says `te`: a little into the
    /// allowed range `[te, te + late_tolerance]`, so small delays stay inside it.
    pub(super) fn aim(&self, te: Time) -> Time {
        te + Dur(self.cfg.late_tolerance.0 / 4)
    }

    /// The speed a car `d` metres from its zone, at `v0`, will enter with when it
    /// times its arrival for entry `te`.
    pub(super) fn entry_speed(&self, now: Time, d: f64, v0: f64, te: Time) -> f64 {
        self.arrival(now, d, v0, te).entry_speed
    }

    pub(super) fn arrival(&self, now: Time, d: f64, v0: f64, te: Time) -> ArrivalPlan {
        let l = &self.cfg.limits;
        let args = [d, (self.aim(te) - now).secs(), v0, l.accel, l.v_max];
        let key = args.map(f64::to_bits);
        if let Some(plan) = self.arrival_memo.get(key) {
            return plan;
        }
        let plan = plan_arrival(args[0], args[1], args[2], args[3], args[4]);
        self.arrival_memo.set(key, plan);
        plan
    }

    /// Places a connected car's lease at the earliest feasible entry at or after
    /// `t_min`, with window lengths matched to the speed it will enter with. The later
    /// the entry, the slower the arrival and the longer the windows, so iterate; fall
    /// back to the standstill bound if that does not settle.
    pub(super) fn place_car(
        &self,
        now: Time,
        p: &Participant,
        d: f64,
        t_min: Time,
        t: &LeaseTable,
    ) -> Option<(Time, Vec<Offset>)> {
        let mut te = t_min;
        for _ in 0..4 {
            let v_entry = self.entry_speed(now, d, p.speed, te);
            let offs = self.offsets(p.path, self.cfg.v2v_margin, v_entry);
            let v_exit = self.fastest_at_exit(p.path, v_entry);
            let next = self.place(now, &p.id, &offs, v_exit, te, t)?;
            if next == te {
                return Some((te, offs));
            }
            te = next;
        }
        let offs = self.offsets(p.path, self.cfg.v2v_margin, 0.0);
        let v_exit = self.fastest_at_exit(p.path, 0.0);
        self.place(now, &p.id, &offs, v_exit, te, t)
            .map(|te| (te, offs))
    }

    /// The earliest entry time at or after `t_min` at which every offset window is
    /// free (of leases not held by `owner`) and its exit keeps the drivers' following gap
    /// (the car entering its last block at up to `v_exit`), or `None` beyond the horizon.
    pub(super) fn place(
        &self,
        now: Time,
        owner: &ParticipantId,
        offs: &[Offset],
        v_exit: f64,
        t_min: Time,
        t: &LeaseTable,
    ) -> Option<Time> {
        let mut te = t_min;
        let limit = now + self.cfg.max_horizon;
        loop {
            if te > limit {
                return None;
            }
            let mut next = te;
            for o in offs {
                let w = Window::new(te + o.start, te + o.end);
                if let Some(c) = t.block(o.block).first_conflict(&w, Some(owner)) {
                    next = next.max(c.window.end - o.start);
                }
            }
            let next = next.max(self.exit_follow_entry(owner, offs, v_exit, te, t));
            if next == te {
                return Some(te);
            }
            te = next;
        }
    }

    pub(super) fn insert_at(
        &self,
        owner: &ParticipantId,
        offs: &[Offset],
        te: Time,
        t: &mut LeaseTable,
    ) {
        for o in offs {
            let window = Window::new(te + o.start, te + o.end);
            t.block_mut(o.block)
                .insert(Lease::new(owner.clone(), ParticipantKind::V2v, window));
        }
    }

    /// Moves a connected car's lease to the first free slot at or after its current
    /// entry (after something of higher precedence took its place).
    pub(super) fn postpone(
        &self,
        now: Time,
        owner: &ParticipantId,
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
    ) {
        let old = t.windows_of(owner);
        if t.remove_owner(owner) {
            self.displace(now, owner, old, t, events);
        }
    }

    /// Places `old` (a connected car's windows, already out of the table) at the first
    /// free slot at or after its own start, keeping its shape.
    pub(super) fn displace(
        &self,
        now: Time,
        owner: &ParticipantId,
        old: Vec<(BlockId, Window)>,
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
    ) {
        let Some(start) = old.iter().map(|(_, w)| w.start).min() else {
            return;
        };
        let offs: Vec<Offset> = old
            .iter()
            .map(|(b, w)| Offset {
                block: *b,
                start: w.start - start,
                end: w.end - start,
            })
            .collect();
        // Its path is not known here: it may leave at the limit.
        match self.place(now, owner, &offs, self.cfg.limits.v_max, start, t) {
            Some(te) => {
                self.insert_at(owner, &offs, te, t);
                events.push(Event {
                    owner: owner.clone(),
                    kind: EventKind::Postponed,
                });
            }
            None => events.push(Event {
                owner: owner.clone(),
                kind: EventKind::Cancelled,
            }),
        }
    }
}
