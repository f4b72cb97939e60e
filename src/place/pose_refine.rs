//! The pose stage of the paper's Eq. 10: after the body is placed, its 63 body-pose angles may
//! move a little to fit the scene better, held by the regulariser `λ_reg ||θ - θ_init||²`
//! (λ_reg = 100). Off by default, and never for clothed scans (their pose is the scan's).
//!
//! Levenberg-Marquardt again, on the residuals of [`Energy::residuals_at`] and the regulariser;
//! the vertices' Jacobian in the pose comes from finite differences of the skinned body (63
//! extra posings per iteration, about 10 ms on the default body), since the body models expose
//! posing, not its derivatives.

use super::PlaceError;
use super::energy::{Energy, Terms};
use super::optimise::solve;
use crate::body::{BODY_POSE_JOINTS, Body, BodyParams};
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// How to refine the pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PoseSettings {
    /// λ_reg of the regulariser (the paper's 100).
    pub weight: f32,
    /// The most LM iterations.
    pub iterations: usize,
    /// The finite-difference step of the pose Jacobian (radians).
    pub step: f32,
    /// The largest change of one angle per iteration (radians).
    pub max_turn: f32,
}

impl Default for PoseSettings {
    fn default() -> Self {
        Self { weight: 100.0, iterations: 6, step: 1e-3, max_turn: 0.1 }
    }
}

/// The result of the pose stage.
#[derive(Debug, Clone)]
pub struct PoseRefined {
    /// The parameters with the refined pose.
    pub params: BodyParams,
    /// The energy's terms (semantic included) with the new pose.
    pub terms: Terms,
    /// The regulariser's value, `λ ||θ - θ_init||²`.
    pub regulariser: f32,
    /// Posings spent (the Jacobians' and the trials').
    pub posings: usize,
}

const N: usize = BODY_POSE_JOINTS * 3;

fn pose_vector(p: &BodyParams) -> [f32; N] {
    let mut v = [0.0; N];
    for (j, r) in p.body_pose.iter().enumerate() {
        v[3 * j..3 * j + 3].copy_from_slice(&r.to_array());
    }
    v
}

fn with_pose(p: &BodyParams, v: &[f32; N]) -> BodyParams {
    let mut out = p.clone();
    for j in 0..BODY_POSE_JOINTS {
        out.body_pose[j] = Vec3::from_slice(&v[3 * j..3 * j + 3]);
    }
    out
}

#[expect(
    clippy::needless_range_loop,
    reason = "dense symmetric matrix algebra over 63 variables reads clearest with indices"
)]
/// Refines the body pose of a placed body (`params` already hold the placement) against the
/// energy, whose vertices are the model-level vertices `level` (indices into the full body).
pub fn refine_pose(
    energy: &Energy,
    body: &dyn Body,
    params: &BodyParams,
    level: &[u32],
    settings: &PoseSettings,
) -> Result<PoseRefined, PlaceError> {
    if !(settings.weight.is_finite() && settings.weight >= 0.0 && settings.step > 0.0) {
        return Err(PlaceError::Input(format!("unusable pose settings {settings:?}")));
    }
    let init = pose_vector(params);
    let mut posed = body.pose(params).map_err(|e| PlaceError::Input(e.to_string()))?;
    let level_of = |posed: &crate::body::PosedBody| -> Vec<Vec3> {
        level.iter().map(|&i| posed.vertices[i as usize]).collect()
    };
    let energy_of = |vs: &[Vec3], theta: &[f32; N]| -> (f32, f32) {
        let e: f32 = energy.residuals_at(vs).iter().map(|r| r.1 * r.1).sum();
        let reg: f32 =
            settings.weight * theta.iter().zip(&init).map(|(a, b)| (a - b) * (a - b)).sum::<f32>();
        (e, reg)
    };
    let mut theta = init;
    let mut vs = level_of(&posed);
    let (mut e, mut reg) = energy_of(&vs, &theta);
    let mut posings = 1;
    let mut lambda = 1e-3f64;
    let mut scratch = crate::body::PosedBody::default();
    for _ in 0..settings.iterations {
        // vertex Jacobian by forward differences
        let mut dv: Vec<Vec<Vec3>> = Vec::with_capacity(N);
        for k in 0..N {
            let mut t = theta;
            t[k] += settings.step;
            body.pose_into(&with_pose(params, &t), &mut scratch)
                .map_err(|e| PlaceError::Input(e.to_string()))?;
            posings += 1;
            dv.push(
                level
                    .iter()
                    .zip(&vs)
                    .map(|(&i, v)| (scratch.vertices[i as usize] - *v) / settings.step)
                    .collect(),
            );
        }
        let rows = energy.residuals_at(&vs);
        let mut a = vec![vec![0.0f64; N]; N];
        let mut b = vec![0.0f64; N];
        let mut row = [0.0f64; N];
        for &(i, r, g) in &rows {
            for k in 0..N {
                row[k] = f64::from(g.dot(dv[k][i]));
            }
            for k in 0..N {
                if row[k] == 0.0 {
                    continue;
                }
                b[k] -= row[k] * f64::from(r);
                for l in k..N {
                    a[k][l] += row[k] * row[l];
                }
            }
        }
        let w = f64::from(settings.weight);
        for k in 0..N {
            for l in 0..k {
                a[k][l] = a[l][k];
            }
            a[k][k] += w;
            b[k] -= w * f64::from(theta[k] - init[k]);
        }
        let mut improved = false;
        for _ in 0..6 {
            let mut m = a.clone();
            for (k, mk) in m.iter_mut().enumerate() {
                mk[k] += lambda * (a[k][k] + 1e-6);
            }
            let Some(delta) = solve(m, b.clone()) else {
                lambda *= 10.0;
                continue;
            };
            let mut t = theta;
            for k in 0..N {
                t[k] += (delta[k] as f32).clamp(-settings.max_turn, settings.max_turn);
            }
            body.pose_into(&with_pose(params, &t), &mut scratch)
                .map_err(|e| PlaceError::Input(e.to_string()))?;
            posings += 1;
            let tv = level_of(&scratch);
            let (te, treg) = energy_of(&tv, &t);
            if (te + treg).is_finite() && te + treg < e + reg {
                theta = t;
                vs = tv;
                std::mem::swap(&mut posed, &mut scratch);
                let gain = (e + reg) - (te + treg);
                e = te;
                reg = treg;
                lambda = (lambda / 3.0).max(1e-9);
                improved = gain > 1e-5 * (e + reg);
                break;
            }
            lambda *= 4.0;
        }
        if !improved {
            break;
        }
    }
    let _ = (e, posed);
    Ok(PoseRefined {
        params: with_pose(params, &theta),
        terms: energy.terms_at(&vs),
        regulariser: reg,
        posings,
    })
}
