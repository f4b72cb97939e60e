//! The `posa` binary: the editor when run alone, the headless commands otherwise.

mod cli;
#[cfg(feature = "editor")]
#[path = "../ui/mod.rs"]
mod ui;

fn main() -> std::process::ExitCode {
    cli::main()
}
