//! A connected car before its zone: applying for, keeping, re-placing and bringing forward
//! its lease, and the speed that times its arrival (or stops it at its line).

use super::*;

impl Scheduler {
    /// Lease maintenance and the speed command for one connected car.
    pub(super) fn drive(
        &self,
        now: Time,
        p: &Participant,
        occupied: &Occupied,
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
    ) -> Command {
        let (first, _) = self.zone(p.kind, p.path);
        let phase = self.phase(p);
        let l = self.cfg.limits;
        let cmd = |speed: f64, emergency: bool, reason: Reason| Command {
            id: p.id.clone(),
            speed,
            emergency,
            reason,
            phase,
        };
        let d = first - p.s;
        match phase {
            Phase::PostCrossing => {
                if t.remove_owner(&p.id) {
                    events.push(Event {
                        owner: p.id.clone(),
                        kind: EventKind::Cancelled,
                    });
                }
                cmd(l.v_max, false, Reason::Cruise)
            }
            Phase::Crossing => self.cross(now, p, occupied, t, events, phase),
            Phase::Planning => {
                let own_arrival =
                    now + Dur::from_secs_ceil(earliest_time(d, p.speed, l.accel, l.v_max));
                let held = t.windows_of(&p.id);
                let t_arrive = match self.queue(p, t) {
                    Queue::First => own_arrival,
                    Queue::Behind(leader) => own_arrival.max(leader),
                    // A lease it holds, ahead of a leader that has none, could only hold up
                    // that leader: given up, unless it is too close to stop (or holds the
                    // lock, which it keeps until it has left).
                    Queue::Blocked
                        if held.is_empty()
                            || (self.cfg.policy == Policy::Lease && !self.cannot_stop(p)) =>
                    {
                        if t.remove_owner(&p.id) {
                            events.push(Event {
                                owner: p.id.clone(),
                                kind: EventKind::Cancelled,
                            });
                        }
                        return cmd(self.edge_speed(d), false, Reason::Queued);
                    }
                    Queue::Blocked => own_arrival,
                };
                let entry = self.planned_entry(&held);
                let entry = match (self.cfg.policy, entry) {
                    (Policy::Lock, Some(_)) => return cmd(l.v_max, false, Reason::FollowLease),
                    (Policy::Lock, None) => {
                        if d <= self.cfg.lock_request_distance && self.try_lock(now, p, t, t_arrive)
                        {
                            events.push(Event {
                                owner: p.id.clone(),
                                kind: EventKind::Applied,
                            });
                            return cmd(l.v_max, false, Reason::FollowLease);
                        }
                        None
                    }
                    (Policy::Lease, Some(e)) => {
                        self.maintain(now, p, d, &held, e, t_arrive, t, events)
                    }
                    (Policy::Lease, None) if d <= self.cfg.apply_distance => {
                        let placed = self.place_car(now, p, d, t_arrive, t);
                        placed.map(|(te, offs)| self.apply(p, &offs, te, t_arrive, t, events))
                    }
                    (Policy::Lease, None) => return cmd(self.edge_speed(d), false, Reason::Cruise),
                };
                match entry {
                    Some(te) => {
                        let plan = self.arrival(now, d, p.speed, te);
                        // A long wait would have the car crawl towards the box for tens of
                        // seconds (and block the traffic behind it and SUMO's drivers, who
                        // see it coming). Instead it drives up to the stop line, waits there
                        // and leaves when full acceleration just makes its entry time. The
                        // windows were sized for a slow entry, so the faster start fits them.
                        let v = if plan.entry_speed < CRAWL_SHARE * l.v_max
                            && d > 2.0 * self.cfg.stop_buffer
                        {
                            let slack = (self.aim(te) - now).secs()
                                - earliest_time(d, p.speed, l.accel, l.v_max);
                            if slack <= self.cfg.control_period.secs() {
                                l.v_max
                            } else {
                                self.edge_speed(d)
                            }
                        } else {
                            plan.command
                        };
                        // Never enter before the window opens: keep the stop line unless
                        // the window opens by the time the car gets there.
                        let opens = te - self.cfg.v2v_margin;
                        if now < opens && self.early_even_braking(p, d, (opens - now).secs()) {
                            // Its lease was moved later when it was already too close to stop
                            // normally (a perceived car took the blocks): brake hard if that
                            // still stops it before the zone. Entering at a crawl, seconds
                            // before its windows, put it in the path of the cars holding them.
                            // (Aiming at the normal stop-line speed, with the harder brake
                            // allowed: the speed falls at once, not when it is too late.)
                            if self.edge_speed_with(d, l.emergency_brake) > 0.0 {
                                return cmd(self.edge_speed(d), true, Reason::WaitAtEdge);
                            }
                        }
                        let v = if now >= opens {
                            v
                        } else {
                            v.min(self.edge_speed(d).max(gate_speed(d, (opens - now).secs())))
                        };
                        // Don't block the box: while a non-V2V car stands on its path, or one
                        // pulling away could get onto it first (`pulled_ahead`), it keeps its
                        // stop line (if it still can), whatever its lease says. The standing
                        // car's window is a guess (it may stand on); booked just behind it, a
                        // car drove off the line and, once in the box, had the block ahead
                        // of it, into the car still standing there: seed 2. Regression test:
                        // `a_car_does_not_leave_its_line_onto_a_path_a_standing_non_v2v_car_blocks`.
                        let in_the_way = || {
                            self.swept
                                .first_touch(p.path.0 as usize, p.s, occupied.stood)
                                .is_some()
                                || self.pulled_ahead(now, p, occupied.starting, t)
                        };
                        if !self.cannot_stop(p) && in_the_way() {
                            return cmd(v.min(self.edge_speed(d)), false, Reason::WaitAtEdge);
                        }
                        cmd(v, false, Reason::FollowLease)
                    }
                    None => cmd(self.edge_speed(d), false, Reason::WaitAtEdge),
                }
            }
        }
    }

    /// Where `p` stands in its lane's queue: first, or behind a connected car whose lease
    /// it may follow (its entry at the earliest a headway after that car's), or behind
    /// one it may not (no lease there, or no platoons under this policy).
    fn queue(&self, p: &Participant, t: &LeaseTable) -> Queue {
        let Some(leader) = &p.follows else {
            return Queue::First;
        };
        let (Policy::Lease, Some(headway)) = (self.cfg.policy, self.cfg.platoon_headway) else {
            return Queue::Blocked;
        };
        match self.planned_entry(&t.windows_of(leader)) {
            Some(entry) => Queue::Behind(entry + headway),
            None => Queue::Blocked,
        }
    }

    /// The zone entry a connected car's windows were placed for: the first one's start,
    /// less the margin that pads it (`None` without windows).
    fn planned_entry(&self, windows: &[(BlockId, Window)]) -> Option<Time> {
        let start = windows.iter().map(|(_, w)| w.start).min()?;
        Some(start + self.cfg.v2v_margin)
    }

    /// Whether a car queued behind a connected car applies for a lease at all.
    pub fn platoons(&self) -> bool {
        self.cfg.policy == Policy::Lease && self.cfg.platoon_headway.is_some()
    }

    /// The fastest speed at which a car `d` metres before its first block can still
    /// stop before it (one control period of reaction, then braking).
    pub fn stop_line_speed(&self, d: f64) -> f64 {
        self.edge_speed(d)
    }

    /// The fastest speed that still stops before the first block.
    pub(super) fn edge_speed(&self, d: f64) -> f64 {
        self.edge_speed_with(d, self.cfg.limits.brake)
            .min(self.cfg.limits.v_max)
    }

    /// The fastest speed that still stops before the first block braking at `b`.
    pub(super) fn edge_speed_with(&self, d: f64, b: f64) -> f64 {
        // Largest v with v*T + v^2/(2b) <= distance: one control period at v, then braking.
        let tp = self.cfg.control_period.secs();
        let room = d - self.cfg.stop_buffer;
        let v = if room <= 0.0 {
            0.0
        } else {
            -b * tp + ((b * tp).powi(2) + 2.0 * b * room).sqrt()
        };
        if v < 0.02 * self.cfg.limits.v_max {
            0.0
        } else {
            v
        }
    }

    /// True when a car `d` metres from its zone reaches it within `secs` even braking at
    /// its normal limit from now on.
    pub(super) fn early_even_braking(&self, p: &Participant, d: f64, secs: f64) -> bool {
        let (v, b) = (p.speed, self.cfg.limits.brake);
        let disc = v * v - 2.0 * b * d;
        // disc < 0: normal braking stops it before the zone.
        disc >= 0.0 && (v - disc.sqrt()) / b < secs
    }

    /// Planning-phase upkeep of a held lease: give it up when it can no longer be met
    /// or no longer covers the crossing the car will make (it was postponed and the car
    /// will now arrive slower), bring it forward into a freed gap. Returns the entry
    /// time to aim at.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn maintain(
        &self,
        now: Time,
        p: &Participant,
        d: f64,
        held: &[(BlockId, Window)],
        entry: Time,
        t_arrive: Time,
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
    ) -> Option<Time> {
        let need = self.offsets(
            p.path,
            self.cfg.v2v_margin,
            self.entry_speed(now, d, p.speed, entry),
        );
        // Re-estimates wobble step to step; half a margin of slack keeps a lease from
        // being re-placed for noise while the other half still pads it.
        let slack = Dur(self.cfg.v2v_margin.0 / 2);
        let covers = need.iter().all(|o| {
            held.iter().any(|(b, w)| {
                *b == o.block
                    && w.start <= entry + o.start + slack
                    && entry + o.end <= w.end + slack
            })
        });
        let late = t_arrive > entry + self.cfg.late_tolerance;
        // Too close to stop before its zone: it will enter whatever the table says, so it
        // keeps the lease it has (re-placing it later would let it in without one). If it
        // overstays, the crossing phase extends it.
        if self.cannot_stop(p) {
            return Some(entry);
        }
        if late || !covers {
            // Unreachable within the car's limits, or too short: cancel and reapply.
            t.remove_owner(&p.id);
            events.push(Event {
                owner: p.id.clone(),
                kind: EventKind::Cancelled,
            });
            let (te, offs) = self.place_car(
                now,
                p,
                d,
                t_arrive.max(if late { t_arrive } else { entry }),
                t,
            )?;
            return Some(self.apply(p, &offs, te, entry, t, events));
        }
        if t_arrive + self.cfg.bring_forward_min_gain < entry {
            // Try without its own lease (place ignores the owner's windows anyway);
            // keep the held one unless the gain is worth it.
            if let Some((te, offs)) = self.place_car(now, p, d, t_arrive, t) {
                if te + self.cfg.bring_forward_min_gain < entry {
                    t.remove_owner(&p.id);
                    self.insert_at(&p.id, &offs, te, t);
                    events.push(Event {
                        owner: p.id.clone(),
                        kind: EventKind::BroughtForward,
                    });
                    return Some(te);
                }
            }
        }
        Some(entry)
    }

    /// Registers `p`'s lease placed at entry `te` (Applied; also Postponed when that is later
    /// than `asked`) and returns `te`.
    fn apply(
        &self,
        p: &Participant,
        offs: &[Offset],
        te: Time,
        asked: Time,
        t: &mut LeaseTable,
        events: &mut Vec<Event>,
    ) -> Time {
        self.insert_at(&p.id, offs, te, t);
        events.push(Event {
            owner: p.id.clone(),
            kind: EventKind::Applied,
        });
        if te > asked {
            events.push(Event {
                owner: p.id.clone(),
                kind: EventKind::Postponed,
            });
        }
        te
    }

    /// True when a non-V2V car pulling away could reach a block of `p`'s path, accelerating
    /// as a car can, before `p`'s window there ends: its window, estimated at its speed,
    /// opens seconds later. (A car at its line left as a non-V2V car pulled away from its
    /// own at 2 m/s^2 and met it in the box: city-60 seed 113.) Regression test:
    /// `a_car_does_not_leave_its_line_ahead_of_a_non_v2v_car_pulling_away_across_its_path`.
    fn pulled_ahead(
        &self,
        now: Time,
        p: &Participant,
        starting: &[&Participant],
        t: &LeaseTable,
    ) -> bool {
        let l = &self.cfg.limits;
        starting.iter().any(|o| {
            self.spans(o.kind, o.path)
                .iter()
                .filter(|b| b.s_exit > o.s && !self.ix.blocks[b.block.0 as usize].crosswalk)
                .any(|b| {
                    let Some(mine) = t.block(b.block).of(&p.id) else {
                        return false;
                    };
                    let early =
                        now + Dur::from_secs_ceil(earliest_time(
                            b.s_enter - o.s,
                            o.speed,
                            l.accel,
                            l.v_max,
                        )) - self.cfg.non_v2v_margin;
                    early < mine.window.end
                })
        })
    }

    /// The lock: free only if nobody holds any window from now until this car would be
    /// out; then held as one window from now.
    pub(super) fn try_lock(
        &self,
        now: Time,
        p: &Participant,
        t: &mut LeaseTable,
        t_arrive: Time,
    ) -> bool {
        let offs = self.offsets(p.path, self.cfg.v2v_margin, 0.0);
        let end = offs.iter().map(|o| o.end).max().unwrap_or(Dur(0));
        let w = Window::new(now, t_arrive + end);
        if offs
            .iter()
            .any(|o| t.block(o.block).first_conflict(&w, Some(&p.id)).is_some())
        {
            return false;
        }
        for o in &offs {
            t.block_mut(o.block)
                .insert(Lease::new(p.id.clone(), ParticipantKind::V2v, w));
        }
        true
    }
}

/// A car's place in its approach lane's queue (see `Scheduler::queue`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Queue {
    /// First in its lane.
    First,
    /// Behind a connected car that holds a lease: it may enter from this time on.
    Behind(Time),
    /// Behind a car whose lease it may not follow: no lease of its own yet.
    Blocked,
}
