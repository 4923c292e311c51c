//! Tracking accuracy against ground truth, frame by frame (in the spirit of CLEAR MOT):
//! each true object that perception should see is matched to the nearest track of its
//! class within a gate; unmatched true objects are misses, unmatched tracks false tracks,
//! and a true object matched to a different track than last time is an ID switch.

use crate::scene::ObjectClass;
use leaseway_core::Vec2;
use std::collections::BTreeMap;

/// A true object in a frame.
#[derive(Clone, Debug)]
pub struct TruthObject {
    /// Its id.
    pub id: String,
    /// Class.
    pub class: ObjectClass,
    /// True centre.
    pub pos: Vec2,
}

/// Accumulated over frames (and cars).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct TrackingMetrics {
    /// Frames evaluated.
    pub frames: u64,
    /// True objects over all frames.
    pub truth: u64,
    /// Matched true objects.
    pub matched: u64,
    /// True objects with no track.
    pub missed: u64,
    /// Tracks with no true object (of those the observer could see).
    pub false_tracks: u64,
    /// False tracks with nothing of their class within the gate at all, seen or not:
    /// phantoms. The rest of the false tracks are real objects the observer could not
    /// see in that frame (hidden, or just out of range: a track coasts 0.25 s) or a second
    /// track on one object.
    pub phantom_tracks: u64,
    /// A true object's track changed.
    pub id_switches: u64,
    /// Root mean square position error of the matches, metres.
    pub position_rmse_m: f64,
    #[serde(skip)]
    sq_sum: f64,
    #[serde(skip)]
    last: BTreeMap<(String, String), u64>,
}

impl TrackingMetrics {
    /// One frame of one observer: `truth` it should see, `hidden` the objects it could
    /// not (they only tell false tracks from phantoms), `tracks` (id, class, position).
    pub fn add_frame(
        &mut self,
        observer: &str,
        truth: &[TruthObject],
        hidden: &[TruthObject],
        tracks: &[(u64, ObjectClass, Vec2)],
        gate: f64,
    ) {
        self.frames += 1;
        self.truth += truth.len() as u64;
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (i, g) in truth.iter().enumerate() {
            for (j, t) in tracks.iter().enumerate() {
                let d = (g.pos - t.2).norm();
                if g.class == t.1 && d <= gate {
                    pairs.push((d, i, j));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let (mut ug, mut ut) = (vec![false; truth.len()], vec![false; tracks.len()]);
        for (d, i, j) in pairs {
            if ug[i] || ut[j] {
                continue;
            }
            ug[i] = true;
            ut[j] = true;
            self.matched += 1;
            self.sq_sum += d * d;
            let key = (observer.to_string(), truth[i].id.clone());
            if let Some(prev) = self.last.insert(key, tracks[j].0) {
                if prev != tracks[j].0 {
                    self.id_switches += 1;
                }
            }
        }
        self.missed += ug.iter().filter(|m| !**m).count() as u64;
        self.false_tracks += ut.iter().filter(|m| !**m).count() as u64;
        self.phantom_tracks += tracks
            .iter()
            .zip(&ut)
            .filter(|(t, used)| {
                !**used
                    && !truth
                        .iter()
                        .chain(hidden)
                        .any(|g| g.class == t.1 && (g.pos - t.2).norm() <= gate)
            })
            .count() as u64;
        self.position_rmse_m = if self.matched > 0 {
            (self.sq_sum / self.matched as f64).sqrt()
        } else {
            0.0
        };
    }

    /// Share of true objects missed.
    pub fn miss_rate(&self) -> f64 {
        if self.truth == 0 {
            0.0
        } else {
            self.missed as f64 / self.truth as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn misses_false_tracks_switches_and_rmse_are_counted() {
        let mut m = TrackingMetrics::default();
        let g = |id: &str, x: f64| TruthObject {
            id: id.into(),
            class: ObjectClass::Car,
            pos: Vec2::new(x, 0.0),
        };
        m.add_frame(
            "a",
            &[g("x", 0.0), g("y", 5.0)],
            &[g("z", 30.0)],
            &[
                (1, ObjectClass::Car, Vec2::new(0.3, 0.4)),
                (2, ObjectClass::Car, Vec2::new(20.0, 0.0)),
                // On `z`, which this observer could not see: false, not a phantom.
                (3, ObjectClass::Car, Vec2::new(30.5, 0.0)),
            ],
            1.0,
        );
        assert_eq!(
            (
                m.matched,
                m.missed,
                m.false_tracks,
                m.phantom_tracks,
                m.id_switches
            ),
            (1, 1, 2, 1, 0)
        );
        assert!((m.position_rmse_m - 0.5).abs() < 1e-12);
        m.add_frame(
            "a",
            &[g("x", 0.0)],
            &[],
            &[(7, ObjectClass::Car, Vec2::new(0.0, 0.0))],
            1.0,
        );
        assert_eq!(m.id_switches, 1);
        // A person track does not match a car.
        m.add_frame(
            "a",
            &[g("x", 0.0)],
            &[],
            &[(7, ObjectClass::Person, Vec2::new(0.0, 0.0))],
            1.0,
        );
        assert_eq!((m.missed, m.false_tracks, m.phantom_tracks), (2, 3, 2));
        assert!((m.miss_rate() - 0.5).abs() < 1e-12);
    }
}
