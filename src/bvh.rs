//! A BVH over a triangle soup (obvhs's `Bvh2`), with ray casts for picking and exact
//! nearest-triangle queries (distance, closest point, triangle) for distances and labels.
//!
//! obvhs has no nearest-point query, so one is written here (REFERENCE.md §5): a walk of
//! `bvh.nodes` with a stack ordered so that the nearer child is visited first, pruning every box
//! farther than the best triangle so far.

use glam::{Vec3, Vec3A};
use obvhs::BvhBuildParams;
use obvhs::bvh2::Bvh2;
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle;

/// A ray hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) ray direction.
    pub t: f32,
    /// The triangle hit (index into the input triangles).
    pub triangle: u32,
    /// The point hit.
    pub point: Vec3,
}

/// The nearest point of the mesh to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nearest {
    /// Unsigned distance (metres).
    pub distance: f32,
    /// The closest point on the mesh.
    pub point: Vec3,
    /// The triangle it lies on (index into the input triangles).
    pub triangle: u32,
}

/// A BVH over triangles.
pub struct TriangleBvh {
    bvh: Bvh2,
    /// Triangles in BVH leaf order, so that leaves index them directly.
    tris: Vec<Triangle>,
    /// The input index of each reordered triangle.
    ids: Vec<u32>,
}

impl TriangleBvh {
    /// Builds the BVH (obvhs `fast_build`: ~0.4 s per million triangles here).
    pub fn build(vertices: &[Vec3], triangles: &[[u32; 3]]) -> Self {
        let input: Vec<Triangle> = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| Vec3A::from(vertices[i as usize]));
                Triangle { v0: a, v1: b, v2: c }
            })
            .collect();
        if input.is_empty() {
            return Self { bvh: Bvh2::default(), tris: Vec::new(), ids: Vec::new() };
        }
        let mut time = std::time::Duration::ZERO;
        let bvh = obvhs::bvh2::builder::build_bvh2_from_tris(
            &input,
            BvhBuildParams::fast_build(),
            &mut time,
        );
        let ids = bvh.primitive_indices.clone();
        let tris = ids.iter().map(|&i| input[i as usize]).collect();
        Self { bvh, tris, ids }
    }

    /// The number of triangles.
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    /// Whether there are no triangles.
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// The first hit of a ray within `max_t` (`direction` need not be unit length; `t` is in its
    /// units).
    pub fn ray_cast(&self, origin: Vec3, direction: Vec3, max_t: f32) -> Option<Hit> {
        if self.tris.is_empty() || direction.length_squared() == 0.0 {
            return None;
        }
        let ray = Ray::new(Vec3A::from(origin), Vec3A::from(direction), 0.0, max_t);
        let mut hit = RayHit::none();
        let tris = &self.tris;
        if self.bvh.ray_traverse(ray, &mut hit, |r, slot| tris[slot].intersect(r)) {
            Some(Hit {
                t: hit.t,
                triangle: self.ids[hit.primitive_id as usize],
                point: origin + direction * hit.t,
            })
        } else {
            None
        }
    }

    /// The nearest point of the mesh to `p`, if any triangle lies within `max_distance`.
    pub fn nearest(&self, p: Vec3, max_distance: f32) -> Option<Nearest> {
        let nodes = &self.bvh.nodes;
        if nodes.is_empty() {
            return None;
        }
        let q = Vec3A::from(p);
        let mut best_d2 = max_distance * max_distance;
        let mut best: Option<(Vec3A, usize)> = None;
        let mut stack: Vec<(u32, f32)> = Vec::with_capacity(64);
        stack.push((0, box_dist2(&nodes[0].aabb, q)));
        while let Some((i, lb)) = stack.pop() {
            if lb > best_d2 {
                continue;
            }
            let node = &nodes[i as usize];
            if node.prim_count > 0 {
                let s = node.first_index as usize;
                for slot in s..s + node.prim_count as usize {
                    let t = &self.tris[slot];
                    let c = closest_on_triangle(q, t.v0, t.v1, t.v2);
                    let d2 = (c - q).length_squared();
                    if d2 <= best_d2 {
                        best_d2 = d2;
                        best = Some((c, slot));
                    }
                }
            } else {
                let a = node.first_index;
                let (da, db) = (
                    box_dist2(&nodes[a as usize].aabb, q),
                    box_dist2(&nodes[a as usize + 1].aabb, q),
                );
                // push the farther first so that the nearer is searched first
                if da < db {
                    stack.push((a + 1, db));
                    stack.push((a, da));
                } else {
                    stack.push((a, da));
                    stack.push((a + 1, db));
                }
            }
        }
        best.map(|(c, slot)| Nearest {
            distance: best_d2.sqrt(),
            point: Vec3::from(c),
            triangle: self.ids[slot],
        })
    }
}

#[inline]
fn box_dist2(b: &obvhs::aabb::Aabb, q: Vec3A) -> f32 {
    let d = (b.min - q).max(q - b.max).max(Vec3A::ZERO);
    d.length_squared()
}

/// The closest point to `p` on triangle `abc` (Ericson, Real-Time Collision Detection 5.1.5).
pub fn closest_on_triangle(p: Vec3A, a: Vec3A, b: Vec3A, c: Vec3A) -> Vec3A {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return a + ab * v;
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return a + ac * w;
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return b + (c - b) * w;
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    a + ab * v + ac * w
}
