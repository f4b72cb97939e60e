//! `posa fit`, `posa fit-eval` and `posa fit-prior`: monocular pose estimation in a known scene
//! (`posa::fit`), its evaluation set and table, and the pose prior's mixture.

use super::scene::ImportArgs;
use anyhow::Context;
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use posa::body::{Body, DefaultBody};
use posa::bvh::TriangleBvh;
use posa::export::{MeshExport, Populated, write_populated};
use posa::features::contact_probability_color;
use posa::fit::eval::{Case, Errors, SetSettings, errors_of, make_case, pose_generator};
use posa::fit::prior::training_poses;
use posa::fit::{
    Camera, ContactMode, FitSettings, Fitted, Fitter, Keypoints, PosePrior, PriorSettings,
};
use posa::model::PosaModel;
use posa::place::World;
use posa::scene::Scene;
use posa::sdf::Sdf;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ContactsArg {
    /// RGB only (SMPLify-X: no scene terms).
    None,
    /// PROX's fixed contact vertices (soles, buttocks, back, palms).
    Prox,
    /// POSA's sampled feature map (Eq. 15).
    Posa,
}

impl From<ContactsArg> for ContactMode {
    fn from(c: ContactsArg) -> Self {
        match c {
            ContactsArg::None => ContactMode::None,
            ContactsArg::Prox => ContactMode::Prox,
            ContactsArg::Posa => ContactMode::Posa,
        }
    }
}

/// `posa fit`.
#[derive(Debug, Args)]
pub struct FitArgs {
    /// The scene (.obj, .gltf, .glb or .ply).
    #[arg(long)]
    scene: PathBuf,
    /// The camera file (JSON: intrinsics and pose; see `posa::fit::camera`).
    #[arg(long)]
    camera: PathBuf,
    /// One frame's OpenPose BODY_25 keypoints (JSON).
    #[arg(long)]
    keypoints: PathBuf,
    /// The contact term.
    #[arg(long, value_enum, default_value = "posa")]
    contacts: ContactsArg,
    /// Where to write the scene with the fitted body (.glb or .gltf).
    #[arg(long)]
    out: PathBuf,
    /// Also write a JSON report.
    #[arg(long)]
    report: Option<PathBuf>,
    /// The seed of the feature-map sampling.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// SDF grid spacing (metres); the field is cached beside the scene.
    #[arg(long, default_value_t = 0.02)]
    voxel: f32,
    /// Starts carried from the rigid fits (library poses at 8 headings) into stage 1.
    #[arg(long, default_value_t = 2)]
    starts: usize,
    /// λ_c of the contact term instead of the mode's default (0: stage 2 with penetration only).
    #[arg(long)]
    contact_weight: Option<f32>,
    /// A pose prior file written by `posa fit-prior` instead of the shipped one.
    #[arg(long)]
    prior: Option<PathBuf>,
    #[command(flatten)]
    import: ImportArgs,
}

/// `posa fit-eval`.
#[derive(Debug, Args)]
pub struct FitEvalArgs {
    /// The scenes the sets are made in (repeatable: one set per scene and seed).
    #[arg(long, default_value = "assets/scenes/demo_room.glb")]
    scene: Vec<PathBuf>,
    /// Cases in each set.
    #[arg(long, default_value_t = 30)]
    count: usize,
    /// The seeds of the sets (poses, placements, cameras, keypoint noise), comma-separated:
    /// one set per scene and seed, all pooled in the tables.
    #[arg(long, value_delimiter = ',', default_value = "1")]
    seed: Vec<u64>,
    /// Where to write the sets: one folder per case with camera.json, keypoints.json and
    /// truth.json (the ground-truth body parameters), which `posa fit` reads; with several
    /// scenes or seeds, one folder `<scene>-seed<N>` per set holds its cases.
    #[arg(long)]
    out: PathBuf,
    /// The contact modes to score, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "none,prox,posa")]
    modes: Vec<ContactsArg>,
    /// Also write a JSON report (every case's errors per mode).
    #[arg(long)]
    report: Option<PathBuf>,
    /// Starts carried from the rigid fits (library poses at 8 headings) into stage 1.
    #[arg(long, default_value_t = 2)]
    starts: usize,
    /// λ_c of the contact term instead of the mode's default (0: stage 2 with penetration only).
    #[arg(long)]
    contact_weight: Option<f32>,
    /// SDF grid spacing (metres).
    #[arg(long, default_value_t = 0.02)]
    voxel: f32,
    #[command(flatten)]
    import: ImportArgs,
}

/// `posa fit-prior`.
#[derive(Debug, Args)]
pub struct FitPriorArgs {
    /// Gaussians in the mixture.
    #[arg(long, default_value_t = 8)]
    components: usize,
    /// Poses drawn by the synthetic generator (on top of the library and its mirror images).
    #[arg(long, default_value_t = 3000)]
    samples: usize,
    /// The seed of the draws and of EM's start.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// EM iterations (at most).
    #[arg(long, default_value_t = 60)]
    iterations: usize,
    /// Where to write the mixture (JSON; the shipped one is src/fit/pose_prior.json).
    #[arg(long)]
    out: PathBuf,
}

struct Loaded {
    scene: Scene,
    bvh: TriangleBvh,
    sdf: Sdf,
}

fn load_scene(path: &Path, import: &ImportArgs, voxel: f32) -> anyhow::Result<Loaded> {
    let scene = Scene::import(path, &import.options()?)
        .with_context(|| format!("importing {}", path.display()))?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let sdf = super::scene::cached_sdf(&scene, &bvh, voxel)
        .with_context(|| format!("the distance field of {}", path.display()))?;
    Ok(Loaded { scene, bvh, sdf })
}

fn bar(len: u64, template: &str) -> ProgressBar {
    let b = ProgressBar::new(len);
    b.set_style(ProgressStyle::with_template(template).expect("a valid template"));
    b
}

fn fitted_json(f: &Fitted, mode: ContactMode) -> serde_json::Value {
    json!({
        "contacts": mode.name(),
        "params": f.params,
        "start": {"pose": f.start.0, "heading_deg": f.start.1},
        "stage1": f.stage1,
        "stage2": f.stage2,
        "contact_vertices": f.contact_vertices.len(),
        "iterations": f.iterations,
        "posings": f.posings,
        "timing_ms": f.timing,
    })
}

fn check_starts(starts: usize) -> anyhow::Result<()> {
    if !(1..=16).contains(&starts) {
        anyhow::bail!("--starts must be 1..=16, got {starts}");
    }
    Ok(())
}

/// The settings of a mode with the command line's overrides.
fn settings_of(
    mode: ContactMode,
    seed: u64,
    starts: usize,
    contact_weight: Option<f32>,
) -> anyhow::Result<FitSettings> {
    let mut s = FitSettings { contacts: mode, seed, starts, ..Default::default() };
    if let Some(w) = contact_weight {
        if !(w.is_finite() && w >= 0.0) {
            anyhow::bail!("--contact-weight must be a finite number >= 0, got {w}");
        }
        s.contact = w;
        s.prox_contact = w;
    }
    Ok(s)
}

/// `posa fit`.
pub fn fit(args: &FitArgs) -> anyhow::Result<()> {
    check_starts(args.starts)?;
    let keypoints = Keypoints::load(&args.keypoints)?;
    let camera = Camera::load(&args.camera)?;
    let loaded = load_scene(&args.scene, &args.import, args.voxel)?;
    let (lo, hi) = loaded.scene.bounds();
    camera.check_sees(&args.camera, lo, hi)?;
    let body = DefaultBody::bundled()?;
    let model = PosaModel::bundled()?;
    let prior = match &args.prior {
        Some(p) => PosePrior::load(p)?,
        None => PosePrior::bundled()?,
    };
    let fitter = Fitter::new(&body, &model, &prior)?;
    let mode = ContactMode::from(args.contacts);
    let settings = settings_of(mode, args.seed, args.starts, args.contact_weight)?;
    let b = bar(1000, "fit {bar:40} {percent:>3}% stage {msg} {elapsed}");
    let fitted = fitter.fit(&camera, &keypoints, Some(&loaded.sdf), &settings, &mut |p| {
        b.set_position((p.fraction * 1000.0) as u64);
        b.set_message(format!("{} energy {:.1}", p.stage, p.energy));
        true
    })?;
    b.finish_and_clear();
    let e = fitted.stage2.unwrap_or(fitted.stage1);
    println!(
        "fitted ({}): pelvis at ({:.2}, {:.2}, {:.2}), start {} at {:.0}°, energy {:.1} \
         (re-projection {:.1}, pose {:.1}, penetration {:.2}, contact {:.2}), {} contact vertices, \
         {} iterations, {:.0} ms",
        mode.name(),
        fitted.joints[0].x,
        fitted.joints[0].y,
        fitted.joints[0].z,
        fitted.start.0,
        fitted.start.1,
        e.total(),
        e.reprojection,
        e.pose,
        e.penetration,
        e.contact,
        fitted.contact_vertices.len(),
        fitted.iterations,
        fitted.timing.total_ms
    );
    let colors = fitted.contact_probability.as_ref().map_or_else(
        || {
            let mut c = vec![contact_probability_color(0.0); fitted.vertices.len()];
            for &i in &fitted.contact_vertices {
                c[i as usize] = contact_probability_color(1.0);
            }
            c
        },
        |p| p.iter().map(|&v| contact_probability_color(v)).collect(),
    );
    let mesh = MeshExport {
        name: "fitted".into(),
        positions: fitted.vertices.clone(),
        triangles: body.faces().to_vec(),
        colors: Some(colors),
        base_color: [1.0, 1.0, 1.0, 1.0],
        extras: Some(json!({"posa": {"kind": "body", "body": body.name(), "pose": "fitted",
            "params": fitted.params, "fit": fitted_json(&fitted, mode)}})),
    };
    write_populated(
        &args.out,
        &Populated {
            scene: Some(&loaded.scene),
            bodies: &[mesh],
            body_textures: &[],
            body_skins: &[],
        },
    )?;
    println!("wrote {}", args.out.display());
    if let Some(r) = &args.report {
        let v = json!({
            "scene": args.scene, "camera": args.camera, "keypoints": args.keypoints,
            "detected_keypoints": keypoints.detected(), "prior": prior.source,
            "fit": fitted_json(&fitted, mode),
        });
        posa::atomic::write_atomic(r, serde_json::to_string_pretty(&v)?.as_bytes())
            .with_context(|| format!("writing the report {}", r.display()))?;
        println!("report: {}", r.display());
    }
    Ok(())
}

fn write_case(dir: &Path, case: &Case) -> anyhow::Result<()> {
    let d = dir.join(&case.name);
    std::fs::create_dir_all(&d).with_context(|| format!("creating {}", d.display()))?;
    let w = |name: &str, text: String| -> anyhow::Result<()> {
        let p = d.join(name);
        posa::atomic::write_atomic(&p, text.as_bytes())
            .with_context(|| format!("writing {}", p.display()))
    };
    w("camera.json", case.camera.to_json())?;
    w("keypoints.json", case.keypoints.to_json())?;
    w("truth.json", serde_json::to_string_pretty(&case.truth)?)?;
    Ok(())
}

/// One fitted case of `posa fit-eval`: its set, its name and its errors per mode.
struct Scored {
    set: String,
    name: String,
    errors: Vec<Errors>,
}

/// The paper's Table 5 (PROX's qualitative set), RGB / PROX / POSA, in the order of
/// [`Errors::NAMES`] where it has a figure.
const PAPER: [(&str, [f64; 3]); 4] = [
    ("PJE", [220.27, 167.08, 154.33]),
    ("V2V", [218.06, 166.51, 154.84]),
    ("p.PJE", [73.24, 71.97, 73.17]),
    ("p.V2V", [60.80, 61.14, 63.23]),
];

/// `posa fit-eval`: makes the evaluation sets, fits every case in every mode, prints the tables.
pub fn fit_eval(args: &FitEvalArgs) -> anyhow::Result<()> {
    if args.count == 0 || args.count > 10_000 {
        anyhow::bail!("--count must be 1..=10000, got {}", args.count);
    }
    if args.seed.is_empty() || args.scene.is_empty() {
        anyhow::bail!("fit-eval needs at least one --scene and one --seed");
    }
    check_starts(args.starts)?;
    let start = Instant::now();
    let body = DefaultBody::bundled()?;
    let model = PosaModel::bundled()?;
    let prior = PosePrior::bundled()?;
    let fitter = Fitter::new(&body, &model, &prior)?;
    let modes: Vec<ContactMode> = args.modes.iter().map(|m| ContactMode::from(*m)).collect();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let several = args.scene.len() > 1 || args.seed.len() > 1;
    let mut scored: Vec<Scored> = Vec::new();
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); modes.len()];
    let mut cases_json = Vec::new();
    for scene in &args.scene {
        let loaded = load_scene(scene, &args.import, args.voxel)?;
        let world = World { scene: &loaded.scene, bvh: &loaded.bvh, sdf: &loaded.sdf };
        let stem = scene.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        for &seed in &args.seed {
            let set_name = format!("{stem}-seed{seed}");
            let dir = if several { args.out.join(&set_name) } else { args.out.clone() };
            let set = SetSettings { seed, ..Default::default() };
            let cases = make_set(&world, &body, &model, &fitter, &set, args.count, &dir)?;
            let n = cases.len() as f64;
            let mean = |f: fn(&Case) -> usize| cases.iter().map(f).sum::<usize>() as f64 / n;
            println!(
                "set {set_name}: {} cases in {}; per case {:.1} keypoints hidden by furniture, \
                 {:.1} by the body, {:.1} dropped of 25",
                cases.len(),
                dir.display(),
                mean(|c| c.occluded_by_scene),
                mean(|c| c.occluded_by_body),
                mean(|c| c.dropped),
            );
            let b = bar(
                (cases.len() * modes.len()) as u64,
                "fitting {bar:40} {pos}/{len} {msg} {elapsed}",
            );
            let settings: Vec<_> = modes
                .iter()
                .map(|&mode| settings_of(mode, seed, args.starts, args.contact_weight))
                .collect::<anyhow::Result<_>>()?;
            for c in &cases {
                let mut errors = Vec::new();
                let mut results = serde_json::Map::new();
                for (m, &mode) in modes.iter().enumerate() {
                    b.set_message(format!("{} {}", mode.name(), c.name));
                    let f = fitter.fit(
                        &c.camera,
                        &c.keypoints,
                        Some(&loaded.sdf),
                        &settings[m],
                        &mut |_| true,
                    )?;
                    let e = errors_of(&body, &c.truth, &f)?;
                    results.insert(
                        mode.name().into(),
                        json!({"errors": e, "fit": fitted_json(&f, mode)}),
                    );
                    errors.push(e);
                    times[m].push(f.timing.total_ms);
                    b.inc(1);
                }
                cases_json.push(json!({"set": set_name, "name": c.name,
                    "occluded_by_scene": c.occluded_by_scene,
                    "occluded_by_body": c.occluded_by_body, "dropped": c.dropped,
                    "detected": c.keypoints.detected(), "results": results}));
                scored.push(Scored { set: set_name.clone(), name: c.name.clone(), errors });
            }
            b.finish_and_clear();
        }
    }
    let table = print_tables(&modes, &scored, &times);
    println!(
        "(mm; {} cases in {} sets; total {:.0} s)",
        scored.len(),
        args.scene.len() * args.seed.len(),
        start.elapsed().as_secs_f64()
    );
    if let Some(r) = &args.report {
        let v = json!({"scenes": args.scene, "seeds": args.seed, "count": args.count,
            "set": SetSettings::default(), "prior": prior.source, "tables": table,
            "cases": cases_json});
        posa::atomic::write_atomic(r, serde_json::to_string_pretty(&v)?.as_bytes())
            .with_context(|| format!("writing the report {}", r.display()))?;
        println!("report: {}", r.display());
    }
    Ok(())
}

/// Makes one set of `count` cases and writes each into `dir`.
fn make_set(
    world: &World,
    body: &DefaultBody,
    model: &PosaModel,
    fitter: &Fitter,
    set: &SetSettings,
    count: usize,
    dir: &Path,
) -> anyhow::Result<Vec<Case>> {
    let generator = pose_generator(body, set.seed, count * 4)?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let b = bar(count as u64, "making the set {bar:40} {pos}/{len} {msg} {elapsed}");
    let mut cases = Vec::new();
    let mut index = 0u64;
    while cases.len() < count {
        if index as usize >= count * 4 {
            anyhow::bail!(
                "only {} of {count} cases could be made from {index} draws (seed {})",
                cases.len(),
                set.seed
            );
        }
        if let Some(c) = make_case(world, body, model, fitter.landmarks(), &generator, index, set)?
        {
            write_case(dir, &c)?;
            b.set_message(c.name.clone());
            b.inc(1);
            cases.push(c);
        }
        index += 1;
    }
    b.finish_and_clear();
    Ok(cases)
}

/// Prints the error tables of `posa fit-eval` (means, medians, intervals, paired differences,
/// means per set) and returns them as JSON.
fn print_tables(modes: &[ContactMode], scored: &[Scored], times: &[Vec<f64>]) -> serde_json::Value {
    use posa::fit::stats::{Interval, bootstrap, mean, median, paired};
    let column = |m: usize, k: usize| -> Vec<f64> {
        scored.iter().map(|s| s.errors[m].values()[k]).collect()
    };
    let names = Errors::NAMES;
    let header = |first: &str| {
        println!("| {first} | {} | fit time (median) |", names.join(" | "));
        println!("|{}", " --- |".repeat(names.len() + 2));
    };
    let mut json_rows = Vec::new();
    for (title, statistic) in [("means", mean as fn(&[f64]) -> f64), ("medians", median)] {
        println!("{title} over all cases:");
        header("method");
        for (m, mode) in modes.iter().enumerate() {
            let values: Vec<String> =
                (0..names.len()).map(|k| format!("{:.1}", statistic(&column(m, k)))).collect();
            println!(
                "| {} | {} | {:.2} s |",
                mode.name(),
                values.join(" | "),
                median(&times[m]) / 1e3
            );
        }
    }
    println!("95% intervals (percentile bootstrap), mean / median:");
    println!("| method | PJE | V2V | aligned PJE |");
    println!("| --- | --- | --- | --- |");
    for (m, mode) in modes.iter().enumerate() {
        let cell = |k: usize| -> (Interval, Interval) {
            (bootstrap(&column(m, k), mean, k as u64), bootstrap(&column(m, k), median, k as u64))
        };
        let cells: Vec<(Interval, Interval)> = [0, 1, 2].into_iter().map(cell).collect();
        println!(
            "| {} | {} |",
            mode.name(),
            cells.iter().map(|(a, b)| format!("{a} / {b}")).collect::<Vec<_>>().join(" | ")
        );
        let mut row = serde_json::Map::new();
        row.insert("contacts".into(), json!(mode.name()));
        for (k, name) in names.iter().enumerate() {
            let c = column(m, k);
            row.insert(
                (*name).into(),
                json!({"mean": bootstrap(&c, mean, k as u64),
                    "median": bootstrap(&c, median, k as u64)}),
            );
        }
        row.insert("median_fit_ms".into(), json!(median(&times[m])));
        json_rows.push(serde_json::Value::Object(row));
    }
    let mut pairs = Vec::new();
    let index = |name: &str| modes.iter().position(|m| m.name() == name);
    let comparisons = [("posa", "none"), ("posa", "prox"), ("prox", "none")];
    let found: Vec<(usize, usize)> =
        comparisons.iter().filter_map(|(a, b)| Some((index(a)?, index(b)?))).collect();
    if !found.is_empty() {
        println!("paired differences, mean [95%] / median [95%] (below 0: the first is better):");
        println!("| pair | PJE | V2V | aligned PJE |");
        println!("| --- | --- | --- | --- |");
    }
    for (a, b) in found {
        let cells: Vec<String> = [0, 1, 2]
            .into_iter()
            .map(|k| {
                let p = paired(&column(a, k), &column(b, k), 100 + k as u64);
                pairs.push(json!({"a": modes[a].name(), "b": modes[b].name(),
                    "error": names[k], "difference": p}));
                format!("{} / {} ({} of {} better)", p.mean, p.median, p.a_better, p.cases)
            })
            .collect();
        println!("| {} - {} | {} |", modes[a].name(), modes[b].name(), cells.join(" | "));
    }
    let mut sets: Vec<&str> = scored.iter().map(|s| s.set.as_str()).collect();
    sets.dedup();
    if sets.len() > 1 {
        println!("means per set, PJE / V2V / aligned PJE:");
        println!("| set | {} |", modes.iter().map(|m| m.name()).collect::<Vec<_>>().join(" | "));
        println!("|{}", " --- |".repeat(modes.len() + 1));
        for set in sets {
            let rows: Vec<&Scored> = scored.iter().filter(|s| s.set == set).collect();
            let cells: Vec<String> = (0..modes.len())
                .map(|m| {
                    let v = |k: usize| {
                        mean(&rows.iter().map(|s| s.errors[m].values()[k]).collect::<Vec<_>>())
                    };
                    format!("{:.1} / {:.1} / {:.1}", v(0), v(1), v(2))
                })
                .collect();
            println!("| {set} | {} |", cells.join(" | "));
        }
    }
    let paper: Vec<String> =
        PAPER.iter().map(|(n, v)| format!("{n} {:.1} / {:.1} / {:.1}", v[0], v[1], v[2])).collect();
    println!("paper (PROX qualitative set), RGB / PROX / POSA: {}", paper.join(", "));
    let worst: Vec<String> = {
        let mut v: Vec<&Scored> = scored.iter().collect();
        let last = modes.len() - 1;
        v.sort_by(|a, b| b.errors[last].pje.total_cmp(&a.errors[last].pje));
        v.iter()
            .take(3)
            .map(|s| format!("{}/{} {:.0}", s.set, s.name, s.errors[last].pje))
            .collect()
    };
    println!("largest PJE with {}: {}", modes[modes.len() - 1].name(), worst.join(", "));
    json!({"rows": json_rows, "paired": pairs})
}

/// `posa fit-prior`: fits the pose prior's mixture and writes it.
pub fn fit_prior(args: &FitPriorArgs) -> anyhow::Result<()> {
    let body = DefaultBody::bundled()?;
    let start = Instant::now();
    let b = bar(1000, "drawing poses {bar:40} {percent:>3}% {elapsed}");
    let data =
        training_poses(&body, args.samples, args.seed, &|f| b.set_position((f * 1000.0) as u64))?;
    b.finish_and_clear();
    println!(
        "{} poses ({} drawn) in {:.1} s",
        data.len(),
        args.samples,
        start.elapsed().as_secs_f64()
    );
    let settings = PriorSettings {
        components: args.components,
        samples: args.samples,
        seed: args.seed,
        iterations: args.iterations,
        ..Default::default()
    };
    let spin = ProgressBar::new_spinner();
    spin.set_message("EM");
    spin.enable_steady_tick(std::time::Duration::from_millis(200));
    let source = format!(
        "posa fit-prior --components {} --samples {} --seed {} --iterations {}: the bundled pose \
         library with mirror images and {} synthetic generator poses, EM with full covariances \
         (+{} rad² on the diagonal)",
        args.components,
        args.samples,
        args.seed,
        args.iterations,
        args.samples,
        settings.regularisation
    );
    let prior = PosePrior::fit(&data, &settings, source)?;
    spin.finish_and_clear();
    posa::atomic::write_atomic(&args.out, prior.to_json().as_bytes())
        .with_context(|| format!("writing {}", args.out.display()))?;
    for (k, c) in prior.components.iter().enumerate() {
        println!("component {k}: weight {:.3}", c.weight);
    }
    println!("wrote {} in {:.1} s", args.out.display(), start.elapsed().as_secs_f64());
    Ok(())
}
