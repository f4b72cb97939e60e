//! The bundled demo room with its BVH and (cached) distance field, and the bundled body and
//! model, loaded once per test binary (the placement bench includes this file too).

use posa::body::DefaultBody;
use posa::bvh::TriangleBvh;
use posa::model::PosaModel;
use posa::scene::{ImportOptions, Scene};
use posa::sdf::{Sdf, SdfSettings};
use std::path::Path;
use std::sync::OnceLock;

/// A scene's scene, BVH and field.
pub struct Room {
    /// The scene.
    pub scene: Scene,
    /// Its BVH.
    pub bvh: TriangleBvh,
    /// Its signed distance field (from the cache beside the file when it holds it).
    pub sdf: Sdf,
}

impl Room {
    /// Imports a scene file and builds (or reads) its BVH and field.
    pub fn load(path: &Path) -> Room {
        let scene = Scene::import(path, &ImportOptions::default()).unwrap();
        let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
        let (sdf, _) =
            posa::sdf::cache::build_cached(&scene, &bvh, SdfSettings::default(), &|_| true)
                .unwrap();
        Room { scene, bvh, sdf }
    }
}

/// The bundled demo room's file.
pub fn demo_room_path() -> &'static Path {
    concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes/demo_room.glb").as_ref()
}

/// The demo room, loaded on first use.
pub fn room() -> &'static Room {
    static ROOM: OnceLock<Room> = OnceLock::new();
    ROOM.get_or_init(|| Room::load(demo_room_path()))
}

/// The bundled default body, loaded on first use.
pub fn body() -> &'static DefaultBody {
    static BODY: OnceLock<DefaultBody> = OnceLock::new();
    BODY.get_or_init(|| DefaultBody::bundled().unwrap())
}

/// The shipped model, loaded on first use.
pub fn model() -> &'static PosaModel {
    static MODEL: OnceLock<PosaModel> = OnceLock::new();
    MODEL.get_or_init(|| PosaModel::bundled().unwrap())
}
