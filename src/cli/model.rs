//! `posa train`, `posa sample` and `posa eval-model`: the model's commands.

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use posa::body::{Body, DefaultBody};
use posa::export::{MeshExport, write_meshes};
use posa::features::{contact_probability_color, generated_class_color};
use posa::mesh::Hierarchy;
use posa::model::sample::{MODEL_LEVEL, mesh_levels, topology_name};
use posa::model::store::{FORMAT, ModelHeader, VERSION};
use posa::model::train::{Examples, RunDir, TrainEvent, TrainSettings, Training};
use posa::model::{CvaeConfig, PosaModel};
use posa::pose::PoseLibrary;
use std::path::{Path, PathBuf};

/// `posa train`.
#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// A dataset directory (`posa synth`'s output, or real data in the same format).
    #[arg(long)]
    data: PathBuf,
    /// Epochs in total (a resumed run counts the epochs it already has).
    #[arg(long, default_value_t = 15)]
    epochs: usize,
    /// Examples per batch.
    #[arg(long, default_value_t = 64)]
    batch: usize,
    /// Adam's learning rate.
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    /// Weight of the KL term (0.1 with semantics, as the reference).
    #[arg(long, default_value_t = 0.1)]
    kl_weight: f32,
    /// Free bits: nats per latent dimension that the KL term does not charge (0, the default,
    /// is the reference's plain KL); a guard against the KL collapse.
    #[arg(long, default_value_t = 0.0)]
    kl_free_bits: f32,
    /// Epochs over which the KL weight ramps up from 0 (0, the default, keeps it constant as
    /// the reference does); another guard against the KL collapse.
    #[arg(long, default_value_t = 0.0)]
    kl_anneal_epochs: f32,
    /// Seed of the weights, the batch order and the noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Use at most this many training examples (all by default).
    #[arg(long)]
    limit: Option<usize>,
    /// Output directory: model.bpk + model.json, losses.csv, losses.png, checkpoint/.
    #[arg(long)]
    out: PathBuf,
    /// Continue from the checkpoint in `--out`.
    #[arg(long)]
    resume: bool,
    /// Start from these weights (`model.bpk` beside its `model.json`) with a fresh optimiser,
    /// rather than from random ones: train a model further on new data.
    #[arg(long, conflicts_with = "resume")]
    init: Option<PathBuf>,
}

/// `posa sample`.
#[derive(Debug, clap::Args)]
pub struct SampleArgs {
    /// A pose from the library or a pose file.
    #[arg(long)]
    pose: String,
    /// How many maps.
    #[arg(long, default_value_t = 8)]
    n: usize,
    /// Seed of the latent samples.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// A weights file (`model.bpk` with its `model.json`); the shipped model by default.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Where to write the bodies (.glb or .obj): contact colours in the first row, classes in
    /// the second.
    #[arg(long)]
    out: PathBuf,
    /// Also write a picture of the maps.
    #[arg(long)]
    preview: Option<PathBuf>,
    /// The decoder's products: `exact` (f32: the same maps on every CPU with AVX2), `fastest`
    /// (bf16 on AMX tiles where the CPU has them, else f32) or `bf16`.
    #[arg(long, value_enum, default_value_t = PrecisionArg::Exact)]
    precision: PrecisionArg,
    /// Spread of the latents, z ~ N(0, t^2 I): 1 is the prior the model was trained with,
    /// 0 the prior's mean (see `PosaModel::temperature`).
    #[arg(long, default_value_t = 1.0)]
    temperature: f32,
}

/// `--precision` of `sample` and `eval-model`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum PrecisionArg {
    /// bf16 on AMX tiles where the CPU has them, else f32.
    Fastest,
    /// f32 products: the same maps on every CPU with AVX2 and FMA.
    Exact,
    /// bf16 products on AMX tiles (an error without them).
    Bf16,
}

/// Sets the model's decoder precision, failing where bf16 is asked for and not available.
fn set_precision(model: &mut PosaModel, p: PrecisionArg) -> anyhow::Result<()> {
    use posa::model::infer::Precision;
    let want = match p {
        PrecisionArg::Fastest => Precision::fastest(),
        PrecisionArg::Exact => Precision::Exact,
        PrecisionArg::Bf16 => Precision::Bf16,
    };
    let got = model.set_precision(want);
    anyhow::ensure!(got == want, "--precision bf16 needs a CPU with AMX-BF16 (this one has none)");
    Ok(())
}

/// `posa eval-model`.
#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// A dataset directory; its held-out split is scored, its training split gives the
    /// baselines.
    #[arg(long)]
    data: PathBuf,
    /// A weights file; the shipped model by default.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Sampled maps per held-out example.
    #[arg(long, default_value_t = 4)]
    samples: usize,
    /// Seed of the samples.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Also write the figures as JSON.
    #[arg(long)]
    report: Option<PathBuf>,
    /// The decoder's products (see `posa sample --help`).
    #[arg(long, value_enum, default_value_t = PrecisionArg::Exact)]
    precision: PrecisionArg,
    /// Spread of the latents, z ~ N(0, t^2 I): 1 is the prior the model was trained with,
    /// 0 the prior's mean (see `PosaModel::temperature`).
    #[arg(long, default_value_t = 1.0)]
    temperature: f32,
}

/// A dataset split into its training and held-out examples.
struct Split {
    vertex_count: usize,
    train: (Vec<f32>, Vec<u8>, Vec<u8>),
    held: (Vec<f32>, Vec<u8>, Vec<u8>),
}

impl Split {
    fn open(dir: &Path, limit: Option<usize>) -> anyhow::Result<Split> {
        let ds = posa::synth::Dataset::open(dir)
            .with_context(|| format!("reading the dataset {}", dir.display()))?;
        let v = ds.vertex_count;
        let mut train = (Vec::new(), Vec::new(), Vec::new());
        let mut held = (Vec::new(), Vec::new(), Vec::new());
        let limit = limit.unwrap_or(usize::MAX);
        let mut n_train = 0;
        for i in 0..ds.len() {
            let into = if ds.split[i] == 0 {
                if n_train >= limit {
                    continue;
                }
                n_train += 1;
                &mut train
            } else {
                &mut held
            };
            into.0.extend_from_slice(&ds.vertices[i * v * 3..(i + 1) * v * 3]);
            into.1.extend_from_slice(&ds.contact[i * v..(i + 1) * v]);
            into.2.extend_from_slice(&ds.class[i * v..(i + 1) * v]);
        }
        Ok(Split { vertex_count: v, train, held })
    }

    fn train(&self) -> Examples<'_> {
        self.examples(&self.train)
    }

    fn held(&self) -> Examples<'_> {
        self.examples(&self.held)
    }

    fn examples<'a>(
        &self,
        (vertices, contact, class): &'a (Vec<f32>, Vec<u8>, Vec<u8>),
    ) -> Examples<'a> {
        Examples { vertices, contact, class, vertex_count: self.vertex_count }
    }
}

/// Trains a model on a dataset with a progress bar; writes the run directory.
pub fn train(args: &TrainArgs) -> anyhow::Result<()> {
    let hierarchy = Hierarchy::bundled().context("loading the body hierarchy")?;
    let split = Split::open(&args.data, args.limit)?;
    let counts: Vec<usize> =
        (MODEL_LEVEL..MODEL_LEVEL + 3).map(|l| hierarchy.vertex_count(l)).collect();
    if split.vertex_count != counts[0] {
        bail!(
            "{}: examples have {} vertices, the model level of the default body has {}",
            args.data.display(),
            split.vertex_count,
            counts[0]
        );
    }
    let device = burn::tensor::Device::flex();
    let mesh = mesh_levels(&hierarchy, MODEL_LEVEL, &device.clone().autodiff());
    let header = ModelHeader {
        format: FORMAT.into(),
        version: VERSION,
        body: "default".into(),
        topology: topology_name(&hierarchy),
        level: MODEL_LEVEL,
        config: CvaeConfig::new(counts),
        training: serde_json::Value::Null,
    };
    let settings = TrainSettings {
        epochs: args.epochs,
        batch_size: args.batch,
        learning_rate: args.lr,
        kl_weight: args.kl_weight,
        kl_free_bits: args.kl_free_bits,
        kl_anneal_epochs: args.kl_anneal_epochs,
        seed: args.seed,
    };
    let job = Training {
        header,
        mesh: &mesh,
        train: split.train(),
        valid: split.held(),
        settings,
        run: RunDir { dir: args.out.clone() },
        resume: args.resume,
        init: args.init.clone(),
    };
    println!(
        "training on {} examples ({} held out), {} vertices, {} epochs of batch {}",
        job.train.len(),
        job.valid.len(),
        split.vertex_count,
        args.epochs,
        args.batch
    );
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template(
            "epoch {prefix} [{bar:40}] {pos}/{len} batches, loss {msg} ({elapsed}, eta {eta})",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    let start = std::time::Instant::now();
    let losses = job.run(&device, &mut |event| {
        match event {
            TrainEvent::Batch { epoch, batch, batches, loss } => {
                bar.set_length(batches as u64);
                bar.set_prefix(format!("{epoch}/{}", args.epochs));
                bar.set_position(batch as u64);
                bar.set_message(format!("{loss:.4}"));
            }
            TrainEvent::Epoch(e) => {
                let line = format!(
                    "epoch {:3}: train {:.4} (bce {:.4} ce {:.4} kl {:.2})  held-out {:.4}  \
                     {:.0} s, {:.1} examples/s",
                    e.epoch,
                    e.train[0],
                    e.train[1],
                    e.train[2],
                    e.train[3],
                    e.valid[0],
                    e.seconds,
                    e.examples_per_second
                );
                // a hidden bar (no terminal) drops println; the epoch lines must still show
                if bar.is_hidden() {
                    println!("{line}")
                } else {
                    bar.println(line)
                }
                bar.reset();
            }
        }
        true
    })?;
    bar.finish_and_clear();
    let run = RunDir { dir: args.out.clone() };
    println!(
        "{} epochs in {:.0} s; wrote {}, {} and {}",
        losses.len(),
        start.elapsed().as_secs_f32(),
        run.weights().display(),
        run.losses_csv().display(),
        run.losses_png().display()
    );
    Ok(())
}

fn load_model(path: Option<&Path>) -> anyhow::Result<PosaModel> {
    Ok(match path {
        None => PosaModel::bundled().context("loading the shipped model")?,
        Some(p) => {
            let h = Hierarchy::bundled().context("loading the body hierarchy")?;
            PosaModel::load(p, h).with_context(|| format!("loading {}", p.display()))?
        }
    })
}

/// Samples feature maps for a pose and writes them side by side.
pub fn sample(args: &SampleArgs) -> anyhow::Result<()> {
    let body = DefaultBody::bundled().context("loading the default body")?;
    let mut model = load_model(args.model.as_deref())?;
    set_precision(&mut model, args.precision)?;
    model.set_temperature(args.temperature).context("--temperature")?;
    let pose = PoseLibrary::bundled()?.resolve(&args.pose)?;
    let (params, posed) =
        posa::body::place_on_ground(&body, &pose.to_params(), glam::Vec3::ZERO, 0.0)?;
    let start = std::time::Instant::now();
    let maps = model.sample(&posed, &params, args.n, args.seed)?;
    let ms = start.elapsed().as_secs_f64() * 1e3;
    let mut meshes = Vec::new();
    let mut pictures = Vec::new();
    let (lo, hi) = posed
        .vertices
        .iter()
        .fold((glam::Vec3::MAX, glam::Vec3::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
    let step = (hi.x - lo.x).max(0.5) + 0.25;
    let row = (hi.z - lo.z).max(0.5) + 0.5;
    for (k, map) in maps.iter().enumerate() {
        let (contact, class) = model.on_full_body(map);
        let contact_rgb: Vec<[u8; 3]> =
            contact.iter().map(|p| contact_probability_color(*p)).collect();
        let class_rgb: Vec<[u8; 3]> =
            class.iter().zip(&contact).map(|(c, p)| generated_class_color(*p, *c)).collect();
        let extras = serde_json::json!({ "posa": {
            "pose": pose.name, "params": params, "sample": k, "seed": args.seed,
            "contact_vertices": map.contact.iter().filter(|p| **p > 0.5).count(),
        }});
        let x = glam::Vec3::X * step * k as f32;
        meshes.push(MeshExport {
            name: format!("{}_sample{k}_contact", pose.name),
            positions: posed.vertices.iter().map(|v| *v + x).collect(),
            triangles: body.faces().to_vec(),
            colors: Some(contact_rgb.clone()),
            base_color: [1.0; 4],
            extras: Some(extras.clone()),
        });
        meshes.push(MeshExport {
            name: format!("{}_sample{k}_class", pose.name),
            positions: posed.vertices.iter().map(|v| *v + x - glam::Vec3::Z * row).collect(),
            triangles: body.faces().to_vec(),
            colors: Some(class_rgb.clone()),
            base_color: [1.0; 4],
            extras: Some(extras),
        });
        let touched: std::collections::BTreeMap<&str, usize> =
            map.contact_class().iter().filter(|c| **c != 0).fold(Default::default(), |mut m, c| {
                *m.entry(posa::scene::labels::CLASSES[*c as usize]).or_default() += 1;
                m
            });
        println!(
            "sample {k}: {} of {} model vertices in contact {:?}",
            map.contact.iter().filter(|p| **p > 0.5).count(),
            map.contact.len(),
            touched
        );
        pictures.push((contact_rgb, class_rgb));
    }
    println!("sampled {} maps in {ms:.1} ms", maps.len());
    write_meshes(&args.out, &meshes).with_context(|| format!("writing {}", args.out.display()))?;
    println!("wrote {}", args.out.display());
    if let Some(png) = &args.preview {
        use posa::render::{ViewDir, render_views};
        let views = [ViewDir::Front, ViewDir::Left];
        let tiles: Vec<(image::RgbImage, image::RgbImage)> = pictures
            .iter()
            .map(|(c, s)| {
                (
                    render_views(&posed.vertices, body.faces(), Some(c), &views, 240),
                    render_views(&posed.vertices, body.faces(), Some(s), &views, 240),
                )
            })
            .collect();
        let (w, h) = tiles.first().map(|(a, _)| (a.width(), a.height())).unwrap_or((1, 1));
        let mut img = image::RgbImage::new(w * tiles.len().max(1) as u32, h * 2);
        for (k, (a, b)) in tiles.iter().enumerate() {
            image::imageops::replace(&mut img, a, (k as u32 * w) as i64, 0);
            image::imageops::replace(&mut img, b, (k as u32 * w) as i64, h as i64);
        }
        img.save(png).with_context(|| format!("writing {}", png.display()))?;
        println!("wrote {}", png.display());
    }
    Ok(())
}

/// Scores a model and the baselines on a dataset's held-out split.
pub fn eval(args: &EvalArgs) -> anyhow::Result<()> {
    let mut model = load_model(args.model.as_deref())?;
    set_precision(&mut model, args.precision)?;
    model.set_temperature(args.temperature).context("--temperature")?;
    let split = Split::open(&args.data, None)?;
    let start = std::time::Instant::now();
    let report = posa::model::eval::evaluate(
        &model,
        &split.train(),
        &split.held(),
        args.samples,
        args.seed,
    )?;
    println!(
        "{} held-out examples, {} samples each ({:?} decoder, temperature {}), against {} \
         training examples ({:.0} s)",
        report.examples,
        report.samples_per_example,
        model.precision(),
        model.temperature(),
        split.train().len(),
        start.elapsed().as_secs_f32()
    );
    println!(
        "{:28} {:>9} {:>9} {:>9} {:>9} {:>11}",
        "", "precision", "recall", "F1", "semantic", "sem./class"
    );
    for (name, s) in [
        ("model (each sampled map)", report.model),
        ("model (predictive, mean)", report.predictive),
        ("baseline: per-vertex prior", report.prior),
        ("baseline: nearest pose", report.nearest),
    ] {
        println!(
            "{name:28} {:9.3} {:9.3} {:9.3} {:9.3} {:11.3}",
            s.precision, s.recall, s.f1, s.semantic_accuracy, s.semantic_class_mean
        );
    }
    println!(
        "(semantic: pooled over truly-in-contact vertices; sem./class: its mean over the true classes)"
    );
    for (name, v) in
        [("predictive map", report.verdict()), ("each sampled map", report.verdict_per_map())]
    {
        let mark = |b: bool| if b { "beats both" } else { "does NOT beat both" };
        println!(
            "the model's {name}: F1 {}, semantic pooled {}, semantic per class {}",
            mark(v.f1),
            mark(v.semantic_accuracy),
            mark(v.semantic_class_mean)
        );
    }
    println!("semantic accuracy by true class (truly-in-contact vertices):");
    println!("{:28} {:>9} {:>10} {:>9} {:>9}", "", "vertices", "predictive", "prior", "nearest");
    for c in &report.classes {
        println!(
            "  {:26} {:9} {:10.3} {:9.3} {:9.3}",
            c.class, c.vertices, c.predictive, c.prior, c.nearest
        );
    }
    println!(
        "  {:26} {:>9} {:10.3} {:9.3} {:9.3}",
        "mean over the classes",
        "",
        report.predictive.semantic_class_mean,
        report.prior.semantic_class_mean,
        report.nearest.semantic_class_mean
    );
    let d = report.diversity;
    println!(
        "diversity of the model's samples of one body: contact probability std {:.4}, \
         vertices whose contact differs between samples {:.2}%, touching vertices whose class \
         differs {:.2}%",
        d.contact_std,
        100.0 * d.contact_disagreement,
        100.0 * d.class_disagreement
    );
    if let Some(path) = &args.report {
        let json = serde_json::to_string_pretty(&report)?;
        posa::atomic::write_atomic(path, json.as_bytes())?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
