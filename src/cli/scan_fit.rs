//! `posa fit-scan` and `posa fit-scan-eval`: a body proxy fitted to a clothed scan
//! (`posa::fit::scan`), and the table of the synthetic clothed set.

use super::scene::ImportArgs;
use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use posa::body::{Body, DefaultBody, SmplxBody};
use posa::fit::scan_eval::{Garment, ScanCaseResult, dressed_set, score_case};
use posa::fit::{PosePrior, ScanFit, ScanFitSettings, ScanFitter};
use posa::scene::Scene;
use serde_json::json;
use std::path::{Path, PathBuf};

/// `posa fit-scan`.
#[derive(Debug, Args)]
pub struct FitScanArgs {
    /// The clothed scan (.obj, .gltf, .glb or .ply; every part is merged).
    pub scan: PathBuf,
    /// Where to write the proxy's parameters (JSON: the body parameters, which `posa place
    /// --pose`, `posa populate --poses` and the editor's "Add body from parameters..." read,
    /// with the fit's figures beside them).
    #[arg(long)]
    pub out: PathBuf,
    /// Fit your own SMPL-X model file instead of the default body.
    #[arg(long)]
    pub smplx: Option<PathBuf>,
    /// Seeds the points sampled on the scan.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Starts solved after the rigid search of every library pose at 8 headings (more: slower,
    /// and less often caught in the wrong pose).
    #[arg(long, default_value_t = ScanFitSettings::default().starts)]
    pub starts: usize,
    #[command(flatten)]
    pub import: ImportArgs,
}

/// The body of `--smplx`, or the default body.
fn body_of(smplx: Option<&Path>) -> anyhow::Result<Box<dyn Body>> {
    Ok(match smplx {
        Some(p) => {
            Box::new(SmplxBody::load(p).with_context(|| format!("loading SMPL-X {}", p.display()))?)
        }
        None => Box::new(DefaultBody::bundled()?),
    })
}

fn bar(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {elapsed}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

/// Fits the proxy to a scan file read with `import`, with a progress bar.
pub fn fit_scan_file(
    body: &dyn Body,
    prior: &PosePrior,
    path: &Path,
    import: &posa::scene::ImportOptions,
    settings: &ScanFitSettings,
) -> anyhow::Result<ScanFit> {
    let mesh =
        Scene::import(path, import).with_context(|| format!("the scan {}", path.display()))?;
    for w in &mesh.warnings {
        eprintln!("warning: {w}");
    }
    let fitter = ScanFitter::new(body, prior, settings.body_points)?;
    let pb = bar(100, &format!("fitting {}", path.display()));
    let fit = fitter.fit(path, &mesh.vertices, &mesh.triangles, settings, &mut |f| {
        pb.set_position((f * 100.0) as u64)
    });
    pb.finish_and_clear();
    Ok(fit?)
}

/// `posa fit-scan`.
pub fn fit_scan(args: &FitScanArgs) -> anyhow::Result<()> {
    let body = body_of(args.smplx.as_deref())?;
    let prior = PosePrior::bundled()?;
    let settings = ScanFitSettings { seed: args.seed, starts: args.starts, ..Default::default() };
    let fit = fit_scan_file(body.as_ref(), &prior, &args.scan, &args.import.options()?, &settings)?;
    let mut doc = serde_json::to_value(&fit.params)?;
    doc["fit"] = json!({
        "scan": args.scan,
        "median_scan_to_body_m": fit.error.median_scan_to_body,
        "start": fit.start,
        "mean_scan_to_body_m": fit.error.mean_scan_to_body,
        "outside_share": fit.error.outside_share,
        "energy": fit.energy,
        "seconds": fit.seconds,
    });
    posa::atomic::write_atomic(&args.out, serde_json::to_string_pretty(&doc)?.as_bytes())
        .with_context(|| format!("writing {}", args.out.display()))?;
    println!(
        "{}: fitted from {} in {:.1} s: the scan is {:.1} mm from the body on average, {:.1}% \
         of the body is outside the scan; wrote {}",
        args.scan.display(),
        fit.start,
        fit.seconds,
        fit.error.mean_scan_to_body * 1000.0,
        fit.error.outside_share * 100.0,
        args.out.display()
    );
    Ok(())
}

/// `posa fit-scan-eval`.
#[derive(Debug, Args)]
pub struct FitScanEvalArgs {
    /// Dressed bodies in the set (the garments cycle: fitted, jacket, skirt, hood).
    #[arg(long, default_value_t = 24)]
    pub count: usize,
    /// Seeds the set (poses, shapes, headings, ripples) and the fits' samples.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also write every case's figures and the summary here (JSON).
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Write a picture of each case here (`case_N.png`: the scan, then the fitted body in
    /// orange over the true one in blue; front, left and top).
    #[arg(long)]
    pub previews: Option<PathBuf>,
    /// Write each case's scan here (`case_N.glb`), to fit or place with other commands.
    #[arg(long)]
    pub scans: Option<PathBuf>,
    /// Starts solved per fit (as `fit-scan --starts`).
    #[arg(long, default_value_t = ScanFitSettings::default().starts)]
    pub starts: usize,
}

fn median(mut v: Vec<f32>) -> f32 {
    posa::math::quantile(&mut v, 0.5).unwrap_or(f32::NAN)
}

fn mean(v: &[f32]) -> f32 {
    if v.is_empty() { f32::NAN } else { v.iter().sum::<f32>() / v.len() as f32 }
}

/// A picture of a fitted case: the scan (grey), then the fitted body (orange) drawn over the
/// true one (blue), from the front, the left and the top.
fn preview_case(
    body: &dyn Body,
    case: &posa::fit::scan_eval::DressedCase,
    fit: &ScanFit,
    png: &Path,
) -> anyhow::Result<()> {
    use posa::render::{ViewDir, render_views};
    let views = [ViewDir::Front, ViewDir::Left, ViewDir::Top];
    let scan = render_views(&case.vertices, &case.triangles, None, &views, 256);
    let truth = body.pose(&case.truth)?.vertices;
    let fitted = body.pose(&fit.params)?.vertices;
    let n = truth.len() as u32;
    let vertices: Vec<glam::Vec3> = truth.iter().chain(&fitted).copied().collect();
    let faces: Vec<[u32; 3]> =
        body.faces().iter().copied().chain(body.faces().iter().map(|f| f.map(|i| i + n))).collect();
    let colors: Vec<[u8; 3]> = (0..vertices.len())
        .map(|i| if (i as u32) < n { [70, 120, 220] } else { [240, 150, 60] })
        .collect();
    let bodies = render_views(&vertices, &faces, Some(&colors), &views, 256);
    let mut img = image::RgbImage::new(scan.width(), scan.height() * 2);
    image::imageops::replace(&mut img, &scan, 0, 0);
    image::imageops::replace(&mut img, &bodies, 0, i64::from(scan.height()));
    if let Some(dir) = png.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    img.save(png).with_context(|| format!("writing {}", png.display()))?;
    Ok(())
}

/// `posa fit-scan-eval`.
pub fn fit_scan_eval(args: &FitScanEvalArgs) -> anyhow::Result<()> {
    if args.count == 0 {
        anyhow::bail!("--count must be at least 1");
    }
    let body = DefaultBody::bundled()?;
    let prior = PosePrior::bundled()?;
    let settings = ScanFitSettings { seed: args.seed, starts: args.starts, ..Default::default() };
    let fitter = ScanFitter::new(&body, &prior, settings.body_points)?;
    let cases = dressed_set(&body, args.count, args.seed)?;
    if let Some(dir) = &args.scans {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        for (i, c) in cases.iter().enumerate() {
            let mesh = posa::meshes::MeshExport {
                name: format!("{}_{}", c.variant, c.garment.name()),
                positions: c.vertices.clone(),
                triangles: c.triangles.clone(),
                colors: None,
                base_color: [0.75, 0.72, 0.68, 1.0],
                extras: Some(json!({ "truth": c.truth })),
            };
            let out = dir.join(format!("case_{i}.glb"));
            posa::export::write_populated(
                &out,
                &posa::export::Populated {
                    scene: None,
                    bodies: &[mesh],
                    body_textures: &[],
                    body_skins: &[],
                },
            )?;
        }
    }
    let pb = bar(cases.len() as u64, "fitting the dressed set");
    let mut results: Vec<ScanCaseResult> = Vec::with_capacity(cases.len());
    let mut refused = Vec::new();
    for case in &cases {
        match score_case(&fitter, &body, case, &settings) {
            Ok((fit, r)) => {
                if let Some(dir) = &args.previews {
                    let png = dir.join(format!("case_{}.png", results.len() + refused.len()));
                    preview_case(&body, case, &fit, &png)?;
                }
                results.push(r)
            }
            Err(e) => refused.push(e.to_string()),
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    let rows = |label: &str, rs: &[&ScanCaseResult]| -> String {
        let col = |f: fn(&ScanCaseResult) -> f32| rs.iter().map(|r| f(r)).collect::<Vec<f32>>();
        let pelvis = col(|r| r.pelvis_mm);
        let mpjpe = col(|r| r.mpjpe_mm);
        format!(
            "| {label} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1}% | {:.1} |",
            rs.len(),
            median(pelvis.clone()),
            mean(&pelvis),
            median(mpjpe.clone()),
            mean(&mpjpe),
            median(col(|r| r.aligned_mpjpe_mm)),
            median(col(|r| r.scan_to_body_mm)),
            100.0 * median(col(|r| r.outside_share)),
            median(col(|r| r.seconds)),
        )
    };
    println!(
        "{} dressed bodies (seed {}), {} fitted, {} refused",
        cases.len(),
        args.seed,
        results.len(),
        refused.len()
    );
    println!(
        "| garment | cases | pelvis median (mm) | pelvis mean (mm) | MPJPE median (mm) | MPJPE \
         mean (mm) | pelvis-aligned MPJPE median (mm) | scan to body median (mm) | body outside \
         median | s per fit median |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for g in Garment::ALL {
        let rs: Vec<&ScanCaseResult> = results.iter().filter(|r| r.garment == g).collect();
        if !rs.is_empty() {
            println!("{}", rows(g.name(), &rs));
        }
    }
    let all: Vec<&ScanCaseResult> = results.iter().collect();
    println!("{}", rows("all", &all));
    for r in &refused {
        println!("refused: {r}");
    }
    if let Some(path) = &args.report {
        let doc = json!({ "seed": args.seed, "cases": results, "refused": refused });
        posa::atomic::write_atomic(path, serde_json::to_string_pretty(&doc)?.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
