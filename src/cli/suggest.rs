//! `posa suggest`: the library's poses ranked at a spot of a scene ("what would a person do
//! here?").

use super::place::{
    Loaded, PlaceCommon, body_mesh, load, report_entry, resolve_poses, write_report,
};
use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use posa::body::Body;
use posa::export::{Populated, write_populated};
use posa::place::suggest::{MAX_RADIUS, MIN_RADIUS};
use posa::place::{Affordances, Outcome, Placer, SuggestSettings, Suggestion, suggest};
use serde_json::json;
use std::path::PathBuf;

/// `posa suggest`.
#[derive(Debug, Args)]
pub struct SuggestArgs {
    /// An .obj, .gltf, .glb or .ply scene.
    scene: PathBuf,
    /// The spot: x,y,z in the scene's metres after import, on a surface (a seat, a bed, the
    /// floor): poses that rest on that surface rank first.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    at: Vec<f32>,
    /// How many of the ranked poses to print (and to write with --out).
    #[arg(long, default_value_t = 5)]
    top: usize,
    /// The radius of the disc searched around the spot (metres).
    #[arg(long, default_value_t = 0.75)]
    radius: f32,
    /// The poses to rank, comma-separated (`all`: the whole library).
    #[arg(long, value_delimiter = ',', default_value = "all")]
    poses: Vec<String>,
    /// Also write the scene with the top placements (.glb or .gltf).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also write the whole ranking as JSON.
    #[arg(long)]
    report: Option<PathBuf>,
    #[command(flatten)]
    common: PlaceCommon,
}

/// Runs `posa suggest`.
pub fn run(args: &SuggestArgs) -> anyhow::Result<()> {
    if args.at.len() != 3 || args.at.iter().any(|v| !v.is_finite()) {
        anyhow::bail!("--at takes three finite numbers: x,y,z (metres), got {:?}", args.at);
    }
    if !(MIN_RADIUS..=MAX_RADIUS).contains(&args.radius) {
        anyhow::bail!("--radius must be {MIN_RADIUS}..={MAX_RADIUS} m, got {}", args.radius);
    }
    if args.top == 0 {
        anyhow::bail!("--top must be at least 1");
    }
    let loaded: Loaded = load(&args.scene, &args.common)?;
    let (body, model) = args.common.body_and_model()?;
    let body: &dyn Body = &*body;
    let requests = resolve_poses(&args.poses, &args.common.betas)?;
    let settings = args.common.settings();
    let placer = Placer { world: loaded.world(), body, model: &model, settings: &settings };
    let room = Affordances::find(&placer.world);
    let at = glam::Vec3::new(args.at[0], args.at[1], args.at[2]);
    let bar = ProgressBar::new(1000).with_style(
        ProgressStyle::with_template("{msg} {bar:30} {percent}% {elapsed}")
            .context("progress style")?,
    );
    bar.set_message(format!("ranking {} poses", requests.len()));
    let ranked = suggest(
        &placer,
        &room,
        &requests,
        &[],
        &SuggestSettings { at, radius: args.radius, seed: args.common.seed },
        &|f| {
            bar.set_position((f * 1000.0) as u64);
            true
        },
    )?;
    bar.finish_and_clear();
    let placed = ranked.iter().filter(|s| s.placed().is_some()).count();
    println!(
        "{placed} of {} poses fit within {:.2} m of ({:.2}, {:.2}, {:.2}); the best {}:",
        ranked.len(),
        args.radius,
        at.x,
        at.y,
        at.z,
        args.top.min(placed)
    );
    for (rank, s) in ranked.iter().filter_map(Suggestion::placed).take(args.top).enumerate() {
        let touches: Vec<String> =
            s.touches.iter().take(3).map(|(c, n)| format!("{c} ({n})")).collect();
        println!(
            "{:2}. {:22} energy {:.4}  {}  {}: {}  touches {}",
            rank + 1,
            s.name,
            s.terms.total(),
            s.verdict.category.name(),
            if s.verdict.plausible { "use" } else { "implausible use" },
            s.verdict.reason,
            touches.join(", ")
        );
    }
    if placed == 0 {
        println!("no pose fits there: try a larger --radius or another spot");
    }
    if let Some(out) = &args.out {
        let bodies: Vec<_> = ranked
            .iter()
            .filter_map(Suggestion::placed)
            .take(args.top)
            .enumerate()
            .map(|(i, p)| body_mesh(body, p, i, None))
            .collect();
        let textures = vec![None; bodies.len()];
        write_populated(
            out,
            &Populated {
                scene: Some(&loaded.scene),
                bodies: &bodies,
                body_textures: &textures,
                body_skins: &[],
            },
        )?;
        println!("wrote {}", out.display());
    }
    if let Some(path) = &args.report {
        let entries: Vec<serde_json::Value> = ranked
            .iter()
            .enumerate()
            .map(|(rank, s)| {
                let outcome = match s {
                    Suggestion::Placed(p) => Outcome::Placed(p.clone()),
                    Suggestion::Unplaced { name, reason } => {
                        Outcome::Unplaced { name: name.clone(), reason: reason.clone() }
                    }
                };
                let mut v = report_entry(body, &outcome);
                v["rank"] = json!(rank + 1);
                v
            })
            .collect();
        write_report(
            path,
            &json!({
                "scene": args.scene,
                "at": args.at,
                "radius": args.radius,
                "seed": args.common.seed,
                "ranking": entries,
            }),
        )?;
    }
    Ok(())
}
