//! The batched SDF query's throughput as the fastest of 25 repetitions, for machines whose
//! noise moves criterion's medians (BENCHMARKS.md, "Scenes, sixth session"): the demo room's
//! field at 2 cm, 1 M scattered points and a body's vertices on the sofa, one thread, each with
//! the field's grid on 2 MB pages (as built) and on ordinary pages (a copy).
//!
//! `cargo run --release --example sdf_query_fastest`

use glam::Vec3;
use posa::body::{Body, DefaultBody};
use posa::bvh::TriangleBvh;
use posa::pose::PoseLibrary;
use posa::scene::{ImportOptions, Scene};
use posa::sdf::{Sdf, SdfSettings};
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/demo_room.glb");
    let scene = Scene::import(&path, &ImportOptions::default())?;
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let huge = Sdf::build(&scene, &bvh, SdfSettings::default(), &|_| true)?;
    let mut plain = huge.clone();
    // a fresh allocation without the advice: ordinary 4 kB pages
    plain.values = huge.values.to_vec();
    // the scene bench's points (benches/scene.rs)
    let scattered: Vec<Vec3> = (0..1_000_000)
        .map(|i| {
            let f = i as f32;
            Vec3::new((f * 0.618_034) % 6.0, (f * 0.414_213) % 2.6, (f * 0.732_05) % 4.5)
        })
        .collect();
    let body = DefaultBody::bundled()?;
    let mut params = PoseLibrary::bundled()?
        .get("sit_upright")
        .ok_or_else(|| anyhow::anyhow!("no sit_upright pose"))?
        .to_params();
    params.transl = Vec3::new(3.15, 0.55, 3.5);
    let posed = body.pose(&params)?;
    let cases = [
        ("scattered, 2 MB pages", &huge, &scattered),
        ("scattered, 4 kB pages", &plain, &scattered),
        ("body, 2 MB pages", &huge, &posed.vertices),
        ("body, 4 kB pages", &plain, &posed.vertices),
    ];
    let mut fastest = [f64::MAX; 4];
    let mut out = Vec::new();
    for _ in 0..25 {
        for (k, (_, sdf, points)) in cases.iter().enumerate() {
            let reps = (1_000_000 / points.len()).max(1);
            let t = Instant::now();
            for _ in 0..reps {
                sdf.values_and_gradients_into(points, &mut out);
            }
            fastest[k] = fastest[k].min(t.elapsed().as_secs_f64() / reps as f64);
            std::hint::black_box(&out);
        }
    }
    for ((name, _, points), s) in cases.iter().zip(fastest) {
        println!("{name}: {:.1} M points/s", 1e-6 * points.len() as f64 / s);
    }
    Ok(())
}
