//! `posa body ...` and `posa poses`.

use anyhow::Context;
use clap::Subcommand;
use posa::body::{
    Body, BodyParams, DefaultBody, SmplxBody, convert::convert_anny, place_on_ground,
};
use posa::export::{MeshExport, write_meshes};
use posa::pose::PoseLibrary;
use posa::render::{ViewDir, render_views};
use std::path::PathBuf;

#[derive(Debug, Subcommand)]
pub enum BodyCommand {
    /// Print what a body model holds (the default body unless --smplx is given).
    Info {
        /// A SMPL-X .npz to inspect instead of the default body.
        #[arg(long)]
        smplx: Option<PathBuf>,
    },
    /// Pose a body and write the mesh (.glb or .obj), optionally a PNG preview.
    Pose {
        /// A pose from the library (see `posa poses`) or a pose JSON file.
        #[arg(long, default_value = "stand_arms_down")]
        pose: String,
        /// Where to write the mesh (.glb or .obj).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Pose this SMPL-X .npz instead of the default body.
        #[arg(long)]
        smplx: Option<PathBuf>,
        /// Shape coefficients in standard deviations, comma-separated.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        betas: Vec<f32>,
        /// Move the body so that its lowest point is at y = 0 and its pelvis above the origin.
        #[arg(long)]
        ground: bool,
        /// Write a PNG with front, side and top views.
        #[arg(long)]
        preview: Option<PathBuf>,
    },
    /// Rebuild the default-body asset from the anny export (shared/body/default_body_adult.npz).
    Convert {
        /// The anny .npz (its .json must sit beside it).
        src: PathBuf,
        /// The asset to write.
        #[arg(long, default_value = "assets/body/default_body.npz")]
        out: PathBuf,
    },
}

fn load_body(smplx: &Option<PathBuf>) -> anyhow::Result<Box<dyn Body>> {
    Ok(match smplx {
        Some(p) => {
            Box::new(SmplxBody::load(p).with_context(|| format!("loading SMPL-X {}", p.display()))?)
        }
        None => Box::new(DefaultBody::bundled().context("loading the bundled default body")?),
    })
}

pub fn run(cmd: BodyCommand) -> anyhow::Result<()> {
    match cmd {
        BodyCommand::Info { smplx } => {
            // the default body is decoded once and used for the common and its own lines
            let (smplx_body, bundled);
            let (body, default): (&dyn Body, Option<&DefaultBody>) = match &smplx {
                Some(_) => {
                    smplx_body = load_body(&smplx)?;
                    (&*smplx_body, None)
                }
                None => {
                    bundled = DefaultBody::bundled().context("loading the bundled default body")?;
                    (&bundled, Some(&bundled))
                }
            };
            let posed = body.pose(&BodyParams::default())?;
            let (lo, hi) = bounds(&posed.vertices);
            println!("body:        {}", body.name());
            println!("vertices:    {}", body.vertex_count());
            println!("triangles:   {}", body.faces().len());
            println!(
                "joints:      {} (rig), 22 SMPL-X body joints mapped",
                body.joint_names().len()
            );
            println!("shapes:      {} coefficients (standard deviations)", body.shape_count());
            if body.expression_count() > 0 {
                println!("expression:  {} coefficients", body.expression_count());
            }
            println!("height:      {:.3} m (zero shape, zero pose)", hi.y - lo.y);
            println!("zero pose:   T-pose, +Y up, facing +Z, left at +X");
            println!(
                "bounds:      [{:.3}, {:.3}, {:.3}] .. [{:.3}, {:.3}, {:.3}]",
                lo.x, lo.y, lo.z, hi.x, hi.y, hi.z
            );
            if let Some(d) = default {
                println!(
                    "influences:  {} ({:.2} per vertex)",
                    d.skin().joints.len(),
                    d.skin().joints.len() as f32 / d.vertex_count() as f32
                );
                println!("source:      {}", d.meta().source);
                println!("attribution: {}", d.meta().attribution);
            }
            Ok(())
        }
        BodyCommand::Pose { pose, out, smplx, betas, ground, preview } => {
            if out.is_none() && preview.is_none() {
                anyhow::bail!(
                    "nothing to write: give --out body.glb (or .obj) and/or --preview p.png"
                );
            }
            let body = load_body(&smplx)?;
            let library = PoseLibrary::bundled()?;
            let pose = library.resolve(&pose)?;
            let mut params = pose.to_params();
            params.betas = betas;
            let context = || format!("posing {} in `{}`", body.name(), pose.name);
            let posed = if ground {
                let (placed, posed) =
                    place_on_ground(body.as_ref(), &params, glam::Vec3::ZERO, 0.0)
                        .with_context(context)?;
                params = placed;
                posed
            } else {
                body.pose(&params).with_context(context)?
            };
            if let Some(out) = &out {
                let mesh = MeshExport {
                    name: format!("{}_{}", body.name(), pose.name),
                    positions: posed.vertices.clone(),
                    triangles: body.faces().to_vec(),
                    colors: None,
                    base_color: [0.8, 0.62, 0.52, 1.0],
                    extras: Some(
                        serde_json::json!({ "posa": { "body": body.name(), "pose": pose.name, "params": params } }),
                    ),
                };
                write_meshes(out, &[mesh]).with_context(|| format!("writing {}", out.display()))?;
                println!(
                    "wrote {} ({} vertices, pose `{}`)",
                    out.display(),
                    posed.vertices.len(),
                    pose.name
                );
            }
            if let Some(p) = &preview {
                let img = render_views(
                    &posed.vertices,
                    body.faces(),
                    None,
                    &[ViewDir::Front, ViewDir::Left, ViewDir::Top],
                    400,
                );
                img.save(p).with_context(|| format!("writing {}", p.display()))?;
                println!("wrote {}", p.display());
            }
            Ok(())
        }
        BodyCommand::Convert { src, out } => {
            let s = convert_anny(&src, &out)
                .with_context(|| format!("converting {}", src.display()))?;
            println!(
                "wrote {} and its .json: {} vertices, {} triangles, {} joints, {} influences, {} shapes",
                out.display(),
                s.vertices,
                s.triangles,
                s.joints,
                s.influences,
                s.shapes
            );
            Ok(())
        }
    }
}

fn bounds(v: &[glam::Vec3]) -> (glam::Vec3, glam::Vec3) {
    v.iter().fold((glam::Vec3::splat(f32::MAX), glam::Vec3::splat(f32::MIN)), |(l, h), p| {
        (l.min(*p), h.max(*p))
    })
}
