//! A body's closed mesh as a volume, for the exact overlap test.

use crate::bvh::TriangleBvh;
use glam::Vec3;

/// A body's closed mesh as a volume, for an exact inside test independent of the capsules (for
/// tests and the final report; far slower than [`BodyObstacle`]).
///
/// Inside is decided by ray parity, by the majority of three rays along skewed axes, which is
/// exact on a closed mesh (the default body's is: every edge has two triangles, checked in
/// `tests/obstacle.rs`) and robust to a ray grazing an edge; near a hole of an open mesh it can
/// be wrong. Depth is the distance to the nearest triangle.
pub struct MeshVolume {
    bvh: TriangleBvh,
    lo: Vec3,
    hi: Vec3,
}

impl MeshVolume {
    /// Builds the volume of a posed mesh (its vertices and the model's triangles). Triangles
    /// with an index out of range are skipped.
    pub fn new(vertices: &[Vec3], faces: &[[u32; 3]]) -> Self {
        let n = vertices.len();
        let kept: Vec<[u32; 3]> =
            faces.iter().copied().filter(|f| f.iter().all(|&i| (i as usize) < n)).collect();
        let (lo, hi) = vertices
            .iter()
            .filter(|v| v.is_finite())
            .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(l, h), v| (l.min(*v), h.max(*v)));
        Self { bvh: TriangleBvh::build(vertices, &kept), lo, hi }
    }

    /// Whether `p` is inside the mesh (false for a non-finite `p`).
    pub fn contains(&self, p: Vec3) -> bool {
        if !p.is_finite() || (p.cmplt(self.lo)).any() || (p.cmpgt(self.hi)).any() {
            return false;
        }
        const DIRS: [Vec3; 3] = [
            Vec3::new(0.9636, 0.2113, 0.1637),
            Vec3::new(-0.1902, 0.9521, 0.2394),
            Vec3::new(0.1474, -0.2733, 0.9506),
        ];
        let reach = (self.hi - self.lo).length() + 1.0;
        let inside = DIRS.iter().filter(|&&d| self.crossings(p, d, reach) % 2 == 1).count();
        inside >= 2
    }

    fn crossings(&self, p: Vec3, dir: Vec3, reach: f32) -> usize {
        let mut origin = p;
        let mut left = reach;
        let mut count = 0;
        // a ray crosses a body a handful of times; the cap guards against a degenerate loop
        while count < 64 {
            let Some(hit) = self.bvh.ray_cast(origin, dir, left) else { break };
            count += 1;
            let step = hit.t + 1e-5;
            origin += dir * step;
            left -= step;
            if left <= 0.0 {
                break;
            }
        }
        count
    }

    /// The distance from `p` to the mesh surface, if within `max_distance`.
    pub fn surface_distance(&self, p: Vec3, max_distance: f32) -> Option<f32> {
        self.bvh.nearest(p, max_distance).map(|n| n.distance)
    }

    /// How many of `vertices` are inside this mesh deeper than `tolerance` (metres; a negative
    /// or NaN one reads as 0). Non-finite vertices do not count.
    pub fn penetrating_vertices(&self, vertices: &[Vec3], tolerance: f32) -> usize {
        let tolerance = tolerance.max(0.0);
        vertices
            .iter()
            .filter(|&&v| self.contains(v) && self.surface_distance(v, tolerance).is_none())
            .count()
    }
}
