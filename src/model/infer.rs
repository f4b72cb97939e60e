//! The cVAE's decoder for inference: the same computation as [`Cvae::decode`], with the
//! weights, biases, norms and the model level's spirals pulled out of the module once.
//!
//! Only the five large matrix products run as burn matmuls, with the shapes `decode` gives
//! them; everything between them (the first layer's xyz and z parts, the biases, the group
//! norms, the ReLUs, the spiral gathers) is one plain pass each over a buffer that is reused.
//! No autodiff graph and no intermediate tensors: batch 1 spends its time in the products.
//!
//! Two [`Precision`]s: `Exact`, the default, runs the products as burn's f32 matmuls with
//! their depth cut into pieces of at most [`DEPTH`] terms, so that every CPU with AVX2 and FMA
//! sums alike; `Bf16`, asked for, on the CPU's AMX tiles ([`super::amx`]: bf16 factors, f32
//! sums, the spiral gathers fused into the products), faster where the CPU has them, with maps
//! that differ from the exact ones by the rounding.

use super::amx::{self, PackedB};
use super::cvae::{Cvae, Decoded, MeshLevels};
use super::spiral::{SPIRAL_LEN, VertexGroupNorm};
use burn::nn::Linear;
use burn::prelude::*;
use rayon::prelude::*;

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
    /// The weight's rows cut along the depth ([`depth_pieces`]), each with its range.
    pieces: Vec<(std::ops::Range<usize>, Tensor<2>)>,
    bias: Vec<f32>,
}

/// The most terms of a product's depth that one matmul sums. gemm cuts a longer depth into
/// blocks sized by the CPU's L1 cache (512 terms on a 32 KiB 8-way L1, 1024 on a 48 KiB 12-way
/// one) and adds the blocks' sums, so a product of depth 576 would round differently on
/// different CPUs. A depth of at most 512 is one block on every CPU: the decoder cuts longer
/// ones itself, as gemm does on the smaller L1, and adds the pieces in order.
const DEPTH: usize = 512;

/// The ranges a depth of `k` is cut into: as few as [`DEPTH`] allows, of equal length (the
/// last one shorter), gemm's own rule.
fn depth_pieces(k: usize) -> Vec<std::ops::Range<usize>> {
    let n = k.div_ceil(DEPTH).max(1);
    let step = k.div_ceil(n).max(1);
    (0..n).map(|i| i * step..((i + 1) * step).min(k)).filter(|r| !r.is_empty()).collect()
}

/// How the decoder's matrix products are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Precision {
    /// burn's f32 matmuls: the maps are bitwise those of [`Cvae::decode`].
    Exact,
    /// AMX tiles: both factors rounded to bf16, sums in f32 (about 7x faster at batch 50;
    /// the maps differ from `Exact` by the rounding, see BENCHMARKS.md). Only where
    /// [`amx::available`].
    Bf16,
}

impl Precision {
    /// The fastest precision this machine runs: `Bf16` where the CPU has AMX, else `Exact`.
    pub fn fastest() -> Self {
        if amx::available() { Precision::Bf16 } else { Precision::Exact }
    }
}

/// The decoder's products packed for the AMX tiles.
#[derive(Debug, Clone)]
struct Tiles {
    mid: PackedB,
    conv: Vec<PackedB>,
    out: PackedB,
}

/// The decoder of a [`Cvae`] ready for inference (see the module docs).
#[derive(Debug, Clone)]
pub struct Decoder {
    w_xyz: Tensor<2>,
    /// `w_xyz` as plain values (`[3, hidden]`), for the tiles path's first layer.
    w_xyz_flat: Vec<f32>,
    w_z: Tensor<2>,
    b_in: Tensor<1>,
    in_norm: Norm,
    mid: Dense,
    mid_norm: Norm,
    conv: Vec<Dense>,
    conv_norm: Vec<Norm>,
    out: Dense,
    /// The products on AMX tiles, where the machine has them.
    tiles: Option<Tiles>,
    precision: Precision,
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
    let pieces = depth_pieces(weight.dims()[0])
        .into_iter()
        .map(|r| (r.clone(), weight.clone().slice([r, 0..out])))
        .collect();
    Dense { weight, pieces, bias }
}

/// A dense layer's weight packed for the tiles.
fn packed(d: &Dense) -> PackedB {
    let [k, n] = d.weight.dims();
    PackedB::new(&floats(d.weight.clone().reshape([k * n])), k, n)
}

impl Decoder {
    /// Pulls the decoder's parameters out of `model` for the model level of `mesh`, at
    /// [`Precision::Exact`] (the tiles are packed where the CPU has them, for
    /// [`Decoder::set_precision`]).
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
        let mid = dense(&model.dec_mid);
        let conv: Vec<Dense> = model.dec_conv.iter().map(|c| dense(&c.linear)).collect();
        let out = dense(&model.dec_out.linear);
        let tiles = amx::available().then(|| Tiles {
            mid: packed(&mid),
            conv: conv.iter().map(packed).collect(),
            out: packed(&out),
        });
        Self {
            w_xyz: w.clone().slice([0..3, 0..hidden]),
            w_xyz_flat: floats(w.clone().slice([0..3, 0..hidden]).reshape([3 * hidden])),
            w_z: w.slice([3..3 + z_dim, 0..hidden]),
            b_in: model
                .dec_in
                .bias
                .as_ref()
                .map_or_else(|| Tensor::zeros([hidden], &device), |b| b.val()),
            in_norm: norm(&model.dec_in_norm),
            mid,
            mid_norm: norm(&model.dec_mid_norm),
            conv,
            conv_norm: model.dec_norm.iter().map(norm).collect(),
            out,
            // exact unless asked: bf16 maps differ from the exact ones, so an AMX CPU would
            // place the same seed elsewhere
            precision: Precision::Exact,
            tiles,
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

    /// The precision the products run at.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// Chooses the precision; `Bf16` falls back to `Exact` where the CPU has no AMX (the
    /// returned value says which runs).
    pub fn set_precision(&mut self, precision: Precision) -> Precision {
        self.precision = if self.tiles.is_some() { precision } else { Precision::Exact };
        self.precision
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
        let tiles = match (self.precision, &self.tiles) {
            (Precision::Bf16, Some(tiles)) => Some(tiles),
            _ => None,
        };
        let xw = if tiles.is_some() {
            // three products a value, by hand: burn's batched matmul with k = 3 takes ~35 ms
            // for 50 bodies (a broadcast weight and 50 tiny products); this path is not
            // bitwise anyway
            let w = &self.w_xyz_flat;
            let mut xw = vec![0.0f32; xyz_rows * v * h];
            xw.par_chunks_mut(h).zip(xyz.par_chunks(3)).for_each(|(row, p)| {
                for (j, o) in row.iter_mut().enumerate() {
                    *o = p[0] * w[j] + p[1] * w[h + j] + p[2] * w[2 * h + j];
                }
            });
            xw
        } else {
            let xt = Tensor::<3>::from_data(
                TensorData::new(xyz.to_vec(), [xyz_rows, v, 3]),
                &self.device,
            );
            let xw = xt.matmul(self.w_xyz.clone().unsqueeze_dim(0));
            xw.into_data().try_into_vec::<f32>().expect("f32 data")
        };
        let zh = zh.into_data().try_into_vec::<f32>().expect("f32 data");
        if let Some(tiles) = tiles {
            return self.decode_tiles(&xw, &zh, batch, tiles);
        }
        // the broadcast sum by hand, body by body in parallel (a + b, so burn's bits)
        let mut x = vec![0.0f32; rows * h];
        x.par_chunks_mut(v * h).enumerate().for_each(|(b, body)| {
            let xw = if shared { &xw[..] } else { &xw[b * v * h..(b + 1) * v * h] };
            let zh = &zh[b * h..(b + 1) * h];
            for (dst, src) in body.chunks_exact_mut(h).zip(xw.chunks_exact(h)) {
                for ((d, &a), &z) in dst.iter_mut().zip(src).zip(zh) {
                    *d = a + z;
                }
            }
        });
        norm_relu(&mut x, batch, h, &self.in_norm, None, &self.device, None);
        let mut x = self.matmul(x, rows, &self.mid);
        let c = self.mid.bias.len();
        norm_relu(&mut x, batch, c, &self.mid_norm, Some(&self.mid.bias), &self.device, None);
        // the spirals gathered straight into one buffer per piece of the products' depth
        let pieces: Vec<std::ops::Range<usize>> =
            self.out.pieces.iter().map(|p| p.0.clone()).collect();
        let mut gathered: Vec<Vec<f32>> =
            pieces.iter().map(|p| vec![0.0f32; rows * p.len()]).collect();
        for (conv, n) in self.conv.iter().zip(&self.conv_norm) {
            self.gather(&x, c, &pieces, &mut gathered);
            let (y, back) = self.matmul_keep(gathered, rows, conv);
            gathered = back;
            x = y;
            norm_relu(&mut x, batch, c, n, Some(&conv.bias), &self.device, None);
        }
        self.gather(&x, c, &pieces, &mut gathered);
        let (mut out, _) = self.matmul_keep(gathered, rows, &self.out);
        let channels = self.out.bias.len();
        for row in out.chunks_exact_mut(channels) {
            for (o, b) in row.iter_mut().zip(&self.out.bias) {
                *o += b;
            }
        }
        DecodedRaw { logits: out, batch, vertices: v, channels }
    }

    /// The rest of [`Decoder::decode`] on AMX tiles, from the first layer's two parts: `xw`
    /// (`xyz W_xyz`, `[vertices, hidden]` for one shared body or `[batch * vertices, hidden]`)
    /// and `zh` (`z W_z + b`, `[batch, hidden]`).
    ///
    /// The first layer's sum `xw[i] + zh[b]` is never stored: its group-norm statistics come
    /// from per-channel sums of `xw` and of its squares (in f64), and the normed, rectified,
    /// rounded rows are written straight into the next product's blocks.
    fn decode_tiles(&self, xw: &[f32], zh: &[f32], batch: usize, tiles: &Tiles) -> DecodedRaw {
        let v = self.vertices;
        let rows = batch * v;
        let h = self.hidden;
        let shared = xw.len() == v * h;
        let (scale, offset) = self.first_norm(xw, zh, batch, shared);
        let c = tiles.mid.n();
        let mut y = vec![0.0f32; rows * c];
        let kp = tiles.mid.k_padded();
        amx::matmul(rows, &tiles.mid, Some(&self.mid.bias), &mut y, |first, block| {
            let last = (first + amx::BLOCK_ROWS).min(rows);
            for (r, dst) in (first..last).zip(block.chunks_exact_mut(kp)) {
                let (b, i) = (r / v, r % v);
                let x = if shared { &xw[i * h..][..h] } else { &xw[r * h..][..h] };
                let (a, o) = (&scale[b * h..][..h], &offset[b * h..][..h]);
                for (((d, &x), &a), &o) in dst[..h].iter_mut().zip(x).zip(a).zip(o) {
                    *d = amx::bf16((x * a + o).max(0.0));
                }
            }
        });
        // two f32 buffers in turn and the bf16 copy the next product gathers from
        let mut xb = vec![0u16; rows * c];
        norm_relu(&mut y, batch, c, &self.mid_norm, None, &self.device, Some(&mut xb));
        for (k, (conv, n)) in tiles.conv.iter().zip(&self.conv_norm).enumerate() {
            debug_assert_eq!(conv.n(), c);
            self.spiral_product(&xb, c, conv, Some(&self.conv[k].bias), &mut y);
            norm_relu(&mut y, batch, c, n, None, &self.device, Some(&mut xb));
        }
        let channels = tiles.out.n();
        y.resize(rows * channels, 0.0);
        self.spiral_product(&xb, c, &tiles.out, Some(&self.out.bias), &mut y);
        DecodedRaw { logits: y, batch, vertices: v, channels }
    }

    /// The first layer's group norm as a per-body, per-channel affine map of `xw`: the normed
    /// value of `xw[i, c] + zh[b, c]` is `xw[i, c] * scale[b, c] + offset[b, c]`.
    fn first_norm(
        &self,
        xw: &[f32],
        zh: &[f32],
        batch: usize,
        shared: bool,
    ) -> (Vec<f32>, Vec<f32>) {
        let v = self.vertices;
        let h = self.hidden;
        let n = &self.in_norm;
        let cg = h / n.groups;
        // per channel, per body of xw: the sum and the sum of squares over the vertices
        let moments: Vec<(Vec<f64>, Vec<f64>)> = xw
            .par_chunks(v * h)
            .map(|body| {
                let (mut s1, mut s2) = (vec![0.0f64; h], vec![0.0f64; h]);
                for row in body.chunks_exact(h) {
                    for ((a, b), &x) in s1.iter_mut().zip(s2.iter_mut()).zip(row) {
                        let x = f64::from(x);
                        *a += x;
                        *b += x * x;
                    }
                }
                (s1, s2)
            })
            .collect();
        let mut scale = vec![0.0f32; batch * h];
        let mut offset = vec![0.0f32; batch * h];
        let count = (v * cg) as f64;
        for b in 0..batch {
            let (s1, s2) = &moments[if shared { 0 } else { b }];
            let z = &zh[b * h..(b + 1) * h];
            for g in 0..n.groups {
                let cs = g * cg..(g + 1) * cg;
                let mean =
                    cs.clone().map(|c| s1[c] + v as f64 * f64::from(z[c])).sum::<f64>() / count;
                // sum over i of (x + z - mean)^2 = s2 + 2 d s1 + v d^2, d = z - mean
                let var = cs
                    .clone()
                    .map(|c| {
                        let d = f64::from(z[c]) - mean;
                        s2[c] + 2.0 * d * s1[c] + v as f64 * d * d
                    })
                    .sum::<f64>()
                    / count;
                let inv = 1.0 / (var.max(0.0) + 1e-5).sqrt();
                for c in cs {
                    let a = inv * f64::from(n.gamma[c]);
                    scale[b * h + c] = a as f32;
                    offset[b * h + c] =
                        ((f64::from(z[c]) - mean) * a + f64::from(n.beta[c])) as f32;
                }
            }
        }
        (scale, offset)
    }

    /// A spiral convolution on the tiles (plus `bias`): each block's rows are the spirals of
    /// its vertices, gathered from `xb` (`[batch * vertices, c]` bf16) straight into the block.
    fn spiral_product(
        &self,
        xb: &[u16],
        c: usize,
        b: &PackedB,
        bias: Option<&[f32]>,
        out: &mut [f32],
    ) {
        let v = self.vertices;
        let rows = xb.len() / c;
        let kp = b.k_padded();
        debug_assert_eq!(b.k(), SPIRAL_LEN * c);
        amx::matmul(rows, b, bias, out, |first, block| {
            let last = (first + amx::BLOCK_ROWS).min(rows);
            for (r, dst) in (first..last).zip(block.chunks_exact_mut(kp)) {
                let body = &xb[(r / v) * v * c..(r / v + 1) * v * c];
                let ring = &self.spirals[(r % v) * SPIRAL_LEN..(r % v + 1) * SPIRAL_LEN];
                if c == 64 {
                    // the model's width: fixed-size copies inline, a memcpy call each does not
                    gather_fixed::<64>(body, ring, dst);
                } else {
                    for (d, &s) in dst.chunks_exact_mut(c).zip(ring) {
                        d.copy_from_slice(&body[s as usize * c..(s as usize + 1) * c]);
                    }
                }
            }
        });
    }

    /// `x [rows, k] * weight`, without the bias.
    fn matmul(&self, x: Vec<f32>, rows: usize, d: &Dense) -> Vec<f32> {
        let parts = if d.pieces.len() == 1 {
            vec![x]
        } else {
            // a row-major `x` cut into its depth's pieces (only a model wider than `DEPTH`)
            let k = x.len() / rows.max(1);
            d.pieces
                .iter()
                .map(|(depth, _)| {
                    x.chunks_exact(k).flat_map(|row| row[depth.clone()].iter().copied()).collect()
                })
                .collect()
        };
        self.matmul_keep(parts, rows, d).0
    }

    /// `x [rows, k] * weight` without the bias, and `x`'s buffers back for reuse. `x` holds
    /// one `[rows, piece]` buffer per piece of the depth ([`Dense::pieces`]); the pieces'
    /// products are summed in order.
    fn matmul_keep(&self, x: Vec<Vec<f32>>, rows: usize, d: &Dense) -> (Vec<f32>, Vec<Vec<f32>>) {
        assert_eq!(x.len(), d.pieces.len(), "one buffer per piece of the depth");
        let parts: Vec<Tensor<2>> = x
            .into_iter()
            .zip(&d.pieces)
            .map(|(buf, (depth, _))| {
                Tensor::<2>::from_data(TensorData::new(buf, [rows, depth.len()]), &self.device)
            })
            .collect();
        // two halves of the rows on two threads: burn's matmul keeps about one core busy at
        // batch 1; each row's sums are the same whichever rows share its call
        let half = rows / 2;
        let product = |r: std::ops::Range<usize>| {
            let mut sum: Option<Vec<f32>> = None;
            for (t, (depth, w)) in parts.iter().zip(&d.pieces) {
                let y = t.clone().slice([r.clone(), 0..depth.len()]).matmul(w.clone());
                let y = y.into_data().try_into_vec::<f32>().expect("f32 data");
                sum = Some(match sum {
                    None => y,
                    Some(mut s) => {
                        s.iter_mut().zip(&y).for_each(|(s, y)| *s += y);
                        s
                    }
                });
            }
            sum.unwrap_or_default()
        };
        let (mut y, y2) = rayon::join(|| product(0..half), || product(half..rows));
        y.extend_from_slice(&y2);
        let back =
            parts.into_iter().map(|t| t.into_data().try_into_vec::<f32>().expect("f32 data"));
        (y, back.collect())
    }

    /// The spiral gather: row `b * v + i` of the spirals is the spiral of vertex `i` of body
    /// `b`, neighbour-major, `SPIRAL_LEN * c` floats; `out[p]` holds the columns `pieces[p]`
    /// of every row, `[rows, pieces[p].len()]`.
    fn gather(&self, x: &[f32], c: usize, pieces: &[std::ops::Range<usize>], out: &mut [Vec<f32>]) {
        let v = self.vertices;
        // a few large chunks of vertices: the second core takes some while the first works
        let per = v.div_ceil(4).max(1);
        for (depth, buf) in pieces.iter().zip(out.iter_mut()) {
            let len = depth.len();
            buf.par_chunks_mut(per * len).enumerate().for_each(|(chunk, dst)| {
                let first = chunk * per;
                for (j, d) in dst.chunks_exact_mut(len).enumerate() {
                    let r = first + j;
                    let (b, i) = (r / v, r % v);
                    let body = &x[b * v * c..(b + 1) * v * c];
                    let ring = &self.spirals[i * SPIRAL_LEN..(i + 1) * SPIRAL_LEN];
                    // the piece's columns, neighbour by neighbour (a piece may start or end
                    // inside a neighbour's channels)
                    let mut col = depth.start;
                    while col < depth.end {
                        let (n, within) = (col / c, col % c);
                        let take = (c - within).min(depth.end - col);
                        let src = ring[n] as usize * c + within;
                        let at = col - depth.start;
                        d[at..at + take].copy_from_slice(&body[src..src + take]);
                        col += take;
                    }
                }
            });
        }
    }
}

/// One spiral's rows of `C` values each from `body` into `dst`, neighbour-major.
#[inline]
fn gather_fixed<const C: usize>(body: &[u16], ring: &[u32], dst: &mut [u16]) {
    for (d, &s) in dst.chunks_exact_mut(C).zip(ring) {
        let src: &[u16; C] = body[s as usize * C..][..C].try_into().expect("C values");
        let d: &mut [u16; C] = d.try_into().expect("C values");
        *d = *src;
    }
}

/// In place on `[batch, vertices, c]`: add the bias, then the group norm of
/// [`VertexGroupNorm::forward`], then the ReLU, with the same float operations in the same
/// order: per-channel sums over the vertices in vertex order, divided by the vertex count,
/// then burn's own `mean_dim` over each group's channels (on a `[batch, 1, groups, c / groups]`
/// tensor, as `mean_dims(&[1, 3])` does), for the mean and for the variance of the centred
/// values; then `(x - mean) / sqrt(var + 1e-5) * gamma + beta`. Bodies run in parallel
/// (each body's sums in the same order). With `bf16`, the result is also rounded into it.
fn norm_relu(
    x: &mut [f32],
    batch: usize,
    c: usize,
    n: &Norm,
    bias: Option<&[f32]>,
    device: &Device,
    bf16: Option<&mut [u16]>,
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
    x.par_chunks_mut(per_body).zip(sums.par_chunks_mut(c)).for_each(|(body, s)| {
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
    });
    sums.iter_mut().for_each(|s| *s /= vertices as f32);
    let mean = group_means(sums);
    let mut sums = vec![0.0f32; batch * c];
    let per_channel = |groups: &[f32]| -> Vec<f32> {
        groups.iter().flat_map(|&m| std::iter::repeat_n(m, cg)).collect()
    };
    x.par_chunks_mut(per_body).zip(sums.par_chunks_mut(c)).zip(mean.par_chunks(g)).for_each(
        |((body, s), m)| {
            let mc = per_channel(m);
            for row in body.chunks_exact_mut(c) {
                for ((v, s), &m) in row.iter_mut().zip(s.iter_mut()).zip(&mc) {
                    *v -= m;
                    *s += *v * *v;
                }
            }
        },
    );
    sums.iter_mut().for_each(|s| *s /= vertices as f32);
    let std: Vec<f32> = group_means(sums).into_iter().map(|v| (v + 1e-5).sqrt()).collect();
    let finish = |body: &mut [f32], st: &[f32], mut out: Option<&mut [u16]>| {
        let sd = per_channel(st);
        for (r, row) in body.chunks_exact_mut(c).enumerate() {
            for (((v, &s), &gm), &bt) in row.iter_mut().zip(&sd).zip(&n.gamma).zip(&n.beta) {
                *v = (*v / s * gm + bt).max(0.0);
            }
            if let Some(out) = out.as_deref_mut() {
                super::amx::to_bf16(row, &mut out[r * c..(r + 1) * c]);
            }
        }
    };
    match bf16 {
        Some(out) => x
            .par_chunks_mut(per_body)
            .zip(std.par_chunks(g))
            .zip(out.par_chunks_mut(per_body))
            .for_each(|((body, st), o)| finish(body, st, Some(o))),
        None => x
            .par_chunks_mut(per_body)
            .zip(std.par_chunks(g))
            .for_each(|(b, st)| finish(b, st, None)),
    }
}

#[cfg(test)]
mod tests {
    use super::depth_pieces;

    #[test]
    fn the_depth_is_cut_as_gemm_cuts_it_on_a_small_l1() {
        assert_eq!(depth_pieces(3), vec![0..3; 1]);
        assert_eq!(depth_pieces(512), vec![0..512; 1]);
        assert_eq!(depth_pieces(576), [0..288, 288..576]);
        assert_eq!(depth_pieces(1100), [0..367, 367..734, 734..1100]);
        assert!(depth_pieces(100_000).iter().all(|r| r.len() <= super::DEPTH));
    }
}
