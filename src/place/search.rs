//! The placement search (REFERENCE.md §4, "population search"): candidates on the scene's
//! support surfaces, every one scored once without gradients, the best few refined (and the
//! best of every support height not among them), the best by final energy kept (the reference
//! kept the last one refined: a known bug), and the next best distinct placements kept as
//! alternatives the artist can flip through.
//!
//! Candidates: the pelvis over a grid of columns (step 0.2 m like the reference, inset from the
//! scene's box), the body turned to many yaws, and its lowest point set on each support height
//! the scene has. Support heights come from ray casts straight down over the scene: upward-
//! facing surfaces with free space above them (floors, seats, beds, table tops), clustered by
//! height and kept by area. The reference used 3 fixed heights from the foot offset; ours follow
//! the scene, so a lying pose finds the bed's top as readily as a standing pose finds the floor.
//! Setting the *lowest* point on a height is right for every pose in the library: a sitter's
//! feet are its lowest point, so with its feet on the floor its seat lands at the height its
//! knees imply, which is where chairs and sofas put theirs.

use super::PlaceError;
use super::energy::{Energy, Rigid, Terms};
use super::optimise::{RefineSettings, refine};
use crate::bvh::TriangleBvh;
use crate::scene::Scene;
use crate::sdf::Sdf;
use glam::{Quat, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f32::consts::TAU;

/// How to search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SearchSettings {
    /// Spacing of the pelvis columns (metres).
    pub grid_step: f32,
    /// Columns keep this far inside the scene's box (metres).
    pub inset: f32,
    /// Yaws tried per column, evenly spaced.
    pub yaws: usize,
    /// Support heights tried, the largest surfaces first.
    pub heights: usize,
    /// Candidates refined (by their start's score; the best start of each support height not
    /// among them is refined too).
    pub refined: usize,
    /// Distinct placements kept (the best and its alternatives).
    pub keep: usize,
    /// The refinement.
    pub refine: RefineSettings,
    /// Search only columns within this disc: centre x, centre z, radius (metres); `None`:
    /// the whole scene (the editor's "find placements here").
    pub region: Option<[f32; 3]>,
    /// Which surfaces the body may rest on.
    pub support: Support,
}

impl Default for SearchSettings {
    fn default() -> Self {
        Self {
            grid_step: 0.2,
            inset: 0.25,
            yaws: 16,
            heights: 6,
            refined: 10,
            keep: 5,
            refine: RefineSettings::default(),
            region: None,
            support: Support::Suited,
        }
    }
}

impl SearchSettings {
    fn check(&self) -> Result<(), PlaceError> {
        let ok = self.grid_step.is_finite()
            && self.grid_step >= 0.02
            && self.inset.is_finite()
            && self.inset >= 0.0
            && (1..=360).contains(&self.yaws)
            && self.heights >= 1
            && self.refined >= 1
            && self.keep >= 1;
        if ok {
            Ok(())
        } else {
            Err(PlaceError::Input(format!("unusable search settings: {self:?}")))
        }
    }
}

/// Which surfaces a body may be placed on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Support {
    /// Those that suit the pose's category (seats for sitters, beds and sofas for liers, the
    /// floor for the rest); anywhere when the room has none.
    #[default]
    Suited,
    /// The open floor, whatever the pose (a person lying on the floor).
    Floor,
    /// Anywhere in the scene, as the energy likes best (the reference's search).
    Anywhere,
}

/// A surface height bodies can rest on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SupportHeight {
    /// Height (metres, +Y).
    pub height: f32,
    /// Horizontal area found at that height (m²).
    pub area: f32,
}

/// Classes whose level faces are not support surfaces.
const NOT_SUPPORT: [&str; 9] =
    ["wall", "ceiling", "door", "window", "picture", "curtain", "mirror", "lighting", "blinds"];

/// Upward-facing surfaces with free space above, by height, the largest area first.
///
/// Rays go straight down on a `step` grid over the scene; every surface a ray passes is
/// recorded (not only the first, so that a seat under a table top counts). A surface counts
/// if it is within 45 degrees of level, the field says the point 5 cm above it is free, and its
/// class is not one nobody stands on (wall, ceiling, door, window, picture, ...).
/// Heights are clustered in 3 cm bins; surfaces under 0.05 m² are dropped.
pub fn support_heights(
    scene: &Scene,
    bvh: &TriangleBvh,
    sdf: &Sdf,
    step: f32,
) -> Vec<SupportHeight> {
    let (lo, hi) = scene.bounds();
    if bvh.is_empty() || step.is_nan() || step <= 0.0 {
        return Vec::new();
    }
    let nx = (((hi.x - lo.x) / step).floor() as usize + 1).min(4096);
    let nz = (((hi.z - lo.z) / step).floor() as usize + 1).min(4096);
    let top = hi.y + 0.5;
    // nobody stands on the top of a wall, a door or a picture frame
    let not_support: Vec<u8> =
        NOT_SUPPORT.iter().filter_map(|c| crate::scene::labels::class_id(c)).collect();
    let hits: Vec<f32> = (0..nx * nz)
        .into_par_iter()
        .flat_map_iter(|k| {
            let (ix, iz) = (k % nx, k / nx);
            let x = lo.x + (ix as f32 + 0.5) * step;
            let z = lo.z + (iz as f32 + 0.5) * step;
            let mut out = Vec::new();
            let mut y = top;
            for _ in 0..32 {
                let Some(hit) = bvh.ray_cast(Vec3::new(x, y, z), Vec3::NEG_Y, y - lo.y + 1.0)
                else {
                    break;
                };
                let [a, b, c] =
                    scene.triangles[hit.triangle as usize].map(|i| scene.vertices[i as usize]);
                // a degenerate triangle has no orientation: not a support
                let n = (b - a).cross(c - a).try_normalize().unwrap_or(Vec3::X);
                let label = scene.triangle_label(hit.triangle as usize);
                if n.y.abs() >= std::f32::consts::FRAC_1_SQRT_2
                    && !not_support.contains(&label)
                    && sdf.value(hit.point + Vec3::Y * 0.05) > 0.02
                {
                    out.push(hit.point.y);
                }
                y = hit.point.y - 1e-3;
            }
            out
        })
        .collect();
    const BIN: f32 = 0.03;
    let mut bins: std::collections::BTreeMap<i64, (f32, usize)> = Default::default();
    for h in hits {
        let e = bins.entry((h / BIN).round() as i64).or_insert((0.0, 0));
        e.0 += h;
        e.1 += 1;
    }
    let cell = step * step;
    let mut out: Vec<SupportHeight> = bins
        .values()
        .map(|&(sum, n)| SupportHeight { height: sum / n as f32, area: n as f32 * cell })
        .filter(|s| s.area >= 0.05)
        .collect();
    out.sort_by(|a, b| b.area.total_cmp(&a.area).then(a.height.total_cmp(&b.height)));
    out
}

/// A refined placement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// The motion of the body from where it was posed.
    pub rigid: Rigid,
    /// Its energy, the semantic term included.
    pub terms: Terms,
    /// The candidate it was refined from.
    pub start: Rigid,
    /// The candidate's score.
    pub start_score: f32,
    /// Energy evaluations the refinement spent.
    pub evaluations: usize,
}

/// What a search found.
#[derive(Debug, Clone)]
pub struct Found {
    /// Distinct placements, the lowest energy first (at least one).
    pub placements: Vec<Placement>,
    /// Candidates scored.
    pub candidates: usize,
    /// Support heights tried.
    pub heights: Vec<SupportHeight>,
    /// Energy evaluations in all (scoring counts one per candidate).
    pub evaluations: usize,
}

/// Whether two motions are the same placement for the purpose of alternatives: pelvis within
/// 0.25 m and yaw within 30 degrees.
fn same_place(a: &Rigid, b: &Rigid) -> bool {
    let dyaw = (a.yaw() - b.yaw() + std::f32::consts::PI).rem_euclid(TAU) - std::f32::consts::PI;
    (a.translation - b.translation).length() < 0.25 && dyaw.abs() < 30f32.to_radians()
}

/// Keeps the first of every group of near-identical motions (input sorted best first).
pub(crate) fn distinct<T>(items: Vec<T>, rigid: impl Fn(&T) -> Rigid, limit: usize) -> Vec<T> {
    let mut out: Vec<T> = Vec::new();
    for it in items {
        if out.len() >= limit {
            break;
        }
        if out.iter().all(|o| !same_place(&rigid(o), &rigid(&it))) {
            out.push(it);
        }
    }
    out
}

/// A candidate start of the search, with the group it belongs to (a support height, or a
/// surface): every group's best start is refined even when it is not among the best overall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Start {
    /// The motion.
    pub rigid: Rigid,
    /// Its group.
    pub group: u32,
    /// The least height its refinement may bring the translation to (metres, +Y; see
    /// [`RefineSettings::lowest`]): a sitter started on a seat top stays on it.
    pub lowest: Option<f32>,
}

/// Searches a scene for the best placements of a body, from starts over the whole scene:
/// the pelvis over a grid of columns, every yaw, the body's lowest point on every support
/// height ([`support_heights`]).
///
/// `lowest` is the height of the body's lowest vertex (full body) above its pivot as posed;
/// `progress` gets the fraction done and returns `false` to cancel.
pub fn search(
    energy: &Energy,
    scene: &Scene,
    bvh: &TriangleBvh,
    sdf: &Sdf,
    lowest: f32,
    settings: &SearchSettings,
    progress: &(dyn Fn(f32) -> bool + Sync),
) -> Result<Found, PlaceError> {
    let (starts, heights) = grid_starts(energy, scene, bvh, sdf, lowest, settings)?;
    search_starts(energy, scene, starts, heights, settings, Ranking::ENERGY, progress)
}

/// The whole-scene starts of [`search`] and the support heights they stand on.
pub fn grid_starts(
    energy: &Energy,
    scene: &Scene,
    bvh: &TriangleBvh,
    sdf: &Sdf,
    lowest: f32,
    settings: &SearchSettings,
) -> Result<(Vec<Start>, Vec<SupportHeight>), PlaceError> {
    settings.check()?;
    if scene.triangles.is_empty() {
        return Err(PlaceError::NoPlace(format!("{}: the scene is empty", scene.path.display())));
    }
    if !lowest.is_finite() {
        return Err(PlaceError::Input("the body's lowest point is not finite".into()));
    }
    let mut heights = support_heights(scene, bvh, sdf, 0.1);
    if heights.is_empty() {
        return Err(PlaceError::NoPlace(format!(
            "{}: no level surface with free space above it (no floor, seat or bed)",
            scene.path.display()
        )));
    }
    heights.truncate(settings.heights);
    let (lo, hi) = scene.bounds();
    let pivot = energy.pivot();
    let inset = settings.inset.min((hi.x - lo.x) / 2.0).min((hi.z - lo.z) / 2.0);
    let (mut x0, mut x1) = (lo.x + inset, hi.x - inset);
    let (mut z0, mut z1) = (lo.z + inset, hi.z - inset);
    if let Some([cx, cz, r]) = settings.region {
        if !(cx.is_finite() && cz.is_finite() && r.is_finite() && r >= 0.0) {
            return Err(PlaceError::Input(format!(
                "the search region {cx}, {cz}, {r} is not valid"
            )));
        }
        (x0, x1) = (x0.max(cx - r), x1.min(cx + r));
        (z0, z1) = (z0.max(cz - r), z1.min(cz + r));
        if x0 > x1 || z0 > z1 {
            return Err(PlaceError::NoPlace(format!(
                "{}: the search region around ({cx:.2}, {cz:.2}) lies outside the scene",
                scene.path.display()
            )));
        }
    }
    let step = settings.grid_step;
    let nx = (((x1 - x0) / step).floor() as usize + 1).min(2048);
    let nz = (((z1 - z0) / step).floor() as usize + 1).min(2048);
    // centre the grid in the box
    let ox = x0 + ((x1 - x0) - (nx - 1) as f32 * step) / 2.0;
    let oz = z0 + ((z1 - z0) - (nz - 1) as f32 * step) / 2.0;
    let mut starts: Vec<Start> = Vec::new();
    for (g, h) in heights.iter().enumerate() {
        for iz in 0..nz {
            for ix in 0..nx {
                let at = Vec3::new(ox + ix as f32 * step, 0.0, oz + iz as f32 * step);
                let t = Vec3::new(at.x - pivot.x, h.height - lowest - pivot.y, at.z - pivot.z);
                // the pelvis itself must be in free space
                if sdf.value(pivot + t) <= 0.02 {
                    continue;
                }
                for k in 0..settings.yaws {
                    starts.push(Start {
                        rigid: Rigid::from_yaw(t, k as f32 * TAU / settings.yaws as f32),
                        group: g as u32,
                        lowest: None,
                    });
                }
            }
        }
    }
    if starts.is_empty() {
        return Err(PlaceError::NoPlace(format!(
            "{}: no free column for the body inside the scene's box",
            scene.path.display()
        )));
    }
    Ok((starts, heights))
}

/// How [`search_starts`] ranks beyond the energy: a penalty added to every score and to the
/// final ranking (not to the energy the refinement lowers: a population's crowding), and a
/// judge whose rejected placements rank after all those it accepts.
#[derive(Clone, Copy)]
pub struct Ranking<'a> {
    /// Added to the score of every start and refined placement.
    pub penalty: &'a (dyn Fn(&Rigid) -> f32 + Sync),
    /// Whether a refined placement is acceptable.
    pub plausible: &'a (dyn Fn(&Rigid) -> bool + Sync),
}

fn no_penalty(_: &Rigid) -> f32 {
    0.0
}

fn any_placement(_: &Rigid) -> bool {
    true
}

impl Ranking<'static> {
    /// The energy alone.
    pub const ENERGY: Ranking<'static> =
        Ranking { penalty: &no_penalty, plausible: &any_placement };
}

/// Searches from given starts: every one is scored once, the best few are refined (and the
/// best of every group not among them), and the distinct placements are kept, the lowest
/// energy first, as `ranking` adjusts it. `heights` are reported in [`Found::heights`].
pub fn search_starts(
    energy: &Energy,
    scene: &Scene,
    starts: Vec<Start>,
    heights: Vec<SupportHeight>,
    settings: &SearchSettings,
    ranking: Ranking,
    progress: &(dyn Fn(f32) -> bool + Sync),
) -> Result<Found, PlaceError> {
    settings.check()?;
    let Ranking { penalty, plausible } = ranking;
    if starts.is_empty() {
        return Err(PlaceError::NoPlace(format!(
            "{}: no free column for the body inside the scene's box",
            scene.path.display()
        )));
    }
    // Score in fixed chunks, each keeping its own best few with its own early-exit bound: a
    // candidate dropped in a chunk has `keep` better ones there, so it cannot be in the
    // overall best (and the result does not depend on the thread count).
    let want = settings.refined * 4;
    const CHUNK: usize = 512;
    let total = starts.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let cancelled = std::sync::atomic::AtomicBool::new(false);
    let mut scored: Vec<(f32, Start)> = starts
        .par_chunks(CHUNK)
        .flat_map_iter(|chunk| {
            let mut best: Vec<(f32, Start)> = Vec::with_capacity(want + 1);
            if cancelled.load(std::sync::atomic::Ordering::Relaxed) {
                return best;
            }
            for r in chunk {
                let bound = if best.len() >= want { best[want - 1].0 } else { f32::INFINITY };
                let extra = penalty(&r.rigid);
                let s = energy.score_bounded(&r.rigid, bound - extra) + extra;
                if s < bound && s.is_finite() {
                    let at = best.partition_point(|b| b.0 <= s);
                    best.insert(at, (s, *r));
                    best.truncate(want);
                }
            }
            let d = done.fetch_add(chunk.len(), std::sync::atomic::Ordering::Relaxed);
            if !progress(0.6 * (d + chunk.len()) as f32 / total as f32) {
                cancelled.store(true, std::sync::atomic::Ordering::Relaxed);
            }
            best
        })
        .collect();
    if cancelled.into_inner() {
        return Err(PlaceError::Cancelled);
    }
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut picked = distinct(scored.clone(), |s| s.1.rigid, settings.refined);
    // Every group (a support height, a surface) also gets its best start refined. A start is
    // scored before the body settles, and the best few by that score can all stand on one
    // piece of furniture where settling then costs more (legs against the seat: the semantic
    // term) than the floor would have; without this the floor was never refined at all.
    let mut groups: Vec<u32> = scored.iter().map(|s| s.1.group).collect();
    groups.sort_unstable();
    groups.dedup();
    for g in groups {
        if picked.iter().any(|p| p.1.group == g) {
            continue;
        }
        if let Some(best) = scored
            .iter()
            .find(|s| s.1.group == g && picked.iter().all(|p| !same_place(&p.1.rigid, &s.1.rigid)))
        {
            picked.push(*best);
        }
    }
    if picked.is_empty() {
        return Err(PlaceError::NoPlace("no candidate has a finite energy".into()));
    }
    let n_picked = picked.len();
    let refined_done = std::sync::atomic::AtomicUsize::new(0);
    let mut placements: Vec<Placement> = picked
        .par_iter()
        .map(|&(score, start)| {
            let refine_settings = RefineSettings { lowest: start.lowest, ..settings.refine };
            let start = start.rigid;
            let r = refine(energy, start, &refine_settings, &mut |_| true);
            let d = refined_done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            let _ = progress(0.6 + 0.4 * d as f32 / n_picked as f32);
            let mut terms = r.terms;
            terms.semantic = energy.semantic(&r.rigid);
            Placement {
                rigid: r.rigid,
                terms,
                start,
                start_score: score,
                evaluations: r.evaluations + 1,
            }
        })
        .collect();
    placements.retain(|p| p.terms.total().is_finite());
    let ranked = |p: &Placement| (!plausible(&p.rigid), p.terms.total() + penalty(&p.rigid));
    let mut keyed: Vec<((bool, f32), Placement)> =
        placements.into_iter().map(|p| (ranked(&p), p)).collect();
    keyed.sort_by(|a, b| a.0.0.cmp(&b.0.0).then(a.0.1.total_cmp(&b.0.1)));
    let placements: Vec<Placement> = keyed.into_iter().map(|(_, p)| p).collect();
    let evaluations = total + placements.iter().map(|p| p.evaluations).sum::<usize>();
    let placements = distinct(placements, |p| p.rigid, settings.keep);
    if placements.is_empty() {
        return Err(PlaceError::NoPlace("every refinement diverged".into()));
    }
    Ok(Found { placements, candidates: total, heights, evaluations })
}

/// How far [`refine_near`] looks around its start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct NearSettings {
    /// Horizontal radius of the local candidates (metres).
    pub radius: f32,
    /// Their spacing (metres).
    pub step: f32,
    /// Turns tried either side of the start's (radians).
    pub turn: f32,
    /// Turns tried on each side.
    pub turns: usize,
    /// Height offsets tried (metres), applied to the start's translation.
    pub heights: [f32; 5],
    /// Local candidates refined.
    pub refined: usize,
    /// The refinement.
    pub refine: RefineSettings,
    /// Whether [`super::refine_one`] first chooses the start's height among the surfaces
    /// below it ([`super::settle::settle_start`]): for a body put down by hand, which may stand
    /// on a seat it should sit on.
    pub settle: bool,
}

impl Default for NearSettings {
    fn default() -> Self {
        Self {
            radius: 0.3,
            step: 0.1,
            turn: 30f32.to_radians(),
            turns: 3,
            heights: [-0.1, -0.05, 0.0, 0.05, 0.1],
            refined: 3,
            refine: RefineSettings::default(),
            settle: false,
        }
    }
}

/// Refines a rough start robustly: the energy is not convex (a seat 30 cm away is past a
/// ridge for a purely local optimiser), so candidates around the start (a disc of `radius`,
/// turns within `turn`, a few heights) are scored once like the search's, and the optimiser
/// runs from the start and the best few of them; the lowest full energy (the semantic term
/// included, as in the search's ranking) wins. `on_step` sees the accepted states of the
/// refinement from the start first (the editor draws them, smooth terms only), then any
/// candidate that ends lower (with its semantic term); returning `false` cancels.
pub fn refine_near(
    energy: &Energy,
    start: Rigid,
    settings: &NearSettings,
    on_step: &mut dyn FnMut(&super::Step) -> bool,
) -> super::Refined {
    let mut candidates: Vec<(f32, Rigid)> = Vec::new();
    let n = (settings.radius / settings.step.max(1e-3)).floor() as i32;
    let want = settings.refined.max(1);
    let mut bound = f32::INFINITY;
    let mut scored = 1; // the start's own first evaluation is counted by `refine`
    for iz in -n..=n {
        for ix in -n..=n {
            let d = Vec3::new(ix as f32, 0.0, iz as f32) * settings.step;
            if d.length() > settings.radius + 1e-4 {
                continue;
            }
            for k in -(settings.turns as i32)..=settings.turns as i32 {
                let yaw = settings.turn * k as f32 / settings.turns.max(1) as f32;
                for h in settings.heights {
                    let r = Rigid {
                        translation: start.translation + d + Vec3::Y * h,
                        rotation: Quat::from_rotation_y(yaw) * start.rotation,
                    };
                    // below the refinement's floor (a sitter sunk into its seat): not a start
                    if settings.refine.lowest.is_some_and(|l| r.translation.y < l - 1e-4) {
                        continue;
                    }
                    let s = energy.score_bounded(&r, bound);
                    scored += 1;
                    if s < bound && s.is_finite() {
                        let at = candidates.partition_point(|c| c.0 <= s);
                        candidates.insert(at, (s, r));
                        candidates.truncate(want * 4);
                        if candidates.len() >= want * 4 {
                            bound = candidates[want * 4 - 1].0;
                        }
                    }
                }
            }
        }
    }
    let scored = scored - 1;
    let picked = distinct(candidates, |c| c.1, want);
    let mut best = refine(energy, start, &settings.refine, on_step);
    let mut evaluations = best.evaluations + scored;
    if best.cancelled {
        best.evaluations = evaluations;
        return best;
    }
    // the refined candidates are ranked by the full energy, as the search ranks its own: the
    // semantic term has no gradient, but it tells a seat from the armrest beside it
    let total = |r: &super::Refined| r.terms.smooth() + energy.semantic(&r.rigid);
    let mut best_total = total(&best);
    for (_, r) in picked {
        let cand = refine(energy, r, &settings.refine, &mut |_| true);
        evaluations += cand.evaluations;
        let cand_total = total(&cand);
        if cand_total < best_total {
            best = cand;
            best_total = cand_total;
            let mut terms = best.terms;
            terms.semantic = cand_total - terms.smooth();
            if !on_step(&super::Step { iteration: best.iterations, rigid: best.rigid, terms }) {
                best.cancelled = true;
                break;
            }
        }
    }
    best.evaluations = evaluations;
    best
}
