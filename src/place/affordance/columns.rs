//! The scene seen from above: rays straight down on a fine grid, and every level surface with
//! free space above it that each ray passes.

use crate::bvh::TriangleBvh;
use crate::scene::Scene;
use crate::sdf::Sdf;
use glam::Vec3;
use rayon::prelude::*;

/// The most surfaces recorded under one column (a stack of shelves has a few; a mesh with
/// thousands of coplanar layers is cut off here rather than hanging the analysis).
const MAX_HITS: usize = 24;

/// Columns per side at most, so that a huge or mis-scaled scene cannot take all memory.
pub const MAX_COLUMNS: usize = 1500;

/// A level surface under a column.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Its height (metres).
    pub y: f32,
    /// The scene part of the triangle hit.
    pub part: u32,
    /// That part's class.
    pub label: u8,
}

/// The grid of downward rays.
#[derive(Debug, Clone, Default)]
pub struct Columns {
    /// The centre of column (0, 0) in x and z.
    pub origin: [f32; 2],
    /// Spacing (metres).
    pub step: f32,
    /// Columns along x.
    pub nx: usize,
    /// Columns along z.
    pub nz: usize,
    /// Per column (`ix + nx * iz`), its level surfaces from the top down.
    pub hits: Vec<Vec<Hit>>,
}

impl Columns {
    /// Casts the rays: a surface counts where its normal is within about 30 degrees of
    /// vertical (either way: real files flip normals) and the field says the point 5 cm above it
    /// is free.
    pub fn cast(scene: &Scene, bvh: &TriangleBvh, sdf: &Sdf, step: f32) -> Columns {
        let (lo, hi) = scene.bounds();
        if bvh.is_empty()
            || !(step.is_finite() && step > 0.0)
            || !(lo.is_finite() && hi.is_finite())
        {
            return Columns::default();
        }
        let step = step.max((hi.x - lo.x).max(hi.z - lo.z) / MAX_COLUMNS as f32);
        let nx = ((hi.x - lo.x) / step).floor() as usize + 1;
        let nz = ((hi.z - lo.z) / step).floor() as usize + 1;
        let origin = [lo.x + step / 2.0, lo.z + step / 2.0];
        let top = hi.y + 0.5;
        let hits = (0..nx * nz)
            .into_par_iter()
            .map(|k| {
                let x = origin[0] + (k % nx) as f32 * step;
                let z = origin[1] + (k / nx) as f32 * step;
                let mut out = Vec::new();
                let mut y = top;
                for _ in 0..MAX_HITS * 4 {
                    if out.len() >= MAX_HITS {
                        break;
                    }
                    let Some(hit) = bvh.ray_cast(Vec3::new(x, y, z), Vec3::NEG_Y, y - lo.y + 1.0)
                    else {
                        break;
                    };
                    let t = hit.triangle as usize;
                    let [a, b, c] = scene.triangles[t].map(|i| scene.vertices[i as usize]);
                    let n = (b - a).cross(c - a).try_normalize().unwrap_or(Vec3::X);
                    if n.y.abs() >= 0.85 && sdf.value(hit.point + Vec3::Y * 0.05) > 0.02 {
                        let part = scene.triangle_part[t];
                        // two hits at one height (a shared edge, a doubled face) are one surface
                        if out.last().is_none_or(|h: &Hit| h.y - hit.point.y > 0.01) {
                            out.push(Hit {
                                y: hit.point.y,
                                part,
                                label: scene.parts[part as usize].label,
                            });
                        }
                    }
                    y = hit.point.y - 1e-3;
                }
                out
            })
            .collect();
        Columns { origin, step, nx, nz, hits }
    }

    /// The column holding the point (x, z), if it lies on the grid.
    pub fn column(&self, x: f32, z: f32) -> Option<usize> {
        if self.nx == 0 || !(x.is_finite() && z.is_finite()) {
            return None;
        }
        let ix = ((x - self.origin[0]) / self.step).round();
        let iz = ((z - self.origin[1]) / self.step).round();
        if ix < 0.0 || iz < 0.0 || ix >= self.nx as f32 || iz >= self.nz as f32 {
            return None;
        }
        Some(ix as usize + self.nx * iz as usize)
    }

    /// The centre of a column in x and z.
    pub fn centre(&self, column: usize) -> [f32; 2] {
        [
            self.origin[0] + (column % self.nx) as f32 * self.step,
            self.origin[1] + (column / self.nx) as f32 * self.step,
        ]
    }
}
