//! The training loop: seeded batches, Adam, the loss of REFERENCE.md §2, a validation pass per
//! epoch, losses to CSV, checkpoints that a later run resumes from, and a stop with the last
//! good checkpoint kept when a loss turns NaN.
//!
//! An explicit loop like burn's `custom-training-loop` example: forward, backward,
//! `GradientsParams::from_grads`, `optim.step`.

use super::ModelError;
use super::cvae::{Cvae, CvaeConfig, MeshLevels, loss};
use super::losses::EpochLosses;
use super::store::{self, ModelHeader};
use crate::seed::substream;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Training examples on the model level, flat: `vertices` is `[n, vertex_count, 3]` in the
/// canonical frame, `contact` and `class` are `[n, vertex_count]`.
#[derive(Debug, Clone, Copy)]
pub struct Examples<'a> {
    /// Canonical vertex positions.
    pub vertices: &'a [f32],
    /// Contact labels (0 or 1).
    pub contact: &'a [u8],
    /// Class labels (0 where not in contact).
    pub class: &'a [u8],
    /// Vertices per example.
    pub vertex_count: usize,
}

impl Examples<'_> {
    /// The number of examples.
    pub fn len(&self) -> usize {
        self.contact.len() / self.vertex_count.max(1)
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn check(&self, what: &str, classes: usize) -> Result<(), ModelError> {
        let n = self.len();
        let bad = |why: String| ModelError::Data(format!("{what}: {why}"));
        if self.vertex_count == 0 {
            return Err(bad("zero vertices per example".into()));
        }
        if self.vertices.len() != n * self.vertex_count * 3
            || self.class.len() != self.contact.len()
        {
            return Err(bad(format!(
                "array sizes disagree: {} coordinates, {} contacts, {} classes for {} vertices",
                self.vertices.len(),
                self.contact.len(),
                self.class.len(),
                self.vertex_count
            )));
        }
        if let Some(i) = self.vertices.iter().position(|v| !v.is_finite()) {
            return Err(bad(format!(
                "example {} has a non-finite coordinate",
                i / (3 * self.vertex_count)
            )));
        }
        if let Some(i) = self.class.iter().position(|&c| usize::from(c) >= classes) {
            return Err(bad(format!(
                "example {} has class {} (>= {classes})",
                i / self.vertex_count,
                self.class[i]
            )));
        }
        Ok(())
    }

    /// The tensors for the examples `idx`: the encoder input `[b, v, 3 + 1 + classes]`, the
    /// contact target `[b, v]` and the one-hot classes `[b, v, classes]`.
    pub fn batch(
        &self,
        idx: &[usize],
        classes: usize,
        device: &Device,
    ) -> (Tensor<3>, Tensor<2>, Tensor<3>) {
        let v = self.vertex_count;
        let b = idx.len();
        let ch = 4 + classes;
        let mut input = vec![0f32; b * v * ch];
        let mut contact = vec![0f32; b * v];
        let mut one_hot = vec![0f32; b * v * classes];
        for (k, &i) in idx.iter().enumerate() {
            for j in 0..v {
                let row = (k * v + j) * ch;
                let src = (i * v + j) * 3;
                input[row..row + 3].copy_from_slice(&self.vertices[src..src + 3]);
                let c = f32::from(self.contact[i * v + j].min(1));
                input[row + 3] = c;
                contact[k * v + j] = c;
                let class = usize::from(self.class[i * v + j]);
                input[row + 4 + class] = 1.0;
                one_hot[(k * v + j) * classes + class] = 1.0;
            }
        }
        (
            Tensor::from_data(TensorData::new(input, [b, v, ch]), device),
            Tensor::from_data(TensorData::new(contact, [b, v]), device),
            Tensor::from_data(TensorData::new(one_hot, [b, v, classes]), device),
        )
    }

    /// The canonical vertices of examples `idx` as a tensor `[b, v, 3]`.
    pub fn xyz(&self, idx: &[usize], device: &Device) -> Tensor<3> {
        let v = self.vertex_count;
        let mut out = Vec::with_capacity(idx.len() * v * 3);
        for &i in idx {
            out.extend_from_slice(&self.vertices[i * v * 3..(i + 1) * v * 3]);
        }
        Tensor::from_data(TensorData::new(out, [idx.len(), v, 3]), device)
    }
}

/// Training settings (REFERENCE.md §2: Adam 1e-3, batch 64, KL weight 0.1 with semantics).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TrainSettings {
    /// Epochs to train (in total, counting those a resumed run already did).
    pub epochs: usize,
    /// Examples per batch.
    pub batch_size: usize,
    /// Adam's learning rate.
    pub learning_rate: f64,
    /// Weight of the KL term.
    pub kl_weight: f32,
    /// Free bits: nats per latent dimension below which the KL term costs nothing (0: the
    /// reference's plain KL). See [`super::cvae::LossTerms::total_with_free_bits`].
    #[serde(default)]
    pub kl_free_bits: f32,
    /// Epochs over which the KL weight ramps up linearly from 0 to `kl_weight` (0: no ramp,
    /// the reference's constant weight). See [`TrainSettings::kl_weight_at`].
    #[serde(default)]
    pub kl_anneal_epochs: f32,
    /// Seed of the initial weights, the batch order and the noise.
    pub seed: u64,
}

impl Default for TrainSettings {
    fn default() -> Self {
        Self {
            epochs: 15,
            batch_size: 64,
            learning_rate: 1e-3,
            kl_weight: 0.1,
            kl_free_bits: 0.0,
            kl_anneal_epochs: 0.0,
            seed: 0,
        }
    }
}

impl TrainSettings {
    /// The KL weight after `progress` epochs of training (fractional: batch `b` of `n` in
    /// epoch `e`, from 1, is `e - 1 + b / n`): `kl_weight` scaled by `progress /
    /// kl_anneal_epochs` up to 1, so the decoder learns to use the latent before the KL term
    /// pulls the posterior onto the prior (the annealing of Bowman et al. 2016). Held-out
    /// losses are always reported at the full weight, so epochs compare.
    pub fn kl_weight_at(&self, progress: f64) -> f32 {
        if self.kl_anneal_epochs <= 0.0 {
            return self.kl_weight;
        }
        let ramp = (progress / f64::from(self.kl_anneal_epochs)).clamp(0.0, 1.0);
        (f64::from(self.kl_weight) * ramp) as f32
    }
}

/// What the loop reports as it goes.
#[derive(Debug, Clone, Copy)]
pub enum TrainEvent<'a> {
    /// A batch finished.
    Batch {
        /// Epoch, from 1.
        epoch: usize,
        /// Batch index in the epoch, from 1.
        batch: usize,
        /// Batches per epoch.
        batches: usize,
        /// The batch's total loss.
        loss: f32,
    },
    /// An epoch finished (its checkpoint is written).
    Epoch(&'a EpochLosses),
}

/// Where a training run keeps its files: `model.bpk` + `model.json` (the result), `losses.csv`,
/// and `checkpoint/` (weights, optimiser state, progress) for resuming.
#[derive(Debug, Clone)]
pub struct RunDir {
    /// The output directory.
    pub dir: PathBuf,
}

impl RunDir {
    /// The final weights.
    pub fn weights(&self) -> PathBuf {
        self.dir.join("model.bpk")
    }
    /// The per-epoch losses.
    pub fn losses_csv(&self) -> PathBuf {
        self.dir.join("losses.csv")
    }
    /// The loss plot.
    pub fn losses_png(&self) -> PathBuf {
        self.dir.join("losses.png")
    }
    fn checkpoint(&self) -> PathBuf {
        self.dir.join("checkpoint")
    }
    fn ck_weights(&self) -> PathBuf {
        self.checkpoint().join("model.bpk")
    }
    fn ck_optim(&self) -> PathBuf {
        self.checkpoint().join("optim.bpk")
    }
    fn ck_state(&self) -> PathBuf {
        self.checkpoint().join("state.json")
    }
}

#[derive(Debug, Serialize, Deserialize)]
struct CheckpointState {
    settings: TrainSettings,
    losses: Vec<EpochLosses>,
}

/// A training job.
pub struct Training<'a> {
    /// The architecture (used when starting fresh; a resumed run uses the checkpoint's).
    pub header: ModelHeader,
    /// The mesh the model runs on.
    pub mesh: &'a MeshLevels,
    /// Training examples.
    pub train: Examples<'a>,
    /// Held-out examples (may be empty).
    pub valid: Examples<'a>,
    /// Settings.
    pub settings: TrainSettings,
    /// Output directory.
    pub run: RunDir,
    /// Continue from `run`'s checkpoint if there is one.
    pub resume: bool,
    /// Start (when not resuming) from these weights rather than fresh ones, with a fresh
    /// optimiser: a model trained before, trained further on new data. Its architecture must
    /// be `header`'s.
    pub init: Option<PathBuf>,
}

impl Training<'_> {
    /// Runs the loop on `device` (which gets autodiff). `on_event` returns `false` to stop after
    /// the current batch (the last finished epoch's checkpoint stays). Returns every epoch's
    /// losses, those of a resumed run's earlier epochs included.
    pub fn run(
        &self,
        device: &Device,
        on_event: &mut dyn FnMut(TrainEvent<'_>) -> bool,
    ) -> Result<Vec<EpochLosses>, ModelError> {
        let config = &self.header.config;
        let classes = config.classes;
        self.train.check("training set", classes)?;
        self.valid.check("held-out set", classes)?;
        for ex in [&self.train, &self.valid] {
            if !ex.is_empty() && ex.vertex_count != config.vertices[0] {
                return Err(ModelError::Data(format!(
                    "examples have {} vertices, the model level has {}",
                    ex.vertex_count, config.vertices[0]
                )));
            }
        }
        if self.train.is_empty() {
            return Err(ModelError::Data("the training set is empty".into()));
        }
        let s = &self.settings;
        if s.batch_size == 0
            || s.learning_rate.is_nan()
            || s.learning_rate <= 0.0
            || !s.kl_weight.is_finite()
            || !s.kl_free_bits.is_finite()
            || s.kl_free_bits < 0.0
            || !s.kl_anneal_epochs.is_finite()
            || s.kl_anneal_epochs < 0.0
        {
            return Err(ModelError::Data(format!("unusable settings {s:?}")));
        }
        let device = device.clone().autodiff();
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |e| ModelError::Io { path, source: e }
        };
        std::fs::create_dir_all(self.run.checkpoint()).map_err(io(&self.run.checkpoint()))?;

        let (mut model, mut optim, mut losses) = if self.resume && self.run.ck_state().exists() {
            self.load_checkpoint(&device)?
        } else {
            device.seed(s.seed);
            let model = match &self.init {
                Some(w) => {
                    let (model, header) =
                        store::load(w, &self.header.topology, &config.vertices, &device)?;
                    if header.config != *config {
                        return Err(ModelError::File {
                            path: w.clone(),
                            why: "its architecture differs from this run's".into(),
                        });
                    }
                    model
                }
                None => config.init(&device),
            };
            (model, AdamConfig::new().init(), Vec::new())
        };

        let n = self.train.len();
        let batches = n.div_ceil(s.batch_size);
        for epoch in losses.len() + 1..=s.epochs {
            let start = Instant::now();
            let mut rng = rand::rngs::StdRng::seed_from_u64(substream(s.seed, epoch as u64));
            let mut order: Vec<usize> = (0..n).collect();
            order.shuffle(&mut rng);
            let mut sums = [0f64; 4];
            for (b, idx) in order.chunks(s.batch_size).enumerate() {
                let (input, contact, one_hot) = self.train.batch(idx, classes, &device);
                let eps = normal(&mut rng, idx.len(), config.z_dim, &device);
                let (decoded, mu, logvar) = model.forward(input, eps, self.mesh);
                let terms = loss(&decoded, contact, one_hot, mu, logvar);
                let progress = (epoch - 1) as f64 + b as f64 / batches as f64;
                let total = terms.total_with_free_bits(s.kl_weight_at(progress), s.kl_free_bits);
                let values =
                    [scalar(&total), scalar(&terms.bce), scalar(&terms.ce), scalar(&terms.kl)];
                if values.iter().any(|v| !v.is_finite()) {
                    return Err(ModelError::NanLoss {
                        epoch,
                        batch: b + 1,
                        checkpoint: self.run.ck_weights(),
                    });
                }
                for (acc, v) in sums.iter_mut().zip(values) {
                    *acc += f64::from(v);
                }
                let grads = GradientsParams::from_grads(total.backward(), &model);
                model = optim.step(s.learning_rate, model, grads);
                let go =
                    on_event(TrainEvent::Batch { epoch, batch: b + 1, batches, loss: values[0] });
                if !go {
                    return Ok(losses);
                }
            }
            let train = sums.map(|v| (v / batches as f64) as f32);
            let valid = evaluate_loss(&model.valid(), self.mesh, &self.valid, s, classes, epoch);
            let seconds = start.elapsed().as_secs_f32();
            let e = EpochLosses {
                epoch,
                train,
                valid,
                seconds,
                examples_per_second: n as f32 / seconds.max(1e-6),
            };
            losses.push(e);
            self.save_checkpoint(&model, &optim, &losses)?;
            self.save_result(&model, &losses)?;
            if !on_event(TrainEvent::Epoch(&e)) {
                break;
            }
        }
        Ok(losses)
    }

    fn save_checkpoint(
        &self,
        model: &Cvae,
        optim: &ModuleOptimizer,
        losses: &[EpochLosses],
    ) -> Result<(), ModelError> {
        store::save(model, &self.header, &self.run.ck_weights())?;
        let bytes = optim
            .into_bytes()
            .map_err(|e| ModelError::File { path: self.run.ck_optim(), why: e.to_string() })?;
        crate::atomic::write_atomic(&self.run.ck_optim(), &bytes).map_err(ModelError::from)?;
        let state = CheckpointState { settings: self.settings.clone(), losses: losses.to_vec() };
        let json = serde_json::to_string_pretty(&state).expect("state serialises");
        crate::atomic::write_atomic(&self.run.ck_state(), json.as_bytes()).map_err(ModelError::from)
    }

    fn load_checkpoint(
        &self,
        device: &Device,
    ) -> Result<(Cvae, ModuleOptimizer, Vec<EpochLosses>), ModelError> {
        let sp = self.run.ck_state();
        let text = std::fs::read_to_string(&sp)
            .map_err(|e| ModelError::Io { path: sp.clone(), source: e })?;
        let state: CheckpointState = serde_json::from_str(&text)
            .map_err(|e| ModelError::File { path: sp.clone(), why: e.to_string() })?;
        let wp = self.run.ck_weights();
        let (model, header) =
            store::load(&wp, &self.header.topology, &self.header.config.vertices, device)?;
        if header.config != self.header.config {
            return Err(ModelError::File {
                path: wp,
                why: "the checkpoint's architecture differs from this run's".into(),
            });
        }
        let op = self.run.ck_optim();
        let bytes =
            std::fs::read(&op).map_err(|e| ModelError::Io { path: op.clone(), source: e })?;
        let optim = AdamConfig::new()
            .init()
            .from_bytes(burn::tensor::Bytes::from_bytes_vec(bytes))
            .map_err(|e| ModelError::File { path: op, why: e.to_string() })?;
        Ok((model, optim, state.losses))
    }

    fn save_result(&self, model: &Cvae, losses: &[EpochLosses]) -> Result<(), ModelError> {
        let mut header = self.header.clone();
        header.training = serde_json::json!({
            "settings": self.settings,
            "examples": { "train": self.train.len(), "held_out": self.valid.len() },
            "epochs_done": losses.len(),
            "last": losses.last(),
        });
        store::save(model, &header, &self.run.weights())?;
        write_losses_csv(&self.run.losses_csv(), losses)?;
        super::plot::plot_losses(&self.run.losses_png(), losses)
    }
}

/// Mean held-out losses (NaN when there are none), with seeded noise per epoch.
pub fn evaluate_loss(
    model: &Cvae,
    mesh: &MeshLevels,
    examples: &Examples<'_>,
    s: &TrainSettings,
    classes: usize,
    epoch: usize,
) -> [f32; 4] {
    if examples.is_empty() {
        return [f32::NAN; 4];
    }
    let device = model.devices()[0].clone();
    let mut rng = rand::rngs::StdRng::seed_from_u64(substream(s.seed ^ 0x5eed, epoch as u64));
    let mut sums = [0f64; 4];
    let n = examples.len();
    let idx: Vec<usize> = (0..n).collect();
    for chunk in idx.chunks(s.batch_size.max(1)) {
        let (input, contact, one_hot) = examples.batch(chunk, classes, &device);
        let eps = normal(&mut rng, chunk.len(), model.z_dim(), &device);
        let (decoded, mu, logvar) = model.forward(input, eps, mesh);
        let t = loss(&decoded, contact, one_hot, mu, logvar);
        let w = chunk.len() as f64;
        for (acc, v) in sums.iter_mut().zip([
            scalar(&t.total_with_free_bits(s.kl_weight, s.kl_free_bits)),
            scalar(&t.bce),
            scalar(&t.ce),
            scalar(&t.kl),
        ]) {
            *acc += f64::from(v) * w;
        }
    }
    sums.map(|v| (v / n as f64) as f32)
}

fn scalar(t: &Tensor<1>) -> f32 {
    t.clone().into_scalar::<f32>()
}

/// Standard normal noise `[rows, cols]` from a seeded generator.
pub fn normal(rng: &mut impl Rng, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    let v: Vec<f32> = (0..rows * cols).map(|_| rng.sample(StandardNormal)).collect();
    Tensor::from_data(TensorData::new(v, [rows, cols]), device)
}

fn write_losses_csv(path: &Path, losses: &[EpochLosses]) -> Result<(), ModelError> {
    let mut s = String::from(
        "epoch,train_total,train_bce,train_ce,train_kl,valid_total,valid_bce,valid_ce,valid_kl,seconds,examples_per_second\n",
    );
    for e in losses {
        let [a, b, c, d] = e.train;
        let [f, g, h, i] = e.valid;
        s.push_str(&format!(
            "{},{a},{b},{c},{d},{f},{g},{h},{i},{:.2},{:.1}\n",
            e.epoch, e.seconds, e.examples_per_second
        ));
    }
    crate::atomic::write_atomic(path, s.as_bytes()).map_err(ModelError::from)
}

/// The architecture's default config for a hierarchy's three model levels.
pub fn default_config(vertices: [usize; 3]) -> CvaeConfig {
    CvaeConfig::new(vertices.to_vec())
}
