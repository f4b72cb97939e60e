//! Intervals for the evaluation's figures: percentile-bootstrap 95% intervals of a mean, a
//! median and a paired mean difference, each from a seed, so that a table is reproducible.
//!
//! Written here rather than taken from a statistics crate: the percentile bootstrap is a
//! dozen lines, and the crates that have it bring their own random-number and linear-algebra
//! stacks.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

/// Bootstrap resamples behind every interval.
pub const RESAMPLES: usize = 2000;

/// An estimate and its 95% interval.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Interval {
    /// The statistic on the data itself.
    pub estimate: f64,
    /// The 2.5th percentile of the bootstrap distribution.
    pub low: f64,
    /// The 97.5th percentile.
    pub high: f64,
}

impl std::fmt::Display for Interval {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.1} [{:.1}, {:.1}]", self.estimate, self.low, self.high)
    }
}

/// The mean of `values`.
pub fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len().max(1) as f64
}

/// The median of `values` (the mean of the middle two for an even count; 0 when empty).
pub fn median(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// `statistic` of `values` with its percentile-bootstrap 95% interval ([`RESAMPLES`]
/// resamples drawn from `seed`).
pub fn bootstrap(values: &[f64], statistic: fn(&[f64]) -> f64, seed: u64) -> Interval {
    let estimate = statistic(values);
    if values.len() < 2 {
        return Interval { estimate, low: estimate, high: estimate };
    }
    let mut rng = StdRng::seed_from_u64(seed);
    let mut sample = vec![0.0; values.len()];
    let mut stats: Vec<f64> = (0..RESAMPLES)
        .map(|_| {
            for s in sample.iter_mut() {
                *s = values[rng.random_range(0..values.len())];
            }
            statistic(&sample)
        })
        .collect();
    stats.sort_by(f64::total_cmp);
    let at = |q: f64| stats[((q * (RESAMPLES - 1) as f64).round() as usize).min(RESAMPLES - 1)];
    Interval { estimate, low: at(0.025), high: at(0.975) }
}

/// The paired difference `a - b` (case by case) of two methods' errors on the same cases.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Paired {
    /// The mean difference and its interval: below 0 where `a` is better.
    pub mean: Interval,
    /// The median difference and its interval.
    pub median: Interval,
    /// Cases where `a`'s error is the smaller.
    pub a_better: usize,
    /// Cases compared.
    pub cases: usize,
}

/// Compares `a` with `b` case by case (equal lengths; extra values of the longer are ignored).
pub fn paired(a: &[f64], b: &[f64], seed: u64) -> Paired {
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    Paired {
        mean: bootstrap(&d, mean, seed),
        median: bootstrap(&d, median, seed ^ 0x9E37_79B9),
        a_better: d.iter().filter(|v| **v < 0.0).count(),
        cases: d.len(),
    }
}
