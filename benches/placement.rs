//! Placement hot paths (BENCHMARKS.md): refining one body from a start within 0.3 m and 30
//! degrees of a good placement with each optimiser, scoring the search's candidates, and
//! populating one body end to end in the demo room and in a room twice its area, and
//! suggesting poses at a seat (the first suggestion, the whole ranking).
//!
//! `cargo bench --bench placement`

use criterion::{Criterion, criterion_group, criterion_main};
use glam::{Quat, Vec3};
use posa::body::{Body, DefaultBody};
use posa::bvh::TriangleBvh;
use posa::export::{MeshExport, scene_meshes, write_glb};
use posa::model::PosaModel;
use posa::place::*;
use posa::pose::PoseLibrary;
use posa::scene::Scene;
use posa::sdf::{Sdf, SdfSettings};
use std::hint::black_box;

#[path = "common/rooms.rs"]
mod rooms;

#[path = "../tests/common/room.rs"]
#[allow(dead_code, reason = "the benches use only some of the test room's helpers")]
mod room;
use room::Room;

fn demo_room() -> Room {
    Room::load(room::demo_room_path())
}

/// The demo room and a copy of it beside it (twice the area and the triangles).
fn double_room(room: &Scene) -> Room {
    let mut parts: Vec<MeshExport> = scene_meshes(room);
    let shifted: Vec<MeshExport> = parts
        .iter()
        .map(|m| MeshExport {
            name: format!("{}_copy", m.name),
            positions: m.positions.iter().map(|p| *p + Vec3::new(6.2, 0.0, 0.0)).collect(),
            ..m.clone()
        })
        .collect();
    parts.extend(shifted);
    let dir = std::env::temp_dir().join("posa-bench-double-room");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("double_room.glb");
    write_glb(&path, &parts).unwrap();
    Room::load(&path)
}

fn bench(c: &mut Criterion) {
    let room = demo_room();
    let world = World { scene: &room.scene, bvh: &room.bvh, sdf: &room.sdf };
    let body = DefaultBody::bundled().unwrap();
    let model = PosaModel::bundled().unwrap();
    let params = PoseLibrary::bundled().unwrap().get("sit_upright").unwrap().to_params();
    let request = Request { name: "sit_upright".into(), params: params.clone() };
    let settings = PopulateSettings::default();

    // a good placement, and starts 0.3 m and 30 degrees away from it
    let good = match place_one(
        &Placer { world, body: &body, model: &model, settings: &settings },
        &request,
        &[],
        3,
        &|_| true,
    )
    .unwrap()
    {
        Outcome::Placed(p) => p.rigid,
        Outcome::Unplaced { reason, .. } => panic!("{reason}"),
    };
    let posed = body.pose(&params).unwrap();
    let map = model.sample(&posed, &params, 1, 3).unwrap().remove(0);
    let level: Vec<Vec3> =
        model.level_vertices().iter().map(|&i| posed.vertices[i as usize]).collect();
    let pivot = posed.body_joints[0];
    let energy = Energy::new(&room.sdf, &level, pivot, &map, EnergyWeights::default()).unwrap();
    let starts: Vec<Rigid> = (0..8)
        .map(|k| {
            let a = k as f32 * std::f32::consts::TAU / 8.0;
            Rigid {
                translation: good.translation + Vec3::new(a.cos(), 0.0, a.sin()) * 0.3,
                rotation: Quat::from_rotation_y(if k % 2 == 0 { 0.52 } else { -0.52 })
                    * good.rotation,
            }
        })
        .collect();
    let good_e = energy.smooth_terms(&good).smooth();
    for method in [Method::LevenbergMarquardt, Method::Lbfgs, Method::Adam] {
        let s = RefineSettings { method, ..Default::default() };
        let (mut evals, mut worse) = (0, 0);
        let mut energies = Vec::new();
        for st in &starts {
            let r = refine(&energy, *st, &s, &mut |_| true);
            evals += r.evaluations;
            energies.push(r.terms.smooth());
            if r.terms.smooth() > good_e * 1.1 + 0.01 {
                worse += 1;
            }
        }
        energies.sort_by(f32::total_cmp);
        eprintln!(
            "{method:?}: {:.1} evaluations per refinement, median final energy {:.4} (the \
             search's {good_e:.4}), {worse} of {} starts ended >10% above it",
            evals as f32 / starts.len() as f32,
            energies[energies.len() / 2],
            starts.len()
        );
        c.bench_function(&format!("refine 0.3 m / 30° ({method:?})"), |b| {
            let mut k = 0;
            b.iter(|| {
                k = (k + 1) % starts.len();
                black_box(refine(&energy, starts[k], &s, &mut |_| true))
            })
        });
    }

    {
        let s = NearSettings::default();
        let (mut evals, mut worse) = (0, 0);
        for st in &starts {
            let r = refine_near(&energy, *st, &s, &mut |_| true);
            evals += r.evaluations;
            if r.terms.smooth() > good_e * 1.1 + 0.01 {
                worse += 1;
            }
        }
        eprintln!(
            "refine_near (local candidates + LM): {:.1} evaluations per refinement, {worse} of {} \
             starts ended >10% above the search's energy",
            evals as f32 / starts.len() as f32,
            starts.len()
        );
        c.bench_function("refine_near 0.3 m / 30° (local candidates + LM)", |b| {
            let mut k = 0;
            b.iter(|| {
                k = (k + 1) % starts.len();
                black_box(refine_near(&energy, starts[k], &s, &mut |_| true))
            })
        });
    }

    let mut g = c.benchmark_group("populate");
    g.sample_size(10);
    g.bench_function("score every candidate (demo room)", |b| {
        let lowest = posed.vertices.iter().map(|v| v.y).fold(f32::MAX, f32::min) - pivot.y;
        let s = SearchSettings { refined: 1, keep: 1, ..Default::default() };
        b.iter(|| {
            black_box(search(&energy, &room.scene, &room.bvh, &room.sdf, lowest, &s, &|_| true))
        })
    });
    g.bench_function("what the room affords (demo room)", |b| {
        b.iter(|| black_box(Affordances::find(&world)))
    });
    let anywhere = PopulateSettings {
        search: SearchSettings { support: Support::Anywhere, ..Default::default() },
        ..Default::default()
    };
    g.bench_function("one body end to end, whole-scene search (demo room)", |b| {
        b.iter(|| {
            black_box(place_one(
                &Placer { world, body: &body, model: &model, settings: &anywhere },
                &request,
                &[],
                3,
                &|_| true,
            ))
        })
    });
    g.bench_function("one body end to end (demo room)", |b| {
        b.iter(|| {
            black_box(place_one(
                &Placer { world, body: &body, model: &model, settings: &settings },
                &request,
                &[],
                3,
                &|_| true,
            ))
        })
    });
    let double = double_room(&room.scene);
    let world2 = World { scene: &double.scene, bvh: &double.bvh, sdf: &double.sdf };
    g.bench_function("one body end to end (twice the area and triangles)", |b| {
        b.iter(|| {
            black_box(place_one(
                &Placer { world: world2, body: &body, model: &model, settings: &settings },
                &request,
                &[],
                3,
                &|_| true,
            ))
        })
    });
    // the same room with every triangle split four ways twice: 16x the triangles, same area
    // (built without the cache, which is keyed to the demo room's path)
    let dense = rooms::dense_room(2);
    let dense_bvh = TriangleBvh::build(&dense.vertices, &dense.triangles);
    let dense_sdf = Sdf::build(&dense, &dense_bvh, SdfSettings::default(), &|_| true).unwrap();
    let world3 = World { scene: &dense, bvh: &dense_bvh, sdf: &dense_sdf };
    g.bench_function("one body end to end (16x the triangles, same area)", |b| {
        b.iter(|| {
            black_box(place_one(
                &Placer { world: world3, body: &body, model: &model, settings: &settings },
                &request,
                &[],
                3,
                &|_| true,
            ))
        })
    });
    g.finish();

    // "what would a person do here?" at a dining chair's seat, every library pose: the time to
    // the first suggestion (the editor's first ghost) and to the whole ranking
    let mut g = c.benchmark_group("suggest");
    g.sample_size(10);
    let library = PoseLibrary::bundled().unwrap();
    let requests: Vec<Request> = library
        .poses()
        .iter()
        .map(|p| Request { name: p.name.clone(), params: p.to_params() })
        .collect();
    let affords = Affordances::find(&world);
    let placer = Placer { world, body: &body, model: &model, settings: &settings };
    let at = SuggestSettings { at: Vec3::new(3.95, 0.45, 0.77), radius: 0.75, seed: 0 };
    g.bench_function(
        format!("first suggestion at a dining chair ({} poses)", requests.len()),
        |b| {
            b.iter_custom(|iterations| {
                let mut total = std::time::Duration::ZERO;
                for _ in 0..iterations {
                    let start = std::time::Instant::now();
                    let first = std::sync::Mutex::new(None);
                    let found = |_: &[&Placed]| {
                        first.lock().unwrap().get_or_insert_with(|| start.elapsed());
                    };
                    let keep_going = |_: f32| first.lock().unwrap().is_none();
                    let _ =
                        suggest_with(&placer, &affords, &requests, &[], &at, &keep_going, &found);
                    total += first.into_inner().unwrap().expect("a suggestion");
                }
                total
            })
        },
    );
    g.bench_function(
        format!("the whole ranking at a dining chair ({} poses)", requests.len()),
        |b| b.iter(|| black_box(suggest(&placer, &affords, &requests, &[], &at, &|_| true))),
    );
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
