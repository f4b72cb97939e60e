//! The POSA cVAE (REFERENCE.md §2): a spiral-convolution encoder of the body with its feature
//! map into a 256-d latent, and a decoder from the body and a latent to a feature map.

use super::spiral::{SpiralConv, Spirals, VertexGroupNorm, xavier_linear};
use burn::nn::{LayerNorm, LayerNormConfig, Linear};
use burn::prelude::*;
use burn::tensor::activation::{log_softmax, relu, sigmoid};

/// The architecture's sizes. `vertices` are the vertex counts of the three levels the model
/// sees (the model level, ~858 on the default body, and the two below it).
#[derive(Config, Debug, PartialEq)]
pub struct CvaeConfig {
    /// Vertex counts of the model level and the two coarser levels.
    pub vertices: Vec<usize>,
    /// Channels of every spiral convolution.
    #[config(default = 64)]
    pub channels: usize,
    /// Width of the encoder's dense layer.
    #[config(default = 512)]
    pub hidden: usize,
    /// Latent size.
    #[config(default = 256)]
    pub z_dim: usize,
    /// Semantic classes (MPCAT40 with void and unlabeled).
    #[config(default = 42)]
    pub classes: usize,
    /// Groups of every group norm.
    #[config(default = 8)]
    pub groups: usize,
}

/// The mesh data the model runs on: spirals of its three levels and the vertex selections
/// between them (down-sampling is a selection).
#[derive(Debug, Clone)]
pub struct MeshLevels {
    /// Spirals of the model level and the two coarser ones.
    pub spirals: [Spirals; 3],
    /// Level 1's vertices as indices into level 0, level 2's into level 1.
    pub down: [Tensor<1, Int>; 2],
}

impl MeshLevels {
    /// Uploads the model's mesh data; `down[k]` holds level `k + 1`'s vertices as indices into
    /// level `k`.
    pub fn new(
        spirals: [&[[u32; super::spiral::SPIRAL_LEN]]; 3],
        down: [&[u32]; 2],
        device: &Device,
    ) -> Self {
        let idx = |d: &[u32]| {
            let v: Vec<i64> = d.iter().map(|&i| i64::from(i)).collect();
            let n = v.len();
            Tensor::from_data(TensorData::new(v, [n]), device)
        };
        Self {
            spirals: spirals.map(|s| Spirals::new(s, device)),
            down: [idx(down[0]), idx(down[1])],
        }
    }

    /// The vertex counts of the three levels.
    pub fn vertex_counts(&self) -> Vec<usize> {
        self.spirals.iter().map(|s| s.vertices).collect()
    }
}

/// The cVAE.
#[derive(Module, Debug)]
pub struct Cvae {
    pub(super) enc_conv: Vec<SpiralConv>,
    pub(super) enc_norm: Vec<VertexGroupNorm>,
    pub(super) enc_fc: Linear,
    pub(super) enc_fc_norm: LayerNorm,
    pub(super) mu: Linear,
    pub(super) logvar: Linear,
    pub(super) dec_in: Linear,
    pub(super) dec_in_norm: VertexGroupNorm,
    pub(super) dec_mid: Linear,
    pub(super) dec_mid_norm: VertexGroupNorm,
    pub(super) dec_conv: Vec<SpiralConv>,
    pub(super) dec_norm: Vec<VertexGroupNorm>,
    pub(super) dec_out: SpiralConv,
    pub(super) z_dim: usize,
}

impl CvaeConfig {
    /// The per-vertex input channels of the encoder: xyz, contact, one-hot class.
    pub fn input_channels(&self) -> usize {
        3 + 1 + self.classes
    }

    /// Builds the model with Xavier-initialised weights (seed the device first to make it
    /// reproducible).
    pub fn init(&self, device: &Device) -> Cvae {
        let c = self.channels;
        let g = self.groups;
        let coarse = self.vertices.get(2).copied().unwrap_or(1);
        let dec_hidden = 2 * c;
        Cvae {
            enc_conv: vec![
                SpiralConv::new(self.input_channels(), c, device),
                SpiralConv::new(c, c, device),
                SpiralConv::new(c, c, device),
                SpiralConv::new(c, c, device),
            ],
            enc_norm: (0..4).map(|_| VertexGroupNorm::new(g, c, device)).collect(),
            enc_fc: xavier_linear(coarse * c, self.hidden, device),
            enc_fc_norm: LayerNormConfig::new(self.hidden).init(device),
            mu: xavier_linear(self.hidden, self.z_dim, device),
            logvar: xavier_linear(self.hidden, self.z_dim, device),
            dec_in: xavier_linear(3 + self.z_dim, dec_hidden, device),
            dec_in_norm: VertexGroupNorm::new(g, dec_hidden, device),
            dec_mid: xavier_linear(dec_hidden, c, device),
            dec_mid_norm: VertexGroupNorm::new(g, c, device),
            dec_conv: (0..3).map(|_| SpiralConv::new(c, c, device)).collect(),
            dec_norm: (0..3).map(|_| VertexGroupNorm::new(g, c, device)).collect(),
            dec_out: SpiralConv::new(c, 1 + self.classes, device),
            z_dim: self.z_dim,
        }
    }
}

/// What the model predicts for a batch.
#[derive(Debug, Clone)]
pub struct Decoded {
    /// Contact logits, `[batch, vertices]`.
    pub contact_logits: Tensor<2>,
    /// Class logits, `[batch, vertices, classes]`.
    pub class_logits: Tensor<3>,
}

impl Decoded {
    /// Contact probabilities, `[batch, vertices]`.
    pub fn contact_probability(&self) -> Tensor<2> {
        sigmoid(self.contact_logits.clone())
    }
}

impl Cvae {
    /// The latent size.
    pub fn z_dim(&self) -> usize {
        self.z_dim
    }

    /// Encodes bodies with their feature maps.
    ///
    /// # Shapes
    /// - input: `[batch, vertices, 3 + 1 + classes]` (xyz, contact, one-hot class)
    /// - output: `(mu, logvar)`, each `[batch, z_dim]`
    pub fn encode(&self, input: Tensor<3>, mesh: &MeshLevels) -> (Tensor<2>, Tensor<2>) {
        let block = |x: Tensor<3>, k: usize, level: usize| {
            relu(self.enc_norm[k].forward(self.enc_conv[k].forward(x, &mesh.spirals[level])))
        };
        let x = block(input, 0, 0);
        let x = block(x, 1, 0);
        let x = x.select(1, mesh.down[0].clone());
        let x = block(x, 2, 1);
        let x = x.select(1, mesh.down[1].clone());
        let x = block(x, 3, 2);
        let [batch, vertices, channels] = x.dims();
        let h = relu(
            self.enc_fc_norm.forward(self.enc_fc.forward(x.reshape([batch, vertices * channels]))),
        );
        (self.mu.forward(h.clone()), self.logvar.forward(h))
    }

    /// Decodes a feature map for bodies and latents.
    ///
    /// # Shapes
    /// - xyz: `[batch, vertices, 3]` (canonical frame)
    /// - z: `[batch, z_dim]`
    /// - output: contact logits `[batch, vertices]`, class logits `[batch, vertices, classes]`
    pub fn decode(&self, xyz: Tensor<3>, z: Tensor<2>, mesh: &MeshLevels) -> Decoded {
        let [batch, vertices, _] = xyz.dims();
        // Linear(259 -> 128) on [xyz, z] per vertex, computed as xyz W_xyz + z W_z: z is the
        // same at every vertex, so its product is taken once per body (identical result).
        let w = self.dec_in.weight.val();
        let [_, hidden] = w.dims();
        let w_xyz = w.clone().slice([0..3, 0..hidden]);
        let w_z = w.slice([3..3 + self.z_dim, 0..hidden]);
        let mut zh = z.matmul(w_z);
        if let Some(b) = &self.dec_in.bias {
            zh = zh + b.val().reshape([1, hidden]);
        }
        let x = xyz.matmul(w_xyz.unsqueeze_dim(0)) + zh.unsqueeze_dim(1);
        let x = relu(self.dec_in_norm.forward(x));
        let x = relu(self.dec_mid_norm.forward(self.dec_mid.forward(x)));
        let mut x = x;
        for (conv, norm) in self.dec_conv.iter().zip(&self.dec_norm) {
            x = relu(norm.forward(conv.forward(x, &mesh.spirals[0])));
        }
        let out = self.dec_out.forward(x, &mesh.spirals[0]);
        let [_, _, channels] = out.dims();
        let contact_logits =
            out.clone().slice([0..batch, 0..vertices, 0..1]).reshape([batch, vertices]);
        let class_logits = out.slice([0..batch, 0..vertices, 1..channels]);
        Decoded { contact_logits, class_logits }
    }

    /// The full pass for training: encode, reparameterise with the given standard normal
    /// noise `eps`, decode.
    ///
    /// # Shapes
    /// - input: `[batch, vertices, 3 + 1 + classes]`; eps: `[batch, z_dim]`
    /// - output: the decoded map, mu and logvar `[batch, z_dim]`
    pub fn forward(
        &self,
        input: Tensor<3>,
        eps: Tensor<2>,
        mesh: &MeshLevels,
    ) -> (Decoded, Tensor<2>, Tensor<2>) {
        let [batch, vertices, _] = input.dims();
        let xyz = input.clone().slice([0..batch, 0..vertices, 0..3]);
        let (mu, logvar) = self.encode(input, mesh);
        let z = mu.clone() + (logvar.clone() * 0.5).exp() * eps;
        (self.decode(xyz, z, mesh), mu, logvar)
    }
}

/// The three terms of the training loss, each a scalar tensor.
#[derive(Debug, Clone)]
pub struct LossTerms {
    /// Binary cross-entropy of contact, mean over vertices.
    pub bce: Tensor<1>,
    /// Cross-entropy of the classes, mean over vertices.
    pub ce: Tensor<1>,
    /// KL divergence to N(0, I), summed over the latent and averaged over the batch.
    pub kl: Tensor<1>,
    /// The same per latent dimension, `[z_dim]` (averaged over the batch).
    pub kl_per_dim: Tensor<1>,
}

impl LossTerms {
    /// The loss of REFERENCE.md §2: `bce + ce + kl_weight * kl`.
    pub fn total(&self, kl_weight: f32) -> Tensor<1> {
        self.bce.clone() + self.ce.clone() + self.kl.clone() * kl_weight
    }

    /// The loss with "free bits" (Kingma et al. 2016): each latent dimension's KL counts as at
    /// least `free_bits` nats, so that below it nothing pulls the posterior to the prior and
    /// the latent can carry what the maps need (a guard against the KL collapse). With
    /// `free_bits` 0 this is [`LossTerms::total`].
    pub fn total_with_free_bits(&self, kl_weight: f32, free_bits: f32) -> Tensor<1> {
        if free_bits <= 0.0 {
            return self.total(kl_weight);
        }
        let kl = self.kl_per_dim.clone().clamp_min(free_bits).sum().reshape([1]);
        self.bce.clone() + self.ce.clone() + kl * kl_weight
    }
}

/// The loss terms for a batch.
///
/// # Shapes
/// - contact: `[batch, vertices]` (0 or 1); one_hot: `[batch, vertices, classes]`
/// - mu, logvar: `[batch, z_dim]`
pub fn loss(
    decoded: &Decoded,
    contact: Tensor<2>,
    one_hot: Tensor<3>,
    mu: Tensor<2>,
    logvar: Tensor<2>,
) -> LossTerms {
    let [batch, _] = mu.dims();
    let x = decoded.contact_logits.clone();
    // BCE from logits, stable: max(x, 0) - x t + log(1 + exp(-|x|))
    let bce = (x.clone().clamp_min(0.0) - x.clone() * contact + x.abs().neg().exp().log1p())
        .mean()
        .reshape([1]);
    let log_p = log_softmax(decoded.class_logits.clone(), 2);
    let ce = (log_p * one_hot).sum_dim(2).mean().neg().reshape([1]);
    let [_, z_dim] = logvar.dims();
    let terms = logvar.clone() + 1.0 - mu.square() - logvar.exp();
    // the total as the reference sums it (one sum over everything), the per-dimension sums
    // for free bits beside it
    let kl = (terms.clone().sum() * (-0.5 / batch as f64)).reshape([1]);
    let kl_per_dim = (terms.sum_dim(0) * (-0.5 / batch as f64)).reshape([z_dim]);
    LossTerms { bce, ce, kl, kl_per_dim }
}
