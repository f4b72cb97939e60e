//! Monocular pose estimation in a known scene (the paper's second application, Sec. 4.3 "Monocular
//! Pose Estimation with HSI", Eq. 14-15).
//!
//! Given a scene, a calibrated camera ([`Camera`]) and one person's 2D keypoints (OpenPose
//! BODY_25, [`Keypoints`]), [`Fitter::fit`] finds the body's shape, pose, global orientation and
//! translation:
//! 1. **starts**: every library pose (and mirror image) at 8 headings is moved rigidly to fit
//!    the keypoints (depth from similar triangles, then Gauss-Newton on the rigid motion); the
//!    best few go on;
//! 2. **stage 1**, SMPLify-X style (Eq. 14): robust confidence-weighted re-projection, the
//!    Gaussian-mixture pose prior ([`prior`], standing in for VPoser), the elbow and knee
//!    bending prior, the shape prior and, with a scene, the scene penetration term; three
//!    rounds with the pose prior's weight lowered after the first, as SMPLify-X anneals (but
//!    not as far: [`FitSettings::pose`]), the penetration term in the last
//!    ([`FitSettings::penetration_rounds`]);
//! 3. **stage 2** (Eq. 15), with a contact mode: POSA samples a feature map for the stage-1 body
//!    ([`PosaModel::sample`]), keeps it fixed and adds `||f_c · f_d||²` and the penetration term;
//!    PROX instead uses its fixed hand-picked contact vertices ([`ProxContacts`]), robustly.
//!
//! [`ContactMode::None`] is the RGB-only baseline: stage 1 without the scene, no stage 2.
//! [`eval`] builds an evaluation set honestly (bodies placed by the population search, cameras,
//! noisy keypoints with occlusion) and scores fits with the paper's errors.

pub mod camera;
pub mod eval;
pub mod keypoints;
pub mod objective;
pub mod prior;
pub mod scan;
pub mod scan_eval;
pub mod stats;

pub use camera::Camera;
pub use keypoints::{BODY_25, KEYPOINTS, Keypoints, Landmark, Landmarks};
pub use objective::{ProxContacts, StageWeights, Terms};
pub use prior::{PosePrior, PriorSettings};
pub use scan::{ScanFit, ScanFitError, ScanFitSettings, ScanFitter, ScanTerms};

use crate::body::{Body, BodyError, BodyParams, PosedBody};
use crate::model::{ModelError, PosaModel};
use crate::pose::PoseLibrary;
use crate::sdf::Sdf;
use glam::{Quat, Vec2, Vec3};
use objective::{Contact, Obs, Problem, Solve, to_params, to_vars};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::Instant;

/// An error of the fit; file errors name the file.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// A file cannot be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        source: std::io::Error,
    },
    /// The keypoint file is malformed or unusable.
    #[error("{path}: {problem}")]
    Keypoints {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the person and keypoint.
        problem: String,
    },
    /// The camera file is malformed, or the camera does not see the scene.
    #[error("{path}: {problem}")]
    Camera {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// The pose prior's file is malformed.
    #[error("{path}: {problem}")]
    Prior {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// The body cannot be posed.
    #[error(transparent)]
    Body(#[from] BodyError),
    /// The model cannot sample.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The inputs or settings cannot make a fit.
    #[error("fit: {0}")]
    Input(String),
    /// Cancelled through the progress callback.
    #[error("the fit was cancelled")]
    Cancelled,
}

/// A serde_json error explained, with a word on NaN and Infinity (which Python's `json` writes
/// but JSON does not allow).
pub(crate) fn json_problem(e: &serde_json::Error, text: &str) -> String {
    let line = text.lines().nth(e.line().saturating_sub(1)).unwrap_or("");
    let nan = ["NaN", "Infinity", "nan", "inf"].iter().any(|t| line.contains(t));
    if nan {
        format!("{e}: the file holds NaN or Infinity, which is not a number in JSON")
    } else {
        e.to_string()
    }
}

/// Which contact term stage 2 uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactMode {
    /// RGB only: no scene terms at all (the paper's "RGB" row, SMPLify-X).
    None,
    /// PROX: stage 1 with penetration, then PROX's fixed contact vertices.
    Prox,
    /// POSA: stage 1 with penetration, then a sampled feature map's contacts (Eq. 15).
    #[default]
    Posa,
}

impl ContactMode {
    /// The mode's name as the CLI spells it.
    pub fn name(self) -> &'static str {
        match self {
            ContactMode::None => "none",
            ContactMode::Prox => "prox",
            ContactMode::Posa => "posa",
        }
    }
}

/// How to fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FitSettings {
    /// The contact term.
    pub contacts: ContactMode,
    /// Geman-McClure's σ of the re-projection (pixels; SMPLify-X's 100).
    pub sigma: f32,
    /// λ_θ of stage 1's three rounds (the last is stage 2's too).
    pub pose: [f32; 3],
    /// λ_β.
    pub shape: f32,
    /// λ_α.
    pub bending: f32,
    /// λ_p, the penetration term.
    pub penetration: f32,
    /// λ_c of POSA's contact term.
    pub contact: f32,
    /// λ_c of PROX's contact term.
    pub prox_contact: f32,
    /// PROX's robust σ_c (metres).
    pub prox_sigma: f32,
    /// PROX's largest angle between a contact vertex's normal and the surface's (degrees).
    pub prox_angle: f32,
    /// How many of stage 1's three rounds (the last ones) have the penetration term.
    pub penetration_rounds: usize,
    /// Shape coefficients optimised (at most the body's).
    pub shapes: usize,
    /// Starts carried from the rigid fits into stage 1.
    pub starts: usize,
    /// LM iterations per round of stage 1, and of stage 2.
    pub iterations: [usize; 2],
    /// The seed of the feature-map sampling.
    pub seed: u64,
}

impl Default for FitSettings {
    fn default() -> Self {
        Self {
            contacts: ContactMode::Posa,
            sigma: 100.0,
            // SMPLify-X anneals to 4; here the last rounds keep 20: at 4 the pose drifts
            // with the keypoint noise and, in stage 2, with the contacts' pull (chosen on the
            // tuning set, `posa fit-eval --seed 100`; BENCHMARKS.md, "Fitting")
            pose: [40.0, 20.0, 20.0],
            shape: 10.0,
            bending: 10.0,
            penetration: 1e4,
            contact: 600.0,
            prox_contact: 2e4,
            prox_sigma: 0.05,
            prox_angle: 45.0,
            penetration_rounds: 1,
            shapes: 10,
            starts: 2,
            iterations: [12, 20],
            seed: 0,
        }
    }
}

/// Where a fit is, for progress bars.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// The stage: 0 starts, 1 stage 1, 2 stage 2.
    pub stage: u8,
    /// The fraction of the whole fit done (an estimate).
    pub fraction: f32,
    /// The energy now.
    pub energy: f64,
}

/// How long each stage took (milliseconds).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct FitTiming {
    /// The rigid starts.
    pub starts_ms: f64,
    /// Stage 1 (every start carried).
    pub stage1_ms: f64,
    /// Sampling the feature map.
    pub sample_ms: f64,
    /// Stage 2.
    pub stage2_ms: f64,
    /// Everything.
    pub total_ms: f64,
}

/// A fitted body.
#[derive(Debug, Clone)]
pub struct Fitted {
    /// The parameters (shape, pose, global orientation, translation).
    pub params: BodyParams,
    /// The posed vertices.
    pub vertices: Vec<Vec3>,
    /// The 22 SMPL-X body joints.
    pub joints: Vec<Vec3>,
    /// The library pose (and heading, degrees) the winning start came from.
    pub start: (String, f32),
    /// The terms after stage 1.
    pub stage1: Terms,
    /// The terms after stage 2 (none in RGB-only mode).
    pub stage2: Option<Terms>,
    /// The full-body vertices the contact term pulled to the scene.
    pub contact_vertices: Vec<u32>,
    /// The sampled contact probability on every full-body vertex (POSA mode).
    pub contact_probability: Option<Vec<f32>>,
    /// LM iterations, all stages and starts.
    pub iterations: usize,
    /// Posings spent.
    pub posings: usize,
    /// Time per stage.
    pub timing: FitTiming,
}

/// What a fit needs that does not change from one image to the next.
pub struct Fitter<'a> {
    body: &'a dyn Body,
    model: &'a PosaModel,
    prior: &'a PosePrior,
    landmarks: Landmarks,
    prox: ProxContacts,
    /// The library poses and mirror images a fit starts from: (name, global orientation, pose).
    starts: Vec<(String, Vec3, [Vec3; 21])>,
}

/// A start: a pose moved rigidly onto the keypoints, with its re-projection energy.
struct Start {
    name: String,
    heading: f32,
    params: BodyParams,
    energy: f64,
}

impl<'a> Fitter<'a> {
    /// A fitter for `body` (the model's body: its level vertices carry the scene terms).
    pub fn new(
        body: &'a dyn Body,
        model: &'a PosaModel,
        prior: &'a PosePrior,
    ) -> Result<Self, FitError> {
        let landmarks = Landmarks::for_body(body)?;
        if model.body_vertex_count() != body.vertex_count() {
            return Err(FitError::Input(format!(
                "the model runs on a body of {} vertices, this one has {}",
                model.body_vertex_count(),
                body.vertex_count()
            )));
        }
        let prox = ProxContacts::for_body(body, model.level_vertices())?;
        let lib = PoseLibrary::designed().map_err(|e| FitError::Input(e.to_string()))?;
        let starts = crate::synth::variants(&lib)
            .into_iter()
            .map(|v| (v.name, v.global_orient, v.body_pose))
            .collect();
        Ok(Self { body, model, prior, landmarks, prox, starts })
    }

    /// The keypoints' landmarks on this body.
    pub fn landmarks(&self) -> &Landmarks {
        &self.landmarks
    }

    /// PROX's contact vertices on this body.
    pub fn prox_contacts(&self) -> &ProxContacts {
        &self.prox
    }

    fn observations(&self, keypoints: &Keypoints) -> Vec<Obs> {
        (0..KEYPOINTS)
            .filter(|&i| keypoints.confidence[i] > 0.0)
            .map(|i| Obs {
                landmark: i,
                pixel: keypoints.points[i],
                weight: self.landmarks.weights[i] * keypoints.confidence[i].powi(2),
            })
            .collect()
    }

    /// A pose moved rigidly onto the keypoints: depth by similar triangles, then a few
    /// Gauss-Newton steps on the rigid motion (analytic: the pose does not change).
    fn rigid_start(
        &self,
        camera: &Camera,
        obs: &[Obs],
        sigma: f32,
        params: &BodyParams,
    ) -> Result<(BodyParams, f64), FitError> {
        let posed = self.body.pose(params)?;
        let pelvis = posed.body_joints[0];
        let local: Vec<Vec3> =
            self.landmarks.positions(&posed).iter().map(|p| *p - pelvis).collect();
        // similar triangles on the detected keypoints
        let pix: Vec<Vec2> = obs.iter().map(|o| o.pixel).collect();
        let c2 = pix.iter().copied().sum::<Vec2>() / pix.len() as f32;
        let s2 =
            (pix.iter().map(|p| (*p - c2).length_squared()).sum::<f32>() / pix.len() as f32).sqrt();
        let cam_pts: Vec<Vec3> = obs.iter().map(|o| camera.rotation * local[o.landmark]).collect();
        let c3 = cam_pts.iter().copied().sum::<Vec3>() / cam_pts.len() as f32;
        let s3 = (cam_pts.iter().map(|p| (p.x - c3.x).powi(2) + (p.y - c3.y).powi(2)).sum::<f32>()
            / cam_pts.len() as f32)
            .sqrt();
        let f = 0.5 * (camera.fx + camera.fy);
        let depth = (f * s3 / s2.max(1.0)).clamp(0.3, 50.0);
        // the landmarks' centroid on the ray through the keypoints' centroid
        let centroid = camera.unproject(c2, depth);
        let mut rot = Quat::IDENTITY;
        let mut t = centroid - camera.rotation.transpose() * c3;
        let s2g = f64::from(sigma) * f64::from(sigma);
        let energy = |rot: Quat, t: Vec3| -> f64 {
            obs.iter()
                .map(|o| {
                    let p = rot * local[o.landmark] + t;
                    let e = match camera.project(p) {
                        Some(uv) => f64::from((uv - o.pixel).length_squared()),
                        None => 1e12,
                    };
                    f64::from(o.weight) * s2g * e / (s2g + e)
                })
                .sum()
        };
        let mut e = energy(rot, t);
        let mut lambda = 1e-3;
        for _ in 0..15 {
            let mut a = [[0.0f64; 6]; 6];
            let mut b = [0.0f64; 6];
            for o in obs {
                let q = rot * local[o.landmark];
                let Some((uv, du, dv)) = camera.project_with_jacobian(q + t) else { continue };
                let err = (uv - o.pixel).as_dvec2();
                let s = err.length_squared();
                let w = f64::from(o.weight) * s2g * s2g / ((s2g + s) * (s2g + s));
                for (g, r) in [(du, err.x), (dv, err.y)] {
                    // d p / d ω = -[q]×, so g · (ω × q) = ω · (q × g)
                    let row = {
                        let c = q.cross(g);
                        [g.x, g.y, g.z, c.x, c.y, c.z].map(f64::from)
                    };
                    for i in 0..6 {
                        b[i] -= w * row[i] * r;
                        for j in 0..6 {
                            a[i][j] += w * row[i] * row[j];
                        }
                    }
                }
            }
            let mut ok = false;
            for _ in 0..6 {
                let mut m = vec![0.0; 36];
                for i in 0..6 {
                    for j in 0..6 {
                        m[i * 6 + j] = a[i][j];
                    }
                    m[i * 6 + i] += lambda * (a[i][i] + 1e-6);
                }
                let Some(l) = prior::cholesky(&m, 6) else {
                    lambda *= 10.0;
                    continue;
                };
                let mut y = [0.0; 6];
                for i in 0..6 {
                    let s: f64 = (0..i).map(|k| l[i * 6 + k] * y[k]).sum();
                    y[i] = (b[i] - s) / l[i * 6 + i];
                }
                let mut d = [0.0; 6];
                for i in (0..6).rev() {
                    let s: f64 = (i + 1..6).map(|k| l[k * 6 + i] * d[k]).sum();
                    d[i] = (y[i] - s) / l[i * 6 + i];
                }
                let mut dt = Vec3::new(d[0] as f32, d[1] as f32, d[2] as f32);
                if dt.length() > 0.5 {
                    dt *= 0.5 / dt.length();
                }
                let mut w = Vec3::new(d[3] as f32, d[4] as f32, d[5] as f32);
                if w.length() > 0.4 {
                    w *= 0.4 / w.length();
                }
                let nr = (Quat::from_scaled_axis(w) * rot).normalize();
                let nt = t + dt;
                let ne = energy(nr, nt);
                if ne < e {
                    ok = e - ne > 1e-5 * e;
                    rot = nr;
                    t = nt;
                    e = ne;
                    lambda = (lambda / 3.0).max(1e-7);
                    break;
                }
                lambda *= 4.0;
            }
            if !ok {
                break;
            }
        }
        // the rigid motion about the pelvis: p' = rot (p - pelvis) + t
        let mut out = params.clone();
        out.global_orient = (rot * Quat::from_scaled_axis(params.global_orient)).to_scaled_axis();
        out.transl = params.transl + t - pelvis;
        Ok((out, e))
    }

    fn starts(
        &self,
        camera: &Camera,
        obs: &[Obs],
        settings: &FitSettings,
    ) -> Result<Vec<Start>, FitError> {
        use rayon::prelude::*;
        let headings: Vec<f32> = (0..8).map(|k| k as f32 * 45.0).collect();
        let jobs: Vec<(usize, f32)> =
            (0..self.starts.len()).flat_map(|i| headings.iter().map(move |h| (i, *h))).collect();
        let mut all: Vec<Start> = jobs
            .par_iter()
            .map(|&(i, h)| {
                let (name, orient, pose) = &self.starts[i];
                let p = BodyParams {
                    global_orient: (Quat::from_rotation_y(h.to_radians())
                        * Quat::from_scaled_axis(*orient))
                    .to_scaled_axis(),
                    body_pose: *pose,
                    ..Default::default()
                };
                let (params, energy) = self.rigid_start(camera, obs, settings.sigma, &p)?;
                Ok(Start { name: name.clone(), heading: h, params, energy })
            })
            .collect::<Result<Vec<_>, FitError>>()?;
        all.sort_by(|a, b| a.energy.total_cmp(&b.energy));
        // distinct starts: not the same pose at a neighbouring heading
        let mut kept: Vec<Start> = Vec::new();
        for s in all {
            if kept.len() >= settings.starts.max(1) {
                break;
            }
            if kept.iter().any(|k| k.name == s.name) {
                continue;
            }
            kept.push(s);
        }
        Ok(kept)
    }

    /// Fits the body to one person's keypoints seen by `camera` in the scene whose field is
    /// `sdf` (needed unless the mode is [`ContactMode::None`]). `progress` returns `false` to
    /// cancel.
    pub fn fit(
        &self,
        camera: &Camera,
        keypoints: &Keypoints,
        sdf: Option<&Sdf>,
        settings: &FitSettings,
        progress: &mut dyn FnMut(&Progress) -> bool,
    ) -> Result<Fitted, FitError> {
        let t0 = Instant::now();
        let scene = match settings.contacts {
            ContactMode::None => None,
            _ => Some(sdf.ok_or_else(|| {
                FitError::Input(format!(
                    "contact mode `{}` needs the scene's distance field",
                    settings.contacts.name()
                ))
            })?),
        };
        let shapes = settings.shapes.min(self.body.shape_count());
        let obs = self.observations(keypoints);
        if obs.len() < keypoints::MIN_KEYPOINTS {
            return Err(FitError::Input(format!(
                "{} keypoints detected, a fit needs at least {}",
                obs.len(),
                keypoints::MIN_KEYPOINTS
            )));
        }
        let finite = |v: f32| v.is_finite() && v >= 0.0;
        if !(settings.sigma > 0.0
            && finite(settings.sigma)
            && settings.pose.iter().all(|v| finite(*v))
            && [
                settings.shape,
                settings.bending,
                settings.penetration,
                settings.contact,
                settings.prox_contact,
            ]
            .iter()
            .all(|v| finite(*v))
            && settings.prox_sigma > 0.0
            && (0.0..=180.0).contains(&settings.prox_angle)
            && settings.penetration_rounds <= 3)
        {
            return Err(FitError::Input(format!("unusable fit settings {settings:?}")));
        }
        let starts = self.starts(camera, &obs, settings)?;
        let starts_ms = t0.elapsed().as_secs_f64() * 1e3;
        let level = self.model.level_vertices();
        let mut problem = Problem {
            body: self.body,
            camera,
            obs: &obs,
            landmarks: &self.landmarks,
            prior: self.prior,
            sdf: scene,
            level,
            contact: Contact::Off,
            weights: StageWeights {
                pose: settings.pose[0],
                shape: settings.shape,
                bending: settings.bending,
                penetration: if scene.is_some() { settings.penetration } else { 0.0 },
                contact: 0.0,
            },
            sigma: settings.sigma,
            shapes,
        };
        let stage1_solve = Solve { iterations: settings.iterations[0], tolerance: 1e-4 };
        let total_iters =
            (starts.len() * 3 * settings.iterations[0] + settings.iterations[1]) as f32;
        let mut iterations = 0usize;
        let mut posings = self.starts.len() * 8;
        let mut best: Option<(f64, Vec<f64>, PosedBody, Terms, usize)> = None;
        for (si, s) in starts.iter().enumerate() {
            let mut x = to_vars(&s.params, shapes);
            let mut posed = PosedBody::default();
            let mut terms = Terms::default();
            for round in 0..3 {
                problem.weights.pose = settings.pose[round];
                // the scene's penetration term in the last rounds only: from an image-only
                // start a body deep in the furniture would be pushed out of whichever side is
                // nearer
                problem.sdf = if round + settings.penetration_rounds >= 3 { scene } else { None };
                let mut done = iterations;
                let r = objective::solve(&problem, &mut x, &mut posed, &stage1_solve, &mut |t| {
                    done += 1;
                    let f = done as f32 / total_iters;
                    progress(&Progress { stage: 1, fraction: f.min(0.95), energy: t.total() })
                })?;
                iterations += r.iterations;
                posings += r.posings;
                if r.cancelled {
                    return Err(FitError::Cancelled);
                }
                terms = r.terms;
            }
            let e = terms.total();
            if best.as_ref().is_none_or(|b| e < b.0) {
                best = Some((e, x, posed, terms, si));
            }
        }
        let (_, mut x, mut posed, stage1, si) =
            best.ok_or_else(|| FitError::Input("no start".into()))?;
        let stage1_ms = t0.elapsed().as_secs_f64() * 1e3 - starts_ms;
        let t2 = Instant::now();
        let mut contact_vertices = Vec::new();
        let mut contact_probability = None;
        let posa_set: Vec<usize>;
        let mut sample_ms = 0.0;
        match settings.contacts {
            ContactMode::None => {}
            ContactMode::Posa => {
                let params = to_params(&x, shapes);
                let map = self.model.sample(&posed, &params, 1, settings.seed)?.remove(0);
                posa_set = (0..map.contact.len()).filter(|&i| map.in_contact(i)).collect();
                contact_vertices = posa_set.iter().map(|&i| level[i]).collect();
                contact_probability = Some(self.model.on_full_body(&map).0);
                problem.contact = Contact::Posa(&posa_set);
                sample_ms = t2.elapsed().as_secs_f64() * 1e3;
            }
            ContactMode::Prox => {
                contact_vertices = self.prox.vertices.clone();
                problem.contact = Contact::Prox(
                    &self.prox,
                    settings.prox_sigma,
                    settings.prox_angle.to_radians().cos(),
                );
            }
        }
        let mut stage2 = None;
        problem.sdf = scene;
        if settings.contacts != ContactMode::None {
            problem.weights.contact = match settings.contacts {
                ContactMode::Prox => settings.prox_contact,
                _ => settings.contact,
            };
            problem.weights.pose = settings.pose[2];
            let mut done = iterations;
            let r = objective::solve(
                &problem,
                &mut x,
                &mut posed,
                &Solve { iterations: settings.iterations[1], tolerance: 1e-5 },
                &mut |t| {
                    done += 1;
                    let f = done as f32 / total_iters;
                    progress(&Progress { stage: 2, fraction: f.min(0.99), energy: t.total() })
                },
            )?;
            iterations += r.iterations;
            posings += r.posings;
            if r.cancelled {
                return Err(FitError::Cancelled);
            }
            stage2 = Some(r.terms);
        }
        let stage2_ms = t2.elapsed().as_secs_f64() * 1e3 - sample_ms;
        let params = to_params(&x, shapes);
        let _ = progress(&Progress {
            stage: 2,
            fraction: 1.0,
            energy: stage2.unwrap_or(stage1).total(),
        });
        Ok(Fitted {
            params,
            vertices: posed.vertices.clone(),
            joints: posed.body_joints.clone(),
            start: (starts[si].name.clone(), starts[si].heading),
            stage1,
            stage2,
            contact_vertices,
            contact_probability,
            iterations,
            posings,
            timing: FitTiming {
                starts_ms,
                stage1_ms,
                sample_ms,
                stage2_ms,
                total_ms: t0.elapsed().as_secs_f64() * 1e3,
            },
        })
    }
}
