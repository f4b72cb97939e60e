//! Scenes the benches share (included with `#[path]`, as benches are separate crates).

use posa::scene::{ImportOptions, Scene};
use std::path::Path;

/// A denser room: the demo room with every triangle split four ways `passes` times, which keeps
/// the geometry (and the grid) and multiplies the triangle count (1: 104k, 2: 415k).
pub fn dense_room(passes: usize) -> Scene {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/demo_room.glb");
    let mut scene = Scene::import(&p, &ImportOptions::default()).unwrap();
    for _ in 0..passes {
        let mut tris = Vec::with_capacity(scene.triangles.len() * 4);
        let mut parts = Vec::with_capacity(scene.triangles.len() * 4);
        for (t, &[a, b, c]) in scene.triangles.iter().enumerate() {
            let [pa, pb, pc] = [a, b, c].map(|i| scene.vertices[i as usize]);
            let base = scene.vertices.len() as u32;
            scene.vertices.extend([(pa + pb) * 0.5, (pb + pc) * 0.5, (pc + pa) * 0.5]);
            let (ab, bc, ca) = (base, base + 1, base + 2);
            tris.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
            parts.extend([scene.triangle_part[t]; 4]);
        }
        scene.triangles = tris;
        scene.triangle_part = parts;
    }
    scene
}
