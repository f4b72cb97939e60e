//! Minimising the placement energy over a rigid motion ([`super::energy`]).
//!
//! The smooth energy is a sum of squared residuals whose Jacobian the SDF's gradient gives
//! analytically, so Levenberg-Marquardt ([`Method::LevenbergMarquardt`], the default) takes a
//! Gauss-Newton step from 4 or 6 variables' normal equations and converges in a handful of
//! iterations. L-BFGS (the reference's optimiser) and Adam are kept for the comparison in
//! `benches/placement.rs` (BENCHMARKS.md): the three are small enough (4-6 variables, a few
//! dozen lines each) that a crate would add more than it saves.
//!
//! Every method streams accepted states through a callback that may cancel, and never returns
//! a non-finite state: a step whose energy is not finite is rejected like a step uphill.

use super::energy::{Dof, Energy, Rigid, Terms};
use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

/// The optimiser.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Levenberg-Marquardt on the normal equations (analytic Jacobian).
    #[default]
    LevenbergMarquardt,
    /// L-BFGS (memory 5) with a backtracking Armijo line search on the analytic gradient.
    Lbfgs,
    /// Adam on the analytic gradient.
    Adam,
}

/// How to refine.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RefineSettings {
    /// The optimiser.
    pub method: Method,
    /// The variables.
    pub dof: Dof,
    /// The most iterations (accepted or rejected steps).
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the energy by less than this fraction.
    pub tolerance: f32,
    /// The longest translation step (metres), so that a step cannot jump through a thin
    /// surface.
    pub max_step: f32,
    /// The largest rotation step (radians).
    pub max_turn: f32,
    /// The least height the motion's translation may take (metres, +Y), if any: a sitter
    /// started on a seat top rests on it and does not sink through it, whatever the feet's
    /// contacts ask (what the search's seat starts carry).
    pub lowest: Option<f32>,
}

impl Default for RefineSettings {
    fn default() -> Self {
        Self {
            method: Method::LevenbergMarquardt,
            dof: Dof::TranslationYaw,
            max_iterations: 40,
            tolerance: 1e-4,
            max_step: 0.1,
            max_turn: 0.2,
            lowest: None,
        }
    }
}

/// One accepted state, as streamed to the caller.
#[derive(Debug, Clone, Copy)]
pub struct Step {
    /// The iteration it was accepted at.
    pub iteration: usize,
    /// The motion.
    pub rigid: Rigid,
    /// The smooth energy's terms there.
    pub terms: Terms,
}

/// The result of a refinement.
#[derive(Debug, Clone, Copy)]
pub struct Refined {
    /// The best motion found.
    pub rigid: Rigid,
    /// Its smooth terms (the semantic term is not computed here).
    pub terms: Terms,
    /// Energy evaluations (with or without gradient) spent.
    pub evaluations: usize,
    /// Iterations run.
    pub iterations: usize,
    /// Whether the callback stopped it.
    pub cancelled: bool,
}

/// The variables of a degree-of-freedom choice, as indices into (tx, ty, tz, ωx, ωy, ωz).
fn variables(dof: Dof) -> &'static [usize] {
    match dof {
        Dof::TranslationYaw => &[0, 1, 2, 4],
        Dof::TranslationRotation => &[0, 1, 2, 3, 4, 5],
    }
}

/// Applies an increment (full 6-vector) to a state, its steps clamped to the settings.
fn update(rigid: &Rigid, delta: &[f32; 6], settings: &RefineSettings) -> Rigid {
    let mut t = Vec3::new(delta[0], delta[1], delta[2]);
    if t.length() > settings.max_step {
        t *= settings.max_step / t.length();
    }
    let mut w = Vec3::new(delta[3], delta[4], delta[5]);
    if w.length() > settings.max_turn {
        w *= settings.max_turn / w.length();
    }
    let mut translation = rigid.translation + t;
    if let Some(lowest) = settings.lowest {
        translation.y = translation.y.max(lowest);
    }
    Rigid { translation, rotation: (Quat::from_scaled_axis(w) * rigid.rotation).normalize() }
}

/// Solves the dense system `a x = b` (`n` unknowns, `a` row-major) by Gaussian elimination
/// with partial pivoting; `None` when it is singular or the result is not finite. Shared by
/// the rigid refinement (4-6 unknowns) and the pose stage (63).
pub(super) fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for col in 0..n {
        let piv = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < 1e-18 {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        let pivot_row = a[col].clone();
        for row in col + 1..n {
            let f = a[row][col] / pivot_row[col];
            for (x, p) in a[row][col..].iter_mut().zip(&pivot_row[col..]) {
                *x -= f * p;
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = vec![0.0; n];
    for row in (0..n).rev() {
        let s: f64 = (row + 1..n).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Refines a start state. `on_step` sees every accepted state and returns `false` to cancel.
pub fn refine(
    energy: &Energy,
    start: Rigid,
    settings: &RefineSettings,
    on_step: &mut dyn FnMut(&Step) -> bool,
) -> Refined {
    match settings.method {
        Method::LevenbergMarquardt => levenberg_marquardt(energy, start, settings, on_step),
        Method::Lbfgs => lbfgs(energy, start, settings, on_step),
        Method::Adam => adam(energy, start, settings, on_step),
    }
}

fn levenberg_marquardt(
    energy: &Energy,
    start: Rigid,
    settings: &RefineSettings,
    on_step: &mut dyn FnMut(&Step) -> bool,
) -> Refined {
    let vars = variables(settings.dof);
    let n = vars.len();
    let mut rigid = start;
    let mut normal = energy.normal_equations(&rigid);
    let mut evaluations = 1;
    let mut lambda = 1e-3f64;
    let mut out =
        Refined { rigid, terms: normal.terms, evaluations, iterations: 0, cancelled: false };
    if !normal.terms.smooth().is_finite() {
        return out;
    }
    for iteration in 1..=settings.max_iterations {
        out.iterations = iteration;
        let e = normal.terms.smooth();
        if e <= 1e-12 {
            break;
        }
        let mut a = vec![vec![0.0f64; n]; n];
        let mut b = vec![0.0f64; n];
        for (i, &vi) in vars.iter().enumerate() {
            for (j, &vj) in vars.iter().enumerate() {
                a[i][j] = f64::from(normal.jtj[vi][vj]);
            }
            // Marquardt's scaling, with a floor so that a variable no residual moves is held
            a[i][i] += lambda * (f64::from(normal.jtj[vi][vi]) + 1e-6);
            b[i] = -f64::from(normal.jtr[vi]);
        }
        let Some(x) = solve(a, b) else {
            lambda *= 10.0;
            continue;
        };
        let mut delta = [0.0f32; 6];
        for (i, &vi) in vars.iter().enumerate() {
            delta[vi] = x[i] as f32;
        }
        let trial = update(&rigid, &delta, settings);
        let trial_e = energy.smooth_terms(&trial).smooth();
        evaluations += 1;
        if trial_e.is_finite() && trial_e < e {
            rigid = trial;
            normal = energy.normal_equations(&rigid);
            evaluations += 1;
            lambda = (lambda / 3.0).max(1e-9);
            let step = Step { iteration, rigid, terms: normal.terms };
            if !on_step(&step) {
                out.cancelled = true;
                break;
            }
            let small = delta.iter().map(|d| d * d).sum::<f32>().sqrt() < 1e-5;
            if (e - trial_e) < settings.tolerance * e || small {
                break;
            }
        } else {
            lambda *= 4.0;
            if lambda > 1e8 {
                break;
            }
        }
    }
    out.rigid = rigid;
    out.terms = normal.terms;
    out.evaluations = evaluations;
    out
}

/// The smooth energy and its gradient in the chosen variables (`∇E = 2 Jᵀr`).
fn value_and_gradient(energy: &Energy, rigid: &Rigid, vars: &[usize]) -> (Terms, Vec<f32>) {
    let n = energy.normal_equations(rigid);
    (n.terms, vars.iter().map(|&v| 2.0 * n.jtr[v]).collect())
}

fn to_delta(vars: &[usize], x: &[f32]) -> [f32; 6] {
    let mut d = [0.0f32; 6];
    for (&v, &xi) in vars.iter().zip(x) {
        d[v] = xi;
    }
    d
}

fn lbfgs(
    energy: &Energy,
    start: Rigid,
    settings: &RefineSettings,
    on_step: &mut dyn FnMut(&Step) -> bool,
) -> Refined {
    const MEMORY: usize = 5;
    let vars = variables(settings.dof);
    let dot = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f32>();
    let mut rigid = start;
    let (mut terms, mut g) = value_and_gradient(energy, &rigid, vars);
    let mut evaluations = 1;
    let mut history: Vec<(Vec<f32>, Vec<f32>)> = Vec::new();
    let mut out = Refined { rigid, terms, evaluations, iterations: 0, cancelled: false };
    if !terms.smooth().is_finite() {
        return out;
    }
    for iteration in 1..=settings.max_iterations {
        out.iterations = iteration;
        // two-loop recursion for the direction -H g
        let mut q = g.clone();
        let mut alphas = Vec::with_capacity(history.len());
        for (s, y) in history.iter().rev() {
            let a = dot(s, &q) / dot(y, s);
            q.iter_mut().zip(y).for_each(|(qi, yi)| *qi -= a * yi);
            alphas.push(a);
        }
        let gamma = history.last().map(|(s, y)| dot(s, y) / dot(y, y)).unwrap_or(1e-3);
        q.iter_mut().for_each(|v| *v *= gamma);
        for ((s, y), a) in history.iter().zip(alphas.iter().rev()) {
            let b = dot(y, &q) / dot(y, s);
            q.iter_mut().zip(s).for_each(|(qi, si)| *qi += (a - b) * si);
        }
        let dir: Vec<f32> = q.iter().map(|v| -v).collect();
        let slope = dot(&dir, &g);
        let dir = if slope < 0.0 { dir } else { g.iter().map(|v| -v * 1e-3).collect() };
        let slope = dot(&dir, &g);
        let e = terms.smooth();
        // backtracking Armijo line search, at most 25 evaluations as in the reference
        let mut step = 1.0f32;
        let mut accepted = None;
        for _ in 0..25 {
            let x: Vec<f32> = dir.iter().map(|d| d * step).collect();
            let trial = update(&rigid, &to_delta(vars, &x), settings);
            let te = energy.smooth_terms(&trial).smooth();
            evaluations += 1;
            if te.is_finite() && te <= e + 1e-4 * step * slope {
                accepted = Some(trial);
                break;
            }
            step *= 0.5;
        }
        let Some(trial) = accepted else { break };
        let (t2, g2) = value_and_gradient(energy, &trial, vars);
        evaluations += 1;
        // s in the update's coordinates: translation difference and rotation increment
        let full_s = {
            let dt = trial.translation - rigid.translation;
            let dw = (trial.rotation * rigid.rotation.inverse()).to_scaled_axis();
            [dt.x, dt.y, dt.z, dw.x, dw.y, dw.z]
        };
        let s: Vec<f32> = vars.iter().map(|&v| full_s[v]).collect();
        let y: Vec<f32> = g2.iter().zip(&g).map(|(a, b)| a - b).collect();
        if dot(&s, &y) > 1e-12 {
            history.push((s, y));
            if history.len() > MEMORY {
                history.remove(0);
            }
        }
        let decrease = e - t2.smooth();
        rigid = trial;
        terms = t2;
        g = g2;
        if !on_step(&Step { iteration, rigid, terms }) {
            out.cancelled = true;
            break;
        }
        if decrease < settings.tolerance * e || terms.smooth() <= 1e-12 {
            break;
        }
    }
    out.rigid = rigid;
    out.terms = terms;
    out.evaluations = evaluations;
    out
}

fn adam(
    energy: &Energy,
    start: Rigid,
    settings: &RefineSettings,
    on_step: &mut dyn FnMut(&Step) -> bool,
) -> Refined {
    const RATE: f32 = 0.01;
    let (b1, b2) = (0.9f32, 0.999f32);
    let vars = variables(settings.dof);
    let mut m = vec![0.0f32; vars.len()];
    let mut v = vec![0.0f32; vars.len()];
    let mut rigid = start;
    let (mut terms, mut g) = value_and_gradient(energy, &rigid, vars);
    let mut evaluations = 1;
    let mut best = (rigid, terms);
    let mut out = Refined { rigid, terms, evaluations, iterations: 0, cancelled: false };
    if !terms.smooth().is_finite() {
        return out;
    }
    // Adam has no acceptance test: run the budget (×5, as first-order steps are small), keep
    // the best state, stop after 20 steps without a relative improvement above the tolerance
    let mut stale = 0;
    for iteration in 1..=settings.max_iterations * 5 {
        out.iterations = iteration;
        let mut x = vec![0.0f32; vars.len()];
        for k in 0..vars.len() {
            m[k] = b1 * m[k] + (1.0 - b1) * g[k];
            v[k] = b2 * v[k] + (1.0 - b2) * g[k] * g[k];
            let mh = m[k] / (1.0 - b1.powi(iteration as i32));
            let vh = v[k] / (1.0 - b2.powi(iteration as i32));
            x[k] = -RATE * mh / (vh.sqrt() + 1e-8);
        }
        let next = update(&rigid, &to_delta(vars, &x), settings);
        let (t2, g2) = value_and_gradient(energy, &next, vars);
        evaluations += 1;
        if !t2.smooth().is_finite() {
            break;
        }
        rigid = next;
        terms = t2;
        g = g2;
        if terms.smooth() < best.1.smooth() * (1.0 - settings.tolerance) {
            best = (rigid, terms);
            stale = 0;
        } else {
            stale += 1;
        }
        if !on_step(&Step { iteration, rigid, terms }) {
            out.cancelled = true;
            break;
        }
        if stale >= 20 || terms.smooth() <= 1e-12 {
            break;
        }
    }
    if terms.smooth() < best.1.smooth() {
        best = (rigid, terms);
    }
    out.rigid = best.0;
    out.terms = best.1;
    out.evaluations = evaluations;
    out
}
