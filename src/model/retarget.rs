//! A model trained on one body's topology, run on another's (a user's SMPL-X body on the shipped
//! model of the default body): a vertex correspondence between the two found in the zero pose.
//!
//! Both bodies take the same parameters, and a zero pose is the same T-pose on both
//! ([`crate::body`]). In that pose the target is moved so that its pelvis joint is the model
//! body's, and scaled along each axis so that its box is the model body's (height, arm span and
//! depth). Then:
//!
//! - each vertex of the model's level takes the target's nearest vertex, so the model reads
//!   and the energy scores the target's own posed vertices at the places it was trained on;
//! - each target vertex takes the nearest point of the model body's surface (its triangle and
//!   barycentric weights), so a map carried to the model body's every vertex colours the
//!   target's vertices.
//!
//! The model sees the target's metric positions (its true size), not the scaled ones: the
//! scaling only pairs the vertices.

use super::ModelError;
use crate::body::{Body, BodyParams};
use crate::bvh::TriangleBvh;
use glam::Vec3;
use rayon::prelude::*;

/// How a target body's vertices pair with the vertices of the body a model was trained on.
#[derive(Debug, Clone, PartialEq)]
pub struct Correspondence {
    target_name: String,
    target_vertices: usize,
    level: Vec<u32>,
    full_indices: Vec<[u32; 3]>,
    full_weights: Vec<[f32; 3]>,
    /// Mean distance from a (scaled) target vertex to the model body's surface, metres.
    pub mean_gap: f32,
    /// The largest such distance, metres.
    pub max_gap: f32,
}

impl Correspondence {
    /// The correspondence of `target` to `source` (the model's body), for the model level's
    /// vertices `level` (indices into `source`).
    pub fn new(source: &dyn Body, target: &dyn Body, level: &[u32]) -> Result<Self, ModelError> {
        let bad = |why: String| ModelError::Data(format!("body {:?}: {why}", target.name()));
        let zero = BodyParams::default();
        let s = source.pose(&zero).map_err(|e| bad(e.to_string()))?;
        let t = target.pose(&zero).map_err(|e| bad(e.to_string()))?;
        if t.vertices.is_empty() || target.faces().is_empty() {
            return Err(bad("it has no vertices or no triangles".into()));
        }
        if t.vertices.iter().any(|v| !v.is_finite()) {
            return Err(bad("its zero pose has non-finite vertices".into()));
        }
        if let Some(&i) = level.iter().find(|&&i| i as usize >= s.vertices.len()) {
            return Err(ModelError::Data(format!(
                "model level vertex {i} is not a vertex of the model's body ({} vertices)",
                s.vertices.len()
            )));
        }
        let (s_lo, s_hi) = bounds(&s.vertices);
        let (t_lo, t_hi) = bounds(&t.vertices);
        let t_extent = t_hi - t_lo;
        if t_extent.min_element() <= 1e-6 {
            return Err(bad(format!(
                "its zero pose is flat ({:.3} x {:.3} x {:.3} m); a body in its T-pose is expected",
                t_extent.x, t_extent.y, t_extent.z
            )));
        }
        let scale = (s_hi - s_lo) / t_extent;
        let (s_pelvis, t_pelvis) = (s.body_joints[0], t.body_joints[0]);
        // the target's zero pose in the source's frame
        let mapped: Vec<Vec3> =
            t.vertices.iter().map(|&v| (v - t_pelvis) * scale + s_pelvis).collect();

        // nearest target vertex of each model-level vertex: a brute-force scan (the level is
        // ~858 vertices, a body ~10^4: 10^7 distances, a few milliseconds over the cores)
        let level_map: Vec<u32> = level
            .par_iter()
            .map(|&i| {
                let p = s.vertices[i as usize];
                let mut best = (f32::INFINITY, 0u32);
                for (k, q) in mapped.iter().enumerate() {
                    let d = p.distance_squared(*q);
                    if d < best.0 {
                        best = (d, k as u32);
                    }
                }
                best.1
            })
            .collect();

        // the nearest point of the source surface under each target vertex
        let bvh = TriangleBvh::build(&s.vertices, source.faces());
        let faces = source.faces();
        let far = 10.0 * (s_hi - s_lo).length();
        let nearest: Vec<([u32; 3], [f32; 3], f32)> = mapped
            .par_iter()
            .map(|&p| match bvh.nearest(p, far) {
                Some(n) => {
                    let f = faces[n.triangle as usize];
                    let w = barycentric(
                        n.point,
                        s.vertices[f[0] as usize],
                        s.vertices[f[1] as usize],
                        s.vertices[f[2] as usize],
                    );
                    (f, w, n.distance)
                }
                None => ([0; 3], [1.0, 0.0, 0.0], far),
            })
            .collect();
        let gaps: Vec<f32> = nearest.iter().map(|n| n.2).collect();
        Ok(Self {
            target_name: target.name().to_string(),
            target_vertices: t.vertices.len(),
            level: level_map,
            full_indices: nearest.iter().map(|n| n.0).collect(),
            full_weights: nearest.iter().map(|n| n.1).collect(),
            mean_gap: gaps.iter().sum::<f32>() / gaps.len() as f32,
            max_gap: gaps.iter().copied().fold(0.0, f32::max),
        })
    }

    /// The target body's name.
    pub fn target_name(&self) -> &str {
        &self.target_name
    }

    /// The target body's vertex count.
    pub fn target_vertices(&self) -> usize {
        self.target_vertices
    }

    /// For each model-level vertex, the target vertex it reads.
    pub fn level(&self) -> &[u32] {
        &self.level
    }

    /// A per-vertex field of the model's body carried to the target's vertices (barycentric
    /// on the nearest triangle).
    pub fn carry_f32(&self, source: &[f32]) -> Vec<f32> {
        self.full_indices
            .iter()
            .zip(&self.full_weights)
            .map(|(f, w)| (0..3).map(|k| w[k] * source[f[k] as usize]).sum())
            .collect()
    }

    /// Per-vertex labels of the model's body carried to the target's vertices (the label of
    /// the nearest triangle's corner of largest weight).
    pub fn carry_labels(&self, source: &[u8]) -> Vec<u8> {
        self.full_indices
            .iter()
            .zip(&self.full_weights)
            .map(|(f, w)| {
                let k = (1..3).fold(0, |b, k| if w[k] > w[b] { k } else { b });
                source[f[k] as usize]
            })
            .collect()
    }
}

fn bounds(v: &[Vec3]) -> (Vec3, Vec3) {
    v.iter().fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), p| {
        (lo.min(*p), hi.max(*p))
    })
}

/// Barycentric weights of `p` (a point of the triangle) in `a, b, c`; a degenerate triangle
/// gives all the weight to `a`.
fn barycentric(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> [f32; 3] {
    let (v0, v1, v2) = (b - a, c - a, p - a);
    let (d00, d01, d11) = (v0.dot(v0), v0.dot(v1), v1.dot(v1));
    let (d20, d21) = (v2.dot(v0), v2.dot(v1));
    let den = d00 * d11 - d01 * d01;
    // den / (d00 d11) is the squared sine of the corner's angle: a sliver or a point has none
    if den <= f32::EPSILON * d00 * d11 || den <= 0.0 {
        return [1.0, 0.0, 0.0];
    }
    let v = ((d11 * d20 - d01 * d21) / den).clamp(0.0, 1.0);
    let w = ((d00 * d21 - d01 * d20) / den).clamp(0.0, 1.0 - v);
    [1.0 - v - w, v, w]
}
