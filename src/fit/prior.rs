//! The pose prior: a Gaussian mixture over the 63 body-pose angles (21 joints, axis-angle).
//!
//! SMPLify-X uses VPoser, a learned latent space over AMASS, which is licensed and not here; like
//! SMPLify before it we use a Gaussian mixture with full covariances, fitted here by EM on our
//! own poses: the bundled pose library with the mirror image of each asymmetric pose, and poses
//! drawn by the synthetic generator ([`crate::synth::Generator`], every joint varied within its
//! anatomical limits around a library pose). So the prior knows the poses this project knows
//! (standing, walking, reaching, leaning, sitting, kneeling, lying) and little else: a real
//! person doing something else is held towards the nearest of these.
//!
//! As in SMPLify, the fitting term is the best single component's negative log-likelihood
//! ("max-mixture"): `min_k (θ - μ_k)ᵀ Σ_k⁻¹ (θ - μ_k) + c_k`, with `c_k = log |Σ_k| - 2 log w_k`,
//! whose whitened residual `L_k⁻¹ (θ - μ_k)` (`Σ_k = L_k L_kᵀ`) goes straight into a
//! least-squares solver.
//!
//! The shipped mixture (`src/fit/pose_prior.json`) was made by `posa fit-prior` (see its
//! `source` field for the exact settings).

use super::FitError;
use crate::body::{BODY_POSE_JOINTS, Body};
use crate::pose::PoseLibrary;
use crate::synth::{Generator, SynthSettings, VertexSelection, variants};
use glam::Vec3;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The number of pose angles the prior is over.
pub const POSE_DIM: usize = BODY_POSE_JOINTS * 3;

static BUNDLED: &str = include_str!("pose_prior.json");

/// One Gaussian of the mixture.
#[derive(Debug, Clone, PartialEq)]
pub struct Component {
    /// Its mixture weight.
    pub weight: f64,
    /// Its mean pose.
    pub mean: Vec<f64>,
    /// `L⁻¹` of its covariance's Cholesky factor `Σ = L Lᵀ`, row-major, lower triangular.
    pub whitening: Vec<f64>,
    /// `log |Σ| - 2 log w`: its share of the negative log-likelihood that does not depend on the
    /// pose (times two).
    pub constant: f64,
}

/// The pose prior.
#[derive(Debug, Clone, PartialEq)]
pub struct PosePrior {
    /// The components.
    pub components: Vec<Component>,
    /// How it was made.
    pub source: String,
    /// The lowest constant of any component (the max-mixture energy is reported above it, so
    /// that it is never negative).
    min_constant: f64,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PriorFile {
    source: String,
    dim: usize,
    components: Vec<ComponentFile>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ComponentFile {
    weight: f64,
    mean: Vec<f64>,
    /// The covariance's Cholesky factor, lower triangle row by row.
    cholesky: Vec<f64>,
}

/// How to fit a mixture.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PriorSettings {
    /// The number of Gaussians.
    pub components: usize,
    /// Generator poses drawn (on top of the library and its mirror images).
    pub samples: usize,
    /// The seed of the generator's draws and of the k-means++ start.
    pub seed: u64,
    /// EM iterations (at most).
    pub iterations: usize,
    /// Added to every covariance's diagonal (rad²), so that no angle the data never moves is
    /// pinned.
    pub regularisation: f64,
}

impl Default for PriorSettings {
    fn default() -> Self {
        Self { components: 8, samples: 3000, seed: 0, iterations: 60, regularisation: 0.004 }
    }
}

/// A pose as the prior's vector.
pub fn pose_vector(pose: &[Vec3; BODY_POSE_JOINTS]) -> [f64; POSE_DIM] {
    let mut x = [0.0; POSE_DIM];
    for (j, r) in pose.iter().enumerate() {
        for c in 0..3 {
            x[3 * j + c] = f64::from(r[c]);
        }
    }
    x
}

/// Cholesky factor (lower, row-major) of a symmetric positive definite `n x n` matrix.
pub(crate) fn cholesky(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            if i == j {
                if !(s > 0.0 && s.is_finite()) {
                    return None;
                }
                l[i * n + i] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    }
    Some(l)
}

/// The inverse of a lower-triangular matrix (row-major).
fn invert_lower(l: &[f64], n: usize) -> Vec<f64> {
    let mut inv = vec![0.0; n * n];
    for col in 0..n {
        // solve L x = e_col
        for i in col..n {
            let mut s = if i == col { 1.0 } else { 0.0 };
            for k in col..i {
                s -= l[i * n + k] * inv[k * n + col];
            }
            inv[i * n + col] = s / l[i * n + i];
        }
    }
    inv
}

impl Component {
    fn new(weight: f64, mean: Vec<f64>, chol: &[f64]) -> Self {
        let n = mean.len();
        let log_det: f64 = (0..n).map(|i| 2.0 * chol[i * n + i].ln()).sum();
        Self {
            weight,
            whitening: invert_lower(chol, n),
            constant: log_det - 2.0 * weight.max(1e-300).ln(),
            mean,
        }
    }

    /// The whitened residual `L⁻¹ (x - μ)`.
    pub fn whiten(&self, x: &[f64]) -> Vec<f64> {
        let n = self.mean.len();
        let d: Vec<f64> = x.iter().zip(&self.mean).map(|(a, b)| a - b).collect();
        (0..n)
            .map(|i| {
                let row = &self.whitening[i * n..i * n + i + 1];
                row.iter().zip(&d[..=i]).map(|(a, b)| a * b).sum()
            })
            .collect()
    }

    /// The squared Mahalanobis distance of `x` plus the constant.
    fn score(&self, x: &[f64]) -> f64 {
        self.whiten(x).iter().map(|r| r * r).sum::<f64>() + self.constant
    }
}

impl PosePrior {
    /// The shipped mixture.
    pub fn bundled() -> Result<Self, FitError> {
        Self::from_json(Path::new("src/fit/pose_prior.json"), BUNDLED)
    }

    /// Reads a mixture file written by [`PosePrior::to_json`].
    pub fn load(path: &Path) -> Result<Self, FitError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| FitError::Io { path: path.into(), source: e })?;
        Self::from_json(path, &text)
    }

    /// Parses a mixture file; `path` names it in errors.
    pub fn from_json(path: &Path, text: &str) -> Result<Self, FitError> {
        let bad = |problem: String| FitError::Prior { path: path.into(), problem };
        let f: PriorFile =
            serde_json::from_str(text).map_err(|e| bad(super::json_problem(&e, text)))?;
        if f.dim != POSE_DIM {
            return Err(bad(format!("dim {} (the prior is over {POSE_DIM} angles)", f.dim)));
        }
        if f.components.is_empty() {
            return Err(bad("no components".into()));
        }
        let tri = POSE_DIM * (POSE_DIM + 1) / 2;
        let mut components = Vec::new();
        for (k, c) in f.components.into_iter().enumerate() {
            if c.mean.len() != POSE_DIM || c.cholesky.len() != tri {
                return Err(bad(format!(
                    "component {k}: mean has {} numbers, cholesky {} (want {POSE_DIM}, {tri})",
                    c.mean.len(),
                    c.cholesky.len()
                )));
            }
            if !(c.weight > 0.0 && c.weight <= 1.0)
                || c.mean.iter().chain(&c.cholesky).any(|v| !v.is_finite())
            {
                return Err(bad(format!(
                    "component {k}: a weight outside 0..1 or a non-finite number"
                )));
            }
            let mut l = vec![0.0; POSE_DIM * POSE_DIM];
            let mut it = c.cholesky.iter();
            for i in 0..POSE_DIM {
                for j in 0..=i {
                    l[i * POSE_DIM + j] = *it.next().expect("length checked");
                }
                if l[i * POSE_DIM + i] <= 0.0 {
                    return Err(bad(format!(
                        "component {k}: cholesky diagonal {i} is not positive"
                    )));
                }
            }
            components.push(Component::new(c.weight, c.mean, &l));
        }
        Ok(Self::from_components(components, f.source))
    }

    fn from_components(components: Vec<Component>, source: String) -> Self {
        let min_constant = components.iter().map(|c| c.constant).fold(f64::INFINITY, f64::min);
        Self { components, source, min_constant }
    }

    /// The mixture file's text.
    pub fn to_json(&self) -> String {
        let n = POSE_DIM;
        let components = self
            .components
            .iter()
            .map(|c| {
                // back from L⁻¹ to L
                let l = invert_lower(&c.whitening, n);
                let cholesky = (0..n)
                    .flat_map(|i| (0..=i).map(move |j| (i, j)))
                    .map(|(i, j)| l[i * n + j])
                    .collect();
                ComponentFile { weight: c.weight, mean: c.mean.clone(), cholesky }
            })
            .collect();
        serde_json::to_string(&PriorFile { source: self.source.clone(), dim: n, components })
            .expect("serialisable")
    }

    /// The component that explains `x` best and its score (Mahalanobis² + constant).
    pub fn best(&self, x: &[f64]) -> (usize, f64) {
        self.components
            .iter()
            .enumerate()
            .map(|(k, c)| (k, c.score(x)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("a prior has components")
    }

    /// The max-mixture energy of a pose: `min_k (Mahalanobis² + c_k) - min_k c_k` (0 at the
    /// mean of the tightest, heaviest component; a pose one standard deviation away along every
    /// axis of its component scores about 63).
    pub fn energy(&self, pose: &[Vec3; BODY_POSE_JOINTS]) -> f64 {
        self.best(&pose_vector(pose)).1 - self.min_constant
    }

    /// [`PosePrior::energy`] of a pose vector.
    pub fn energy_of(&self, x: &[f64]) -> f64 {
        self.best(x).1 - self.min_constant
    }

    /// The full mixture's negative log-likelihood of a pose (log-sum-exp over the components).
    pub fn negative_log_likelihood(&self, pose: &[Vec3; BODY_POSE_JOINTS]) -> f64 {
        let x = pose_vector(pose);
        let s: Vec<f64> = self.components.iter().map(|c| -0.5 * c.score(&x)).collect();
        let m = s.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let lse = m + s.iter().map(|v| (v - m).exp()).sum::<f64>().ln();
        0.5 * POSE_DIM as f64 * (2.0 * std::f64::consts::PI).ln() - lse
    }

    /// The mean pose of component `k`.
    pub fn mean_pose(&self, k: usize) -> [Vec3; BODY_POSE_JOINTS] {
        let m = &self.components[k].mean;
        std::array::from_fn(|j| {
            Vec3::new(m[3 * j] as f32, m[3 * j + 1] as f32, m[3 * j + 2] as f32)
        })
    }

    /// Fits a mixture to pose vectors by EM from a seeded k-means++ start.
    pub fn fit(
        data: &[[f64; POSE_DIM]],
        settings: &PriorSettings,
        source: String,
    ) -> Result<Self, FitError> {
        let k = settings.components;
        let n = POSE_DIM;
        if k == 0 || data.len() < 2 * k {
            return Err(FitError::Input(format!(
                "{} poses cannot make {k} components (at least two per component)",
                data.len()
            )));
        }
        if data.iter().any(|x| x.iter().any(|v| !v.is_finite())) {
            return Err(FitError::Input("a training pose is not finite".into()));
        }
        let mut rng = rand::rngs::StdRng::seed_from_u64(settings.seed);
        // k-means++ seeds
        let d2 =
            |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>();
        let mut means: Vec<Vec<f64>> = vec![data[rng.random_range(0..data.len())].to_vec()];
        while means.len() < k {
            let dist: Vec<f64> = data
                .iter()
                .map(|x| means.iter().map(|m| d2(x, m)).fold(f64::INFINITY, f64::min))
                .collect();
            let total: f64 = dist.iter().sum();
            let mut t = rng.random::<f64>() * total;
            let mut pick = data.len() - 1;
            for (i, d) in dist.iter().enumerate() {
                if t < *d {
                    pick = i;
                    break;
                }
                t -= d;
            }
            means.push(data[pick].to_vec());
        }
        // start: hard assignment to the nearest seed
        let mut resp: Vec<Vec<f64>> = data
            .iter()
            .map(|x| {
                let best = (0..k).min_by(|&a, &b| d2(x, &means[a]).total_cmp(&d2(x, &means[b])));
                (0..k).map(|c| if Some(c) == best { 1.0 } else { 0.0 }).collect()
            })
            .collect();
        let mut components = Vec::new();
        let mut last_ll = f64::NEG_INFINITY;
        for _ in 0..settings.iterations.max(1) {
            // M step
            components = (0..k)
                .into_par_iter()
                .map(|c| {
                    let w: f64 = resp.iter().map(|r| r[c]).sum::<f64>().max(1e-9);
                    let mut mean = vec![0.0; n];
                    for (x, r) in data.iter().zip(&resp) {
                        for i in 0..n {
                            mean[i] += r[c] * x[i];
                        }
                    }
                    mean.iter_mut().for_each(|m| *m /= w);
                    let mut cov = vec![0.0; n * n];
                    for (x, r) in data.iter().zip(&resp) {
                        if r[c] < 1e-12 {
                            continue;
                        }
                        let d: Vec<f64> = x.iter().zip(&mean).map(|(a, b)| a - b).collect();
                        for i in 0..n {
                            let f = r[c] * d[i];
                            for j in 0..=i {
                                cov[i * n + j] += f * d[j];
                            }
                        }
                    }
                    for i in 0..n {
                        for j in 0..=i {
                            cov[i * n + j] /= w;
                            cov[j * n + i] = cov[i * n + j];
                        }
                        cov[i * n + i] += settings.regularisation;
                    }
                    let chol = cholesky(&cov, n).expect("a regularised covariance is SPD");
                    Component::new(w / data.len() as f64, mean, &chol)
                })
                .collect();
            // E step
            let scored: Vec<(Vec<f64>, f64)> = data
                .par_iter()
                .map(|x| {
                    let s: Vec<f64> = components.iter().map(|c| -0.5 * c.score(x)).collect();
                    let m = s.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    let z: f64 = s.iter().map(|v| (v - m).exp()).sum();
                    (s.iter().map(|v| (v - m).exp() / z).collect(), m + z.ln())
                })
                .collect();
            let ll: f64 = scored.iter().map(|s| s.1).sum::<f64>() / data.len() as f64;
            resp = scored.into_iter().map(|s| s.0).collect();
            if (ll - last_ll).abs() < 1e-6 * ll.abs().max(1.0) {
                break;
            }
            last_ll = ll;
        }
        // drop components that lost all their data
        components.retain(|c| c.weight > 1e-6);
        Ok(Self::from_components(components, source))
    }
}

/// The poses a prior is fitted to: the bundled library's poses and mirror images (once each),
/// and `samples` poses drawn by the synthetic generator with `seed` (in parallel; the same for
/// any thread count). `progress` gets the fraction done.
pub fn training_poses(
    body: &dyn Body,
    samples: usize,
    seed: u64,
    progress: &(dyn Fn(f32) + Sync),
) -> Result<Vec<[f64; POSE_DIM]>, FitError> {
    let library = PoseLibrary::designed().map_err(|e| FitError::Input(e.to_string()))?;
    let mut out: Vec<[f64; POSE_DIM]> =
        variants(&library).iter().map(|v| pose_vector(&v.body_pose)).collect();
    if samples == 0 {
        return Ok(out);
    }
    let settings = SynthSettings { samples, seed, held_out_fraction: 0.0, ..Default::default() };
    let generator = Generator::new(body, VertexSelection::every(97, body.vertex_count()), settings)
        .map_err(|e| FitError::Input(e.to_string()))?;
    let done = std::sync::atomic::AtomicUsize::new(0);
    let drawn: Result<Vec<_>, FitError> = (0..samples as u64)
        .into_par_iter()
        .map(|i| {
            let g = generator.sample(i).map_err(|e| FitError::Input(e.to_string()))?;
            let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(d as f32 / samples as f32);
            Ok(pose_vector(&g.sample.params.body_pose))
        })
        .collect();
    out.extend(drawn?);
    Ok(out)
}
