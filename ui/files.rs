//! File dialogs and file jobs off the UI thread: the system's dialogs (rfd) run on their own
//! thread and answer through a channel, with an in-app browser where they cannot open, behind
//! [`FilePicker`] so that tests pass paths directly; exports
//! run on their own thread too. The export writes the room and the people with the library's
//! exporter (atomic, validated by the tests with Khronos' validator).

use eframe::egui;
use glam::Vec3;
use posa::body::Body;
use posa::export::{MeshExport, Populated, write_populated};
use posa::features::contact_probability_color;
use posa::place::body_extras;
use posa::place::{Check, Terms};
use posa::scene::Scene;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

/// What a dialog is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dialog {
    /// Open a scene mesh.
    OpenScene,
    /// Open a project.
    OpenProject,
    /// Save the project under a new name.
    SaveProject,
    /// Export the populated scene.
    Export,
    /// Export the populated scene with each person a skinned mesh (a rigged, re-posable body).
    ExportSkinned,
    /// A clothed scan to bind to a body proxy.
    Scan,
    /// Body parameters (an SMPL-X fit's `.npz`, a params `.json`).
    Params,
    /// An SMPL-X model file that every body is made of.
    BodyModel,
    /// A motion capture (`.bvh`) whose frames become bodies.
    Capture,
}

/// Asks the user for paths. Implementations must not block: the answer comes later, through
/// [`FilePicker::poll`].
pub trait FilePicker {
    /// Starts a dialog.
    fn ask(&mut self, dialog: Dialog);
    /// Answers that arrived: the dialog and the chosen path (`None`: cancelled).
    fn poll(&mut self) -> Vec<(Dialog, Option<PathBuf>)>;
    /// Draws what the picker shows inside the window (the in-app file browser).
    fn show(&mut self, _ctx: &egui::Context) {}
    /// What the user should be told (that the system's dialog could not open), once each.
    fn notices(&mut self) -> Vec<String> {
        Vec::new()
    }
}

/// A dialog that answers `None` sooner than this never opened: rfd returns at once where
/// there is neither a desktop portal nor zenity, and no one cancels a dialog that fast.
const NATIVE_LEAST_OPEN: Duration = Duration::from_millis(300);

/// Shows a system dialog and waits for its answer (rfd's, or a test's).
pub type NativeDialog = Arc<dyn Fn(Dialog) -> Option<PathBuf> + Send + Sync>;

/// The system's dialogs (the xdg desktop portal or zenity on Linux), each on its own thread,
/// and the in-app file browser (egui_file) where they cannot open: no portal and no D-Bus
/// session under Xvfb, say, or `POSA_FILE_DIALOG=builtin`.
pub struct NativePicker {
    /// The system dialog; `None`: the in-app browser only.
    native: Option<NativeDialog>,
    pending: Vec<Receiver<(Dialog, Option<PathBuf>, Duration)>>,
    /// The open in-app browser and what it is for.
    browser: Option<(Dialog, egui_file::FileDialog)>,
    /// Dialogs waiting for the browser, which shows one at a time.
    queued: std::collections::VecDeque<Dialog>,
    ready: Vec<(Dialog, Option<PathBuf>)>,
    notices: Vec<String>,
    /// Where the browser starts (the working folder if none).
    start: Option<PathBuf>,
}

impl Default for NativePicker {
    fn default() -> Self {
        if std::env::var("POSA_FILE_DIALOG").is_ok_and(|v| v.eq_ignore_ascii_case("builtin")) {
            Self::builtin()
        } else {
            Self::with_native(Arc::new(rfd_dialog))
        }
    }
}

impl NativePicker {
    /// A picker that tries `native` first and falls back to the in-app browser.
    pub fn with_native(native: NativeDialog) -> Self {
        Self {
            native: Some(native),
            pending: Vec::new(),
            browser: None,
            queued: Default::default(),
            ready: Vec::new(),
            notices: Vec::new(),
            start: None,
        }
    }

    /// Starts the in-app browser in `dir`.
    #[cfg(test)]
    pub fn starting_in(mut self, dir: impl Into<PathBuf>) -> Self {
        self.start = Some(dir.into());
        self
    }

    /// A picker that shows only the in-app browser.
    pub fn builtin() -> Self {
        Self { native: None, ..Self::with_native(Arc::new(|_| None)) }
    }

    /// Opens the in-app browser for `dialog` (or queues it behind the one open).
    fn browse(&mut self, dialog: Dialog) {
        if self.browser.is_some() {
            self.queued.push_back(dialog);
            return;
        }
        let dir = self.start.clone().or_else(|| std::env::current_dir().ok()).unwrap_or_default();
        let (title, extensions, save_as): (&str, &[&str], Option<&str>) = match dialog {
            Dialog::OpenScene => ("Open a scene", &["glb", "gltf", "obj", "ply"], None),
            Dialog::OpenProject => ("Open a project", &["json"], None),
            Dialog::SaveProject => ("Save the project", &["json"], Some("room.posa.json")),
            Dialog::Scan => ("Add a clothed scan", &["glb", "gltf", "obj", "ply"], None),
            Dialog::Params => ("Add a body from parameters", &["npz", "json"], None),
            Dialog::BodyModel => ("Use an SMPL-X body model", &["npz"], None),
            Dialog::Capture => ("Add a body from motion capture", &["bvh"], None),
            Dialog::Export => {
                ("Export the populated scene", &["glb", "gltf"], Some("populated.glb"))
            }
            Dialog::ExportSkinned => (
                "Export the populated scene, people skinned",
                &["glb", "gltf"],
                Some("populated_skinned.glb"),
            ),
        };
        let mut d = match save_as {
            Some(name) => egui_file::FileDialog::save_file().default_filename(name),
            None => egui_file::FileDialog::open_file(),
        };
        let ext: Vec<String> = extensions.iter().map(|e| format!(".{e}")).collect();
        let ext2 = ext.clone();
        d = d
            .title(title)
            .initial_path(dir)
            .show_new_folder(false)
            .show_rename(false)
            .default_size([640.0, 420.0])
            .show_files_filter(Box::new(move |p: &std::path::Path| {
                let name = p.to_string_lossy().to_ascii_lowercase();
                ext.iter().any(|e| name.ends_with(e.as_str()))
            }))
            .filename_filter(Box::new(move |name: &str| {
                let name = name.to_ascii_lowercase();
                ext2.iter().any(|e| name.ends_with(e.as_str()))
            }));
        d.open();
        self.browser = Some((dialog, d));
    }
}

/// The system dialog for `dialog`, through rfd; blocks until it is answered.
fn rfd_dialog(dialog: Dialog) -> Option<PathBuf> {
    let d = rfd::FileDialog::new();
    match dialog {
        Dialog::OpenScene => d
            .set_title("Open a scene")
            .add_filter("Scenes", &["glb", "gltf", "obj", "ply"])
            .pick_file(),
        Dialog::OpenProject => {
            d.set_title("Open a project").add_filter("posa project", &["json"]).pick_file()
        }
        Dialog::SaveProject => d
            .set_title("Save the project")
            .add_filter("posa project", &["json"])
            .set_file_name("room.posa.json")
            .save_file(),
        Dialog::Scan => d
            .set_title("Add a clothed scan (bound to the selected pose as its proxy)")
            .add_filter("Meshes", &["glb", "gltf", "obj", "ply"])
            .pick_file(),
        Dialog::Params => d
            .set_title("Add a body from parameters (SMPL-X fit .npz or params .json)")
            .add_filter("Body parameters", &["npz", "json"])
            .pick_file(),
        Dialog::BodyModel => d
            .set_title("Use an SMPL-X body model (SMPLX_NEUTRAL.npz, MALE or FEMALE)")
            .add_filter("SMPL-X model", &["npz"])
            .pick_file(),
        Dialog::Capture => d
            .set_title("Add a body from motion capture (BVH)")
            .add_filter("BVH motion capture", &["bvh"])
            .pick_file(),
        Dialog::Export => d
            .set_title("Export the populated scene")
            .add_filter("glTF", &["glb", "gltf"])
            .set_file_name("populated.glb")
            .save_file(),
        Dialog::ExportSkinned => d
            .set_title("Export the populated scene, people skinned (rigged, re-posable)")
            .add_filter("glTF", &["glb", "gltf"])
            .set_file_name("populated_skinned.glb")
            .save_file(),
    }
}

impl FilePicker for NativePicker {
    fn ask(&mut self, dialog: Dialog) {
        let Some(native) = self.native.clone() else {
            self.browse(dialog);
            return;
        };
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            let t0 = Instant::now();
            let path = native(dialog);
            let _ = tx.send((dialog, path, t0.elapsed()));
        });
        self.pending.push(rx);
    }

    fn poll(&mut self) -> Vec<(Dialog, Option<PathBuf>)> {
        for (dialog, path, open) in take_ready(&mut self.pending) {
            if path.is_none() && open < NATIVE_LEAST_OPEN {
                // it never opened: this dialog and every later one use the in-app browser
                if self.native.take().is_some() {
                    self.notices.push(
                        "the system's file dialog could not open (no desktop portal or zenity): \
                         using posa's own file browser; files can also be dropped on the window"
                            .into(),
                    );
                }
                self.browse(dialog);
            } else {
                self.ready.push((dialog, path));
            }
        }
        std::mem::take(&mut self.ready)
    }

    fn show(&mut self, ctx: &egui::Context) {
        let Some((dialog, browser)) = self.browser.as_mut() else { return };
        let state = browser.show(ctx).state();
        let answer = match state {
            egui_file::State::Selected => Some(browser.path().map(PathBuf::from)),
            egui_file::State::Cancelled | egui_file::State::Closed => Some(None),
            egui_file::State::Open => None,
        };
        if let Some(path) = answer {
            self.ready.push((*dialog, path));
            self.browser = None;
            if let Some(next) = self.queued.pop_front() {
                self.browse(next);
            }
            ctx.request_repaint();
        }
    }

    fn notices(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notices)
    }
}

/// The answers of the background jobs in `jobs` that have finished; a job that finished or
/// whose thread went away leaves the list, the others stay for a later frame.
pub fn take_ready<T>(jobs: &mut Vec<Receiver<T>>) -> Vec<T> {
    let mut out = Vec::new();
    jobs.retain(|rx| match rx.try_recv() {
        Ok(a) => {
            out.push(a);
            false
        }
        Err(std::sync::mpsc::TryRecvError::Empty) => true,
        Err(_) => false,
    });
    out
}

/// A picker that answers from a queue of paths (the tests).
#[cfg(test)]
#[derive(Default)]
pub struct ScriptedPicker {
    /// The answers, in order; each dialog takes the first (none left: cancelled).
    pub answers: std::collections::VecDeque<PathBuf>,
    ready: Vec<(Dialog, Option<PathBuf>)>,
}

#[cfg(test)]
impl ScriptedPicker {
    /// A picker that answers the dialogs with these paths, in order.
    pub fn new(answers: impl IntoIterator<Item = PathBuf>) -> Self {
        Self { answers: answers.into_iter().collect(), ready: Vec::new() }
    }
}

#[cfg(test)]
impl FilePicker for ScriptedPicker {
    fn ask(&mut self, dialog: Dialog) {
        let a = self.answers.pop_front();
        self.ready.push((dialog, a));
    }

    fn poll(&mut self) -> Vec<(Dialog, Option<PathBuf>)> {
        std::mem::take(&mut self.ready)
    }
}

/// One person to export.
#[derive(Debug, Clone)]
pub struct ExportBody {
    /// Node name.
    pub name: String,
    /// The pose it came from.
    pub pose: String,
    /// Parameters.
    pub params: posa::body::BodyParams,
    /// Full-body vertices, world frame.
    pub vertices: Vec<Vec3>,
    /// Generated contact probability per vertex, if sampled.
    pub contact: Option<Vec<f32>>,
    /// Energy, if refined.
    pub terms: Option<Terms>,
    /// Check, if refined.
    pub check: Option<Check>,
    /// A clothed scan exported instead of the body.
    pub scan: Option<ExportScan>,
}

/// A clothed scan as exported: moved with its proxy.
#[derive(Debug, Clone)]
pub struct ExportScan {
    /// World vertices.
    pub positions: Vec<Vec3>,
    /// Triangles.
    pub triangles: Vec<[u32; 3]>,
    /// Base colour (linear RGBA).
    pub base_color: [f32; 4],
    /// Each vertex's own colour (sRGB).
    pub colors: Vec<[u8; 3]>,
    /// Its texture with one coordinate per vertex, where it has one.
    pub texture: Option<posa::export::PartTexture>,
    /// The scan's file.
    pub file: PathBuf,
}

/// Writes the populated scene on a thread; the receiver gets the outcome. With `skinned`,
/// every plain body is a skinned mesh (clothed scans stay as scanned).
pub fn export_in_background(
    path: PathBuf,
    scene: Arc<Scene>,
    body: Arc<dyn Body + Send + Sync>,
    people: Vec<ExportBody>,
    skinned: bool,
) -> Receiver<Result<String, String>> {
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let bodies: Vec<MeshExport> = people
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let mut extras =
                        body_extras(&*body, &p.pose, &p.params, p.terms.as_ref(), p.check.as_ref());
                    match &p.scan {
                        // the scan replaces its proxy in the file, as `posa place --scan` does
                        Some(s) => {
                            extras["scan"] = serde_json::json!(s.file);
                            // in its own colours and texture, as `posa populate --scan` writes it
                            let textured = s.texture.is_some();
                            MeshExport {
                                name: format!("{}_{i}", p.name),
                                positions: s.positions.clone(),
                                triangles: s.triangles.clone(),
                                colors: (!textured).then(|| s.colors.clone()),
                                base_color: if textured { s.base_color } else { [1.0; 4] },
                                extras: Some(serde_json::json!({ "posa": extras })),
                            }
                        }
                        None => MeshExport {
                            name: format!("{}_{i}", p.name),
                            positions: p.vertices.clone(),
                            triangles: body.faces().to_vec(),
                            colors: p
                                .contact
                                .as_ref()
                                .map(|c| c.iter().map(|&x| contact_probability_color(x)).collect()),
                            base_color: [1.0; 4],
                            extras: Some(serde_json::json!({ "posa": extras })),
                        },
                    }
                })
                .collect();
            let body_textures: Vec<Option<posa::export::PartTexture>> =
                people.iter().map(|p| p.scan.as_ref().and_then(|s| s.texture.clone())).collect();
            let body_skins = people
                .iter()
                .filter(|_| skinned)
                .map(|p| match p.scan {
                    Some(_) => Ok(None),
                    None => posa::export::BodySkin::of(&*body, &p.params)
                        .map(Some)
                        .map_err(|e| format!("exporting {}: {}: {e}", path.display(), p.name)),
                })
                .collect::<Result<Vec<_>, String>>()?;
            let populated = Populated {
                scene: Some(&scene),
                bodies: &bodies,
                body_textures: &body_textures,
                body_skins: &body_skins,
            };
            write_populated(&path, &populated)
                .map(|()| {
                    format!(
                        "exported {} to {}",
                        crate::ui::panels::people(bodies.len()),
                        path.display()
                    )
                })
                .map_err(|e| e.to_string())
        }))
        .unwrap_or_else(|_| Err(format!("exporting {} failed unexpectedly", path.display())));
        let _ = tx.send(r);
    });
    rx
}
