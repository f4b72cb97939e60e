//! `posa place`, `posa populate` and `posa eval`: placement from the command line, with a
//! progress bar, a glTF export of the populated scene and a JSON report.

use super::scene::ImportArgs;
use anyhow::Context;
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use posa::body::{Body, DefaultBody, SmplxBody};
use posa::bvh::TriangleBvh;
use posa::export::{BodySkin, MeshExport, Populated, scene_part_meshes, write_populated};
use posa::features::contact_probability_color;
use posa::model::PosaModel;
use posa::place::Category;
use posa::place::UseScore;
use posa::place::fill::fill;
use posa::place::metrics::{Plausibility, diversity};
use posa::place::obstacle::MeshVolume;
use posa::place::{
    Dof, Method, Outcome, Placed, Placer, PopulateSettings, RefineSettings, Request, Scan, World,
    place_one, populate, refine_one,
};
use posa::pose::PoseLibrary;
use posa::pose::variety::{Variety, look, vary};
use posa::scene::Scene;
use posa::sdf::Sdf;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options every placement command shares.
#[derive(Debug, Args)]
pub struct PlaceCommon {
    /// SDF grid spacing (metres); the field is cached beside the scene.
    #[arg(long, default_value_t = 0.02)]
    voxel: f32,
    /// The seed of the feature-map sampling.
    #[arg(long, default_value_t = 0)]
    pub(super) seed: u64,
    /// The optimiser.
    #[arg(long, value_enum, default_value = "lm")]
    method: MethodArg,
    /// Optimise the full global orientation instead of the yaw only.
    #[arg(long)]
    full_orientation: bool,
    /// Also refine the body pose, held near the given pose by the regulariser (paper Eq. 10,
    /// λ_reg = 100). Not with --scan: a scan's pose is fixed.
    #[arg(long, conflicts_with = "scan")]
    optimise_pose: bool,
    /// A clothed scan (any mesh; repeatable). Without --poses (--pose), a body proxy is
    /// fitted to each scan (as `posa fit-scan`) and placed as the pose the scan has; with one
    /// pose given, that pose is the scan's proxy. The scan moves with its proxy and is what
    /// the export holds. Read with the same --up/--scale options.
    #[arg(long)]
    scan: Vec<PathBuf>,
    /// Place your own SMPL-X body model (SMPLX_NEUTRAL.npz, MALE or FEMALE) instead of the
    /// default body: the shipped model runs on it through a vertex correspondence with the
    /// default body (`posa::model::retarget`), and --betas are its shape coefficients.
    #[arg(long, conflicts_with = "scan")]
    smplx: Option<PathBuf>,
    /// The bodies' shape: coefficients in standard deviations (the proxy's shape with --scan).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub(super) betas: Vec<f32>,
    /// The scan's offset from the proxy given with --poses (--pose), posed at the origin
    /// (metres); a fitted proxy needs none.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, default_value = "0,0,0")]
    scan_offset: Vec<f32>,
    /// Which surfaces bodies rest on: `suited` (seats for sitters, beds and sofas for liers,
    /// the floor for the rest; anywhere when the room has none), `floor` (every pose on the
    /// open floor), or `anywhere` (wherever the energy is lowest).
    #[arg(long, value_enum, default_value = "suited")]
    support: SupportArg,
    #[command(flatten)]
    import: ImportArgs,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum SupportArg {
    /// The surfaces that suit the pose.
    Suited,
    /// The open floor.
    Floor,
    /// Anywhere.
    Anywhere,
}

impl PlaceCommon {
    /// The body to place (the default body, or the SMPL-X body of --smplx) and the model run
    /// on it.
    pub(super) fn body_and_model(&self) -> anyhow::Result<(Box<dyn Body>, PosaModel)> {
        let default = DefaultBody::bundled()?;
        let model = PosaModel::bundled()?;
        let Some(path) = &self.smplx else {
            return Ok((Box::new(default), model));
        };
        let smplx =
            SmplxBody::load(path).with_context(|| format!("loading SMPL-X {}", path.display()))?;
        let start = Instant::now();
        let model = model
            .retargeted(&default, &smplx)
            .with_context(|| format!("running the model on {}", path.display()))?;
        if let Some(c) = model.correspondence() {
            println!(
                "{}: {} vertices, paired with the default body's in the T-pose in {:.0} ms \
                 (surface gap mean {:.1} mm, largest {:.1} mm)",
                path.display(),
                c.target_vertices(),
                start.elapsed().as_secs_f64() * 1e3,
                c.mean_gap * 1e3,
                c.max_gap * 1e3
            );
        }
        Ok((Box::new(smplx), model))
    }
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum MethodArg {
    /// Levenberg-Marquardt (analytic Jacobian).
    Lm,
    /// L-BFGS (the reference's).
    Lbfgs,
    /// Adam.
    Adam,
}

impl PlaceCommon {
    fn refine(&self) -> RefineSettings {
        RefineSettings {
            method: match self.method {
                MethodArg::Lm => Method::LevenbergMarquardt,
                MethodArg::Lbfgs => Method::Lbfgs,
                MethodArg::Adam => Method::Adam,
            },
            dof: if self.full_orientation { Dof::TranslationRotation } else { Dof::TranslationYaw },
            ..Default::default()
        }
    }

    /// The scans of --scan, each with its proxy: the one pose given (`poses`), or a proxy
    /// fitted to each scan (no pose given).
    fn bound_scans(
        &self,
        poses: &[Request],
        body: &dyn Body,
    ) -> anyhow::Result<Vec<(Request, Scan)>> {
        if self.scan.is_empty() {
            return Ok(Vec::new());
        }
        if self.scan_offset.len() != 3 || self.scan_offset.iter().any(|v| !v.is_finite()) {
            anyhow::bail!("--scan-offset takes three numbers x,y,z, got {:?}", self.scan_offset);
        }
        let offset = glam::Vec3::from_slice(&self.scan_offset);
        let import = self.import.options()?;
        if !poses.is_empty() {
            if poses.len() != 1 || self.scan.len() != 1 {
                anyhow::bail!(
                    "a pose given with --scan is that scan's proxy: give one scan and one pose \
                     ({} scans, {} poses given), or no pose to fit a proxy to each scan",
                    self.scan.len(),
                    poses.len()
                );
            }
            return Ok(vec![(poses[0].clone(), Scan::load(&self.scan[0], &import, offset)?)]);
        }
        if offset != glam::Vec3::ZERO {
            anyhow::bail!(
                "--scan-offset places a scan on a proxy given with --poses; a fitted proxy needs none"
            );
        }
        if !self.betas.is_empty() {
            anyhow::bail!(
                "--betas sets the shape of given poses; a scan's proxy takes its shape from the fit"
            );
        }
        let prior = posa::fit::PosePrior::bundled()?;
        let settings = posa::fit::ScanFitSettings { seed: self.seed, ..Default::default() };
        let fitter = posa::fit::ScanFitter::new(body, &prior, settings.body_points)?;
        let mut out = Vec::with_capacity(self.scan.len());
        for path in &self.scan {
            let scan = Scan::load(path, &import, glam::Vec3::ZERO)?;
            let bar = ProgressBar::new(100);
            bar.set_style(
                ProgressStyle::with_template("fitting {msg} {bar:30} {elapsed}")
                    .expect("a valid template"),
            );
            bar.set_message(scan.name.clone());
            let fit = fitter.fit(path, &scan.vertices, &scan.triangles, &settings, &mut |f| {
                bar.set_position((f * 100.0) as u64)
            })?;
            bar.finish_and_clear();
            println!(
                "{}: proxy fitted from {} in {:.1} s ({:.1} mm from scan to body on average, \
                 {:.1}% of the body outside the scan)",
                path.display(),
                fit.start,
                fit.seconds,
                fit.error.mean_scan_to_body * 1000.0,
                fit.error.outside_share * 100.0
            );
            out.push((Request { name: scan.name.clone(), params: fit.params }, scan));
        }
        Ok(out)
    }

    pub(super) fn settings(&self) -> PopulateSettings {
        let mut s = PopulateSettings { seed: self.seed, ..Default::default() };
        if self.optimise_pose {
            s.pose = Some(posa::place::PoseSettings::default());
        }
        s.search.refine = self.refine();
        s.search.support = match self.support {
            SupportArg::Suited => posa::place::Support::Suited,
            SupportArg::Floor => posa::place::Support::Floor,
            SupportArg::Anywhere => posa::place::Support::Anywhere,
        };
        s
    }
}

/// `posa place`.
#[derive(Debug, Args)]
pub struct PlaceArgs {
    /// An .obj, .gltf, .glb or .ply scene.
    scene: PathBuf,
    /// A pose from the library, a pose file, or a body parameter file (.npz of an SMPL-X fit,
    /// or the `params` JSON an export keeps). Not needed with --scan: the scan's proxy is
    /// fitted to it.
    #[arg(long, required_unless_present = "scan")]
    pose: Option<String>,
    /// The rough placement: the pelvis above x, z, the lowest point at height y, the yaw about
    /// +Y (radians).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    at: Vec<f32>,
    /// First rest one of the body's contact regions (feet, buttocks, back) on a surface below
    /// it, as the editor does with a body put down by hand: a sitter given standing on a seat
    /// sits down on it.
    #[arg(long)]
    settle: bool,
    /// Where to write the scene with the body (.glb or .gltf).
    #[arg(long)]
    out: PathBuf,
    /// Also write a JSON report.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Write each body as a skinned mesh: a skeleton with the placed pose as its joints'
    /// rotations, inverse bind matrices and skin weights, so that Blender imports a rigged
    /// person that can be posed again (clothed scans stay plain meshes).
    #[arg(long)]
    skinned: bool,
    #[command(flatten)]
    common: PlaceCommon,
}

/// `posa populate`.
#[derive(Debug, Args)]
pub struct PopulateArgs {
    /// An .obj, .gltf, .glb or .ply scene.
    scene: PathBuf,
    /// Poses from the library, pose files or body parameter files (.npz of an SMPL-X fit, or
    /// the `params` JSON an export keeps), comma-separated (`all`: the whole library). Not
    /// needed with --scan: each scan's proxy is fitted to it.
    #[arg(long, value_delimiter = ',', required_unless_present_any = ["scan", "on"])]
    poses: Vec<String>,
    /// Bodies per pose.
    #[arg(long, default_value_t = 1)]
    count: usize,
    /// Feature maps sampled per body (the best placement over them wins).
    #[arg(long, default_value_t = 1)]
    maps: usize,
    /// Where to write the populated scene (.glb or .gltf).
    #[arg(long)]
    out: PathBuf,
    /// Also write a JSON report.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Also write a picture of the populated room (overview and top view).
    #[arg(long)]
    preview: Option<PathBuf>,
    /// Write each body as a skinned mesh: a skeleton with the placed pose as its joints'
    /// rotations, inverse bind matrices and skin weights, so that Blender imports a rigged
    /// person that can be posed again (clothed scans stay plain meshes).
    #[arg(long)]
    skinned: bool,
    /// Vary the people, seeded by --seed (comma-separated): `shape` (adult heights 1.5-1.95 m),
    /// `pose` (mirror images and small turns of each joint), `look` (a colour per person
    /// instead of the contact colours).
    #[arg(long, value_delimiter = ',', value_enum)]
    vary: Vec<VaryArg>,
    /// Fill seats and beds by class or part name instead, one person per place
    /// (comma-separated `NAME`, `NAME:N` or `NAME:all`, e.g. `sofa:3,bed:1,chair:all`): sitters
    /// on seats, liers on beds, from --poses (default: the designed sitting and lying poses).
    #[arg(long, value_delimiter = ',', conflicts_with_all = ["count", "scan"])]
    on: Vec<String>,
    #[command(flatten)]
    common: PlaceCommon,
}

/// What `--vary` varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum VaryArg {
    /// Body shape, with adult statistics.
    Shape,
    /// Pose: mirror images and small turns.
    Pose,
    /// A colour per person.
    Look,
}

/// `posa eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// An .obj, .gltf, .glb or .ply scene.
    scene: PathBuf,
    /// Poses, comma-separated (`all`: the whole library).
    #[arg(long, value_delimiter = ',', default_value = "all")]
    poses: Vec<String>,
    /// Independent placements per pose (each in the empty scene, its own seed).
    #[arg(long, default_value_t = 20)]
    samples: usize,
    /// k of the diversity k-means.
    #[arg(long, default_value_t = 20)]
    clusters: usize,
    /// Also populate the scene with one body per pose and count overlaps between them.
    #[arg(long)]
    population: bool,
    /// Also write a JSON report.
    #[arg(long)]
    report: Option<PathBuf>,
    #[command(flatten)]
    common: PlaceCommon,
}

/// The loaded scene with its fields.
pub(super) struct Loaded {
    pub(super) scene: Scene,
    bvh: TriangleBvh,
    sdf: Sdf,
}

impl Loaded {
    pub(super) fn world(&self) -> World<'_> {
        World { scene: &self.scene, bvh: &self.bvh, sdf: &self.sdf }
    }
}

pub(super) fn load(path: &Path, common: &PlaceCommon) -> anyhow::Result<Loaded> {
    let scene = Scene::import(path, &common.import.options()?)
        .with_context(|| format!("importing {}", path.display()))?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let sdf = super::scene::cached_sdf(&scene, &bvh, common.voxel)
        .with_context(|| format!("the distance field of {}", path.display()))?;
    Ok(Loaded { scene, bvh, sdf })
}

/// The requests for `--poses`: library names, pose files, or body parameter files (an SMPL-X
/// fit's `.npz`, or the `params` JSON an export keeps; see `posa::body::params_file`).
/// `--betas`, when given, sets every body's shape.
pub(super) fn resolve_poses(names: &[String], betas: &[f32]) -> anyhow::Result<Vec<Request>> {
    let lib = PoseLibrary::bundled()?;
    let shaped = |mut params: posa::body::BodyParams| {
        if !betas.is_empty() {
            params.betas = betas.to_vec();
        }
        params
    };
    if names.iter().any(|n| n == "all") {
        return Ok(lib
            .poses()
            .iter()
            .map(|p| Request { name: p.name.clone(), params: shaped(p.to_params()) })
            .collect());
    }
    names.iter().map(|n| resolve_one(&lib, n.trim(), &shaped)).collect()
}

fn resolve_one(
    lib: &PoseLibrary,
    name: &str,
    shaped: &dyn Fn(posa::body::BodyParams) -> posa::body::BodyParams,
) -> anyhow::Result<Request> {
    use posa::body::params_file::read_params;
    let path = Path::new(name);
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let stem = || path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    if ext.as_deref() == Some("npz") {
        return Ok(Request { name: stem(), params: shaped(read_params(path)?) });
    }
    match lib.resolve(name) {
        Ok(p) => Ok(Request { name: p.name.clone(), params: shaped(p.to_params()) }),
        Err(pose_err) if ext.as_deref() == Some("json") && path.exists() => match read_params(path)
        {
            Ok(params) => Ok(Request { name: stem(), params: shaped(params) }),
            Err(e) => anyhow::bail!("{pose_err}; nor is it a body parameter file: {e}"),
        },
        Err(e) => Err(e.into()),
    }
}

/// A placed body as an export node: contact colours and its parameters in `extras`; with a
/// scan, the scan moved with its proxy instead.
pub(super) fn body_mesh(
    body: &dyn Body,
    p: &Placed,
    index: usize,
    scan: Option<&Scan>,
) -> MeshExport {
    if let Some(scan) = scan {
        let mut extras = body_json(body, p);
        extras["scan"] = json!(scan.path);
        // the scan in its own colours (its texture goes beside it: `scan_texture`)
        return scan.export(
            p,
            format!("{}_{}_{index}", scan.name, p.name),
            json!({ "posa": extras }),
        );
    }
    MeshExport {
        name: format!("{}_{index}", p.name),
        positions: p.vertices.clone(),
        triangles: body.faces().to_vec(),
        colors: Some(p.contact_probability.iter().map(|&c| contact_probability_color(c)).collect()),
        base_color: [1.0, 1.0, 1.0, 1.0],
        extras: Some(json!({ "posa": body_json(body, p) })),
    }
}

/// The skin of each placed body where `skinned` asks for one (a clothed scan is written as it
/// was scanned, unskinned, and says so).
pub(super) fn skins(
    body: &dyn Body,
    placed: &[(&Placed, Option<&Scan>)],
    skinned: bool,
) -> anyhow::Result<Vec<Option<BodySkin>>> {
    if !skinned {
        return Ok(Vec::new());
    }
    if placed.iter().any(|(_, scan)| scan.is_some()) {
        eprintln!("warning: --skinned: clothed scans are written as plain meshes");
    }
    placed
        .iter()
        .map(|(p, scan)| match scan {
            Some(_) => Ok(None),
            None => BodySkin::of(body, &p.params)
                .map(Some)
                .with_context(|| format!("skinning `{}`", p.name)),
        })
        .collect()
}

/// A clothed scan's texture as an export writes it (none for a body or an untextured scan).
fn scan_texture(scan: Option<&Scan>) -> Option<posa::export::PartTexture> {
    let scan = scan?;
    Some(posa::export::PartTexture { uvs: scan.uvs.clone(), texture: scan.texture.clone()? })
}

fn body_json(body: &dyn Body, p: &Placed) -> serde_json::Value {
    let mut v = posa::place::body_extras(body, &p.name, &p.params, Some(&p.terms), Some(&p.check));
    v["use"] = json!(p.verdict);
    v
}

pub(super) fn report_entry(body: &dyn Body, o: &Outcome) -> serde_json::Value {
    match o {
        Outcome::Placed(p) => {
            let mut v = body_json(body, p);
            v["placed"] = json!(true);
            v["touches"] = json!(p.touches);
            v["candidates"] = json!(p.candidates);
            v["map_seed"] = json!(p.map_seed);
            v["evaluations"] = json!(p.evaluations);
            v["timing_ms"] = json!(p.timing);
            v["alternatives"] = json!(
                p.alternatives
                    .iter()
                    .map(|(params, e)| json!({"params": params, "energy": e}))
                    .collect::<Vec<_>>()
            );
            v
        }
        Outcome::Unplaced { name, reason } => {
            json!({"pose": name, "placed": false, "reason": reason.to_string(), "refusal": reason})
        }
    }
}

pub(super) fn write_report(path: &Path, value: &serde_json::Value) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    posa::atomic::write_atomic(path, text.as_bytes())
        .with_context(|| format!("writing the report {}", path.display()))?;
    println!("report: {}", path.display());
    Ok(())
}

fn print_outcome(o: &Outcome) {
    match o {
        Outcome::Placed(p) => {
            let touches: Vec<String> =
                p.touches.iter().take(3).map(|(c, n)| format!("{c} ({n})")).collect();
            println!(
                "{:20} at ({:.2}, {:.2}, {:.2}) yaw {:4.0}°  energy {:.4}  non-collision {:.3}  \
                 contact {}  touches {}  {}: {}  {:.0} ms",
                p.name,
                p.params.transl.x,
                p.params.transl.y,
                p.params.transl.z,
                p.rigid.yaw().to_degrees() + 0.0, // no "-0"
                p.terms.total(),
                p.check.non_collision,
                p.check.contact,
                touches.join(", "),
                if p.verdict.plausible { "use" } else { "implausible use" },
                p.verdict.reason,
                p.timing.total_ms
            );
        }
        Outcome::Unplaced { name, reason } => println!("{name:20} not placed: {reason}"),
    }
}

/// `posa place`: refines one rough placement.
pub fn place(args: &PlaceArgs) -> anyhow::Result<()> {
    if args.at.len() != 4 || args.at.iter().any(|v| !v.is_finite()) {
        anyhow::bail!(
            "--at takes four finite numbers: x,y,z,yaw (metres, radians), got {:?}",
            args.at
        );
    }
    if args.common.scan.len() > 1 {
        anyhow::bail!(
            "`posa place` places one body: give one --scan (`posa populate` takes several)"
        );
    }
    let loaded = load(&args.scene, &args.common)?;
    let (body, model) = args.common.body_and_model()?;
    let body: &dyn Body = &*body;
    let given = match &args.pose {
        Some(p) => resolve_poses(std::slice::from_ref(p), &args.common.betas)?,
        None => Vec::new(),
    };
    let mut bound = args.common.bound_scans(&given, body)?;
    let (request, mut scan) = match bound.pop() {
        Some((r, s)) => (r, Some(s)),
        None => (given.into_iter().next().context("--pose or --scan is needed")?, None),
    };
    let (params, _) = posa::body::place_on_ground(
        body,
        &request.params,
        glam::Vec3::new(args.at[0], args.at[1], args.at[2]),
        args.at[3],
    )?;
    if let Some(scan) = scan.as_mut() {
        // the scan follows its proxy to the rough placement
        scan.follow(body, &request.params, &params)?;
    }
    let request = Request { name: request.name, params };
    let mut steps = 0usize;
    let placed = refine_one(
        &Placer { world: loaded.world(), body, model: &model, settings: &args.common.settings() },
        &request,
        &[],
        &posa::place::NearSettings {
            refine: args.common.refine(),
            settle: args.settle,
            ..Default::default()
        },
        &mut |_| {
            steps += 1;
            true
        },
    )?;
    let outcome = Outcome::Placed(Box::new(placed));
    print_outcome(&outcome);
    let Outcome::Placed(p) = &outcome else { unreachable!() };
    println!("{steps} steps, {} energy evaluations", p.evaluations);
    let bodies = [body_mesh(body, p, 0, scan.as_ref())];
    let body_textures = [scan_texture(scan.as_ref())];
    let body_skins = skins(body, &[(p, scan.as_ref())], args.skinned)?;
    write_populated(
        &args.out,
        &Populated {
            scene: Some(&loaded.scene),
            bodies: &bodies,
            body_textures: &body_textures,
            body_skins: &body_skins,
        },
    )?;
    println!("wrote {}", args.out.display());
    if let Some(r) = &args.report {
        write_report(
            r,
            &json!({"scene": args.scene, "seed": args.common.seed, "bodies": [report_entry(body, &outcome)]}),
        )?;
    }
    Ok(())
}

/// `posa populate`.
pub fn populate_cmd(args: &PopulateArgs) -> anyhow::Result<()> {
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("populate {bar:40} {pos:>3}/{len} {msg} {elapsed}")
            .expect("a valid template"),
    );
    let report = populate_scene(args, &bar, true)?;
    if let Some(r) = &args.report {
        write_report(r, &report)?;
    }
    Ok(())
}

/// What `posa populate` does but the report: places the people, writes `args.out` (and the
/// preview if asked) and returns the report. `bar` shows the progress (in hundredths of a
/// person); `verbose` prints each person's outcome.
pub(super) fn populate_scene(
    args: &PopulateArgs,
    bar: &ProgressBar,
    verbose: bool,
) -> anyhow::Result<serde_json::Value> {
    if args.count == 0 || args.count > 1000 {
        anyhow::bail!("--count must be 1..=1000, got {}", args.count);
    }
    if args.maps == 0 || args.maps > 64 {
        anyhow::bail!("--maps must be 1..=64, got {}", args.maps);
    }
    let targets = args
        .on
        .iter()
        .map(|t| posa::place::fill::Target::parse(t))
        .collect::<Result<Vec<_>, _>>()?;
    let poses = if !args.poses.is_empty() {
        resolve_poses(&args.poses, &args.common.betas)?
    } else if !targets.is_empty() {
        let default: Vec<String> =
            ["sit_upright", "sit_relaxed", "sit_reclined", "lie_back", "lie_side"]
                .map(String::from)
                .to_vec();
        resolve_poses(&default, &args.common.betas)?
    } else {
        Vec::new()
    };
    let loaded = load(&args.scene, &args.common)?;
    let (body, model) = args.common.body_and_model()?;
    let body: &dyn Body = &*body;
    let bound = args.common.bound_scans(&poses, body)?;
    // each request with the scan bound to it, if any
    let kinds: Vec<(Request, Option<&Scan>)> = if bound.is_empty() {
        poses.iter().map(|p| (p.clone(), None)).collect()
    } else {
        bound.iter().map(|(r, s)| (r.clone(), Some(s))).collect()
    };
    let all: Vec<(Request, Option<&Scan>)> =
        (0..args.count).flat_map(|_| kinds.iter().cloned()).collect();
    let variety = Variety {
        shape: args.vary.contains(&VaryArg::Shape),
        pose: args.vary.contains(&VaryArg::Pose),
        look: args.vary.contains(&VaryArg::Look),
    };
    if (variety.shape || variety.pose) && !args.common.scan.is_empty() {
        anyhow::bail!("--vary shape and pose apply to bodies, not to clothed scans (--scan)");
    }
    if variety.shape && !args.common.betas.is_empty() {
        anyhow::bail!("--vary shape draws each body's shape: leave out --betas");
    }
    let mut requests: Vec<Request> = all.iter().map(|(r, _)| r.clone()).collect();
    for (i, r) in requests.iter_mut().enumerate() {
        r.params = vary(body, &r.params, variety, args.common.seed, i)?;
    }
    let mut settings = args.common.settings();
    settings.maps = args.maps;
    bar.set_length(requests.len() as u64 * 100);
    bar.set_position(0);
    let start = Instant::now();
    let placer = Placer { world: loaded.world(), body, model: &model, settings: &settings };
    // each outcome with the scan bound to its request, if any (--on takes no scans)
    let (outcomes, scans): (Vec<Outcome>, Vec<Option<&Scan>>) = if targets.is_empty() {
        let outcomes = populate(&placer, &requests, &|i, f| {
            bar.set_position(i as u64 * 100 + (f * 100.0) as u64);
            bar.set_message(requests[i].name.clone());
            true
        })?;
        (outcomes, all.iter().map(|(_, s)| *s).collect())
    } else {
        let categories = requests
            .iter()
            .map(|r| Ok(Category::of(&body.pose(&r.params)?)))
            .collect::<anyhow::Result<Vec<_>>>()?;
        let filled = fill(&placer, &targets, &requests, &categories, &|i, of, f| {
            bar.set_length(of as u64 * 100);
            bar.set_position(i as u64 * 100 + (f * 100.0) as u64);
            true
        })?;
        let outcomes: Vec<Outcome> = filled.into_iter().map(|(_, o)| o).collect();
        let none = vec![None; outcomes.len()];
        (outcomes, none)
    };
    if verbose {
        bar.finish_and_clear();
    }
    let total_ms = start.elapsed().as_secs_f64() * 1e3;
    if verbose {
        for o in &outcomes {
            print_outcome(o);
        }
    }
    let placed: Vec<(&Placed, Option<&Scan>)> = outcomes
        .iter()
        .zip(&scans)
        .filter_map(|(o, scan)| o.placed().map(|p| (p, *scan)))
        .collect();
    if verbose {
        println!("{} of {} placed in {:.1} s", placed.len(), outcomes.len(), total_ms / 1e3);
    }
    let bodies: Vec<MeshExport> = placed
        .iter()
        .enumerate()
        .map(|(i, (p, scan))| {
            let mut mesh = body_mesh(body, p, i, *scan);
            if variety.look && scan.is_none() {
                // a plain colour per person instead of the contact colours
                mesh.colors = None;
                mesh.base_color = look(i);
            }
            mesh
        })
        .collect();
    let body_textures: Vec<_> = placed.iter().map(|(_, scan)| scan_texture(*scan)).collect();
    let body_skins = skins(body, &placed, args.skinned)?;
    let placed: Vec<&Placed> = placed.into_iter().map(|(p, _)| p).collect();
    write_populated(
        &args.out,
        &Populated {
            scene: Some(&loaded.scene),
            bodies: &bodies,
            body_textures: &body_textures,
            body_skins: &body_skins,
        },
    )?;
    if verbose {
        println!("wrote {}", args.out.display());
    }
    if let Some(png) = &args.preview {
        preview(&loaded.scene, &bodies, png)?;
    }
    let scores: Vec<(f32, f32)> =
        placed.iter().map(|p| (p.check.non_collision, p.check.contact)).collect();
    let plausible = placed.iter().filter(|p| p.verdict.plausible).count();
    Ok(json!({
        "scene": args.scene,
        "seed": args.common.seed,
        "bodies": outcomes.iter().map(|o| report_entry(body, o)).collect::<Vec<_>>(),
        "summary": {
            "placed": placed.len(),
            "unplaced": outcomes.len() - placed.len(),
            "plausibility": Plausibility::mean(&scores),
            "plausible_use": if outcomes.is_empty() { 0.0 } else { plausible as f64 / outcomes.len() as f64 },
            "total_ms": total_ms,
        },
    }))
}

/// A picture of the scene with its bodies: an overview and a top view, walls facing away
/// culled so that the views look into the room; textured parts show their textures.
pub(super) fn preview(scene: &Scene, bodies: &[MeshExport], png: &Path) -> anyhow::Result<()> {
    use posa::render::{FaceTextures, PreviewMesh, ViewDir, linear_to_srgb8, render_mesh};
    let (mut v, mut f, mut c) = (Vec::new(), Vec::new(), Vec::new());
    let (mut uvs, mut face_texture, mut textures) = (Vec::new(), Vec::new(), Vec::new());
    // walls and ceilings the overview looks through: those between the room's middle and the
    // camera, as the editor's cutaway does
    let mut see_through = Vec::new();
    let (lo, hi) = scene.bounds();
    let middle = (lo + hi) * 0.5;
    let toward = glam::Vec3::ONE.normalize();
    let parts = scene_part_meshes(scene);
    let shell = |m: &MeshExport| {
        m.extras
            .as_ref()
            .and_then(|e| e["posa"]["label"].as_str())
            .is_some_and(|l| l == "wall" || l == "ceiling")
    };
    let meshes = parts.iter().map(|p| (&p.mesh, p.texture.as_ref()));
    for (m, texture) in meshes.chain(bodies.iter().map(|b| (b, None))) {
        let base = v.len() as u32;
        v.extend_from_slice(&m.positions);
        f.extend(m.triangles.iter().map(|t| t.map(|i| i + base)));
        let cut = shell(m);
        see_through.extend(m.triangles.iter().map(|t| {
            cut && (t.iter().map(|&i| m.positions[i as usize]).sum::<glam::Vec3>() / 3.0 - middle)
                .dot(toward)
                > 0.0
        }));
        match &m.colors {
            Some(cs) => c.extend_from_slice(cs),
            None => c.extend(std::iter::repeat_n(linear_to_srgb8(m.base_color), m.positions.len())),
        }
        match texture {
            Some(t) => {
                uvs.extend_from_slice(&t.uvs);
                face_texture
                    .extend(std::iter::repeat_n(Some(textures.len() as u32), m.triangles.len()));
                textures.push(&*t.texture);
            }
            None => {
                uvs.extend(std::iter::repeat_n(glam::Vec2::ZERO, m.positions.len()));
                face_texture.extend(std::iter::repeat_n(None, m.triangles.len()));
            }
        }
    }
    let view_of = |faces: &[[u32; 3]], face_texture: &[Option<u32>], dir: ViewDir| {
        let mesh = PreviewMesh {
            vertices: &v,
            faces,
            colors: Some(&c),
            textures: Some(FaceTextures { uvs: &uvs, face_texture, textures: &textures }),
        };
        // one scale for both views: it comes from the vertices, which both share
        render_mesh(&mesh, &[dir], 700, true)
    };
    let keep: Vec<usize> = (0..f.len()).filter(|&i| !see_through[i]).collect();
    let iso_faces: Vec<[u32; 3]> = keep.iter().map(|&i| f[i]).collect();
    let iso_textures: Vec<Option<u32>> = keep.iter().map(|&i| face_texture[i]).collect();
    let iso = view_of(&iso_faces, &iso_textures, ViewDir::Iso);
    let top = view_of(&f, &face_texture, ViewDir::Top);
    let mut img = image::RgbImage::new(iso.width() + top.width(), iso.height());
    image::imageops::replace(&mut img, &iso, 0, 0);
    image::imageops::replace(&mut img, &top, i64::from(iso.width()), 0);
    img.save(png).with_context(|| format!("writing {}", png.display()))?;
    println!("wrote {}", png.display());
    Ok(())
}

/// The parameter vector the diversity metric clusters (REFERENCE.md §6): translation, global
/// orientation, shape, pose.
fn parameter_vector(p: &posa::body::BodyParams) -> Vec<f32> {
    let mut v: Vec<f32> = p.transl.to_array().to_vec();
    v.extend(p.global_orient.to_array());
    let mut betas = p.betas.clone();
    betas.resize(10, 0.0);
    v.extend(betas);
    v.extend(p.body_pose.iter().flat_map(|r| r.to_array()));
    v
}

/// `posa eval`: the paper's protocol on one scene.
pub fn eval(args: &EvalArgs) -> anyhow::Result<()> {
    if args.samples == 0 || args.samples > 10_000 {
        anyhow::bail!("--samples must be 1..=10000, got {}", args.samples);
    }
    let poses = resolve_poses(&args.poses, &args.common.betas)?;
    let loaded = load(&args.scene, &args.common)?;
    let world = loaded.world();
    let (body, model) = args.common.body_and_model()?;
    let body: &dyn Body = &*body;
    let settings = args.common.settings();
    let bar = ProgressBar::new((poses.len() * args.samples) as u64);
    bar.set_style(
        ProgressStyle::with_template("eval {bar:40} {pos:>4}/{len} {msg} {elapsed} (eta {eta})")
            .expect("a valid template"),
    );
    let start = Instant::now();
    let mut per_pose = Vec::new();
    let mut all_scores = Vec::new();
    let mut all_params = Vec::new();
    let mut unplaced = 0usize;
    let mut times = Vec::new();
    let mut use_all = UseScore::default();
    let mut use_by_category: std::collections::BTreeMap<&'static str, UseScore> =
        Default::default();
    for (k, r) in poses.iter().enumerate() {
        bar.set_message(r.name.clone());
        let mut scores = Vec::new();
        let mut use_pose = UseScore::default();
        let mut failures: Vec<String> = Vec::new();
        let mut placements = Vec::new();
        for s in 0..args.samples {
            let seed = args.common.seed.wrapping_add((k * args.samples + s) as u64 * 7919);
            match place_one(
                &Placer { world, body, model: &model, settings: &settings },
                r,
                &[],
                seed,
                &|_| true,
            )? {
                Outcome::Placed(p) => {
                    scores.push((p.check.non_collision, p.check.contact));
                    all_params.push(parameter_vector(&p.params));
                    times.push(p.timing.total_ms);
                    use_pose.add(&p.verdict);
                    use_all.add(&p.verdict);
                    use_by_category.entry(p.verdict.category.name()).or_default().add(&p.verdict);
                    if !p.verdict.plausible {
                        failures.push(p.verdict.reason.clone());
                    }
                    placements.push(json!({
                        "seed": seed,
                        "energy": p.terms.total(),
                        "support": p.verdict.support,
                        "plausible": p.verdict.plausible,
                        "joints": p.joints,
                        "transl": p.params.transl.to_array(),
                        "global_orient": p.params.global_orient.to_array(),
                    }));
                }
                Outcome::Unplaced { .. } => {
                    unplaced += 1;
                    // a body not placed did not use the room plausibly either
                    use_pose.judged += 1;
                    use_all.judged += 1;
                    failures.push("not placed".into());
                }
            }
            bar.inc(1);
        }
        let plaus = Plausibility::mean(&scores);
        per_pose.push(json!({
            "pose": r.name,
            "plausibility": plaus,
            "plausible_use": use_pose.share(),
            "implausible": failures,
            "placements": placements,
        }));
        all_scores.extend(scores);
    }
    bar.finish_and_clear();
    let plaus = Plausibility::mean(&all_scores);
    let div = diversity(&all_params, args.clusters, args.common.seed)?;
    times.sort_by(f64::total_cmp);
    let median_ms = times.get(times.len() / 2).copied().unwrap_or(0.0);
    for p in &per_pose {
        let failures: Vec<&str> = p["implausible"]
            .as_array()
            .map(|a| a.iter().filter_map(|f| f.as_str()).collect())
            .unwrap_or_default();
        println!(
            "{:20} non-collision {:.3}  contact {:.3}  plausible use {:.2}{}",
            p["pose"].as_str().unwrap_or("?"),
            p["plausibility"]["non_collision"].as_f64().unwrap_or(0.0),
            p["plausibility"]["contact"].as_f64().unwrap_or(0.0),
            p["plausible_use"].as_f64().unwrap_or(0.0),
            if failures.is_empty() {
                String::new()
            } else {
                format!("  ({})", failures.join("; "))
            }
        );
    }
    println!(
        "all {} placements: non-collision {:.4}  contact {:.4}  plausible use {:.4}  ({} not placed)",
        plaus.samples,
        plaus.non_collision,
        plaus.contact,
        use_all.share(),
        unplaced
    );
    let by_category: Vec<String> = use_by_category
        .iter()
        .map(|(c, u)| format!("{c} {:.2} ({}/{})", u.share(), u.plausible, u.judged))
        .collect();
    println!("plausible use by category: {}", by_category.join(", "));
    println!(
        "diversity (k-means, k = {}): entropy {:.3}  mean distance to centre {:.3}",
        div.k, div.entropy, div.mean_distance
    );
    println!("median time per placement {median_ms:.0} ms");
    let mut population = serde_json::Value::Null;
    if args.population {
        let outcomes = populate(
            &Placer { world, body, model: &model, settings: &settings },
            &poses,
            &|_, _| true,
        )?;
        let placed: Vec<&Placed> = outcomes.iter().filter_map(|o| o.placed()).collect();
        // the exact check: every body's vertices against every other body's closed mesh
        let volumes: Vec<MeshVolume> =
            placed.iter().map(|p| MeshVolume::new(&p.vertices, body.faces())).collect();
        let mut overlapping_pairs = 0usize;
        let mut worst = 0usize;
        for (i, a) in placed.iter().enumerate() {
            for (j, b) in placed.iter().enumerate().skip(i + 1) {
                let ab = volumes[j].penetrating_vertices(&a.vertices, 0.01);
                let ba = volumes[i].penetrating_vertices(&b.vertices, 0.01);
                if ab + ba > 0 {
                    overlapping_pairs += 1;
                }
                worst = worst.max(ab).max(ba);
            }
        }
        let people: Vec<_> = placed.iter().map(|p| (p.category, p.joints, &p.verdict)).collect();
        let spread = posa::place::Spread::of(&posa::place::Affordances::find(&world), &people);
        println!(
            "population: {} of {} placed, {} overlapping pairs (exact mesh test, 1 cm), worst {} vertices",
            placed.len(),
            outcomes.len(),
            overlapping_pairs,
            worst
        );
        println!(
            "population uses {} of {} seats and beds it could ({:.2}); nearest other person: \
             min {:.2} m, median {:.2} m",
            spread.pieces_used,
            spread.pieces_usable,
            spread.share_used(),
            spread.nearest_min,
            spread.nearest_median
        );
        population = json!({
            "placed": placed.len(),
            "requested": outcomes.len(),
            "overlapping_pairs": overlapping_pairs,
            "worst_overlap_vertices": worst,
            "spread": spread,
        });
    }
    if let Some(r) = &args.report {
        write_report(
            r,
            &json!({
                "scene": args.scene,
                "seed": args.common.seed,
                "samples_per_pose": args.samples,
                "plausibility": plaus,
                "plausible_use": use_all.share(),
                "plausible_use_by_category": use_by_category,
                "not_placed": unplaced,
                "diversity": div,
                "per_pose": per_pose,
                "median_ms": median_ms,
                "population": population,
                "total_s": start.elapsed().as_secs_f64(),
            }),
        )?;
    }
    Ok(())
}

/// `posa surfaces`.
#[derive(Debug, Args)]
pub struct SurfacesArgs {
    /// An .obj, .gltf, .glb or .ply scene.
    scene: PathBuf,
    /// Surfaces smaller than this are not listed (m²).
    #[arg(long, default_value_t = 0.05)]
    min_area: f32,
    /// Also write them as JSON.
    #[arg(long)]
    report: Option<PathBuf>,
    #[command(flatten)]
    common: PlaceCommon,
}

/// `posa surfaces`: what the scene affords, as placement sees it.
pub fn surfaces(args: &SurfacesArgs) -> anyhow::Result<()> {
    let loaded = load(&args.scene, &args.common)?;
    let room = posa::place::Affordances::find(&loaded.world());
    match room.floor {
        Some(f) => println!("floor at {f:.3} m"),
        None => println!("no floor: no large level surface at the bottom of the scene"),
    }
    let dir = |d: Option<[f32; 2]>| match d {
        Some([x, z]) => format!("({x:+.2}, {z:+.2})"),
        None => "-".into(),
    };
    println!(
        "{:7} {:>6} {:>15} {:>11} {:>6}  {:16} {:>15} {:>15}  places",
        "kind", "height", "centre x, z", "size", "area", "class", "backrest", "head end"
    );
    let listed: Vec<&posa::place::Surface> = room
        .surfaces
        .iter()
        .filter(|s| s.area >= args.min_area && s.kind != posa::place::Kind::Other)
        .collect();
    for s in &listed {
        let places = if s.kind == posa::place::Kind::Seat { s.seat_slots().len() } else { 0 };
        println!(
            "{:7} {:6.2} {:>15} {:>11} {:6.2}  {:16} {:>15} {:>15}  {}",
            posa::place::plausible::kind_name(s.kind),
            s.height,
            format!("({:.2}, {:.2})", s.centre[0], s.centre[1]),
            format!("{:.2} x {:.2}", 2.0 * s.half[0], 2.0 * s.half[1]),
            s.area,
            s.class,
            dir(s.backrest),
            dir(s.head_end),
            if places > 0 { places.to_string() } else { String::new() }
        );
    }
    if let Some(r) = &args.report {
        write_report(r, &json!({"scene": args.scene, "floor": room.floor, "surfaces": listed}))?;
    }
    Ok(())
}
