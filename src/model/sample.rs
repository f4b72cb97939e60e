//! Sampling feature maps for a posed body: the one call the editor makes on every drag.
//!
//! ```no_run
//! # use posa::body::{Body, DefaultBody};
//! # use posa::model::PosaModel;
//! # let body = DefaultBody::bundled()?;
//! # let params = posa::pose::PoseLibrary::bundled()?.get("sit_upright").unwrap().to_params();
//! let posed = body.pose(&params)?;
//! let maps = PosaModel::bundled()?.sample(&posed, &params, 8, 42)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use super::ModelError;
use super::cvae::{Cvae, MeshLevels};
use super::infer::{Decoder, Precision};
use super::retarget::Correspondence;
use super::store::{self, ModelHeader};
use super::train::normal;
use crate::body::{Body, BodyParams, PosedBody, canonical_frame};
use crate::mesh::Hierarchy;
use burn::prelude::*;
use glam::Vec3;
use rand::SeedableRng;
use rayon::prelude::*;
use std::path::Path;
use std::sync::Arc;

/// How many latents the reference's semantic filter tries for one map (REFERENCE.md §2).
pub const FILTER_CANDIDATES: usize = 50;

/// The share of a map's vertices that must be in contact for placement to use it. Every
/// interaction rests on something, and a map with no contact makes the energy's minimum a
/// body floating anywhere; a latent far out in the prior's tail can decode to one.
pub const MIN_CONTACT_SHARE: f32 = 0.01;

/// The level of the hierarchy the model runs on (~858 vertices on the default body).
pub const MODEL_LEVEL: usize = 2;

/// The shipped model's weights and header, trained by `posa train` (see
/// `assets/model/README.md`).
static BUNDLED_WEIGHTS: &[u8] = include_bytes!("../../assets/model/default/model.bpk");
static BUNDLED_HEADER: &str = include_str!("../../assets/model/default/model.json");
const BUNDLED_PATH: &str = "assets/model/default/model.bpk";

/// One sampled feature map on the model level's vertices.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledMap {
    /// Contact probability per vertex.
    pub contact: Vec<f32>,
    /// The most likely contact class per vertex (the best of classes 1..42: void excluded, as
    /// a class only means something where the vertex is in contact).
    pub class: Vec<u8>,
    /// Log-probabilities of every class (void included) per vertex, vertex-major
    /// (`[vertex * classes + class]`): the semantic term of the placement energy is the cross
    /// entropy of these against the scene's classes.
    pub class_log_prob: Vec<f32>,
    /// The number of classes in `class_log_prob`.
    pub classes: usize,
}

impl SampledMap {
    /// Whether vertex `i` is in contact (probability above one half).
    pub fn in_contact(&self, i: usize) -> bool {
        self.contact[i] > 0.5
    }

    /// The class where in contact, void (0) elsewhere: the reference's `x * x_semantics`.
    pub fn contact_class(&self) -> Vec<u8> {
        self.class.iter().zip(&self.contact).map(|(&c, &p)| if p > 0.5 { c } else { 0 }).collect()
    }

    /// The most frequent class among the vertices in contact (ties to the lower class), or
    /// void (0) when no vertex is in contact: what the reference's semantic filter looks at.
    pub fn dominant_contact_class(&self) -> u8 {
        let mut counts = [0usize; 256];
        for (&c, &p) in self.class.iter().zip(&self.contact) {
            if p > 0.5 {
                counts[c as usize] += 1;
            }
        }
        (1..256)
            .max_by_key(|&c| (counts[c], std::cmp::Reverse(c)))
            .filter(|&c| counts[c] > 0)
            .unwrap_or(0) as u8
    }

    /// The log-probability the map gives class `class` at vertex `i`.
    pub fn log_prob(&self, i: usize, class: u8) -> f32 {
        self.class_log_prob[i * self.classes + class as usize]
    }
}

/// A trained model with the mesh it runs on.
#[derive(Debug, Clone)]
pub struct PosaModel {
    model: Cvae,
    decoder: Decoder,
    header: ModelHeader,
    mesh: MeshLevels,
    hierarchy: Arc<Hierarchy>,
    full_indices: Vec<u32>,
    /// For each full-body vertex, the model-level vertex whose class it takes
    /// ([`Hierarchy::nearest_to_full`], a few milliseconds to compose, so kept).
    full_nearest: Arc<Vec<u32>>,
    device: Device,
    temperature: f32,
    /// Where the model runs on a body of another topology: its vertex correspondence.
    target: Option<Arc<Correspondence>>,
}

impl PosaModel {
    /// The shipped model of the default body.
    pub fn bundled() -> Result<Self, ModelError> {
        let path = Path::new(BUNDLED_PATH);
        let header = store::read_header(&store::header_path(path), BUNDLED_HEADER)?;
        let hierarchy = Hierarchy::bundled()
            .map_err(|e| ModelError::File { path: path.into(), why: e.to_string() })?;
        Self::from_parts(header, BUNDLED_WEIGHTS.to_vec(), path, hierarchy)
    }

    /// A weights file (`model.bpk` with its `model.json`) for a body with this hierarchy.
    pub fn load(weights: &Path, hierarchy: Hierarchy) -> Result<Self, ModelError> {
        let hp = store::header_path(weights);
        let text = std::fs::read_to_string(&hp)
            .map_err(|e| ModelError::Io { path: hp.clone(), source: e })?;
        let header = store::read_header(&hp, &text)?;
        let bytes = std::fs::read(weights)
            .map_err(|e| ModelError::Io { path: weights.into(), source: e })?;
        Self::from_parts(header, bytes, weights, hierarchy)
    }

    fn from_parts(
        header: ModelHeader,
        bytes: Vec<u8>,
        path: &Path,
        hierarchy: Hierarchy,
    ) -> Result<Self, ModelError> {
        let level = header.level;
        if level + 2 >= hierarchy.levels() {
            return Err(ModelError::File {
                path: path.into(),
                why: format!(
                    "level {level} needs {} levels, the hierarchy has {}",
                    level + 3,
                    hierarchy.levels()
                ),
            });
        }
        let counts: Vec<usize> = (level..level + 3).map(|l| hierarchy.vertex_count(l)).collect();
        header.check(path, &topology_name(&hierarchy), &counts)?;
        let device = Device::flex();
        let model = store::load_bytes(&header, bytes, path, &device)?;
        let mesh = mesh_levels(&hierarchy, level, &device);
        let full_indices = hierarchy.full_indices(level);
        let full_nearest = Arc::new(hierarchy.nearest_to_full(level));
        let decoder = Decoder::new(&model, &mesh);
        Ok(Self {
            model,
            decoder,
            header,
            mesh,
            hierarchy: Arc::new(hierarchy),
            full_indices,
            full_nearest,
            device,
            temperature: 1.0,
            target: None,
        })
    }

    /// The cVAE (its `decode` is the differentiable reference of the sampling path).
    pub fn cvae(&self) -> &Cvae {
        &self.model
    }

    /// The precision the sampling decoder runs at ([`Precision::Exact`] unless set: the same
    /// maps on every CPU with AVX2 and FMA).
    pub fn precision(&self) -> Precision {
        self.decoder.precision()
    }

    /// Chooses the sampling decoder's precision: `Exact` gives the maps of [`Cvae::decode`]
    /// (bitwise on a CPU whose L1 makes gemm cut the depth as the decoder does); `Bf16` (faster
    /// on AMX, other maps) falls back to `Exact` without AMX (the returned value says which
    /// runs).
    pub fn set_precision(&mut self, precision: Precision) -> Precision {
        self.decoder.set_precision(precision)
    }

    /// The spread of the latents the maps are decoded from: z ~ N(0, t^2 I). 1 (the default)
    /// is the prior the model was trained with; below 1 the samples keep nearer the prior's
    /// centre, where the decoder has seen most latents, and differ less; 0 gives the map of
    /// the prior's mean for every sample.
    pub fn temperature(&self) -> f32 {
        self.temperature
    }

    /// Sets [`PosaModel::temperature`]; refuses a value that is negative or not finite.
    pub fn set_temperature(&mut self, temperature: f32) -> Result<(), ModelError> {
        if !(temperature.is_finite() && temperature >= 0.0) {
            return Err(ModelError::Data(format!(
                "a sampling temperature must be finite and at least 0, not {temperature}"
            )));
        }
        self.temperature = temperature;
        Ok(())
    }

    /// `rows` latents from N(0, t^2 I), flat.
    fn latents(&self, rng: &mut impl rand::Rng, rows: usize) -> Result<Vec<f32>, ModelError> {
        let mut z = normal(rng, rows, self.model.z_dim(), &self.device)
            .into_data()
            .try_into_vec::<f32>()
            .map_err(|e| ModelError::Data(format!("{e:?}")))?;
        if self.temperature != 1.0 {
            z.iter_mut().for_each(|x| *x *= self.temperature);
        }
        Ok(z)
    }

    /// The mesh tensors the model runs on.
    pub fn mesh(&self) -> &MeshLevels {
        &self.mesh
    }

    /// The header: architecture and how it was trained.
    pub fn header(&self) -> &ModelHeader {
        &self.header
    }

    /// The hierarchy the model runs on.
    pub fn hierarchy(&self) -> &Hierarchy {
        &self.hierarchy
    }

    /// The model level's vertices as indices into the body it samples for: the hierarchy's
    /// own body, or the body it was [retargeted](PosaModel::retargeted) to.
    pub fn level_vertices(&self) -> &[u32] {
        match &self.target {
            Some(t) => t.level(),
            None => &self.full_indices,
        }
    }

    /// The vertex count of the body the model samples for.
    pub fn body_vertex_count(&self) -> usize {
        match &self.target {
            Some(t) => t.target_vertices(),
            None => self.hierarchy.vertex_count(0),
        }
    }

    /// The correspondence the model runs through, where it was retargeted.
    pub fn correspondence(&self) -> Option<&Correspondence> {
        self.target.as_deref()
    }

    /// This model run on `target`, a body of another topology (a user's SMPL-X body), through
    /// a vertex correspondence with `source`, the body its hierarchy was built for (see
    /// [`super::retarget`]). A target of the model's own topology gives the model as it is.
    /// Errors where `source` is not the hierarchy's body or the target cannot be paired.
    pub fn retargeted(&self, source: &dyn Body, target: &dyn Body) -> Result<Self, ModelError> {
        if !self.hierarchy.matches(source.vertex_count(), source.faces()) {
            return Err(ModelError::Data(format!(
                "body {:?} ({} vertices) is not the body the model's hierarchy was built for ({} \
                 vertices)",
                source.name(),
                source.vertex_count(),
                self.hierarchy.vertex_count(0)
            )));
        }
        let mut out = self.clone();
        out.target = if self.hierarchy.matches(target.vertex_count(), target.faces()) {
            None
        } else {
            Some(Arc::new(Correspondence::new(source, target, &self.full_indices)?))
        };
        Ok(out)
    }

    /// The model level's vertices of a posed body in the canonical frame (pelvis at the
    /// origin, yaw removed), the model's input.
    pub fn canonical_input(&self, posed: &PosedBody, params: &BodyParams) -> Vec<Vec3> {
        canonical_level_vertices(posed, params, self.level_vertices())
    }

    /// `n` feature maps sampled for a posed body (z ~ N(0, t^2 I) at the
    /// [`PosaModel::temperature`] t, seeded).
    pub fn sample(
        &self,
        posed: &PosedBody,
        params: &BodyParams,
        n: usize,
        seed: u64,
    ) -> Result<Vec<SampledMap>, ModelError> {
        if posed.vertices.len() != self.body_vertex_count() {
            return Err(ModelError::Data(format!(
                "the body has {} vertices, the model samples for a body of {}",
                posed.vertices.len(),
                self.body_vertex_count()
            )));
        }
        let input = self.canonical_input(posed, params);
        self.sample_canonical(&input, n, seed)
    }

    /// `n` feature maps for a posed body in a scene that has the classes `present` (indexed
    /// by class id): the reference's semantic filter, and ours for contact. Map `k` is
    /// [`PosaModel::sample`]'s map `k` when its dominant contact class
    /// ([`SampledMap::dominant_contact_class`]) is in the scene and at least
    /// [`MIN_CONTACT_SHARE`] of its vertices are in contact; otherwise the first of up to
    /// [`FILTER_CANDIDATES`] - 1 further latents (seeded by `seed` and `k`) whose map passes,
    /// and the first map when none does. The further latents are decoded a few at a time,
    /// stopping at the first that passes, so that a scene that has what the body touches costs
    /// what `sample` costs.
    pub fn sample_in_scene(
        &self,
        posed: &PosedBody,
        params: &BodyParams,
        n: usize,
        seed: u64,
        present: &[bool],
    ) -> Result<Vec<SampledMap>, ModelError> {
        let passes = |m: &SampledMap| {
            let touching = m.contact.iter().filter(|p| **p > 0.5).count();
            let c = m.dominant_contact_class() as usize;
            touching as f32 >= MIN_CONTACT_SHARE * m.contact.len() as f32
                && c != 0
                && present.get(c).copied().unwrap_or(false)
        };
        let mut maps = self.sample(posed, params, n, seed)?;
        // the body's input, made only when a map is swapped (the usual case needs none)
        let mut input: Option<Vec<f32>> = None;
        for (k, map) in maps.iter_mut().enumerate() {
            if passes(map) {
                continue;
            }
            let flat = input.get_or_insert_with(|| {
                self.canonical_input(posed, params).iter().flat_map(|p| p.to_array()).collect()
            });
            let reserve = FILTER_CANDIDATES - 1;
            let mut rng = rand::rngs::StdRng::seed_from_u64(crate::seed::substream(seed, k as u64));
            let z = self.latents(&mut rng, reserve)?;
            // in growing chunks (1, 7, then the rest), each latent decoded once
            let z_dim = self.model.z_dim();
            let mut tried = 0;
            for chunk in [1, 7, reserve - 8] {
                let zs = &z[tried * z_dim..(tried + chunk) * z_dim];
                if let Some(m) = self.decode_latents(flat, zs, chunk)?.into_iter().find(passes) {
                    *map = m;
                    break;
                }
                tried += chunk;
            }
        }
        Ok(maps)
    }

    /// `n` feature maps for model-level vertices already in the canonical frame.
    pub fn sample_canonical(
        &self,
        canonical: &[Vec3],
        n: usize,
        seed: u64,
    ) -> Result<Vec<SampledMap>, ModelError> {
        let v = self.full_indices.len();
        if canonical.len() != v {
            return Err(ModelError::Data(format!(
                "{} vertices, the model level has {v}",
                canonical.len()
            )));
        }
        if canonical.iter().any(|p| !p.is_finite()) {
            return Err(ModelError::Data("the body has non-finite vertices".into()));
        }
        if n == 0 {
            return Ok(Vec::new());
        }
        let flat: Vec<f32> = canonical.iter().flat_map(|p| p.to_array()).collect();
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let z = self.latents(&mut rng, n)?;
        self.decode_latents(&flat, &z, n)
    }

    /// The maps of `n` latents (`z`, `[n, z_dim]` flat) for one canonical body (`flat`,
    /// `[vertices, 3]`).
    fn decode_latents(
        &self,
        flat: &[f32],
        z: &[f32],
        n: usize,
    ) -> Result<Vec<SampledMap>, ModelError> {
        let v = self.full_indices.len();
        // the inference decoder: `Cvae::decode`'s computation with the weights pulled out once
        let decoded = self.decoder.decode(flat, z);
        if decoded.vertices != v || decoded.batch != n {
            return Err(ModelError::Data(format!(
                "the decoder gave {} maps of {} vertices, not {n} of {v}",
                decoded.batch, decoded.vertices
            )));
        }
        let channels = decoded.channels;
        let classes = channels - 1;
        // per map, in parallel: the sigmoid of the contact logit, the log-softmax of the class
        // logits (max-shifted) and the best non-void class (the first of equal logits)
        Ok(decoded
            .logits
            .par_chunks(v * channels)
            .map(|logits| {
                let mut map = SampledMap {
                    contact: Vec::with_capacity(v),
                    class: Vec::with_capacity(v),
                    class_log_prob: Vec::with_capacity(v * classes),
                    classes,
                };
                for row in logits.chunks_exact(channels) {
                    map.contact.push(1.0 / (1.0 + (-row[0]).exp()));
                    let cl = &row[1..];
                    let max = cl.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                    let lse = max + cl.iter().map(|&x| (x - max).exp()).sum::<f32>().ln();
                    map.class_log_prob.extend(cl.iter().map(|&x| x - lse));
                    let mut best = 1;
                    for (c, &x) in cl.iter().enumerate().skip(2) {
                        if x > cl[best] {
                            best = c;
                        }
                    }
                    map.class.push(best as u8);
                }
                map
            })
            .collect())
    }

    /// A sampled map carried to every vertex of the full body: contact probability by
    /// barycentric up-sampling, classes from the dominant model-level vertex (and then through
    /// the correspondence, on a retargeted model).
    pub fn on_full_body(&self, map: &SampledMap) -> (Vec<f32>, Vec<u8>) {
        let level = self.header.level;
        let contact = self.hierarchy.up_to_full(level, &map.contact);
        let class: Vec<u8> = self.full_nearest.iter().map(|&i| map.class[i as usize]).collect();
        match &self.target {
            Some(t) => (t.carry_f32(&contact), t.carry_labels(&class)),
            None => (contact, class),
        }
    }
}

/// The model's mesh tensors for a hierarchy, starting at `level`.
pub fn mesh_levels(hierarchy: &Hierarchy, level: usize, device: &Device) -> MeshLevels {
    MeshLevels::new(
        [hierarchy.spirals(level), hierarchy.spirals(level + 1), hierarchy.spirals(level + 2)],
        [hierarchy.kept(level), hierarchy.kept(level + 1)],
        device,
    )
}

/// The name a model header stores for a hierarchy's topology.
pub fn topology_name(hierarchy: &Hierarchy) -> String {
    format!("{:016x}", hierarchy.topology_hash())
}

/// The selected vertices of a posed body in the canonical frame.
pub fn canonical_level_vertices(
    posed: &PosedBody,
    params: &BodyParams,
    full_indices: &[u32],
) -> Vec<Vec3> {
    let frame = canonical_frame(params.global_orient, posed.body_joints[0]);
    full_indices.iter().map(|&i| frame.transform_point3(posed.vertices[i as usize])).collect()
}
