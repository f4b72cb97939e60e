//! The `posa` binary end to end.

use std::process::Command;

fn posa(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_posa")).args(args).output().expect("runs")
}

#[test]
fn body_pose_writes_a_glb_that_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.glb");
    let o = posa(&["body", "pose", "--pose", "sit_upright", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (doc, buffers, _) = gltf::import(&out).expect("a valid glTF");
    let mesh = doc.meshes().next().unwrap();
    let prim = mesh.primitives().next().unwrap();
    let reader = prim.reader(|b| Some(&buffers[b.index()]));
    assert_eq!(reader.read_positions().unwrap().count(), 13718);
    assert_eq!(reader.read_indices().unwrap().into_u32().count(), 27420 * 3);
    let node = doc.nodes().next().unwrap();
    assert_eq!(node.name(), Some("default_sit_upright"));
    let extras: serde_json::Value =
        serde_json::from_str(node.extras().as_ref().unwrap().get()).unwrap();
    assert_eq!(extras["posa"]["pose"], "sit_upright");
    assert_eq!(extras["posa"]["params"]["body_pose"].as_array().unwrap().len(), 21);
}

#[test]
fn body_pose_writes_obj_and_a_preview() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("k.obj");
    let png = dir.path().join("k.png");
    let o = posa(&[
        "body",
        "pose",
        "--pose",
        "kneel",
        "--ground",
        "--out",
        obj.to_str().unwrap(),
        "--preview",
        png.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (models, _) =
        tobj::load_obj(&obj, &tobj::LoadOptions { triangulate: true, ..Default::default() })
            .unwrap();
    assert_eq!(models[0].mesh.positions.len(), 13718 * 3);
    let min_y = models[0].mesh.positions.chunks(3).map(|p| p[1]).fold(f32::MAX, f32::min);
    assert!(min_y.abs() < 1e-4, "--ground puts the lowest point on y = 0, got {min_y}");
    let img = image::open(&png).unwrap();
    assert_eq!((img.width(), img.height()), (1200, 400));
}

#[test]
fn body_info_and_errors() {
    let o = posa(&["body", "info"]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("13718") && text.contains("MakeHuman"), "{text}");

    let o = posa(&["body", "pose", "--pose", "no_such", "--out", "/tmp/x.glb"]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no_such") && !err.contains("panicked"), "{err}");

    let o = posa(&["body", "pose", "--pose", "kneel", "--out", "/tmp/x.stl"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown extension"));

    let o = posa(&["body", "info", "--smplx", "/nonexistent/SMPLX_NEUTRAL.npz"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("SMPLX_NEUTRAL.npz"));
}

/// The exports pass the Khronos glTF validator with zero errors. CI installs it (`.ci/run`);
/// elsewhere the test says how to and passes only when it is absent outside CI.
#[test]
fn exports_pass_the_khronos_validator() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let script = root.join("tools/gltf/validate.mjs");
    if !root.join("tools/gltf/node_modules/gltf-validator").exists() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must install the validator: npm ci --prefix tools/gltf"
        );
        eprintln!("skipped: run `npm ci --prefix tools/gltf` to install the glTF validator");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for pose in ["sit_upright", "lie_side", "stand_t_pose"] {
        let out = dir.path().join(format!("{pose}.glb"));
        let o = posa(&["body", "pose", "--pose", pose, "--ground", "--out", out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        files.push(out);
    }
    let o = Command::new("node").arg(&script).args(&files).output().expect("node runs");
    let report = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "the validator found errors:\n{report}");
    assert_eq!(report.matches(": 0 errors").count(), files.len(), "{report}");
}

#[test]
fn scene_commands_on_the_demo_room() {
    let room = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes/demo_room.glb");
    let o = posa(&["scene", "info", room]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("70") && text.contains("mattress") && text.contains("sofa"), "{text}");

    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("room.glb");
    std::fs::copy(room, &copy).unwrap();
    let copy = copy.to_str().unwrap();
    let o = posa(&["sdf", copy, "--voxel", "0.05"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("grid:") && text.contains("inside:") && text.contains("per million"),
        "{text}"
    );
    assert!(text.contains("saved to") && dir.path().join("room.glb.sdf.npz").exists(), "{text}");
    let o = posa(&["sdf", copy, "--voxel", "0.05"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("read from the cache"), "{text}");
    let o = posa(&["sdf", copy, "--dim", "64", "--no-cache"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("grid:     64 x"), "64 points along the longest side: {text}");

    let out = dir.path().join("f.glb");
    let o = posa(&[
        "features",
        "--scene",
        copy,
        "--pose",
        "sit_upright",
        "--at",
        "3.15,0,3.82,3.14159",
        "--voxel",
        "0.04",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("sofa") && text.contains("floor"), "{text}");
    let (doc, buffers, _) = gltf::import(&out).unwrap();
    assert_eq!(doc.nodes().count(), 2);
    for mesh in doc.meshes() {
        let prim = mesh.primitives().next().unwrap();
        let reader = prim.reader(|b| Some(&buffers[b.index()]));
        assert_eq!(reader.read_colors(0).unwrap().into_rgb_u8().count(), 13718);
    }

    let o = posa(&[
        "features",
        "--scene",
        room,
        "--pose",
        "kneel",
        "--at",
        "1,2",
        "--out",
        "/tmp/x.glb",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--at takes four"));
}
