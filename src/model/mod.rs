//! The POSA cVAE in burn: spiral convolutions on the body hierarchy, training and sampling.
//!
//! - [`spiral`]: the spiral convolution and the per-vertex group norm.
//! - [`cvae`]: the architecture of REFERENCE.md §2, its config and loss.
//! - [`train`]: the training loop (seeded, checkpointed, resumable).
//! - [`store`]: weights files with a header that names the topology they fit.
//! - [`losses`]: the mean losses of an epoch (written by `train`, drawn by `plot`).
//! - [`plot`]: the loss plot.
//! - [`infer`]: the decoder for inference (plain passes around burn's matmuls or AMX tiles).
//! - [`amx`]: matrix products on Intel AMX tiles (bf16 factors, f32 sums).
//! - [`sample`]: [`PosaModel`], sampling feature maps for a posed body.
//! - [`eval`]: held-out scores against two baselines.
//! - [`retarget`]: running a model on a body of another topology (a user's SMPL-X body).

pub mod amx;
pub mod cvae;
pub mod eval;
pub mod infer;
pub mod losses;
pub mod plot;
pub mod retarget;
pub mod sample;
pub mod spiral;
pub mod store;
pub mod train;

pub use cvae::{Cvae, CvaeConfig, Decoded, LossTerms, MeshLevels};
pub use sample::{MODEL_LEVEL, PosaModel, SampledMap};
use std::path::PathBuf;

/// An error of the model: its files, its data or its training.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        source: std::io::Error,
    },
    /// A file is not what it should be.
    #[error("{path}: {why}")]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        why: String,
    },
    /// Training or evaluation data is unusable.
    #[error("{0}")]
    Data(String),
    /// The loss turned NaN or infinite.
    #[error(
        "the loss is not finite at epoch {epoch}, batch {batch}; training stopped, the last good \
         checkpoint is {checkpoint}"
    )]
    NanLoss {
        /// Epoch, from 1.
        epoch: usize,
        /// Batch in the epoch, from 1.
        batch: usize,
        /// The last good checkpoint's weights.
        checkpoint: PathBuf,
    },
}

impl From<crate::atomic::WriteError> for ModelError {
    fn from(e: crate::atomic::WriteError) -> Self {
        ModelError::Io { path: e.path, source: e.source }
    }
}
