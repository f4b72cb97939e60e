//! A body proxy fitted to a posed, clothed scan (`posa fit-scan`): the body's translation,
//! orientation, 21 body joints and shape, so that the body lies inside the clothing and follows
//! the scan's surface where skin shows.
//!
//! Terms (distances in metres; `N_b` body points, `N_s` scan points):
//! - **outside**, `λ_o / N_b Σ max(d_b, 0)²`: `d_b` is a body point's signed distance to the
//!   scan's surface, positive outside (by the nearest triangle's side). The body stays inside
//!   the clothing.
//! - **skin**, `λ_s / N_b Σ ρ_s(min(d_b, 0)²)`, Geman-McClure with `σ_s`: body points just inside
//!   the scan are drawn onto it (bare skin, tight clothes); under loose clothing `ρ` saturates
//!   and they are left alone.
//! - **cover**, `λ_c / N_s Σ ρ_c(e_s²)`, Geman-McClure with `σ_c`, and `λ_o / N_s e_s²` where
//!   `e_s < 0`: `e_s` is a scan point's offset from its nearest body point along that point's
//!   normal. Every part of the scan has body under it (arms in the sleeves, legs in the
//!   trousers), and no part of the scan is inside the body. A coat's hem or a hood is far from
//!   any body point, so `ρ_c` lets it be.
//! - the pose prior, the elbow and knee bending prior and the shape prior of the monocular fit
//!   ([`super::objective::regularisers`]).
//!
//! Nearest points are found again at every linearisation (ICP), and the Jacobian comes from
//! forward differences of the skinned body, as in [`super::objective`].
//!
//! Starts: every library pose and mirror image ([`crate::synth::variants`]) at 8 headings about
//! +Y is moved onto the scan's centroid and scored by both one-sided mean distances on a few
//! points; the best few are solved with a strong pose prior, and the best of those again with
//! a weak one.

use super::FitError;
use super::objective::{
    B0, Normal, Objective, Rows, Solve, StageWeights, difference_columns, gmof, regularisers,
    solve, to_params, to_vars,
};
use super::prior::PosePrior;
use crate::body::{BODY_POSE_JOINTS, Body, BodyError, BodyParams, PosedBody};
use crate::bvh::TriangleBvh;
use glam::{Quat, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

/// How a scan is fitted.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ScanFitSettings {
    /// Starts solved after the rigid search.
    pub starts: usize,
    /// Levenberg-Marquardt iterations with the strong pose prior, per start.
    pub first_iterations: usize,
    /// Iterations with the weak pose prior, on the best start.
    pub final_iterations: usize,
    /// About how many body points the terms use (spread evenly over the body).
    pub body_points: usize,
    /// Points sampled on the scan's surface (area-weighted, seeded).
    pub scan_points: usize,
    /// Shape coefficients fitted.
    pub shapes: usize,
    /// λ_θ in the first and the final rounds.
    pub pose: [f32; 2],
    /// λ_β.
    pub shape: f32,
    /// λ_α.
    pub bending: f32,
    /// λ_o, body outside the scan and scan inside the body.
    pub outside: f32,
    /// λ_s, body points drawn onto the scan where it is close.
    pub skin: f32,
    /// σ_s (metres).
    pub skin_sigma: f32,
    /// λ_c, scan points covering body.
    pub cover: f32,
    /// σ_c in the first and the final rounds (metres): wide first, so that a limb far from
    /// its sleeve is drawn into it, then narrow, so that loose parts let the body be.
    pub cover_sigma: [f32; 2],
    /// Seeds the scan's surface samples.
    pub seed: u64,
}

impl Default for ScanFitSettings {
    fn default() -> Self {
        Self {
            starts: 6,
            first_iterations: 8,
            final_iterations: 14,
            body_points: 900,
            scan_points: 1200,
            shapes: 8,
            pose: [6.0, 1.0],
            shape: 2.0,
            bending: 2.0,
            outside: 1.2e7,
            skin: 3.0e6,
            skin_sigma: 0.015,
            cover: 3.0e6,
            cover_sigma: [0.15, 0.04],
            seed: 0,
        }
    }
}

/// How well a fitted body sits in its scan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScanFitError {
    /// The mean distance from the scan's surface to the body's (metres).
    pub mean_scan_to_body: f32,
    /// Its median (metres): loose parts (a coat's hem, a hood) move the mean, not this.
    pub median_scan_to_body: f32,
    /// The share of body points more than 5 mm outside the scan.
    pub outside_share: f32,
}

/// A fitted proxy.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ScanFit {
    /// The body's parameters, in the scan's frame.
    pub params: BodyParams,
    /// The library pose (or mirror image) it started from.
    pub start: String,
    /// How well it fits.
    pub error: ScanFitError,
    /// The objective's value at the end.
    pub energy: f64,
    /// Seconds the fit took.
    pub seconds: f32,
}

/// The value of each term of the scan objective.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ScanTerms {
    /// Body outside the scan, scan inside the body.
    pub outside: f64,
    /// Body points drawn onto the scan.
    pub skin: f64,
    /// Scan points covering body.
    pub cover: f64,
    /// `λ_θ E_θ`.
    pub pose: f64,
    /// `λ_α E_α`.
    pub bending: f64,
    /// `λ_β ||β||²`.
    pub shape: f64,
}

impl ScanTerms {
    /// The sum of the terms.
    pub fn total(&self) -> f64 {
        self.outside + self.skin + self.cover + self.pose + self.bending + self.shape
    }
}

/// A scan as the fit reads it: its surface for nearest-point queries, the face normals
/// (outwards) and samples on it.
struct Target {
    bvh: TriangleBvh,
    normals: Vec<Vec3>,
    samples: Vec<Vec3>,
    centroid: Vec3,
}

/// The tallest or widest a scan of one person may be (metres).
const MAX_EXTENT: f32 = 3.0;

impl Target {
    fn new(
        path: &Path,
        vertices: &[Vec3],
        triangles: &[[u32; 3]],
        samples: usize,
        seed: u64,
    ) -> Result<Self, FitError> {
        let bad =
            |problem: String| FitError::Input(format!("the scan {}: {problem}", path.display()));
        if let Some(i) = vertices.iter().position(|v| !v.is_finite()) {
            return Err(bad(format!("vertex {i} is not finite ({})", vertices[i])));
        }
        let n = vertices.len() as u32;
        let tris: Vec<[u32; 3]> = triangles
            .iter()
            .copied()
            .filter(|t| t.iter().all(|&i| i < n))
            .filter(|t| {
                let [a, b, c] = t.map(|i| vertices[i as usize]);
                (b - a).cross(c - a).length() > 1e-12
            })
            .collect();
        if tris.is_empty() {
            return Err(bad("it has no triangles with area: there is nothing to fit".into()));
        }
        let (lo, hi) = tris.iter().flatten().fold((Vec3::MAX, Vec3::MIN), |(lo, hi), &i| {
            (lo.min(vertices[i as usize]), hi.max(vertices[i as usize]))
        });
        let extent = (hi - lo).max_element();
        if extent > MAX_EXTENT {
            return Err(bad(format!(
                "it is {extent:.1} m across; a scan of one person is at most {MAX_EXTENT} m. Is it \
                 a whole room, or in other units (--scale)?"
            )));
        }
        if extent < 0.3 {
            return Err(bad(format!(
                "it is {:.0} mm across, too small for a person; is it in other units (--scale)?",
                extent * 1000.0
            )));
        }
        let areas: Vec<f32> = tris
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| vertices[i as usize]);
                0.5 * (b - a).cross(c - a).length()
            })
            .collect();
        let area: f32 = areas.iter().sum();
        let middle = tris
            .iter()
            .zip(&areas)
            .map(|(t, a)| t.iter().map(|&i| vertices[i as usize]).sum::<Vec3>() * (a / 3.0))
            .sum::<Vec3>()
            / area;
        // outwards: a closed surface's signed volume is positive whatever the origin; an open
        // one's (a scan with holes, a coat's tube) nearly so about its own middle
        let volume: f32 = tris
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| vertices[i as usize] - middle);
                a.dot(b.cross(c)) / 6.0
            })
            .sum();
        let flip = if volume < 0.0 { -1.0 } else { 1.0 };
        let normals: Vec<Vec3> = tris
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| vertices[i as usize]);
                (b - a).cross(c - a).normalize() * flip
            })
            .collect();
        let samples = area_samples(vertices, &tris, &areas, samples, seed);
        let centroid = samples.iter().copied().sum::<Vec3>() / samples.len() as f32;
        let bvh = TriangleBvh::build(vertices, &tris);
        Ok(Self { bvh, normals, samples, centroid })
    }

    /// A point's signed distance to the scan (positive outside) and its derivative in the
    /// point; `None` beyond half a metre.
    fn signed(&self, p: Vec3) -> Option<(f32, Vec3)> {
        let n = self.bvh.nearest(p, 0.5)?;
        let normal = self.normals[n.triangle as usize];
        let off = p - n.point;
        let side = if off.dot(normal) >= 0.0 { 1.0 } else { -1.0 };
        let grad = if n.distance > 1e-5 { off / n.distance * side } else { normal };
        Some((n.distance * side, grad))
    }
}

/// `count` points on the triangles, each triangle chosen in proportion to its area (seeded,
/// stratified over the cumulative area so that the samples spread evenly).
fn area_samples(
    vertices: &[Vec3],
    tris: &[[u32; 3]],
    areas: &[f32],
    count: usize,
    seed: u64,
) -> Vec<Vec3> {
    let total: f64 = areas.iter().map(|&a| f64::from(a)).sum();
    let mut state = crate::seed::stream(seed, 0x5ca7);
    let mut uniform =
        || (crate::seed::splitmix_next(&mut state) >> 11) as f64 / (1u64 << 53) as f64;
    let mut out = Vec::with_capacity(count);
    let (mut t, mut acc) = (0usize, f64::from(areas[0]));
    for k in 0..count {
        let target = (k as f64 + uniform()) / count as f64 * total;
        while acc < target && t + 1 < tris.len() {
            t += 1;
            acc += f64::from(areas[t]);
        }
        let [a, b, c] = tris[t].map(|i| vertices[i as usize]);
        let (mut u, mut v) = (uniform() as f32, uniform() as f32);
        if u + v > 1.0 {
            (u, v) = (1.0 - u, 1.0 - v);
        }
        out.push(a + (b - a) * u + (c - a) * v);
    }
    out
}

/// The body points the terms use: about `count` vertices spread evenly over the rest body (one
/// per cell of a grid), with the triangles around each for its normal.
struct BodyPoints {
    index: Vec<u32>,
    around: Vec<Vec<[u32; 3]>>,
}

impl BodyPoints {
    fn new(body: &dyn Body, count: usize) -> Self {
        let rest = body.template();
        let faces = body.faces();
        let area: f32 = faces
            .iter()
            .map(|f| {
                let [a, b, c] = f.map(|i| rest[i as usize]);
                0.5 * (b - a).cross(c - a).length()
            })
            .sum();
        let cell = (area / count.max(1) as f32).sqrt().max(1e-3);
        let mut chosen: std::collections::BTreeMap<[i32; 3], u32> = Default::default();
        for (i, v) in rest.iter().enumerate() {
            let key = (*v / cell).floor().as_ivec3().to_array();
            chosen.entry(key).or_insert(i as u32);
        }
        let index: Vec<u32> = chosen.into_values().collect();
        let mut slot = vec![usize::MAX; rest.len()];
        for (k, &i) in index.iter().enumerate() {
            slot[i as usize] = k;
        }
        let mut around = vec![Vec::new(); index.len()];
        for f in faces {
            for &i in f {
                if slot[i as usize] != usize::MAX {
                    around[slot[i as usize]].push(*f);
                }
            }
        }
        Self { index, around }
    }

    fn positions(&self, posed: &PosedBody) -> Vec<Vec3> {
        self.index.iter().map(|&i| posed.vertices[i as usize]).collect()
    }

    /// Unit normals at the points (the area-weighted mean of the faces around; the body's
    /// faces wind outwards).
    fn normals(&self, posed: &PosedBody) -> Vec<Vec3> {
        let v = &posed.vertices;
        self.around
            .iter()
            .map(|fs| {
                let n: Vec3 = fs
                    .iter()
                    .map(|f| {
                        let [a, b, c] = f.map(|i| v[i as usize]);
                        (b - a).cross(c - a)
                    })
                    .sum();
                n.try_normalize().unwrap_or(Vec3::Y)
            })
            .collect()
    }
}

/// The objective of one round.
struct ScanProblem<'a> {
    body: &'a dyn Body,
    prior: &'a PosePrior,
    target: &'a Target,
    points: &'a BodyPoints,
    settings: &'a ScanFitSettings,
    weights: StageWeights,
    /// σ_c of this round.
    cover_sigma: f32,
}

impl ScanProblem<'_> {
    fn evaluate(&self, x: &[f64], posed: &PosedBody, mut rows: Option<&mut Rows>) -> ScanTerms {
        let s = self.settings;
        let pts = self.points.positions(posed);
        let normals = self.points.normals(posed);
        let mut t = ScanTerms::default();
        // body -> scan
        let nb = pts.len() as f64;
        let wo_b = f64::from(s.outside) / nb;
        let ws_b = f64::from(s.skin) / nb;
        let s2_skin = f64::from(s.skin_sigma).powi(2);
        let field: Vec<Option<(f32, Vec3)>> =
            pts.par_iter().map(|p| self.target.signed(*p)).collect();
        for (i, f) in field.iter().enumerate() {
            let Some((d, g)) = *f else { continue };
            let d = f64::from(d);
            if d > 0.0 {
                t.outside += wo_b * d * d;
                if let Some(r) = rows.as_deref_mut() {
                    let sw = wo_b.sqrt();
                    r.point(sw * d, g * sw as f32, i);
                }
            } else {
                let (rho, drho) = gmof(d * d, s2_skin);
                t.skin += ws_b * rho;
                if let Some(r) = rows.as_deref_mut() {
                    let sw = (ws_b * drho).sqrt();
                    r.point(sw * d, g * sw as f32, i);
                }
            }
        }
        // scan -> body
        let ns = self.target.samples.len() as f64;
        let wo_s = f64::from(s.outside) / ns;
        let wc_s = f64::from(s.cover) / ns;
        let s2_cover = f64::from(self.cover_sigma).powi(2);
        let nearest: Vec<usize> = self
            .target
            .samples
            .par_iter()
            .map(|q| {
                let mut best = (f32::INFINITY, 0);
                for (j, p) in pts.iter().enumerate() {
                    let d = p.distance_squared(*q);
                    if d < best.0 {
                        best = (d, j);
                    }
                }
                best.1
            })
            .collect();
        for (q, &j) in self.target.samples.iter().zip(&nearest) {
            let n = normals[j];
            let e = f64::from(n.dot(*q - pts[j]));
            // de/dp_j = -n; far from the body the sign of `e` says little (a point beside a
            // concave part), so only a near point behind the surface counts as inside
            if e < 0.0 && q.distance_squared(pts[j]) < INSIDE_REACH * INSIDE_REACH {
                t.outside += wo_s * e * e;
                if let Some(r) = rows.as_deref_mut() {
                    let sw = wo_s.sqrt();
                    r.point(sw * e, -n * sw as f32, j);
                }
            } else {
                let (rho, drho) = gmof(e * e, s2_cover);
                t.cover += wc_s * rho;
                if let Some(r) = rows.as_deref_mut() {
                    let sw = (wc_s * drho).sqrt();
                    r.point(sw * e, -n * sw as f32, j);
                }
            }
        }
        let (pose, bending, shape) = regularisers(x, self.prior, &self.weights, s.shapes, rows);
        t.pose = pose;
        t.bending = bending;
        t.shape = shape;
        t
    }
}

impl Objective for ScanProblem<'_> {
    type Terms = ScanTerms;

    fn vars(&self) -> usize {
        B0 + self.settings.shapes
    }

    fn pose(&self, x: &[f64], out: &mut PosedBody) -> Result<(), BodyError> {
        self.body.pose_into(&to_params(x, self.settings.shapes), out)
    }

    fn terms(&self, x: &[f64], posed: &PosedBody) -> ScanTerms {
        self.evaluate(x, posed, None)
    }

    fn linearise(&self, x: &[f64], posed: &PosedBody) -> Result<Normal<ScanTerms>, BodyError> {
        let base = self.points.positions(posed);
        let cols = difference_columns(x, &base, |t, scratch| {
            self.pose(t, scratch)?;
            Ok(self.points.positions(scratch))
        })?;
        let mut rows = Rows::new(self.vars(), &cols);
        let terms = self.evaluate(x, posed, Some(&mut rows));
        Ok(rows.finish(terms))
    }

    fn total(terms: &ScanTerms) -> f64 {
        terms.total()
    }
}

/// How far behind the body's surface a scan point may be and still be read as inside the body
/// (metres).
const INSIDE_REACH: f32 = 0.03;

/// A rigid start: its score, the pose's name, the parameters.
type Scored = (f32, String, BodyParams);

/// Headings tried per library pose.
const HEADINGS: usize = 8;

/// A fitted body with half its scan farther than this fits nothing (metres): clothing is a few
/// centimetres thick, and loose parts (a coat's hem, a hood) are a small share of it.
const NO_FIT: f32 = 0.06;

/// Fits body proxies to clothed scans.
pub struct ScanFitter<'a> {
    body: &'a dyn Body,
    prior: &'a PosePrior,
    points: BodyPoints,
    /// The library poses and mirror images a fit starts from: (name, orientation, pose).
    starts: Vec<(String, Vec3, [Vec3; BODY_POSE_JOINTS])>,
}

impl<'a> ScanFitter<'a> {
    /// A fitter for `body` starting from the bundled library's poses, about `body_points`
    /// points on the body.
    pub fn new(
        body: &'a dyn Body,
        prior: &'a PosePrior,
        body_points: usize,
    ) -> Result<Self, FitError> {
        let lib =
            crate::pose::PoseLibrary::designed().map_err(|e| FitError::Input(e.to_string()))?;
        let starts = crate::synth::variants(&lib)
            .into_iter()
            .map(|v| (v.name, v.global_orient, v.body_pose))
            .collect();
        Ok(Self { body, prior, points: BodyPoints::new(body, body_points), starts })
    }

    /// Fits the body to the scan at `path` (its vertices and triangles in metres, +Y up);
    /// `progress` sees the fraction done. A scan with nothing a person could be, or one no
    /// library pose comes near, is refused with an error naming the file.
    pub fn fit(
        &self,
        path: &Path,
        vertices: &[Vec3],
        triangles: &[[u32; 3]],
        settings: &ScanFitSettings,
        progress: &mut dyn FnMut(f32),
    ) -> Result<ScanFit, FitError> {
        let fit = self.fit_any(path, vertices, triangles, settings, progress)?;
        if fit.error.median_scan_to_body > NO_FIT {
            return Err(FitError::Input(format!(
                "the scan {}: no library pose comes near it (half the scan is more than {:.0} mm \
                 from the best fit); is it a person, in metres and +Y up?",
                path.display(),
                fit.error.median_scan_to_body * 1000.0
            )));
        }
        Ok(fit)
    }

    /// [`ScanFitter::fit`] without refusing a poor fit (the evaluation scores every case).
    pub fn fit_any(
        &self,
        path: &Path,
        vertices: &[Vec3],
        triangles: &[[u32; 3]],
        settings: &ScanFitSettings,
        progress: &mut dyn FnMut(f32),
    ) -> Result<ScanFit, FitError> {
        let t0 = Instant::now();
        let target = Target::new(path, vertices, triangles, settings.scan_points, settings.seed)?;
        let body_err = |e: BodyError| FitError::Input(format!("the scan {}: {e}", path.display()));
        let starts = self.rigid_starts(&target).map_err(body_err)?;
        progress(0.1);
        let problem = |round: usize| ScanProblem {
            body: self.body,
            prior: self.prior,
            target: &target,
            points: &self.points,
            settings,
            cover_sigma: settings.cover_sigma[round],
            weights: StageWeights {
                pose: settings.pose[round],
                shape: settings.shape,
                bending: settings.bending,
                penetration: 0.0,
                contact: 0.0,
            },
        };
        let first = Solve { iterations: settings.first_iterations, tolerance: 1e-4 };
        let last = Solve { iterations: settings.final_iterations, tolerance: 1e-5 };
        let kept = starts.len().min(settings.starts.max(1));
        let mut best: Option<(f64, Vec<f64>, String)> = None;
        for (k, (name, params)) in starts.into_iter().take(kept).enumerate() {
            let mut x = to_vars(&params, settings.shapes);
            let mut posed = PosedBody::default();
            let r =
                solve(&problem(0), &mut x, &mut posed, &first, &mut |_| true).map_err(body_err)?;
            let e = r.terms.total();
            if best.as_ref().is_none_or(|b| e < b.0) {
                best = Some((e, x, name));
            }
            progress(0.1 + 0.5 * (k + 1) as f32 / kept as f32);
        }
        let Some((_, mut x, start)) = best else {
            return Err(FitError::Input(format!("the scan {}: no start to fit", path.display())));
        };
        let mut posed = PosedBody::default();
        let final_problem = problem(1);
        let mut done = 0usize;
        let r = solve(&final_problem, &mut x, &mut posed, &last, &mut |_| {
            done += 1;
            progress(0.6 + 0.4 * done as f32 / settings.final_iterations.max(1) as f32);
            true
        })
        .map_err(body_err)?;
        let params = to_params(&x, settings.shapes);
        let error = self.error_of(&target, &posed);
        progress(1.0);
        Ok(ScanFit {
            params,
            start,
            error,
            energy: r.terms.total(),
            seconds: t0.elapsed().as_secs_f32(),
        })
    }

    /// The library poses at every heading, moved onto the scan's centroid, best first, by
    /// the mean of both one-sided distances on a subset of points.
    fn rigid_starts(&self, target: &Target) -> Result<Vec<(String, BodyParams)>, BodyError> {
        let few_scan: Vec<Vec3> = target.samples.iter().step_by(4).copied().collect();
        let stride = (self.points.index.len() / 250).max(1);
        let scored: Result<Vec<Vec<Scored>>, BodyError> = self
            .starts
            .par_iter()
            .map(|(name, orient, pose)| {
                let params =
                    BodyParams { global_orient: *orient, body_pose: *pose, ..Default::default() };
                let posed = self.body.pose(&params)?;
                let pelvis = posed.joints[0];
                let pts: Vec<Vec3> =
                    self.points.positions(&posed).into_iter().step_by(stride).collect();
                let mut out = Vec::with_capacity(HEADINGS);
                for h in 0..HEADINGS {
                    let yaw =
                        Quat::from_rotation_y(h as f32 * std::f32::consts::TAU / HEADINGS as f32);
                    let turned: Vec<Vec3> =
                        pts.iter().map(|p| yaw * (*p - pelvis) + pelvis).collect();
                    let c = turned.iter().copied().sum::<Vec3>() / turned.len() as f32;
                    let shift = target.centroid - c;
                    let moved: Vec<Vec3> = turned.iter().map(|p| *p + shift).collect();
                    let body_to_scan: f32 = moved
                        .iter()
                        .map(|p| target.signed(*p).map_or(0.5, |(d, _)| d.abs()))
                        .sum::<f32>()
                        / moved.len() as f32;
                    let scan_to_body: f32 = few_scan
                        .iter()
                        .map(|q| {
                            moved
                                .iter()
                                .map(|p| p.distance_squared(*q))
                                .fold(f32::INFINITY, f32::min)
                                .sqrt()
                        })
                        .sum::<f32>()
                        / few_scan.len() as f32;
                    let mut p = params.clone();
                    p.global_orient =
                        crate::synth::axis_angle(yaw * Quat::from_scaled_axis(*orient));
                    p.transl = shift;
                    out.push((body_to_scan + scan_to_body, name.clone(), p));
                }
                Ok(out)
            })
            .collect();
        let mut all: Vec<Scored> = scored?.into_iter().flatten().collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0));
        Ok(all.into_iter().map(|(_, n, p)| (n, p)).collect())
    }

    /// The fit's error: the mean distance from the scan's samples to the posed body's surface,
    /// its median, and the share of body points more than 5 mm outside the scan.
    fn error_of(&self, target: &Target, posed: &PosedBody) -> ScanFitError {
        let bvh = TriangleBvh::build(&posed.vertices, self.body.faces());
        let mut d: Vec<f32> = target
            .samples
            .par_iter()
            .map(|q| bvh.nearest(*q, 1.0).map_or(1.0, |n| n.distance))
            .collect();
        let mean = d.iter().sum::<f32>() / d.len() as f32;
        let median = crate::math::quantile(&mut d, 0.5).unwrap_or(f32::INFINITY);
        let pts = self.points.positions(posed);
        let outside =
            pts.par_iter().filter(|p| target.signed(**p).is_none_or(|(d, _)| d > 0.005)).count();
        let outside_share = outside as f32 / pts.len() as f32;
        ScanFitError { mean_scan_to_body: mean, median_scan_to_body: median, outside_share }
    }
}
