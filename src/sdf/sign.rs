//! The sign rule for rooms: which grid points of a field are inside, given each point's
//! distance to and nearest point on the scene's surface ([`Nearest`]).
//!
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
//!    One where a ceiling lies ([`crate::scene::ceiling::in_ceiling_band`]) is no ground,
//!    whatever its label.

use super::SdfError;
use crate::scene::Scene;
use glam::{IVec3, UVec3, Vec3};
use rayon::prelude::*;

/// The unsigned distance field of a grid, x fastest, then y, then z: at each point the distance
/// to the nearest triangle, that triangle and the nearest point on it.
pub(super) struct Nearest {
    /// Distance to the nearest triangle (metres).
    pub dist: Vec<f32>,
    /// The nearest triangle.
    pub tri: Vec<u32>,
    /// The nearest point on it.
    pub point: Vec<Vec3>,
}

/// Where a grid's points are: `dims` points from `origin`, `voxel` apart.
#[derive(Debug, Clone, Copy)]
pub(super) struct Lattice {
    /// The position of grid point (0, 0, 0).
    pub origin: Vec3,
    /// Grid spacing (metres).
    pub voxel: f32,
    /// Points along x, y, z.
    pub dims: UVec3,
}

/// Steps 2 to 5 of the rule: the signed distance at every point of `grid` (x fastest), sheets
/// `sheet_thickness` thick. `progress` gets the fraction done (0.93 and 0.97 of the whole
/// build) and returns `false` to cancel.
pub(super) fn signed_distances(
    scene: &Scene,
    grid: Lattice,
    near: &Nearest,
    sheet_thickness: f32,
    progress: &(dyn Fn(f32) -> bool + Sync),
) -> Result<Vec<f32>, SdfError> {
    let Lattice { origin, voxel: h, dims } = grid;
    let Nearest { dist, tri: nearest_tri, point: nearest_pt } = near;
    let n = dist.len();
    let (nx, ny, nz) = (dims.x as usize, dims.y as usize, dims.z as usize);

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
    // (a floor-labelled triangle where a ceiling lies is no ground: a part that holds both a
    // room's floor and its ceiling would otherwise make the air below the ceiling inside)
    let floor = crate::scene::labels::class_id("floor").expect("a class");
    let (lo, hi) = scene.bounds();
    let ground: Vec<bool> = scene
        .triangles
        .par_iter()
        .enumerate()
        .map(|(t, tri)| {
            let [a, b, c] = tri.map(|i| scene.vertices[i as usize]);
            let level = (b - a).cross(c - a).try_normalize().is_some_and(|n| n.y.abs() > 0.7);
            level
                && scene.triangle_label(t) == floor
                && !crate::scene::ceiling::in_ceiling_band((a + b + c) / 3.0, lo, hi)
        })
        .collect();
    let half_t = 0.5 * sheet_thickness;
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
    Ok(values)
}
