//! The project and its files: opening scenes and projects, saving, autosave and recovery,
//! exporting (on a thread), and the two loaders beside the worker: clothed scans and SMPL-X body
//! models, each read on a thread of its own and polled every frame.

use super::state::{App, FieldState, FittedScan, Message};
use crate::ui::files::{Dialog, ExportBody, export_in_background};
use crate::ui::worker::{Command, SAMPLE_SALT, SCENE_SLOT};
use glam::{Mat4, Quat, Vec3};
use posa::body::{Body, SmplxBody};
use posa::place::Scan;
use posa::project::{Project, autosave_path};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

impl App {
    /// Does what a dialog's answer asks.
    pub fn open_path(&mut self, dialog: Dialog, path: PathBuf) {
        match dialog {
            Dialog::OpenScene => self.open_scene(path),
            Dialog::OpenProject => self.open_project(path),
            Dialog::SaveProject => self.save_as(path),
            Dialog::Export => self.export(path, false),
            Dialog::ExportSkinned => self.export(path, true),
            Dialog::Scan => self.add_scan(path),
            Dialog::BodyModel => self.use_body_model(Some(path)),
            Dialog::Params => {
                self.add_params_body(path);
            }
            Dialog::Capture => {
                self.load_capture(path);
            }
        }
    }

    /// Opens a scene in a new project (a drop of a mesh file, the open dialog).
    pub fn open_scene(&mut self, path: PathBuf) {
        self.record("open scene");
        self.project = Project::new(path);
        self.project_path = None;
        self.saved = self.project.clone();
        self.views.clear();
        self.selected = None;
        self.selected_part = None;
        self.autosave.set_path(autosave_path(None, &self.project.scene));
        self.load_scene();
    }

    /// Opens a project file.
    pub fn open_project(&mut self, path: PathBuf) {
        match Project::load(&path) {
            Ok(p) => {
                self.record("open project");
                let scene_changed =
                    p.scene != self.project.scene || p.import != self.project.import;
                self.project = p;
                self.saved = self.project.clone();
                self.project_path = Some(path.clone());
                self.autosave.set_path(autosave_path(Some(&path), &self.project.scene));
                self.views.clear();
                self.selected = None;
                if scene_changed {
                    self.load_scene();
                }
                self.sync_views();
                self.sync_labels();
                self.tell(format!("opened {}", path.display()), false);
            }
            Err(e) => self.tell(e.to_string(), true),
        }
    }

    /// Saves the project where it was saved (asks where if never).
    pub fn save(&mut self) {
        match self.project_path.clone() {
            Some(p) => self.save_as(p),
            None => self.picker.ask(Dialog::SaveProject),
        }
    }

    /// Saves the project to `path`.
    pub fn save_as(&mut self, path: PathBuf) {
        match self.project.save(&path) {
            Ok(()) => {
                let _ = self.autosave.discard();
                self.project_path = Some(path.clone());
                self.saved = self.project.clone();
                self.autosave.set_path(autosave_path(Some(&path), &self.project.scene));
                self.tell(format!("saved {}", path.display()), false);
            }
            Err(e) => self.tell(e.to_string(), true),
        }
    }

    /// Exports the populated scene (on a thread), the people as skinned meshes if `skinned`.
    pub fn export(&mut self, path: PathBuf, skinned: bool) {
        let Some(scene) = self.scene.clone() else {
            self.tell("no scene to export", true);
            return;
        };
        let people = self
            .project
            .bodies
            .iter()
            .filter_map(|b| {
                let v = self.views.get(&b.id)?;
                let scan = self.scan_transform(b.id).map(|(s, m)| {
                    let world = s.vertices.iter().map(|p| m.transform_point3(*p)).collect();
                    crate::ui::files::ExportScan {
                        positions: world,
                        triangles: s.triangles.clone(),
                        base_color: s.base_color,
                        colors: s.colors.clone(),
                        texture: s.texture.clone().map(|texture| posa::export::PartTexture {
                            uvs: s.uvs.clone(),
                            texture,
                        }),
                        file: s.path.clone(),
                    }
                });
                Some(ExportBody {
                    scan,
                    name: b.name.clone(),
                    pose: b.pose.clone(),
                    params: v.params.clone(),
                    vertices: v.vertices.clone(),
                    contact: v.contact.clone(),
                    terms: v.terms,
                    check: v.check,
                })
            })
            .collect();
        self.exports.push(export_in_background(path, scene, self.body.clone(), people, skinned));
    }

    /// Asks for a file.
    pub fn ask(&mut self, dialog: Dialog) {
        self.picker.ask(dialog);
    }

    /// Autosaves when due, and asks for a frame when the next autosave is due: egui draws only
    /// on input, and an idle window must still autosave.
    pub fn autosave_tick(&mut self, ctx: &eframe::egui::Context) {
        let dirty = self.dirty();
        let now = Instant::now();
        if let Err(e) = self.autosave.maybe_save(&self.project, now, dirty) {
            self.tell(format!("autosave failed: {e}"), true);
        }
        if let Some(wait) = self.autosave.due_in(now, dirty) {
            ctx.request_repaint_after(wait.max(std::time::Duration::from_millis(200)));
        }
    }

    /// Accepts the offered recovery.
    pub fn accept_recovery(&mut self) {
        if let Some(r) = self.recovery.take() {
            self.record("recover");
            self.project = r.project;
            self.reload_if_changed();
            self.sync_views();
            self.sync_labels();
            self.tell(format!("recovered unsaved work from {}", r.path.display()), false);
        }
    }

    /// Declines the offered recovery (the autosave is removed).
    pub fn decline_recovery(&mut self) {
        if let Some(r) = self.recovery.take()
            && let Err(e) = r.discard()
        {
            self.tell(e.to_string(), true);
        }
    }

    /// Polls the editor's own jobs: finished exports, loaded scans and body models, the answers
    /// of file dialogs.
    pub(super) fn poll_jobs(&mut self) {
        for rx in &self.exports {
            if let Ok(r) = rx.try_recv() {
                match r {
                    Ok(m) => self.messages.push_back(Message {
                        text: m,
                        error: false,
                        at: Instant::now(),
                    }),
                    Err(m) => self.messages.push_back(Message {
                        text: m,
                        error: true,
                        at: Instant::now(),
                    }),
                }
            }
        }
        self.exports
            .retain(|rx| matches!(rx.try_recv(), Err(std::sync::mpsc::TryRecvError::Empty)));
        self.poll_scans();
        self.poll_capture();
        self.sync_body_model();
        for (dialog, path) in self.picker.poll() {
            if let Some(path) = path {
                self.open_path(dialog, path);
            }
        }
        for notice in self.picker.notices() {
            self.tell(notice, false);
        }
    }

    /// Asks the worker to open the project's scene.
    pub fn load_scene(&mut self) {
        let ticket = self.worker.tickets.bump(SCENE_SLOT);
        self.loaded = Some((self.project.scene.clone(), self.project.import.clone()));
        self.field = FieldState::Building(0.0);
        self.applied_labels.clear();
        self.worker.send(Command::LoadScene {
            path: self.project.scene.clone(),
            import: self.project.import_options(),
            labels: Vec::new(),
            ticket,
        });
    }

    /// Reads the scene with other import settings (up axis, scale; `None`: detect), as an edit
    /// that undo takes back; the field is built again, with its progress in the status bar.
    pub fn set_import(&mut self, import: posa::project::SceneImport) {
        if import == self.project.import {
            return;
        }
        self.record("scene units");
        self.project.import = import;
        self.load_scene();
    }

    /// Loads the scene again when the document names another file or other import settings
    /// than the field was made from (after an undo, a redo or a recovery).
    pub(super) fn reload_if_changed(&mut self) {
        let wanted = (self.project.scene.clone(), self.project.import.clone());
        if self.loaded.as_ref() != Some(&wanted) {
            self.load_scene();
        }
    }

    /// Loads a clothed scan and fits a body proxy to it (on a thread, about a second), then
    /// adds the proxy in the pose the scan has, in the middle of the view, with the scan bound
    /// to it. A scan no library pose fits (a prop, a costume) is bound to the selected pose
    /// instead, and the message says so.
    pub fn add_scan(&mut self, path: PathBuf) {
        let (tx, rx) = std::sync::mpsc::channel();
        let body = self.body.clone();
        let fallback = self.pose;
        self.tell(format!("fitting a body to {}...", path.display()), false);
        std::thread::spawn(move || {
            let scan = Scan::load(&path, &posa::scene::ImportOptions::default(), Vec3::ZERO)
                .map_err(|e| e.to_string());
            let fit = scan.as_ref().map_err(|e| e.clone()).and_then(|scan| {
                let prior = posa::fit::PosePrior::bundled().map_err(|e| e.to_string())?;
                let settings = posa::fit::ScanFitSettings::default();
                let fitter =
                    posa::fit::ScanFitter::new(body.as_ref(), &prior, settings.body_points)
                        .map_err(|e| e.to_string())?;
                fitter
                    .fit(&path, &scan.vertices, &scan.triangles, &settings, &mut |_| {})
                    .map_err(|e| e.to_string())
            });
            let _ = tx.send(FittedScan { path, fallback, scan, fit });
        });
        self.fit_jobs.push(rx);
    }

    /// Adds the bodies of the scans fitted since the last call.
    fn poll_fitted_scans(&mut self) {
        for done in crate::ui::files::take_ready(&mut self.fit_jobs) {
            let FittedScan { path, fallback, scan, fit } = done;
            let scan = match scan {
                Ok(scan) => scan,
                Err(e) => {
                    self.tell(e, true);
                    continue;
                }
            };
            let stem =
                path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            self.scans.insert(path.clone(), Arc::new(scan));
            for v in self.views.values_mut() {
                v.mesh = None;
            }
            let at = self.surface_under(self.view_rect.center()).unwrap_or(self.camera.target);
            let yaw = self.camera.yaw;
            match fit {
                Ok(fit) => {
                    let Ok(posed) = self.body.pose(&fit.params) else { continue };
                    let anchor = Some(posed.body_joints[0]);
                    let orient = Some(fit.params.global_orient);
                    let Some(id) = self.add_body_with(
                        stem.clone(),
                        path.display().to_string(),
                        fit.params.clone(),
                        at,
                        yaw,
                    ) else {
                        continue;
                    };
                    if let Some(b) = self.project.body_mut(id) {
                        b.scan = Some(posa::project::ScanBinding {
                            path: path.clone(),
                            offset: Vec3::ZERO,
                            anchor,
                            orient,
                        });
                    }
                    self.tell(
                        format!(
                            "{stem}: a body fitted from {} ({:.0} mm from scan to body on average)",
                            fit.start,
                            fit.error.mean_scan_to_body * 1000.0
                        ),
                        false,
                    );
                }
                Err(e) => {
                    let pose = self.library.poses().get(fallback).map(|p| p.name.clone());
                    self.tell(
                        format!(
                            "{e}: bound to the selected pose `{}` instead",
                            pose.unwrap_or_default()
                        ),
                        true,
                    );
                    self.bind_to_pose(&path, fallback, at, yaw);
                }
            }
        }
    }

    /// Adds a body of library pose `pose` with the loaded scan at `path` bound to it.
    fn bind_to_pose(&mut self, path: &std::path::Path, pose: usize, at: Vec3, yaw: f32) {
        let Some(id) = self.add_body(pose, at, yaw) else { return };
        let anchor = self.project.body(id).and_then(|b| self.bind_pelvis(b));
        if let Some(b) = self.project.body_mut(id) {
            b.scan = Some(posa::project::ScanBinding {
                path: path.to_path_buf(),
                offset: Vec3::ZERO,
                anchor,
                orient: None,
            });
            b.name = format!(
                "{} ({})",
                b.name,
                path.file_stem().map(|s| s.to_string_lossy()).unwrap_or_default()
            );
        }
    }

    /// Loads a scan file on a thread (unless it is loaded).
    fn load_scan(&mut self, path: PathBuf) {
        if self.scans.contains_key(&path) {
            return;
        }
        let (tx, rx) = std::sync::mpsc::channel();
        let options = posa::scene::ImportOptions::default();
        std::thread::spawn(move || {
            let r = Scan::load(&path, &options, Vec3::ZERO).map_err(|e| e.to_string());
            let _ = tx.send((path, r));
        });
        self.scan_jobs.push(rx);
    }

    /// Reads a motion capture on a thread; once in, its middle frame is added as a body and
    /// the library offers its other frames.
    pub fn load_capture(&mut self, path: PathBuf) {
        let (tx, rx) = std::sync::mpsc::channel();
        self.tell(format!("reading {}", path.display()), false);
        std::thread::spawn(move || {
            let r = posa::pose::bvh::Bvh::load(&path).map_err(|e| e.to_string()).and_then(|bvh| {
                if bvh.frames.is_empty() {
                    return Err(format!("{}: the capture has no frames", path.display()));
                }
                let map =
                    posa::pose::retarget::JointMap::of(&bvh, &path).map_err(|e| e.to_string())?;
                let frame = bvh.frames.len() / 2;
                Ok(super::state::LoadedCapture { path, bvh, map, frame })
            });
            let _ = tx.send(r);
        });
        self.capture_job = Some(rx);
    }

    /// Takes a capture read since the last call.
    fn poll_capture(&mut self) {
        let Some(rx) = &self.capture_job else { return };
        match rx.try_recv() {
            Ok(Ok(c)) => {
                self.capture_job = None;
                self.capture = Some(c);
                self.add_capture_frame();
            }
            Ok(Err(e)) => {
                self.capture_job = None;
                self.tell(e, true);
            }
            Err(std::sync::mpsc::TryRecvError::Empty) => {}
            Err(std::sync::mpsc::TryRecvError::Disconnected) => self.capture_job = None,
        }
    }

    /// Adds the loaded capture's current frame as a body in the middle of the view (refined
    /// like any new body); `None` when there is no capture or the frame cannot be retargeted.
    pub fn add_capture_frame(&mut self) -> Option<u64> {
        let c = self.capture.as_ref()?;
        let stem = c.path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let name = format!("{stem}_f{:05}", c.frame);
        let pose = posa::pose::retarget::pose_from_frame(
            &c.bvh,
            &c.map,
            c.frame,
            posa::pose::retarget::CaptureUp::Y,
            &*self.body,
            &c.path,
            &name,
        );
        let source = format!("{}#frame{}", c.path.display(), c.frame);
        match pose {
            Ok(p) => {
                let mut params = p.to_params();
                params.betas = self.betas.to_vec();
                let at = self.surface_under(self.view_rect.center()).unwrap_or(self.camera.target);
                let yaw = self.camera.yaw;
                self.add_body_with(name, source, params, at, yaw)
            }
            Err(e) => {
                self.tell(e.to_string(), true);
                None
            }
        }
    }

    /// Takes the scans loaded or fitted since the last call and loads the ones the project
    /// names that are not loaded yet.
    fn poll_scans(&mut self) {
        self.poll_fitted_scans();
        for (path, r) in crate::ui::files::take_ready(&mut self.scan_jobs) {
            match r {
                Ok(scan) => {
                    self.scans.insert(path.clone(), Arc::new(scan));
                    for v in self.views.values_mut() {
                        v.mesh = None;
                    }
                }
                Err(e) => {
                    self.tell(e, true);
                }
            }
        }
        // scans the project names (opened, undone to) that are not loaded yet
        let wanted: Vec<PathBuf> = self
            .project
            .bodies
            .iter()
            .filter_map(|b| b.scan.as_ref().map(|s| s.path.clone()))
            .filter(|p| !self.scans.contains_key(p))
            .collect();
        for p in wanted {
            if self.scan_jobs.is_empty() && !self.failed_scans.contains(&p) {
                self.failed_scans.push(p.clone());
                self.load_scan(p);
            }
        }
    }

    /// Makes the body model the project's: loads its SMPL-X file on a thread (the bodies keep
    /// the body they have until it is in), or goes back to the default body. A file the user
    /// chose ([`App::use_body_model`]) becomes part of the project only once it loaded.
    pub(super) fn sync_body_model(&mut self) {
        if let Some(rx) = &self.body_job {
            match rx.try_recv() {
                Ok((path, Ok(body))) => {
                    self.body_job = None;
                    let asked = self.asked_body_model.as_ref() == Some(&path);
                    if asked {
                        self.asked_body_model = None;
                        self.record("use SMPL-X bodies");
                        self.project.body_model = Some(path.clone());
                    }
                    if self.project.body_model.as_ref() == Some(&path) {
                        let n = body.vertex_count();
                        self.set_body(Arc::new(body), Some(path.clone()));
                        self.tell(
                            format!("bodies are now {} ({n} vertices)", path.display()),
                            false,
                        );
                    }
                }
                Ok((path, Err(e))) => {
                    self.body_job = None;
                    if self.asked_body_model.as_ref() == Some(&path) {
                        self.asked_body_model = None;
                    } else {
                        self.failed_body_models.push(path);
                    }
                    self.tell(e, true);
                }
                Err(std::sync::mpsc::TryRecvError::Empty) => return,
                Err(std::sync::mpsc::TryRecvError::Disconnected) => self.body_job = None,
            }
        }
        let want = match &self.asked_body_model {
            Some(p) => Some(p.clone()),
            None if self.project.body_model == self.body_model => return,
            None => self.project.body_model.clone(),
        };
        match want {
            None => {
                let default = self.default_body.clone();
                self.set_body(default, None);
            }
            Some(path) => {
                if self.failed_body_models.contains(&path) || self.body_job.is_some() {
                    return;
                }
                let (tx, rx) = std::sync::mpsc::channel();
                let p = path.clone();
                std::thread::spawn(move || {
                    let r = SmplxBody::load(&p).map_err(|e| e.to_string());
                    let _ = tx.send((p, r));
                });
                self.body_job = Some(rx);
                self.status = format!("loading the body model {}", path.display());
            }
        }
    }

    /// Makes every body of `body` (loaded from `file`; none for the default body): the worker
    /// runs the model on it, and the views are posed again.
    pub fn set_body(&mut self, body: Arc<dyn Body>, file: Option<PathBuf>) {
        self.body = body.clone();
        self.body_model = file;
        // results of jobs for the old body are stale: new tickets drop them
        let ids: Vec<u64> = self.views.keys().copied().collect();
        for id in ids {
            self.worker.tickets.bump(id);
            self.worker.tickets.bump(id ^ SAMPLE_SALT);
        }
        self.views.clear();
        self.worker.send(Command::SetBody { body: crate::ui::worker::BodyModel(body) });
        self.sync_views();
        // other bodies stand and sit differently: each settles again from where it is
        let ids: Vec<u64> = self.project.bodies.iter().map(|b| b.id).collect();
        for id in ids {
            self.refine(id);
        }
    }

    /// The SMPL-X file the bodies are made of (none: the default body), and whether the
    /// project's is still loading.
    pub fn body_model(&self) -> (Option<&std::path::Path>, bool) {
        (self.body_model.as_deref(), self.body_job.is_some())
    }

    /// The default body's attribution (its data's licence and source).
    pub fn default_body_attribution(&self) -> &str {
        &self.default_body.meta().attribution
    }

    /// Makes every body of an SMPL-X model file (an undoable edit, made once the file has
    /// loaded; a file that does not load is reported and changes nothing), or with `None` goes
    /// back to the default body.
    pub fn use_body_model(&mut self, path: Option<PathBuf>) {
        match path {
            Some(p) => {
                if self.project.body_model.as_ref() == Some(&p) {
                    return;
                }
                self.failed_body_models.retain(|f| *f != p);
                self.asked_body_model = Some(p);
            }
            None => {
                self.asked_body_model = None;
                if self.project.body_model.is_none() {
                    return;
                }
                self.record("use the default body");
                self.project.body_model = None;
            }
        }
        self.sync_body_model();
    }

    /// The motion that takes a scan from the frame of its proxy as bound (the pose-library
    /// pose with the body's shape, at the library's place) to the body as it is drawn.
    pub(crate) fn scan_transform(&self, id: u64) -> Option<(Arc<Scan>, Mat4)> {
        let b = self.project.body(id)?;
        let binding = b.scan.as_ref()?;
        let scan = self.scans.get(&binding.path)?.clone();
        let v = self.views.get(&id)?;
        let at_bind = match binding.anchor {
            Some(a) => a,
            None => self.bind_pelvis(b)?,
        };
        let r_bind = Quat::from_scaled_axis(match binding.orient {
            Some(o) => o,
            None => self.library.resolve(&b.pose).ok()?.global_orient,
        });
        let r_now = Quat::from_scaled_axis(v.params.global_orient);
        let placed = Mat4::from_translation(v.pivot)
            * Mat4::from_quat(r_now * r_bind.inverse())
            * Mat4::from_translation(-at_bind)
            * Mat4::from_translation(binding.offset);
        Some((scan, Self::body_transform(v) * placed))
    }

    /// The pelvis of a body's proxy in the frame a scan is bound in: its pose-library pose with
    /// its shape, made of the current body model, at the model's origin.
    fn bind_pelvis(&self, b: &posa::project::ProjectBody) -> Option<Vec3> {
        let mut bound = self.library.resolve(&b.pose).ok()?.to_params();
        bound.betas = b.params.betas.clone();
        Some(self.body.pose(&bound).ok()?.body_joints[0])
    }
}
