//! Spiral convolution (REFERENCE.md §2) and the per-vertex group norm the cVAE uses.
//!
//! Features are laid out vertex-major, `[batch, vertices, channels]`, so that gathering a
//! spiral is one `select` along the vertex axis and the convolution is one `Linear` on the
//! last axis.

use burn::module::Param;
use burn::nn::{Initializer, Linear};
use burn::prelude::*;

pub use crate::mesh::spiral::SPIRAL_LEN;

/// A Linear layer initialised like the reference: Xavier-uniform weights, zero bias.
pub fn xavier_linear(d_input: usize, d_output: usize, device: &Device) -> Linear {
    let weight = Initializer::XavierUniform { gain: 1.0 }.init_with(
        [d_input, d_output],
        Some(d_input),
        Some(d_output),
        device,
    );
    Linear { weight, bias: Some(Param::from_tensor(Tensor::zeros([d_output], device))) }
}

/// One mesh level's spirals as a flat index tensor, `[vertices * SPIRAL_LEN]`.
#[derive(Debug, Clone)]
pub struct Spirals {
    /// The flattened spiral indices.
    pub indices: Tensor<1, Int>,
    /// The level's vertex count.
    pub vertices: usize,
}

impl Spirals {
    /// Uploads one level's spirals.
    pub fn new(spirals: &[[u32; SPIRAL_LEN]], device: &Device) -> Self {
        let flat: Vec<i64> = spirals.iter().flatten().map(|&i| i64::from(i)).collect();
        let n = flat.len();
        Self {
            indices: Tensor::from_data(TensorData::new(flat, [n]), device),
            vertices: spirals.len(),
        }
    }
}

/// A spiral convolution: for each vertex, the features of its spiral concatenated
/// neighbour-major, then one Linear(`SPIRAL_LEN * in -> out`).
#[derive(Module, Debug)]
pub struct SpiralConv {
    /// The shared linear map.
    pub linear: Linear,
}

impl SpiralConv {
    /// A convolution from `d_input` to `d_output` channels.
    pub fn new(d_input: usize, d_output: usize, device: &Device) -> Self {
        Self { linear: xavier_linear(SPIRAL_LEN * d_input, d_output, device) }
    }

    /// # Shapes
    /// - input: `[batch, vertices, d_input]`
    /// - output: `[batch, vertices, d_output]`
    pub fn forward(&self, x: Tensor<3>, spirals: &Spirals) -> Tensor<3> {
        let [batch, vertices, channels] = x.dims();
        debug_assert_eq!(vertices, spirals.vertices);
        // One row gather over the flattened batch ([b * v, c], rows of c floats) is about three
        // times faster in burn-flex, forward and backward, than a select along the vertex axis.
        let device = x.device();
        let offsets = Tensor::<1, Int>::arange(0..batch as i64, &device) * vertices as i64;
        let rows = offsets.reshape([batch, 1])
            + spirals.indices.clone().reshape([1, vertices * SPIRAL_LEN]);
        let gathered = x
            .reshape([batch * vertices, channels])
            .select(0, rows.reshape([batch * vertices * SPIRAL_LEN]));
        self.linear.forward(gathered.reshape([batch, vertices, SPIRAL_LEN * channels]))
    }
}

/// Group normalisation over channel groups and all vertices (GroupNorm(8) of the reference,
/// for the vertex-major layout), with a learned scale and shift per channel.
#[derive(Module, Debug)]
pub struct VertexGroupNorm {
    /// Per-channel scale.
    pub gamma: Param<Tensor<1>>,
    /// Per-channel shift.
    pub beta: Param<Tensor<1>>,
    /// Number of channel groups.
    pub groups: usize,
}

impl VertexGroupNorm {
    /// A norm over `channels` channels in `groups` groups.
    pub fn new(groups: usize, channels: usize, device: &Device) -> Self {
        assert!(
            groups > 0 && channels.is_multiple_of(groups),
            "{channels} channels in {groups} groups"
        );
        Self {
            gamma: Param::from_tensor(Tensor::ones([channels], device)),
            beta: Param::from_tensor(Tensor::zeros([channels], device)),
            groups,
        }
    }

    /// # Shapes
    /// - input and output: `[batch, vertices, channels]`
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let [batch, vertices, channels] = x.dims();
        let g = self.groups;
        let grouped = x.reshape([batch, vertices, g, channels / g]);
        let mean = grouped.clone().mean_dims(&[1, 3]);
        let centred = grouped - mean;
        let var = centred.clone().square().mean_dims(&[1, 3]);
        let normed = (centred / (var + 1e-5).sqrt()).reshape([batch, vertices, channels]);
        normed * self.gamma.val().reshape([1, 1, channels])
            + self.beta.val().reshape([1, 1, channels])
    }
}
