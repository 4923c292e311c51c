//! The crossroads: its blocks (conflict zones) and its paths (movements), and the
//! stretch of each path on which a footprint occupies each block.

use crate::geometry::{Rect, Vec2};
use crate::ids::ParticipantKind;
pub use crate::ids::{BlockId, PathId};
use crate::path::{Footprint, Polyline};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};

/// Where an approach comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Approach {
    /// From the south, heading north.
    South,
    /// From the east, heading west.
    East,
    /// From the north, heading south.
    North,
    /// From the west, heading east.
    West,
}

impl Approach {
    /// All four, in counter-clockwise order starting from the south.
    pub const ALL: [Approach; 4] = [
        Approach::South,
        Approach::East,
        Approach::North,
        Approach::West,
    ];
    /// Rotation from the canonical south approach, radians counter-clockwise.
    pub fn rotation(self) -> f64 {
        match self {
            Approach::South => 0.0,
            Approach::East => FRAC_PI_2,
            Approach::North => PI,
            Approach::West => -FRAC_PI_2,
        }
    }
    /// One-letter name used in block and path names.
    pub fn letter(self) -> char {
        match self {
            Approach::South => 's',
            Approach::East => 'e',
            Approach::North => 'n',
            Approach::West => 'w',
        }
    }
}

/// What a movement does at the crossroads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Turn {
    /// Straight across.
    Straight,
    /// Left turn (crossing the opposite traffic; right-hand traffic).
    Left,
    /// Right turn.
    Right,
    /// A pedestrian walking a crosswalk.
    Walk,
}

/// How the conflict area is cut into blocks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum BlockLayout {
    /// The whole box is one block: the paper's lease.
    Single,
    /// An `n` x `n` grid: the paper's "improved lease".
    Grid {
        /// Blocks per side.
        n: u16,
    },
}

/// The parameters an intersection is built from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IntersectionSpec {
    /// Name, used in etcd keys.
    pub name: String,
    /// Width of one lane, metres.
    pub lane_width: f64,
    /// Lanes per direction on each arm.
    pub lanes: u16,
    /// Length of each arm from the box edge to the end of the modelled road, metres.
    pub arm_length: f64,
    /// Block layout of the box.
    pub layout: BlockLayout,
    /// Whether each arm has a crosswalk block just outside the box.
    pub crosswalks: bool,
    /// Width of a crosswalk along the road, metres.
    pub crosswalk_width: f64,
    /// Sampling step for occupancy spans, metres; spans are widened by one step.
    pub sample_step: f64,
    /// Clearance added around every footprint when computing spans, metres.
    pub clearance: f64,
    /// Top speed through the box on a left turn, m/s (`None`: the cars' own limit). At
    /// the city crossroads SUMO's junction lanes cap turns (netconvert's default lateral
    /// acceleration, 5.5 m/s^2, on each turn's radius): a turning car is slower through
    /// the box than a straight one, and its windows must say so.
    #[serde(default)]
    pub left_turn_speed: Option<f64>,
    /// Top speed through the box on a right turn, m/s (`None`: the cars' own limit).
    #[serde(default)]
    pub right_turn_speed: Option<f64>,
    /// The shape of a turn's path through the junction (default: [`TurnShape::Arc`]).
    #[serde(default)]
    pub turn_shape: TurnShape,
    /// The shape of the turns non-V2V cars drive, where it differs from `turn_shape`
    /// (`None`: the same). Their windows and their place on a path are judged on these:
    /// at the city crossroads SUMO's drivers turn along SUMO's junction lanes, and judged
    /// on the quarter circles a left-turning driver was up to 2 m off its path, so its
    /// windows were on blocks it did not cross (city-60 seeds 23, 47, 160, 185).
    #[serde(default)]
    pub non_v2v_turn_shape: Option<TurnShape>,
}

/// How a turn's path bends through the junction.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TurnShape {
    /// A quarter circle from box edge to box edge (the lab mat's painted turns).
    #[default]
    Arc,
    /// SUMO's junction lane: the quadratic Bezier from the junction's edge (beyond the
    /// crosswalks) to the junction's edge, its control point where the two lane lines
    /// cross, as the 5-point polyline netconvert makes of it (internal-link detail 5) and
    /// SUMO drives along. At the city crossroads the quarter circle is up to 1.3 m off
    /// where SUMO drives a turning car (beyond the spans' 0.3 m clearance); this shape is
    /// within 5 cm of it. (Not the city default yet: the scheduler's rules were tuned on
    /// the arcs, and with this shape city-60 had more collisions and 3 s more delay; see
    /// the README. A scenario picks it with `turn_shape = "sumo"`.)
    Sumo,
}

impl IntersectionSpec {
    /// The lab mat of the paper's code: a 0.8 m x 0.8 m box (two 0.4 m lanes), arms
    /// reaching the edge of the 4.5 m mat.
    pub fn lab(layout: BlockLayout) -> IntersectionSpec {
        IntersectionSpec {
            name: "lab".into(),
            lane_width: 0.4,
            lanes: 1,
            arm_length: 1.85,
            layout,
            crosswalks: false,
            crosswalk_width: 0.3,
            sample_step: 0.005,
            clearance: 0.01,
            left_turn_speed: None,
            right_turn_speed: None,
            turn_shape: TurnShape::Arc,
            non_v2v_turn_shape: None,
        }
    }
    /// A city crossroads: two 3.2 m lanes per direction, 4 m crosswalks, 150 m arms.
    pub fn city(layout: BlockLayout) -> IntersectionSpec {
        IntersectionSpec {
            name: "city".into(),
            lane_width: 3.2,
            lanes: 2,
            arm_length: 150.0,
            layout,
            crosswalks: true,
            crosswalk_width: 4.0,
            sample_step: 0.1,
            clearance: 0.3,
            // sumo/city/*.net.xml: the junction's internal lanes (tested in crates/cosim).
            left_turn_speed: Some(9.26),
            right_turn_speed: Some(6.51),
            turn_shape: TurnShape::Arc,
            // SUMO's drivers turn along SUMO's junction lanes (see the field).
            non_v2v_turn_shape: Some(TurnShape::Sumo),
        }
    }
    /// Half the side of the box.
    pub fn half(&self) -> f64 {
        self.lane_width * self.lanes as f64
    }
}

/// A conflict zone with its own leases.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Block {
    /// Its index.
    pub id: BlockId,
    /// Its name in keys and tables, e.g. `g1_2`, `cw_n` or `cw_n2`.
    pub name: String,
    /// Where it is.
    pub rect: Rect,
    /// True for a crosswalk block.
    pub crosswalk: bool,
}

/// A movement through the crossroads.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Path {
    /// Its index.
    pub id: PathId,
    /// Its name, e.g. `s0-left` or `walk-n-e`.
    pub name: String,
    /// Where it starts.
    pub from: Approach,
    /// Lane index from the right (0 is the kerb lane).
    pub lane: u16,
    /// What it does.
    pub turn: Turn,
    /// Its centreline.
    pub line: Polyline,
    /// Top speed through the box on this movement, m/s (infinite: no cap of its own).
    pub v_limit: f64,
}

/// Where, along a path, a footprint occupies a block: the reference point's arc
/// length on entering and on leaving.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BlockSpan {
    /// The block.
    pub block: BlockId,
    /// Arc length at which the footprint first touches the block.
    pub s_enter: f64,
    /// Arc length at which the footprint has left it.
    pub s_exit: f64,
}

/// The crossroads, built once from a spec.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intersection {
    /// What it was built from.
    pub spec: IntersectionSpec,
    /// Its blocks; `blocks[i].id == BlockId(i)`.
    pub blocks: Vec<Block>,
    /// Its paths; `paths[i].id == PathId(i)`.
    pub paths: Vec<Path>,
    /// The same paths as non-V2V cars drive them (`spec.non_v2v_turn_shape`): the same
    /// ids, names and movements, only the turns' lines may differ.
    pub non_v2v_paths: Vec<Path>,
}

impl Intersection {
    /// Builds blocks and paths from the spec.
    pub fn build(spec: IntersectionSpec) -> Result<Intersection, crate::Error> {
        validate(&spec)?;
        let h = spec.half();
        let mut blocks = Vec::new();
        let mut push = |name: String, rect: Rect, crosswalk: bool| {
            let id = BlockId(blocks.len() as u16);
            blocks.push(Block {
                id,
                name,
                rect,
                crosswalk,
            });
        };
        match spec.layout {
            BlockLayout::Single => push(
                "box".into(),
                Rect::from_corners(Vec2::new(-h, -h), Vec2::new(h, h)),
                false,
            ),
            BlockLayout::Grid { n } => {
                let side = 2.0 * h / n as f64;
                for row in 0..n {
                    for col in 0..n {
                        let min = Vec2::new(-h + col as f64 * side, -h + row as f64 * side);
                        push(
                            format!("g{row}_{col}"),
                            Rect::from_corners(min, min + Vec2::new(side, side)),
                            false,
                        );
                    }
                }
            }
        }
        if spec.crosswalks {
            let w = spec.crosswalk_width;
            // A crosswalk is cut across the road like the box is (one piece per grid
            // column): as one block it let only one car at a time cross it, so the two
            // lanes going in and the two coming out of an arm queued for it in turn, and
            // a pedestrian held the whole road for the whole walk.
            let pieces = match spec.layout {
                BlockLayout::Single => 1,
                BlockLayout::Grid { n } => n,
            };
            let side = 2.0 * h / pieces as f64;
            for a in Approach::ALL {
                for k in 0..pieces {
                    // The south arm's crosswalk, rotated onto arm `a`.
                    let x0 = -h + k as f64 * side;
                    let c1 = Vec2::new(x0, -h - w).rotated(a.rotation());
                    let c2 = Vec2::new(x0 + side, -h).rotated(a.rotation());
                    let name = if pieces == 1 {
                        format!("cw_{}", a.letter())
                    } else {
                        format!("cw_{}{k}", a.letter())
                    };
                    push(name, Rect::from_corners(c1, c2), true);
                }
            }
        }
        let paths = build_paths(&spec, spec.turn_shape);
        let non_v2v_paths = match spec.non_v2v_turn_shape {
            Some(shape) if shape != spec.turn_shape => build_paths(&spec, shape),
            _ => paths.clone(),
        };
        Ok(Intersection {
            spec,
            blocks,
            paths,
            non_v2v_paths,
        })
    }

    /// The block called `name`.
    pub fn block_by_name(&self, name: &str) -> Option<&Block> {
        self.blocks.iter().find(|b| b.name == name)
    }

    /// The path called `name`.
    pub fn path_by_name(&self, name: &str) -> Option<&Path> {
        self.paths.iter().find(|p| p.name == name)
    }

    /// The path a vehicle from `from`, lane `lane`, doing `turn` follows.
    pub fn find_path(&self, from: Approach, lane: u16, turn: Turn) -> Option<&Path> {
        self.paths
            .iter()
            .find(|p| p.from == from && p.lane == lane && p.turn == turn)
    }

    /// The spans, ordered by entry, in which `fp` on `path` occupies blocks. Sampled
    /// every `sample_step` and widened by one step on each side, with the footprint
    /// grown by the spec's clearance, so the spans over-approximate the true ones.
    pub fn spans(&self, path: PathId, fp: &Footprint) -> Vec<BlockSpan> {
        self.spans_along(&self.paths[path.0 as usize].line, fp)
    }

    /// As [`Intersection::spans`], on the path as non-V2V cars drive it.
    pub fn non_v2v_spans(&self, path: PathId, fp: &Footprint) -> Vec<BlockSpan> {
        self.spans_along(&self.non_v2v_paths[path.0 as usize].line, fp)
    }

    /// The paths a participant of kind `kind` drives (or walks).
    pub fn paths_of(&self, kind: ParticipantKind) -> &[Path] {
        if kind == ParticipantKind::NonV2v {
            &self.non_v2v_paths
        } else {
            &self.paths
        }
    }

    fn spans_along(&self, line: &Polyline, fp: &Footprint) -> Vec<BlockSpan> {
        let step = self.spec.sample_step;
        let grow = self.spec.clearance + step;
        let n = (line.length() / step).ceil() as usize;
        let mut spans: Vec<Option<(f64, f64)>> = vec![None; self.blocks.len()];
        // Around every block: a footprint clear of it is clear of each (most samples, on
        // the approach and exit legs, end there).
        let all = self
            .blocks
            .iter()
            .map(|b| b.rect)
            .reduce(|a, b| a.union(&b));
        for i in 0..=n {
            let s = i as f64 * step;
            let (pos, dir) = line.pose_at(s);
            let fpbox = fp.at(pos, dir, grow);
            if all.is_none_or(|a| !fpbox.bounds().touches(&a)) {
                continue;
            }
            let test = fpbox.against_rects();
            for b in &self.blocks {
                if test.overlaps(&b.rect) {
                    let e = spans[b.id.0 as usize].get_or_insert((s, s));
                    e.1 = s;
                }
            }
        }
        let mut out: Vec<BlockSpan> = spans
            .iter()
            .enumerate()
            .filter_map(|(i, sp)| {
                sp.map(|(a, b)| BlockSpan {
                    block: BlockId(i as u16),
                    s_enter: (a - step).max(0.0),
                    s_exit: b + step,
                })
            })
            .collect();
        out.sort_by(|a, b| a.s_enter.total_cmp(&b.s_enter).then(a.block.cmp(&b.block)));
        out
    }

    /// The path best matching a participant seen at `pos` moving along `dir` (unit
    /// vector), with its arc length; `None` when no path passes within `max_dist`.
    /// Used to give perceived non-V2V participants a route (on the paths as non-V2V cars
    /// drive them; walks are the same on both).
    pub fn locate(
        &self,
        pos: Vec2,
        dir: Vec2,
        walking: bool,
        max_dist: f64,
    ) -> Option<(PathId, f64)> {
        let mut best: Option<(PathId, f64, f64)> = None;
        for p in &self.non_v2v_paths {
            if (p.turn == Turn::Walk) != walking {
                continue;
            }
            let Some((s, d)) = p.line.project_within(pos, max_dist) else {
                continue;
            };
            let (_, tangent) = p.line.pose_at(s);
            if tangent.dot(dir) < 0.7 {
                continue;
            }
            // Among straight-ahead candidates prefer going straight: a perceived car's
            // turn is unknown until it turns, and straight is the common case.
            let penalty = if p.turn == Turn::Straight || p.turn == Turn::Walk {
                0.0
            } else {
                0.05
            };
            let score = d + penalty;
            if best.is_none_or(|(_, _, bs)| score < bs) {
                best = Some((p.id, s, score));
            }
        }
        best.map(|(id, s, _)| (id, s))
    }
}

/// The vehicle movements (their turns shaped `shape`), then the crosswalks' walks.
fn build_paths(spec: &IntersectionSpec, shape: TurnShape) -> Vec<Path> {
    let h = spec.half();
    let mut paths = Vec::new();
    for a in Approach::ALL {
        for lane in 0..spec.lanes {
            let turns: &[Turn] = match (spec.lanes, lane) {
                (1, _) => &[Turn::Straight, Turn::Left, Turn::Right],
                (_, 0) => &[Turn::Straight, Turn::Right],
                (n, l) if l + 1 == n => &[Turn::Straight, Turn::Left],
                _ => &[Turn::Straight],
            };
            for &turn in turns {
                let line = vehicle_line(spec, shape, lane, turn, a);
                let name = format!("{}{}-{}", a.letter(), lane, turn_name(turn));
                let v_limit = match turn {
                    Turn::Left => spec.left_turn_speed,
                    Turn::Right => spec.right_turn_speed,
                    _ => None,
                }
                .unwrap_or(f64::INFINITY);
                paths.push(Path {
                    id: PathId(paths.len() as u16),
                    name,
                    from: a,
                    lane,
                    turn,
                    line,
                    v_limit,
                });
            }
        }
    }
    if spec.crosswalks {
        for a in Approach::ALL {
            for (dir, tag) in [(1.0, "ccw"), (-1.0, "cw")] {
                // The south crosswalk walked west->east (ccw) or east->west.
                let y = -h - 0.5 * spec.crosswalk_width;
                let x0 = -(h + 1.5) * dir;
                let pts = vec![Vec2::new(x0, y), Vec2::new(-x0, y)];
                let line =
                    Polyline::new(pts.into_iter().map(|p| p.rotated(a.rotation())).collect());
                let name = format!("walk-{}-{}", a.letter(), tag);
                paths.push(Path {
                    id: PathId(paths.len() as u16),
                    name,
                    from: a,
                    lane: 0,
                    turn: Turn::Walk,
                    line,
                    v_limit: f64::INFINITY,
                });
            }
        }
    }
    paths
}

fn turn_name(t: Turn) -> &'static str {
    match t {
        Turn::Straight => "straight",
        Turn::Left => "left",
        Turn::Right => "right",
        Turn::Walk => "walk",
    }
}

/// Centreline of a vehicle movement, built for the south approach and rotated.
fn vehicle_line(
    spec: &IntersectionSpec,
    shape: TurnShape,
    lane: u16,
    turn: Turn,
    a: Approach,
) -> Polyline {
    let h = spec.half();
    let l = spec.arm_length;
    // Right-hand traffic, heading north on the east half; lane 0 is the kerb lane.
    let x = spec.lane_width * (spec.lanes - lane) as f64 - 0.5 * spec.lane_width;
    let mut pts = vec![Vec2::new(x, -h - l)];
    const ARC: usize = 24;
    // A turn ends on the exit lane line `x` off the centre line (left) or `-x` (right).
    let (exit_y, sign) = match turn {
        Turn::Left => (x, -1.0),
        _ => (-x, 1.0),
    };
    match (turn, shape) {
        (Turn::Straight | Turn::Walk, _) => pts.extend([Vec2::new(x, -h), Vec2::new(x, h + l)]),
        (Turn::Left | Turn::Right, TurnShape::Sumo) => {
            let j = h + if spec.crosswalks {
                spec.crosswalk_width
            } else {
                0.0
            };
            let (p0, c, p2) = (
                Vec2::new(x, -j),
                Vec2::new(x, exit_y),
                Vec2::new(sign * j, exit_y),
            );
            for k in 0..=4 {
                let t = k as f64 / 4.0;
                pts.push(p0 * ((1.0 - t) * (1.0 - t)) + c * (2.0 * (1.0 - t) * t) + p2 * (t * t));
            }
            pts.push(Vec2::new(sign * (h + l), exit_y));
        }
        (Turn::Right, TurnShape::Arc) => {
            pts.push(Vec2::new(x, -h));
            let (c, r) = (Vec2::new(h, -h), h - x);
            for k in 1..=ARC {
                let t = PI - FRAC_PI_2 * k as f64 / ARC as f64; // from west of centre to north
                pts.push(c + Vec2::new(t.cos(), t.sin()) * r);
            }
            pts.push(Vec2::new(h + l, exit_y));
        }
        (Turn::Left, TurnShape::Arc) => {
            pts.push(Vec2::new(x, -h));
            let (c, r) = (Vec2::new(-h, -h), h + x);
            for k in 1..=ARC {
                let t = FRAC_PI_2 * k as f64 / ARC as f64; // from east of centre to north
                pts.push(c + Vec2::new(t.cos(), t.sin()) * r);
            }
            pts.push(Vec2::new(-h - l, exit_y));
        }
    }
    Polyline::new(pts.into_iter().map(|p| p.rotated(a.rotation())).collect())
}

fn validate(spec: &IntersectionSpec) -> Result<(), crate::Error> {
    let bad = |field: &'static str, why: String| Err(crate::Error::InvalidSpec { field, why });
    if !(spec.lane_width > 0.0 && spec.lane_width.is_finite()) {
        return bad(
            "lane_width",
            format!("must be a positive length, got {}", spec.lane_width),
        );
    }
    if spec.lanes == 0 || spec.lanes > 8 {
        return bad("lanes", format!("must be 1..=8, got {}", spec.lanes));
    }
    if !(spec.arm_length > 0.0 && spec.arm_length.is_finite()) {
        return bad(
            "arm_length",
            format!("must be a positive length, got {}", spec.arm_length),
        );
    }
    if let BlockLayout::Grid { n } = spec.layout {
        if n == 0 || n > 16 {
            return bad("layout.n", format!("grid side must be 1..=16, got {n}"));
        }
    }
    if !(spec.sample_step > 0.0 && spec.sample_step <= spec.lane_width / 4.0) {
        return bad(
            "sample_step",
            format!("must be in (0, lane_width/4], got {}", spec.sample_step),
        );
    }
    if !(spec.clearance >= 0.0 && spec.clearance.is_finite()) {
        return bad("clearance", format!("must be >= 0, got {}", spec.clearance));
    }
    if spec.crosswalks && !(spec.crosswalk_width > 0.0) {
        return bad(
            "crosswalk_width",
            format!("must be positive, got {}", spec.crosswalk_width),
        );
    }
    for (field, v) in [
        ("left_turn_speed", spec.left_turn_speed),
        ("right_turn_speed", spec.right_turn_speed),
    ] {
        if let Some(v) = v {
            if !(v > 0.0 && v.is_finite()) {
                return bad(field, format!("must be a positive speed, got {v}"));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lab_single_block_spans_cover_box_plus_footprint() {
        let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Single)).unwrap();
        let p = ix.find_path(Approach::South, 0, Turn::Straight).unwrap();
        let sp = ix.spans(p.id, &Footprint::QCAR);
        assert_eq!(sp.len(), 1);
        // Box edge at s = 1.85; the head (0.23 m) reaches it 0.23 m earlier.
        let expect_enter = 1.85 - 0.23 - 0.01;
        assert!((sp[0].s_enter - expect_enter).abs() < 0.03, "{:?}", sp[0]);
        let expect_exit = 1.85 + 0.8 + 0.19 + 0.01;
        assert!((sp[0].s_exit - expect_exit).abs() < 0.03, "{:?}", sp[0]);
    }

    #[test]
    fn grid_straight_path_touches_only_its_column() {
        let ix = Intersection::build(IntersectionSpec::lab(BlockLayout::Grid { n: 2 })).unwrap();
        let p = ix.find_path(Approach::South, 0, Turn::Straight).unwrap();
        let names: Vec<_> = ix
            .spans(p.id, &Footprint::QCAR)
            .iter()
            .map(|s| ix.blocks[s.block.0 as usize].name.clone())
            .collect();
        assert_eq!(names, vec!["g0_1", "g1_1"]);
        let e = ix.find_path(Approach::East, 0, Turn::Straight).unwrap();
        let names: Vec<_> = ix
            .spans(e.id, &Footprint::QCAR)
            .iter()
            .map(|s| ix.blocks[s.block.0 as usize].name.clone())
            .collect();
        assert_eq!(names, vec!["g1_1", "g1_0"]);
    }

    #[test]
    fn a_crosswalk_is_cut_across_the_road_like_the_box() {
        // As one block per arm, a crosswalk let one car at a time over it: the two lanes
        // going straight on from the south queued for each other there (and for the cars
        // leaving south), and city-60 served two thirds of its demand.
        let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 })).unwrap();
        let blocks = |a: Approach, lane: u16, t: Turn| -> Vec<BlockId> {
            let p = ix.find_path(a, lane, t).unwrap();
            ix.spans(p.id, &Footprint::CITY_CAR)
                .iter()
                .map(|s| s.block)
                .collect()
        };
        let (s0, s1) = (
            blocks(Approach::South, 0, Turn::Straight),
            blocks(Approach::South, 1, Turn::Straight),
        );
        assert!(
            s0.iter().all(|b| !s1.contains(b)),
            "parallel lanes share {:?}",
            s0.iter().filter(|b| s1.contains(b)).collect::<Vec<_>>()
        );
        let pieces: Vec<&str> = ix
            .blocks
            .iter()
            .filter(|b| b.crosswalk && b.name.starts_with("cw_s"))
            .map(|b| b.name.as_str())
            .collect();
        assert_eq!(pieces, vec!["cw_s0", "cw_s1", "cw_s2", "cw_s3"]);
        // A pedestrian walking the south crosswalk crosses every piece, one after another.
        let walk = ix.path_by_name("walk-s-ccw").unwrap();
        let sp = ix.spans(walk.id, &Footprint::PEDESTRIAN);
        let names: Vec<&str> = sp
            .iter()
            .map(|s| ix.blocks[s.block.0 as usize].name.as_str())
            .collect();
        assert_eq!(names, vec!["cw_s0", "cw_s1", "cw_s2", "cw_s3"]);
        // The single-block lease keeps one crosswalk block per arm.
        let single = Intersection::build(IntersectionSpec::city(BlockLayout::Single)).unwrap();
        assert_eq!(single.blocks.iter().filter(|b| b.crosswalk).count(), 4);
        assert!(single.block_by_name("cw_s").is_some());
    }

    #[test]
    fn right_turn_ends_in_the_right_lane() {
        let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Grid { n: 4 })).unwrap();
        let p = ix.find_path(Approach::South, 0, Turn::Right).unwrap();
        let end = *p.line.points().last().unwrap();
        // From the kerb lane (x = 4.8) into the east exit's kerb lane (y = -4.8).
        assert!(end.x > 100.0 && (end.y + 4.8).abs() < 1e-9, "{end:?}");
        let l = ix.find_path(Approach::South, 1, Turn::Left).unwrap();
        let end = *l.line.points().last().unwrap();
        // From the inner lane (x = 1.6) into the west exit's inner lane (y = 1.6).
        assert!(end.x < -100.0 && (end.y - 1.6).abs() < 1e-9, "{end:?}");
    }

    #[test]
    fn locate_finds_the_approach_lane() {
        let ix = Intersection::build(IntersectionSpec::city(BlockLayout::Single)).unwrap();
        let (pid, s) = ix
            .locate(Vec2::new(-40.0, 1.5), Vec2::new(-1.0, 0.0), false, 2.0)
            .unwrap();
        let p = &ix.paths[pid.0 as usize];
        // y = 1.5 is the inner lane (1) of westbound traffic.
        assert_eq!(
            (p.from, p.lane, p.turn),
            (Approach::East, 1, Turn::Straight)
        );
        assert!((s - (156.4 + 40.0)).abs() < 0.2, "{s}");
    }

    #[test]
    fn rejects_bad_spec() {
        let mut s = IntersectionSpec::lab(BlockLayout::Grid { n: 0 });
        assert!(Intersection::build(s.clone()).is_err());
        s.layout = BlockLayout::Single;
        s.lane_width = -1.0;
        let e = Intersection::build(s).unwrap_err().to_string();
        assert!(e.contains("lane_width"), "{e}");
    }
}
