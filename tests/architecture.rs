//! The library never depends on the editor's crates: no file of the library mentions them (the
//! binary's `main.rs` and `cli/` include `ui/`, which may).

use std::path::Path;

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn the_library_does_not_use_egui_wgpu_or_rfd() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    for f in files {
        let rel = f.strip_prefix(&src).unwrap();
        if rel == Path::new("main.rs") || rel.starts_with("cli") {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        for banned in [
            "egui::",
            "eframe::",
            "wgpu::",
            "rfd::",
            "winit::",
            "use egui",
            "use eframe",
            "use wgpu",
        ] {
            assert!(!text.contains(banned), "{} mentions {banned}", f.display());
        }
    }
}
