//! The full-resolution check of a placement: the full body against the scene's exact
//! distances and the people already placed, and the figures it gives.

use super::metrics::{contact, non_collision};
use super::obstacle::MeshVolume;
use super::occupant::{Occupant, finite_bounds};
use super::world::World;
use crate::features;
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// The full-resolution check of a placement.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Check {
    /// Non-collision score of the full body against the exact distances.
    pub non_collision: f32,
    /// Contact score (1 if any vertex touches).
    pub contact: f32,
    /// Full-body vertices inside other people's closed meshes (deeper than the tolerance).
    pub overlapping_vertices: usize,
    /// The share of full-body vertices deeper than [`DEEP`] inside the scene: a body sunk into
    /// a cushion has almost none, one through a wall has many.
    pub deep: f32,
    /// Whether the body rests on something: a vertex in the lowest [`SUPPORT_SHARE`] of the
    /// body's height is in contact with an upward-facing surface (the field's gradient within
    /// 45 degrees of +Y): feet on the floor, buttocks on a seat with the feet hanging, a back on
    /// a bed. A body held up by a hand against a cabinet's side is not.
    #[serde(default = "yes")]
    pub supported: bool,
}

fn yes() -> bool {
    true
}

/// The share of a body's height, from its lowest point, whose contacts can hold it up
/// ([`Check::supported`]).
pub const SUPPORT_SHARE: f32 = 1.0 / 3.0;

/// The depth (metres) below which a vertex counts as deep inside the scene.
pub const DEEP: f32 = 0.02;

/// Checks a placement on the full body: exact distances and the bodies already placed.
pub(crate) fn check(
    world: &World,
    faces: &[[u32; 3]],
    vertices: &[Vec3],
    others: &[Occupant],
    tolerance: f32,
) -> (Check, features::FeatureMap) {
    let map = features::exact(vertices, world.scene, world.bvh, world.sdf);
    // both ways: a hand in someone's torso puts the hand's vertices inside the torso, not the
    // torso's inside the hand
    let (lo, hi) = finite_bounds(vertices);
    let mut overlapping =
        others.iter().map(|o| o.penetrating_within(vertices, (lo, hi), tolerance)).sum::<usize>();
    let near: Vec<&Occupant> =
        others.iter().filter(|o| o.obstacle.may_touch(lo, hi, 0.0)).collect();
    if !near.is_empty() {
        let own = MeshVolume::new(vertices, faces);
        overlapping +=
            near.iter().map(|o| own.penetrating_vertices(&o.vertices, tolerance)).sum::<usize>();
    }
    let c = Check {
        non_collision: non_collision(&map.distance),
        contact: contact(&map.distance),
        overlapping_vertices: overlapping,
        deep: map.distance.iter().filter(|d| **d < -DEEP).count() as f32
            / map.distance.len().max(1) as f32,
        supported: {
            let bottom = lo.y + SUPPORT_SHARE * (hi.y - lo.y);
            let low: Vec<Vec3> = vertices
                .iter()
                .zip(&map.distance)
                .filter(|(v, d)| v.y <= bottom && d.abs() < features::CONTACT_DISTANCE)
                .map(|(v, _)| *v)
                .collect();
            let cos45 = std::f32::consts::FRAC_1_SQRT_2;
            world.sdf.values_and_gradients(&low).iter().any(|(_, g)| g.y > cos45 * g.length())
        },
    };
    (c, map)
}

/// The most a placement is raised out of the surface it rests on (metres, [`DEEP`]): the
/// optimum of the contact and penetration terms can leave the resting vertices below the
/// surface (a stander whose map pulls its hands towards a stool sinks its feet 2 cm into the
/// floor); a body sunk further is left to the check.
pub const MAX_LIFT: f32 = DEEP;

/// How far to raise a body so that it rests on the surfaces under it rather than in them: the
/// depth of its deepest vertex among those inside an upward-facing surface (the field's
/// gradient within 45 degrees of +Y: feet in a floor, buttocks in a seat, a back in a mattress),
/// if that is at most [`MAX_LIFT`] and more than 0.1 mm. `distances` are the vertices' exact
/// signed distances (the check's map).
pub fn rest_lift(world: &World, vertices: &[Vec3], distances: &[f32]) -> Option<f32> {
    let sunk: Vec<(Vec3, f32)> =
        vertices.iter().zip(distances).filter(|(_, d)| **d < 0.0).map(|(v, d)| (*v, *d)).collect();
    if sunk.is_empty() {
        return None;
    }
    let points: Vec<Vec3> = sunk.iter().map(|(v, _)| *v).collect();
    let cos45 = std::f32::consts::FRAC_1_SQRT_2;
    let deepest = world
        .sdf
        .values_and_gradients(&points)
        .iter()
        .zip(&sunk)
        .filter(|((_, g), _)| g.y > cos45 * g.length())
        .map(|(_, (_, d))| -d)
        .fold(0.0f32, f32::max);
    (deepest > 1e-4 && deepest <= MAX_LIFT).then_some(deepest)
}
