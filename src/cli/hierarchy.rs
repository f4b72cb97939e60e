//! `posa hierarchy`: builds the mesh hierarchy of a body and writes it as `.npz`.

use anyhow::Context;
use posa::body::{Body, DefaultBody, SmplxBody};
use posa::mesh::{DEFAULT_LEVELS, Hierarchy};
use std::path::PathBuf;
use std::time::Instant;

/// The arguments of `posa hierarchy`.
#[derive(Debug, clap::Args)]
pub struct HierarchyArgs {
    /// A SMPL-X .npz to build the hierarchy of instead of the default body.
    #[arg(long)]
    body: Option<PathBuf>,
    /// Where to write the hierarchy (.npz).
    #[arg(long)]
    out: PathBuf,
    /// The number of levels, level 0 (the body) included.
    #[arg(long, default_value_t = DEFAULT_LEVELS)]
    levels: usize,
}

pub fn run(args: &HierarchyArgs) -> anyhow::Result<()> {
    let body: Box<dyn Body> = match &args.body {
        Some(p) => {
            Box::new(SmplxBody::load(p).with_context(|| format!("loading SMPL-X {}", p.display()))?)
        }
        None => Box::new(DefaultBody::bundled().context("loading the bundled default body")?),
    };
    let start = Instant::now();
    let h = Hierarchy::build(body.template(), body.faces(), args.levels)
        .with_context(|| format!("building the hierarchy of the {} body", body.name()))?;
    let elapsed = start.elapsed();
    h.save(&args.out).with_context(|| format!("writing {}", args.out.display()))?;
    let counts: Vec<String> = (0..h.levels()).map(|l| h.vertex_count(l).to_string()).collect();
    println!("body:      {}", body.name());
    println!("vertices:  {} (levels 0..={})", counts.join(" -> "), h.levels() - 1);
    let tris: Vec<String> = (0..h.levels()).map(|l| h.faces(l).len().to_string()).collect();
    println!("triangles: {}", tris.join(" -> "));
    println!("topology:  {:016x}", h.topology_hash());
    println!("built in {:.2} s; wrote {}", elapsed.as_secs_f64(), args.out.display());
    Ok(())
}
