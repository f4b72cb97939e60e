//! The editor (eframe/egui with a wgpu viewport). An artist opens a room, drags people in from
//! the pose library, and a background worker samples a POSA feature map and settles each body
//! onto the seat, bed or floor while it is drawn; the room is then exported to glTF.
//!
//! Layers, data flowing one way: panels ([`panels`]) call the app's actions ([`app`]), which
//! edit the project document (the library's `posa::project`, with undo and autosave) and send
//! [`worker::Command`]s; the worker owns the library's heavy objects and answers with
//! [`worker::Event`]s; the app turns its state into plain draw data that the viewport
//! ([`viewport`]) renders offscreen with its own depth buffer.

pub mod app;
pub mod camera;
pub mod files;
pub mod panels;
pub mod picking;
pub mod script;
pub mod viewport;
pub mod worker;

#[cfg(test)]
mod tests;

use crate::cli::EditorArgs;
use eframe::egui;
use std::path::PathBuf;

/// The scene the editor opens when none is given.
pub fn demo_room_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/demo_room.glb")
}

/// Opens the editor window; returns when it is closed.
pub fn run(args: EditorArgs) -> anyhow::Result<()> {
    let (w, h) = args
        .size
        .split_once('x')
        .and_then(|(w, h)| Some((w.trim().parse::<f32>().ok()?, h.trim().parse::<f32>().ok()?)))
        .filter(|(w, h)| *w >= 320.0 && *h >= 240.0)
        .ok_or_else(|| {
            anyhow::anyhow!("--size {}: expected WIDTHxHEIGHT, e.g. 1280x720", args.size)
        })?;
    // everything in the editor needs the body: a broken build says so before a window opens
    posa::body::DefaultBody::bundled()
        .map_err(|e| anyhow::anyhow!("the bundled body did not load: {e}"))?;
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([w, h])
            .with_title("posa")
            .with_drag_and_drop(true),
        renderer: eframe::Renderer::Wgpu,
        ..Default::default()
    };
    let import = args.import()?;
    let scripted =
        args.screenshot.is_some() || args.frame_times.is_some() || args.populate.is_some();
    eframe::run_native(
        "posa",
        options,
        Box::new(move |cc| {
            let opts = app::Options {
                scene: args.scene.clone(),
                project: args.project.clone(),
                offer_recovery: !args.no_recovery && !scripted,
                body_model: args.smplx.clone(),
                import: import.clone(),
                // a scripted run drops them itself, and fails on a spec that names nothing
                place: if scripted { Vec::new() } else { args.place.clone() },
                autosave_interval: std::time::Duration::from_secs_f32(args.autosave_every),
                ..Default::default()
            };
            let app = app::App::new(cc, opts);
            if scripted {
                Ok(Box::new(script::Scripted::new(app, &args)))
            } else {
                Ok(Box::new(app))
            }
        }),
    )
    .map_err(|e| anyhow::anyhow!("cannot open the editor window: {e}"))
}
