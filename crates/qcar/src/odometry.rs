//! Localization as in the paper: integrate the motor encoder into distance along the
//! known path from the hard-coded start. The agent sees this estimate, never the truth.

use crate::params::{QcarParams, COUNTS_PER_MOTOR_REV, GEAR_RATIO};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The motor encoder (`motorEncoder`, int32 counts, 4x quadrature).
#[derive(Clone, Debug)]
pub struct Encoder {
    /// Counts per metre actually driven (with the real, not the nominal, tire).
    counts_per_m: f64,
    exact: f64,
    noise: f64,
    rng: ChaCha8Rng,
}

impl Encoder {
    pub fn new(p: &QcarParams, seed: u64) -> Encoder {
        let real_diameter = p.tire_diameter_m * (1.0 + p.imperfections.tire_diameter_error);
        let counts_per_m =
            COUNTS_PER_MOTOR_REV / (std::f64::consts::PI * real_diameter * GEAR_RATIO);
        Encoder {
            counts_per_m,
            exact: 0.0,
            noise: p.imperfections.encoder_noise_counts,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// The wheels turned through `ds` metres (signed).
    pub fn advance(&mut self, ds: f64) {
        self.exact += ds * self.counts_per_m;
    }

    /// One read: the count, with read noise (edges missed or doubled at speed).
    pub fn read(&mut self) -> i64 {
        let noise = if self.noise > 0.0 {
            // Sum of uniforms: a cheap, deterministic bell of standard deviation `noise`.
            let u: f64 = (0..3).map(|_| self.rng.gen_range(-1.0..1.0)).sum();
            u * self.noise
        } else {
            0.0
        };
        (self.exact + noise).round() as i64
    }
}

/// Distance along the path from encoder counts, and the speed the tach reports.
#[derive(Clone, Debug)]
pub struct Odometry {
    metres_per_count: f64,
    s0: f64,
    counts0: Option<i64>,
    last: Option<(i64, f64)>,
    /// Arc length along the path, estimated.
    pub s: f64,
    /// Speed estimate, m/s (counts over the last read interval, smoothed).
    pub speed: f64,
}

impl Odometry {
    /// Starts at arc length `s0` (the hard-coded start pose).
    pub fn new(p: &QcarParams, s0: f64) -> Odometry {
        Odometry {
            metres_per_count: p.metres_per_count(),
            s0,
            counts0: None,
            last: None,
            s: s0,
            speed: 0.0,
        }
    }

    /// Takes a count read at time `t` (seconds).
    pub fn update(&mut self, counts: i64, t: f64) {
        let c0 = *self.counts0.get_or_insert(counts);
        self.s = self.s0 + (counts - c0) as f64 * self.metres_per_count;
        if let Some((c, tl)) = self.last {
            let dt = t - tl;
            if dt > 0.0 {
                let raw = (counts - c) as f64 * self.metres_per_count / dt;
                // A short low-pass, as a tach filter: counts at 100 Hz are coarse.
                self.speed += 0.5 * (raw - self.speed);
            }
        }
        self.last = Some((counts, t));
    }
}
