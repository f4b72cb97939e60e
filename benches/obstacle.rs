//! Placed bodies as obstacles: the signed distance of every vertex of one body (13718) to the
//! capsules of another, the hot path of the body-body term, and the cost of fitting an obstacle.
//! Run: `cargo bench --bench obstacle`.

use criterion::{Criterion, criterion_group, criterion_main};
use glam::Vec3;
use posa::body::{Body, DefaultBody};
use posa::place::obstacle::{BodyObstacle, CapsuleFit, FitSettings, MeshVolume};
use posa::pose::PoseLibrary;
use std::hint::black_box;

fn obstacle(c: &mut Criterion) {
    let body = DefaultBody::bundled().unwrap();
    let sit = PoseLibrary::bundled().unwrap().get("sit_upright").unwrap().to_params();
    let posed = body.pose(&sit).unwrap();
    let obstacle = BodyObstacle::from_posed(&body, &[], &posed).unwrap();
    // a second body beside the first, close enough that most of it is within the box
    let other: Vec<Vec3> = posed.vertices.iter().map(|v| *v + Vec3::new(0.35, 0.0, 0.1)).collect();
    let mut g = c.benchmark_group("body_obstacle");
    g.bench_function("signed_distance x 13718 vertices", |b| {
        b.iter(|| {
            let mut sum = 0.0f32;
            let mut grad = Vec3::ZERO;
            for v in black_box(&other) {
                let (d, g) = obstacle.signed_distance(*v);
                sum += d;
                grad += g;
            }
            black_box((sum, grad))
        })
    });
    g.bench_function("signed_distance_capped 0.05 x 13718 vertices", |b| {
        b.iter(|| {
            let mut sum = 0.0f32;
            for v in black_box(&other) {
                sum += obstacle.signed_distance_capped(*v, 0.05).0;
            }
            black_box(sum)
        })
    });
    g.bench_function("signed_distance_capped 0 x 13718 vertices", |b| {
        b.iter(|| {
            let mut sum = 0.0f32;
            for v in black_box(&other) {
                sum += obstacle.signed_distance_capped(*v, 0.0).0;
            }
            black_box(sum)
        })
    });
    let mesh = MeshVolume::new(&posed.vertices, body.faces());
    g.bench_function("MeshVolume::penetrating_vertices x 13718 vertices", |b| {
        b.iter(|| black_box(mesh.penetrating_vertices(black_box(&other), 0.005)))
    });
    let fit = CapsuleFit::new(&body, &[], &FitSettings::default()).unwrap();
    g.bench_function("CapsuleFit::new (T-pose, membership)", |b| {
        b.iter(|| black_box(CapsuleFit::new(&body, &[], &FitSettings::default()).unwrap()))
    });
    g.bench_function("CapsuleFit::obstacle (fit to a pose)", |b| {
        b.iter(|| black_box(fit.obstacle(black_box(&posed)).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, obstacle);
criterion_main!(benches);
