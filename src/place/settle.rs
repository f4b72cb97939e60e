//! The start height of a body put down by hand (the editor's drop and drag, `posa place
//! --settle`): where the cursor put it, its lowest point rests on the surface under the cursor,
//! which is right for a stander and wrong for a sitter dropped on a seat (feet on the cushion).
//! [`settle_start`] moves the start so that one of the body's generated contact regions (feet,
//! buttocks, back: its contact vertices binned by height) rests on one of the surfaces below
//! it, and keeps the start of lowest score; [`super::refine_near`] settles it from there.

use super::energy::{Energy, Rigid};
use super::world::World;
use glam::Vec3;

/// Contact regions tried: the contact vertices binned by height above the body's lowest
/// point, this far apart (metres).
const REGION_STEP: f32 = 0.05;

/// At most this many regions, the lowest first.
const REGIONS: usize = 12;

/// Surfaces closer in height than this (metres) count as one.
const SAME_SURFACE: f32 = 0.03;

/// Heights of the surfaces below `(x, z)`: every hit of a ray cast straight down from above the
/// scene (a seat, the floor under it), highest first, [`SAME_SURFACE`] apart at least.
pub fn surfaces_below(world: &World, x: f32, z: f32) -> Vec<f32> {
    let (_, hi) = world.scene.bounds();
    let mut out: Vec<f32> = Vec::new();
    let mut origin = Vec3::new(x, hi.y + 0.5, z);
    for _ in 0..8 {
        let Some(hit) = world.bvh.ray_cast(origin, Vec3::NEG_Y, 1e3) else { break };
        if out.iter().all(|h| (h - hit.point.y).abs() > SAME_SURFACE) {
            out.push(hit.point.y);
        }
        origin = hit.point - Vec3::Y * 0.01;
    }
    out
}

/// The start a refinement of a body put down by hand begins from: the translation (no turn)
/// that rests one of its contact regions on a surface below it (under the pelvis and 0.2 m to
/// each side), within 0.2 m of where it was put along x and z (a sitter dropped on a sofa's
/// middle may need to slide forward onto the seat), scored as the search scores its candidates
/// ([`Energy::score_bounded`]); the start as given competes too. `lowest` is the height (world
/// y) of the body's lowest full-resolution vertex as given. Returns the start and the number of
/// starts scored.
pub fn settle_start(world: &World, energy: &Energy, lowest: f32) -> (Rigid, usize) {
    let level = energy.vertices(&Rigid::IDENTITY);
    let pivot = energy.pivot();
    let mut regions: Vec<f32> = Vec::new();
    for (i, v) in level.iter().enumerate() {
        if energy.in_contact(i) {
            let d = ((v.y - lowest) / REGION_STEP).round() * REGION_STEP;
            if !regions.contains(&d) {
                regions.push(d);
            }
        }
    }
    regions.sort_by(f32::total_cmp);
    regions.truncate(REGIONS);
    let offsets: Vec<Vec3> = (-2..=2)
        .flat_map(|i| (-2..=2).map(move |k| Vec3::new(i as f32 * 0.1, 0.0, k as f32 * 0.1)))
        .collect();
    let mut surfaces: Vec<f32> = Vec::new();
    for o in [Vec3::ZERO, Vec3::X * 0.2, Vec3::X * -0.2, Vec3::Z * 0.2, Vec3::Z * -0.2] {
        for h in surfaces_below(world, pivot.x + o.x, pivot.z + o.z) {
            if surfaces.iter().all(|s| (s - h).abs() > SAME_SURFACE) {
                surfaces.push(h);
            }
        }
    }
    let mut best = (energy.score_bounded(&Rigid::IDENTITY, f32::INFINITY), Vec3::ZERO);
    let mut scored = 1;
    for &h in &surfaces {
        for &d in &regions {
            let dy = h - (lowest + d);
            for o in &offsets {
                let t = *o + Vec3::Y * dy;
                let e = energy.score_bounded(&Rigid { translation: t, ..Rigid::IDENTITY }, best.0);
                scored += 1;
                if e < best.0 {
                    best = (e, t);
                }
            }
        }
    }
    (Rigid { translation: best.1, ..Rigid::IDENTITY }, scored)
}
