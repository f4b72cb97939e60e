//! Command-line interface: argument parsing (clap) and the glue from commands to the library.
//! Errors are `anyhow` here, with context naming what was being done; exit code 1 on failure.

mod batch;
mod body;
mod fit;
mod hierarchy;
mod model;
mod place;
mod poses;
mod reference;
mod scan_fit;
mod scene;
mod suggest;
mod synth;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// posa: populate 3D rooms with people whose contacts make sense.
#[derive(Debug, Parser)]
#[command(name = "posa", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Open the editor (the default when no command is given) on a scene, the demo room if none.
    Editor(EditorArgs),
    /// Inspect, pose and convert body models.
    #[command(subcommand)]
    Body(body::BodyCommand),
    /// List the bundled pose library, or import poses from motion capture (`poses import`).
    Poses(poses::PosesArgs),
    /// Inspect scenes.
    #[command(subcommand)]
    Scene(scene::SceneCommand),
    /// Build a scene's signed distance field and report its grid, time and inside share.
    Sdf {
        /// An .obj, .gltf or .glb scene.
        scene: std::path::PathBuf,
        /// Grid spacing in metres.
        #[arg(long, default_value_t = 0.02)]
        voxel: f32,
        /// Points along the scene's longest side instead of a voxel size (PROX uses 256).
        #[arg(long, conflicts_with = "voxel")]
        dim: Option<u32>,
        /// Also write the field to this .npz.
        #[arg(long)]
        out: Option<std::path::PathBuf>,
        /// Build afresh, neither reading nor writing the cache beside the scene.
        #[arg(long)]
        no_cache: bool,
        #[command(flatten)]
        import: scene::ImportArgs,
    },
    /// Pose a body at a placement in a scene and write its feature map (contact and class) as
    /// vertex colours.
    Features {
        /// An .obj, .gltf or .glb scene.
        #[arg(long)]
        scene: std::path::PathBuf,
        /// A pose from the library or a pose file.
        #[arg(long)]
        pose: String,
        /// Placement: the pelvis above x, z; the lowest point at height y; yaw about +Y (radians).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true, default_value = "0,0,0,0")]
        at: Vec<f32>,
        /// SDF grid spacing (metres).
        #[arg(long, default_value_t = 0.02)]
        voxel: f32,
        /// Where to write the coloured bodies (.glb or .obj).
        #[arg(long)]
        out: std::path::PathBuf,
        /// Also write a picture (contact above, classes below).
        #[arg(long)]
        preview: Option<std::path::PathBuf>,
        #[command(flatten)]
        import: scene::ImportArgs,
    },
    /// Build the body mesh hierarchy of the model (levels, spirals, up/down-sampling) as .npz.
    Hierarchy(hierarchy::HierarchyArgs),
    /// Train the cVAE on a dataset: progress, losses (CSV, PNG), checkpoints, resume.
    Train(model::TrainArgs),
    /// Sample feature maps for a pose with the model and write them side by side (contact and
    /// class colours).
    Sample(model::SampleArgs),
    /// Score the model and two baselines on a dataset's held-out split.
    EvalModel(model::EvalArgs),
    /// Refine one rough placement of a body in a scene and write the scene with it.
    Place(place::PlaceArgs),
    /// Place bodies in a scene one after another (the population search) and export it.
    Populate(place::PopulateArgs),
    /// Populate many scenes from a manifest (one JSON object per line), in shards a job runner
    /// can fan out (`--shard K/N`), resumable (`--resume`), with a summary (JSON and a table).
    Batch(batch::BatchArgs),
    /// Score placements on a scene: non-collision, contact, plausible use, diversity (the
    /// paper's protocol, and whether people use the room as people would).
    Eval(place::EvalArgs),
    /// Rank the library's poses at a spot of a scene ("what would a person do here?"): each
    /// placed alone within a disc around it, plausible use first, then energy.
    Suggest(suggest::SuggestArgs),
    /// Print what a scene affords people, found by geometry: the floor, seats with their
    /// backrests and places, beds with their head ends, table tops, ledges.
    Surfaces(place::SurfacesArgs),
    /// Generate the synthetic interaction dataset (or import real frames into its format).
    Synth(synth::SynthArgs),
    /// Fit a body to one person's 2D keypoints seen by a calibrated camera in a known scene
    /// (the paper's monocular pose estimation, with POSA or PROX contacts or RGB only).
    Fit(fit::FitArgs),
    /// Make an evaluation set for `fit` (placed bodies, cameras, noisy keypoints) and print the
    /// paper's error table for RGB only, PROX and POSA contacts.
    FitEval(fit::FitEvalArgs),
    /// Fit the pose prior's Gaussian mixture (the library and generator poses).
    FitPrior(fit::FitPriorArgs),
    /// Fit a body proxy (translation, orientation, body joints, shape) to a posed, clothed
    /// scan, and write its parameters.
    FitScan(scan_fit::FitScanArgs),
    /// Dress bodies of known pose (fitted clothes, a jacket, a skirt, a hood), fit them with
    /// `fit-scan` and print the pelvis and joint errors.
    FitScanEval(scan_fit::FitScanEvalArgs),
    /// Print generated documentation (`posa docs cli`: docs/cli.md, the command-line reference).
    #[command(subcommand, hide = true)]
    Docs(reference::DocsCommand),
    /// Rebuild the bundled demo room (assets/scenes/demo_room.glb).
    DemoRoom {
        /// Where to write it.
        #[arg(long, default_value = "assets/scenes/demo_room.glb")]
        out: std::path::PathBuf,
        /// Also write an overview picture.
        #[arg(long)]
        preview: Option<std::path::PathBuf>,
    },
}

/// Runs the CLI and turns errors into messages and exit codes.
pub fn main() -> ExitCode {
    // `posa ... | head` must end quietly when the reader goes away, as Unix tools do, instead
    // of panicking in println!: restore the default SIGPIPE action that Rust's runtime ignores.
    #[cfg(unix)]
    // SAFETY: called once at start-up, before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        None => editor(EditorArgs::default()),
        Some(Command::Editor(args)) => editor(args),
        Some(Command::Body(cmd)) => body::run(cmd),
        Some(Command::Poses(args)) => poses::run(&args),
        Some(Command::Scene(cmd)) => scene::run(cmd),
        Some(Command::Features { scene: path, pose, at, voxel, out, preview, import }) => {
            scene::features(&path, &import, &pose, &at, voxel, &out, preview.as_deref())
        }
        Some(Command::Sdf { scene: path, voxel, dim, out, no_cache, import }) => {
            scene::sdf(&path, &import, voxel, dim, out.as_deref(), no_cache)
        }
        Some(Command::Docs(cmd)) => reference::run(&cmd),
        Some(Command::DemoRoom { out, preview }) => scene::demo_room(&out, preview.as_deref()),
        Some(Command::Synth(args)) => synth::run(&args),
        Some(Command::Place(args)) => place::place(&args),
        Some(Command::Populate(args)) => place::populate_cmd(&args),
        Some(Command::Batch(args)) => batch::batch(&args),
        Some(Command::Eval(args)) => place::eval(&args),
        Some(Command::Suggest(args)) => suggest::run(&args),
        Some(Command::Surfaces(args)) => place::surfaces(&args),
        Some(Command::Hierarchy(args)) => hierarchy::run(&args),
        Some(Command::Train(args)) => model::train(&args),
        Some(Command::Sample(args)) => model::sample(&args),
        Some(Command::EvalModel(args)) => model::eval(&args),
        Some(Command::Fit(args)) => fit::fit(&args),
        Some(Command::FitEval(args)) => fit::fit_eval(&args),
        Some(Command::FitPrior(args)) => fit::fit_prior(&args),
        Some(Command::FitScan(args)) => scan_fit::fit_scan(&args),
        Some(Command::FitScanEval(args)) => scan_fit::fit_scan_eval(&args),
    }
}

/// How the editor starts.
#[derive(Debug, Default, clap::Args)]
pub struct EditorArgs {
    /// An .obj, .gltf, .glb or .ply scene (the demo room if none).
    pub scene: Option<std::path::PathBuf>,
    /// Make the bodies of your own SMPL-X model file (SMPLX_NEUTRAL.npz, MALE or FEMALE)
    /// instead of the default body.
    #[arg(long)]
    pub smplx: Option<std::path::PathBuf>,
    /// A project to open (.json, see docs/project-format.md).
    #[arg(long)]
    pub project: Option<std::path::PathBuf>,
    /// Scripted run: once the field is ready, place this many people with the population
    /// search (the poses of --poses) before anything else.
    #[arg(long)]
    pub populate: Option<usize>,
    /// Poses of --populate, comma separated (default: a mix of sitting, lying and standing).
    #[arg(long)]
    pub poses: Option<String>,
    /// Once the field is ready, drop a pose on a scene part, as a drag from the library would
    /// (POSE@PART, e.g. sit_upright@sofa_seat_1, or POSE@CLASS for the first part of a class,
    /// e.g. lie_back@bed; repeatable); a scripted run does it before --populate.
    #[arg(long)]
    pub place: Vec<String>,
    /// Scripted run: camera yaw, pitch (degrees) and distance (metres) for the screenshot,
    /// optionally aimed at a scene part or class: YAW,PITCH,DISTANCE[@PART].
    #[arg(long)]
    pub camera: Option<String>,
    /// Scripted run: when the worker has settled, save a screenshot of the window (PNG,
    /// through egui's own screenshot) and close.
    #[arg(long)]
    pub screenshot: Option<std::path::PathBuf>,
    /// Scripted run: measure the UI thread's frame time over --frames frames while the worker
    /// keeps refining bodies, write the figures (JSON) here and close.
    #[arg(long)]
    pub frame_times: Option<std::path::PathBuf>,
    /// Frames measured by --frame-times.
    #[arg(long, default_value_t = 300)]
    pub frames: usize,
    /// Window size in points, WIDTHxHEIGHT.
    #[arg(long, default_value = "1280x720")]
    pub size: String,
    /// Do not offer to recover autosaved work.
    #[arg(long)]
    pub no_recovery: bool,
    /// Seconds the project stays unsaved before it is written aside for recovery, and then
    /// between writes.
    #[arg(long, default_value_t = 20.0, value_parser = positive_seconds)]
    pub autosave_every: f32,
    /// The scene file's up axis (over the project's; default: detected, as `posa scene info`
    /// prints).
    #[arg(long, value_enum)]
    pub up: Option<scene::Up>,
    /// Multiplies the scene file's coordinates into metres, 0.01 for centimetres (over the
    /// project's; default: detected from its extents).
    #[arg(long)]
    pub scale: Option<f32>,
}

/// Parses a number of seconds between 0.1 s and a day (the autosave's interval).
fn positive_seconds(s: &str) -> Result<f32, String> {
    let v: f32 = s.parse().map_err(|_| format!("`{s}` is not a number of seconds"))?;
    if (0.1..=86_400.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{s} s: expected between 0.1 and 86400 seconds"))
    }
}

impl EditorArgs {
    /// The import settings `--up` and `--scale` give (`None`: the project's, or detected).
    pub fn import(&self) -> anyhow::Result<posa::project::SceneImport> {
        if let Some(s) = self.scale {
            anyhow::ensure!(
                s.is_finite() && s > 0.0,
                "--scale {s}: a positive factor (0.01 for centimetres)"
            );
        }
        Ok(posa::project::SceneImport {
            up: self.up.map(|u| match u {
                scene::Up::Y => posa::scene::UpAxis::Y,
                scene::Up::Z => posa::scene::UpAxis::Z,
            }),
            scale: self.scale,
        })
    }
}

#[cfg(feature = "editor")]
fn editor(args: EditorArgs) -> anyhow::Result<()> {
    crate::ui::run(args)
}

#[cfg(not(feature = "editor"))]
fn editor(_args: EditorArgs) -> anyhow::Result<()> {
    anyhow::bail!("this build has no editor: build with the default features")
}
