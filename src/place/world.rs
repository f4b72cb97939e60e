//! The scene and the fields placement reads from it.

use crate::bvh::TriangleBvh;
use crate::scene::Scene;
use crate::sdf::Sdf;

/// The scene with the fields placement reads.
#[derive(Clone, Copy)]
pub struct World<'a> {
    /// The scene.
    pub scene: &'a Scene,
    /// Its BVH (exact distances for the final check, ray casts for support surfaces).
    pub bvh: &'a TriangleBvh,
    /// Its signed distance field (the energy).
    pub sdf: &'a Sdf,
}
