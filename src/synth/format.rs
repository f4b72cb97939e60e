//! # The interaction dataset format (`posa-interactions`, version 1)
//!
//! A dataset is a directory:
//! ```text
//! DIR/manifest.json      what the shards hold (below); written last, so a dataset without
//!                        one is incomplete
//! DIR/shard_0000.npz     samples 0 .. n0
//! DIR/shard_0001.npz     the next shard, ...
//! ```
//! Every file is written atomically. Shards are compressed `.npz` archives (NumPy's format, so
//! `numpy.load` reads them), with `n` samples of `V` vertices each (`V` = the manifest's
//! `vertex_count`):
//!
//! | array | dtype | shape | meaning |
//! | --- | --- | --- | --- |
//! | `vertices` | f32 | (n, V, 3) | the selected body vertices in the canonical frame (metres): pelvis joint at the origin, yaw removed, tilt kept ([`crate::body::canonical_frame`]) |
//! | `contact` | u8 | (n, V) | 1 where the vertex is within 5 cm of the scene (or inside it), else 0 |
//! | `class` | u8 | (n, V) | the class (0..42, MPCAT40 with void, see `classes`) of the nearest scene surface where in contact, 0 elsewhere |
//! | `distance` | f32 | (n, V) | signed distance to the scene (negative inside), metres |
//! | `betas` | f32 | (n, 10) | shape coefficients (standard deviations) |
//! | `global_orient` | f32 | (n, 3) | axis-angle, in the sample's scene frame |
//! | `transl` | f32 | (n, 3) | translation, in the sample's scene frame |
//! | `body_pose` | f32 | (n, 63) | axis-angle of SMPL-X body joints 1..=21 |
//! | `family` | u8 | (n,) | index into `families` |
//! | `variant` | u16 | (n,) | index into `variants` |
//! | `layout` | u8 | (n,) | index into `layouts` |
//! | `split` | u8 | (n,) | 0 = train, 1 = held out |
//! | `index` | i64 | (n,) | the sample's index (its random stream, or its frame number) |
//!
//! `manifest.json` holds: `format` (`"posa-interactions"`), `version` (1), `body` (the body
//! model's name), `level` (the hierarchy level of the selection, or null), `vertex_count`,
//! `selection` (the full-body vertex indices stored, in order) and `selection_hash`
//! (`fnv1a64:` of their little-endian u32 bytes), `samples`, `train`, `held_out`, `shards`
//! (`[{file, samples}]` in order), `families`, `variants` (`[{name, family, pose, mirrored,
//! held_out}]`), `layouts` (`[{name, family, held_out, description}]`), `split_rule` (the held-out
//! rule in words), `generator` (the settings, or the source of imported frames), `classes` (the 42
//! class names in id order), `contact_distance` (0.05), `frame` (the canonical frame in words)
//! and `stats`.
//!
//! [`Dataset::open`] reads a dataset into flat arrays and checks it: the manifest's format,
//! version, class list and selection; every shard array's dtype (any float width for reals, any
//! integer width for ids), shape (against `vertex_count`), finiteness and range (contact in
//! {0, 1}, class < 42 and 0 where there is no contact, ids within their tables). Errors name the
//! file and the field. `docs/dataset.md` describes the same format for people.

use super::{Sample, SynthError, VertexSelection, selection_hash};
use crate::body::{BODY_POSE_JOINTS, BodyParams};
use crate::features::CONTACT_DISTANCE;
use crate::npz::Npz;
use crate::scene::labels::CLASSES;
use glam::Vec3;
use ndarray::{Array1, Array2, Array3};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The format's name in manifests.
pub const FORMAT: &str = "posa-interactions";
/// The format's version.
pub const VERSION: u32 = 1;
/// Shape coefficients stored per sample.
pub const BETAS: usize = 10;
/// The manifest's file name.
pub const MANIFEST: &str = "manifest.json";
/// The canonical frame, in words (stored in manifests).
pub const FRAME: &str = "canonical: pelvis joint at the origin, rotation about +Y (yaw) removed, \
    tilt kept; +Y up, metres (posa::body::canonical_frame)";

/// One shard file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardInfo {
    /// Its file name in the dataset directory.
    pub file: String,
    /// Samples in it.
    pub samples: usize,
}

/// A pose variant as the manifest lists it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct VariantInfo {
    /// The variant's name.
    pub name: String,
    /// Its family.
    pub family: String,
    /// The library pose (empty for real data).
    pub pose: String,
    /// Whether left and right are swapped.
    pub mirrored: bool,
    /// Whether it is held out.
    pub held_out: bool,
}

/// A layout template as the manifest lists it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LayoutInfo {
    /// The template's name (the scene's file stem for real data).
    pub name: String,
    /// Its family (empty when it serves every family).
    pub family: String,
    /// Whether it is held out.
    pub held_out: bool,
    /// What it builds.
    pub description: String,
}

/// `manifest.json` (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// `"posa-interactions"`.
    pub format: String,
    /// The format version (1).
    pub version: u32,
    /// The body model's name (`Body::name`).
    pub body: String,
    /// The hierarchy level the selection is, if it is one.
    pub level: Option<u32>,
    /// Vertices per sample (`V`).
    pub vertex_count: usize,
    /// `fnv1a64:` hash of `selection`'s little-endian u32 bytes.
    pub selection_hash: String,
    /// The full-body vertex indices stored, in order.
    pub selection: Vec<u32>,
    /// Samples in all shards.
    pub samples: usize,
    /// Samples with split 0.
    pub train: usize,
    /// Samples with split 1.
    pub held_out: usize,
    /// The shard files, in order.
    pub shards: Vec<ShardInfo>,
    /// Family names by id.
    pub families: Vec<String>,
    /// Pose variants by id.
    pub variants: Vec<VariantInfo>,
    /// Layout templates by id.
    pub layouts: Vec<LayoutInfo>,
    /// How the split was made, in words.
    pub split_rule: String,
    /// The generator's settings, or the source of imported frames.
    pub generator: serde_json::Value,
    /// The 42 class names by id.
    pub classes: Vec<String>,
    /// The contact threshold (metres).
    pub contact_distance: f32,
    /// The frame of `vertices`, in words.
    pub frame: String,
    /// Statistics of the generation.
    pub stats: serde_json::Value,
}

/// What a writer needs besides the samples to write the manifest.
pub(crate) struct Header {
    pub body: String,
    pub selection: VertexSelection,
    pub families: Vec<String>,
    pub variants: Vec<VariantInfo>,
    pub layouts: Vec<LayoutInfo>,
    pub split_rule: String,
    pub generator: serde_json::Value,
    pub stats: serde_json::Value,
}

fn io(path: &Path, e: impl std::fmt::Display) -> SynthError {
    SynthError::Io { path: path.to_path_buf(), problem: e.to_string() }
}

/// Writes shards one by one, then the manifest.
pub(crate) struct DatasetWriter {
    dir: PathBuf,
    vertex_count: usize,
    shards: Vec<ShardInfo>,
    counts: [usize; 2],
    stale: Vec<String>,
}

impl DatasetWriter {
    /// Creates the directory. A dataset already there loses its manifest now (so that a crash
    /// leaves no manifest pointing at mixed shards) and its shards that the new one does not
    /// overwrite at [`DatasetWriter::finish`].
    pub fn create(dir: &Path, vertex_count: usize) -> Result<Self, SynthError> {
        std::fs::create_dir_all(dir).map_err(|e| io(dir, format!("cannot create: {e}")))?;
        let manifest = dir.join(MANIFEST);
        let mut stale = Vec::new();
        if let Ok(text) = std::fs::read_to_string(&manifest)
            && let Ok(old) = serde_json::from_str::<Manifest>(&text)
        {
            stale = old.shards.into_iter().map(|s| s.file).filter(|f| safe_name(f)).collect();
            std::fs::remove_file(&manifest).map_err(|e| io(&manifest, e))?;
        }
        Ok(Self { dir: dir.to_path_buf(), vertex_count, shards: Vec::new(), counts: [0; 2], stale })
    }

    /// Writes the next shard.
    pub fn shard(&mut self, samples: &[Sample]) -> Result<(), SynthError> {
        let file = format!("shard_{:04}.npz", self.shards.len());
        let path = self.dir.join(&file);
        write_shard(&path, samples, self.vertex_count)?;
        for s in samples {
            self.counts[(s.split != 0) as usize] += 1;
        }
        self.shards.push(ShardInfo { file, samples: samples.len() });
        Ok(())
    }

    /// Writes the manifest and removes stale shards of an earlier dataset in the directory.
    pub fn finish(self, h: Header) -> Result<Manifest, SynthError> {
        let m = Manifest {
            format: FORMAT.into(),
            version: VERSION,
            body: h.body,
            level: h.selection.level,
            vertex_count: self.vertex_count,
            selection_hash: h.selection.hash(),
            selection: h.selection.indices,
            samples: self.counts[0] + self.counts[1],
            train: self.counts[0],
            held_out: self.counts[1],
            shards: self.shards,
            families: h.families,
            variants: h.variants,
            layouts: h.layouts,
            split_rule: h.split_rule,
            generator: h.generator,
            classes: CLASSES.iter().map(|c| c.to_string()).collect(),
            contact_distance: CONTACT_DISTANCE,
            frame: FRAME.into(),
            stats: h.stats,
        };
        let text = serde_json::to_string_pretty(&m).map_err(|e| io(&self.dir.join(MANIFEST), e))?;
        crate::atomic::write_atomic(&self.dir.join(MANIFEST), text.as_bytes())?;
        for f in self.stale.iter().filter(|f| !m.shards.iter().any(|s| &s.file == *f)) {
            let _ = std::fs::remove_file(self.dir.join(f));
        }
        Ok(m)
    }
}

/// A shard file name that stays inside the dataset directory.
fn safe_name(f: &str) -> bool {
    !f.is_empty() && !f.contains(['/', '\\']) && f != "." && f != ".."
}

fn flat3(v: &[Vec3]) -> impl Iterator<Item = f32> + '_ {
    v.iter().flat_map(|p| p.to_array())
}

/// Writes one shard (atomically).
pub(crate) fn write_shard(path: &Path, samples: &[Sample], v: usize) -> Result<(), SynthError> {
    let n = samples.len();
    if let Some(s) = samples.iter().find(|s| s.vertices.len() != v || s.features.class.len() != v) {
        return Err(SynthError::Settings(format!(
            "sample {} has {} vertices, the dataset {v}",
            s.index,
            s.vertices.len()
        )));
    }
    let shape = |e: ndarray::ShapeError| io(path, e);
    let vertices = Array3::from_shape_vec(
        (n, v, 3),
        samples.iter().flat_map(|s| flat3(&s.vertices)).collect(),
    )
    .map_err(shape)?;
    let per_vertex_u8 = |f: &dyn Fn(&Sample) -> Vec<u8>| {
        Array2::from_shape_vec((n, v), samples.iter().flat_map(f).collect())
    };
    let contact =
        per_vertex_u8(&|s| s.features.contact.iter().map(|c| *c as u8).collect()).map_err(shape)?;
    let class = per_vertex_u8(&|s| s.features.class.clone()).map_err(shape)?;
    let distance = Array2::from_shape_vec(
        (n, v),
        samples.iter().flat_map(|s| s.features.distance.iter().copied()).collect(),
    )
    .map_err(shape)?;
    let betas = Array2::from_shape_vec(
        (n, BETAS),
        samples
            .iter()
            .flat_map(|s| (0..BETAS).map(|k| s.params.betas.get(k).copied().unwrap_or(0.0)))
            .collect(),
    )
    .map_err(shape)?;
    let vec3s = |f: &dyn Fn(&Sample) -> Vec3| {
        Array2::from_shape_vec((n, 3), samples.iter().flat_map(|s| f(s).to_array()).collect())
    };
    let orient = vec3s(&|s| s.params.global_orient).map_err(shape)?;
    let transl = vec3s(&|s| s.params.transl).map_err(shape)?;
    let pose = Array2::from_shape_vec(
        (n, 3 * BODY_POSE_JOINTS),
        samples.iter().flat_map(|s| flat3(&s.params.body_pose)).collect(),
    )
    .map_err(shape)?;
    let family = Array1::from_iter(samples.iter().map(|s| s.family));
    let variant = Array1::from_iter(samples.iter().map(|s| s.variant));
    let layout = Array1::from_iter(samples.iter().map(|s| s.layout));
    let split = Array1::from_iter(samples.iter().map(|s| s.split));
    let index = Array1::from_iter(samples.iter().map(|s| s.index as i64));
    crate::atomic::write_atomic_with(path, |w| {
        let e = |e: ndarray_npy::WriteNpzError| std::io::Error::other(e.to_string());
        let mut buf = std::io::Cursor::new(Vec::new());
        {
            let mut z = ndarray_npy::NpzWriter::new_compressed(&mut buf);
            z.add_array("vertices", &vertices).map_err(e)?;
            z.add_array("contact", &contact).map_err(e)?;
            z.add_array("class", &class).map_err(e)?;
            z.add_array("distance", &distance).map_err(e)?;
            z.add_array("betas", &betas).map_err(e)?;
            z.add_array("global_orient", &orient).map_err(e)?;
            z.add_array("transl", &transl).map_err(e)?;
            z.add_array("body_pose", &pose).map_err(e)?;
            z.add_array("family", &family).map_err(e)?;
            z.add_array("variant", &variant).map_err(e)?;
            z.add_array("layout", &layout).map_err(e)?;
            z.add_array("split", &split).map_err(e)?;
            z.add_array("index", &index).map_err(e)?;
            z.finish().map_err(e)?;
        }
        w.write_all(&buf.into_inner())
    })?;
    Ok(())
}

/// A dataset in memory: every shard's arrays concatenated, sample-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// The dataset directory.
    pub dir: PathBuf,
    /// Its manifest.
    pub manifest: Manifest,
    /// Vertices per sample (`V`).
    pub vertex_count: usize,
    /// Canonical-frame vertices, `[N * V * 3]`.
    pub vertices: Vec<f32>,
    /// Contact per vertex (0 or 1), `[N * V]`.
    pub contact: Vec<u8>,
    /// Class per vertex (0..42, 0 where there is no contact), `[N * V]`.
    pub class: Vec<u8>,
    /// Signed distance per vertex, `[N * V]`; empty unless opened with
    /// [`Dataset::open_with_distance`].
    pub distance: Vec<f32>,
    /// 0 = train, 1 = held out, `[N]`.
    pub split: Vec<u8>,
    /// Family ids, `[N]`.
    pub family: Vec<u8>,
    /// Variant ids, `[N]`.
    pub variant: Vec<u16>,
    /// Layout ids, `[N]`.
    pub layout: Vec<u8>,
    /// Sample indices, `[N]`.
    pub index: Vec<u64>,
    /// Shape coefficients, `[N * 10]`.
    pub betas: Vec<f32>,
    /// Global orientations, `[N * 3]`.
    pub global_orient: Vec<f32>,
    /// Translations, `[N * 3]`.
    pub transl: Vec<f32>,
    /// Body poses, `[N * 63]`.
    pub body_pose: Vec<f32>,
}

fn manifest_err(path: &Path, problem: impl Into<String>) -> SynthError {
    SynthError::Manifest { path: path.to_path_buf(), problem: problem.into() }
}

/// Reads an integer array and checks that every value is within `0..=max`.
fn ints(npz: &mut Npz, field: &str, shape: &[usize], max: i64) -> Result<Vec<i64>, SynthError> {
    let want: Vec<Option<usize>> = shape.iter().map(|s| Some(*s)).collect();
    let a = npz.i64(field, &want)?;
    let values: Vec<i64> = a.iter().copied().collect();
    if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| **v < 0 || **v > max) {
        return Err(SynthError::Field {
            path: npz.path().to_path_buf(),
            field: field.into(),
            problem: format!("value {v} at flat index {i} is outside 0..={max}"),
        });
    }
    Ok(values)
}

fn reals(npz: &mut Npz, field: &str, shape: &[usize]) -> Result<Vec<f32>, SynthError> {
    let want: Vec<Option<usize>> = shape.iter().map(|s| Some(*s)).collect();
    let a = npz.f32(field, &want)?;
    Ok(a.iter().copied().collect())
}

impl Dataset {
    /// Reads and checks a dataset (everything but the distances).
    pub fn open(dir: &Path) -> Result<Self, SynthError> {
        Self::load(dir, false)
    }

    /// Reads and checks a dataset with its signed distances.
    pub fn open_with_distance(dir: &Path) -> Result<Self, SynthError> {
        Self::load(dir, true)
    }

    /// Reads and checks a manifest.
    pub fn read_manifest(dir: &Path) -> Result<Manifest, SynthError> {
        let path = dir.join(MANIFEST);
        let text = std::fs::read_to_string(&path)
            .map_err(|e| io(&path, format!("cannot read the dataset manifest: {e}")))?;
        let m: Manifest = serde_json::from_str(&text)
            .map_err(|e| manifest_err(&path, format!("not a dataset manifest: {e}")))?;
        if m.format != FORMAT {
            return Err(manifest_err(&path, format!("`format` is {:?}, not {FORMAT:?}", m.format)));
        }
        if m.version != VERSION {
            return Err(manifest_err(
                &path,
                format!("`version` {} is not supported (this build reads {VERSION})", m.version),
            ));
        }
        if m.classes.len() != CLASSES.len() || m.classes.iter().zip(CLASSES).any(|(a, b)| a != b) {
            return Err(manifest_err(&path, "`classes` differs from this build's 42 classes"));
        }
        if m.selection.len() != m.vertex_count {
            return Err(manifest_err(
                &path,
                format!(
                    "`vertex_count` is {} but `selection` holds {} vertices",
                    m.vertex_count,
                    m.selection.len()
                ),
            ));
        }
        if selection_hash(&m.selection) != m.selection_hash {
            return Err(manifest_err(&path, "`selection_hash` does not match `selection`"));
        }
        let total: usize = m.shards.iter().map(|s| s.samples).sum();
        if total != m.samples || m.train + m.held_out != m.samples {
            return Err(manifest_err(
                &path,
                format!(
                    "`samples` is {} but the shards hold {total} (train {} + held out {})",
                    m.samples, m.train, m.held_out
                ),
            ));
        }
        if let Some(s) = m.shards.iter().find(|s| !safe_name(&s.file)) {
            return Err(manifest_err(&path, format!("`shards` names {:?}", s.file)));
        }
        if m.families.len() > 256 || m.layouts.len() > 256 || m.variants.len() > 65536 {
            return Err(manifest_err(&path, "more families, layouts or variants than ids allow"));
        }
        Ok(m)
    }

    fn load(dir: &Path, with_distance: bool) -> Result<Self, SynthError> {
        let manifest = Self::read_manifest(dir)?;
        let v = manifest.vertex_count;
        let mut d = Dataset {
            dir: dir.to_path_buf(),
            vertex_count: v,
            vertices: Vec::with_capacity(manifest.samples * v * 3),
            contact: Vec::with_capacity(manifest.samples * v),
            class: Vec::with_capacity(manifest.samples * v),
            distance: Vec::new(),
            split: Vec::new(),
            family: Vec::new(),
            variant: Vec::new(),
            layout: Vec::new(),
            index: Vec::new(),
            betas: Vec::new(),
            global_orient: Vec::new(),
            transl: Vec::new(),
            body_pose: Vec::new(),
            manifest: manifest.clone(),
        };
        let max_id = |n: usize| n.saturating_sub(1) as i64;
        for shard in &manifest.shards {
            let path = dir.join(&shard.file);
            let mut npz = Npz::open(&path)?;
            let n = shard.samples;
            d.vertices.extend(reals(&mut npz, "vertices", &[n, v, 3])?);
            let contact = ints(&mut npz, "contact", &[n, v], 1)?;
            let class = ints(&mut npz, "class", &[n, v], CLASSES.len() as i64 - 1)?;
            if let Some(i) = (0..contact.len()).find(|&i| contact[i] == 0 && class[i] != 0) {
                return Err(SynthError::Field {
                    path,
                    field: "class".into(),
                    problem: format!(
                        "class {} at flat index {i}, a vertex without contact (must be 0)",
                        class[i]
                    ),
                });
            }
            d.contact.extend(contact.iter().map(|c| *c as u8));
            d.class.extend(class.iter().map(|c| *c as u8));
            if with_distance {
                d.distance.extend(reals(&mut npz, "distance", &[n, v])?);
            }
            d.betas.extend(reals(&mut npz, "betas", &[n, BETAS])?);
            d.global_orient.extend(reals(&mut npz, "global_orient", &[n, 3])?);
            d.transl.extend(reals(&mut npz, "transl", &[n, 3])?);
            d.body_pose.extend(reals(&mut npz, "body_pose", &[n, 3 * BODY_POSE_JOINTS])?);
            let fam = ints(&mut npz, "family", &[n], max_id(manifest.families.len()))?;
            let var = ints(&mut npz, "variant", &[n], max_id(manifest.variants.len()))?;
            let lay = ints(&mut npz, "layout", &[n], max_id(manifest.layouts.len()))?;
            d.family.extend(fam.iter().map(|x| *x as u8));
            d.variant.extend(var.iter().map(|x| *x as u16));
            d.layout.extend(lay.iter().map(|x| *x as u8));
            d.split.extend(ints(&mut npz, "split", &[n], 1)?.iter().map(|x| *x as u8));
            d.index.extend(ints(&mut npz, "index", &[n], i64::MAX)?.iter().map(|x| *x as u64));
        }
        let held = d.split.iter().filter(|s| **s == 1).count();
        if held != manifest.held_out {
            return Err(manifest_err(
                &dir.join(MANIFEST),
                format!("`held_out` is {} but the shards hold {held}", manifest.held_out),
            ));
        }
        Ok(d)
    }

    /// The number of samples.
    pub fn len(&self) -> usize {
        self.split.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.split.is_empty()
    }

    /// The samples of one split (0 = train, 1 = held out).
    pub fn split_indices(&self, split: u8) -> Vec<usize> {
        (0..self.len()).filter(|&i| self.split[i] == split).collect()
    }

    /// Sample `i`'s vertices, `[V * 3]`.
    pub fn vertices_of(&self, i: usize) -> &[f32] {
        &self.vertices[i * self.vertex_count * 3..(i + 1) * self.vertex_count * 3]
    }

    /// Sample `i`'s contacts, `[V]`.
    pub fn contact_of(&self, i: usize) -> &[u8] {
        &self.contact[i * self.vertex_count..(i + 1) * self.vertex_count]
    }

    /// Sample `i`'s classes, `[V]`.
    pub fn class_of(&self, i: usize) -> &[u8] {
        &self.class[i * self.vertex_count..(i + 1) * self.vertex_count]
    }

    /// Sample `i`'s body parameters.
    pub fn params_of(&self, i: usize) -> BodyParams {
        let v3 = |a: &[f32], k: usize| Vec3::new(a[3 * k], a[3 * k + 1], a[3 * k + 2]);
        let pose = &self.body_pose[i * 63..(i + 1) * 63];
        BodyParams {
            betas: self.betas[i * BETAS..(i + 1) * BETAS].to_vec(),
            global_orient: v3(&self.global_orient, i),
            transl: v3(&self.transl, i),
            body_pose: std::array::from_fn(|j| v3(pose, j)),
            ..Default::default()
        }
    }
}
