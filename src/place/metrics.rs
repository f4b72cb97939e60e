//! Plausibility and diversity of placed bodies, as the POSA paper scores them (REFERENCE.md §6,
//! after PSI's evaluation): non-collision and contact per body from its vertices' signed
//! distances to the scene, averaged over samples; k-means over the bodies' parameters, scored by
//! the entropy of the cluster sizes and the mean distance of the samples to their cluster centre.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

/// Lloyd iterations at most; k-means on a few hundred samples converges in tens.
pub const MAX_ITERATIONS: usize = 300;

/// k-means runs from different seedings; the one of least inertia is kept.
pub const RESTARTS: usize = 10;

/// An error scoring diversity.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MetricsError {
    /// There are no samples.
    #[error("diversity needs at least one sample")]
    NoSamples,
    /// k is zero.
    #[error("diversity needs k >= 1 clusters")]
    ZeroClusters,
    /// A sample's length differs from the first sample's.
    #[error("sample {sample} has {found} values, sample 0 has {expected}")]
    Dimension {
        /// The sample.
        sample: usize,
        /// Its length.
        found: usize,
        /// The first sample's length.
        expected: usize,
    },
    /// A sample holds a NaN or an infinity.
    #[error("sample {sample} value {index} is not finite")]
    NonFinite {
        /// The sample.
        sample: usize,
        /// The value within it.
        index: usize,
    },
}

/// The non-collision score of one body: the fraction of its vertices with a signed distance
/// `> 0`, or 1 when none is negative (so vertices exactly on a surface cost nothing unless the body
/// penetrates somewhere). An empty list scores 1. A NaN distance is neither free nor negative:
/// it lowers the fraction when some other vertex penetrates.
pub fn non_collision(distances: &[f32]) -> f32 {
    if !distances.iter().any(|&d| d < 0.0) {
        return 1.0;
    }
    distances.iter().filter(|&&d| d > 0.0).count() as f32 / distances.len() as f32
}

/// The contact score of one body: 1 if any vertex has a signed distance `<= 0`, else 0 (NaN
/// distances never count as contact).
pub fn contact(distances: &[f32]) -> f32 {
    if distances.iter().any(|&d| d <= 0.0) { 1.0 } else { 0.0 }
}

/// Non-collision and contact averaged over placed samples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Plausibility {
    /// Mean of [`non_collision`] over the samples (the paper's POSA: 0.97).
    pub non_collision: f32,
    /// Mean of [`contact`] over the samples (the paper's POSA: 0.99-1.0).
    pub contact: f32,
    /// How many samples were averaged; with none both scores are 0.
    pub samples: usize,
}

impl Plausibility {
    /// Scores each sample (the signed distances of its vertices to the scene) and averages.
    pub fn from_distances<S: AsRef<[f32]>>(samples: &[S]) -> Self {
        let scores: Vec<(f32, f32)> =
            samples.iter().map(|s| (non_collision(s.as_ref()), contact(s.as_ref()))).collect();
        Self::mean(&scores)
    }

    /// The mean of per-sample `(non_collision, contact)` scores (both 0 when there are none).
    pub fn mean(scores: &[(f32, f32)]) -> Self {
        if scores.is_empty() {
            return Self { non_collision: 0.0, contact: 0.0, samples: 0 };
        }
        let n = scores.len() as f64;
        let (nc, c) =
            scores.iter().fold((0.0f64, 0.0f64), |(a, b), &(x, y)| (a + x as f64, b + y as f64));
        Self { non_collision: (nc / n) as f32, contact: (c / n) as f32, samples: scores.len() }
    }
}

/// The diversity of a set of samples: k-means clusters of their parameter vectors (the best of
/// [`RESTARTS`] runs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Diversity {
    /// The entropy (natural log) of the cluster-size distribution; `ln k` when the clusters are
    /// equal, 0 when every sample falls in one (the paper's POSA: 2.94, at most ln 20 = 3.00).
    pub entropy: f32,
    /// The mean Euclidean distance of the samples to their cluster's centre (the paper's POSA:
    /// 2.28).
    pub mean_distance: f32,
    /// The number of samples in each cluster (empty clusters included, as 0).
    pub cluster_sizes: Vec<usize>,
    /// The number of clusters used: the `k` asked for, or the number of samples if fewer.
    pub k: usize,
    /// Lloyd iterations run (in the kept run).
    pub iterations: usize,
    /// Whether the assignment stopped changing within [`MAX_ITERATIONS`].
    pub converged: bool,
}

fn dist2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// The nearest centre of `x` (the lowest index among equals) and its squared distance.
fn nearest(x: &[f64], centres: &[Vec<f64>]) -> (usize, f64) {
    let mut best = (0, f64::INFINITY);
    for (c, centre) in centres.iter().enumerate() {
        let d = dist2(x, centre);
        if d < best.1 {
            best = (c, d);
        }
    }
    best
}

/// Clusters the samples (each a flattened parameter vector: translation, global orientation,
/// shape, pose, as the caller lays them out) with k-means (k = 20 in the paper), k-means++
/// initialisation seeded by `seed`, then Lloyd iterations until the assignment stops changing
/// (at most [`MAX_ITERATIONS`]), and scores the clusters.
///
/// With fewer samples than `k`, `k` becomes the number of samples (recorded in
/// [`Diversity::k`]), so that every sample may form its own cluster. A cluster left empty by
/// Lloyd's step keeps its centre. Samples must all have the same length and hold finite values.
///
/// Written here rather than taken from a k-means crate: it is some sixty lines, and the
/// crates carry ndarray-linalg or BLAS-sized dependencies for it.
pub fn diversity(samples: &[Vec<f32>], k: usize, seed: u64) -> Result<Diversity, MetricsError> {
    if samples.is_empty() {
        return Err(MetricsError::NoSamples);
    }
    if k == 0 {
        return Err(MetricsError::ZeroClusters);
    }
    let dim = samples[0].len();
    for (s, x) in samples.iter().enumerate() {
        if x.len() != dim {
            return Err(MetricsError::Dimension { sample: s, found: x.len(), expected: dim });
        }
        if let Some(index) = x.iter().position(|v| !v.is_finite()) {
            return Err(MetricsError::NonFinite { sample: s, index });
        }
    }
    let data: Vec<Vec<f64>> =
        samples.iter().map(|x| x.iter().map(|&v| v as f64).collect()).collect();
    let n = data.len();
    let k = k.min(n);

    // the best of RESTARTS runs by inertia, as scikit-learn's KMeans (n_init = 10), which the
    // paper's protocol ran: one run's local minimum is a noisy estimate of the clustering
    let mut rng = StdRng::seed_from_u64(seed);
    let mut best: Option<(f64, Run)> = None;
    for _ in 0..RESTARTS {
        let run = lloyd(&data, k, &mut rng);
        let inertia: f64 =
            data.iter().zip(&run.assign).map(|(x, &c)| dist2(x, &run.centres[c])).sum();
        if best.as_ref().is_none_or(|b| inertia < b.0) {
            best = Some((inertia, run));
        }
    }
    let Some((_, Run { centres, assign, iterations, converged })) = best else {
        unreachable!("RESTARTS >= 1")
    };

    let mut cluster_sizes = vec![0usize; k];
    let mut distance = 0.0f64;
    for (x, &c) in data.iter().zip(&assign) {
        cluster_sizes[c] += 1;
        distance += dist2(x, &centres[c]).sqrt();
    }
    let entropy: f64 = cluster_sizes
        .iter()
        .filter(|&&s| s > 0)
        .map(|&s| {
            let p = s as f64 / n as f64;
            -p * p.ln()
        })
        .sum();
    Ok(Diversity {
        // one cluster sums -1 * ln 1 = -0.0; report it as 0
        entropy: if entropy > 0.0 { entropy as f32 } else { 0.0 },
        mean_distance: (distance / n as f64) as f32,
        cluster_sizes,
        k,
        iterations,
        converged,
    })
}

/// One k-means run's result.
struct Run {
    centres: Vec<Vec<f64>>,
    assign: Vec<usize>,
    iterations: usize,
    converged: bool,
}

/// One k-means run: k-means++ seeding from `rng`, then Lloyd's iterations.
fn lloyd(data: &[Vec<f64>], k: usize, rng: &mut StdRng) -> Run {
    let n = data.len();
    let dim = data[0].len();
    // k-means++: each next centre drawn with probability proportional to the squared distance
    // to the nearest centre so far (uniformly when every sample sits on a centre)
    let mut centres: Vec<Vec<f64>> = Vec::with_capacity(k);
    centres.push(data[rng.random_range(0..n)].clone());
    let mut d2: Vec<f64> = data.iter().map(|x| dist2(x, &centres[0])).collect();
    while centres.len() < k {
        let total: f64 = d2.iter().sum();
        let pick = if total > 0.0 {
            let mut r = rng.random::<f64>() * total;
            let mut pick = n - 1;
            for (i, &w) in d2.iter().enumerate() {
                if r < w {
                    pick = i;
                    break;
                }
                r -= w;
            }
            // rounding may leave r past the last positive weight: never pick a zero weight
            if d2[pick] == 0.0 {
                pick = d2.iter().rposition(|&w| w > 0.0).unwrap_or(pick);
            }
            pick
        } else {
            rng.random_range(0..n)
        };
        let c = data[pick].clone();
        for (w, x) in d2.iter_mut().zip(data) {
            *w = w.min(dist2(x, &c));
        }
        centres.push(c);
    }

    // Lloyd
    let mut assign: Vec<usize> = data.iter().map(|x| nearest(x, &centres).0).collect();
    let mut iterations = 0;
    let mut converged = false;
    while iterations < MAX_ITERATIONS {
        iterations += 1;
        let mut sums = vec![vec![0.0f64; dim]; k];
        let mut counts = vec![0usize; k];
        for (x, &c) in data.iter().zip(&assign) {
            counts[c] += 1;
            for (s, v) in sums[c].iter_mut().zip(x) {
                *s += v;
            }
        }
        for ((centre, sum), &count) in centres.iter_mut().zip(sums).zip(&counts) {
            if count > 0 {
                *centre = sum.into_iter().map(|s| s / count as f64).collect();
            }
        }
        let next: Vec<usize> = data.iter().map(|x| nearest(x, &centres).0).collect();
        if next == assign {
            converged = true;
            break;
        }
        assign = next;
    }

    Run { centres, assign, iterations, converged }
}
