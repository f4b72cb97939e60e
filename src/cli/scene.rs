//! `posa scene ...`.

use anyhow::Context;
use clap::{Args, Subcommand, ValueEnum};
use posa::scene::labels::{CLASSES, LabelMap};
use posa::scene::{ImportOptions, LabelSource, Scene, UpAxis};
use std::path::PathBuf;

#[derive(Debug, Subcommand)]
pub enum SceneCommand {
    /// Print a scene's parts, their classes and triangle counts, and any import warnings.
    Info {
        /// An .obj, .gltf or .glb file.
        scene: PathBuf,
        #[command(flatten)]
        import: ImportArgs,
    },
    /// Render a populated scene as written (`posa populate --out`, the editor's export) to a
    /// picture: the room's parts and every person read back from the file, skinned people
    /// posed by their skeleton and skin weights; an overview and a top view.
    Preview {
        /// A .glb or .gltf that posa wrote, or any glTF with posa's extras.
        file: PathBuf,
        /// The picture to write (.png).
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Up {
    /// +Y up (glTF, most exports).
    Y,
    /// +Z up (Blender OBJ without axis conversion, PROX, ScanNet).
    Z,
}

/// How to read a scene file.
#[derive(Debug, Args)]
pub struct ImportArgs {
    /// The file's up axis [default: detected: z when most level area faces along Z, with a
    /// floor at the bottom, else y].
    #[arg(long, value_enum)]
    up: Option<Up>,
    /// Multiplies coordinates into metres (0.01 for centimetres, 0.001 for millimetres)
    /// [default: detected from the extents: 1 for a scene under 100 units across and 30 tall,
    /// else 0.01 or 0.001 by its size].
    #[arg(long)]
    scale: Option<f32>,
    /// A label mapping (assets/labels.json format) whose synonyms extend the bundled ones.
    #[arg(long)]
    labels: Option<PathBuf>,
}

impl ImportArgs {
    pub fn options(&self) -> anyhow::Result<ImportOptions> {
        let mut labels = LabelMap::bundled();
        if let Some(p) = &self.labels {
            labels.extend(LabelMap::load(p)?);
        }
        Ok(ImportOptions {
            up: self.up.map(|up| match up {
                Up::Y => UpAxis::Y,
                Up::Z => UpAxis::Z,
            }),
            scale: self.scale,
            labels,
            ..Default::default()
        })
    }
}

/// A scene's field at `voxel` from the cache beside it, else built with a progress bar and
/// saved there (what every command that places or samples bodies in a scene needs).
pub fn cached_sdf(
    scene: &Scene,
    bvh: &posa::bvh::TriangleBvh,
    voxel: f32,
) -> Result<posa::sdf::Sdf, posa::sdf::SdfError> {
    let bar = indicatif::ProgressBar::new(1000);
    bar.set_style(
        indicatif::ProgressStyle::with_template("SDF {bar:40} {percent:>3}% {elapsed} (eta {eta})")
            .expect("a valid template"),
    );
    let settings = posa::sdf::SdfSettings { voxel, ..Default::default() };
    let (sdf, _) = posa::sdf::cache::build_cached(scene, bvh, settings, &|f| {
        bar.set_position((f * 1000.0) as u64);
        true
    })?;
    bar.finish_and_clear();
    Ok(sdf)
}

/// `posa sdf`: builds a scene's signed distance field with a progress bar and reports it.
pub fn sdf(
    scene: &std::path::Path,
    import: &ImportArgs,
    voxel: f32,
    dim: Option<u32>,
    out: Option<&std::path::Path>,
    no_cache: bool,
) -> anyhow::Result<()> {
    use posa::bvh::TriangleBvh;
    use posa::sdf::cache::{CacheOutcome, build_cached, cache_key, save};
    use posa::sdf::{Sdf, SdfSettings};
    let t0 = std::time::Instant::now();
    let s = Scene::import(scene, &import.options()?)
        .with_context(|| format!("importing {}", scene.display()))?;
    for w in &s.warnings {
        eprintln!("warning: {w}");
    }
    let bvh = TriangleBvh::build(&s.vertices, &s.triangles);
    let t_bvh = t0.elapsed();
    let bar = indicatif::ProgressBar::new(1000);
    bar.set_style(
        indicatif::ProgressStyle::with_template("SDF {bar:40} {percent:>3}% {elapsed} (eta {eta})")
            .expect("a valid template"),
    );
    let t1 = std::time::Instant::now();
    let mut settings = SdfSettings { voxel, ..Default::default() };
    if let Some(dim) = dim {
        settings = settings.with_dim(&s, dim)?;
    }
    let progress = |f: f32| {
        bar.set_position((f * 1000.0) as u64);
        true
    };
    let (field, outcome) = if no_cache {
        (Sdf::build(&s, &bvh, settings, &progress)?, None)
    } else {
        let (f, o) = build_cached(&s, &bvh, settings, &progress)
            .with_context(|| format!("building the SDF of {}", scene.display()))?;
        (f, Some(o))
    };
    bar.finish_and_clear();
    let secs = t1.elapsed().as_secs_f64();
    println!(
        "scene:    {} ({} triangles, BVH {:.2} s)",
        scene.display(),
        s.triangles.len(),
        t_bvh.as_secs_f64()
    );
    println!(
        "grid:     {} x {} x {} = {} points at {} m, origin [{:.3}, {:.3}, {:.3}]",
        field.dims.x,
        field.dims.y,
        field.dims.z,
        field.len(),
        field.voxel,
        field.origin.x,
        field.origin.y,
        field.origin.z
    );
    match &outcome {
        Some(CacheOutcome::Hit(p)) => {
            println!("time:     {secs:.2} s (read from the cache {})", p.display())
        }
        other => {
            println!(
                "time:     {secs:.2} s ({:.2} s per million points)",
                secs / (field.len() as f64 / 1e6)
            );
            match other {
                Some(CacheOutcome::Built(p)) => println!("cache:    saved to {}", p.display()),
                Some(CacheOutcome::BuiltUnsaved(e)) => {
                    eprintln!("warning: the cache was not saved: {e}")
                }
                _ => {}
            }
        }
    }
    println!("inside:   {:.1}% of the points", field.inside_fraction() * 100.0);
    if let Some(out) = out {
        save(out, cache_key(&s, &settings), &field)
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", out.display()))?;
        println!("wrote {}", out.display());
    }
    Ok(())
}

pub fn run(cmd: SceneCommand) -> anyhow::Result<()> {
    match cmd {
        SceneCommand::Info { scene, import } => {
            let s = Scene::import(&scene, &import.options()?)
                .with_context(|| format!("importing {}", scene.display()))?;
            let (lo, hi) = s.bounds();
            println!("scene:     {}", scene.display());
            println!("vertices:  {}", s.vertices.len());
            println!("triangles: {}", s.triangles.len());
            println!(
                "bounds:    [{:.3}, {:.3}, {:.3}] .. [{:.3}, {:.3}, {:.3}] m (+Y up)",
                lo.x, lo.y, lo.z, hi.x, hi.y, hi.z
            );
            let f = s.frame;
            let how = |detected: bool| if detected { "detected" } else { "given" };
            println!(
                "frame:     read {}-up ({}), scale {} ({})",
                if f.up == UpAxis::Z { "z" } else { "y" },
                how(f.up_detected),
                f.scale,
                how(f.scale_detected)
            );
            println!("parts:     {}", s.parts.len());
            let textured: Vec<_> = (0..s.parts.len()).filter_map(|p| s.part_texture(p)).collect();
            let mut images: Vec<&std::sync::Arc<posa::texture::Texture>> = Vec::new();
            for t in &textured {
                if !images.iter().any(|i| std::sync::Arc::ptr_eq(i, t)) {
                    images.push(t);
                }
            }
            println!("textures:  {} image(s) on {} part(s)", images.len(), textured.len());
            let counts = s.part_triangle_counts();
            for (p, n) in s.parts.iter().zip(counts) {
                let why = match &p.label_source {
                    LabelSource::Name { name, synonym } => format!("from `{name}` (\"{synonym}\")"),
                    LabelSource::Override => "set by hand".into(),
                    LabelSource::Unlabeled => "no name matched".into(),
                    LabelSource::Shape { rule } => format!("by shape: {rule}"),
                };
                println!("  {:32} {:>8} tris  {:16} {}", p.name, n, CLASSES[p.label as usize], why);
            }
            for w in &s.warnings {
                eprintln!("warning: {w}");
            }
            Ok(())
        }
        SceneCommand::Preview { file, out } => preview_export(&file, &out),
    }
}

/// `posa scene preview`: the file's scene parts and people as read back, each person in a
/// colour of its own.
fn preview_export(file: &std::path::Path, out: &std::path::Path) -> anyhow::Result<()> {
    use posa::export::{MeshExport, read_exported};
    let read = read_exported(file).with_context(|| format!("reading {}", file.display()))?;
    let scene = Scene::import(file, &ImportOptions::default())
        .with_context(|| format!("importing the room of {}", file.display()))?;
    let people: Vec<MeshExport> = read
        .bodies()
        .enumerate()
        .map(|(i, n)| MeshExport {
            name: n.name.clone(),
            positions: n.positions.clone(),
            triangles: n.triangles.clone(),
            colors: None,
            base_color: posa::pose::variety::look(i),
            extras: None,
        })
        .collect();
    let skinned = read.bodies().filter(|n| n.skinned).count();
    println!(
        "{}: {} scene parts, {} people ({skinned} skinned)",
        file.display(),
        read.scene_parts().count(),
        people.len()
    );
    super::place::preview(&scene, &people, out)
}

/// Writes the demo room and, if asked, an overview picture coloured by the parts' base colours.
pub fn demo_room(out: &std::path::Path, preview: Option<&std::path::Path>) -> anyhow::Result<()> {
    let parts = posa::demo_room::demo_room();
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    posa::export::write_glb(out, &parts).with_context(|| format!("writing {}", out.display()))?;
    let tris: usize = parts.iter().map(|p| p.triangles.len()).sum();
    println!("wrote {} ({} parts, {} triangles)", out.display(), parts.len(), tris);
    if let Some(png) = preview {
        use posa::render::linear_to_srgb8;
        let mut v = Vec::new();
        let mut f = Vec::new();
        let mut c = Vec::new();
        for p in &parts {
            let base = v.len() as u32;
            v.extend_from_slice(&p.positions);
            f.extend(p.triangles.iter().map(|t| t.map(|i| i + base)));
            c.extend(std::iter::repeat_n(linear_to_srgb8(p.base_color), p.positions.len()));
        }
        use posa::render::{ViewDir, render_views_with};
        let img = render_views_with(&v, &f, Some(&c), &[ViewDir::Iso, ViewDir::Top], 700, true);
        img.save(png).with_context(|| format!("writing {}", png.display()))?;
        println!("wrote {}", png.display());
    }
    Ok(())
}

/// `posa features`: poses a body at a placement in a scene and writes its feature map as vertex
/// colours (contact: pink/blue; class: one colour per class) and optionally a picture.
pub fn features(
    scene_path: &std::path::Path,
    import: &ImportArgs,
    pose: &str,
    at: &[f32],
    voxel: f32,
    out: &std::path::Path,
    preview: Option<&std::path::Path>,
) -> anyhow::Result<()> {
    use posa::body::{Body, DefaultBody};
    use posa::bvh::TriangleBvh;
    use posa::export::{MeshExport, write_meshes};
    use posa::features::{class_color, contact_color, exact};
    use posa::sdf::SdfSettings;
    if at.len() != 4 || at.iter().any(|v| !v.is_finite()) {
        anyhow::bail!("--at takes four finite numbers: x,y,z,yaw (metres, radians), got {at:?}");
    }
    let s = Scene::import(scene_path, &import.options()?)
        .with_context(|| format!("importing {}", scene_path.display()))?;
    let bvh = TriangleBvh::build(&s.vertices, &s.triangles);
    // the same cached field `posa sdf` builds
    let (sdf, _) = posa::sdf::cache::build_cached(
        &s,
        &bvh,
        SdfSettings { voxel, ..Default::default() },
        &|_| true,
    )?;
    let body = DefaultBody::bundled()?;
    let pose = posa::pose::PoseLibrary::bundled()?.resolve(pose)?;
    let (params, posed) = posa::body::place_on_ground(
        &body,
        &pose.to_params(),
        glam::Vec3::new(at[0], at[1], at[2]),
        at[3],
    )?;
    let map = exact(&posed.vertices, &s, &bvh, &sdf);
    let mut touched: Vec<(u8, usize)> = Vec::new();
    for &c in map.class.iter().filter(|c| **c != 0) {
        match touched.iter_mut().find(|t| t.0 == c) {
            Some(t) => t.1 += 1,
            None => touched.push((c, 1)),
        }
    }
    touched.sort_by_key(|t| std::cmp::Reverse(t.1));
    let inside = map.distance.iter().filter(|d| **d < 0.0).count();
    println!(
        "{}: {} of {} vertices in contact, {} inside the scene",
        pose.name,
        map.contact_count(),
        posed.vertices.len(),
        inside
    );
    for (c, n) in &touched {
        println!("  {:16} {n} vertices", CLASSES[*c as usize]);
    }
    let shift = glam::Vec3::X * 1.0;
    let contact: Vec<[u8; 3]> = map.contact.iter().map(|c| contact_color(*c)).collect();
    let class: Vec<[u8; 3]> = map.class.iter().map(|c| class_color(*c)).collect();
    let extras = serde_json::json!({ "posa": { "pose": pose.name, "params": params } });
    let meshes = [
        MeshExport {
            name: format!("{}_contact", pose.name),
            positions: posed.vertices.clone(),
            triangles: body.faces().to_vec(),
            colors: Some(contact.clone()),
            base_color: [1.0; 4],
            extras: Some(extras.clone()),
        },
        MeshExport {
            name: format!("{}_class", pose.name),
            positions: posed.vertices.iter().map(|v| *v + shift).collect(),
            triangles: body.faces().to_vec(),
            colors: Some(class.clone()),
            base_color: [1.0; 4],
            extras: Some(extras),
        },
    ];
    write_meshes(out, &meshes).with_context(|| format!("writing {}", out.display()))?;
    println!("wrote {} (contact colours, and class colours 1 m to the +X side)", out.display());
    if let Some(png) = preview {
        use posa::render::{ViewDir, render_views};
        let views = [ViewDir::Front, ViewDir::Left, ViewDir::Top];
        let a = render_views(&posed.vertices, body.faces(), Some(&contact), &views, 360);
        let b = render_views(&posed.vertices, body.faces(), Some(&class), &views, 360);
        let mut img = image::RgbImage::new(a.width(), a.height() * 2);
        image::imageops::replace(&mut img, &a, 0, 0);
        image::imageops::replace(&mut img, &b, 0, a.height() as i64);
        img.save(png).with_context(|| format!("writing {}", png.display()))?;
        println!("wrote {}", png.display());
    }
    Ok(())
}
