//! The batched SDF query's throughput as the fastest of 25 repetitions, for machines whose
//! noise moves criterion's medians (BENCHMARKS.md, "Scene and SDF"): the demo room's
//! field at 2 cm, 1 M scattered points, a body's vertices on the sofa and one point repeated,
//! one thread.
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
    let t = Instant::now();
    let sdf = Sdf::build(&scene, &bvh, SdfSettings::default(), &|_| true)?;
    let build = t.elapsed().as_secs_f64();
    // what laying the distances out for queries costs of that (`posa::sdf::grid`)
    let (flat, labels) = (sdf.values(), sdf.labels.clone());
    let t = Instant::now();
    let again = Sdf::new(sdf.origin, sdf.voxel, sdf.dims, &flat, labels, sdf.settings)?;
    let layout = t.elapsed().as_secs_f64();
    drop(again);
    println!(
        "build: {:.2} s for {} points, of which {:.0} ms laying out the distances",
        build,
        sdf.len(),
        layout * 1e3
    );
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
    // one point a million times: every load hits the cache, so this is the compute's bound
    let same = vec![Vec3::new(3.0, 0.5, 2.0); 1_000_000];
    let cases = [("scattered", &scattered), ("body", &posed.vertices), ("same", &same)];
    let mut fastest = [f64::MAX; 3];
    let mut out = Vec::new();
    for _ in 0..25 {
        for (k, (_, points)) in cases.iter().enumerate() {
            let reps = (1_000_000 / points.len()).max(1);
            let t = Instant::now();
            for _ in 0..reps {
                sdf.values_and_gradients_into(points, &mut out);
            }
            fastest[k] = fastest[k].min(t.elapsed().as_secs_f64() / reps as f64);
            std::hint::black_box(&out);
        }
    }
    for ((name, points), s) in cases.iter().zip(fastest) {
        // a digest of the numbers, so that two builds can be seen to give the same ones
        sdf.values_and_gradients_into(points, &mut out);
        let digest = out.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, (v, g)| {
            [*v, g.x, g.y, g.z]
                .iter()
                .fold(h, |h, x| (h ^ x.to_bits() as u64).wrapping_mul(0x100_0000_01b3))
        });
        println!("{name}: {:.1} M points/s (digest {digest:016x})", 1e-6 * points.len() as f64 / s);
    }
    Ok(())
}
