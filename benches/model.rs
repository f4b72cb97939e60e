//! The model's hot paths on the real level sizes: sampling feature maps (batch 1 and 50) and
//! one training step (batch 64). Run: `cargo bench --bench model`.

use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use burn::tensor::Distribution;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use posa::mesh::Hierarchy;
use posa::model::infer::{Decoder, Precision};
use posa::model::train::{Examples, normal};
use posa::model::{CvaeConfig, MeshLevels, cvae::loss};
use rand::SeedableRng;

fn model_benches(c: &mut Criterion) {
    let h = Hierarchy::bundled().expect("bundled hierarchy");
    let device = Device::flex();
    let mesh = MeshLevels::new(
        [h.spirals(2), h.spirals(3), h.spirals(4)],
        [h.kept(2), h.kept(3)],
        &device,
    );
    let counts = mesh.vertex_counts();
    let config = CvaeConfig::new(counts.clone());
    device.seed(0);
    let model = config.init(&device);
    let v = counts[0];
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let mut g = c.benchmark_group("model");
    g.sample_size(20);
    // the path `PosaModel::sample` takes: the inference decoder, parameters pulled out once,
    // at the precision this machine runs fastest (bf16 on AMX tiles where the CPU has them),
    // and the same decoder with burn's f32 matmuls beside it
    let decoder = Decoder::new(&model, &mesh);
    let mut exact = decoder.clone();
    exact.set_precision(Precision::Exact);
    // one body's vertices, as `PosaModel::sample` decodes n latents of one body
    let xyz: Vec<f32> = Tensor::<3>::random([1, v, 3], Distribution::Default, &device)
        .into_data()
        .try_into_vec()
        .expect("f32");
    for batch in [1usize, 50] {
        g.throughput(Throughput::Elements(batch as u64));
        // the differentiable decoder on the same inputs, the reference (and the path before)
        let xyz_t = Tensor::<3>::from_data(TensorData::new(xyz.clone(), [1, v, 3]), &device)
            .repeat_dim(0, batch);
        g.bench_function(format!("Cvae::decode {batch} feature map(s), {v} vertices"), |b| {
            b.iter(|| {
                let z = normal(&mut rng, batch, config.z_dim, &device);
                let d = model.decode(xyz_t.clone(), z, &mesh);
                d.contact_probability().into_data()
            })
        });
        for (name, d) in [("exact", &exact), ("fastest", &decoder)] {
            let p = d.precision();
            g.bench_function(
                format!("sample {batch} feature map(s), {v} vertices, {name} ({p:?})"),
                |b| {
                    b.iter(|| {
                        let z = normal(&mut rng, batch, config.z_dim, &device);
                        let z: Vec<f32> = z.into_data().try_into_vec().expect("f32");
                        d.decode(&xyz, &z).contact_probability()
                    })
                },
            );
        }
    }
    // the reference's semantic filter through the shipped model: a scene that has the class
    // the map touches (one map decoded) and one that has none (50 latents decoded)
    {
        use posa::body::{Body, DefaultBody};
        let shipped = posa::model::PosaModel::bundled().expect("shipped model");
        let body = DefaultBody::bundled().expect("bundled body");
        let params = posa::pose::PoseLibrary::bundled()
            .expect("poses")
            .get("sit_upright")
            .expect("a pose")
            .to_params();
        let posed = body.pose(&params).expect("posed");
        // the public call end to end (canonical frame, latents, decode, sigmoid, log-softmax)
        for n in [1usize, 50] {
            g.throughput(Throughput::Elements(n as u64));
            g.bench_function(format!("PosaModel::sample {n} map(s), shipped model"), |b| {
                b.iter(|| shipped.sample(&posed, &params, n, 7).expect("maps"))
            });
        }
        g.throughput(Throughput::Elements(1));
        // a map carried onto the full body (colours, the placement's contact probabilities)
        let map = shipped.sample(&posed, &params, 1, 7).expect("maps").remove(0);
        g.bench_function("PosaModel::on_full_body 1 map, 13718 vertices", |b| {
            b.iter(|| shipped.on_full_body(std::hint::black_box(&map)))
        });
        for (name, present) in [("every class", true), ("no class", false)] {
            let classes = vec![present; 42];
            g.bench_function(format!("sample_in_scene 1 map, {name} in the scene"), |b| {
                b.iter(|| shipped.sample_in_scene(&posed, &params, 1, 3, &classes).expect("maps"))
            });
        }
    }
    // one training step at batch 64 on random data
    let n = 64;
    let verts: Vec<f32> =
        (0..n * v * 3).map(|i| ((i * 7919) % 1000) as f32 / 1000.0 - 0.5).collect();
    let contact: Vec<u8> = (0..n * v).map(|i| (i % 3 == 0) as u8).collect();
    let class: Vec<u8> = contact.iter().map(|&c| c * 2).collect();
    let ex = Examples { vertices: &verts, contact: &contact, class: &class, vertex_count: v };
    let ad = device.clone().autodiff();
    let mesh_ad =
        MeshLevels::new([h.spirals(2), h.spirals(3), h.spirals(4)], [h.kept(2), h.kept(3)], &ad);
    let mut model = config.init(&ad);
    let mut optim = AdamConfig::new().init();
    let idx: Vec<usize> = (0..n).collect();
    g.sample_size(10);
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("train step, batch 64", |b| {
        b.iter(|| {
            let (input, c, oh) = ex.batch(&idx, 42, &ad);
            let eps = normal(&mut rng, n, config.z_dim, &ad);
            let (d, mu, lv) = model.forward(input, eps, &mesh_ad);
            let t = loss(&d, c, oh, mu, lv).total(0.1);
            let grads = GradientsParams::from_grads(t.backward(), &model);
            model = optim.step(1e-3, model.clone(), grads);
        })
    });
    g.finish();
}

criterion_group!(benches, model_benches);
criterion_main!(benches);
