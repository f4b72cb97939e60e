//! `posa batch`: a manifest of scenes populated in one run and in 4 shards gives the same files
//! byte for byte; a stopped run resumes; the summary lists every scene; bad manifests are
//! refused with the file and line.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn posa(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_posa")).args(args).output().expect("runs")
}

fn ok(args: &[&str]) -> String {
    let o = posa(args);
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{}\n{stdout}", String::from_utf8_lossy(&o.stderr));
    stdout
}

const DEMO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes/demo_room.glb");
const BEDROOM: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/rooms/bedroom.glb");

/// Five scenes (two rooms, different poses, options and seeds) and a comment.
fn manifest(dir: &Path) -> PathBuf {
    let lines = [
        "# the demo room and the bedroom".to_string(),
        format!(r#"{{"scene": "{DEMO}", "poses": ["sit_upright", "lie_back"], "seed": 1}}"#),
        format!(r#"{{"scene": "{BEDROOM}", "poses": ["sit_relaxed", "stand_wave"], "seed": 2}}"#),
        String::new(),
        format!(
            r#"{{"scene": "{DEMO}", "name": "demo varied", "poses": ["sit_upright", "stand_arms_down"], "vary": ["shape", "look"], "seed": 3}}"#
        ),
        format!(r#"{{"scene": "{BEDROOM}", "on": ["bed:1"], "seed": 4, "skinned": true}}"#),
        format!(r#"{{"scene": "{DEMO}", "poses": ["kneel"], "count": 2, "seed": 5}}"#),
    ];
    let path = dir.join("manifest.jsonl");
    std::fs::write(&path, lines.join("\n")).unwrap();
    path
}

/// Every scene output (not the summaries) in a folder, by file name.
fn outputs(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| !p.file_name().unwrap().to_string_lossy().starts_with("summary"))
        .map(|p| {
            (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap())
        })
        .collect()
}

#[test]
fn four_shards_give_a_single_runs_files_and_a_stopped_run_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = manifest(dir.path());
    let m = manifest.to_str().unwrap();
    let single = dir.path().join("single");
    let sharded = dir.path().join("sharded");
    let table = ok(&["batch", m, "--out", single.to_str().unwrap()]);
    // the shards as the Slurm array in deploy/ runs them, each task its own process
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/slurm/posa-batch.sh");
    for k in 0..4 {
        let o = Command::new("bash")
            .arg(&script)
            .args([m, sharded.to_str().unwrap()])
            .env("SLURM_ARRAY_TASK_ID", k.to_string())
            .env("SLURM_ARRAY_TASK_COUNT", "4")
            .env("POSA", env!("CARGO_BIN_EXE_posa"))
            .output()
            .expect("bash runs");
        assert!(o.status.success(), "shard {k}: {}", String::from_utf8_lossy(&o.stderr));
    }
    let (a, b) = (outputs(&single), outputs(&sharded));
    let names: Vec<&str> = a.keys().map(String::as_str).collect();
    assert_eq!(
        names,
        [
            "00002_demo_room.glb",
            "00002_demo_room.json",
            "00003_bedroom.glb",
            "00003_bedroom.json",
            "00005_demo_varied.glb",
            "00005_demo_varied.json",
            "00006_bedroom.glb",
            "00006_bedroom.json",
            "00007_demo_room.glb",
            "00007_demo_room.json",
        ]
    );
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (name, bytes) in &a {
        assert!(bytes == &b[name], "{name} differs between the single run and the shards");
    }

    // the summary: every scene with its figures and time, as JSON and as the table printed
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(single.join("summary.json")).unwrap()).unwrap();
    let rows = summary["scenes"].as_array().unwrap();
    assert_eq!(rows.len(), 5);
    assert_eq!(rows[4]["placed"], 2);
    for r in rows {
        assert_eq!(r["status"], "placed", "{r}");
        assert!(r["placed"].as_u64().unwrap() >= 1 && r["refused"].is_number(), "{r}");
        assert!(r["non_collision"].as_f64().unwrap() > 0.9, "{r}");
        assert!(r["seconds"].as_f64().unwrap() > 0.0, "{r}");
    }
    assert!(table.contains("non-collision") && table.contains("00006_bedroom"), "{table}");
    let each_shard: Vec<usize> = (0..4)
        .map(|k| {
            let p = sharded.join(format!("summary_{k}_of_4.json"));
            let v: serde_json::Value = serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap();
            v["scenes"].as_array().unwrap().len()
        })
        .collect();
    assert_eq!(each_shard, [2, 1, 1, 1]);
    // the skinned line wrote a skinned person
    let read = posa::export::read_exported(&single.join("00006_bedroom.glb")).unwrap();
    assert!(read.bodies().count() == 1 && read.bodies().all(|b| b.skinned));

    // a run stopped before its last scenes: resuming redoes only what is missing
    for f in ["00007_demo_room.json", "00007_demo_room.glb", "00005_demo_varied.json"] {
        std::fs::remove_file(sharded.join(f)).unwrap();
    }
    let resumed = ok(&["batch", m, "--out", sharded.to_str().unwrap(), "--resume"]);
    assert_eq!(resumed.matches("done before").count(), 3, "{resumed}");
    assert_eq!(resumed.lines().filter(|l| l.ends_with("  placed")).count(), 2, "{resumed}");
    assert_eq!(outputs(&sharded), a);
}

#[test]
fn bad_manifests_name_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let cases = [
        ("not JSON", "line 2: not JSON"),
        (r#"{"poses": ["sit_upright"]}"#, "line 2: `scene` (a path) is missing"),
        (r#"[1, 2]"#, "line 2: a line must be one JSON object"),
        (r#"{"scene": "x.glb", "out": "y.glb"}"#, "line 2: `out` is set by the batch"),
        (r#"{"scene": "x.glb", "poses": ["a"], "no_such_option": 3}"#, "--no-such-option"),
        (r#"{"scene": "x.glb", "poses": [{"a": 1}]}"#, "`poses` holds"),
    ];
    for (line, expected) in cases {
        let path = dir.path().join("bad.jsonl");
        std::fs::write(&path, format!("# a comment\n{line}\n")).unwrap();
        let o = posa(&["batch", path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{line}");
        assert!(stderr.contains("bad.jsonl") && stderr.contains(expected), "{line}: {stderr}");
        assert!(!out.exists() || std::fs::read_dir(&out).unwrap().next().is_none());
    }
    // an empty manifest, and a shard that is not K/N
    let path = dir.path().join("empty.jsonl");
    std::fs::write(&path, "# nothing\n\n").unwrap();
    let o = posa(&["batch", path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("lists no scene"));
    let o = posa(&["batch", path.to_str().unwrap(), "--out", "x", "--shard", "4/4"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("0 <= K < N"));

    // a scene that cannot be read fails alone: the others are placed, the summary says which
    let path = dir.path().join("mixed.jsonl");
    let missing = dir.path().join("missing.glb");
    std::fs::write(
        &path,
        format!(
            "{{\"scene\": \"{}\", \"poses\": [\"sit_upright\"]}}\n{{\"scene\": \"{DEMO}\", \"poses\": [\"sit_upright\"]}}\n",
            missing.display()
        ),
    )
    .unwrap();
    let o = posa(&["batch", path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(!o.status.success());
    assert!(stderr.contains("missing.glb") && stderr.contains("1 of 2 scenes failed"), "{stderr}");
    assert!(stdout.contains("failed") && out.join("00002_demo_room.glb").exists(), "{stdout}");
}

#[test]
fn the_kubernetes_job_runs_one_shard_per_index() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let job = std::fs::read_to_string(root.join("deploy/kubernetes/posa-batch.yaml")).unwrap();
    let field = |name: &str| -> usize {
        let line = job.lines().find(|l| l.trim_start().starts_with(name)).unwrap();
        line.split(':').nth(1).unwrap().trim().parse().unwrap()
    };
    let n = field("completions:");
    assert_eq!(field("parallelism:"), n);
    assert!(job.contains("completionMode: Indexed"));
    assert!(job.contains(&format!("--shard \"${{JOB_COMPLETION_INDEX}}/{n}\" --resume")), "{job}");
}
