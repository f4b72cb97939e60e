//! Posing the full default body (13718 vertices): the hot path of every drag in the editor and
//! of every energy evaluation that poses. Run: `cargo bench --bench posing`.

use criterion::{Criterion, criterion_group, criterion_main};
use glam::Vec3;
use posa::body::{Body, BodyParams, DefaultBody, PosedBody};
use posa::pose::PoseLibrary;
use std::hint::black_box;

fn posing(c: &mut Criterion) {
    let body = DefaultBody::bundled().unwrap();
    let sit = PoseLibrary::bundled().unwrap().get("sit_upright").unwrap().to_params();
    let mut out = PosedBody::default();
    let mut g = c.benchmark_group("pose_default_body");
    g.bench_function("pose (shape cached)", |b| {
        let mut p = sit.clone();
        let mut k = 0.0f32;
        b.iter(|| {
            k += 1e-3;
            p.global_orient = Vec3::new(0.0, k, 0.0);
            body.pose_into(black_box(&p), &mut out).unwrap();
            black_box(&out.vertices);
        })
    });
    g.bench_function("pose + new shape (10 betas)", |b| {
        let mut p = BodyParams { betas: vec![0.5; 10], ..sit.clone() };
        let mut k = 0.0f32;
        b.iter(|| {
            k += 1e-3;
            p.betas[0] = k;
            body.pose_into(black_box(&p), &mut out).unwrap();
            black_box(&out.vertices);
        })
    });
    g.finish();
}

criterion_group!(benches, posing);
criterion_main!(benches);
