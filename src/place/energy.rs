//! The POSA placement energy (paper Eq. 10-13, REFERENCE.md §4) of one body against a scene,
//! on the model level's vertices, as a sum of squared residuals with analytic Jacobians from
//! the SDF's gradient, so that Gauss-Newton / Levenberg-Marquardt applies ([`super::optimise`]).
//!
//! - contact: `w_c · Σ_{i∈C} sdf(v_i)²` over the generated-contact vertices `C` (probability
//!   above one half, the reference's binarised map);
//! - penetration: `w_p · Σ_{i∉C, sdf<0} sdf(v_i)²` (the paper squares it, the code takes the
//!   absolute value; squared keeps the energy a sum of squares);
//! - bodies: `w_b · Σ_i min(0, d_o(v_i))²` against bodies already placed ([`Obstacle`]): POSA has
//!   no such term, we need one so that two people never overlap;
//! - semantic: `w_s · Σ_i CE(generated classes_i, scene class_i)`, the scene class being the
//!   label of the nearest surface where the vertex is within the contact distance and void
//!   elsewhere (REFERENCE.md §1). It has no gradient (labels are piecewise constant), so, as in
//!   the reference, it ranks candidates and final placements but does not steer the optimiser.
//!
//! The variables are a rigid motion about the body's pelvis ([`Rigid`]): translation and yaw by
//! default, or the full global orientation.

use crate::body::{BodyParams, yaw_of};
use crate::features::CONTACT_DISTANCE;
use crate::model::SampledMap;
use crate::scene::labels::VOID;
use crate::sdf::Sdf;
use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

use super::PlaceError;

/// The weights of the energy's terms (REFERENCE.md §4; `bodies` is ours).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EnergyWeights {
    /// Contact term (λ1 of the paper).
    pub contact: f32,
    /// Penetration of the scene by vertices out of contact (λ_pen).
    pub penetration: f32,
    /// Penetration of the scene by generated-contact vertices. The paper's Eq. 13 penalises
    /// every vertex inside (this weight equal to `penetration`), the reference code only those
    /// out of contact (0). Default: the paper's, which keeps contact vertices on the surface
    /// rather than half a voxel into it (non-collision 0.978 -> see BENCHMARKS.md).
    pub contact_penetration: f32,
    /// Semantic cross entropy (λ2), ranking only.
    pub semantic: f32,
    /// Penetration of bodies already placed. Much stiffer than the scene's (people must never
    /// overlap, while a body may sink a little into a cushion): 5 cm inside another body costs
    /// 2.5 per vertex, more than any semantic difference between two seats.
    pub bodies: f32,
}

impl Default for EnergyWeights {
    fn default() -> Self {
        Self {
            contact: 1.0,
            penetration: 10.0,
            contact_penetration: 10.0,
            semantic: 0.01,
            bodies: 1000.0,
        }
    }
}

impl EnergyWeights {
    fn check(&self) -> Result<(), PlaceError> {
        let w =
            [self.contact, self.penetration, self.contact_penetration, self.semantic, self.bodies];
        if w.iter().all(|w| w.is_finite() && *w >= 0.0) {
            Ok(())
        } else {
            Err(PlaceError::Input(format!("energy weights must be finite and >= 0: {self:?}")))
        }
    }
}

/// A rigid motion of a body about its pivot (the pelvis joint): `p -> R (p - pivot) + pivot + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rigid {
    /// Translation (metres).
    pub translation: Vec3,
    /// Rotation about the pivot.
    pub rotation: Quat,
}

impl Default for Rigid {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Rigid {
    /// No motion.
    pub const IDENTITY: Rigid = Rigid { translation: Vec3::ZERO, rotation: Quat::IDENTITY };

    /// A translation and a turn about +Y.
    pub fn from_yaw(translation: Vec3, yaw: f32) -> Self {
        Self { translation, rotation: Quat::from_rotation_y(yaw) }
    }

    /// Moves a point given as its offset from the pivot.
    #[inline]
    pub fn apply(&self, offset: Vec3, pivot: Vec3) -> Vec3 {
        self.rotation * offset + pivot + self.translation
    }

    /// The turn about +Y in the rotation (radians, in (-π, π]).
    pub fn yaw(&self) -> f32 {
        use std::f32::consts::{PI, TAU};
        let y = yaw_of(self.rotation.to_scaled_axis());
        let w = (y + PI).rem_euclid(TAU) - PI;
        if w <= -PI { w + TAU } else { w }
    }

    /// The body parameters that pose the moved body, given those that posed the body whose
    /// pivot (pelvis joint) this motion turns about: the rotation composes with the global
    /// orientation (which turns about the pelvis too) and the translation adds.
    pub fn apply_to_params(&self, params: &BodyParams) -> BodyParams {
        let mut out = params.clone();
        out.global_orient =
            (self.rotation * Quat::from_scaled_axis(params.global_orient)).to_scaled_axis();
        out.transl = params.transl + self.translation;
        out
    }

    /// `self` after `first`: `(self ∘ first)(p)` moves by `first`, then by `self` (both about
    /// the same pivot).
    pub fn then_after(&self, first: &Rigid) -> Rigid {
        Rigid {
            rotation: (self.rotation * first.rotation).normalize(),
            translation: self.rotation * first.translation + self.translation,
        }
    }
}

/// Something a body must not enter: a body already placed.
pub trait Obstacle: Sync {
    /// The box outside which the obstacle is certainly farther than zero.
    fn bounds(&self) -> (Vec3, Vec3);
    /// The signed distance to the obstacle and its unit gradient where `p` is inside
    /// (negative); `None` outside, which should cost little more than a box test.
    fn inside(&self, p: Vec3) -> Option<(f32, Vec3)>;
}

/// The energy's terms at one state (already weighted).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Terms {
    /// Contact term.
    pub contact: f32,
    /// Penetration of the scene.
    pub penetration: f32,
    /// Penetration of other bodies.
    pub bodies: f32,
    /// Semantic cross entropy (0 where not computed).
    pub semantic: f32,
}

impl Terms {
    /// The part the optimiser minimises (everything but the semantic term).
    pub fn smooth(&self) -> f32 {
        self.contact + self.penetration + self.bodies
    }

    /// The full energy.
    pub fn total(&self) -> f32 {
        self.smooth() + self.semantic
    }
}

/// Which variables the optimiser moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Dof {
    /// Translation and the turn about +Y (4 variables; the reference's choice).
    #[default]
    TranslationYaw,
    /// Translation and the full global orientation (6 variables; the paper's).
    TranslationRotation,
}

impl Dof {
    /// The number of variables.
    pub fn count(self) -> usize {
        match self {
            Dof::TranslationYaw => 4,
            Dof::TranslationRotation => 6,
        }
    }
}

/// Normal equations `JᵀJ`, `Jᵀr` of the smooth energy at one state (6 variables:
/// translation, then a rotation increment applied on the left).
#[derive(Debug, Clone, Copy, Default)]
pub struct Normal {
    /// `JᵀJ` (row-major 6 × 6).
    pub jtj: [[f32; 6]; 6],
    /// `Jᵀr`.
    pub jtr: [f32; 6],
    /// The terms at the state.
    pub terms: Terms,
}

/// The energy of one body (its model-level vertices and a sampled feature map) in a scene.
pub struct Energy<'a> {
    sdf: &'a Sdf,
    map: &'a SampledMap,
    obstacles: Vec<&'a dyn Obstacle>,
    pivot: Vec3,
    offsets: Vec<Vec3>,
    contact: Vec<bool>,
    /// The vertices candidates are scored on, in early-exit order: the contact vertices, then
    /// every third other vertex.
    order: Vec<u32>,
    weights: EnergyWeights,
}

impl<'a> Energy<'a> {
    /// The energy of a body whose model-level vertices (world frame) are `vertices`, turning
    /// about `pivot` (its pelvis joint), with the generated feature map `map`.
    pub fn new(
        sdf: &'a Sdf,
        vertices: &[Vec3],
        pivot: Vec3,
        map: &'a SampledMap,
        weights: EnergyWeights,
    ) -> Result<Self, PlaceError> {
        weights.check()?;
        let n = vertices.len();
        if n == 0 {
            return Err(PlaceError::Input("the body has no vertices".into()));
        }
        if map.contact.len() != n || map.class_log_prob.len() != n * map.classes.max(1) {
            return Err(PlaceError::Input(format!(
                "the feature map has {} vertices, the body {n}",
                map.contact.len()
            )));
        }
        if !pivot.is_finite() || vertices.iter().any(|v| !v.is_finite()) {
            return Err(PlaceError::Input("the body has non-finite vertices".into()));
        }
        if map.contact.iter().any(|p| !p.is_finite()) {
            return Err(PlaceError::Input("the feature map has non-finite values".into()));
        }
        if sdf.is_empty() {
            return Err(PlaceError::Input("the scene's distance field is empty".into()));
        }
        let contact: Vec<bool> = map.contact.iter().map(|p| *p > 0.5).collect();
        let mut order: Vec<u32> = (0..n as u32).filter(|&i| contact[i as usize]).collect();
        order.extend((0..n as u32).filter(|&i| !contact[i as usize] && i % 3 == 0));
        Ok(Self {
            sdf,
            map,
            obstacles: Vec::new(),
            pivot,
            offsets: vertices.iter().map(|v| *v - pivot).collect(),
            contact,
            order,
            weights,
        })
    }

    /// Adds bodies already placed as obstacles.
    pub fn with_obstacles(mut self, obstacles: Vec<&'a dyn Obstacle>) -> Self {
        self.obstacles = obstacles;
        self
    }

    /// The pivot the motion turns about.
    pub fn pivot(&self) -> Vec3 {
        self.pivot
    }

    /// The number of vertices.
    pub fn len(&self) -> usize {
        self.offsets.len()
    }

    /// Whether the body has no vertices (never: [`Energy::new`] refuses that).
    pub fn is_empty(&self) -> bool {
        self.offsets.is_empty()
    }

    /// Whether vertex `i`'s generated contact probability is above one half (false out of range).
    pub fn in_contact(&self, i: usize) -> bool {
        self.contact.get(i).copied().unwrap_or(false)
    }

    /// The number of generated-contact vertices.
    pub fn contact_count(&self) -> usize {
        self.contact.iter().filter(|c| **c).count()
    }

    /// The weights.
    pub fn weights(&self) -> &EnergyWeights {
        &self.weights
    }

    /// The vertices moved by `rigid`.
    pub fn vertices(&self, rigid: &Rigid) -> Vec<Vec3> {
        self.offsets.iter().map(|o| rigid.apply(*o, self.pivot)).collect()
    }

    /// The obstacles near the moved body's box (padded), so that far ones cost nothing.
    fn near_obstacles(&self, rigid: &Rigid) -> Vec<&'a dyn Obstacle> {
        if self.obstacles.is_empty() {
            return Vec::new();
        }
        let reach = self.offsets.iter().map(|o| o.length()).fold(0.0f32, f32::max);
        let c = self.pivot + rigid.translation;
        self.obstacles
            .iter()
            .copied()
            .filter(|o| {
                let (lo, hi) = o.bounds();
                let q = c.clamp(lo, hi);
                (q - c).length() <= reach + 0.05
            })
            .collect()
    }

    /// The per-vertex smooth residual parts at a moved vertex: the scene distance and
    /// gradient, and the weighted squared terms.
    #[inline]
    fn vertex_terms(&self, i: usize, p: Vec3, obstacles: &[&dyn Obstacle], t: &mut Terms) -> f32 {
        self.vertex_terms_with(i, p, self.sdf.value(p), obstacles, t)
    }

    /// [`Energy::vertex_terms`] with the scene distance `d` at `p` already known.
    #[inline]
    fn vertex_terms_with(
        &self,
        i: usize,
        p: Vec3,
        d: f32,
        obstacles: &[&dyn Obstacle],
        t: &mut Terms,
    ) -> f32 {
        if self.contact[i] {
            t.contact += self.weights.contact * d * d;
            if d < 0.0 {
                t.penetration += self.weights.contact_penetration * d * d;
            }
        } else if d < 0.0 {
            t.penetration += self.weights.penetration * d * d;
        }
        for o in obstacles {
            if let Some((od, _)) = o.inside(p) {
                t.bodies += self.weights.bodies * od * od;
            }
        }
        d
    }

    /// The semantic term alone at a state (what [`Energy::terms`] adds to the smooth ones).
    pub fn semantic(&self, rigid: &Rigid) -> f32 {
        if self.weights.semantic == 0.0 {
            return 0.0;
        }
        let mut ce = 0.0f32;
        for (i, o) in self.offsets.iter().enumerate() {
            let p = rigid.apply(*o, self.pivot);
            let class = if self.sdf.value(p) < CONTACT_DISTANCE { self.sdf.label(p) } else { VOID };
            let class = if (class as usize) < self.map.classes { class } else { VOID };
            ce -= self.map.log_prob(i, class);
        }
        self.weights.semantic * ce
    }

    /// Every term at a state, the semantic one included.
    pub fn terms(&self, rigid: &Rigid) -> Terms {
        let mut t = self.smooth_terms(rigid);
        t.semantic = self.semantic(rigid);
        t
    }

    /// The smooth terms at a state (the semantic term left at 0).
    pub fn smooth_terms(&self, rigid: &Rigid) -> Terms {
        let obstacles = self.near_obstacles(rigid);
        let mut t = Terms::default();
        let vertices = self.vertices(rigid);
        let field = self.sdf.values_and_gradients(&vertices);
        for (i, (&p, &(d, _))) in vertices.iter().zip(&field).enumerate() {
            self.vertex_terms_with(i, p, d, &obstacles, &mut t);
        }
        t
    }

    /// A candidate's score for the search: the full energy (semantic term included) on a
    /// subset of the vertices (every generated-contact vertex and every third other one, which
    /// is enough to rank starting points for the optimiser at a third of the cost), stopping
    /// early (returning a value above `bound`) as soon as the partial sum passes `bound`: every
    /// term is non-negative, so candidates that cannot make the cut are dropped after a few
    /// vertices.
    pub fn score_bounded(&self, rigid: &Rigid, bound: f32) -> f32 {
        // the field is queried a chunk of vertices at a time (the batched query: its cache
        // misses overlap), the sum checked against the bound every 16 vertices as before
        const CHUNK: usize = 32;
        let obstacles = self.near_obstacles(rigid);
        let mut t = Terms::default();
        let w_sem = self.weights.semantic;
        let mut points = [Vec3::ZERO; CHUNK];
        let mut field = [0.0f32; CHUNK];
        for (c, chunk) in self.order.chunks(CHUNK).enumerate() {
            for (p, &i) in points.iter_mut().zip(chunk) {
                *p = rigid.apply(self.offsets[i as usize], self.pivot);
            }
            self.sdf.values_into(&points[..chunk.len()], &mut field[..chunk.len()]);
            for (j, &i) in chunk.iter().enumerate() {
                let (i, p) = (i as usize, points[j]);
                let d = self.vertex_terms_with(i, p, field[j], &obstacles, &mut t);
                if w_sem > 0.0 {
                    let class = if d < CONTACT_DISTANCE { self.sdf.label(p) } else { VOID };
                    let class = if (class as usize) < self.map.classes { class } else { VOID };
                    t.semantic -= w_sem * self.map.log_prob(i, class);
                }
                if (c * CHUNK + j) % 16 == 15 && t.total() > bound {
                    return t.total();
                }
            }
        }
        t.total()
    }

    /// Every term (semantic included) at explicit world positions of the body's vertices (a
    /// body whose pose changed, not only moved).
    pub fn terms_at(&self, vertices: &[Vec3]) -> Terms {
        let mut t = Terms::default();
        let obstacles: Vec<&dyn Obstacle> = self.obstacles.clone();
        for (i, &p) in vertices.iter().enumerate().take(self.offsets.len()) {
            let d = self.vertex_terms(i, p, &obstacles, &mut t);
            if self.weights.semantic > 0.0 {
                let class = if d < CONTACT_DISTANCE { self.sdf.label(p) } else { VOID };
                let class = if (class as usize) < self.map.classes { class } else { VOID };
                t.semantic -= self.weights.semantic * self.map.log_prob(i, class);
            }
        }
        t
    }

    /// The smooth energy's residuals at explicit world positions of the body's vertices (a body
    /// whose pose changed, not only moved): `(vertex, r, ∂r/∂v)` for every active residual, so
    /// that a caller with `∂v/∂θ` can build the Jacobian in other variables. The energy is the
    /// sum of `r²`.
    pub fn residuals_at(&self, vertices: &[Vec3]) -> Vec<(usize, f32, Vec3)> {
        let mut out = Vec::new();
        let sc = self.weights.contact.sqrt();
        let sp = self.weights.penetration.sqrt();
        let spc = self.weights.contact_penetration.sqrt();
        let sb = self.weights.bodies.sqrt();
        let vertices = &vertices[..vertices.len().min(self.offsets.len())];
        let field = self.sdf.values_and_gradients(vertices);
        for (i, (&p, &(d, g))) in vertices.iter().zip(&field).enumerate() {
            if self.contact[i] {
                out.push((i, sc * d, sc * g));
                if d < 0.0 && spc > 0.0 {
                    out.push((i, spc * d, spc * g));
                }
            } else if d < 0.0 {
                out.push((i, sp * d, sp * g));
            }
            for ob in &self.obstacles {
                if let Some((od, og)) = ob.inside(p) {
                    out.push((i, sb * od, sb * og));
                }
            }
        }
        out
    }

    /// The normal equations of the smooth energy at a state. The variables are the
    /// translation and a small rotation `ω` applied on the left about the pivot; the Jacobian
    /// row of a residual `√w · d(v)` is `√w · [∇d, (R o) × ∇d]`.
    pub fn normal_equations(&self, rigid: &Rigid) -> Normal {
        let obstacles = self.near_obstacles(rigid);
        let mut n = Normal::default();
        let add = |r: f32, g: Vec3, arm: Vec3, n: &mut Normal| {
            let w = arm.cross(g);
            let row = [g.x, g.y, g.z, w.x, w.y, w.z];
            for a in 0..6 {
                n.jtr[a] += row[a] * r;
                for b in a..6 {
                    n.jtj[a][b] += row[a] * row[b];
                }
            }
        };
        let sc = self.weights.contact.sqrt();
        let sp = self.weights.penetration.sqrt();
        let sb = self.weights.bodies.sqrt();
        let spc = self.weights.contact_penetration.sqrt();
        let arms: Vec<Vec3> = self.offsets.iter().map(|o| rigid.rotation * *o).collect();
        let points: Vec<Vec3> = arms.iter().map(|a| *a + self.pivot + rigid.translation).collect();
        let field = self.sdf.values_and_gradients(&points);
        for (i, ((&arm, &p), &(d, g))) in arms.iter().zip(&points).zip(&field).enumerate() {
            if self.contact[i] {
                n.terms.contact += self.weights.contact * d * d;
                add(sc * d, sc * g, arm, &mut n);
                if d < 0.0 && spc > 0.0 {
                    n.terms.penetration += self.weights.contact_penetration * d * d;
                    add(spc * d, spc * g, arm, &mut n);
                }
            } else if d < 0.0 {
                n.terms.penetration += self.weights.penetration * d * d;
                add(sp * d, sp * g, arm, &mut n);
            }
            for ob in &obstacles {
                if let Some((od, og)) = ob.inside(p) {
                    n.terms.bodies += self.weights.bodies * od * od;
                    add(sb * od, sb * og, arm, &mut n);
                }
            }
        }
        for a in 0..6 {
            for b in 0..a {
                n.jtj[a][b] = n.jtj[b][a];
            }
        }
        n
    }
}
