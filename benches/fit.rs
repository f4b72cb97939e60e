//! Monocular fitting (BENCHMARKS.md "Monocular fitting"): one fit of a body the population search
//! placed in the demo room, from noisy, partly occluded keypoints of the evaluation set, in each
//! contact mode; and (BENCHMARKS.md "Clothed scans") one body proxy fitted to a dressed scan of
//! the synthetic set. The goal of each: one fit <= 5 s on 2 cores.
//!
//! `cargo bench --bench fit`

use criterion::{Criterion, criterion_group, criterion_main};
use posa::body::DefaultBody;
use posa::bvh::TriangleBvh;
use posa::fit::eval::{SetSettings, make_case, pose_generator};
use posa::fit::{ContactMode, FitSettings, Fitter, PosePrior};
use posa::model::PosaModel;
use posa::place::World;
use posa::scene::{ImportOptions, Scene};
use posa::sdf::SdfSettings;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes/demo_room.glb");
    let scene = Scene::import(path.as_ref(), &ImportOptions::default()).unwrap();
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let (sdf, _) =
        posa::sdf::cache::build_cached(&scene, &bvh, SdfSettings::default(), &|_| true).unwrap();
    let world = World { scene: &scene, bvh: &bvh, sdf: &sdf };
    let body = DefaultBody::bundled().unwrap();
    let model = PosaModel::bundled().unwrap();
    let prior = PosePrior::bundled().unwrap();
    let fitter = Fitter::new(&body, &model, &prior).unwrap();
    // the first case of the evaluation set `posa fit-eval --seed 1` makes
    let set = SetSettings { seed: 1, ..Default::default() };
    let generator = pose_generator(&body, 1, 8).unwrap();
    let case = (0..8)
        .find_map(|i| {
            make_case(&world, &body, &model, fitter.landmarks(), &generator, i, &set).unwrap()
        })
        .expect("a case");
    let mut g = c.benchmark_group("fit");
    g.sample_size(10);
    for mode in [ContactMode::None, ContactMode::Prox, ContactMode::Posa] {
        let settings = FitSettings { contacts: mode, ..Default::default() };
        g.bench_function(format!("one fit, contacts {} ({})", mode.name(), case.name), |b| {
            b.iter(|| {
                black_box(
                    fitter
                        .fit(&case.camera, &case.keypoints, Some(&sdf), &settings, &mut |_| true)
                        .unwrap(),
                )
            })
        });
    }
    g.finish();
}

fn scan_fit(c: &mut Criterion) {
    use posa::fit::scan_eval::dressed_set;
    use posa::fit::{ScanFitSettings, ScanFitter};
    let body = DefaultBody::bundled().unwrap();
    let prior = PosePrior::bundled().unwrap();
    let settings = ScanFitSettings::default();
    let fitter = ScanFitter::new(&body, &prior, settings.body_points).unwrap();
    // the second case of `posa fit-scan-eval --seed 1`: a jacket over the torso and arms
    let case = dressed_set(&body, 2, 1).unwrap().remove(1);
    let mut g = c.benchmark_group("fit");
    g.sample_size(10);
    let name = format!("one scan fit ({}, {})", case.variant, case.garment.name());
    g.bench_function(name, |b| {
        b.iter(|| {
            black_box(
                fitter
                    .fit_any(
                        "bench".as_ref(),
                        &case.vertices,
                        &case.triangles,
                        &settings,
                        &mut |_| {},
                    )
                    .unwrap(),
            )
        })
    });
    g.finish();
}

criterion_group!(benches, bench, scan_fit);
criterion_main!(benches);
