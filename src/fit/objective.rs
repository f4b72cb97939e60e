//! The fitting objective (the paper's Eq. 14 and 15) as squared residuals, and a
//! Levenberg-Marquardt solver over the body's translation, global orientation, 63 pose angles
//! and shape.
//!
//! Terms, each a sum of squares (`λ` are [`StageWeights`]):
//! - `E_J`: the re-projection of the keypoints' landmarks, `Σ_i w_i c_i² ρ(|Π(X_i) - x_i|²)` in
//!   pixels, with Geman-McClure's `ρ(s) = σ² s / (σ² + s)` (SMPLify-X's robust data term),
//!   linearised by iteratively reweighted least squares;
//! - `λ_θ E_θ`: the max-mixture pose prior ([`super::prior`]);
//! - `λ_α E_α = λ_α Σ exp(-φ_i)²` over elbows and knees, `φ` the bend about the joint's hinge axis
//!   (positive when it bends the way it can), SMPLify's bending prior;
//! - `λ_β ||β||²`, the shape prior;
//! - `λ_p Σ min(sdf(v), 0)²` over the model-level vertices, the scene penetration term;
//! - the contact term, either POSA's `λ_c Σ_{f_c(v) > 0.5} sdf(v)²` on a sampled feature map,
//!   kept fixed (Eq. 15), or PROX's on its fixed vertex list: `λ_c Σ ρ_c(sdf(v)²)`, Geman-McClure
//!   with `σ_c` = 5 cm (a contact is only snapped when it is close), over the listed vertices whose
//!   normal faces the surface within 45 degrees.
//!
//! The bodies expose posing, not its derivatives, so the Jacobian of the landmarks and vertices in
//! the rotation and shape variables comes from forward differences of the skinned body (one
//! posing per variable, on rayon's threads); in the translation it is the identity.

use super::camera::Camera;
use super::keypoints::{KEYPOINTS, Landmarks};
use super::prior::{POSE_DIM, PosePrior};
use crate::body::{BODY_POSE_JOINTS, Body, BodyError, BodyParams, PosedBody, smplx_joint_index};
use crate::sdf::Sdf;
use glam::{Vec2, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The weights of one stage of the objective.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StageWeights {
    /// λ_θ, the pose prior.
    pub pose: f32,
    /// λ_β, the shape prior.
    pub shape: f32,
    /// λ_α, the elbow and knee bending prior.
    pub bending: f32,
    /// λ_p, the scene penetration term (0: off).
    pub penetration: f32,
    /// λ_c, the contact term (0: off).
    pub contact: f32,
}

/// The value of each term at a state.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Terms {
    /// `E_J` (pixels²).
    pub reprojection: f64,
    /// `λ_θ E_θ`.
    pub pose: f64,
    /// `λ_α E_α`.
    pub bending: f64,
    /// `λ_β ||β||²`.
    pub shape: f64,
    /// `λ_p` penetration.
    pub penetration: f64,
    /// `λ_c` contact.
    pub contact: f64,
}

impl Terms {
    /// The sum of the terms.
    pub fn total(&self) -> f64 {
        self.reprojection + self.pose + self.bending + self.shape + self.penetration + self.contact
    }
}

/// One detected keypoint: its landmark, pixel and weight (`w_i c_i²`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Obs {
    pub landmark: usize,
    pub pixel: Vec2,
    pub weight: f32,
}

/// PROX's fixed contact vertices on a body, with what their normals need.
#[derive(Debug, Clone, PartialEq)]
pub struct ProxContacts {
    /// Indices into the model-level vertex list.
    pub level_index: Vec<usize>,
    /// The same vertices as full-body indices.
    pub vertices: Vec<u32>,
    /// Each vertex's adjacent faces (its normal is their area-weighted mean).
    faces: Vec<Vec<[u32; 3]>>,
    /// +1 if the body's faces wind outwards, -1 if inwards.
    orientation: f32,
}

fn face_normal(v: &[Vec3], f: &[u32; 3]) -> Vec3 {
    let [a, b, c] = f.map(|i| v[i as usize]);
    (b - a).cross(c - a)
}

impl ProxContacts {
    /// PROX's hand-picked contact regions, chosen on our body by region and normal in its
    /// zero-shape T-pose: the soles (foot vertices facing down), the buttocks, the back (torso
    /// vertices facing backwards) and the palms (hand vertices facing down), among the
    /// model-level vertices `level`.
    pub fn for_body(body: &dyn Body, level: &[u32]) -> Result<Self, BodyError> {
        use crate::synth::{Region, body_regions};
        let posed = body.pose(&BodyParams::default())?;
        let regions = body_regions(body)?;
        let v = &posed.vertices;
        let mut adjacent: Vec<Vec<[u32; 3]>> = vec![Vec::new(); v.len()];
        for f in body.faces() {
            for &i in f {
                adjacent[i as usize].push(*f);
            }
        }
        // a vertex whose faces have no area has no normal (and is never a contact vertex)
        let raw = |i: usize| -> Option<Vec3> {
            adjacent[i].iter().map(|f| face_normal(v, f)).sum::<Vec3>().try_normalize()
        };
        // the top of the head faces up on an outward-wound mesh
        let top = (0..v.len()).max_by(|&a, &b| v[a].y.total_cmp(&v[b].y)).unwrap_or(0);
        let orientation = if raw(top).is_none_or(|n| n.y >= 0.0) { 1.0 } else { -1.0 };
        let mut level_index = Vec::new();
        let mut vertices = Vec::new();
        for (k, &i) in level.iter().enumerate() {
            let i = i as usize;
            let Some(n) = raw(i).map(|n| n * orientation) else { continue };
            let keep = match regions.region[i] {
                Region::Foot => n.y < -0.7,
                Region::Buttocks => true,
                Region::TorsoBack => n.z < -0.5,
                Region::Hand => n.y < -0.7,
                _ => false,
            };
            if keep {
                level_index.push(k);
                vertices.push(i as u32);
            }
        }
        let faces = vertices.iter().map(|&i| adjacent[i as usize].clone()).collect();
        Ok(Self { level_index, vertices, faces, orientation })
    }

    /// The outward normal of listed vertex `k` on posed vertices `v` (none where its faces
    /// have collapsed).
    fn normal(&self, k: usize, v: &[Vec3]) -> Option<Vec3> {
        let n = self.faces[k].iter().map(|f| face_normal(v, f)).sum::<Vec3>().try_normalize()?;
        Some(n * self.orientation)
    }
}

/// The contact term in use.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Contact<'a> {
    /// No contact term.
    Off,
    /// POSA: the model-level vertices (indices into the level list) a sampled map puts in
    /// contact.
    Posa(&'a [usize]),
    /// PROX's fixed list, robust, with `σ_c` (metres) and the cosine of the largest angle.
    Prox(&'a ProxContacts, f32, f32),
}

/// The elbows and knees with the axis (in the joint's parent frame at rest) they bend about.
fn hinges() -> [(usize, Vec3); 4] {
    let j = |n: &str| smplx_joint_index(n).expect("a SMPL-X joint");
    [
        (j("left_knee"), Vec3::X),
        (j("right_knee"), Vec3::X),
        (j("left_elbow"), -Vec3::Y),
        (j("right_elbow"), Vec3::Y),
    ]
}

/// The variables: translation (3), global orientation (3), body pose (63), shape (`shapes`).
pub(crate) const T0: usize = 0;
/// The first orientation variable.
pub(crate) const R0: usize = 3;
/// The first pose variable.
pub(crate) const P0: usize = 6;
/// The first shape variable.
pub(crate) const B0: usize = P0 + POSE_DIM;

/// The state vector of a parameter set (betas padded or cut to `shapes`).
pub(crate) fn to_vars(p: &BodyParams, shapes: usize) -> Vec<f64> {
    let mut x = vec![0.0; B0 + shapes];
    for c in 0..3 {
        x[T0 + c] = f64::from(p.transl[c]);
        x[R0 + c] = f64::from(p.global_orient[c]);
    }
    for j in 0..BODY_POSE_JOINTS {
        for c in 0..3 {
            x[P0 + 3 * j + c] = f64::from(p.body_pose[j][c]);
        }
    }
    for k in 0..shapes {
        x[B0 + k] = f64::from(p.betas.get(k).copied().unwrap_or(0.0));
    }
    x
}

/// The parameters of a state vector.
pub(crate) fn to_params(x: &[f64], shapes: usize) -> BodyParams {
    let v = |i: usize| Vec3::new(x[i] as f32, x[i + 1] as f32, x[i + 2] as f32);
    BodyParams {
        transl: v(T0),
        global_orient: v(R0),
        body_pose: std::array::from_fn(|j| v(P0 + 3 * j)),
        betas: (0..shapes).map(|k| x[B0 + k] as f32).collect(),
        ..Default::default()
    }
}

/// One fitting problem: the data, the priors, the scene and the weights of a stage.
pub(crate) struct Problem<'a> {
    pub body: &'a dyn Body,
    pub camera: &'a Camera,
    pub obs: &'a [Obs],
    pub landmarks: &'a Landmarks,
    pub prior: &'a PosePrior,
    pub sdf: Option<&'a Sdf>,
    /// The model-level vertices (full-body indices) the scene terms are evaluated on.
    pub level: &'a [u32],
    pub contact: Contact<'a>,
    pub weights: StageWeights,
    /// Geman-McClure's σ of the re-projection (pixels).
    pub sigma: f32,
    pub shapes: usize,
}

/// Geman-McClure: `ρ(s) = σ² s / (σ² + s)` and `ρ'(s)`.
pub(crate) fn gmof(s: f64, sigma2: f64) -> (f64, f64) {
    let d = sigma2 + s;
    (sigma2 * s / d, sigma2 * sigma2 / (d * d))
}

/// The dense normal equations of a linearisation, with the terms at its state.
pub(crate) struct Normal<T = Terms> {
    pub jtj: Vec<f64>,
    pub jtr: Vec<f64>,
    pub terms: T,
}

/// What [`solve`] minimises: a sum of squared residuals over a body's variables (translation,
/// orientation, pose, shape: [`to_vars`]).
pub(crate) trait Objective {
    /// The value of each term at a state.
    type Terms: Copy + Default;
    /// The number of variables.
    fn vars(&self) -> usize;
    /// Poses a state.
    fn pose(&self, x: &[f64], out: &mut PosedBody) -> Result<(), BodyError>;
    /// The terms at a state whose posed body is `posed`.
    fn terms(&self, x: &[f64], posed: &PosedBody) -> Self::Terms;
    /// The normal equations at a state.
    fn linearise(&self, x: &[f64], posed: &PosedBody) -> Result<Normal<Self::Terms>, BodyError>;
    /// The sum of the terms.
    fn total(terms: &Self::Terms) -> f64;
}

impl Objective for Problem<'_> {
    type Terms = Terms;
    fn vars(&self) -> usize {
        Problem::vars(self)
    }
    fn pose(&self, x: &[f64], out: &mut PosedBody) -> Result<(), BodyError> {
        Problem::pose(self, x, out)
    }
    fn terms(&self, x: &[f64], posed: &PosedBody) -> Terms {
        Problem::terms(self, x, posed)
    }
    fn linearise(&self, x: &[f64], posed: &PosedBody) -> Result<Normal, BodyError> {
        Problem::linearise(self, x, posed)
    }
    fn total(terms: &Terms) -> f64 {
        terms.total()
    }
}

/// Forward differences of a body's points in every variable but the translation (whose
/// derivative is the identity): `points(x + h e_k)` against `base`, one posing per variable on
/// rayon's threads. Column `k - 3` holds the points' derivatives in variable `k`.
pub(crate) fn difference_columns<F>(
    x: &[f64],
    base: &[Vec3],
    points: F,
) -> Result<Vec<Vec<Vec3>>, BodyError>
where
    F: Fn(&[f64], &mut PosedBody) -> Result<Vec<Vec3>, BodyError> + Sync,
{
    (3..x.len())
        .into_par_iter()
        .map_init(PosedBody::default, |scratch, k| {
            let h = if k >= B0 { 1e-2 } else { 1e-3 };
            let mut t = x.to_vec();
            t[k] += h;
            let pts = points(&t, scratch)?;
            let inv = (1.0 / h) as f32;
            Ok(pts.iter().zip(base).map(|(a, b)| (*a - *b) * inv).collect())
        })
        .collect()
}

/// The residual rows of a linearisation, summed into its normal equations as they come.
pub(crate) struct Rows<'a> {
    n: usize,
    jtj: Vec<f64>,
    jtr: Vec<f64>,
    /// The row being built (see [`Rows::add`]).
    pub row: Vec<f64>,
    cols: &'a [Vec<Vec3>],
}

impl<'a> Rows<'a> {
    /// Empty normal equations over `n` variables, with the points' difference columns.
    pub fn new(n: usize, cols: &'a [Vec<Vec3>]) -> Self {
        Rows { n, jtj: vec![0.0; n * n], jtr: vec![0.0; n], row: vec![0.0; n], cols }
    }

    /// The normal equations, their lower triangle filled, with the terms they were made at.
    pub fn finish<T>(self, terms: T) -> Normal<T> {
        let Rows { n, mut jtj, jtr, .. } = self;
        for i in 0..n {
            for j in 0..i {
                jtj[i * n + j] = jtj[j * n + i];
            }
        }
        Normal { jtj, jtr, terms }
    }

    /// Adds the row of a residual `r` that depends on point `p` through `g = dr/dp`.
    pub fn point(&mut self, r: f64, g: Vec3, p: usize) {
        let n = self.n;
        let g64 = g.as_dvec3();
        self.row[..3].copy_from_slice(&g64.to_array());
        for k in 3..n {
            self.row[k] = g64.dot(self.cols[k - 3][p].as_dvec3());
        }
        self.add(r);
    }

    /// Adds the row in `self.row` with residual `r`.
    pub fn add(&mut self, r: f64) {
        let n = self.n;
        for i in 0..n {
            let ri = self.row[i];
            if ri == 0.0 {
                continue;
            }
            self.jtr[i] += ri * r;
            let line = &mut self.jtj[i * n..i * n + n];
            for (j, rj) in self.row.iter().enumerate().skip(i) {
                line[j] += ri * rj;
            }
        }
    }
}

impl Problem<'_> {
    /// The number of variables.
    pub fn vars(&self) -> usize {
        B0 + self.shapes
    }

    /// The landmarks, then the model-level vertices, of a posed body.
    fn points(&self, posed: &PosedBody) -> Vec<Vec3> {
        let mut out = Vec::with_capacity(KEYPOINTS + self.level.len());
        out.extend(self.landmarks.positions(posed));
        if self.sdf.is_some() {
            out.extend(self.level.iter().map(|&i| posed.vertices[i as usize]));
        }
        out
    }

    /// Poses the state.
    pub fn pose(&self, x: &[f64], out: &mut PosedBody) -> Result<(), BodyError> {
        self.body.pose_into(&to_params(x, self.shapes), out)
    }

    /// The terms at a state whose posed body is `posed`.
    pub fn terms(&self, x: &[f64], posed: &PosedBody) -> Terms {
        self.evaluate(x, posed, None)
    }

    /// The normal equations at a state (posing once per rotation and shape variable).
    pub fn linearise(&self, x: &[f64], posed: &PosedBody) -> Result<Normal, BodyError> {
        let base = self.points(posed);
        let cols = difference_columns(x, &base, |t, scratch| {
            self.pose(t, scratch)?;
            Ok(self.points(scratch))
        })?;
        let mut rows = Rows::new(self.vars(), &cols);
        let terms = self.evaluate(x, posed, Some(&mut rows));
        Ok(rows.finish(terms))
    }

    /// The terms, and with `rows` their residual rows (IRLS weights at this state).
    fn evaluate(&self, x: &[f64], posed: &PosedBody, mut rows: Option<&mut Rows>) -> Terms {
        let pts = self.points(posed);
        let w = &self.weights;
        let mut t = Terms::default();
        // re-projection
        let s2 = f64::from(self.sigma) * f64::from(self.sigma);
        for o in self.obs {
            let wt = f64::from(o.weight);
            match self.camera.project_with_jacobian(pts[o.landmark]) {
                Some((uv, du, dv)) => {
                    let e = (uv - o.pixel).as_dvec2();
                    let (rho, drho) = gmof(e.length_squared(), s2);
                    t.reprojection += wt * rho;
                    if let Some(r) = rows.as_deref_mut() {
                        let s = (wt * drho).sqrt();
                        r.point(s * e.x, du * s as f32, o.landmark);
                        r.point(s * e.y, dv * s as f32, o.landmark);
                    }
                }
                // behind the camera: the robust term's ceiling, no gradient
                None => t.reprojection += wt * s2,
            }
        }
        let (pose, bending, shape) =
            regularisers(x, self.prior, w, self.shapes, rows.as_deref_mut());
        t.pose = pose;
        t.bending = bending;
        t.shape = shape;
        // the scene
        let Some(sdf) = self.sdf else { return t };
        let level = &pts[KEYPOINTS..];
        let field = sdf.values_and_gradients(level);
        if w.penetration > 0.0 {
            let sp = f64::from(w.penetration).sqrt();
            for (i, &(d, g)) in field.iter().enumerate() {
                if d < 0.0 {
                    let res = sp * f64::from(d);
                    t.penetration += res * res;
                    if let Some(r) = rows.as_deref_mut() {
                        r.point(res, g * sp as f32, KEYPOINTS + i);
                    }
                }
            }
        }
        if w.contact > 0.0 {
            let sc = f64::from(w.contact).sqrt();
            match self.contact {
                Contact::Off => {}
                Contact::Posa(set) => {
                    for &i in set {
                        let (d, g) = field[i];
                        let res = sc * f64::from(d);
                        t.contact += res * res;
                        if let Some(r) = rows.as_deref_mut() {
                            r.point(res, g * sc as f32, KEYPOINTS + i);
                        }
                    }
                }
                Contact::Prox(list, sigma, cos) => {
                    let sig2 = f64::from(sigma) * f64::from(sigma);
                    for (k, &i) in list.level_index.iter().enumerate() {
                        let (d, g) = field[i];
                        // the vertex must face the surface: its normal against the field's
                        // (no normal, or no gradient where the field is flat: no contact)
                        let (Some(n), Some(gn)) =
                            (list.normal(k, &posed.vertices), g.try_normalize())
                        else {
                            continue;
                        };
                        if n.dot(gn) > -cos {
                            continue;
                        }
                        let d = f64::from(d);
                        let (rho, drho) = gmof(d * d, sig2);
                        t.contact += f64::from(w.contact) * rho;
                        if let Some(r) = rows.as_deref_mut() {
                            let s = sc * drho.sqrt();
                            r.point(s * d, g * s as f32, KEYPOINTS + i);
                        }
                    }
                }
            }
        }
        t
    }
}

/// The priors on a state, each weighted by `w` (`λ_θ E_θ`, `λ_α E_α`, `λ_β ||β||²`), with
/// their rows where `rows` is given.
pub(crate) fn regularisers(
    x: &[f64],
    prior: &PosePrior,
    w: &StageWeights,
    shapes: usize,
    mut rows: Option<&mut Rows>,
) -> (f64, f64, f64) {
    // pose prior
    let pose = &x[P0..P0 + POSE_DIM];
    let (k, _) = prior.best(pose);
    let pose_energy = f64::from(w.pose) * prior.energy_of(pose);
    if let Some(r) = rows.as_deref_mut() {
        let c = &prior.components[k];
        let white = c.whiten(pose);
        let sw = f64::from(w.pose).sqrt();
        for (i, wi) in white.iter().enumerate() {
            r.row.iter_mut().for_each(|v| *v = 0.0);
            for j in 0..=i {
                r.row[P0 + j] = sw * c.whitening[i * POSE_DIM + j];
            }
            r.add(sw * wi);
        }
    }
    // bending
    let mut bending = 0.0;
    let sb = f64::from(w.bending).sqrt();
    for (j, axis) in hinges() {
        let at = P0 + 3 * (j - 1);
        let a = axis.as_dvec3();
        let flex = a.x * x[at] + a.y * x[at + 1] + a.z * x[at + 2];
        let res = sb * (-flex).exp();
        bending += res * res;
        if let Some(r) = rows.as_deref_mut() {
            r.row.iter_mut().for_each(|v| *v = 0.0);
            for c in 0..3 {
                r.row[at + c] = -res * a[c];
            }
            r.add(res);
        }
    }
    // shape
    let mut shape = 0.0;
    let ss = f64::from(w.shape).sqrt();
    for k in 0..shapes {
        let res = ss * x[B0 + k];
        shape += res * res;
        if let Some(r) = rows.as_deref_mut() {
            r.row.iter_mut().for_each(|v| *v = 0.0);
            r.row[B0 + k] = ss;
            r.add(res);
        }
    }
    (pose_energy, bending, shape)
}

/// How the solver runs.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Solve {
    pub iterations: usize,
    /// Stop when an accepted step lowers the energy by less than this fraction.
    pub tolerance: f64,
}

/// What a solve did.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Solved<T = Terms> {
    pub terms: T,
    pub iterations: usize,
    pub posings: usize,
    pub cancelled: bool,
}

/// Solves `a x = b` for a symmetric positive definite `a` (n x n, row-major).
fn solve_spd(a: &[f64], b: &[f64]) -> Option<Vec<f64>> {
    let n = b.len();
    let l = super::prior::cholesky(a, n)?;
    let mut y = vec![0.0; n];
    for i in 0..n {
        let s: f64 = (0..i).map(|k| l[i * n + k] * y[k]).sum();
        y[i] = (b[i] - s) / l[i * n + i];
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|k| l[k * n + i] * x[k]).sum();
        x[i] = (y[i] - s) / l[i * n + i];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Clamps a step: translation to 0.25 m, each rotation vector to 0.3 rad, each shape
/// coefficient to 0.5 (and the shape to ±3).
fn clamp_step(x: &[f64], d: &mut [f64]) {
    let clamp3 = |d: &mut [f64], max: f64| {
        let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if l > max {
            d.iter_mut().for_each(|v| *v *= max / l);
        }
    };
    clamp3(&mut d[T0..T0 + 3], 0.25);
    for j in 0..=BODY_POSE_JOINTS {
        let at = R0 + 3 * j;
        clamp3(&mut d[at..at + 3], 0.3);
    }
    for k in B0..d.len() {
        d[k] = d[k].clamp(-0.5, 0.5);
        d[k] = (x[k] + d[k]).clamp(-3.0, 3.0) - x[k];
    }
}

/// Levenberg-Marquardt from `x` (updated in place, with `posed` its posed body).
/// `on_iteration` sees the terms after every accepted step and returns `false` to cancel.
pub(crate) fn solve<O: Objective>(
    problem: &O,
    x: &mut Vec<f64>,
    posed: &mut PosedBody,
    settings: &Solve,
    on_iteration: &mut dyn FnMut(&O::Terms) -> bool,
) -> Result<Solved<O::Terms>, BodyError> {
    let n = problem.vars();
    problem.pose(x, posed)?;
    let mut out = Solved { posings: 1, ..Default::default() };
    let mut lambda = 1e-3;
    let mut trial_posed = PosedBody::default();
    let mut terms = problem.terms(x, posed);
    for it in 0..settings.iterations {
        out.iterations = it + 1;
        let normal = problem.linearise(x, posed)?;
        out.posings += n - 3;
        terms = normal.terms;
        let e = O::total(&terms);
        let mut accepted = false;
        for _ in 0..8 {
            let mut a = normal.jtj.clone();
            for i in 0..n {
                a[i * n + i] += lambda * (normal.jtj[i * n + i] + 1e-6);
            }
            let b: Vec<f64> = normal.jtr.iter().map(|v| -v).collect();
            let Some(mut d) = solve_spd(&a, &b) else {
                lambda *= 10.0;
                continue;
            };
            clamp_step(x, &mut d);
            let trial: Vec<f64> = x.iter().zip(&d).map(|(a, b)| a + b).collect();
            problem.pose(&trial, &mut trial_posed)?;
            out.posings += 1;
            let tt = problem.terms(&trial, &trial_posed);
            let te = O::total(&tt);
            if te.is_finite() && te < e {
                *x = trial;
                std::mem::swap(posed, &mut trial_posed);
                terms = tt;
                lambda = (lambda / 3.0).max(1e-7);
                accepted = e - te > settings.tolerance * e.abs().max(1e-9);
                if !on_iteration(&terms) {
                    out.cancelled = true;
                    out.terms = terms;
                    return Ok(out);
                }
                break;
            }
            lambda *= 4.0;
        }
        if !accepted {
            break;
        }
    }
    out.terms = terms;
    Ok(out)
}
