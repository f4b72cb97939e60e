//! The editor (eframe/egui). For now a window that shows what is loaded: the scene (the demo
//! room by default) with its parts and classes, the default body, the pose library, and previews
//! of the room and of the chosen pose, rendered off the UI thread. The wgpu viewport and
//! placement arrive with their issues.

use eframe::egui;
use posa::body::{Body, DefaultBody};
use posa::pose::PoseLibrary;
use posa::render::{ViewDir, render_views, render_views_with};
use posa::scene::labels::CLASSES;
use posa::scene::{ImportOptions, Scene};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};

/// The scene the editor opens when none is given.
pub fn demo_room_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/demo_room.glb")
}

/// Opens the editor window on `scene` (the demo room if `None`); returns when it is closed.
pub fn run(scene: Option<PathBuf>) -> anyhow::Result<()> {
    let scene_path = scene.unwrap_or_else(demo_room_path);
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1280.0, 720.0])
            .with_title("posa"),
        ..Default::default()
    };
    eframe::run_native("posa", options, Box::new(|cc| Ok(Box::new(App::new(cc, scene_path)))))
        .map_err(|e| anyhow::anyhow!("cannot open the editor window: {e}"))
}

/// What the worker renders.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Job {
    Room,
    Pose(usize),
}

/// A preview made by the worker.
struct Preview {
    job: Job,
    image: egui::ColorImage,
}

struct App {
    scene: Option<Arc<Scene>>,
    scene_path: PathBuf,
    room_texture: Option<egui::TextureHandle>,
    body: Option<Arc<DefaultBody>>,
    library: PoseLibrary,
    errors: Vec<String>,
    selected: usize,
    requested: Option<usize>,
    texture: Option<(usize, egui::TextureHandle)>,
    to_worker: Sender<Job>,
    from_worker: Receiver<Result<Preview, String>>,
}

impl App {
    fn new(cc: &eframe::CreationContext<'_>, scene_path: PathBuf) -> Self {
        let mut errors = Vec::new();
        let scene = match Scene::import(&scene_path, &ImportOptions::default()) {
            Ok(s) => {
                errors.extend(s.warnings.iter().map(|w| format!("{}: {w}", scene_path.display())));
                Some(Arc::new(s))
            }
            Err(e) => {
                errors.push(e.to_string());
                None
            }
        };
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
        let (to_worker, jobs) = channel::<Job>();
        let (results, from_worker) = channel();
        {
            let body = body.clone();
            let scene = scene.clone();
            let poses = library.clone();
            let ctx = cc.egui_ctx.clone();
            std::thread::spawn(move || {
                while let Ok(mut job) = jobs.recv() {
                    // only the newest pose request matters
                    while let Ok(j) = jobs.try_recv() {
                        job = j;
                    }
                    let result =
                        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match job {
                            Job::Room => scene.as_deref().ok_or("no scene".into()).map(render_room),
                            Job::Pose(i) => body
                                .as_deref()
                                .ok_or("no body".to_string())
                                .and_then(|b| render_pose(b, &poses, i)),
                        }))
                        .unwrap_or_else(|_| Err("the preview worker panicked".into()));
                    if results.send(result).is_err() {
                        break;
                    }
                    ctx.request_repaint();
                }
            });
        }
        if scene.is_some() {
            let _ = to_worker.send(Job::Room);
        }
        let selected = library.poses().iter().position(|p| p.name == "sit_upright").unwrap_or(0);
        Self {
            scene,
            scene_path,
            room_texture: None,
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

fn render_room(scene: &Scene) -> Preview {
    let mut colors = vec![[180u8; 3]; scene.vertices.len()];
    for (t, tri) in scene.triangles.iter().enumerate() {
        let b = scene.parts[scene.triangle_part[t] as usize].base_color;
        let srgb = posa::render::linear_to_srgb8(b);
        for &i in tri {
            colors[i as usize] = srgb;
        }
    }
    let img = render_views_with(
        &scene.vertices,
        &scene.triangles,
        Some(&colors),
        &[ViewDir::Iso],
        560,
        true,
    );
    let image =
        egui::ColorImage::from_rgb([img.width() as usize, img.height() as usize], img.as_raw());
    Preview { job: Job::Room, image }
}

fn render_pose(body: &DefaultBody, library: &PoseLibrary, pose: usize) -> Result<Preview, String> {
    let p = library.poses().get(pose).ok_or("no such pose")?;
    let posed = body.pose(&p.to_params()).map_err(|e| e.to_string())?;
    let img =
        render_views(&posed.vertices, body.faces(), None, &[ViewDir::Front, ViewDir::Left], 360);
    let image =
        egui::ColorImage::from_rgb([img.width() as usize, img.height() as usize], img.as_raw());
    Ok(Preview { job: Job::Pose(pose), image })
}

impl eframe::App for App {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        while let Ok(result) = self.from_worker.try_recv() {
            match result {
                Ok(Preview { job: Job::Room, image }) => {
                    self.room_texture = Some(ui.ctx().load_texture(
                        "room-preview",
                        image,
                        egui::TextureOptions::LINEAR,
                    ));
                }
                Ok(Preview { job: Job::Pose(pose), image }) => {
                    let tex =
                        ui.ctx().load_texture("pose-preview", image, egui::TextureOptions::LINEAR);
                    self.texture = Some((pose, tex));
                }
                Err(e) => self.errors.push(e),
            }
        }
        if self.body.is_some() && self.requested != Some(self.selected) {
            self.requested = Some(self.selected);
            let _ = self.to_worker.send(Job::Pose(self.selected));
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
        egui::Panel::right("scene").resizable(true).default_size(300.0).show(ui, |ui| {
            ui.heading("Scene");
            match &self.scene {
                Some(scene) => {
                    ui.label(format!(
                        "{}: {} parts, {} triangles",
                        self.scene_path
                            .file_name()
                            .map(|f| f.to_string_lossy())
                            .unwrap_or_default(),
                        scene.parts.len(),
                        scene.triangles.len()
                    ));
                    ui.separator();
                    egui::ScrollArea::vertical().id_salt("parts").show(ui, |ui| {
                        egui::Grid::new("parts-grid").striped(true).show(ui, |ui| {
                            for p in &scene.parts {
                                ui.label(&p.name);
                                ui.label(CLASSES[p.label as usize]);
                                ui.end_row();
                            }
                        });
                    });
                }
                None => {
                    ui.colored_label(egui::Color32::RED, "no scene loaded");
                }
            }
        });
        egui::CentralPanel::default_margins().show(ui, |ui| {
            for e in &self.errors {
                ui.colored_label(egui::Color32::RED, e);
            }
            ui.small("Previews (software-rendered); the 3D viewport and placement come with their issues.");
            let avail = ui.available_size();
            ui.horizontal(|ui| {
                let half = egui::vec2(avail.x * 0.5 - 8.0, avail.y - 40.0);
                for tex in [self.room_texture.as_ref(), self.texture.as_ref().map(|t| &t.1)] {
                    match tex {
                        Some(tex) => {
                            let size = tex.size_vec2();
                            let scale = (half.x / size.x).min(half.y / size.y);
                            ui.image((tex.id(), size * scale));
                        }
                        None => {
                            ui.spinner();
                        }
                    }
                }
            });
            if let Some(p) = self.library.poses().get(self.selected) {
                ui.label(format!("{}: {}", p.name, p.description));
            }
        });
    }
}
