//! The referee of an intersection that runs without a co-simulation: what it watches of
//! the physical cars (their states and the lease table, each step) and what it makes of
//! it. Pure: the states, the table and the time come in; tallies and notices go out.

use leaseway_agent::{stand_in_name, stand_in_prefix, Seen};
use leaseway_core::{
    Approach, BlockId, Cover, Footprint, Intersection, LeaseTable, OrientedBox, ParticipantId,
    ParticipantKind, Phase, Time, Turn, Vec2,
};
use leaseway_store::{TrafficObject, VehicleState};
use serde::Serialize;
use std::collections::BTreeSet;

/// A standing obstacle the intersection puts in the box (the paper's fourth experiment):
/// published as traffic from `appears_s` until `clears_s`.
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle {
    /// Its name (the owner of the priority leases the cars take for it).
    pub id: String,
    /// Where, intersection frame, metres.
    pub pos: Vec2,
    /// When it appears, intersection s.
    pub appears_s: f64,
    /// When it is gone (never, without).
    pub clears_s: Option<f64>,
}

/// A simulated non-V2V car with no agent (the paper's third experiment): it drives its
/// path at a constant speed from `depart_s`, stops for nobody, and is published as
/// traffic for the agents within their range.
#[derive(Clone, Debug, PartialEq)]
pub struct BlindCar {
    /// Its name.
    pub id: String,
    /// Where it comes from.
    pub from: Approach,
    /// What it does.
    pub turn: Turn,
    /// When it sets off from the start of its path, intersection s.
    pub depart_s: f64,
    /// Its speed, intersection m/s.
    pub speed: f64,
}

/// One physical car in the report.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct CarReport {
    /// Its name.
    pub id: String,
    /// States it published that the referee used.
    pub states: u64,
    /// First step its body was on a block, intersection s.
    pub entered_s: Option<f64>,
    /// First step it was past its last block.
    pub exited_s: Option<f64>,
    /// `exited_s - entered_s`.
    pub crossing_s: Option<f64>,
    /// Steps its body was on a block.
    pub steps_in_box: u64,
    /// Steps it was on a block with no lease of its own in force there and no priority
    /// participant's window either.
    pub outside_lease_steps: u64,
    /// Steps it was on a block on a priority participant's window (clearing it).
    pub clearing_steps: u64,
    /// Seconds its newest state was older than the intersection's `lost_after` (a
    /// stopped obstacle stood in for it meanwhile).
    pub lost_s: f64,
    /// Times it came back while its stand-in held blocks, which were handed back to it.
    pub hand_overs: u64,
    /// It crossed and gave its leases up.
    pub crossed: bool,
}

/// Two bodies whose footprints overlapped.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub struct Contact {
    /// One.
    pub a: String,
    /// The other.
    pub b: String,
    /// First step it was seen, intersection ms.
    pub at_ms: i64,
}

/// What the referee found over a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Verdict {
    /// Each car.
    pub cars: Vec<CarReport>,
    /// First entry into the box to last exit, s (every car crossed).
    pub crossing_time_s: Option<f64>,
    /// Pairs of overlapping leases on one block, each pair once.
    pub overlaps: usize,
    /// Bodies that touched (cars, blind cars, obstacles), each pair once.
    pub contacts: Vec<Contact>,
    /// Obstacles and blind cars that got a priority lease from a car's agent.
    pub leased_for: Vec<String>,
    /// What failed: empty when the run is good.
    pub problems: Vec<String>,
}

struct Watched {
    report: CarReport,
    last: Option<VehicleState>,
    lost_since: Option<f64>,
    /// Heard from again this step, after it was lost: its stand-in's blocks go back to it.
    back: bool,
}

/// Where a car is at `t` by its state: dead-reckoned from its measurement, as the
/// co-simulation's bridge does (the agent decides on the car where it will be, not where
/// it was measured: checked at the measured place, a car that had just given up its lease
/// on leaving a block was still "in" it for a step). A lost car was told to stop: it is
/// where it was last seen.
fn reckoned(s: &VehicleState, t: f64, lost: bool) -> Vec2 {
    let at = Vec2::new(s.location[0], s.location[1]);
    if lost {
        return at;
    }
    at + Vec2::new(s.speed[0], s.speed[1]) * (t - s.time.secs()).max(0.0)
}

/// Watches the cars and the table, step by step.
pub struct Referee {
    ix: Intersection,
    footprint: Footprint,
    lost_after_s: f64,
    cars: Vec<Watched>,
    obstacles: Vec<Obstacle>,
    blind: Vec<BlindCar>,
    overlaps: BTreeSet<(u16, String, String)>,
    contacts: BTreeSet<(String, String)>,
    contact_list: Vec<Contact>,
    leased_for: BTreeSet<String>,
    /// Cars back from lost this step, with the blocks they are in or have ahead.
    hand_overs: Vec<(ParticipantId, Vec<BlockId>)>,
    /// (block, owner) pairs in the table at the last step: a lease taken or given up is
    /// said once.
    held: BTreeSet<(u16, String)>,
    notices: Vec<String>,
}

impl Referee {
    /// A referee of `cars` on `ix`; `k`: intersection metres per QCar metre.
    pub fn new(
        ix: Intersection,
        k: f64,
        cars: &[String],
        obstacles: Vec<Obstacle>,
        blind: Vec<BlindCar>,
        lost_after_s: f64,
    ) -> Referee {
        let q = Footprint::QCAR;
        Referee {
            ix,
            footprint: Footprint {
                head: q.head * k,
                tail: q.tail * k,
                width: q.width * k,
            },
            lost_after_s,
            cars: cars
                .iter()
                .map(|id| Watched {
                    report: CarReport {
                        id: id.clone(),
                        ..Default::default()
                    },
                    last: None,
                    lost_since: None,
                    back: false,
                })
                .collect(),
            obstacles,
            blind,
            overlaps: BTreeSet::new(),
            contacts: BTreeSet::new(),
            contact_list: Vec::new(),
            leased_for: BTreeSet::new(),
            held: BTreeSet::new(),
            hand_overs: Vec::new(),
            notices: Vec::new(),
        }
    }

    /// The cars' names, in order.
    pub fn car_ids(&self) -> Vec<String> {
        self.cars.iter().map(|c| c.report.id.clone()).collect()
    }

    /// What the intersection publishes as traffic at `t`: the obstacles standing and the
    /// blind cars on their way.
    pub fn traffic(&self, t: f64) -> Vec<TrafficObject> {
        let standing = self
            .obstacles
            .iter()
            .filter(move |o| t >= o.appears_s && o.clears_s.is_none_or(|c| t < c))
            .map(|o| TrafficObject {
                id: o.id.clone(),
                kind: ParticipantKind::Obstacle,
                location: [o.pos.x, o.pos.y],
                speed: [0.0, 0.0],
            });
        let driving = self.blind.iter().filter_map(|b| {
            let (pos, dir) = self.blind_pose(b, t)?;
            Some(TrafficObject {
                id: b.id.clone(),
                kind: ParticipantKind::NonV2v,
                location: [pos.x, pos.y],
                speed: [dir.x * b.speed, dir.y * b.speed],
            })
        });
        standing.chain(driving).collect()
    }

    /// Where a blind car is at `t` (none before it departs or after its path ends).
    fn blind_pose(&self, b: &BlindCar, t: f64) -> Option<(Vec2, Vec2)> {
        let path = self.ix.find_path(b.from, 0, b.turn)?;
        let line = &self.ix.non_v2v_paths[path.id.0 as usize].line;
        let s = (t - b.depart_s) * b.speed;
        (0.0..=line.length()).contains(&s).then(|| line.pose_at(s))
    }

    /// One step at `t`: each car's newest state (`None`: nothing new), and the table.
    pub fn observe(&mut self, t: f64, states: &[Option<VehicleState>], table: &LeaseTable) {
        self.check_overlaps(t, table);
        let now = Time::from_secs(t);
        for (i, st) in states.iter().enumerate() {
            self.take_state(i, t, st.clone());
            self.check_blocks(i, t, now, table);
        }
        self.check_contacts(t);
        self.say_lease_changes(t, table);
        // A perceived participant's leases are owned by `{id}~{path}`.
        let named: Vec<&str> = (self.obstacles.iter().map(|o| o.id.as_str()))
            .chain(self.blind.iter().map(|b| b.id.as_str()))
            .collect();
        for (owner, _) in table.owners() {
            let base = owner.0.split('~').next().unwrap_or_default();
            if named.contains(&base) {
                self.leased_for.insert(base.to_string());
            }
        }
    }

    fn take_state(&mut self, i: usize, t: f64, st: Option<VehicleState>) {
        let lost_after = self.lost_after_s;
        let c = &mut self.cars[i];
        if let Some(s) = st {
            if c.last.as_ref().is_none_or(|l| s.time >= l.time) {
                c.report.states += 1;
                c.last = Some(s);
            }
        }
        let Some(s) = &c.last else { return };
        let age = t - s.time.secs();
        match (age > lost_after && !c.report.crossed, c.lost_since) {
            (true, None) => {
                self.notices.push(format!(
                    "intersection: car {}: no state for {age:.1} s (its last: {:?} at s = {:.2} m)",
                    c.report.id, s.stage, s.s
                ));
                c.lost_since = Some(t);
            }
            (false, Some(since)) => {
                c.report.lost_s += t - since;
                c.lost_since = None;
                c.back = true;
                self.notices.push(format!(
                    "intersection: car {}: heard from again",
                    c.report.id
                ));
            }
            _ => {}
        }
    }

    /// The car's body against the table: on a block only with its lease in force there.
    fn check_blocks(&mut self, i: usize, t: f64, now: Time, table: &LeaseTable) {
        let Some(s) = self.cars[i].last.clone() else {
            return;
        };
        let Some(path) = self.ix.path_by_name(&s.path) else {
            return;
        };
        let spans = self.ix.spans(path.id, &self.footprint);
        let lost = self.cars[i].lost_since.is_some();
        let sn = path.line.project(reckoned(&s, t, lost)).0;
        let me = ParticipantId::from(self.cars[i].report.id.clone());
        let stand_in = stand_in_prefix(&me.0);
        let inside: Vec<BlockId> = spans
            .iter()
            .filter(|b| sn > b.s_enter && sn < b.s_exit)
            .map(|b| b.block)
            .collect();
        let c = &mut self.cars[i];
        for b in &inside {
            let name = &self.ix.blocks[b.0 as usize].name;
            match table.cover(*b, now, |o| *o == me || o.0.starts_with(&stand_in)) {
                Cover::Own => {}
                Cover::Clearing(p) => {
                    c.report.clearing_steps += 1;
                    self.notices.push(format!("intersection: car {} clears block {name} at t = {t:.1} s inside {}'s priority window", c.report.id, p.0));
                }
                Cover::Outside => {
                    c.report.outside_lease_steps += 1;
                    self.notices.push(format!(
                        "intersection: car {} in block {name} at t = {t:.1} s without a lease on it",
                        c.report.id
                    ));
                }
            }
        }
        if std::mem::take(&mut c.back) {
            // The blocks it is in and those ahead of it: its stand-in held them from where
            // it was last seen, and it may be further on by now.
            let near = spans
                .iter()
                .filter(|b| sn < b.s_exit)
                .map(|b| b.block)
                .collect();
            self.hand_overs.push((me.clone(), near));
        }
        if !inside.is_empty() {
            c.report.steps_in_box += 1;
            c.report.entered_s.get_or_insert(t);
        }
        let last = spans
            .iter()
            .map(|b| b.s_exit)
            .fold(f64::NEG_INFINITY, f64::max);
        if c.report.entered_s.is_some() && sn >= last && c.report.exited_s.is_none() {
            c.report.exited_s = Some(t);
            c.report.crossing_s = c.report.entered_s.map(|e| t - e);
        }
        if s.stage == Phase::PostCrossing && table.windows_of(&me).is_empty() {
            c.report.crossed = true;
        }
    }

    /// Says each lease taken (with its window) and each given up since the last step.
    fn say_lease_changes(&mut self, t: f64, table: &LeaseTable) {
        let mut now = BTreeSet::new();
        for (i, b) in table.blocks.iter().enumerate() {
            let name = &self.ix.blocks[i].name;
            for l in b.leases.iter() {
                let key = (i as u16, l.owner.0.to_string());
                if !self.held.contains(&key) {
                    self.notices.push(format!(
                        "t = {t:5.1} s: {} takes {name} [{:.1}, {:.1}]{}",
                        l.owner.0,
                        l.window.start.secs(),
                        l.window.end.secs(),
                        if l.kind.has_priority() {
                            " (priority)"
                        } else {
                            ""
                        }
                    ));
                }
                now.insert(key);
            }
        }
        for (b, owner) in self.held.difference(&now) {
            let name = &self.ix.blocks[*b as usize].name;
            self.notices
                .push(format!("t = {t:5.1} s: {owner} gives up {name}"));
        }
        self.held = now;
    }

    fn check_overlaps(&mut self, t: f64, table: &LeaseTable) {
        for (b, x, y) in table.overlaps() {
            let key = (b.0, x.owner.0.to_string(), y.owner.0.to_string());
            if self.overlaps.insert(key) {
                self.notices.push(format!(
                    "intersection: leases of {} and {} overlap on block {} at t = {t:.1} s",
                    x.owner.0, y.owner.0, self.ix.blocks[b.0 as usize].name
                ));
            }
        }
    }

    /// Every pair of bodies (cars at their newest states, dead-reckoned to `t`; blind
    /// cars; obstacles) whose footprints overlap.
    fn check_contacts(&mut self, t: f64) {
        let mut bodies: Vec<(String, OrientedBox)> = Vec::new();
        for c in &self.cars {
            let Some(s) = &c.last else { continue };
            let dir = Vec2::from_heading(s.heading);
            let pos = reckoned(s, t, c.lost_since.is_some());
            bodies.push((c.report.id.clone(), self.footprint.at(pos, dir, 0.0)));
        }
        for o in self.traffic(t) {
            let pos = Vec2::new(o.location[0], o.location[1]);
            let v = Vec2::new(o.speed[0], o.speed[1]);
            let dir = if v.norm() > 1e-9 {
                v * (1.0 / v.norm())
            } else {
                Vec2::new(1.0, 0.0)
            };
            let fp = if o.kind == ParticipantKind::Obstacle {
                let half = 0.05 * self.footprint.width / Footprint::QCAR.width;
                Footprint {
                    head: half,
                    tail: half,
                    width: 2.0 * half,
                }
            } else {
                self.footprint
            };
            bodies.push((o.id, fp.at(pos, dir, 0.0)));
        }
        for (i, (a, ba)) in bodies.iter().enumerate() {
            for (b, bb) in &bodies[i + 1..] {
                if ba.overlaps(bb) && self.contacts.insert((a.clone(), b.clone())) {
                    self.notices
                        .push(format!("intersection: {a} and {b} touch at t = {t:.1} s"));
                    self.contact_list.push(Contact {
                        a: a.clone(),
                        b: b.clone(),
                        at_ms: Time::from_secs(t).0,
                    });
                }
            }
        }
    }

    /// A stopped obstacle standing for each lost car where it was last seen: the service
    /// leases for it every step the car is lost, as an agent that saw it would, so that
    /// nobody enters the blocks it stands on once its own windows run out.
    pub fn stand_ins(&self) -> Vec<Seen> {
        self.cars
            .iter()
            .filter(|c| c.lost_since.is_some())
            .filter_map(|c| c.last.as_ref().map(|s| (c, s)))
            .map(|(c, s)| Seen {
                id: stand_in_name(&c.report.id),
                kind: ParticipantKind::Obstacle,
                pos: Vec2::new(s.location[0], s.location[1]),
                dir: Vec2::from_heading(s.heading),
                speed: 0.0,
                obstacle: true,
                signalled: None,
            })
            .collect()
    }

    /// The cars heard from again since the last call, each with the blocks its stand-in
    /// is to hand back ([`LeaseTable::hand_over`]).
    pub fn take_hand_overs(&mut self) -> Vec<(ParticipantId, Vec<BlockId>)> {
        std::mem::take(&mut self.hand_overs)
    }

    /// Counts a hand-over that changed the table for car `id`.
    pub fn handed_over(&mut self, id: &ParticipantId) {
        if let Some(c) = self.cars.iter_mut().find(|c| *c.report.id == *id.0) {
            c.report.hand_overs += 1;
        }
    }

    /// Whether every car has crossed and given its leases up.
    pub fn all_crossed(&self) -> bool {
        self.cars.iter().all(|c| c.report.crossed)
    }

    /// Each car's stage as its newest state says (`waiting`: none yet; `lost`).
    pub fn stages(&self) -> Vec<(String, String)> {
        self.cars
            .iter()
            .map(|c| {
                let stage = match (&c.last, c.lost_since, c.report.crossed) {
                    (_, _, true) => "crossed".to_string(),
                    (None, _, _) => "no state yet".to_string(),
                    (Some(_), Some(_), _) => "lost".to_string(),
                    (Some(s), None, _) => format!("{:?}", s.stage).to_lowercase(),
                };
                (c.report.id.clone(), stage)
            })
            .collect()
    }

    /// Adds a notice of the caller's.
    pub fn note(&mut self, notice: String) {
        self.notices.push(notice);
    }

    /// What the person running it should hear of since the last call.
    pub fn take_notices(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notices)
    }

    /// The run's verdict at `t`.
    pub fn verdict(&self, t: f64) -> Verdict {
        let mut cars: Vec<CarReport> = self.cars.iter().map(|c| c.report.clone()).collect();
        for (c, w) in cars.iter_mut().zip(&self.cars) {
            if let Some(s) = w.lost_since {
                c.lost_s += t - s;
            }
        }
        let first_in = cars
            .iter()
            .filter_map(|c| c.entered_s)
            .fold(f64::INFINITY, f64::min);
        let last_out = cars
            .iter()
            .map(|c| c.exited_s)
            .collect::<Option<Vec<f64>>>();
        let crossing_time_s = last_out
            .filter(|_| !cars.is_empty())
            .map(|v| v.into_iter().fold(f64::NEG_INFINITY, f64::max) - first_in);
        let mut problems = Vec::new();
        for c in &cars {
            if !c.crossed {
                problems.push(format!("car {} did not cross", c.id));
            }
            if c.outside_lease_steps > 0 {
                problems.push(format!(
                    "car {} was on a block without its lease for {} steps",
                    c.id, c.outside_lease_steps
                ));
            }
        }
        if !self.overlaps.is_empty() {
            problems.push(format!(
                "{} pairs of leases overlapped",
                self.overlaps.len()
            ));
        }
        for x in &self.contact_list {
            problems.push(format!("{} and {} touched", x.a, x.b));
        }
        Verdict {
            cars,
            crossing_time_s,
            overlaps: self.overlaps.len(),
            contacts: self.contact_list.clone(),
            leased_for: self.leased_for.iter().cloned().collect(),
            problems,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use leaseway_core::{BlockLayout, IntersectionSpec, Lease, Window};

    fn lab() -> Intersection {
        Intersection::build(IntersectionSpec::lab(BlockLayout::Single)).unwrap()
    }

    /// Car `id` from the south, straight, with its reference point at `pos`, at `t`.
    fn state(ix: &Intersection, id: &str, pos: Vec2, t: f64, stage: Phase) -> VehicleState {
        let path = ix.find_path(Approach::South, 0, Turn::Straight).unwrap();
        VehicleState {
            name: id.into(),
            kind: ParticipantKind::V2v,
            location: [pos.x, pos.y],
            speed: [0.0, 0.3],
            heading: std::f64::consts::FRAC_PI_2,
            path: path.name.clone(),
            s: path.line.project(pos).0,
            stage,
            time: Time::from_secs(t),
        }
    }

    fn lease(owner: &str, from_s: f64, to_s: f64) -> Lease {
        let mut l = Lease::new(
            ParticipantId::from(owner.to_string()),
            ParticipantKind::V2v,
            Window::new(Time::from_secs(from_s), Time::from_secs(to_s)),
        );
        l.committed = true;
        l
    }

    fn referee(cars: &[&str]) -> Referee {
        let ids: Vec<String> = cars.iter().map(|s| s.to_string()).collect();
        Referee::new(lab(), 1.0, &ids, Vec::new(), Vec::new(), 0.5)
    }

    #[test]
    fn a_car_in_the_box_without_its_lease_is_a_problem_and_with_it_is_not() {
        let ix = lab();
        let inside = Vec2::new(0.2, 0.0);
        let mut table = LeaseTable::new(ix.blocks.len());
        let mut r = referee(&["a"]);
        r.observe(
            1.0,
            &[Some(state(&ix, "a", inside, 1.0, Phase::Crossing))],
            &table,
        );
        assert_eq!(r.verdict(1.0).cars[0].outside_lease_steps, 1);
        table.block_mut(BlockId(0)).insert(lease("a", 0.0, 5.0));
        r.observe(
            1.1,
            &[Some(state(&ix, "a", inside, 1.1, Phase::Crossing))],
            &table,
        );
        let v = r.verdict(1.1);
        assert_eq!(v.cars[0].outside_lease_steps, 1, "no new step outside");
        assert_eq!(v.cars[0].steps_in_box, 2);
        assert_eq!(v.cars[0].entered_s, Some(1.0));
        assert!(v.problems.iter().any(|p| p.contains("without its lease")));
        assert!(v.problems.iter().any(|p| p.contains("did not cross")));
        // A stand-in's lease (while its link was lost) counts as its own.
        let mut table = LeaseTable::new(ix.blocks.len());
        table
            .block_mut(BlockId(0))
            .insert(lease("lost:a~s0-straight", 0.0, 5.0));
        let st = state(&ix, "a", inside, 1.2, Phase::Crossing);
        r.observe(1.2, &[Some(st)], &table);
        assert_eq!(r.verdict(1.2).cars[0].outside_lease_steps, 1);
    }

    #[test]
    fn a_car_past_the_box_with_its_leases_given_up_has_crossed_and_its_time_is_measured() {
        let ix = lab();
        let mut table = LeaseTable::new(ix.blocks.len());
        table.block_mut(BlockId(0)).insert(lease("a", 0.0, 5.0));
        let mut r = referee(&["a"]);
        r.observe(
            2.0,
            &[Some(state(
                &ix,
                "a",
                Vec2::new(0.2, 0.0),
                2.0,
                Phase::Crossing,
            ))],
            &table,
        );
        let past = Vec2::new(0.2, 1.0);
        r.observe(
            4.5,
            &[Some(state(&ix, "a", past, 4.5, Phase::PostCrossing))],
            &table,
        );
        assert!(!r.all_crossed(), "it still holds its lease");
        let empty = LeaseTable::new(ix.blocks.len());
        r.observe(
            4.6,
            &[Some(state(&ix, "a", past, 4.6, Phase::PostCrossing))],
            &empty,
        );
        assert!(r.all_crossed());
        let v = r.verdict(4.6);
        assert_eq!(v.cars[0].crossing_s, Some(2.5));
        assert_eq!(v.crossing_time_s, Some(2.5));
        assert!(v.problems.is_empty(), "{:?}", v.problems);
    }

    #[test]
    fn a_car_is_checked_where_it_is_by_dead_reckoning_not_where_it_was_measured() {
        let ix = lab();
        let empty = LeaseTable::new(ix.blocks.len());
        let mut r = referee(&["a"]);
        // Measured just before leaving the box at 0.3 m/s; its agent, deciding on where
        // the car will be, has already given its lease up. Half a second on it is out.
        let st = state(&ix, "a", Vec2::new(0.2, 0.55), 1.0, Phase::Crossing);
        r.observe(1.5, &[Some(st)], &empty);
        assert_eq!(r.verdict(1.5).cars[0].outside_lease_steps, 0);
        // Measured there at the step's time, it is in the box without a lease.
        let st = state(&ix, "a", Vec2::new(0.2, 0.55), 1.6, Phase::Crossing);
        r.observe(1.6, &[Some(st)], &empty);
        assert_eq!(r.verdict(1.6).cars[0].outside_lease_steps, 1);
    }

    #[test]
    fn two_cars_on_one_spot_touch_and_overlapping_leases_are_counted_once() {
        let ix = lab();
        let mut table = LeaseTable::new(ix.blocks.len());
        table
            .block_mut(BlockId(0))
            .leases_mut()
            .push(lease("a", 0.0, 5.0));
        table
            .block_mut(BlockId(0))
            .leases_mut()
            .push(lease("b", 1.0, 6.0));
        let mut r = referee(&["a", "b"]);
        let p = Vec2::new(0.2, -1.0);
        for t in [1.0, 1.1] {
            let st = [
                Some(state(&ix, "a", p, t, Phase::Planning)),
                Some(state(&ix, "b", p, t, Phase::Planning)),
            ];
            r.observe(t, &st, &table);
        }
        let v = r.verdict(1.1);
        assert_eq!(v.overlaps, 1);
        assert_eq!(v.contacts.len(), 1);
        assert_eq!(
            (v.contacts[0].a.as_str(), v.contacts[0].b.as_str()),
            ("a", "b")
        );
    }

    #[test]
    fn a_car_silent_for_longer_than_lost_after_has_a_stand_in_until_heard_from() {
        let ix = lab();
        let table = LeaseTable::new(ix.blocks.len());
        let mut r = referee(&["a"]);
        let p = Vec2::new(0.2, -1.0);
        r.observe(
            1.0,
            &[Some(state(&ix, "a", p, 1.0, Phase::Planning))],
            &table,
        );
        r.observe(2.0, &[None], &table);
        assert_eq!(r.stages()[0].1, "lost");
        let stand_ins = r.stand_ins();
        assert_eq!(stand_ins.len(), 1);
        assert_eq!(stand_ins[0].id, "lost:a");
        assert!(stand_ins[0].obstacle && stand_ins[0].pos == p);
        assert!(r.take_hand_overs().is_empty());
        r.observe(
            3.0,
            &[Some(state(&ix, "a", p, 3.0, Phase::Planning))],
            &table,
        );
        assert_eq!(r.stages()[0].1, "planning");
        assert!(r.stand_ins().is_empty());
        let back = r.take_hand_overs();
        assert_eq!(back.len(), 1, "its stand-in's blocks go back to it");
        assert_eq!(back[0].0 .0.as_ref(), "a");
        assert_eq!(back[0].1, [BlockId(0)]);
        assert!((r.verdict(3.0).cars[0].lost_s - 1.0).abs() < 1e-9);
    }

    #[test]
    fn obstacles_stand_from_appearing_to_clearing_and_blind_cars_drive_their_path() {
        let ob = Obstacle {
            id: "obstacle-1".into(),
            pos: Vec2::new(0.2, -0.2),
            appears_s: 3.0,
            clears_s: Some(9.0),
        };
        let blind = BlindCar {
            id: "blind-1".into(),
            from: Approach::West,
            turn: Turn::Straight,
            depart_s: 2.0,
            speed: 0.3,
        };
        let r = Referee::new(lab(), 1.0, &[], vec![ob], vec![blind], 0.5);
        let ids = |t: f64| r.traffic(t).into_iter().map(|o| o.id).collect::<Vec<_>>();
        assert!(ids(1.0).is_empty());
        assert_eq!(ids(3.0), ["obstacle-1", "blind-1"]);
        assert_eq!(ids(9.0), ["blind-1"]);
        let x = |t: f64| {
            r.traffic(t)
                .iter()
                .find(|o| o.id == "blind-1")
                .unwrap()
                .location[0]
        };
        assert!(
            (x(4.0) - x(3.0) - 0.3).abs() < 1e-6,
            "west to east at 0.3 m/s"
        );
        assert!(ids(1000.0).is_empty(), "off the end of its path");
    }
}
