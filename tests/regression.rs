//! Inputs that once broke (or could break) an import entry point, replayed through the same
//! functions the fuzz targets call (`fuzz/`). Add every crash the fuzzers find to
//! `tests/regression/<target>/`; each must load or fail with an error, never panic.

use std::path::Path;

fn replay(target: &str, run: impl Fn(&[u8])) -> usize {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/regression").join(target);
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let data = std::fs::read(&path).unwrap();
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(&data)));
        assert!(result.is_ok(), "{} panicked", path.display());
        n += 1;
    }
    n
}

#[test]
fn scene_import_inputs_never_panic() {
    assert!(replay("import_obj", |d| posa::fuzzing::import_bytes(d, "obj")) > 0);
    assert!(replay("import_gltf", |d| posa::fuzzing::import_bytes(d, "glb")) > 0);
    assert!(replay("import_ply", |d| posa::fuzzing::import_bytes(d, "ply")) > 0);
}

#[test]
fn body_and_pose_inputs_never_panic() {
    assert!(replay("load_smplx", posa::fuzzing::load_smplx_bytes) > 0);
    assert!(replay("pose_json", posa::fuzzing::pose_bytes) > 0);
}
