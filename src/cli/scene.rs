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
    /// The file's up axis.
    #[arg(long, value_enum, default_value = "y")]
    up: Up,
    /// Multiplies coordinates into metres (0.01 for centimetres).
    #[arg(long, default_value_t = 1.0)]
    scale: f32,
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
            up: match self.up {
                Up::Y => UpAxis::Y,
                Up::Z => UpAxis::Z,
            },
            scale: self.scale,
            labels,
            ..Default::default()
        })
    }
}

/// `posa sdf`: builds a scene's signed distance field with a progress bar and reports it.
pub fn sdf(scene: &std::path::Path, import: &ImportArgs, voxel: f32) -> anyhow::Result<()> {
    use posa::bvh::TriangleBvh;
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
    let settings = SdfSettings { voxel, ..Default::default() };
    let field = Sdf::build(&s, &bvh, settings, &|f| {
        bar.set_position((f * 1000.0) as u64);
        true
    })
    .with_context(|| format!("building the SDF of {}", scene.display()))?;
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
    println!(
        "time:     {secs:.2} s ({:.2} s per million points)",
        secs / (field.len() as f64 / 1e6)
    );
    println!("inside:   {:.1}% of the points", field.inside_fraction() * 100.0);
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
            println!("parts:     {}", s.parts.len());
            let counts = s.part_triangle_counts();
            for (p, n) in s.parts.iter().zip(counts) {
                let why = match &p.label_source {
                    LabelSource::Name { name, synonym } => format!("from `{name}` (\"{synonym}\")"),
                    LabelSource::Override => "set by hand".into(),
                    LabelSource::Unlabeled => "no name matched".into(),
                };
                println!("  {:32} {:>8} tris  {:16} {}", p.name, n, CLASSES[p.label as usize], why);
            }
            for w in &s.warnings {
                eprintln!("warning: {w}");
            }
            Ok(())
        }
    }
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
        let mut v = Vec::new();
        let mut f = Vec::new();
        let mut c = Vec::new();
        for p in &parts {
            let base = v.len() as u32;
            v.extend_from_slice(&p.positions);
            f.extend(p.triangles.iter().map(|t| t.map(|i| i + base)));
            let srgb = p.base_color.map(|x| (x.clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0) as u8);
            c.extend(std::iter::repeat_n([srgb[0], srgb[1], srgb[2]], p.positions.len()));
        }
        use posa::render::{ViewDir, render_views_with};
        let img = render_views_with(&v, &f, Some(&c), &[ViewDir::Iso, ViewDir::Top], 700, true);
        img.save(png).with_context(|| format!("writing {}", png.display()))?;
        println!("wrote {}", png.display());
    }
    Ok(())
}
