//! The bundled demo room with its BVH and (cached) distance field, loaded once per test binary.

use posa::bvh::TriangleBvh;
use posa::scene::{ImportOptions, Scene};
use posa::sdf::{Sdf, SdfSettings};
use std::sync::OnceLock;

/// The demo room's scene, BVH and field.
pub struct Room {
    /// The scene.
    pub scene: Scene,
    /// Its BVH.
    pub bvh: TriangleBvh,
    /// Its signed distance field (from the cache beside the asset).
    pub sdf: Sdf,
}

/// The demo room, loaded on first use.
pub fn room() -> &'static Room {
    static ROOM: OnceLock<Room> = OnceLock::new();
    ROOM.get_or_init(|| {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes/demo_room.glb");
        let scene = Scene::import(path.as_ref(), &ImportOptions::default()).unwrap();
        let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
        let (sdf, _) =
            posa::sdf_cache::build_cached(&scene, &bvh, SdfSettings::default(), &|_| true).unwrap();
        Room { scene, bvh, sdf }
    })
}
