//! File dialogs and file jobs off the UI thread: the dialogs (rfd) run on their own thread and
//! answer through a channel, behind [`FilePicker`] so that tests pass paths directly; exports
//! run on their own thread too. The export writes the room and the people with the library's
//! exporter (atomic, validated by the tests with Khronos' validator).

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
    /// A clothed scan to bind to a body proxy.
    Scan,
    /// Body parameters (an SMPL-X fit's `.npz`, a params `.json`).
    Params,
    /// An SMPL-X model file that every body is made of.
    BodyModel,
}

/// Asks the user for paths. Implementations must not block: the answer comes later, through
/// [`FilePicker::poll`].
pub trait FilePicker {
    /// Starts a dialog.
    fn ask(&mut self, dialog: Dialog);
    /// Answers that arrived: the dialog and the chosen path (`None`: cancelled).
    fn poll(&mut self) -> Vec<(Dialog, Option<PathBuf>)>;
}

/// The native dialogs (xdg portal on Linux), each on its own thread.
#[derive(Default)]
pub struct NativePicker {
    pending: Vec<Receiver<(Dialog, Option<PathBuf>)>>,
}

impl FilePicker for NativePicker {
    fn ask(&mut self, dialog: Dialog) {
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            let d = rfd::FileDialog::new();
            let path = match dialog {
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
                Dialog::Export => d
                    .set_title("Export the populated scene")
                    .add_filter("glTF", &["glb", "gltf"])
                    .set_file_name("populated.glb")
                    .save_file(),
            };
            let _ = tx.send((dialog, path));
        });
        self.pending.push(rx);
    }

    fn poll(&mut self) -> Vec<(Dialog, Option<PathBuf>)> {
        take_ready(&mut self.pending)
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
    /// The scan's file.
    pub file: PathBuf,
}

/// Writes the populated scene on a thread; the receiver gets the outcome.
pub fn export_in_background(
    path: PathBuf,
    scene: Arc<Scene>,
    body: Arc<dyn Body + Send + Sync>,
    people: Vec<ExportBody>,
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
                            MeshExport {
                                name: format!("{}_{i}", p.name),
                                positions: s.positions.clone(),
                                triangles: s.triangles.clone(),
                                colors: None,
                                base_color: s.base_color,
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
            write_populated(&path, &Populated { scene: Some(&scene), bodies: &bodies })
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
