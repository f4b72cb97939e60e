//! The editor (eframe/egui). For now a window that shows what is loaded: the default body, the
//! pose library, and a preview of the chosen pose rendered off the UI thread. The wgpu viewport,
//! scenes and placement arrive with their issues.

use eframe::egui;
use posa::body::{Body, DefaultBody};
use posa::pose::PoseLibrary;
use posa::render::{ViewDir, render_views};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};

/// Opens the editor window; returns when it is closed.
pub fn run() -> anyhow::Result<()> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1280.0, 720.0])
            .with_title("posa"),
        ..Default::default()
    };
    eframe::run_native("posa", options, Box::new(|cc| Ok(Box::new(App::new(cc)))))
        .map_err(|e| anyhow::anyhow!("cannot open the editor window: {e}"))
}

/// A preview render of one pose, made by the worker.
struct Preview {
    pose: usize,
    image: egui::ColorImage,
}

struct App {
    body: Option<Arc<DefaultBody>>,
    library: PoseLibrary,
    errors: Vec<String>,
    selected: usize,
    requested: Option<usize>,
    texture: Option<(usize, egui::TextureHandle)>,
    to_worker: Sender<usize>,
    from_worker: Receiver<Result<Preview, String>>,
}

impl App {
    fn new(cc: &eframe::CreationContext<'_>) -> Self {
        let mut errors = Vec::new();
        let body = match DefaultBody::bundled() {
            Ok(b) => Some(Arc::new(b)),
            Err(e) => {
                errors.push(e.to_string());
                None
            }
        };
        let library = PoseLibrary::bundled().unwrap_or_else(|e| {
            errors.push(e.to_string());
            PoseLibrary::default()
        });
        let (to_worker, jobs) = channel::<usize>();
        let (results, from_worker) = channel();
        if let Some(body) = body.clone() {
            let poses = library.clone();
            let ctx = cc.egui_ctx.clone();
            std::thread::spawn(move || {
                while let Ok(mut pose) = jobs.recv() {
                    // only the newest request matters
                    while let Ok(p) = jobs.try_recv() {
                        pose = p;
                    }
                    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        render_pose(&body, &poses, pose)
                    }))
                    .unwrap_or_else(|_| Err("the preview worker panicked".into()));
                    if results.send(result).is_err() {
                        break;
                    }
                    ctx.request_repaint();
                }
            });
        }
        let selected = library.poses().iter().position(|p| p.name == "sit_upright").unwrap_or(0);
        Self {
            body,
            library,
            errors,
            selected,
            requested: None,
            texture: None,
            to_worker,
            from_worker,
        }
    }
}

fn render_pose(body: &DefaultBody, library: &PoseLibrary, pose: usize) -> Result<Preview, String> {
    let p = library.poses().get(pose).ok_or("no such pose")?;
    let posed = body.pose(&p.to_params()).map_err(|e| e.to_string())?;
    let img =
        render_views(&posed.vertices, body.faces(), None, &[ViewDir::Front, ViewDir::Left], 480);
    let image =
        egui::ColorImage::from_rgb([img.width() as usize, img.height() as usize], img.as_raw());
    Ok(Preview { pose, image })
}

impl eframe::App for App {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        while let Ok(result) = self.from_worker.try_recv() {
            match result {
                Ok(p) => {
                    let tex = ui.ctx().load_texture(
                        "pose-preview",
                        p.image,
                        egui::TextureOptions::LINEAR,
                    );
                    self.texture = Some((p.pose, tex));
                }
                Err(e) => self.errors.push(e),
            }
        }
        if self.body.is_some() && self.requested != Some(self.selected) {
            self.requested = Some(self.selected);
            let _ = self.to_worker.send(self.selected);
        }

        egui::Panel::bottom("status").show(ui, |ui| {
            let status = match (&self.texture, self.requested) {
                (Some((shown, _)), Some(r)) if *shown == r => "ready".to_string(),
                _ => "rendering preview...".to_string(),
            };
            ui.label(status);
        });
        egui::Panel::left("library").resizable(true).default_size(280.0).show(ui, |ui| {
            ui.heading("Body");
            match &self.body {
                Some(b) => {
                    ui.label(format!(
                        "{}: {} vertices, {} joints",
                        b.name(),
                        b.vertex_count(),
                        b.joint_names().len()
                    ));
                    ui.small(&b.meta().attribution);
                }
                None => {
                    ui.colored_label(egui::Color32::RED, "no body loaded");
                }
            }
            ui.separator();
            ui.heading("Poses");
            egui::ScrollArea::vertical().show(ui, |ui| {
                for (i, p) in self.library.poses().iter().enumerate() {
                    ui.selectable_value(&mut self.selected, i, &p.name)
                        .on_hover_text(&p.description);
                }
            });
        });
        egui::CentralPanel::default_margins().show(ui, |ui| {
            for e in &self.errors {
                ui.colored_label(egui::Color32::RED, e);
            }
            if let Some(p) = self.library.poses().get(self.selected) {
                ui.heading(&p.name);
                ui.label(&p.description);
            }
            ui.label("No scene loaded yet: scenes, the 3D viewport and placement come with the next issues.");
            if let Some((_, tex)) = &self.texture {
                let size = tex.size_vec2();
                let avail = ui.available_size();
                let scale = (avail.x / size.x).min(avail.y / size.y).min(1.5);
                ui.image((tex.id(), size * scale));
            } else {
                ui.spinner();
            }
        });
    }
}
