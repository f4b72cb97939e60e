//! A signed distance field over a scene: a regular grid of signed distances (metres) and the
//! class of the nearest surface, sampled trilinearly with an analytic gradient.
//!
//! ## The sign rule, for rooms
//! Real rooms are open meshes with flipped normals and thin sheets, so neither normals, winding
//! numbers nor ray parity can say what is inside (on a closed room shell the last two call the air
//! inside). The rule here uses connectivity instead:
//! 1. Every grid point closer than half a voxel diagonal to a triangle is a *barrier*: no step
//!    between 6-neighbours can cross a surface without touching one.
//! 2. The other points split into 6-connected components; the largest is the room's open
//!    interior, **free space** (positive). Every other component is enclosed (negative): the
//!    inside of closed furniture, of furniture closed by the wall or floor it stands against (scans
//!    have no backs or bottoms), and the space beyond the room's walls.
//! 3. A barrier point takes the side of the first non-barrier point found stepping away from its
//!    nearest surface point.
//! 4. A triangle with free space on both sides is a *sheet* (a single-sheet table top, a wall
//!    of an open room): it is given a thickness (default 3 cm), so free points near it read
//!    `d - t/2` and a point 1 cm under a table top is inside; nothing passes through.
//! 5. Level surfaces labelled floor are the ground: below them is inside, above them the
//!    distance is exact (no thickness), so that feet rest on the floor, not 1.5 cm above it.
//!
//! Distances are exact (nearest triangle from the BVH) at every grid point; each query is bounded
//! by the previous point's distance plus one voxel, which makes the sweep cheap.

use crate::bvh::TriangleBvh;
use crate::scene::Scene;
use crate::sdf_grid::TiledGrid;
use glam::{IVec3, UVec3, Vec3};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// How to build a field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SdfSettings {
    /// Grid spacing (metres).
    pub voxel: f32,
    /// Margin added around the scene's bounds (metres).
    pub padding: f32,
    /// Thickness given to sheets (surfaces with free space on both sides), metres.
    pub sheet_thickness: f32,
}

impl Default for SdfSettings {
    fn default() -> Self {
        Self { voxel: 0.02, padding: 0.1, sheet_thickness: 0.03 }
    }
}

impl SdfSettings {
    /// Settings whose voxel gives `dim` points along the scene's longest padded side (PROX and
    /// PLACE use 256), other settings as `self`.
    pub fn with_dim(self, scene: &Scene, dim: u32) -> Result<Self, SdfError> {
        if dim < 2 {
            return Err(SdfError::Settings(format!("dim {dim}: at least 2 points per side")));
        }
        let (lo, hi) = scene.bounds();
        let longest = (hi - lo + Vec3::splat(2.0 * self.padding)).max_element();
        Ok(Self { voxel: longest / (dim - 1) as f32, ..self })
    }
}

/// An error building a field.
#[derive(Debug, thiserror::Error)]
pub enum SdfError {
    /// The settings cannot make a grid.
    #[error("SDF settings: {0}")]
    Settings(String),
    /// The grid would be too large.
    #[error(
        "the SDF grid would have {points} points ({dims:?}); use a larger voxel (limit {limit})"
    )]
    TooLarge {
        /// Points the grid would have.
        points: u64,
        /// Its dimensions.
        dims: [u64; 3],
        /// The most points allowed.
        limit: u64,
    },
    /// The build was cancelled through the progress callback.
    #[error("the SDF build was cancelled")]
    Cancelled,
    /// The scene has no triangles.
    #[error("the scene has no triangles")]
    Empty,
    /// The labels cannot be updated in place; the field must be built again.
    #[error("the SDF must be rebuilt: {0}")]
    NeedsRebuild(String),
    /// A field's values or labels do not fit its grid.
    #[error("SDF grid of {dims:?} points: {what} has {len} entries")]
    Shape {
        /// The grid's points along x, y, z.
        dims: [u32; 3],
        /// Which array.
        what: &'static str,
        /// Its length.
        len: usize,
    },
}

/// The most grid points a field may have: 400 M points are 2.8 GB of distances (f32 in the
/// overlapping columns of [`crate::sdf_grid`]), 0.4 GB of labels and 1.6 GB of parts.
pub const MAX_POINTS: u64 = 400_000_000;

/// A signed distance field with a label grid.
#[derive(Debug, Clone)]
pub struct Sdf {
    /// The position of grid point (0, 0, 0).
    pub origin: Vec3,
    /// Grid spacing.
    pub voxel: f32,
    /// Points along x, y, z.
    pub dims: UVec3,
    /// Signed distances, laid out for queries ([`Sdf::value_at`], [`Sdf::values`]).
    grid: TiledGrid,
    /// Class of the nearest surface at each point.
    pub labels: Vec<u8>,
    /// The scene part of the nearest triangle at each point, so that relabelling a part
    /// updates `labels` without a rebuild ([`Sdf::relabel`]); empty for fields made elsewhere.
    pub parts: Vec<u32>,
    /// The parts labelled floor when the field was built, ascending: floors are one-sided
    /// ground (rule 5), so a part that becomes or stops being floor changes distances.
    pub ground_parts: Vec<u32>,
    /// The settings it was built with.
    pub settings: SdfSettings,
}

impl Sdf {
    /// Builds the field for a scene. `progress` gets the fraction done and returns `false` to
    /// cancel. Runs in parallel on rayon's pool.
    pub fn build(
        scene: &Scene,
        bvh: &TriangleBvh,
        settings: SdfSettings,
        progress: &(dyn Fn(f32) -> bool + Sync),
    ) -> Result<Sdf, SdfError> {
        if scene.triangles.is_empty() || bvh.is_empty() {
            return Err(SdfError::Empty);
        }
        let h = settings.voxel;
        if !(h.is_finite() && h > 1e-4) {
            return Err(SdfError::Settings(format!("voxel {h} m is not a usable size")));
        }
        if !(settings.padding.is_finite() && settings.padding >= 0.0) {
            return Err(SdfError::Settings(format!("padding {} m", settings.padding)));
        }
        let (lo, hi) = scene.bounds();
        let origin = lo - Vec3::splat(settings.padding);
        let ext = hi + Vec3::splat(settings.padding) - origin;
        let d = (ext / h).ceil().as_u64vec3() + glam::U64Vec3::ONE;
        let points = d.x.saturating_mul(d.y).saturating_mul(d.z);
        if points > MAX_POINTS {
            return Err(SdfError::TooLarge { points, dims: d.to_array(), limit: MAX_POINTS });
        }
        let dims = UVec3::new(d.x as u32, d.y as u32, d.z as u32);
        let n = points as usize;
        let (nx, ny, nz) = (dims.x as usize, dims.y as usize, dims.z as usize);

        // 1. exact unsigned distance and nearest triangle, row by row (x fastest)
        let mut dist = vec![0f32; n];
        let mut nearest_tri = vec![0u32; n];
        let mut nearest_pt = vec![Vec3::ZERO; n];
        let done = AtomicUsize::new(0);
        let cancelled = AtomicBool::new(false);
        let rows = ny * nz;
        dist.par_chunks_mut(nx)
            .zip(nearest_tri.par_chunks_mut(nx))
            .zip(nearest_pt.par_chunks_mut(nx))
            .enumerate()
            .try_for_each(|(row, ((dr, tr), pr))| {
                if cancelled.load(Ordering::Relaxed) {
                    return Err(());
                }
                let (y, z) = (row % ny, row / ny);
                let mut bound = f32::INFINITY;
                for x in 0..nx {
                    let p = origin + Vec3::new(x as f32, y as f32, z as f32) * h;
                    // the distance changes by at most one voxel between neighbours
                    let q = bvh
                        .nearest(p, bound * 1.0001 + 1e-6)
                        .or_else(|| bvh.nearest(p, f32::INFINITY))
                        .expect("the BVH has triangles");
                    dr[x] = q.distance;
                    tr[x] = q.triangle;
                    pr[x] = q.point;
                    bound = q.distance + h;
                }
                let k = done.fetch_add(1, Ordering::Relaxed) + 1;
                if k.is_multiple_of(64) && !progress(0.9 * k as f32 / rows as f32) {
                    cancelled.store(true, Ordering::Relaxed);
                    return Err(());
                }
                Ok(())
            })
            .map_err(|_| SdfError::Cancelled)?;

        // 2. components of non-barrier points; the largest is free space
        let barrier_d = 0.5 * h * 3f32.sqrt() + 1e-6;
        const BARRIER: u32 = u32::MAX;
        const UNSEEN: u32 = u32::MAX - 1;
        let mut comp: Vec<u32> =
            dist.iter().map(|&d| if d < barrier_d { BARRIER } else { UNSEEN }).collect();
        let idx = |x: usize, y: usize, z: usize| x + nx * (y + ny * z);
        let mut sizes: Vec<usize> = Vec::new();
        let mut queue: Vec<usize> = Vec::new();
        for start in 0..n {
            if comp[start] != UNSEEN {
                continue;
            }
            let id = sizes.len() as u32;
            comp[start] = id;
            queue.push(start);
            let mut size = 0;
            while let Some(i) = queue.pop() {
                size += 1;
                let (x, y, z) = (i % nx, (i / nx) % ny, i / (nx * ny));
                let mut visit = |j: usize| {
                    if comp[j] == UNSEEN {
                        comp[j] = id;
                        queue.push(j);
                    }
                };
                if x > 0 {
                    visit(i - 1)
                }
                if x + 1 < nx {
                    visit(i + 1)
                }
                if y > 0 {
                    visit(i - nx)
                }
                if y + 1 < ny {
                    visit(i + nx)
                }
                if z > 0 {
                    visit(i - nx * ny)
                }
                if z + 1 < nz {
                    visit(i + nx * ny)
                }
            }
            sizes.push(size);
        }
        if !progress(0.93) {
            return Err(SdfError::Cancelled);
        }
        let free_id = sizes.iter().enumerate().max_by_key(|(_, s)| **s).map(|(i, _)| i as u32);
        let grid_of = |p: Vec3| -> Option<usize> {
            let g = ((p - origin) / h).round().as_ivec3();
            if g.cmplt(IVec3::ZERO).any() || g.cmpge(dims.as_ivec3()).any() {
                None
            } else {
                Some(idx(g.x as usize, g.y as usize, g.z as usize))
            }
        };
        // free (true) or enclosed (false) at a point, stepping along `dir` past barriers
        let side_along = |p: Vec3, dir: Vec3| -> Option<bool> {
            for k in 1..=4 {
                let i = grid_of(p + dir * (h * k as f32))?;
                if comp[i] != BARRIER {
                    return Some(Some(comp[i]) == free_id);
                }
            }
            None
        };

        // 3. every point's side
        let free: Vec<bool> = (0..n)
            .into_par_iter()
            .map(|i| {
                if comp[i] != BARRIER {
                    return Some(comp[i]) == free_id;
                }
                let (x, y, z) = (i % nx, (i / nx) % ny, i / (nx * ny));
                let p = origin + Vec3::new(x as f32, y as f32, z as f32) * h;
                match (p - nearest_pt[i]).try_normalize() {
                    Some(dir) => side_along(p, dir).unwrap_or(true),
                    None => true,
                }
            })
            .collect();
        if !progress(0.97) {
            return Err(SdfError::Cancelled);
        }

        // 4. sheets: free space on both sides of a triangle
        let side_free = |p: Vec3, dir: Vec3| -> bool {
            match grid_of(p + dir * (1.5 * h)) {
                Some(i) if comp[i] != BARRIER => Some(comp[i]) == free_id,
                Some(_) => side_along(p + dir * (1.5 * h), dir).unwrap_or(true),
                None => true,
            }
        };
        let sheet: Vec<bool> = scene
            .triangles
            .par_iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| scene.vertices[i as usize]);
                let Some(nrm) = (b - a).cross(c - a).try_normalize() else { return false };
                let centre = (a + b + c) / 3.0;
                side_free(centre, nrm) && side_free(centre, -nrm)
            })
            .collect();
        // 5. floors are the ground: one-sided, solid below, exact above (no sheet thickness)
        let floor = crate::scene::labels::class_id("floor").expect("a class");
        let ground: Vec<bool> = scene
            .triangles
            .par_iter()
            .enumerate()
            .map(|(t, tri)| {
                let [a, b, c] = tri.map(|i| scene.vertices[i as usize]);
                let level = (b - a).cross(c - a).try_normalize().is_some_and(|n| n.y.abs() > 0.7);
                level && scene.triangle_label(t) == floor
            })
            .collect();
        let half_t = 0.5 * settings.sheet_thickness;
        let values: Vec<f32> = (0..n)
            .into_par_iter()
            .map(|i| {
                let d = dist[i];
                let t = nearest_tri[i] as usize;
                if free[i] && ground[t] {
                    let y = origin.y + ((i / nx) % ny) as f32 * h;
                    if y >= nearest_pt[i].y - 1e-6 { d } else { -d }
                } else if free[i] {
                    if sheet[t] { d - half_t } else { d }
                } else {
                    -d
                }
            })
            .collect();
        let parts: Vec<u32> =
            nearest_tri.par_iter().map(|&t| scene.triangle_part[t as usize]).collect();
        let labels = part_labels(scene, &parts);
        let sdf = Sdf::new(origin, h, dims, &values, labels, settings)?
            .with_parts(parts, ground_parts(scene));
        progress(1.0);
        Ok(sdf)
    }

    /// A field from its grid: `values` (signed distances in metres) and `labels` at the
    /// `dims` points from `origin`, `voxel` apart, x fastest, then y, then z; without a part
    /// grid ([`Sdf::with_parts`] adds one). Refused when a length is not the number of points
    /// or the grid has more than [`MAX_POINTS`].
    pub fn new(
        origin: Vec3,
        voxel: f32,
        dims: UVec3,
        values: &[f32],
        labels: Vec<u8>,
        settings: SdfSettings,
    ) -> Result<Self, SdfError> {
        let points = dims.x as u64 * dims.y as u64 * dims.z as u64;
        let too_large =
            SdfError::TooLarge { points, dims: dims.as_u64vec3().to_array(), limit: MAX_POINTS };
        if points > MAX_POINTS {
            return Err(too_large);
        }
        let shape = |what, len| SdfError::Shape { dims: dims.to_array(), what, len };
        for (what, len) in [("values", values.len()), ("labels", labels.len())] {
            if len as u64 != points {
                return Err(shape(what, len));
            }
        }
        // the lengths match, so `None` is a layout past 2^32 values: only a grid of a few
        // points across and hundreds of millions long (a column holds 16 values per z)
        let grid = TiledGrid::from_flat(dims, values).ok_or(too_large)?;
        Ok(Self {
            origin,
            voxel,
            dims,
            grid,
            labels,
            parts: Vec::new(),
            ground_parts: Vec::new(),
            settings,
        })
    }

    /// The field with the scene part of the nearest triangle at each point and the parts that
    /// were floor when it was built, which [`Sdf::relabel`] needs.
    pub fn with_parts(self, parts: Vec<u32>, ground_parts: Vec<u32>) -> Self {
        Self { parts, ground_parts, ..self }
    }

    /// The number of grid points.
    pub fn len(&self) -> usize {
        self.grid.len()
    }

    /// Whether the grid is empty.
    pub fn is_empty(&self) -> bool {
        self.grid.is_empty()
    }

    /// The signed distance at grid point `(x, y, z)`; `None` outside the grid.
    pub fn value_at(&self, x: u32, y: u32, z: u32) -> Option<f32> {
        self.grid.get(x, y, z)
    }

    /// All signed distances, x fastest, then y, then z (a copy: the field keeps them in the
    /// layout of [`crate::sdf_grid`]).
    pub fn values(&self) -> Vec<f32> {
        self.grid.to_flat()
    }

    /// The position of grid point `(x, y, z)`.
    pub fn point(&self, x: u32, y: u32, z: u32) -> Vec3 {
        self.origin + Vec3::new(x as f32, y as f32, z as f32) * self.voxel
    }

    /// Trilinear value and its analytic gradient at `p`, clamped to the grid's borders.
    /// [`Sdf::values_and_gradients`] gives the same numbers, bit for bit, for many points
    /// at a time, faster.
    #[inline]
    pub fn value_and_gradient(&self, p: Vec3) -> (f32, Vec3) {
        Query::new(self).one(p)
    }

    /// [`Sdf::value_and_gradient`] at every point of `points`, in order, into `out` (cleared
    /// first, so that a caller can keep one buffer).
    pub fn values_and_gradients_into(&self, points: &[Vec3], out: &mut Vec<(f32, Vec3)>) {
        // appended chunk by chunk: a buffer filled with zeros first would be written twice
        out.clear();
        out.reserve(points.len());
        self.batched(points, &mut |chunk| out.extend_from_slice(chunk));
    }

    /// [`Sdf::value`] at every point of `points`, in order, into `out` (as long as `points`):
    /// the batched query, for callers that keep a small buffer of their own (a candidate's
    /// score, a few dozen points at a time). Panics if `out` is shorter than `points`.
    pub fn values_into(&self, points: &[Vec3], out: &mut [f32]) {
        let mut k = 0;
        self.batched(points, &mut |chunk| {
            for &(v, _) in chunk {
                out[k] = v;
                k += 1;
            }
        });
    }

    /// The batched query, its results handed to `sink` in order, a chunk at a time.
    fn batched(&self, points: &[Vec3], sink: &mut Sink<'_>) {
        let q = Query::new(self);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above)
            unsafe { batch_avx2(&q, points, sink) };
            return;
        }
        batch(&q, points, sink);
    }

    /// [`Sdf::value_and_gradient`] at every point of `points`, in order.
    pub fn values_and_gradients(&self, points: &[Vec3]) -> Vec<(f32, Vec3)> {
        let mut out = Vec::new();
        self.values_and_gradients_into(points, &mut out);
        out
    }

    /// The trilinear value at `p` (clamped to the borders).
    pub fn value(&self, p: Vec3) -> f32 {
        self.value_and_gradient(p).0
    }

    /// The class of the nearest surface at the grid point nearest to `p`.
    pub fn label(&self, p: Vec3) -> u8 {
        let max = (self.dims - UVec3::ONE).as_vec3();
        let g = ((p - self.origin) / self.voxel).round().clamp(Vec3::ZERO, max);
        self.labels[g.x as usize
            + self.dims.x as usize * (g.y as usize + self.dims.y as usize * g.z as usize)]
    }

    /// Updates the label grid after parts of `scene` were relabelled (the editor's painting),
    /// in one pass over the part grid instead of a rebuild. Refused (the field must be built
    /// again) when the field has no part grid, belongs to another scene, or a part became or
    /// stopped being floor, which changes distances, not only labels.
    pub fn relabel(&mut self, scene: &Scene) -> Result<(), SdfError> {
        if self.parts.len() != self.len() {
            return Err(SdfError::NeedsRebuild("the field has no part grid".into()));
        }
        let n = scene.parts.len() as u32;
        if self.parts.par_iter().any(|&p| p >= n) {
            return Err(SdfError::NeedsRebuild(format!(
                "the field names parts the scene ({n} parts) does not have"
            )));
        }
        if ground_parts(scene) != self.ground_parts {
            return Err(SdfError::NeedsRebuild(
                "a part became or stopped being floor, which changes the distances".into(),
            ));
        }
        self.labels = part_labels(scene, &self.parts);
        Ok(())
    }

    /// The share of grid points with a negative value.
    pub fn inside_fraction(&self) -> f32 {
        self.grid.count(|v| v < 0.0) as f32 / self.len().max(1) as f32
    }
}

/// The batched query of [`Sdf::values_and_gradients_into`] compiled for AVX2: the same
/// operations in the same order (no fused multiply-adds: Rust does not contract), so the same
/// numbers, with 8-wide arithmetic where the baseline build has 4-wide.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn batch_avx2(q: &Query<'_>, points: &[Vec3], sink: &mut Sink<'_>) {
    batch(q, points, sink)
}

/// [`LANES`] points at a time, each step over all lanes in plain arrays: the compiler
/// vectorises the arithmetic, and the lanes' cell loads are independent, so their cache misses
/// overlap.
#[inline(always)]
fn batch(q: &Query<'_>, points: &[Vec3], sink: &mut Sink<'_>) {
    // Pipelined by AHEAD chunks: a chunk's cells are located and their cache lines
    // prefetched AHEAD chunks before its corners are loaded, so that far-apart points (a field
    // much larger than the cache) have several chunks' misses in flight.
    let n = points.len() / LANES;
    let chunk = |i: usize| &points[i * LANES..(i + 1) * LANES];
    // AHEAD chunks in flight and the one being finished, each in its own slot (no copies)
    let mut ring = [Lanes::EMPTY; AHEAD + 1];
    for (i, slot) in ring.iter_mut().enumerate().take(n.min(AHEAD)) {
        *slot = Lanes::locate(q, chunk(i));
        slot.prefetch(q);
    }
    for i in 0..n {
        if i + AHEAD < n {
            let slot = &mut ring[(i + AHEAD) % (AHEAD + 1)];
            *slot = Lanes::locate(q, chunk(i + AHEAD));
            slot.prefetch(q);
        }
        sink(&ring[i % (AHEAD + 1)].finish(q));
    }
    for p in &points[n * LANES..] {
        sink(&[q.one(*p)]);
    }
}

/// Points per step of the batched query. With [`AHEAD`], measured on scattered points
/// (BENCHMARKS.md, "ninth session"): 32 lanes 2 ahead was fastest; 8 lanes 2 or 4 ahead, 16
/// lanes 1 or 2 ahead and 64 lanes 1 ahead were slower.
const LANES: usize = 32;

/// Chunks located and prefetched ahead of the one being finished ([`batch`]).
const AHEAD: usize = 2;

/// A bound on grid coordinates before the conversion to a cell: 2^30, far above any grid's
/// size (a field has at most [`MAX_POINTS`] points); the cell is clamped to the grid after.
const CELL_LIMIT: f32 = (1u32 << 30) as f32;

/// A chunk of points located in the grid: grid coordinates, cells, and cells' first values.
#[derive(Clone, Copy)]
struct Lanes {
    g: [[f32; LANES]; 3],
    c: [[u32; LANES]; 3],
    base: [u32; LANES],
}

impl Lanes {
    /// A chunk before it is located.
    const EMPTY: Self = Self { g: [[0.0; LANES]; 3], c: [[0; LANES]; 3], base: [0; LANES] };

    #[inline(always)]
    fn locate(q: &Query<'_>, chunk: &[Vec3]) -> Self {
        let mut x = [[0.0f32; LANES]; 3];
        let mut g = [[0.0f32; LANES]; 3];
        let mut c = [[0u32; LANES]; 3];
        for a in 0..3 {
            for l in 0..LANES {
                x[a][l] = chunk[l][a];
            }
        }
        for a in 0..3 {
            for l in 0..LANES {
                g[a][l] = q.grid(x[a][l], a);
            }
        }
        for a in 0..3 {
            for l in 0..LANES {
                c[a][l] = q.cell(g[a][l], a);
            }
        }
        let mut base = [0u32; LANES];
        for l in 0..LANES {
            base[l] = q.base([c[0][l], c[1][l], c[2][l]]);
        }
        Self { g, c, base }
    }

    /// Asks for the cache lines of every lane's cell: two per cell, its z slab and the next
    /// ([`crate::sdf_grid`]), into the second-level cache (the T1 hint measured a little
    /// faster than T0 for scattered points).
    #[inline(always)]
    fn prefetch(&self, q: &Query<'_>) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_MM_HINT_T1, _mm_prefetch};
            let [_, _, sz] = TiledGrid::STRIDES;
            let p = q.values.as_ptr();
            for b in self.base.map(|b| b as usize) {
                for o in [0, sz] {
                    // SAFETY: a prefetch never faults and reads nothing into the program;
                    // the address is computed without dereferencing (wrapping_add)
                    unsafe { _mm_prefetch::<_MM_HINT_T1>(p.wrapping_add(b + o).cast()) };
                }
            }
        }
    }

    /// Loads the corners and gives each lane's value and gradient.
    #[inline(always)]
    fn finish(&self, q: &Query<'_>) -> [(f32, Vec3); LANES] {
        let mut out = [(0.0, Vec3::ZERO); LANES];
        let mut k = [[0.0f32; 8]; LANES];
        for (k, &base) in k.iter_mut().zip(&self.base) {
            *k = q.corners(base as usize);
        }
        for l in 0..LANES {
            let f = [
                self.g[0][l] - self.c[0][l] as f32,
                self.g[1][l] - self.c[1][l] as f32,
                self.g[2][l] - self.c[2][l] as f32,
            ];
            let (v, d) = q.interpolate(k[l], f);
            out[l] = (v, Vec3::from(d));
        }
        out
    }
}

/// Where the batched query hands its results, in order, a chunk at a time: each point's value
/// and gradient.
type Sink<'a> = dyn FnMut(&[(f32, Vec3)]) + 'a;

/// What a trilinear query needs from a field, computed once per call (or per batch). The
/// one-point and the batched query share these steps, so that they agree bit for bit.
struct Query<'a> {
    grid: &'a TiledGrid,
    values: &'a [f32],
    origin: [f32; 3],
    voxel: f32,
    /// The largest grid coordinate along each axis.
    max: [f32; 3],
    /// The largest cell's lower corner along each axis (one below the last point, so that the
    /// cell is inside; 0 along an axis with a single point).
    last_cell: [u32; 3],
}

impl<'a> Query<'a> {
    #[inline(always)]
    fn new(sdf: &'a Sdf) -> Self {
        let d = sdf.dims;
        Self {
            grid: &sdf.grid,
            values: sdf.grid.values(),
            origin: sdf.origin.to_array(),
            voxel: sdf.voxel,
            max: (d.max(UVec3::ONE) - UVec3::ONE).as_vec3().to_array(),
            last_cell: (d.max(UVec3::splat(2)) - UVec3::splat(2)).to_array(),
        }
    }

    /// The value and gradient at one point.
    #[inline(always)]
    fn one(&self, p: Vec3) -> (f32, Vec3) {
        let g = [self.grid(p.x, 0), self.grid(p.y, 1), self.grid(p.z, 2)];
        let c = [self.cell(g[0], 0), self.cell(g[1], 1), self.cell(g[2], 2)];
        let k = self.corners(self.base(c) as usize);
        let f = [g[0] - c[0] as f32, g[1] - c[1] as f32, g[2] - c[2] as f32];
        let (v, d) = self.interpolate(k, f);
        (v, Vec3::from(d))
    }

    /// The grid coordinate of world coordinate `x` along axis `a`, clamped to the grid.
    /// (A division, not a product with the reciprocal: the field's numbers stay those it
    /// always gave, which fits and placements downstream are sensitive to.)
    #[inline(always)]
    fn grid(&self, x: f32, a: usize) -> f32 {
        ((x - self.origin[a]) / self.voxel).clamp(0.0, self.max[a])
    }

    /// The lower corner of the cell holding grid coordinate `g` (from [`Query::grid`]: in
    /// `[0, max]`, or NaN, whose cell is 0). Truncation is the floor for `g >= 0`; it
    /// vectorises where `floor` is a library call on baseline x86-64.
    #[inline(always)]
    fn cell(&self, g: f32, a: usize) -> u32 {
        // `as i32` would saturate and map NaN to 0 with scalar compares per lane; with the
        // range made explicit the conversion is one vector instruction
        let g = if g >= 0.0 { g.min(CELL_LIMIT) } else { 0.0 };
        // SAFETY: `g` is finite and in [0, 2^30], which i32 holds
        let c = unsafe { g.to_int_unchecked::<i32>() } as u32;
        c.min(self.last_cell[a])
    }

    /// The index of a cell's lower corner.
    #[inline(always)]
    fn base(&self, c: [u32; 3]) -> u32 {
        self.grid.corner_index(c)
    }

    /// The cell's eight values, x fastest: 000, 100, 010, 110, 001, 101, 011, 111.
    #[inline(always)]
    fn corners(&self, base: usize) -> [f32; 8] {
        // along an axis with a single point the grid holds a copy, so the strides are never 0
        let [sx, sy, sz] = TiledGrid::STRIDES;
        let far = base + sx + sy + sz;
        // `cell` clamps every coordinate to the last cell, so the far corner is in the grid;
        // the check stays (one compare per cell) and the eight loads need none
        assert!(far < self.values.len(), "a cell outside the grid");
        // SAFETY: every offset below is at most `far`, checked just above
        unsafe {
            let at = |o: usize| *self.values.get_unchecked(base + o);
            [at(0), at(sx), at(sy), at(sx + sy), at(sz), at(sx + sz), at(sy + sz), at(far - base)]
        }
    }

    /// The trilinear value at fractions `f` in a cell and its analytic gradient in metres.
    #[inline(always)]
    fn interpolate(&self, k: [f32; 8], f: [f32; 3]) -> (f32, [f32; 3]) {
        let [c000, c100, c010, c110, c001, c101, c011, c111] = k;
        let c00 = c000 + (c100 - c000) * f[0];
        let c10 = c010 + (c110 - c010) * f[0];
        let c01 = c001 + (c101 - c001) * f[0];
        let c11 = c011 + (c111 - c011) * f[0];
        let c0 = c00 + (c10 - c00) * f[1];
        let c1 = c01 + (c11 - c01) * f[1];
        let v = c0 + (c1 - c0) * f[2];
        let a = (c100 - c000) + ((c110 - c010) - (c100 - c000)) * f[1];
        let b = (c101 - c001) + ((c111 - c011) - (c101 - c001)) * f[1];
        let dx = a + (b - a) * f[2];
        let dy = (c10 - c00) + ((c11 - c01) - (c10 - c00)) * f[2];
        let dz = c1 - c0;
        let s = self.voxel;
        (v, [dx / s, dy / s, dz / s])
    }
}

/// The label grid of a part grid.
fn part_labels(scene: &Scene, parts: &[u32]) -> Vec<u8> {
    let labels: Vec<u8> = scene.parts.iter().map(|p| p.label).collect();
    parts.par_iter().map(|&p| labels.get(p as usize).copied().unwrap_or(0)).collect()
}

/// The parts labelled floor, ascending.
pub(crate) fn ground_parts(scene: &Scene) -> Vec<u32> {
    let floor = crate::scene::labels::class_id("floor").expect("a class");
    (0..scene.parts.len() as u32).filter(|&p| scene.parts[p as usize].label == floor).collect()
}
