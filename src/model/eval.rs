//! Evaluation of a model on held-out examples against two baselines: a per-vertex contact prior
//! independent of the pose, and the feature map of the nearest training pose.
//!
//! Figures per vertex, pooled over all held-out examples: contact precision, recall and F1
//! (contact where the probability is above one half), and semantic accuracy on the vertices
//! that truly are in contact (predicted class equals the true class). And how much the sampled
//! maps of one body differ ([`Diversity`]): a model whose KL term collapsed ignores its latent
//! and gives the same map for every sample.
//!
//! The model is scored twice. Each sampled map on its own ([`EvalReport::model`]) is what the
//! placement uses, but where the truth is multimodal (a sitting body rests on a chair, a stool
//! or a sofa) a sampler that draws each class as often as the data does scores below one that
//! always answers the most frequent class. The model's predictive distribution
//! ([`EvalReport::predictive`]: p(y | body) = E_z p(y | z, body), estimated by the mean of the
//! samples' probabilities) is the point prediction that compares with the baselines', which
//! are point predictions too.

use super::ModelError;
use super::sample::PosaModel;
use super::train::Examples;
use burn::prelude::*;
use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Pooled per-vertex scores of one predictor.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Scores {
    /// True positives / predicted positives.
    pub precision: f32,
    /// True positives / actual positives.
    pub recall: f32,
    /// Harmonic mean of precision and recall.
    pub f1: f32,
    /// Share of truly-in-contact vertices whose predicted class is the true one.
    pub semantic_accuracy: f32,
    /// The same share per true class, averaged over the classes that occur (the mean class
    /// accuracy of semantic segmentation): each class counts once however many vertices it
    /// has, so a held-out split whose touching vertices are mostly one class does not reward a
    /// predictor that always answers that class.
    #[serde(default)]
    pub semantic_class_mean: f32,
}

/// Counts that the scores come from.
#[derive(Debug, Clone, Copy)]
pub struct Counts {
    tp: u64,
    fp: u64,
    fn_: u64,
    class_right: u64,
    class_total: u64,
    /// Truly-in-contact vertices per true class, and how many of them got their class.
    per_class: [(u64, u64); 42],
}

impl Default for Counts {
    fn default() -> Self {
        Self { tp: 0, fp: 0, fn_: 0, class_right: 0, class_total: 0, per_class: [(0, 0); 42] }
    }
}

/// Semantic accuracy on the truly-in-contact vertices of one true class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassScores {
    /// The class's MPCAT40 name.
    pub class: String,
    /// Truly-in-contact vertices of this class, pooled over the examples.
    pub vertices: u64,
    /// Share of them the model's predictive map gives this class.
    pub predictive: f32,
    /// The same for the per-vertex prior.
    pub prior: f32,
    /// The same for the nearest training pose.
    pub nearest: f32,
}

impl Counts {
    /// Adds one example's prediction against its truth.
    pub fn add(&mut self, pred_contact: &[bool], pred_class: &[u8], contact: &[u8], class: &[u8]) {
        for i in 0..contact.len() {
            let truth = contact[i] != 0;
            match (pred_contact[i], truth) {
                (true, true) => self.tp += 1,
                (true, false) => self.fp += 1,
                (false, true) => self.fn_ += 1,
                _ => {}
            }
            if truth {
                let right = u64::from(pred_class[i] == class[i]);
                self.class_total += 1;
                self.class_right += right;
                let c = &mut self.per_class[usize::from(class[i]).min(41)];
                c.0 += 1;
                c.1 += right;
            }
        }
    }

    /// Adds another set of counts to these.
    pub fn merge(&mut self, other: &Counts) {
        self.tp += other.tp;
        self.fp += other.fp;
        self.fn_ += other.fn_;
        self.class_right += other.class_right;
        self.class_total += other.class_total;
        for (a, b) in self.per_class.iter_mut().zip(&other.per_class) {
            a.0 += b.0;
            a.1 += b.1;
        }
    }

    /// The scores.
    pub fn scores(&self) -> Scores {
        let ratio = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f32 / b as f32 };
        let precision = ratio(self.tp, self.tp + self.fp);
        let recall = ratio(self.tp, self.tp + self.fn_);
        let f1 = if precision + recall > 0.0 {
            2.0 * precision * recall / (precision + recall)
        } else {
            0.0
        };
        let present: Vec<(u64, u64)> =
            self.per_class.iter().copied().filter(|(n, _)| *n > 0).collect();
        let semantic_class_mean = if present.is_empty() {
            0.0
        } else {
            present.iter().map(|&(n, right)| ratio(right, n)).sum::<f32>() / present.len() as f32
        };
        Scores {
            precision,
            recall,
            f1,
            semantic_accuracy: ratio(self.class_right, self.class_total),
            semantic_class_mean,
        }
    }
}

/// How much the sampled maps of one body differ, averaged over the held-out bodies (0 when
/// fewer than two maps per body were sampled).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Diversity {
    /// Mean over vertices of the standard deviation of the contact probability across the
    /// samples.
    pub contact_std: f32,
    /// Share of vertices whose thresholded contact (above one half) is not the same in every
    /// sample.
    pub contact_disagreement: f32,
    /// Share of truly-in-contact vertices whose predicted class is not the same in every sample.
    pub class_disagreement: f32,
}

impl Diversity {
    /// The diversity of one body's sampled maps (`contact[s][i]`, `class[s][i]`) against its
    /// true contacts.
    pub fn of(contact: &[&[f32]], class: &[&[u8]], truth: &[u8]) -> Self {
        let n = contact.len();
        let v = truth.len();
        if n < 2 || v == 0 {
            return Self::default();
        }
        let (mut std, mut split, mut class_split, mut touching) = (0.0f64, 0usize, 0usize, 0usize);
        for i in 0..v {
            let mean = contact.iter().map(|c| f64::from(c[i])).sum::<f64>() / n as f64;
            let var = contact.iter().map(|c| (f64::from(c[i]) - mean).powi(2)).sum::<f64>();
            std += (var / n as f64).sqrt();
            let on = contact.iter().filter(|c| c[i] > 0.5).count();
            split += usize::from(on != 0 && on != n);
            if truth[i] != 0 {
                touching += 1;
                class_split += usize::from(class.iter().any(|c| c[i] != class[0][i]));
            }
        }
        Self {
            contact_std: (std / v as f64) as f32,
            contact_disagreement: split as f32 / v as f32,
            class_disagreement: if touching == 0 {
                0.0
            } else {
                class_split as f32 / touching as f32
            },
        }
    }
}

/// The figures of a model and the two baselines on one held-out set.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EvalReport {
    /// Held-out examples scored.
    pub examples: usize,
    /// Sampled maps per example for the model (scores pool over them).
    pub samples_per_example: usize,
    /// The model's sampled maps, each scored on its own.
    pub model: Scores,
    /// The model's predictive distribution, estimated from the same samples: contact where the
    /// mean contact probability is above one half, the non-void class of highest mean
    /// probability.
    #[serde(default)]
    pub predictive: Scores,
    /// How much the model's sampled maps of one body differ.
    #[serde(default)]
    pub diversity: Diversity,
    /// Per-vertex contact frequency over the training set (contact where above one half), and
    /// each vertex's most frequent contact class.
    pub prior: Scores,
    /// The feature map of the training example whose canonical body is nearest (L2 over all
    /// model-level vertices).
    pub nearest: Scores,
    /// Semantic accuracy per true class (the classes that occur, most vertices first).
    #[serde(default)]
    pub classes: Vec<ClassScores>,
}

/// Whether a model's figure is above both baselines', figure by figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Verdict {
    /// Contact F1.
    pub f1: bool,
    /// Semantic accuracy pooled over the truly-in-contact vertices.
    pub semantic_accuracy: bool,
    /// Semantic accuracy as a mean over the true classes.
    pub semantic_class_mean: bool,
}

impl Verdict {
    /// `model`'s figures against both baselines (strictly above each).
    pub fn of(model: &Scores, prior: &Scores, nearest: &Scores) -> Self {
        let above = |f: fn(&Scores) -> f32| f(model) > f(prior) && f(model) > f(nearest);
        Self {
            f1: above(|s| s.f1),
            semantic_accuracy: above(|s| s.semantic_accuracy),
            semantic_class_mean: above(|s| s.semantic_class_mean),
        }
    }
}

impl EvalReport {
    /// The model's predictive map (its point prediction, as the baselines' are) against the
    /// baselines.
    pub fn verdict(&self) -> Verdict {
        Verdict::of(&self.predictive, &self.prior, &self.nearest)
    }

    /// Each sampled map on its own against the baselines.
    pub fn verdict_per_map(&self) -> Verdict {
        Verdict::of(&self.model, &self.prior, &self.nearest)
    }
}

/// The point prediction of a body's sampled maps (at least one, all of one body): contact
/// where the mean contact probability is above one half, and per vertex the non-void class
/// whose mean probability is highest (the first of equal ones), as [`SampledMap::class`] picks
/// within one map.
///
/// [`SampledMap::class`]: super::sample::SampledMap::class
pub fn predictive_map(maps: &[super::sample::SampledMap]) -> (Vec<bool>, Vec<u8>) {
    let Some(first) = maps.first() else {
        return (Vec::new(), Vec::new());
    };
    let v = first.contact.len();
    let k = first.classes;
    let n = maps.len() as f32;
    let mut contact = Vec::with_capacity(v);
    let mut class = Vec::with_capacity(v);
    let mut mean = vec![0f32; k];
    for i in 0..v {
        contact.push(maps.iter().map(|m| m.contact[i]).sum::<f32>() / n > 0.5);
        mean.fill(0.0);
        for m in maps {
            for (acc, lp) in mean.iter_mut().zip(&m.class_log_prob[i * k..(i + 1) * k]) {
                *acc += lp.exp();
            }
        }
        let mut best = 1.min(k.saturating_sub(1));
        for c in 2..k {
            if mean[c] > mean[best] {
                best = c;
            }
        }
        class.push(best as u8);
    }
    (contact, class)
}

/// The per-vertex prior of a training set: contact frequency and most frequent contact class.
pub fn contact_prior(train: &Examples<'_>) -> (Vec<f32>, Vec<u8>) {
    let v = train.vertex_count;
    let n = train.len();
    let mut freq = vec![0f32; v];
    let mut class_counts = vec![[0u32; 42]; v];
    for e in 0..n {
        for j in 0..v {
            if train.contact[e * v + j] != 0 {
                freq[j] += 1.0;
                let c = usize::from(train.class[e * v + j]).min(41);
                class_counts[j][c] += 1;
            }
        }
    }
    for f in &mut freq {
        *f /= n.max(1) as f32;
    }
    let class = class_counts
        .iter()
        .map(|c| (0..42).max_by_key(|&k| (c[k], std::cmp::Reverse(k))).unwrap_or(0) as u8)
        .collect();
    (freq, class)
}

/// For each held-out example, the index of the nearest training example (squared L2 over the
/// canonical vertices), computed as one matrix product per block.
pub fn nearest_training(train: &Examples<'_>, held: &Examples<'_>, device: &Device) -> Vec<usize> {
    let d = train.vertex_count * 3;
    let (nt, nh) = (train.len(), held.len());
    if nt == 0 || nh == 0 {
        return vec![0; nh];
    }
    let t = Tensor::<2>::from_data(TensorData::new(train.vertices.to_vec(), [nt, d]), device);
    let t_sq = t.clone().square().sum_dim(1).reshape([1, nt]);
    let mut out = Vec::with_capacity(nh);
    for start in (0..nh).step_by(256) {
        let end = (start + 256).min(nh);
        let h = Tensor::<2>::from_data(
            TensorData::new(held.vertices[start * d..end * d].to_vec(), [end - start, d]),
            device,
        );
        let dist = t_sq.clone() - h.matmul(t.clone().transpose()) * 2.0;
        let idx = dist.argmin(1).into_data().convert::<i64>();
        out.extend(idx.try_to_vec::<i64>().unwrap_or_default().into_iter().map(|i| i as usize));
    }
    out
}

/// Scores a model and the two baselines on `held`, with `samples` sampled maps per example
/// (seeded by `seed` and the example's index).
pub fn evaluate(
    model: &PosaModel,
    train: &Examples<'_>,
    held: &Examples<'_>,
    samples: usize,
    seed: u64,
) -> Result<EvalReport, ModelError> {
    let v = held.vertex_count;
    if held.is_empty() {
        return Err(ModelError::Data("the held-out set is empty".into()));
    }
    if v != model.level_vertices().len() || train.vertex_count != v {
        return Err(ModelError::Data(format!(
            "examples have {v} vertices, the model level has {}",
            model.level_vertices().len()
        )));
    }
    let samples = samples.max(1);
    let per_example: Vec<Result<(Counts, Counts, Diversity), ModelError>> = (0..held.len())
        .into_par_iter()
        .map(|e| {
            let xyz: Vec<Vec3> = held.vertices[e * v * 3..(e + 1) * v * 3]
                .chunks_exact(3)
                .map(|c| Vec3::new(c[0], c[1], c[2]))
                .collect();
            let maps =
                model.sample_canonical(&xyz, samples, crate::seed::substream(seed, e as u64))?;
            let mut counts = Counts::default();
            let truth_c = &held.contact[e * v..(e + 1) * v];
            let truth_s = &held.class[e * v..(e + 1) * v];
            for m in &maps {
                let pc: Vec<bool> = m.contact.iter().map(|p| *p > 0.5).collect();
                counts.add(&pc, &m.class, truth_c, truth_s);
            }
            let (pc, pclass) = predictive_map(&maps);
            let mut predictive = Counts::default();
            predictive.add(&pc, &pclass, truth_c, truth_s);
            let contact: Vec<&[f32]> = maps.iter().map(|m| m.contact.as_slice()).collect();
            let class: Vec<&[u8]> = maps.iter().map(|m| m.class.as_slice()).collect();
            Ok((counts, predictive, Diversity::of(&contact, &class, truth_c)))
        })
        .collect();
    let mut model_counts = Counts::default();
    let mut predictive_counts = Counts::default();
    let mut diversity = Diversity::default();
    let examples = per_example.len().max(1) as f32;
    for r in per_example {
        let (c, p, d) = r?;
        predictive_counts.merge(&p);
        diversity.contact_std += d.contact_std / examples;
        diversity.contact_disagreement += d.contact_disagreement / examples;
        diversity.class_disagreement += d.class_disagreement / examples;
        model_counts.merge(&c);
    }

    let (freq, prior_class) = contact_prior(train);
    let prior_contact: Vec<bool> = freq.iter().map(|f| *f > 0.5).collect();
    let mut prior = Counts::default();
    let nearest_idx = nearest_training(train, held, &Device::flex());
    let mut nearest = Counts::default();
    for (e, &k) in nearest_idx.iter().enumerate() {
        let truth_c = &held.contact[e * v..(e + 1) * v];
        let truth_s = &held.class[e * v..(e + 1) * v];
        prior.add(&prior_contact, &prior_class, truth_c, truth_s);
        let nc: Vec<bool> = train.contact[k * v..(k + 1) * v].iter().map(|c| *c != 0).collect();
        nearest.add(&nc, &train.class[k * v..(k + 1) * v], truth_c, truth_s);
    }
    let share = |c: &Counts, k: usize| {
        let (n, right) = c.per_class[k];
        if n == 0 { 0.0 } else { right as f32 / n as f32 }
    };
    let mut classes: Vec<ClassScores> = (0..42)
        .filter(|&k| predictive_counts.per_class[k].0 > 0)
        .map(|k| ClassScores {
            class: crate::scene::labels::CLASSES.get(k).map(|c| c.to_string()).unwrap_or_default(),
            vertices: predictive_counts.per_class[k].0,
            predictive: share(&predictive_counts, k),
            prior: share(&prior, k),
            nearest: share(&nearest, k),
        })
        .collect();
    classes.sort_by_key(|c| std::cmp::Reverse(c.vertices));
    Ok(EvalReport {
        classes,
        examples: held.len(),
        samples_per_example: samples,
        model: model_counts.scores(),
        predictive: predictive_counts.scores(),
        diversity,
        prior: prior.scores(),
        nearest: nearest.scores(),
    })
}
