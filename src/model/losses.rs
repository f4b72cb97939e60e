//! The mean losses of a training epoch, which the training loop writes and the loss plot draws.

use serde::{Deserialize, Serialize};

/// The mean losses of one epoch.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct EpochLosses {
    /// The epoch, from 1.
    pub epoch: usize,
    /// Training loss (total, BCE, CE, KL), means over batches.
    pub train: [f32; 4],
    /// Held-out loss, same terms (NaN when there is no held-out set; `null` in JSON).
    #[serde(deserialize_with = "nan_for_null")]
    pub valid: [f32; 4],
    /// Wall time of the epoch (s).
    pub seconds: f32,
    /// Training examples per second.
    pub examples_per_second: f32,
}

/// JSON has no NaN: serde_json writes `null`, which reads back as NaN here.
fn nan_for_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f32; 4], D::Error> {
    let v: [Option<f32>; 4] = Deserialize::deserialize(d)?;
    Ok(v.map(|x| x.unwrap_or(f32::NAN)))
}
