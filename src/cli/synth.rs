//! `posa synth`: the synthetic interaction dataset the cVAE trains on, or real frames (body
//! parameters per frame and a labelled scene) into the same format.

use anyhow::Context;
use posa::body::{Body, DefaultBody};
use posa::scene::labels::CLASSES;
use posa::synth::{
    FAMILIES, Furniture, Generator, LAYOUTS, SynthSettings, SynthStats, VertexSelection,
    frames_from_z_up, import_frames, read_frames,
};
use std::path::{Path, PathBuf};

/// `posa synth` arguments.
#[derive(Debug, clap::Args)]
pub struct SynthArgs {
    /// Samples to generate.
    #[arg(long, default_value_t = 1000)]
    n: usize,
    /// The seed (sample i depends on the seed and i only, whatever the thread count).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The dataset directory (manifest.json and shard_NNNN.npz).
    #[arg(long)]
    out: PathBuf,
    /// Worker threads (default: one per core).
    #[arg(long)]
    threads: Option<usize>,
    /// Samples per shard.
    #[arg(long, default_value_t = 1024)]
    shard_size: usize,
    /// The share of samples drawn from held-out pose variants and layouts.
    #[arg(long, default_value_t = 0.1)]
    held_out: f32,
    /// Also write one sample of each family as a picture and a GLB (body coloured by contact
    /// class, with its scene) into this folder.
    #[arg(long)]
    preview: Option<PathBuf>,
    /// Import real frames (JSON lines, one body-parameter record per line; see docs/dataset.md)
    /// instead of generating.
    #[arg(long, requires = "scene")]
    from_frames: Option<PathBuf>,
    /// The labelled scene mesh (.obj, .gltf, .glb, .ply) of the frames.
    #[arg(long, requires = "from_frames")]
    scene: Option<PathBuf>,
    /// A furniture folder (`assets/furniture`: GLB pieces and their manifest.json): part of
    /// the sitting and lying samples are put on its real seats and beds.
    #[arg(long)]
    furniture: Option<PathBuf>,
    /// With `--furniture`: the share of the sitting and lying samples put on real pieces.
    #[arg(long, default_value_t = 0.5, requires = "furniture")]
    real_share: f32,
    /// SDF grid spacing for the scene of imported frames (metres).
    #[arg(long, default_value_t = 0.02)]
    voxel: f32,
    #[command(flatten)]
    import: super::scene::ImportArgs,
}

/// The vertices the model works on: level 2 of the body's mesh hierarchy (~858 vertices).
fn model_vertex_selection(body: &dyn Body) -> anyhow::Result<VertexSelection> {
    let h = posa::mesh::Hierarchy::for_body(body).context("loading the mesh hierarchy")?;
    Ok(VertexSelection::new(h.full_indices(2), Some(2)))
}

/// Runs `posa synth`.
pub fn run(args: &SynthArgs) -> anyhow::Result<()> {
    match args.threads {
        Some(t) => rayon::ThreadPoolBuilder::new()
            .num_threads(t.max(1))
            .build()
            .context("starting the worker threads")?
            .install(|| dispatch(args)),
        None => dispatch(args),
    }
}

fn dispatch(args: &SynthArgs) -> anyhow::Result<()> {
    match (&args.from_frames, &args.scene) {
        (Some(frames), Some(scene)) => from_frames(args, frames, scene),
        _ => synthetic(args),
    }
}

fn bar(len: u64, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{what} {{bar:40}} {{pos}}/{{len}} {{per_sec}} {{elapsed}} (eta {{eta}})"
        ))
        .expect("a valid template"),
    );
    bar
}

fn synthetic(args: &SynthArgs) -> anyhow::Result<()> {
    let body = DefaultBody::bundled()?;
    let selection = model_vertex_selection(&body)?;
    let settings = SynthSettings {
        samples: args.n,
        seed: args.seed,
        shard_size: args.shard_size,
        held_out_fraction: args.held_out,
        real_share: if args.furniture.is_some() { args.real_share } else { 0.0 },
        ..Default::default()
    };
    let mut generator = Generator::new(&body, selection, settings)?;
    if let Some(dir) = &args.furniture {
        let s = generator.settings();
        let furniture = Furniture::load(dir, &s.real_held_out, s.sign_voxel)
            .with_context(|| format!("reading the furniture in {}", dir.display()))?;
        println!("furniture: {} seats and beds from {}", furniture.pieces.len(), dir.display());
        generator = generator.with_furniture(furniture)?;
    }
    let bar = bar(args.n as u64, "synth");
    let t0 = std::time::Instant::now();
    let progress = |f: f32| {
        bar.set_position((f * args.n as f32).round() as u64);
        true
    };
    let stats = generator
        .write(&args.out, &progress)
        .with_context(|| format!("writing the dataset to {}", args.out.display()))?;
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    let v = generator.selection().indices.len();
    println!(
        "wrote {}: {} samples (train {}, held out {}), {v} vertices each (hierarchy level 2)",
        args.out.display(),
        stats.samples,
        stats.train,
        stats.held_out
    );
    println!(
        "time:  {secs:.1} s, {:.1} samples/s on {} threads",
        stats.samples as f64 / secs.max(1e-9),
        rayon::current_num_threads()
    );
    print_stats(&stats, v);
    if let Some(dir) = &args.preview {
        preview(&generator, &body, dir)?;
    }
    Ok(())
}

fn print_stats(stats: &SynthStats, v: usize) {
    println!(
        "{:14} {:>7} {:>8} {:>14}  classes touched (share of samples)",
        "family", "samples", "held-out", "contact verts"
    );
    for family in FAMILIES {
        let Some(f) = stats.families.get(family) else { continue };
        let mut touched: Vec<(&String, &usize)> = f.samples_touching.iter().collect();
        touched.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
        let classes: Vec<String> = touched
            .iter()
            .take(6)
            .map(|(c, n)| format!("{c} {:.0}%", 100.0 * **n as f64 / f.samples.max(1) as f64))
            .collect();
        println!(
            "{family:14} {:>7} {:>8} {:>8.1} / {v}  {}",
            f.samples,
            f.held_out,
            f.mean_contact_vertices,
            classes.join(", ")
        );
    }
    let rejected: usize = stats.rejected.values().sum();
    let mut reasons: Vec<(&String, &usize)> = stats.rejected.iter().collect();
    reasons.sort_by(|a, b| b.1.cmp(a.1));
    let reasons: Vec<String> = reasons.iter().map(|(r, n)| format!("{r} {n}")).collect();
    println!(
        "rejected attempts: {rejected}{}",
        if reasons.is_empty() { String::new() } else { format!(" ({})", reasons.join(", ")) }
    );
}

/// One sample of each family as `<family>.glb` (and of each real-furniture layout as
/// `<layout>.glb`) (the scene and the body coloured by contact
/// class) and `<family>.png` (front, side and overview of the body and the scene near it).
fn preview(generator: &Generator, body: &DefaultBody, dir: &Path) -> anyhow::Result<()> {
    use posa::export::{MeshExport, write_glb};
    use posa::features::class_color;
    use posa::render::{ViewDir, linear_to_srgb8, render_views_with};
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut seen = [false; FAMILIES.len()];
    // and one of each real layout, when the generator has furniture
    let real: Vec<&str> =
        LAYOUTS.iter().filter(|l| l.name.contains("_real")).map(|l| l.name).collect();
    let mut seen_real = vec![generator.settings().real_share <= 0.0; real.len()];
    for index in 0..3000u64 {
        if seen.iter().chain(&seen_real).all(|s| *s) {
            break;
        }
        let g = generator.sample(index)?;
        let fam = g.sample.family as usize;
        let layout = LAYOUTS[g.sample.layout as usize].name;
        let name = match real.iter().position(|l| *l == layout) {
            Some(k) if !seen_real[k] => {
                seen_real[k] = true;
                layout
            }
            _ if !seen[fam] => {
                seen[fam] = true;
                FAMILIES[fam]
            }
            _ => continue,
        };
        // the body: every vertex takes the class of its nearest stored vertex's contact
        let sel = &generator.selection().indices;
        let nearest: Vec<usize> = g
            .posed
            .vertices
            .iter()
            .map(|p| {
                (0..sel.len())
                    .min_by(|&a, &b| {
                        let da = (g.posed.vertices[sel[a] as usize] - *p).length_squared();
                        let db = (g.posed.vertices[sel[b] as usize] - *p).length_squared();
                        da.total_cmp(&db)
                    })
                    .unwrap_or(0)
            })
            .collect();
        let body_colors: Vec<[u8; 3]> =
            nearest.iter().map(|&k| class_color(g.sample.features.class[k])).collect();
        let mut meshes = vec![MeshExport {
            name: format!("body_{name}"),
            positions: g.posed.vertices.clone(),
            triangles: body.faces().to_vec(),
            colors: Some(body_colors.clone()),
            base_color: [1.0; 4],
            extras: Some(serde_json::json!({ "posa": { "params": g.sample.params } })),
        }];
        // the picture shows the body and the scene within 0.8 m of it (big parts clipped)
        let (blo, bhi) = g
            .posed
            .vertices
            .iter()
            .fold((glam::Vec3::MAX, glam::Vec3::MIN), |(l, h), v| (l.min(*v), h.max(*v)));
        let (rlo, rhi) = (blo - glam::Vec3::splat(0.8), bhi + glam::Vec3::splat(0.8));
        let mut pv = g.posed.vertices.clone();
        let mut pf: Vec<[u32; 3]> = body.faces().to_vec();
        let mut pc = body_colors;
        for (p, part) in g.scene.parts.iter().enumerate() {
            let tris: Vec<[u32; 3]> = g
                .scene
                .triangles
                .iter()
                .zip(&g.scene.triangle_part)
                .filter(|(_, tp)| **tp as usize == p)
                .map(|(t, _)| *t)
                .collect();
            let mut used: Vec<u32> = tris.iter().flatten().copied().collect();
            used.sort_unstable();
            used.dedup();
            let local = |i: u32| used.binary_search(&i).unwrap_or(0) as u32;
            let positions: Vec<glam::Vec3> =
                used.iter().map(|&i| g.scene.vertices[i as usize]).collect();
            let triangles: Vec<[u32; 3]> = tris.iter().map(|t| t.map(local)).collect();
            let (lo, hi) = positions
                .iter()
                .fold((glam::Vec3::MAX, glam::Vec3::MIN), |(l, h), v| (l.min(*v), h.max(*v)));
            let color = linear_to_srgb8(part.base_color);
            // room walls stay out of the picture unless the body is at them
            let body_gap = g
                .posed
                .vertices
                .iter()
                .map(|v| (lo - *v).max(*v - hi).max(glam::Vec3::ZERO).length())
                .fold(f32::INFINITY, f32::min);
            let hidden = part.name == "wall" && body_gap > 0.1;
            if !hidden && lo.cmple(rhi).all() && hi.cmpge(rlo).all() {
                let base = pv.len() as u32;
                let big = lo.cmplt(rlo).any() || hi.cmpgt(rhi).any();
                pv.extend(positions.iter().map(|v| if big { v.clamp(rlo, rhi) } else { *v }));
                pf.extend(triangles.iter().map(|t| t.map(|i| i + base)));
                pc.extend(std::iter::repeat_n(color, positions.len()));
            }
            meshes.push(MeshExport {
                name: part.name.clone(),
                positions,
                triangles,
                colors: None,
                base_color: part.base_color,
                extras: Some(serde_json::json!({ "class": CLASSES[part.label as usize] })),
            });
        }
        let glb = dir.join(format!("{name}.glb"));
        write_glb(&glb, &meshes).with_context(|| format!("writing {}", glb.display()))?;
        let img = render_views_with(
            &pv,
            &pf,
            Some(&pc),
            &[ViewDir::Front, ViewDir::Left, ViewDir::Iso],
            400,
            false,
        );
        let png = dir.join(format!("{name}.png"));
        img.save(&png).with_context(|| format!("writing {}", png.display()))?;
        let variant = &generator.variants()[g.sample.variant as usize].name;
        let layout = posa::synth::LAYOUTS[g.sample.layout as usize].name;
        println!("preview: {} ({variant} on {layout}, sample {index})", png.display());
    }
    Ok(())
}

fn from_frames(args: &SynthArgs, frames_path: &Path, scene_path: &Path) -> anyhow::Result<()> {
    use posa::bvh::TriangleBvh;
    use posa::scene::{Scene, UpAxis};
    let body = DefaultBody::bundled()?;
    let selection = model_vertex_selection(&body)?;
    let options = args.import.options()?;
    let mut frames = read_frames(frames_path)?;
    let scene = Scene::import(scene_path, &options)
        .with_context(|| format!("importing {}", scene_path.display()))?;
    // the frames share the scene's up axis, given or detected
    if scene.frame.up == UpAxis::Z {
        frames_from_z_up(&body, &mut frames)?;
    }
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    let t0 = std::time::Instant::now();
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let sdf = super::scene::cached_sdf(&scene, &bvh, args.voxel)
        .with_context(|| format!("building the SDF of {}", scene_path.display()))?;
    let frames_bar = bar(frames.len() as u64, "frames");
    let n = frames.len() as f32;
    let imported = import_frames(&body, &selection, &frames, &scene, &bvh, &sdf, &|f| {
        frames_bar.set_position((f * n).round() as u64);
        true
    })?;
    frames_bar.finish_and_clear();
    let source = serde_json::json!({
        "source": "frames",
        "frames": frames_path,
        "scene": scene_path,
        "sdf_voxel": args.voxel,
        "up": if scene.frame.up == UpAxis::Z { "z" } else { "y" },
        "scale": scene.frame.scale,
    });
    let m = imported
        .write(&args.out, body.name(), &selection, args.shard_size, source)
        .with_context(|| format!("writing the dataset to {}", args.out.display()))?;
    let contacts: usize = imported.samples.iter().map(|s| s.features.contact_count()).sum();
    println!(
        "wrote {}: {} frames (train {}, held out {}), {} vertices each, {:.1} in contact on average, {:.1} s",
        args.out.display(),
        m.samples,
        m.train,
        m.held_out,
        m.vertex_count,
        contacts as f64 / m.samples.max(1) as f64,
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
