//! docs/cli.md is the command-line reference that `posa docs cli` generates from the clap
//! definitions: this test keeps the committed file equal to it, byte for byte. With
//! `POSA_UPDATE_DOCS=1` it rewrites the file instead.

use std::path::Path;
use std::process::Command;

#[test]
fn docs_cli_md_is_the_generated_reference() {
    let out = Command::new(env!("CARGO_BIN_EXE_posa"))
        .args(["docs", "cli"])
        .output()
        .expect("run posa docs cli");
    assert!(out.status.success(), "posa docs cli failed: {}", String::from_utf8_lossy(&out.stderr));
    let generated = String::from_utf8(out.stdout).expect("the reference is UTF-8");
    assert!(generated.contains("## `posa place`"), "the reference lacks `posa place`");
    assert!(!generated.contains("## `posa docs"), "the hidden `docs` command is documented");

    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/cli.md");
    if std::env::var_os("POSA_UPDATE_DOCS").is_some_and(|v| v == "1") {
        std::fs::write(&path, &generated).expect("write docs/cli.md");
        return;
    }
    let regenerate = "regenerate it with `POSA_UPDATE_DOCS=1 cargo test --release --test \
                      cli_reference` and commit it";
    let Ok(committed) = std::fs::read_to_string(&path) else {
        panic!("docs/cli.md is missing: {regenerate}");
    };
    if committed != generated {
        let line = committed
            .lines()
            .zip(generated.lines())
            .position(|(a, b)| a != b)
            .unwrap_or_else(|| committed.lines().count().min(generated.lines().count()));
        panic!(
            "docs/cli.md is not what `posa docs cli` prints (first difference at line {}): \
             {regenerate}",
            line + 1
        );
    }
}
