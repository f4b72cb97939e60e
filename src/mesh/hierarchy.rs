//! The mesh hierarchy: levels of a body mesh, each a quarter of the one before (COMA-style:
//! down-sampling keeps a subset of the vertices, up-sampling is barycentric), with the spirals of
//! every level; saved as a compressed `.npz`, and bundled for the default body.

use super::decimate::{DecimateError, decimate_with};
use super::spiral::{SPIRAL_LEN, TooFewVertices, spirals};
use crate::body::Body;
use crate::bvh::TriangleBvh;
use crate::npz::{Npz, NpzError, indices_u32};
use glam::{Vec3, Vec3A};
use ndarray::{Array1, Array2};
use std::path::{Path, PathBuf};

/// The number of levels the model uses (level 0, the body, to level 4).
pub const DEFAULT_LEVELS: usize = 5;

/// Each level keeps this share of the vertices of the level before (rounded up).
pub const REDUCTION: usize = 4;

/// The `.npz` format's version; bump it when a field's meaning changes.
pub const FORMAT_VERSION: u32 = 1;

const BUNDLED_PATH: &str = "assets/model/hierarchy_default.npz";
const BUNDLED: &[u8] = include_bytes!("../../assets/model/hierarchy_default.npz");

/// An error building, loading or saving a hierarchy.
#[derive(Debug, thiserror::Error)]
pub enum HierarchyError {
    /// The input mesh is unusable.
    #[error("cannot build a hierarchy: {0}")]
    Mesh(String),
    /// The file is not a readable `.npz` or lacks a field.
    #[error(transparent)]
    Npz(#[from] NpzError),
    /// The file reads but does not hold a consistent hierarchy of this version.
    #[error("{path}: not a usable mesh hierarchy: {problem}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// The file holds the hierarchy of another mesh.
    #[error(
        "{path}: this hierarchy was built for a mesh of {file_vertices} vertices (topology \
         {file_hash:016x}), not for this one of {mesh_vertices} vertices (topology \
         {mesh_hash:016x}); build one with `posa hierarchy`"
    )]
    Topology {
        /// The file.
        path: PathBuf,
        /// Level 0's vertex count in the file.
        file_vertices: usize,
        /// The topology hash in the file.
        file_hash: u64,
        /// The mesh's vertex count.
        mesh_vertices: usize,
        /// The mesh's topology hash.
        mesh_hash: u64,
    },
    /// Writing the file failed.
    #[error(transparent)]
    Write(#[from] crate::atomic::WriteError),
}

impl From<DecimateError> for HierarchyError {
    fn from(e: DecimateError) -> Self {
        HierarchyError::Mesh(e.to_string())
    }
}

impl From<TooFewVertices> for HierarchyError {
    fn from(e: TooFewVertices) -> Self {
        HierarchyError::Mesh(e.to_string())
    }
}

/// One level of the hierarchy.
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    /// The number of vertices.
    pub vertex_count: usize,
    /// The triangles, as indices into this level's vertices.
    pub faces: Vec<[u32; 3]>,
    /// The spiral of every vertex (the vertex first), as indices into this level's vertices.
    pub spirals: Vec<[u32; SPIRAL_LEN]>,
}

/// Where a vertex of the finer level lies on the coarser level: a triangle and barycentric
/// weights (each in 0..=1, summing to 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Barycentric {
    /// The triangle's vertices, as indices into the coarser level (a kept vertex repeats its own
    /// index three times, with weights 1, 0, 0).
    pub indices: [u32; 3],
    /// The weights of the three vertices.
    pub weights: [f32; 3],
}

/// The step from level `l` to level `l + 1`.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Level `l + 1`'s vertices as indices into level `l`, ascending: down-sampling is
    /// `values[kept[i]]`.
    pub kept: Vec<u32>,
    /// For every vertex of level `l`, where it lies on level `l + 1`'s surface (the closest point,
    /// in the original positions): up-sampling is the weighted sum.
    pub up: Vec<Barycentric>,
}

/// The levels of a mesh and the steps between them.
#[derive(Debug, Clone, PartialEq)]
pub struct Hierarchy {
    levels: Vec<Level>,
    steps: Vec<Step>,
    topology: u64,
}

/// FNV-1a, 64 bits, of the vertex count and the triangles (little-endian): stable across
/// platforms and Rust versions, unlike std's hasher.
pub fn topology_hash(vertex_count: usize, faces: &[[u32; 3]]) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h ^= b as u64;
            h = h.wrapping_mul(0x100000001b3);
        }
    };
    eat(&(vertex_count as u64).to_le_bytes());
    for f in faces {
        for i in f {
            eat(&i.to_le_bytes());
        }
    }
    h
}

impl Hierarchy {
    /// Builds `levels` levels (level 0 is the input mesh, so 5 gives levels 0..=4), each with
    /// a quarter of the vertices of the one before, rounded up, and never fewer than
    /// [`SPIRAL_LEN`]. A level holds more when the mesh cannot be simplified that far (a closed
    /// component stops at a tetrahedron).
    pub fn build(
        vertices: &[Vec3],
        faces: &[[u32; 3]],
        levels: usize,
    ) -> Result<Hierarchy, HierarchyError> {
        if levels == 0 {
            return Err(HierarchyError::Mesh("a hierarchy needs at least one level".into()));
        }
        if vertices.len() < SPIRAL_LEN {
            return Err(TooFewVertices(vertices.len()).into());
        }
        if vertices.len() > u32::MAX as usize / 2 {
            return Err(HierarchyError::Mesh(format!("{} vertices are too many", vertices.len())));
        }
        let snapshots = decimate_with(vertices, faces, levels - 1, |_, previous| {
            previous.div_ceil(REDUCTION).max(SPIRAL_LEN)
        })?;
        let mut level_vertices: Vec<Vec<u32>> = vec![(0..vertices.len() as u32).collect()];
        let mut level_faces: Vec<Vec<[u32; 3]>> = vec![faces.to_vec()];
        for s in snapshots {
            level_vertices.push(s.kept);
            level_faces.push(s.faces);
        }
        for l in 1..levels {
            if level_vertices[l].len() < SPIRAL_LEN || level_faces[l].is_empty() {
                return Err(HierarchyError::Mesh(format!(
                    "level {l} has {} vertices and {} triangles, too few for spirals of {SPIRAL_LEN}",
                    level_vertices[l].len(),
                    level_faces[l].len()
                )));
            }
        }
        let positions: Vec<Vec<Vec3>> = level_vertices
            .iter()
            .map(|vs| vs.iter().map(|&v| vertices[v as usize]).collect())
            .collect();
        let mut out_levels = Vec::with_capacity(levels);
        for l in 0..levels {
            out_levels.push(Level {
                vertex_count: positions[l].len(),
                spirals: spirals(&positions[l], &level_faces[l])?,
                faces: level_faces[l].clone(),
            });
        }
        let mut steps = Vec::with_capacity(levels - 1);
        for l in 0..levels - 1 {
            // both lists ascend in level-0 indices, so a merge finds each kept vertex's place
            let fine = &level_vertices[l];
            let mut kept = Vec::with_capacity(level_vertices[l + 1].len());
            let mut i = 0;
            for &v in &level_vertices[l + 1] {
                while fine[i] != v {
                    i += 1;
                }
                kept.push(i as u32);
            }
            let up = up_weights(&positions[l], &kept, &positions[l + 1], &level_faces[l + 1]);
            steps.push(Step { kept, up });
        }
        Ok(Hierarchy { levels: out_levels, steps, topology: topology_hash(vertices.len(), faces) })
    }

    /// The bundled hierarchy of the default body (`assets/model/hierarchy_default.npz`).
    pub fn bundled() -> Result<Hierarchy, HierarchyError> {
        Self::read(Npz::from_bytes(Path::new(BUNDLED_PATH), BUNDLED)?)
    }

    /// The hierarchy of a body: the bundled one when the body has the default body's topology,
    /// else one built from the body's template (a second or so for SMPL-X).
    pub fn for_body(body: &dyn Body) -> Result<Hierarchy, HierarchyError> {
        let bundled = Self::bundled()?;
        if bundled.matches(body.template().len(), body.faces()) {
            Ok(bundled)
        } else {
            Self::build(body.template(), body.faces(), DEFAULT_LEVELS)
        }
    }

    /// The number of levels (level 0 is the full mesh).
    pub fn levels(&self) -> usize {
        self.levels.len()
    }

    /// One level.
    ///
    /// # Panics
    /// If `level >= self.levels()`.
    pub fn level(&self, level: usize) -> &Level {
        &self.levels[level]
    }

    /// The step from `level` to `level + 1`.
    ///
    /// # Panics
    /// If `level + 1 >= self.levels()`.
    pub fn step(&self, level: usize) -> &Step {
        &self.steps[level]
    }

    /// The vertex count of a level.
    pub fn vertex_count(&self, level: usize) -> usize {
        self.levels[level].vertex_count
    }

    /// The triangles of a level.
    pub fn faces(&self, level: usize) -> &[[u32; 3]] {
        &self.levels[level].faces
    }

    /// The spirals of a level.
    pub fn spirals(&self, level: usize) -> &[[u32; SPIRAL_LEN]] {
        &self.levels[level].spirals
    }

    /// Level `level + 1`'s vertices as indices into level `level`.
    pub fn kept(&self, level: usize) -> &[u32] {
        &self.steps[level].kept
    }

    /// The up-sampling weights from level `level + 1` onto each vertex of level `level`.
    pub fn up(&self, level: usize) -> &[Barycentric] {
        &self.steps[level].up
    }

    /// The topology hash of level 0 ([`topology_hash`]).
    pub fn topology_hash(&self) -> u64 {
        self.topology
    }

    /// Whether this hierarchy belongs to a mesh of this vertex count and these triangles.
    pub fn matches(&self, vertex_count: usize, faces: &[[u32; 3]]) -> bool {
        self.vertex_count(0) == vertex_count && self.topology == topology_hash(vertex_count, faces)
    }

    /// Down-samples per-vertex values from `from_level` to `from_level + 1` (a selection).
    /// `values` may hold several channels per vertex, vertex-major.
    ///
    /// # Panics
    /// If the length of `values` is not a multiple of the level's vertex count.
    pub fn down<T: Copy>(&self, from_level: usize, values: &[T]) -> Vec<T> {
        let c = self.channels(from_level, values.len());
        let mut out = Vec::with_capacity(self.kept(from_level).len() * c);
        for &k in self.kept(from_level) {
            out.extend_from_slice(&values[k as usize * c..(k as usize + 1) * c]);
        }
        out
    }

    /// Up-samples per-vertex values from level `to_level + 1` to `to_level` (barycentric).
    /// `values` may hold several channels per vertex, vertex-major.
    ///
    /// # Panics
    /// If the length of `values` is not a multiple of level `to_level + 1`'s vertex count.
    pub fn up_f32(&self, to_level: usize, values: &[f32]) -> Vec<f32> {
        let c = self.channels(to_level + 1, values.len());
        let mut out = Vec::with_capacity(self.vertex_count(to_level) * c);
        for b in self.up(to_level) {
            for ch in 0..c {
                let mut s = 0.0;
                for k in 0..3 {
                    s += b.weights[k] * values[b.indices[k] as usize * c + ch];
                }
                out.push(s);
            }
        }
        out
    }

    /// Level `level`'s vertices as indices into level 0 (the composite selection).
    pub fn full_indices(&self, level: usize) -> Vec<u32> {
        let mut idx: Vec<u32> = (0..self.vertex_count(level) as u32).collect();
        for l in (0..level).rev() {
            let kept = self.kept(l);
            for i in idx.iter_mut() {
                *i = kept[*i as usize];
            }
        }
        idx
    }

    /// Up-samples per-vertex values of `level` all the way to level 0 (composite barycentric).
    /// `values` may hold several channels per vertex, vertex-major.
    ///
    /// # Panics
    /// If the length of `values` is not a multiple of the level's vertex count.
    pub fn up_to_full(&self, level: usize, values: &[f32]) -> Vec<f32> {
        let _ = self.channels(level, values.len());
        let mut v = values.to_vec();
        for l in (0..level).rev() {
            v = self.up_f32(l, &v);
        }
        v
    }

    /// For each level-0 vertex, the vertex of `level` with the largest composite up-sampling
    /// weight (ties to the lower index): the way to carry class labels up.
    pub fn nearest_to_full(&self, level: usize) -> Vec<u32> {
        // the composite weights of level m's vertices over `level`'s, level by level downwards
        let mut weights: Vec<Vec<(u32, f32)>> =
            (0..self.vertex_count(level) as u32).map(|i| vec![(i, 1.0)]).collect();
        for l in (0..level).rev() {
            weights = self
                .up(l)
                .iter()
                .map(|b| {
                    let mut acc: Vec<(u32, f32)> = Vec::new();
                    for k in 0..3 {
                        if b.weights[k] == 0.0 {
                            continue;
                        }
                        for &(j, w) in &weights[b.indices[k] as usize] {
                            acc.push((j, w * b.weights[k]));
                        }
                    }
                    acc.sort_by_key(|e| e.0);
                    let mut merged: Vec<(u32, f32)> = Vec::with_capacity(acc.len());
                    for (j, w) in acc {
                        match merged.last_mut() {
                            Some(last) if last.0 == j => last.1 += w,
                            _ => merged.push((j, w)),
                        }
                    }
                    merged
                })
                .collect();
        }
        weights
            .iter()
            .map(|ws| {
                let mut best = (0u32, f32::NEG_INFINITY);
                for &(j, w) in ws {
                    if w > best.1 {
                        best = (j, w);
                    }
                }
                best.0
            })
            .collect()
    }

    fn channels(&self, level: usize, len: usize) -> usize {
        let n = self.vertex_count(level);
        assert!(
            len.is_multiple_of(n) && len > 0,
            "{len} values do not fit level {level}'s {n} vertices (a whole number of channels)"
        );
        len / n
    }

    /// Writes the hierarchy as a compressed `.npz`, atomically.
    pub fn save(&self, path: &Path) -> Result<(), HierarchyError> {
        let mut arrays: Vec<(String, Array2<u32>)> = Vec::new();
        let mut floats: Vec<(String, Array2<f32>)> = Vec::new();
        let mut vectors: Vec<(String, Array1<u32>)> = Vec::new();
        let meta = Array1::from(vec![
            FORMAT_VERSION,
            self.levels() as u32,
            SPIRAL_LEN as u32,
            self.vertex_count(0) as u32,
            (self.topology >> 32) as u32,
            self.topology as u32,
        ]);
        let counts: Array1<u32> =
            self.levels.iter().map(|l| l.vertex_count as u32).collect::<Vec<_>>().into();
        let rows = |name: String, data: Vec<u32>, width: usize| {
            let n = data.len() / width;
            (name, Array2::from_shape_vec((n, width), data).expect("rows of equal width"))
        };
        for (l, level) in self.levels.iter().enumerate() {
            arrays.push(rows(format!("faces_{l}"), level.faces.concat(), 3));
            arrays.push(rows(format!("spirals_{l}"), level.spirals.concat(), SPIRAL_LEN));
        }
        for (l, step) in self.steps.iter().enumerate() {
            vectors.push((format!("kept_{l}"), Array1::from(step.kept.clone())));
            arrays.push(rows(
                format!("up_indices_{l}"),
                step.up.iter().flat_map(|b| b.indices).collect(),
                3,
            ));
            let w: Vec<f32> = step.up.iter().flat_map(|b| b.weights).collect();
            let n = w.len() / 3;
            floats.push((
                format!("up_weights_{l}"),
                Array2::from_shape_vec((n, 3), w).expect("rows of three"),
            ));
        }
        crate::atomic::write_atomic_with(path, |w| {
            let mut buf = std::io::Cursor::new(Vec::new());
            {
                let e = |e: ndarray_npy::WriteNpzError| std::io::Error::other(e.to_string());
                let mut z = ndarray_npy::NpzWriter::new_compressed(&mut buf);
                z.add_array("meta", &meta).map_err(e)?;
                z.add_array("counts", &counts).map_err(e)?;
                for (name, a) in &arrays {
                    z.add_array(name.as_str(), a).map_err(e)?;
                }
                for (name, a) in &vectors {
                    z.add_array(name.as_str(), a).map_err(e)?;
                }
                for (name, a) in &floats {
                    z.add_array(name.as_str(), a).map_err(e)?;
                }
                z.finish().map_err(e)?;
            }
            w.write_all(&buf.into_inner())
        })?;
        Ok(())
    }

    /// Reads a hierarchy file, checking its version and consistency (not which mesh it is for:
    /// see [`Hierarchy::load_for`]).
    pub fn load(path: &Path) -> Result<Hierarchy, HierarchyError> {
        Self::read(Npz::open(path)?)
    }

    /// Reads a hierarchy file and checks that it belongs to a mesh of this vertex count and
    /// these triangles.
    pub fn load_for(
        path: &Path,
        vertex_count: usize,
        faces: &[[u32; 3]],
    ) -> Result<Hierarchy, HierarchyError> {
        let h = Self::load(path)?;
        if !h.matches(vertex_count, faces) {
            return Err(HierarchyError::Topology {
                path: path.to_path_buf(),
                file_vertices: h.vertex_count(0),
                file_hash: h.topology,
                mesh_vertices: vertex_count,
                mesh_hash: topology_hash(vertex_count, faces),
            });
        }
        Ok(h)
    }

    fn read(mut npz: Npz) -> Result<Hierarchy, HierarchyError> {
        let path = npz.path().to_path_buf();
        let format = |problem: String| HierarchyError::Format { path: path.clone(), problem };
        let meta = npz.i64("meta", &[Some(6)])?;
        let meta: Vec<i64> = meta.iter().copied().collect();
        if meta[0] != FORMAT_VERSION as i64 {
            return Err(format(format!(
                "format version {}, this build reads version {FORMAT_VERSION}",
                meta[0]
            )));
        }
        if meta[2] != SPIRAL_LEN as i64 {
            return Err(format(format!("spirals of {}, expected {SPIRAL_LEN}", meta[2])));
        }
        let levels = meta[1];
        if !(1..=64).contains(&levels) {
            return Err(format(format!("{levels} levels")));
        }
        let levels = levels as usize;
        let topology = ((meta[4] as u64 & 0xffff_ffff) << 32) | (meta[5] as u64 & 0xffff_ffff);
        let counts_raw = npz.i64("counts", &[Some(levels)])?;
        let mut counts = Vec::with_capacity(levels);
        for &c in counts_raw.iter() {
            if c < SPIRAL_LEN as i64 || c > u32::MAX as i64 / 2 {
                return Err(format(format!("a level of {c} vertices")));
            }
            counts.push(c as usize);
        }
        if counts[0] as i64 != meta[3] {
            return Err(format(format!(
                "level 0 has {} vertices but the header says {}",
                counts[0], meta[3]
            )));
        }
        let mut out_levels = Vec::with_capacity(levels);
        for (l, &n) in counts.iter().enumerate() {
            let name = format!("faces_{l}");
            let raw = npz.i64(&name, &[None, Some(3)])?;
            let faces = indices_u32(&npz, &name, &raw, n)?;
            let name = format!("spirals_{l}");
            let raw = npz.i64(&name, &[Some(n), Some(SPIRAL_LEN)])?;
            let flat = indices_u32(&npz, &name, &raw, n)?;
            let spirals: Vec<[u32; SPIRAL_LEN]> = flat
                .chunks_exact(SPIRAL_LEN)
                .map(|c| {
                    let mut s = [0u32; SPIRAL_LEN];
                    s.copy_from_slice(c);
                    s
                })
                .collect();
            for (v, s) in spirals.iter().enumerate() {
                let mut sorted = *s;
                sorted.sort_unstable();
                if s[0] as usize != v || sorted.windows(2).any(|w| w[0] == w[1]) {
                    return Err(format(format!(
                        "spiral {v} of level {l} does not start at its vertex or repeats one"
                    )));
                }
            }
            out_levels.push(Level {
                vertex_count: n,
                faces: faces.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
                spirals,
            });
        }
        let mut steps = Vec::with_capacity(levels - 1);
        for l in 0..levels - 1 {
            let (n, m) = (counts[l], counts[l + 1]);
            let name = format!("kept_{l}");
            let raw = npz.i64(&name, &[Some(m)])?;
            let kept = indices_u32(&npz, &name, &raw, n)?;
            if kept.windows(2).any(|w| w[0] >= w[1]) {
                return Err(format(format!("`{name}` is not strictly ascending")));
            }
            let name = format!("up_indices_{l}");
            let raw = npz.i64(&name, &[Some(n), Some(3)])?;
            let indices = indices_u32(&npz, &name, &raw, m)?;
            let name = format!("up_weights_{l}");
            let weights = npz.f32(&name, &[Some(n), Some(3)])?;
            let weights: Vec<f32> = weights.iter().copied().collect();
            let mut up = Vec::with_capacity(n);
            for (v, (i, w)) in indices.chunks_exact(3).zip(weights.chunks_exact(3)).enumerate() {
                let sum: f32 = w.iter().sum();
                if w.iter().any(|&x| !(0.0..=1.0).contains(&x)) || (sum - 1.0).abs() > 1e-4 {
                    return Err(format(format!(
                        "`{name}` row {v} is not a set of barycentric weights: {w:?}"
                    )));
                }
                up.push(Barycentric { indices: [i[0], i[1], i[2]], weights: [w[0], w[1], w[2]] });
            }
            steps.push(Step { kept, up });
        }
        Ok(Hierarchy { levels: out_levels, steps, topology })
    }
}

/// For each fine vertex, its place on the coarse surface: itself (weight 1) if it was kept, else
/// the closest point of the coarse triangles.
fn up_weights(
    fine: &[Vec3],
    kept: &[u32],
    coarse: &[Vec3],
    coarse_faces: &[[u32; 3]],
) -> Vec<Barycentric> {
    use rayon::prelude::*;
    let mut own = vec![u32::MAX; fine.len()];
    for (k, &f) in kept.iter().enumerate() {
        own[f as usize] = k as u32;
    }
    let bvh = TriangleBvh::build(coarse, coarse_faces);
    (0..fine.len())
        .into_par_iter()
        .map(|v| {
            if own[v] != u32::MAX {
                let k = own[v];
                return Barycentric { indices: [k, k, k], weights: [1.0, 0.0, 0.0] };
            }
            let p = fine[v];
            let t = bvh
                .nearest(p, f32::INFINITY)
                .map(|n| n.triangle as usize)
                .unwrap_or_else(|| nearest_triangle_brute(p, coarse, coarse_faces));
            let f = coarse_faces[t];
            let [a, b, c] = f.map(|i| Vec3A::from(coarse[i as usize]));
            Barycentric { indices: f, weights: closest_barycentric(Vec3A::from(p), a, b, c) }
        })
        .collect()
}

/// The triangle nearest to `p` by a scan (a fallback the BVH should never need).
fn nearest_triangle_brute(p: Vec3, vertices: &[Vec3], faces: &[[u32; 3]]) -> usize {
    let q = Vec3A::from(p);
    let mut best = (f32::INFINITY, 0);
    for (t, f) in faces.iter().enumerate() {
        let [a, b, c] = f.map(|i| Vec3A::from(vertices[i as usize]));
        let w = closest_barycentric(q, a, b, c);
        let d = (a * w[0] + b * w[1] + c * w[2] - q).length_squared();
        if d < best.0 {
            best = (d, t);
        }
    }
    best.1
}

/// The barycentric weights of the closest point to `p` on triangle `abc` (Ericson, Real-Time
/// Collision Detection 5.1.5), each in 0..=1 and summing to 1.
fn closest_barycentric(p: Vec3A, a: Vec3A, b: Vec3A, c: Vec3A) -> [f32; 3] {
    let w = closest_barycentric_raw(p, a, b, c);
    if w.iter().all(|x| x.is_finite()) { w } else { [1.0, 0.0, 0.0] }
}

fn closest_barycentric_raw(p: Vec3A, a: Vec3A, b: Vec3A, c: Vec3A) -> [f32; 3] {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return [1.0, 0.0, 0.0];
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return [0.0, 1.0, 0.0];
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return [1.0 - v, v, 0.0];
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return [0.0, 0.0, 1.0];
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return [1.0 - w, 0.0, w];
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return [0.0, 1.0 - w, w];
    }
    let denom = va + vb + vc;
    if denom.abs() <= f32::MIN_POSITIVE || !denom.is_finite() {
        return [1.0 / 3.0; 3];
    }
    let v = (vb / denom).clamp(0.0, 1.0);
    let w = (vc / denom).clamp(0.0, 1.0 - v);
    [1.0 - v - w, v, w]
}
