//! The cVAE through its public interface: shapes, a loss that falls when trained, checkpoints
//! that resume, weights files that round-trip and refuse the wrong topology, bad data refused.

mod common;

use burn::prelude::*;
use posa::body::{Body, DefaultBody};
use posa::mesh::Hierarchy;
use posa::model::sample::{MODEL_LEVEL, mesh_levels, topology_name};
use posa::model::store::{self, FORMAT, ModelHeader, VERSION};
use posa::model::train::{Examples, RunDir, TrainEvent, TrainSettings, Training};
use posa::model::{CvaeConfig, ModelError, PosaModel};
use posa::pose::PoseLibrary;
use std::path::{Path, PathBuf};

/// A small architecture on the real hierarchy, so that tests train in seconds.
fn small_config(h: &Hierarchy) -> CvaeConfig {
    let counts = (MODEL_LEVEL..MODEL_LEVEL + 3).map(|l| h.vertex_count(l)).collect();
    CvaeConfig::new(counts).with_channels(16).with_hidden(32).with_z_dim(8)
}

/// The bundled hierarchy, a small config and fresh weights from `seed`.
fn small_model(seed: u64) -> (Hierarchy, CvaeConfig, Device, posa::model::Cvae) {
    let h = Hierarchy::bundled().unwrap();
    let config = small_config(&h);
    let device = Device::flex();
    device.seed(seed);
    let model = config.init(&device);
    (h, config, device, model)
}

/// Fresh small weights from `seed` through a weights file, as a `PosaModel` (its maps differ
/// with the latent).
fn fresh_posa_model(seed: u64) -> (Hierarchy, CvaeConfig, PosaModel) {
    let (h, config, _, fresh) = small_model(seed);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.bpk");
    store::save(&fresh, &header(&h, config.clone()), &path).unwrap();
    let model = PosaModel::load(&path, h.clone()).unwrap();
    (h, config, model)
}

fn header(h: &Hierarchy, config: CvaeConfig) -> ModelHeader {
    ModelHeader {
        format: FORMAT.into(),
        version: VERSION,
        body: "default".into(),
        topology: topology_name(h),
        level: MODEL_LEVEL,
        config,
        training: serde_json::Value::Null,
    }
}

/// Examples with a learnable rule: the model-level body of a few poses, shifted up and down;
/// the vertices below a height are in contact with the floor (class 2).
fn examples(h: &Hierarchy, n: usize) -> (Vec<f32>, Vec<u8>, Vec<u8>) {
    let body = DefaultBody::bundled().unwrap();
    let lib = PoseLibrary::bundled().unwrap();
    let idx = h.full_indices(MODEL_LEVEL);
    let names = ["stand_arms_down", "sit_upright", "lie_back", "kneel"];
    let mut vertices = Vec::new();
    let mut contact = Vec::new();
    let mut class = Vec::new();
    for e in 0..n {
        let params = lib.get(names[e % names.len()]).unwrap().to_params();
        let posed = body.pose(&params).unwrap();
        let canon = posa::model::sample::canonical_level_vertices(&posed, &params, &idx);
        let low = canon.iter().map(|v| v.y).fold(f32::MAX, f32::min);
        let cut = low + 0.03 + 0.02 * (e % 5) as f32;
        for v in &canon {
            vertices.extend(v.to_array());
            let c = v.y < cut;
            contact.push(c as u8);
            class.push(if c { 2 } else { 0 });
        }
    }
    (vertices, contact, class)
}

#[test]
fn a_forward_pass_has_the_documented_shapes() {
    let h = Hierarchy::bundled().unwrap();
    let device = Device::flex();
    let config = small_config(&h);
    let model = config.init(&device);
    let mesh = mesh_levels(&h, MODEL_LEVEL, &device);
    let (v, c, s) = examples(&h, 3);
    let ex = Examples { vertices: &v, contact: &c, class: &s, vertex_count: config.vertices[0] };
    let (input, contact, one_hot) = ex.batch(&[0, 1, 2], 42, &device);
    assert_eq!(input.dims(), [3, config.vertices[0], 46]);
    let eps = Tensor::<2>::zeros([3, 8], &device);
    let (decoded, mu, logvar) = model.forward(input, eps, &mesh);
    assert_eq!(decoded.contact_logits.dims(), [3, config.vertices[0]]);
    assert_eq!(decoded.class_logits.dims(), [3, config.vertices[0], 42]);
    assert_eq!(mu.dims(), [3, 8]);
    let terms = posa::model::cvae::loss(&decoded, contact, one_hot, mu, logvar);
    let total: f32 = terms.total(0.1).into_scalar();
    assert!(total.is_finite() && total > 0.0);
}

#[test]
fn training_from_a_trained_model_starts_where_it_ended_and_refuses_another_architecture() {
    let h = Hierarchy::bundled().unwrap();
    let config = small_config(&h);
    let device = Device::flex();
    let mesh = mesh_levels(&h, MODEL_LEVEL, &device.clone().autodiff());
    let (v, c, s) = examples(&h, 48);
    let (hv, hc, hs) = examples(&h, 8);
    let vc = config.vertices[0];
    let (first_dir, second_dir) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let job = |config: CvaeConfig, dir: &Path, epochs: usize, init: Option<PathBuf>| Training {
        header: header(&h, config),
        mesh: &mesh,
        train: Examples { vertices: &v, contact: &c, class: &s, vertex_count: vc },
        valid: Examples { vertices: &hv, contact: &hc, class: &hs, vertex_count: vc },
        settings: small_settings(epochs),
        run: RunDir { dir: dir.to_path_buf() },
        resume: false,
        init,
    };
    let trained =
        job(config.clone(), first_dir.path(), 8, None).run(&device, &mut |_| true).unwrap();
    let weights = RunDir { dir: first_dir.path().to_path_buf() }.weights();
    let further = job(config.clone(), second_dir.path(), 1, Some(weights.clone()))
        .run(&device, &mut |_| true)
        .unwrap();
    assert_eq!(further.len(), 1, "a run from a trained model counts its own epochs");
    let (fresh, ended, again) = (trained[0].train[0], trained[7].train[0], further[0].train[0]);
    assert!(again < 0.5 * (fresh + ended), "fresh {fresh}, trained {ended}, further {again}");
    // another architecture is refused, naming the weights file
    let other = small_config(&h).with_hidden(24);
    let err = job(other, second_dir.path(), 1, Some(weights.clone())).run(&device, &mut |_| true);
    let msg = err.err().map(|e| e.to_string()).unwrap_or_default();
    assert!(msg.contains("model.bpk"), "{msg}");
}

/// The training settings of the small test runs: batch 16, Adam 3e-3, KL weight 0.1, seed 7.
fn small_settings(epochs: usize) -> TrainSettings {
    TrainSettings {
        epochs,
        batch_size: 16,
        learning_rate: 3e-3,
        kl_weight: 0.1,
        seed: 7,
        ..Default::default()
    }
}

#[test]
fn training_lowers_the_loss_and_resumes_from_its_checkpoint() {
    let h = Hierarchy::bundled().unwrap();
    let config = small_config(&h);
    let device = Device::flex();
    let mesh = mesh_levels(&h, MODEL_LEVEL, &device.clone().autodiff());
    let (v, c, s) = examples(&h, 48);
    let (hv, hc, hs) = examples(&h, 8);
    let vc = config.vertices[0];
    let dir = tempfile::tempdir().unwrap();
    let job = |epochs: usize, resume: bool| Training {
        header: header(&h, config.clone()),
        mesh: &mesh,
        train: Examples { vertices: &v, contact: &c, class: &s, vertex_count: vc },
        valid: Examples { vertices: &hv, contact: &hc, class: &hs, vertex_count: vc },
        settings: small_settings(epochs),
        run: RunDir { dir: dir.path().to_path_buf() },
        resume,
        init: None,
    };
    let mut batches = 0;
    let first = job(3, false)
        .run(&device, &mut |e| {
            if let TrainEvent::Batch { .. } = e {
                batches += 1;
            }
            true
        })
        .unwrap();
    assert_eq!(batches, 9);
    assert_eq!(first.len(), 3);
    let resumed = job(12, true).run(&device, &mut |_| true).unwrap();
    assert_eq!(resumed.len(), 12, "three epochs from the checkpoint, nine more");
    assert_eq!(resumed[..3], first[..], "a resumed run keeps the earlier epochs' losses");
    let (a, b) = (resumed[0].train[0], resumed[11].train[0]);
    assert!(b < 0.7 * a, "training loss {a} -> {b}");
    assert!(resumed[11].valid[1] < resumed[0].valid[1], "held-out contact BCE falls");
    let run = RunDir { dir: dir.path().to_path_buf() };
    let csv = std::fs::read_to_string(run.losses_csv()).unwrap();
    assert_eq!(csv.lines().count(), 13, "a header and twelve epochs");
    assert!(image::open(run.losses_png()).is_ok(), "the plot is a picture");

    // the result loads as a model and predicts the rule's floor contacts on a standing body
    let model = PosaModel::load(&run.weights(), h.clone()).unwrap();
    let canon: Vec<glam::Vec3> =
        hv[..vc * 3].chunks(3).map(|p| glam::Vec3::new(p[0], p[1], p[2])).collect();
    let maps = model.sample_canonical(&canon, 4, 1).unwrap();
    assert_eq!(maps.len(), 4);
    assert_eq!(maps[0].contact.len(), vc);
    let low = canon.iter().map(|p| p.y).fold(f32::MAX, f32::min);
    let mean = |pred: &dyn Fn(f32) -> bool| {
        let sel: Vec<usize> = (0..vc).filter(|&i| pred(canon[i].y)).collect();
        sel.iter().map(|&i| maps[0].contact[i]).sum::<f32>() / sel.len() as f32
    };
    let (feet, head) = (mean(&|y| y < low + 0.03), mean(&|y| y > low + 1.2));
    assert!(feet > head + 0.3, "contact probability feet {feet} vs head {head}");
    assert_eq!(
        model.sample_canonical(&canon, 2, 5).unwrap(),
        model.sample_canonical(&canon, 2, 5).unwrap(),
        "sampling is seeded"
    );
}

#[test]
fn weights_files_round_trip_and_refuse_what_does_not_fit() {
    let (h, config, device, model) = small_model(3);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.bpk");
    store::save(&model, &header(&h, config.clone()), &path).unwrap();
    let counts = config.vertices.clone();
    let (loaded, _) = store::load(&path, &topology_name(&h), &counts, &device).unwrap();
    let mesh = mesh_levels(&h, MODEL_LEVEL, &device);
    let xyz = Tensor::<3>::ones([1, counts[0], 3], &device);
    let z = Tensor::<2>::ones([1, 8], &device);
    let a = model.decode(xyz.clone(), z.clone(), &mesh).contact_logits.into_data();
    let b = loaded.decode(xyz, z, &mesh).contact_logits.into_data();
    assert_eq!(a, b);

    let err = store::load(&path, "0123456789abcdef", &counts, &device).unwrap_err();
    assert!(err.to_string().contains("topology"), "{err}");
    assert!(err.to_string().contains("m.json"), "names the file: {err}");

    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let err = store::load(&path, &topology_name(&h), &counts, &device).unwrap_err();
    assert!(matches!(err, ModelError::File { .. }), "{err}");
    assert!(err.to_string().contains("m.bpk"), "{err}");

    let mut bad = header(&h, config);
    bad.version = 99;
    std::fs::write(store::header_path(&path), serde_json::to_string(&bad).unwrap()).unwrap();
    let err = store::load(&path, &topology_name(&h), &counts, &device).unwrap_err();
    assert!(err.to_string().contains("version 99"), "{err}");
}

#[test]
fn bad_training_data_is_refused_with_a_clear_message() {
    let h = Hierarchy::bundled().unwrap();
    let config = small_config(&h);
    let device = Device::flex();
    let mesh = mesh_levels(&h, MODEL_LEVEL, &device.clone().autodiff());
    let (mut v, c, mut s) = examples(&h, 4);
    let vc = config.vertices[0];
    let dir = tempfile::tempdir().unwrap();
    let run = |v: &[f32], s: &[u8], vertex_count: usize| {
        Training {
            header: header(&h, config.clone()),
            mesh: &mesh,
            train: Examples { vertices: v, contact: &c, class: s, vertex_count },
            valid: Examples { vertices: &[], contact: &[], class: &[], vertex_count },
            settings: TrainSettings { epochs: 1, ..Default::default() },
            run: RunDir { dir: dir.path().to_path_buf() },
            resume: false,
            init: None,
        }
        .run(&device, &mut |_| true)
    };
    v[vc * 3 + 4] = f32::NAN;
    let err = run(&v, &s, vc).unwrap_err();
    assert!(err.to_string().contains("example 1 has a non-finite"), "{err}");
    v[vc * 3 + 4] = 0.0;
    s[5] = 42;
    let err = run(&v, &s, vc).unwrap_err();
    assert!(err.to_string().contains("class 42"), "{err}");
    s[5] = 0;
    let err = run(&v[..(vc - 1) * 3 * 4], &s[..(vc - 1) * 4], vc - 1).unwrap_err();
    assert!(err.to_string().contains("vertices"), "{err}");
}

#[test]
fn the_shipped_model_samples_maps_for_a_posed_body() {
    let body = DefaultBody::bundled().unwrap();
    let model = PosaModel::bundled().unwrap();
    let params = PoseLibrary::bundled().unwrap().get("sit_upright").unwrap().to_params();
    let posed = body.pose(&params).unwrap();
    let maps = model.sample(&posed, &params, 3, 11).unwrap();
    assert_eq!(maps.len(), 3);
    for m in &maps {
        assert_eq!(m.contact.len(), model.level_vertices().len());
        assert!(m.contact.iter().all(|p| (0.0..=1.0).contains(p)));
        assert!(m.class.iter().all(|c| *c < 42));
    }
    let (full, class) = model.on_full_body(&maps[0]);
    assert_eq!(full.len(), body.vertex_count());
    assert_eq!(class.len(), body.vertex_count());
    // each full-body vertex takes the class of the model-level vertex that weighs most in it,
    // and the probabilities are the hierarchy's up-sampling
    let h = Hierarchy::bundled().unwrap();
    let nearest = h.nearest_to_full(MODEL_LEVEL);
    let carried: Vec<u8> = nearest.iter().map(|&i| maps[0].class[i as usize]).collect();
    assert_eq!(class, carried);
    assert_eq!(full, h.up_to_full(MODEL_LEVEL, &maps[0].contact));
    let mut wrong = posed.clone();
    wrong.vertices.pop();
    assert!(model.sample(&wrong, &params, 1, 0).is_err());
}

#[test]
fn a_loss_that_turns_nan_stops_training_and_keeps_the_last_good_checkpoint() {
    let h = Hierarchy::bundled().unwrap();
    let config = small_config(&h);
    let device = Device::flex();
    let mesh = mesh_levels(&h, MODEL_LEVEL, &device.clone().autodiff());
    let (v, c, s) = examples(&h, 16);
    let vc = config.vertices[0];
    let dir = tempfile::tempdir().unwrap();
    let job = |epochs: usize, learning_rate: f64| Training {
        header: header(&h, config.clone()),
        mesh: &mesh,
        train: Examples { vertices: &v, contact: &c, class: &s, vertex_count: vc },
        valid: Examples { vertices: &[], contact: &[], class: &[], vertex_count: vc },
        settings: TrainSettings {
            epochs,
            batch_size: 4,
            learning_rate,
            kl_weight: 0.1,
            seed: 1,
            ..Default::default()
        },
        run: RunDir { dir: dir.path().to_path_buf() },
        resume: true,
        init: None,
    };
    job(1, 1e-3).run(&device, &mut |_| true).unwrap();
    // an absurd learning rate blows the weights up within a few steps of epoch 2
    let err = job(2, 1e30).run(&device, &mut |_| true).unwrap_err();
    match &err {
        ModelError::NanLoss { epoch, batch, checkpoint } => {
            assert_eq!(*epoch, 2);
            assert!(*batch >= 1);
            assert!(checkpoint.exists(), "{}", checkpoint.display());
        }
        other => panic!("expected a NaN-loss error, got {other}"),
    }
    assert!(err.to_string().contains("batch"), "{err}");
    // the checkpoint is the good epoch-1 model: resuming with a sane rate goes on from it
    let losses = job(2, 1e-3).run(&device, &mut |_| true).unwrap();
    assert_eq!(losses.len(), 2);
    assert!(losses.iter().all(|e| e.train.iter().all(|v| v.is_finite())));
    // a corrupt checkpoint is an error naming the file, not a panic
    for file in ["optim.bpk", "model.bpk", "state.json"] {
        let path = dir.path().join("checkpoint").join(file);
        let good = std::fs::read(&path).unwrap();
        std::fs::write(&path, &good[..good.len() / 3]).unwrap();
        let err = job(3, 1e-3).run(&device, &mut |_| true).unwrap_err();
        assert!(err.to_string().contains(file), "{file}: {err}");
        std::fs::write(&path, good).unwrap();
    }
}

#[test]
fn the_inference_decoder_samples_what_the_differentiable_decoder_does() {
    // `PosaModel::sample` runs `infer::Decoder`; `Cvae::decode` (the training path) is the
    // reference: same maps for the same seed, within 1e-5 (they are bitwise equal: the same
    // float operations in the same order), on the shipped weights
    use burn::tensor::activation::log_softmax;
    let mut model = PosaModel::bundled().unwrap();
    model.set_precision(posa::model::infer::Precision::Exact);
    let device = Device::flex();
    let body = DefaultBody::bundled().unwrap();
    let library = PoseLibrary::bundled().unwrap();
    let z_dim = model.cvae().z_dim();
    let mut worst = (0.0f32, 0.0f32);
    for pose in ["stand_arms_down", "sit_upright", "lie_back"] {
        let params = library.get(pose).unwrap().to_params();
        let posed = body.pose(&params).unwrap();
        let canon = model.canonical_input(&posed, &params);
        let v = canon.len();
        for (seed, n) in [(0u64, 1usize), (7, 3), (1234, 2)] {
            let maps = model.sample(&posed, &params, n, seed).unwrap();
            let flat: Vec<f32> = canon.iter().flat_map(|p| p.to_array()).collect();
            let xyz =
                Tensor::<3>::from_data(TensorData::new(flat, [1, v, 3]), &device).repeat_dim(0, n);
            let mut rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(seed);
            let z = posa::model::train::normal(&mut rng, n, z_dim, &device);
            let d = model.cvae().decode(xyz, z, model.mesh());
            let contact = d.contact_probability().into_data().try_into_vec::<f32>().unwrap();
            let log_p = log_softmax(d.class_logits, 2).into_data().try_into_vec::<f32>().unwrap();
            let classes = maps[0].classes;
            for (k, m) in maps.iter().enumerate() {
                for i in 0..v {
                    let dc = (m.contact[i] - contact[k * v + i]).abs();
                    worst.0 = worst.0.max(dc);
                    assert!(dc <= 1e-5, "{pose} seed {seed} map {k} vertex {i}: contact {dc}");
                    let row = &log_p[(k * v + i) * classes..(k * v + i + 1) * classes];
                    for (c, &lp) in row.iter().enumerate() {
                        let dl = (m.log_prob(i, c as u8) - lp).abs();
                        worst.1 = worst.1.max(dl);
                        assert!(dl <= 1e-5, "{pose} seed {seed} map {k} vertex {i}: log p {dl}");
                    }
                    let best = (1..classes)
                        .max_by(|&a, &b| row[a].total_cmp(&row[b]).then(b.cmp(&a)))
                        .unwrap();
                    assert_eq!(m.class[i] as usize, best, "{pose} seed {seed} vertex {i}");
                }
            }
        }
    }
    eprintln!("largest differences: contact {:e}, log-probability {:e}", worst.0, worst.1);
}

/// The diversity figure of `posa eval-model`: copies of one map have none; maps that differ on
/// some vertices say on how many.
#[test]
fn sample_diversity_is_zero_for_copies_and_counts_what_differs() {
    use posa::model::eval::Diversity;
    let truth = [1u8, 1, 0, 0];
    let a = [0.9f32, 0.2, 0.1, 0.6];
    let class_a = [5u8, 5, 0, 3];
    let copies = Diversity::of(&[&a, &a, &a], &[&class_a, &class_a, &class_a], &truth);
    assert_eq!(copies, Diversity::default());
    // the second map turns vertex 1 on and gives vertex 0 another class
    let b = [0.9f32, 0.8, 0.1, 0.6];
    let class_b = [7u8, 5, 0, 3];
    let d = Diversity::of(&[&a, &b], &[&class_a, &class_b], &truth);
    assert_eq!(d.contact_disagreement, 0.25);
    assert_eq!(d.class_disagreement, 0.5);
    assert!((d.contact_std - 0.3 / 4.0).abs() < 1e-6, "{d:?}");
    // one map has nothing to differ from
    assert_eq!(Diversity::of(&[&a], &[&class_a], &truth), Diversity::default());
}

/// The predictive map: mean contact probability above one half, and the non-void class of
/// highest mean probability, which need not be any one sample's class.
#[test]
fn the_predictive_map_averages_the_samples_probabilities() {
    use posa::model::SampledMap;
    use posa::model::eval::predictive_map;
    let classes = 3;
    let map = |contact: Vec<f32>, probs: [[f32; 3]; 2]| {
        let class_log_prob = probs.iter().flatten().map(|p| p.ln()).collect();
        let class = probs.iter().map(|p| if p[2] > p[1] { 2 } else { 1 }).collect();
        SampledMap { contact, class, class_log_prob, classes }
    };
    // vertex 0: classes 1 and 2 by turns, 1 more probable on the mean; vertex 1: void is the
    // most probable class everywhere, yet a non-void class is chosen
    let a = map(vec![0.9, 0.3], [[0.1, 0.8, 0.1], [0.6, 0.1, 0.3]]);
    let b = map(vec![0.2, 0.6], [[0.1, 0.3, 0.6], [0.6, 0.1, 0.3]]);
    let (contact, class) = predictive_map(&[a.clone(), b.clone()]);
    assert_eq!(contact, vec![true, false], "means 0.55 and 0.45");
    assert_eq!(class, vec![1, 2]);
    // one map is its own prediction
    let (contact, class) = predictive_map(std::slice::from_ref(&b));
    assert_eq!(contact, vec![false, true]);
    assert_eq!(class, b.class);
    assert_eq!(predictive_map(&[]), (vec![], vec![]));
}

/// `evaluate` through its public interface: scored on the training examples themselves, the
/// nearest training pose is each example's own map (perfect scores); at temperature 0 every
/// sample is the same map, so the predictive figures are the per-sample ones; a vertex count
/// that is not the model's is refused.
#[test]
fn evaluation_scores_the_model_and_both_baselines() {
    use posa::model::eval::evaluate;
    let (h, config, mut model) = fresh_posa_model(5);
    // four examples of four poses (more would repeat a body with other labels)
    let (v, c, s) = examples(&h, 4);
    let ex = Examples { vertices: &v, contact: &c, class: &s, vertex_count: config.vertices[0] };
    model.set_temperature(0.0).unwrap();
    let report = evaluate(&model, &ex, &ex, 4, 1).unwrap();
    assert_eq!((report.examples, report.samples_per_example), (4, 4));
    assert_eq!(report.nearest.f1, 1.0);
    assert_eq!(report.nearest.semantic_accuracy, 1.0);
    // every contact in these examples is class 2, so the prior's class is right wherever
    // there is contact
    assert_eq!(report.prior.semantic_accuracy, 1.0);
    assert!(report.prior.f1 > 0.0 && report.prior.f1 <= 1.0);
    assert_eq!(report.predictive, report.model);
    assert_eq!(report.diversity, posa::model::eval::Diversity::default());
    // one true class, every truly-touching vertex counted under it
    assert_eq!(report.classes.len(), 1, "{:?}", report.classes);
    let floor = &report.classes[0];
    assert_eq!(floor.class, posa::scene::labels::CLASSES[2]);
    assert_eq!(floor.vertices, c.iter().map(|&x| u64::from(x)).sum::<u64>());
    assert_eq!((floor.prior, floor.nearest), (1.0, 1.0));
    assert_eq!(floor.predictive, report.predictive.semantic_accuracy);
    // with one class the mean over classes is the pooled figure
    for s in [report.model, report.predictive, report.prior, report.nearest] {
        assert_eq!(s.semantic_class_mean, s.semantic_accuracy, "{s:?}");
    }
    for s in [report.model, report.prior] {
        for x in [s.precision, s.recall, s.f1, s.semantic_accuracy] {
            assert!((0.0..=1.0).contains(&x), "{s:?}");
        }
    }
    let short = Examples { vertex_count: config.vertices[0] - 1, ..ex };
    assert!(evaluate(&model, &short, &short, 1, 1).is_err());
    let none = Examples { vertices: &[], contact: &[], class: &[], ..ex };
    assert!(evaluate(&model, &ex, &none, 1, 1).is_err());
}

/// The temperature scales the latents: at 0 every sample is the prior mean's map, at 1 they
/// differ (fresh weights use their latent), and a bad value is refused.
#[test]
fn the_sampling_temperature_scales_the_spread_of_the_maps() {
    let (_, _, mut model) = fresh_posa_model(5);
    assert_eq!(model.temperature(), 1.0);
    let body = DefaultBody::bundled().unwrap();
    let params = PoseLibrary::bundled().unwrap().get("sit_upright").unwrap().to_params();
    let posed = body.pose(&params).unwrap();
    let spread = |maps: &[posa::model::SampledMap]| {
        let contact: Vec<&[f32]> = maps.iter().map(|m| m.contact.as_slice()).collect();
        let class: Vec<&[u8]> = maps.iter().map(|m| m.class.as_slice()).collect();
        let truth = vec![1u8; maps[0].contact.len()];
        posa::model::eval::Diversity::of(&contact, &class, &truth).contact_std
    };
    let hot = spread(&model.sample(&posed, &params, 6, 3).unwrap());
    model.set_temperature(0.3).unwrap();
    let warm = spread(&model.sample(&posed, &params, 6, 3).unwrap());
    model.set_temperature(0.0).unwrap();
    let cold = model.sample(&posed, &params, 6, 3).unwrap();
    assert!(cold.iter().all(|m| *m == cold[0]), "t = 0 decodes z = 0 every time");
    assert!(hot > 0.0 && warm < hot, "std {warm} at t = 0.3, {hot} at t = 1");
    for bad in [-0.1, f32::NAN, f32::INFINITY] {
        assert!(model.set_temperature(bad).is_err(), "{bad}");
    }
    assert_eq!(model.temperature(), 0.0, "a refused value leaves the temperature as it was");
}

/// The reference's semantic filter, on a model whose maps differ with the latent (fresh
/// weights): with every class present the maps are `sample`'s; a map whose main contact class
/// the scene lacks is swapped for one whose class it has; with no class present nothing passes
/// and `sample`'s maps come back.
#[test]
fn the_semantic_filter_swaps_maps_whose_class_the_scene_lacks() {
    let (_, _, model) = fresh_posa_model(5);
    let body = DefaultBody::bundled().unwrap();
    let params = PoseLibrary::bundled().unwrap().get("sit_upright").unwrap().to_params();
    let posed = body.pose(&params).unwrap();
    let n = 8;
    let plain = model.sample(&posed, &params, n, 7).unwrap();
    let everything = vec![true; 42];
    assert_eq!(model.sample_in_scene(&posed, &params, n, 7, &everything).unwrap(), plain);
    // nothing passes in a scene with no classes: every map stays its own
    let nothing = vec![false; 42];
    assert_eq!(model.sample_in_scene(&posed, &params, n, 7, &nothing).unwrap(), plain);
    let passes = |m: &posa::model::SampledMap, present: &[bool]| {
        let touching = m.contact.iter().filter(|p| **p > 0.5).count() as f32;
        touching >= posa::model::sample::MIN_CONTACT_SHARE * m.contact.len() as f32
            && present[m.dominant_contact_class() as usize]
    };
    // a scene without the classes that the plain maps touch most
    let mut lacking = vec![true; 42];
    for m in &plain {
        lacking[m.dominant_contact_class() as usize] = false;
    }
    lacking[0] = false;
    let filtered = model.sample_in_scene(&posed, &params, n, 7, &lacking).unwrap();
    let mut swapped = 0;
    for (k, (m, p)) in filtered.iter().zip(&plain).enumerate() {
        if passes(p, &lacking) {
            assert_eq!(m, p, "map {k} passes and stays");
        } else if m != p {
            assert!(passes(m, &lacking), "map {k} swapped for one that does not pass");
            swapped += 1;
        }
    }
    assert!(swapped > 0, "fresh weights give other classes within 50 latents");
}

/// Free bits: a latent dimension's KL below the threshold costs the threshold (no gradient to
/// the prior), above it costs itself; 0 is the plain loss.
#[test]
fn free_bits_charge_each_latent_dimension_at_least_the_threshold() {
    use posa::model::cvae::loss;
    let (h, config, device, model) = small_model(2);
    let mesh = mesh_levels(&h, MODEL_LEVEL, &device);
    let v = config.vertices[0];
    let decoded = model.decode(
        Tensor::<3>::zeros([2, v, 3], &device),
        Tensor::<2>::zeros([2, 8], &device),
        &mesh,
    );
    // dimension 0 far from the prior (KL 2 per example), the others on it (KL 0)
    let mut mu = vec![0.0f32; 16];
    mu[0] = 2.0;
    mu[8] = 2.0;
    let mu = Tensor::<2>::from_data(TensorData::new(mu, [2, 8]), &device);
    let logvar = Tensor::<2>::zeros([2, 8], &device);
    let contact = Tensor::<2>::zeros([2, v], &device);
    let one_hot = Tensor::<3>::zeros([2, v, 42], &device);
    let t = loss(&decoded, contact, one_hot, mu, logvar);
    let value = |x: Tensor<1>| x.into_scalar::<f32>();
    assert!((value(t.kl.clone()) - 2.0).abs() < 1e-6);
    let plain = value(t.total(0.5));
    assert_eq!(value(t.total_with_free_bits(0.5, 0.0)), plain);
    // 0.25 free per dimension: dimension 0 costs its 2, the seven others 0.25 each
    let free = value(t.total_with_free_bits(0.5, 0.25));
    assert!((free - (plain + 0.5 * 7.0 * 0.25)).abs() < 1e-5, "{free} vs {plain}");
}

#[test]
fn the_bf16_decoder_samples_what_the_exact_one_does_within_its_rounding() {
    // the AMX path rounds both factors of every product to bf16; its maps must stay those of
    // the exact path up to that rounding: probabilities within a few hundredths, contact and
    // class decisions nearly all the same
    use posa::model::infer::Precision;
    let mut model = PosaModel::bundled().unwrap();
    if model.set_precision(Precision::Bf16) != Precision::Bf16 {
        eprintln!("no AMX on this machine: the bf16 decoder is not exercised");
        return;
    }
    let mut exact = model.clone();
    assert_eq!(exact.set_precision(Precision::Exact), Precision::Exact);
    let body = DefaultBody::bundled().unwrap();
    let library = PoseLibrary::bundled().unwrap();
    let (mut worst, mut sum, mut count, mut flips, mut touching, mut class_flips) =
        (0.0f32, 0.0f64, 0usize, 0usize, 0usize, 0usize);
    for pose in ["stand_arms_down", "sit_upright", "lie_back", "sit_forward"] {
        let Some(p) = library.get(pose) else { continue };
        let params = p.to_params();
        let posed = body.pose(&params).unwrap();
        for seed in [0u64, 5, 99] {
            let fast = model.sample(&posed, &params, 8, seed).unwrap();
            let slow = exact.sample(&posed, &params, 8, seed).unwrap();
            for (f, s) in fast.iter().zip(&slow) {
                for i in 0..f.contact.len() {
                    let d = (f.contact[i] - s.contact[i]).abs();
                    worst = worst.max(d);
                    sum += f64::from(d);
                    count += 1;
                    flips += usize::from(f.in_contact(i) != s.in_contact(i));
                    if s.in_contact(i) {
                        touching += 1;
                        class_flips += usize::from(f.class[i] != s.class[i]);
                    }
                }
            }
        }
    }
    let mean = sum / count as f64;
    let flip_share = flips as f64 / count as f64;
    let class_share = class_flips as f64 / touching.max(1) as f64;
    eprintln!(
        "bf16 vs exact: contact probability max diff {worst:.4}, mean {mean:.5}; contact \
         decisions differ on {:.3}% of vertices, classes on {:.3}% of touching vertices",
        100.0 * flip_share,
        100.0 * class_share
    );
    assert!(touching > 1000, "the maps touch something: {touching}");
    assert!(worst < 0.1 && mean < 0.005, "max {worst}, mean {mean}");
    assert!(flip_share < 0.005, "{flip_share}");
    assert!(class_share < 0.01, "{class_share}");
}

#[test]
fn the_kl_weight_ramps_up_over_the_annealing_epochs_and_then_holds() {
    let constant = TrainSettings { kl_weight: 0.1, ..Default::default() };
    assert_eq!(constant.kl_weight_at(0.0), 0.1);
    assert_eq!(constant.kl_weight_at(3.7), 0.1);
    let ramp = TrainSettings { kl_weight: 0.1, kl_anneal_epochs: 2.0, ..Default::default() };
    assert_eq!(ramp.kl_weight_at(0.0), 0.0);
    assert!((ramp.kl_weight_at(0.5) - 0.025).abs() < 1e-7);
    assert!((ramp.kl_weight_at(1.0) - 0.05).abs() < 1e-7);
    assert_eq!(ramp.kl_weight_at(2.0), 0.1);
    assert_eq!(ramp.kl_weight_at(9.0), 0.1);
    let w: Vec<f32> = (0..=20).map(|i| ramp.kl_weight_at(f64::from(i) * 0.1)).collect();
    assert!(w.windows(2).all(|p| p[0] <= p[1]), "{w:?}");
    // a settings file written before the schedule existed reads as no ramp
    let old: TrainSettings = serde_json::from_str(
        r#"{"epochs":4,"batch_size":16,"learning_rate":0.001,"kl_weight":0.1,"seed":0}"#,
    )
    .unwrap();
    assert_eq!(old.kl_anneal_epochs, 0.0);
}

#[test]
fn a_topology_of_smplx_size_builds_trains_and_samples() {
    // SMPL-X (10475 vertices) is licensed and not here; a closed mesh of about its size
    // (an icosphere of 10242 vertices) goes through the same path a user's SMPL-X body would:
    // the hierarchy, a model on its level 2, training, the weights file, loading, sampling
    let (sphere, faces) = common::icosphere(5);
    assert_eq!(sphere.len(), 10242);
    let h = Hierarchy::build(&sphere, &faces, posa::mesh::DEFAULT_LEVELS).unwrap();
    let counts: Vec<usize> = (0..h.levels()).map(|l| h.vertex_count(l)).collect();
    assert_eq!(counts.len(), 5);
    assert!((600..700).contains(&counts[MODEL_LEVEL]), "{counts:?} (SMPL-X's level 2: 655)");
    let config = small_config(&h);
    let device = Device::flex();
    let mesh = mesh_levels(&h, MODEL_LEVEL, &device.clone().autodiff());
    let idx = h.full_indices(MODEL_LEVEL);
    // a body-sized ball at heights that vary; what is within 5 cm of its bottom touches floor
    let ball = |e: usize| -> Vec<glam::Vec3> {
        idx.iter().map(|&i| sphere[i as usize] * 0.3 + glam::Vec3::Y * (0.01 * e as f32)).collect()
    };
    let data = |n: usize, offset: usize| {
        let (mut v, mut c, mut s) = (Vec::new(), Vec::new(), Vec::new());
        for e in 0..n {
            let pts = ball(e + offset);
            let low = pts.iter().map(|p| p.y).fold(f32::MAX, f32::min);
            for p in &pts {
                v.extend(p.to_array());
                let touch = p.y < low + 0.05;
                c.push(touch as u8);
                s.push(if touch { 2 } else { 0 });
            }
        }
        (v, c, s)
    };
    let ((v, c, s), (hv, hc, hs)) = (data(32, 0), data(8, 40));
    let vc = config.vertices[0];
    let dir = tempfile::tempdir().unwrap();
    let run = RunDir { dir: dir.path().to_path_buf() };
    let losses = Training {
        header: header(&h, config.clone()),
        mesh: &mesh,
        train: Examples { vertices: &v, contact: &c, class: &s, vertex_count: vc },
        valid: Examples { vertices: &hv, contact: &hc, class: &hs, vertex_count: vc },
        settings: TrainSettings {
            epochs: 6,
            batch_size: 8,
            learning_rate: 3e-3,
            seed: 2,
            ..Default::default()
        },
        run: run.clone(),
        resume: false,
        init: None,
    }
    .run(&device, &mut |_| true)
    .unwrap();
    assert!(losses[5].train[1] < losses[0].train[1], "contact BCE falls: {losses:?}");
    // the weights load for this topology only, and sample maps on its level 2
    let model = PosaModel::load(&run.weights(), h.clone()).unwrap();
    let bundled = Hierarchy::bundled().unwrap();
    assert!(PosaModel::load(&run.weights(), bundled).is_err(), "another topology is refused");
    let maps = model.sample_canonical(&ball(3), 2, 5).unwrap();
    assert_eq!(maps.len(), 2);
    assert_eq!(maps[0].contact.len(), vc);
    let pts = ball(3);
    let low = pts.iter().map(|p| p.y).fold(f32::MAX, f32::min);
    let bottom: Vec<usize> = (0..vc).filter(|&i| pts[i].y < low + 0.02).collect();
    let top: Vec<usize> = (0..vc).filter(|&i| pts[i].y > low + 0.4).collect();
    let mean = |ix: &[usize]| ix.iter().map(|&i| maps[0].contact[i]).sum::<f32>() / ix.len() as f32;
    assert!(mean(&bottom) > mean(&top), "bottom {} top {}", mean(&bottom), mean(&top));
}

/// The mean over classes weighs each true class once: a predictor that always answers the most
/// frequent class wins the pooled figure and loses this one; the verdict compares figure by
/// figure, strictly.
#[test]
fn semantic_accuracy_per_class_weighs_each_class_once() {
    use posa::model::eval::{Counts, Verdict};
    // three touching vertices of class 2, one of class 3, one free vertex
    let contact = [1u8, 1, 1, 1, 0];
    let class = [2u8, 2, 2, 3, 0];
    let all = [true, true, true, true, false];
    let mut majority = Counts::default();
    majority.add(&all, &[2, 2, 2, 2, 0], &contact, &class);
    let m = majority.scores();
    assert_eq!((m.semantic_accuracy, m.semantic_class_mean), (0.75, 0.5));
    let mut balanced = Counts::default();
    balanced.add(&all, &[2, 5, 5, 3, 0], &contact, &class);
    let b = balanced.scores();
    assert_eq!(b.semantic_accuracy, 0.5);
    assert!((b.semantic_class_mean - (1.0 / 3.0 + 1.0) / 2.0).abs() < 1e-6);
    assert_eq!(b.f1, m.f1);
    let v = Verdict::of(&b, &m, &m);
    assert_eq!((v.f1, v.semantic_accuracy, v.semantic_class_mean), (false, false, true));
    let v = Verdict::of(&m, &b, &b);
    assert_eq!((v.f1, v.semantic_accuracy, v.semantic_class_mean), (false, true, false));
    // nothing touching: zero, not NaN
    let mut none = Counts::default();
    none.add(&[false; 2], &[0; 2], &[0; 2], &[0; 2]);
    assert_eq!(none.scores().semantic_class_mean, 0.0);
}
