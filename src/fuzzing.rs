//! Entry points shared by the fuzz targets (`fuzz/`) and the regression tests that replay the
//! inputs they found (`tests/regression.rs`): each takes raw bytes and must return, never panic.

use std::io::Write;

fn with_file(data: &[u8], ext: &str, f: impl FnOnce(&std::path::Path)) {
    let dir = std::env::temp_dir().join(format!("posa-fuzz-{}", std::process::id()));
    let path = dir.join(format!("input.{ext}"));
    let written = std::fs::create_dir_all(&dir)
        .and_then(|_| std::fs::File::create(&path))
        .and_then(|mut file| file.write_all(data));
    if written.is_ok() {
        f(&path);
    }
}

/// Imports bytes as a scene file with extension `ext` (`obj`, `glb`, `gltf`, `ply`).
pub fn import_bytes(data: &[u8], ext: &str) {
    with_file(data, ext, |p| {
        let options = crate::scene::ImportOptions { max_triangles: 100_000, ..Default::default() };
        let _ = crate::scene::Scene::import(p, &options);
    });
}

/// Loads bytes as a SMPL-X `.npz` and, if that works, poses it.
pub fn load_smplx_bytes(data: &[u8]) {
    with_file(data, "npz", |p| {
        if let Ok(b) = crate::body::SmplxBody::load(p) {
            use crate::body::Body;
            let _ = b.pose(&crate::body::BodyParams::default());
        }
    });
}

/// Parses bytes as a pose file and, if that works, poses the default body with it.
pub fn pose_bytes(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(p) = crate::pose::Pose::from_json(std::path::Path::new("fuzz.json"), text) {
        use crate::body::Body;
        if let Ok(b) = crate::body::DefaultBody::bundled() {
            let _ = b.pose(&p.to_params());
        }
    }
}
