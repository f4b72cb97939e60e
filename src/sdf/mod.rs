//! A signed distance field over a scene: a regular grid of signed distances (metres) and the
//! class of the nearest surface, sampled trilinearly with an analytic gradient.
//!
//! Real rooms are open meshes with flipped normals and thin sheets, so the sign comes from
//! connectivity, not from normals: the largest connected region of air is free space
//! (positive), every enclosed region is inside (negative), surfaces with free space on both
//! sides are given a thickness and floors are one-sided ground (the rule in full is in the
//! `sign` file of this module).
//!
//! Distances are exact (nearest triangle from the BVH) at every grid point; each query is bounded
//! by the previous point's distance plus one voxel, which makes the sweep cheap.
//!
//! The field's parts: [`grid`] holds the distances in overlapping 4 x 4 columns, laid out for
//! queries; the trilinear query (one point, or many at a time with AVX2) is in the `query` file;
//! [`cache`] keeps built fields on disk.

pub mod cache;
pub mod grid;
mod query;
mod sign;

use crate::bvh::TriangleBvh;
use crate::scene::Scene;
use glam::{UVec3, Vec3};
use grid::TiledGrid;
use rayon::prelude::*;
use sign::{Lattice, Nearest};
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
/// The most grid points a field may have: 400 M points are 2.8 GB of distances (f32 in the
/// overlapping columns of [`grid`]), 0.4 GB of labels and 1.6 GB of parts.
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
    /// ground (step 5 of the sign rule), so a part that becomes or stops being floor changes
    /// distances.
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
        let grid = Lattice { origin, voxel: h, dims };
        let near = nearest_surfaces(bvh, grid, progress)?;
        let values =
            sign::signed_distances(scene, grid, &near, settings.sheet_thickness, progress)?;
        let parts: Vec<u32> =
            near.tri.par_iter().map(|&t| scene.triangle_part[t as usize]).collect();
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
    /// layout of [`grid`]).
    pub fn values(&self) -> Vec<f32> {
        self.grid.to_flat()
    }

    /// The position of grid point `(x, y, z)`.
    pub fn point(&self, x: u32, y: u32, z: u32) -> Vec3 {
        self.origin + Vec3::new(x as f32, y as f32, z as f32) * self.voxel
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

/// Step 1 of a build: the exact unsigned distance, nearest triangle and nearest point at every
/// point of `grid`, row by row (x fastest), in parallel. `progress` gets up to 0.9 of the build.
fn nearest_surfaces(
    bvh: &TriangleBvh,
    grid: Lattice,
    progress: &(dyn Fn(f32) -> bool + Sync),
) -> Result<Nearest, SdfError> {
    let Lattice { origin, voxel: h, dims } = grid;
    let n = dims.x as usize * dims.y as usize * dims.z as usize;
    let (nx, ny, nz) = (dims.x as usize, dims.y as usize, dims.z as usize);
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
    Ok(Nearest { dist, tri: nearest_tri, point: nearest_pt })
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
