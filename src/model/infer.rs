//! The cVAE's decoder for inference: the same computation as [`Cvae::decode`], with the
//! weights, biases, norms and the model level's spirals pulled out of the module once.
//!
//! Only the five large matrix products run as burn matmuls, with the shapes `decode` gives
//! them; everything between them (the first layer's xyz and z parts, the biases, the group
//! norms, the ReLUs, the spiral gathers) is one plain pass each over a buffer that is reused.
//! No autodiff graph and no intermediate tensors: batch 1 spends its time in the products.

use super::cvae::{Cvae, Decoded, MeshLevels};
use super::spiral::{SPIRAL_LEN, VertexGroupNorm};
use burn::nn::Linear;
use burn::prelude::*;

/// A group norm's learned parameters as plain vectors.
#[derive(Debug, Clone)]
struct Norm {
    gamma: Vec<f32>,
    beta: Vec<f32>,
    groups: usize,
}

/// A Linear layer's weight (`[in, out]`, a tensor for the matmul) and bias.
#[derive(Debug, Clone)]
struct Dense {
    weight: Tensor<2>,
    bias: Vec<f32>,
}

/// The decoder of a [`Cvae`] ready for inference (see the module docs).
#[derive(Debug, Clone)]
pub struct Decoder {
    w_xyz: Tensor<2>,
    w_z: Tensor<2>,
    b_in: Tensor<1>,
    in_norm: Norm,
    mid: Dense,
    mid_norm: Norm,
    conv: Vec<Dense>,
    conv_norm: Vec<Norm>,
    out: Dense,
    spirals: Vec<u32>,
    vertices: usize,
    z_dim: usize,
    hidden: usize,
    device: Device,
}

/// Decoded maps as plain vectors.
#[derive(Debug, Clone)]
pub struct DecodedRaw {
    /// Contact logit and class logits per vertex, `[batch, vertices, 1 + classes]`.
    pub logits: Vec<f32>,
    /// The batch size.
    pub batch: usize,
    /// The vertex count.
    pub vertices: usize,
    /// `1 + classes`.
    pub channels: usize,
}

impl DecodedRaw {
    /// Contact probabilities, `[batch * vertices]` (the sigmoid of the contact logits).
    pub fn contact_probability(&self) -> Vec<f32> {
        self.logits.chunks_exact(self.channels).map(|r| 1.0 / (1.0 + (-r[0]).exp())).collect()
    }

    /// As tensors, the shape [`Cvae::decode`] returns.
    pub fn to_decoded(&self, device: &Device) -> Decoded {
        let (b, v, c) = (self.batch, self.vertices, self.channels);
        let out = Tensor::<3>::from_data(TensorData::new(self.logits.clone(), [b, v, c]), device);
        let contact_logits = out.clone().slice([0..b, 0..v, 0..1]).reshape([b, v]);
        let class_logits = out.slice([0..b, 0..v, 1..c]);
        Decoded { contact_logits, class_logits }
    }
}

fn floats(t: Tensor<1>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_into_vec::<f32>().expect("f32 data")
}

fn norm(n: &VertexGroupNorm) -> Norm {
    Norm { gamma: floats(n.gamma.val()), beta: floats(n.beta.val()), groups: n.groups }
}

fn dense(l: &Linear) -> Dense {
    let weight = l.weight.val();
    let out = weight.dims()[1];
    let bias = l.bias.as_ref().map_or_else(|| vec![0.0; out], |b| floats(b.val()));
    Dense { weight, bias }
}

impl Decoder {
    /// Pulls the decoder's parameters out of `model` for the model level of `mesh`.
    pub fn new(model: &Cvae, mesh: &MeshLevels) -> Self {
        let w = model.dec_in.weight.val();
        let [rows, hidden] = w.dims();
        let device = w.device();
        let z_dim = model.z_dim();
        assert_eq!(rows, 3 + z_dim, "the first decoder layer takes xyz and z");
        let spirals: Vec<u32> = mesh.spirals[0]
            .indices
            .clone()
            .into_data()
            .convert::<i64>()
            .try_into_vec::<i64>()
            .expect("i64 indices")
            .into_iter()
            .map(|i| i as u32)
            .collect();
        Self {
            w_xyz: w.clone().slice([0..3, 0..hidden]),
            w_z: w.slice([3..3 + z_dim, 0..hidden]),
            b_in: model
                .dec_in
                .bias
                .as_ref()
                .map_or_else(|| Tensor::zeros([hidden], &device), |b| b.val()),
            in_norm: norm(&model.dec_in_norm),
            mid: dense(&model.dec_mid),
            mid_norm: norm(&model.dec_mid_norm),
            conv: model.dec_conv.iter().map(|c| dense(&c.linear)).collect(),
            conv_norm: model.dec_norm.iter().map(norm).collect(),
            out: dense(&model.dec_out.linear),
            vertices: mesh.spirals[0].vertices,
            spirals,
            z_dim,
            hidden,
            device,
        }
    }

    /// The model level's vertex count.
    pub fn vertices(&self) -> usize {
        self.vertices
    }

    /// Decodes `batch` maps: `xyz` is `[batch, vertices, 3]` (canonical frame) or one body's
    /// `[vertices, 3]` shared by every latent, `z` is `[batch, z_dim]`, both flat.
    pub fn decode(&self, xyz: &[f32], z: &[f32]) -> DecodedRaw {
        let v = self.vertices;
        let h = self.hidden;
        let batch = z.len() / self.z_dim;
        assert_eq!(z.len(), batch * self.z_dim, "z is [batch, z_dim]");
        let shared = xyz.len() == v * 3;
        assert!(shared || xyz.len() == batch * v * 3, "xyz is [batch, vertices, 3]");
        let rows = batch * v;
        // first layer: xyz W_xyz + (z W_z + b), as `Cvae::decode` splits it (the same two
        // small matmuls, so the same sums)
        let zt =
            Tensor::<2>::from_data(TensorData::new(z.to_vec(), [batch, self.z_dim]), &self.device);
        let zh = zt.matmul(self.w_z.clone()) + self.b_in.clone().reshape([1, h]);
        let xyz_rows = if shared { 1 } else { batch };
        let xt =
            Tensor::<3>::from_data(TensorData::new(xyz.to_vec(), [xyz_rows, v, 3]), &self.device);
        let x = xt.matmul(self.w_xyz.clone().unsqueeze_dim(0)) + zh.unsqueeze_dim(1);
        let mut x = x.into_data().try_into_vec::<f32>().expect("f32 data");
        norm_relu(&mut x, batch, h, &self.in_norm, None, &self.device);
        let mut x = self.matmul(x, rows, h, &self.mid);
        let c = self.mid.bias.len();
        norm_relu(&mut x, batch, c, &self.mid_norm, Some(&self.mid.bias), &self.device);
        let mut gathered = vec![0.0f32; rows * SPIRAL_LEN * c];
        for (conv, n) in self.conv.iter().zip(&self.conv_norm) {
            self.gather(&x, c, &mut gathered);
            let (y, back) = self.matmul_keep(gathered, rows, SPIRAL_LEN * c, conv);
            gathered = back;
            x = y;
            norm_relu(&mut x, batch, c, n, Some(&conv.bias), &self.device);
        }
        self.gather(&x, c, &mut gathered);
        let (mut out, _) = self.matmul_keep(gathered, rows, SPIRAL_LEN * c, &self.out);
        let channels = self.out.bias.len();
        for row in out.chunks_exact_mut(channels) {
            for (o, b) in row.iter_mut().zip(&self.out.bias) {
                *o += b;
            }
        }
        DecodedRaw { logits: out, batch, vertices: v, channels }
    }

    /// `x [rows, k] * weight`, without the bias.
    fn matmul(&self, x: Vec<f32>, rows: usize, k: usize, d: &Dense) -> Vec<f32> {
        self.matmul_keep(x, rows, k, d).0
    }

    /// `x [rows, k] * weight` without the bias, and `x`'s buffer back for reuse.
    fn matmul_keep(&self, x: Vec<f32>, rows: usize, k: usize, d: &Dense) -> (Vec<f32>, Vec<f32>) {
        let t = Tensor::<2>::from_data(TensorData::new(x, [rows, k]), &self.device);
        // two halves of the rows on two threads: burn's matmul keeps about one core busy at
        // batch 1; each row's sums are the same whichever rows share its call
        let half = rows / 2;
        let product = |r: std::ops::Range<usize>| {
            t.clone()
                .slice([r, 0..k])
                .matmul(d.weight.clone())
                .into_data()
                .try_into_vec::<f32>()
                .expect("f32 data")
        };
        let (mut y, y2) = rayon::join(|| product(0..half), || product(half..rows));
        y.extend_from_slice(&y2);
        let back = t.into_data().try_into_vec::<f32>().expect("f32 data");
        (y, back)
    }

    /// The spiral gather: row `b * v + i` of `out` is the spiral of vertex `i` of body `b`,
    /// neighbour-major, `SPIRAL_LEN * c` floats.
    fn gather(&self, x: &[f32], c: usize, out: &mut [f32]) {
        use rayon::prelude::*;
        let v = self.vertices;
        let spiral = SPIRAL_LEN * c;
        // a few large chunks of vertices: the second core takes some while the first works
        let per = v.div_ceil(4).max(1);
        out.par_chunks_mut(per * spiral).enumerate().for_each(|(chunk, dst)| {
            let first = chunk * per;
            for (j, d) in dst.chunks_exact_mut(spiral).enumerate() {
                let r = first + j;
                let (b, i) = (r / v, r % v);
                let body = &x[b * v * c..(b + 1) * v * c];
                let ring = &self.spirals[i * SPIRAL_LEN..(i + 1) * SPIRAL_LEN];
                for (d, &s) in d.chunks_exact_mut(c).zip(ring) {
                    d.copy_from_slice(&body[s as usize * c..(s as usize + 1) * c]);
                }
            }
        });
    }
}

/// In place on `[batch, vertices, c]`: add the bias, then the group norm of
/// [`VertexGroupNorm::forward`], then the ReLU, with the same float operations in the same
/// order: per-channel sums over the vertices in vertex order, divided by the vertex count,
/// then burn's own `mean_dim` over each group's channels (on a `[batch, 1, groups, c / groups]`
/// tensor, as `mean_dims(&[1, 3])` does), for the mean and for the variance of the centred
/// values; then `(x - mean) / sqrt(var + 1e-5) * gamma + beta`.
fn norm_relu(
    x: &mut [f32],
    batch: usize,
    c: usize,
    n: &Norm,
    bias: Option<&[f32]>,
    device: &Device,
) {
    let g = n.groups;
    let cg = c / g;
    let per_body = x.len() / batch;
    let vertices = per_body / c;
    let group_means = |sums: Vec<f32>| -> Vec<f32> {
        Tensor::<4>::from_data(TensorData::new(sums, [batch, 1, g, cg]), device)
            .mean_dim(3)
            .into_data()
            .try_into_vec::<f32>()
            .expect("f32 data")
    };
    let mut sums = vec![0.0f32; batch * c];
    for (body, s) in x.chunks_exact_mut(per_body).zip(sums.chunks_exact_mut(c)) {
        for row in body.chunks_exact_mut(c) {
            if let Some(bias) = bias {
                for (v, b) in row.iter_mut().zip(bias) {
                    *v += b;
                }
            }
            for (s, &v) in s.iter_mut().zip(row.iter()) {
                *s += v;
            }
        }
    }
    sums.iter_mut().for_each(|s| *s /= vertices as f32);
    let mean = group_means(sums);
    let mut sums = vec![0.0f32; batch * c];
    let mut mc = vec![0.0f32; c];
    for ((body, s), m) in
        x.chunks_exact_mut(per_body).zip(sums.chunks_exact_mut(c)).zip(mean.chunks_exact(g))
    {
        for (k, &m) in m.iter().enumerate() {
            mc[k * cg..(k + 1) * cg].fill(m);
        }
        for row in body.chunks_exact_mut(c) {
            for ((v, s), &m) in row.iter_mut().zip(s.iter_mut()).zip(&mc) {
                *v -= m;
                *s += *v * *v;
            }
        }
    }
    sums.iter_mut().for_each(|s| *s /= vertices as f32);
    let std: Vec<f32> = group_means(sums).into_iter().map(|v| (v + 1e-5).sqrt()).collect();
    let mut sd = vec![0.0f32; c];
    for (body, st) in x.chunks_exact_mut(per_body).zip(std.chunks_exact(g)) {
        for (k, &s) in st.iter().enumerate() {
            sd[k * cg..(k + 1) * cg].fill(s);
        }
        for row in body.chunks_exact_mut(c) {
            for (((v, &s), &gm), &bt) in row.iter_mut().zip(&sd).zip(&n.gamma).zip(&n.beta) {
                *v = (*v / s * gm + bt).max(0.0);
            }
        }
    }
}
