//! `posa poses`: the pose library, and poses imported from motion capture.

use anyhow::Context;
use clap::{Args, Subcommand, ValueEnum};
use posa::body::{Body, DefaultBody};
use posa::place::Category;
use posa::pose::PoseLibrary;
use posa::pose::bvh::Bvh;
use posa::pose::retarget::{CaptureUp, JointMap, pose_from_frame};
use std::path::PathBuf;

/// `posa poses`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct PosesArgs {
    #[command(subcommand)]
    command: Option<PosesCommand>,
}

/// What `posa poses` does.
#[derive(Debug, Subcommand)]
enum PosesCommand {
    /// List the bundled pose library (the default).
    List,
    /// Retarget frames of a BVH motion capture onto the 22 body joints, by joint name (CMU,
    /// Mixamo, Character Creator, Unreal and Blender-style names), and write each as a pose
    /// file that `--poses` and the editor's library read.
    Import(ImportArgs),
}

/// `posa poses import`.
#[derive(Debug, Args)]
struct ImportArgs {
    /// The .bvh file.
    file: PathBuf,
    /// The frame to import (0 is the first).
    #[arg(long, conflicts_with = "every")]
    frame: Option<usize>,
    /// Import every Nth frame instead of one.
    #[arg(long)]
    every: Option<usize>,
    /// The pose's name (default: the file's name); with --every, `_fNNNNN` is appended.
    #[arg(long)]
    name: Option<String>,
    /// The pose's family (default: read from the pose: sitting, lying, sitting_floor,
    /// kneeling, crouching or standing).
    #[arg(long)]
    family: Option<String>,
    /// The capture's up axis.
    #[arg(long, value_enum, default_value = "y")]
    up: UpArg,
    /// The folder the pose files are written to.
    #[arg(long)]
    out: PathBuf,
}

/// The capture's up axis.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum UpArg {
    /// +Y up (the BVH convention).
    Y,
    /// +Z up.
    Z,
}

/// Runs `posa poses`.
pub fn run(args: &PosesArgs) -> anyhow::Result<()> {
    match &args.command {
        None | Some(PosesCommand::List) => list(),
        Some(PosesCommand::Import(a)) => import(a),
    }
}

fn list() -> anyhow::Result<()> {
    let library = PoseLibrary::bundled()?;
    for p in library.poses() {
        println!("{:22} {:14} {}", p.name, p.family, p.description);
    }
    Ok(())
}

/// The library family a posed body's category reads as.
fn family_of(body: &dyn Body, pose: &posa::pose::Pose) -> anyhow::Result<String> {
    let posed = body.pose(&pose.to_params())?;
    Ok(match Category::of(&posed) {
        Category::Sit => "sitting",
        Category::Lie => "lying",
        Category::Stand => "standing",
        Category::Floor => {
            let lowest = posed.vertices.iter().map(|v| v.y).fold(f32::INFINITY, f32::min);
            let above = |j: &str| {
                posa::body::smplx_joint_index(j).map_or(0.0, |i| posed.body_joints[i].y - lowest)
            };
            if above("pelvis") < 0.3 {
                "sitting_floor"
            } else if above("left_knee").min(above("right_knee")) < 0.15 {
                "kneeling"
            } else {
                "crouching"
            }
        }
    }
    .to_string())
}

fn import(args: &ImportArgs) -> anyhow::Result<()> {
    let bvh = Bvh::load(&args.file)?;
    if bvh.frames.is_empty() {
        anyhow::bail!("{}: the file has no frames", args.file.display());
    }
    let frames: Vec<usize> = match (args.frame, args.every) {
        (_, Some(0)) => anyhow::bail!("--every must be at least 1"),
        (_, Some(n)) => (0..bvh.frames.len()).step_by(n).collect(),
        (Some(f), None) => vec![f],
        (None, None) => vec![0],
    };
    let map = JointMap::of(&bvh, &args.file)?;
    let body = DefaultBody::bundled()?;
    let up = match args.up {
        UpArg::Y => CaptureUp::Y,
        UpArg::Z => CaptureUp::Z,
    };
    let stem = args.file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let base = args.name.clone().unwrap_or(stem);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let bar = indicatif::ProgressBar::new(frames.len() as u64);
    for &f in &frames {
        let name = if args.every.is_some() { format!("{base}_f{f:05}") } else { base.clone() };
        let mut pose = pose_from_frame(&bvh, &map, f, up, &body, &args.file, &name)?;
        pose.family = match &args.family {
            Some(fam) => fam.clone(),
            None => family_of(&body, &pose)?,
        };
        let path = args.out.join(format!("{name}.json"));
        posa::atomic::write_atomic(&path, pose.to_json().as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
        bar.suspend(|| println!("{} ({}) <- frame {f}", path.display(), pose.family));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let mapped: Vec<String> = map
        .roles
        .iter()
        .filter_map(|(role, j)| j.map(|j| format!("{role}={}", bvh.joints[j].name)))
        .collect();
    println!(
        "{} pose(s) from {}; joints: {}",
        frames.len(),
        args.file.display(),
        mapped.join(", ")
    );
    Ok(())
}
