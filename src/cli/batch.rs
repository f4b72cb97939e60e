//! `posa batch`: populate many scenes from a manifest, one JSON object per line, in shards that
//! any job runner can fan out (a Kubernetes Indexed Job, a Slurm array: `deploy/`).
//!
//! The `i`-th scene of the manifest (0-based; blank lines and `#` comments are skipped) belongs
//! to shard `i mod N`. Its outputs are named from its line number and scene alone
//! (`{line:05}_{name}.glb` and `.json`), and hold nothing that depends on the machine or the
//! time, so that the union of N shards equals a single run byte for byte. The report is written after the scene, both
//! atomically, so a run that is stopped leaves whole files, and `--resume` skips the lines
//! whose report is there.

use super::place::{PopulateArgs, populate_scene};
use anyhow::{Context, bail};
use clap::{Args, Parser};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use posa::atomic::write_atomic;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `posa batch`.
#[derive(Debug, Args)]
pub struct BatchArgs {
    /// The manifest: one JSON object per line, e.g. `{"scene": "rooms/a.glb", "poses":
    /// ["sit_upright", "lie_back"], "count": 2, "seed": 7}`. `scene` (relative to the manifest's
    /// folder) is required; `name` names the outputs (default: the scene's file stem); every other
    /// key is a `posa populate` option (`poses`, `count`, `maps`, `seed`, `on`, `vary`,
    /// `skinned`, `voxel`, `support`, ...), a list for options that take several values, `true`
    /// for a switch.
    manifest: PathBuf,
    /// The output folder (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Run only shard K of N (0-based: `0/4` .. `3/4`): the manifest's K-th scene, then every
    /// N-th after it.
    #[arg(long, value_parser = parse_shard)]
    shard: Option<(usize, usize)>,
    /// Skip the lines whose outputs a previous run finished.
    #[arg(long)]
    resume: bool,
}

/// `K/N` with `K < N`.
fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (k, n) = s.split_once('/').ok_or_else(|| format!("`{s}`: write the shard as K/N"))?;
    let k: usize = k.trim().parse().map_err(|_| format!("`{s}`: K is not a number"))?;
    let n: usize = n.trim().parse().map_err(|_| format!("`{s}`: N is not a number"))?;
    if n == 0 || k >= n {
        return Err(format!("`{s}`: the shard needs 0 <= K < N"));
    }
    Ok((k, n))
}

/// Keys a manifest line may not set: the batch names the outputs.
const RESERVED: [&str; 4] = ["out", "report", "preview", "help"];

/// One scene of the manifest.
#[derive(Debug)]
struct Job {
    /// Its place among the manifest's jobs (0-based): what the shards split.
    index: usize,
    /// Its line (0-based).
    line: usize,
    /// The stem of its outputs.
    stem: String,
    /// The scene, resolved against the manifest's folder.
    scene: PathBuf,
    /// The other options as `posa populate` arguments.
    options: Vec<String>,
}

/// Reads the manifest: every line that is neither blank nor a comment is one job, checked here
/// so that a bad line stops the run before any scene is placed.
fn read_manifest(path: &Path) -> anyhow::Result<Vec<Job>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading the manifest {}", path.display()))?;
    let base = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let mut jobs: Vec<Job> = Vec::new();
    for (line, text) in text.lines().enumerate() {
        let text = text.trim();
        if text.is_empty() || text.starts_with('#') {
            continue;
        }
        let at = || format!("{} line {}", path.display(), line + 1);
        let value: Value =
            serde_json::from_str(text).with_context(|| format!("{}: not JSON", at()))?;
        let Value::Object(map) = value else {
            bail!("{}: a line must be one JSON object", at());
        };
        let Some(scene) = map.get("scene").and_then(Value::as_str) else {
            bail!("{}: `scene` (a path) is missing", at());
        };
        let scene = base.join(scene);
        let stem = match map.get("name") {
            Some(Value::String(n)) => n.clone(),
            Some(_) => bail!("{}: `name` must be a string", at()),
            None => scene.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
        };
        let stem: String = stem
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' })
            .collect();
        let mut options = Vec::new();
        for (key, v) in &map {
            if key == "scene" || key == "name" {
                continue;
            }
            if RESERVED.contains(&key.as_str()) {
                bail!("{}: `{key}` is set by the batch (outputs go to --out)", at());
            }
            let flag = format!("--{}", key.replace('_', "-"));
            let scalar = |v: &Value| match v {
                Value::String(s) => Ok(s.clone()),
                Value::Number(n) => Ok(n.to_string()),
                _ => Err(anyhow::anyhow!("{}: `{key}` holds {v}, not a string or number", at())),
            };
            match v {
                Value::Bool(true) => options.push(flag),
                Value::Bool(false) | Value::Null => {}
                Value::Array(items) => {
                    let items = items.iter().map(scalar).collect::<anyhow::Result<Vec<_>>>()?;
                    options.push(flag);
                    options.push(items.join(","));
                }
                v => {
                    options.push(flag);
                    options.push(scalar(v)?);
                }
            }
        }
        let job = Job { index: jobs.len(), line, stem, scene, options };
        // clap checks the options now, with the line in the message
        job.args(Path::new("check.glb")).with_context(at)?;
        jobs.push(job);
    }
    if jobs.is_empty() {
        bail!("{}: the manifest lists no scene", path.display());
    }
    Ok(jobs)
}

/// The command-line flags a `posa populate` run would take, parsed by the same parser.
#[derive(Debug, Parser)]
#[command(name = "posa populate", no_binary_name = true)]
struct Populate {
    #[command(flatten)]
    args: PopulateArgs,
}

impl Job {
    /// The outputs' base name.
    fn name(&self) -> String {
        format!("{:05}_{}", self.line + 1, self.stem)
    }

    /// This job as `posa populate` arguments writing to `out`.
    fn args(&self, out: &Path) -> anyhow::Result<PopulateArgs> {
        let mut argv = vec![self.scene.display().to_string(), "--out".into()];
        argv.push(out.display().to_string());
        argv.extend(self.options.iter().cloned());
        let parsed = Populate::try_parse_from(&argv)
            .map_err(|e| anyhow::anyhow!("{}", e.render().to_string().trim_end()))?;
        Ok(parsed.args)
    }
}

/// Drops what differs from run to run (times) from a report, so that shards and resumed runs
/// write the same bytes.
fn without_times(mut report: Value) -> Value {
    if let Some(bodies) = report["bodies"].as_array_mut() {
        for b in bodies {
            if let Some(b) = b.as_object_mut() {
                b.remove("timing_ms");
            }
        }
    }
    if let Some(s) = report["summary"].as_object_mut() {
        s.remove("total_ms");
    }
    report
}

/// `posa batch`.
pub fn batch(args: &BatchArgs) -> anyhow::Result<()> {
    let jobs = read_manifest(&args.manifest)?;
    let (k, n) = args.shard.unwrap_or((0, 1));
    let mine: Vec<&Job> = jobs.iter().filter(|j| j.index % n == k).collect();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating the output folder {}", args.out.display()))?;
    let progress = MultiProgress::new();
    let overall = progress.add(ProgressBar::new(mine.len() as u64));
    overall.set_style(
        ProgressStyle::with_template(
            "batch    {bar:40} {pos:>3}/{len} scenes {elapsed} (eta {eta})",
        )
        .expect("a valid template"),
    );
    let scene_bar = progress.add(ProgressBar::new(0));
    scene_bar.set_style(
        ProgressStyle::with_template("{prefix:>8} {bar:40} {pos:>3}/{len} {msg}")
            .expect("a valid template"),
    );
    let start = Instant::now();
    let mut rows = Vec::new();
    let mut failed = 0usize;
    for job in mine {
        let name = job.name();
        let (glb, report) =
            (args.out.join(format!("{name}.glb")), args.out.join(format!("{name}.json")));
        let finished = || -> Option<Value> {
            let text = std::fs::read_to_string(&report).ok()?;
            let v: Value = serde_json::from_str(&text).ok()?;
            (glb.exists() && v.get("summary").is_some()).then_some(v)
        };
        if args.resume
            && let Some(done) = finished()
        {
            rows.push(row(job, &name, &done["summary"], None, "done before"));
            overall.inc(1);
            continue;
        }
        scene_bar.set_prefix(name.clone());
        let t0 = Instant::now();
        let outcome = job.args(&glb).and_then(|a| populate_scene(&a, &scene_bar, false));
        let seconds = t0.elapsed().as_secs_f64();
        match outcome {
            Ok(r) => {
                let r = without_times(r);
                let text = serde_json::to_string_pretty(&r)?;
                write_atomic(&report, text.as_bytes())
                    .with_context(|| format!("writing {}", report.display()))?;
                rows.push(row(job, &name, &r["summary"], Some(seconds), "placed"));
            }
            Err(e) => {
                // one bad scene does not stop the others; the summary says what went wrong
                failed += 1;
                progress.suspend(|| eprintln!("{name}: {e:#}"));
                rows.push(json!({
                    "line": job.line + 1, "name": name, "scene": job.scene,
                    "status": format!("failed: {e:#}"), "seconds": seconds,
                }));
            }
        }
        overall.inc(1);
    }
    scene_bar.finish_and_clear();
    overall.finish_and_clear();
    let suffix = match args.shard {
        Some((k, n)) => format!("_{k}_of_{n}"),
        None => String::new(),
    };
    let summary = json!({
        "manifest": args.manifest,
        "shard": args.shard.map(|(k, n)| json!({"k": k, "n": n})),
        "scenes": rows,
        "seconds": start.elapsed().as_secs_f64(),
    });
    let json_path = args.out.join(format!("summary{suffix}.json"));
    write_atomic(&json_path, serde_json::to_string_pretty(&summary)?.as_bytes())
        .with_context(|| format!("writing {}", json_path.display()))?;
    let table = table(&rows);
    let txt_path = args.out.join(format!("summary{suffix}.txt"));
    write_atomic(&txt_path, table.as_bytes())
        .with_context(|| format!("writing {}", txt_path.display()))?;
    print!("{table}");
    println!("summary: {} and {}", json_path.display(), txt_path.display());
    if failed > 0 {
        bail!("{failed} of {} scenes failed (see {})", rows.len(), txt_path.display());
    }
    Ok(())
}

/// A scene's row of the summary.
fn row(job: &Job, name: &str, summary: &Value, seconds: Option<f64>, status: &str) -> Value {
    json!({
        "line": job.line + 1,
        "name": name,
        "scene": job.scene,
        "status": status,
        "placed": summary["placed"],
        "refused": summary["unplaced"],
        "non_collision": summary["plausibility"]["non_collision"],
        "contact": summary["plausibility"]["contact"],
        "plausible_use": summary["plausible_use"],
        "seconds": seconds,
    })
}

/// The summary as a text table.
fn table(rows: &[Value]) -> String {
    use std::fmt::Write;
    let mut s = format!(
        "{:<32} {:>6} {:>7} {:>13} {:>7} {:>9} {:>8}  {}\n",
        "scene", "placed", "refused", "non-collision", "contact", "plausible", "seconds", "status"
    );
    let num = |v: &Value, digits: usize| match v.as_f64() {
        Some(x) => format!("{x:.digits$}"),
        None => "-".into(),
    };
    for r in rows {
        let _ = writeln!(
            s,
            "{:<32} {:>6} {:>7} {:>13} {:>7} {:>9} {:>8}  {}",
            r["name"].as_str().unwrap_or("?"),
            num(&r["placed"], 0),
            num(&r["refused"], 0),
            num(&r["non_collision"], 3),
            num(&r["contact"], 3),
            num(&r["plausible_use"], 3),
            num(&r["seconds"], 1),
            r["status"].as_str().unwrap_or("?"),
        );
    }
    s
}
