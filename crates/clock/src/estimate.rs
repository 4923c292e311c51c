//! The offset estimate: pure arithmetic on exchange timestamps.

use std::collections::VecDeque;

/// One exchange: client send `t0`, server receive `t1`, server send `t2`, client
/// receive `t3` (client times on the client's monotonic clock, server times on the
/// intersection's time base; seconds).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Client send.
    pub t0: f64,
    /// Server receive.
    pub t1: f64,
    /// Server send.
    pub t2: f64,
    /// Client receive.
    pub t3: f64,
}

impl Sample {
    /// Server time minus client time, assuming symmetric paths.
    pub fn offset(&self) -> f64 {
        0.5 * ((self.t1 - self.t0) + (self.t2 - self.t3))
    }
    /// Round-trip time spent on the network.
    pub fn delay(&self) -> f64 {
        (self.t3 - self.t0) - (self.t2 - self.t1)
    }
}

/// Keeps the last few exchanges and trusts the one with the shortest round trip (its
/// offset error is at most half its delay; queueing only ever adds delay).
#[derive(Clone, Debug)]
pub struct OffsetEstimator {
    window: usize,
    samples: VecDeque<Sample>,
}

impl OffsetEstimator {
    /// An estimator over the last `window` samples (at least 1).
    pub fn new(window: usize) -> OffsetEstimator {
        OffsetEstimator {
            window: window.max(1),
            samples: VecDeque::new(),
        }
    }

    /// Adds an exchange. Samples with a negative delay or a server that answered before
    /// it was asked (impossible on sane clocks) are refused: returns false.
    pub fn add(&mut self, s: Sample) -> bool {
        let sane = [s.t0, s.t1, s.t2, s.t3].iter().all(|x| x.is_finite())
            && s.t3 >= s.t0
            && s.t2 >= s.t1
            && s.delay() >= -1e-6;
        if !sane {
            return false;
        }
        if self.samples.len() == self.window {
            self.samples.pop_front();
        }
        self.samples.push_back(s);
        true
    }

    fn best(&self) -> Option<&Sample> {
        self.samples
            .iter()
            .min_by(|a, b| a.delay().total_cmp(&b.delay()))
    }

    /// Server time minus client time, from the best sample.
    pub fn offset(&self) -> Option<f64> {
        self.best().map(Sample::offset)
    }

    /// Bound on the offset's error (half the best sample's round trip).
    pub fn error_bound(&self) -> Option<f64> {
        self.best().map(|s| 0.5 * s.delay().max(0.0))
    }

    /// Samples held.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether no sample is held.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symmetric_path_gives_the_exact_offset() {
        // Server is 100 s ahead; 20 ms each way; 1 ms in the server.
        let s = Sample {
            t0: 5.0,
            t1: 105.020,
            t2: 105.021,
            t3: 5.041,
        };
        assert!((s.offset() - 100.0).abs() < 1e-9);
        assert!((s.delay() - 0.040).abs() < 1e-9);
    }

    #[test]
    fn the_shortest_round_trip_wins_over_queued_ones() {
        let mut e = OffsetEstimator::new(4);
        // Queued on the way back: 300 ms extra skews the offset by -150 ms.
        assert!(e.add(Sample {
            t0: 0.0,
            t1: 100.01,
            t2: 100.01,
            t3: 0.32
        }));
        assert!(e.add(Sample {
            t0: 1.0,
            t1: 101.01,
            t2: 101.01,
            t3: 1.02
        }));
        assert!((e.offset().unwrap() - 100.0).abs() < 1e-9);
        assert!((e.error_bound().unwrap() - 0.01).abs() < 1e-9);
        // It forgets beyond its window.
        for k in 2..6 {
            e.add(Sample {
                t0: k as f64,
                t1: k as f64 + 100.3,
                t2: k as f64 + 100.3,
                t3: k as f64 + 0.4,
            });
        }
        assert_eq!(e.len(), 4);
        assert!((e.offset().unwrap() - 100.0).abs() > 0.001);
    }

    #[test]
    fn impossible_samples_are_refused() {
        let mut e = OffsetEstimator::new(4);
        assert!(!e.add(Sample {
            t0: 1.0,
            t1: 0.0,
            t2: 0.0,
            t3: 0.5
        }));
        assert!(!e.add(Sample {
            t0: 0.0,
            t1: 2.0,
            t2: 1.0,
            t3: 0.5
        }));
        assert!(!e.add(Sample {
            t0: 0.0,
            t1: f64::NAN,
            t2: 1.0,
            t3: 0.5
        }));
        assert!(e.is_empty() && e.offset().is_none());
    }
}
