//! Scene hot paths on the demo room: BVH build, SDF build, SDF queries (value + gradient) and the
//! exact feature map of the full body. Run: `cargo bench --bench scene`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::Vec3;
use posa::body::{Body, DefaultBody};
use posa::bvh::TriangleBvh;
use posa::pose::PoseLibrary;
use posa::scene::{ImportOptions, Scene};
use posa::sdf::{Sdf, SdfSettings};
use std::hint::black_box;
use std::path::Path;

#[path = "common/rooms.rs"]
mod rooms;
use rooms::dense_room;

fn scene_benches(c: &mut Criterion) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/demo_room.glb");
    let scene = Scene::import(&p, &ImportOptions::default()).unwrap();
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let mut g = c.benchmark_group("demo_room");
    g.sample_size(10);
    g.bench_function("bvh build (26k triangles)", |b| {
        b.iter(|| TriangleBvh::build(black_box(&scene.vertices), &scene.triangles))
    });
    g.bench_function("sdf build 2 cm (10.3 M points, 2 threads)", |b| {
        b.iter(|| Sdf::build(&scene, &bvh, SdfSettings::default(), &|_| true).unwrap())
    });
    let sdf = Sdf::build(&scene, &bvh, SdfSettings::default(), &|_| true).unwrap();
    let pts: Vec<Vec3> = (0..1_000_000)
        .map(|i| {
            let f = i as f32;
            Vec3::new((f * 0.618_034) % 6.0, (f * 0.414_213) % 2.6, (f * 0.732_05) % 4.5)
        })
        .collect();
    g.sample_size(20);
    g.throughput(Throughput::Elements(pts.len() as u64));
    g.bench_function("sdf value+gradient (1 M points, 1 thread)", |b| {
        b.iter(|| {
            let mut acc = 0.0f32;
            for p in &pts {
                let (v, gr) = sdf.value_and_gradient(*p);
                acc += v + gr.x;
            }
            black_box(acc)
        })
    });
    g.bench_function("sdf values+gradients batched (1 M points, 1 thread)", |b| {
        let mut out = Vec::new();
        b.iter(|| {
            sdf.values_and_gradients_into(&pts, &mut out);
            black_box(out.len())
        })
    });
    let body = DefaultBody::bundled().unwrap();
    let mut params = PoseLibrary::bundled().unwrap().get("sit_upright").unwrap().to_params();
    params.transl = Vec3::new(3.15, 0.55, 3.5);
    let posed = body.pose(&params).unwrap();
    g.throughput(Throughput::Elements(posed.vertices.len() as u64));
    // the energy's access pattern: the vertices of one body, neighbours close in memory
    g.bench_function("sdf value+gradient, body vertices (13718, 1 thread)", |b| {
        b.iter(|| {
            let mut acc = 0.0f32;
            for p in &posed.vertices {
                let (v, gr) = sdf.value_and_gradient(*p);
                acc += v + gr.x;
            }
            black_box(acc)
        })
    });
    g.bench_function("sdf values+gradients batched, body vertices (13718, 1 thread)", |b| {
        let mut out = Vec::new();
        b.iter(|| {
            sdf.values_and_gradients_into(&posed.vertices, &mut out);
            black_box(out.len())
        })
    });
    g.bench_function("exact feature map, full body (13718 vertices)", |b| {
        b.iter(|| posa::features::exact(black_box(&posed.vertices), &scene, &bvh, &sdf))
    });
    g.bench_function("sdf feature map, full body (13718 vertices)", |b| {
        b.iter(|| posa::features::from_sdf(black_box(&posed.vertices), &sdf))
    });
    g.finish();
}

fn dense_benches(c: &mut Criterion) {
    for passes in [1, 2] {
        dense_bench(c, passes);
    }
}

/// A cluttered room of about 210k distinct triangles: the demo room plus nine scan-like
/// objects (icospheres subdivided five times, 20480 triangles each, with a bumpy radius) on the
/// floor, so that the triangles are curved and distinct, not the demo room's planes split.
fn cluttered_room() -> Scene {
    use posa::scene::{LabelSource, Part};
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/demo_room.glb");
    let mut scene = Scene::import(&p, &ImportOptions::default()).unwrap();
    let (mut v, mut t) = icosahedron();
    for _ in 0..5 {
        (v, t) = subdivide(&v, &t);
    }
    for k in 0..9 {
        let centre = Vec3::new(0.6 + 0.6 * (k % 3) as f32, 0.35, 1.4 + 0.55 * (k / 3) as f32);
        let base = scene.vertices.len() as u32;
        scene.vertices.extend(v.iter().map(|d| {
            let bump = 1.0 + 0.08 * (9.0 * d.x + k as f32).sin() * (7.0 * d.z).cos();
            centre + *d * 0.3 * bump
        }));
        scene.triangles.extend(t.iter().map(|f| f.map(|i| base + i)));
        scene.triangle_part.extend(std::iter::repeat_n(scene.parts.len() as u32, t.len()));
        scene.parts.push(Part {
            name: format!("ottoman_{k}"),
            names: vec![format!("ottoman_{k}")],
            label: posa::scene::labels::class_id("seating").unwrap(),
            label_source: LabelSource::Override,
            base_color: [0.5; 4],
            groups: Vec::new(),
        });
    }
    scene
}

fn icosahedron() -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let g = (1.0 + 5f32.sqrt()) / 2.0;
    let v = [
        (-1.0, g, 0.0),
        (1.0, g, 0.0),
        (-1.0, -g, 0.0),
        (1.0, -g, 0.0),
        (0.0, -1.0, g),
        (0.0, 1.0, g),
        (0.0, -1.0, -g),
        (0.0, 1.0, -g),
        (g, 0.0, -1.0),
        (g, 0.0, 1.0),
        (-g, 0.0, -1.0),
        (-g, 0.0, 1.0),
    ]
    .map(|(x, y, z)| Vec3::new(x, y, z).normalize())
    .to_vec();
    let t = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    (v, t)
}

fn subdivide(v: &[Vec3], t: &[[u32; 3]]) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut v = v.to_vec();
    let mut mid = std::collections::HashMap::new();
    let mut out = Vec::with_capacity(t.len() * 4);
    for &[a, b, c] in t {
        let mut m = |i: u32, j: u32| {
            *mid.entry((i.min(j), i.max(j))).or_insert_with(|| {
                v.push(((v[i as usize] + v[j as usize]) * 0.5).normalize());
                v.len() as u32 - 1
            })
        };
        let (ab, bc, ca) = (m(a, b), m(b, c), m(c, a));
        out.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
    }
    (v, out)
}

fn cluttered_bench(c: &mut Criterion) {
    let scene = cluttered_room();
    let n = scene.triangles.len();
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let mut g = c.benchmark_group("cluttered_room");
    g.sample_size(10);
    g.bench_function(
        format!("sdf build 2 cm ({}k distinct triangles, 2 threads)", n / 1000),
        |b| b.iter(|| Sdf::build(&scene, &bvh, SdfSettings::default(), &|_| true).unwrap()),
    );
    g.finish();
}

fn dense_bench(c: &mut Criterion, passes: usize) {
    let scene = dense_room(passes);
    let n = scene.triangles.len();
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let mut g = c.benchmark_group("dense_room");
    g.sample_size(10);
    g.bench_function(format!("bvh build ({}k triangles)", n / 1000), |b| {
        b.iter(|| TriangleBvh::build(black_box(&scene.vertices), &scene.triangles))
    });
    g.bench_function(format!("sdf build 2 cm ({}k triangles, 2 threads)", n / 1000), |b| {
        b.iter(|| Sdf::build(&scene, &bvh, SdfSettings::default(), &|_| true).unwrap())
    });
    g.finish();
}

criterion_group!(benches, scene_benches, dense_benches, cluttered_bench);
criterion_main!(benches);
