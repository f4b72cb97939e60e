//! The editor's state and its frame: the project document with undo/redo and autosave, the
//! views of the bodies (posed meshes, live motion from the worker, colours), the camera, and
//! the handling of the worker's events. Panels live in [`crate::ui::panels`], the 3D view's
//! drawing in [`crate::ui::viewport`].

use super::camera::OrbitCamera;
use super::files::{Dialog, ExportBody, FilePicker, NativePicker, export_in_background};
use super::viewport::lod::{self, BodyLod, Detail};
use super::viewport::mesh::{SceneColors, colored_mesh, scene_mesh};
use super::viewport::{self, MeshData};
use super::worker::{
    Command, Event, MapSample, Other, POPULATE_SLOT, SAMPLE_SALT, SCENE_SLOT, Worker,
};
use eframe::egui;
use glam::{Mat4, Quat, Vec3};
use posa::body::{Body, BodyParams, DefaultBody, SmplxBody};
use posa::bvh::TriangleBvh;
use posa::features::{
    FeatureMap, class_color, contact_color, contact_probability_color, generated_class_color,
};
use posa::place::populate::{Outcome, Placed, Request};
use posa::place::{Check, Rigid, Scan, Terms};
use posa::pose::PoseLibrary;
use posa::project::{Autosave, History, Project, Recovery, autosave_path, recovery};
use posa::scene::Scene;
use posa::scene::labels::{CLASSES, class_id};
use std::collections::{HashMap, VecDeque};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

/// How bodies are coloured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColorMode {
    /// The generated contact probability (blue to pink, the paper's figures).
    Contact,
    /// The generated class of vertices likely in contact.
    GeneratedClass,
    /// Observed contact with the scene (within 5 cm).
    ObservedContact,
    /// The class of the scene touched.
    ObservedClass,
    /// Skin.
    Plain,
}

impl ColorMode {
    /// All modes, in menu order.
    pub const ALL: [ColorMode; 5] = [
        ColorMode::Contact,
        ColorMode::GeneratedClass,
        ColorMode::ObservedContact,
        ColorMode::ObservedClass,
        ColorMode::Plain,
    ];

    /// Its name in menus.
    pub fn label(self) -> &'static str {
        match self {
            ColorMode::Contact => "Generated contact",
            ColorMode::GeneratedClass => "Generated class",
            ColorMode::ObservedContact => "Observed contact",
            ColorMode::ObservedClass => "Observed class",
            ColorMode::Plain => "Plain",
        }
    }
}

/// What a body is doing.
#[derive(Debug, Clone, PartialEq)]
pub enum BodyState {
    /// At rest.
    Idle,
    /// The worker is refining it (since when).
    Refining(Instant),
    /// The last refinement failed.
    Failed(String),
}

/// The editor's view of one body: what is drawn and what is known about it.
pub struct BodyView {
    /// The parameters the mesh is posed with.
    pub params: BodyParams,
    /// The map seed the colours belong to.
    pub map_seed: u64,
    /// The full body at `params`.
    pub vertices: Vec<Vec3>,
    /// Its pelvis joint (what it turns about).
    pub pivot: Vec3,
    /// A motion drawn on top (a drag, the worker's intermediate states).
    pub live: Rigid,
    /// The generated contact probability per vertex.
    pub contact: Option<Vec<f32>>,
    /// The generated class per vertex.
    pub class: Option<Vec<u8>>,
    /// The observed feature map at `params`.
    pub observed: Option<FeatureMap>,
    /// Energy of the last refinement.
    pub terms: Option<Terms>,
    /// Check of the last refinement.
    pub check: Option<Check>,
    /// Scene classes touched.
    pub touches: Vec<(String, usize)>,
    /// Other placements found, with energies.
    pub alternatives: Vec<(BodyParams, f32)>,
    /// Which alternative is shown (0: the best).
    pub alternative: usize,
    /// The strip of sampled maps to choose from.
    pub strip: Vec<(MapSample, egui::TextureHandle)>,
    /// State.
    pub state: BodyState,
    /// The ticket of its running refinement.
    pub ticket: u64,
    mesh: Option<(ColorMode, Detail, Arc<MeshData>)>,
}

/// A drag in the viewport.
#[derive(Debug, Clone)]
enum Drag {
    /// Orbiting (or panning with shift).
    Camera,
    /// Moving a body along the surface under the cursor.
    Body { id: u64, before: Project, grab: Vec3 },
    /// Turning a body with the ring handle.
    Turn { id: u64, before: Project, start_angle: f32, start: Rigid },
    /// A pose from the library dragged into the view.
    NewBody { pose: usize },
}

/// A message shown to the user.
#[derive(Debug, Clone)]
pub struct Message {
    /// The text.
    pub text: String,
    /// Whether it is an error.
    pub error: bool,
    /// When it came.
    pub at: Instant,
}

/// Options the editor starts with.
pub struct Options {
    /// The scene to open (the demo room if none and no project).
    pub scene: Option<PathBuf>,
    /// A project to open.
    pub project: Option<PathBuf>,
    /// How files are asked for.
    pub picker: Box<dyn FilePicker>,
    /// Offer to recover autosaved work.
    pub offer_recovery: bool,
    /// An SMPL-X model file the bodies are made of (the project's, if none).
    pub body_model: Option<PathBuf>,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            scene: None,
            project: None,
            picker: Box::new(NativePicker::default()),
            offer_recovery: true,
            body_model: None,
        }
    }
}

/// Where the SDF stands.
#[derive(Debug, Clone, PartialEq)]
pub enum FieldState {
    /// No scene.
    None,
    /// Building (fraction).
    Building(f32),
    /// Ready.
    Ready,
}

/// The editor.
pub struct App {
    /// The document.
    pub project: Project,
    /// Where it is saved.
    pub project_path: Option<PathBuf>,
    /// The document as last saved or opened.
    saved: Project,
    /// Undo/redo.
    pub history: History,
    autosave: Autosave,
    /// Offered recovery of autosaved work.
    pub recovery: Option<Recovery>,
    /// The scene (from the worker).
    pub scene: Option<Arc<Scene>>,
    bvh: Option<Arc<TriangleBvh>>,
    scene_mesh: Option<Arc<MeshData>>,
    /// The scene's box, kept with the scene: the view needs it every frame.
    scene_bounds: (Vec3, Vec3),
    scene_generation: u64,
    /// Classes of the parts as imported (before hand fixes).
    original_labels: Vec<u8>,
    /// Hand fixes already sent to the worker (part name -> class).
    applied_labels: HashMap<String, u8>,
    /// Field state.
    pub field: FieldState,
    /// The body model every body is made of: the default body, or the project's SMPL-X model
    /// once loaded.
    pub body: Arc<dyn Body>,
    /// The default body (the model's own; kept for switching back).
    default_body: Arc<DefaultBody>,
    /// The SMPL-X file `body` was loaded from (none: the default body).
    body_model: Option<PathBuf>,
    /// A body model file being loaded on a thread.
    body_job: Option<Receiver<(PathBuf, Result<SmplxBody, String>)>>,
    /// Body model files of the project that failed to load (not tried again every frame).
    failed_body_models: Vec<PathBuf>,
    /// A body model file the user chose, loading: it joins the project once loaded.
    asked_body_model: Option<PathBuf>,
    /// The body's coarse mesh for far bodies (none if the hierarchy asset did not load).
    body_lod: Option<BodyLod>,
    /// The pose library.
    pub library: PoseLibrary,
    /// Views per body id.
    pub views: HashMap<u64, BodyView>,
    /// The selected body.
    pub selected: Option<u64>,
    /// The selected scene part.
    pub selected_part: Option<usize>,
    hovered_part: Option<usize>,
    hovered_body: Option<u64>,
    /// The camera.
    pub camera: OrbitCamera,
    drag: Option<Drag>,
    /// How bodies are coloured.
    pub color_mode: ColorMode,
    /// How the scene is coloured.
    pub scene_colors: SceneColors,
    /// Draw the floor grid.
    pub show_grid: bool,
    /// Cut away the walls between the camera and the room.
    pub cutaway: bool,
    /// Show timings in the status bar and inspector (tests turn them off for snapshots).
    pub show_timings: bool,
    /// Paint the panels' background: for hosts that do not clear the frame with
    /// `App::clear_color` (egui_kittest clears to transparent); eframe does, so it is off.
    pub paint_background: bool,
    /// Refine poses too (slower).
    pub optimise_pose: bool,
    /// The pose selected in the library.
    pub pose: usize,
    /// Shape of new bodies (standard deviations).
    pub betas: Vec<f32>,
    /// Maps per strip.
    pub strip_size: usize,
    /// Population settings: count, poses, seed.
    pub populate_count: usize,
    /// Poses populated (indices into the library).
    pub populate_poses: Vec<bool>,
    /// Seed of the population.
    pub populate_seed: u64,
    /// A running population: (ticket, done, of).
    pub populating: Option<(u64, usize, usize)>,
    /// The worker.
    pub worker: Worker,
    /// What the worker is doing.
    pub status: String,
    /// Messages (newest last).
    pub messages: VecDeque<Message>,
    picker: Box<dyn FilePicker>,
    /// Scan files already tried (not loaded again every frame when they fail).
    failed_scans: Vec<PathBuf>,
    exports: Vec<Receiver<Result<String, String>>>,
    /// Clothed scans by file (loaded on a thread, shared by the bodies bound to them).
    scans: HashMap<PathBuf, Arc<Scan>>,
    scan_jobs: Vec<Receiver<(PathBuf, Result<Scan, String>)>>,
    /// Scans asked for whose body is added once they are loaded (the pose to bind them to).
    pending_scans: Vec<(PathBuf, usize)>,
    /// Show the help window.
    pub show_help: bool,
    /// Frame times of the UI thread (ms), newest last.
    pub frame_ms: VecDeque<f32>,
    /// Refinements finished (tests wait for them).
    pub refinements: usize,
    next_mesh_id: u64,
    mesh_ids: HashMap<u64, u64>,
    view_rect: egui::Rect,
    drop_pos: Option<egui::Pos2>,
}

const BODY_MESH_BASE: u64 = 1 << 32;
/// A body's extent for its level of detail (metres): about its height standing.
const BODY_EXTENT_M: f32 = 1.75;

/// A body under the cursor: its id and the distance along the ray.
type BodyHit = (u64, f32);
/// A scene point under the cursor: the point, its part and the distance along the ray.
type SceneHit = (Vec3, usize, f32);

fn seed_from(id: u64, n: u64) -> u64 {
    id.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ n.wrapping_mul(0xBF58_476D_1CE4_E5B9)
}

impl App {
    /// Makes the editor; `cc` gives the context and the wgpu render state.
    pub fn new(cc: &eframe::CreationContext<'_>, options: Options) -> Self {
        if let Some(rs) = cc.wgpu_render_state.as_ref() {
            viewport::install(rs);
        }
        let mut messages = VecDeque::new();
        let mut say =
            |text: String| messages.push_back(Message { text, error: true, at: Instant::now() });
        // compiled into the binary and loaded by the tests, and `run` refuses to open the
        // window without it, so this cannot fail in a binary that passed its tests
        let body = Arc::new(DefaultBody::bundled().expect("the bundled body is part of the build"));
        let library = PoseLibrary::bundled().unwrap_or_else(|e| {
            say(e.to_string());
            PoseLibrary::default()
        });
        // without it every body is drawn whole: slower on a software rasteriser, nothing else
        let body_lod = match posa::mesh::Hierarchy::bundled() {
            Ok(h) if h.matches(body.vertex_count(), body.faces()) => Some(BodyLod::new(&h)),
            Ok(_) => None,
            Err(e) => {
                say(format!("far bodies are drawn whole: {e}"));
                None
            }
        };
        let ctx = cc.egui_ctx.clone();
        let worker = Worker::spawn(body.clone(), Arc::new(move || ctx.request_repaint()));
        let scene_path = options.scene.clone().unwrap_or_else(super::demo_room_path);
        let mut project = Project::new(scene_path.clone());
        let mut project_path = None;
        if let Some(p) = &options.project {
            match Project::load(p) {
                Ok(loaded) => {
                    project = loaded;
                    project_path = Some(p.clone());
                }
                Err(e) => say(e.to_string()),
            }
        }
        let recovered = if options.offer_recovery {
            recovery(project_path.as_deref(), &project.scene)
        } else {
            None
        };
        let autosave = Autosave::new(
            autosave_path(project_path.as_deref(), &project.scene),
            Duration::from_secs(20),
        );
        let pose = library.poses().iter().position(|p| p.name == "sit_upright").unwrap_or(0);
        let n_poses = library.poses().len();
        let mut app = Self {
            saved: project.clone(),
            project,
            project_path,
            history: History::new(200),
            autosave,
            recovery: recovered,
            scene: None,
            bvh: None,
            scene_mesh: None,
            scene_bounds: (Vec3::ZERO, Vec3::ZERO),
            scene_generation: 0,
            original_labels: Vec::new(),
            applied_labels: HashMap::new(),
            field: FieldState::None,
            body: body.clone(),
            default_body: body,
            body_model: None,
            body_job: None,
            failed_body_models: Vec::new(),
            asked_body_model: None,
            body_lod,
            library,
            views: HashMap::new(),
            selected: None,
            selected_part: None,
            hovered_part: None,
            hovered_body: None,
            camera: OrbitCamera::default(),
            drag: None,
            color_mode: ColorMode::Contact,
            scene_colors: SceneColors::Materials,
            show_grid: true,
            cutaway: true,
            show_timings: true,
            paint_background: false,
            optimise_pose: false,
            pose,
            betas: vec![0.0; 10],
            strip_size: 6,
            populate_count: 5,
            populate_poses: (0..n_poses).map(|i| i == pose).collect(),
            populate_seed: 0,
            populating: None,
            worker,
            status: String::new(),
            messages,
            picker: options.picker,
            failed_scans: Vec::new(),
            exports: Vec::new(),
            scans: HashMap::new(),
            scan_jobs: Vec::new(),
            pending_scans: Vec::new(),
            show_help: false,
            frame_ms: VecDeque::new(),
            refinements: 0,
            next_mesh_id: BODY_MESH_BASE,
            mesh_ids: HashMap::new(),
            view_rect: egui::Rect::NOTHING,
            drop_pos: None,
        };
        if let Some(m) = options.body_model {
            // chosen on the command line: part of the document as opened, not an edit
            app.project.body_model = Some(m);
            app.saved.body_model = app.project.body_model.clone();
        }
        app.load_scene();
        app.sync_views();
        app.sync_body_model();
        app
    }

    /// Adds a message.
    pub fn tell(&mut self, text: impl Into<String>, error: bool) {
        let text = text.into();
        if error {
            eprintln!("posa: {text}");
        }
        self.messages.push_back(Message { text, error, at: Instant::now() });
        while self.messages.len() > 6 {
            self.messages.pop_front();
        }
    }

    /// Asks the worker to open the project's scene.
    pub fn load_scene(&mut self) {
        let ticket = self.worker.tickets.bump(SCENE_SLOT);
        self.field = FieldState::Building(0.0);
        self.applied_labels.clear();
        self.worker.send(Command::LoadScene {
            path: self.project.scene.clone(),
            import: self.project.import_options(),
            labels: Vec::new(),
            ticket,
        });
    }

    /// Whether the document differs from its saved file.
    pub fn dirty(&self) -> bool {
        self.project != self.saved
    }

    /// Records an edit for undo (call before changing the project).
    fn record(&mut self, label: &str) {
        self.history.record(&self.project.clone(), label);
    }

    /// The others of a body (obstacles), as the worker takes them.
    fn others(&self, except: Option<u64>) -> Vec<Other> {
        self.project
            .bodies
            .iter()
            .filter(|b| Some(b.id) != except)
            .map(|b| Other { id: b.id, params: b.params.clone() })
            .collect()
    }

    /// Asks the worker to refine a body from where it stands.
    pub fn refine(&mut self, id: u64) {
        let Some(b) = self.project.body(id) else { return };
        if b.locked {
            return;
        }
        let ticket = self.worker.tickets.bump(id);
        let request = Request { name: b.pose.clone(), params: b.params.clone() };
        let map_seed = b.map_seed;
        // a clothed scan keeps its proxy's pose (it was captured in it)
        let optimise_pose = self.optimise_pose && b.scan.is_none();
        let others = self.others(Some(id));
        if let Some(v) = self.views.get_mut(&id) {
            v.state = BodyState::Refining(Instant::now());
            v.ticket = ticket;
        }
        self.worker.send(Command::Refine { id, ticket, request, others, map_seed, optimise_pose });
    }

    /// Searches for placements in a disc of 0.5 m around a body (with alternatives).
    pub fn search_here(&mut self, id: u64) {
        let Some(b) = self.project.body(id) else { return };
        if b.locked {
            return;
        }
        let Some(v) = self.views.get(&id) else { return };
        let ticket = self.worker.tickets.bump(id);
        let at = v.pivot + v.live.translation;
        let request = Request { name: b.pose.clone(), params: b.params.clone() };
        let map_seed = b.map_seed;
        let others = self.others(Some(id));
        if let Some(v) = self.views.get_mut(&id) {
            v.state = BodyState::Refining(Instant::now());
            v.ticket = ticket;
        }
        self.worker.send(Command::SearchNear {
            id,
            ticket,
            request,
            others,
            map_seed,
            region: [at.x, at.z, 0.5],
        });
    }

    /// Asks for the strip of sampled maps of a body.
    pub fn sample_strip(&mut self, id: u64) {
        let Some(b) = self.project.body(id) else { return };
        let ticket = self.worker.tickets.bump(id ^ SAMPLE_SALT);
        let n = self.strip_size.max(1) as u64;
        let seeds =
            (0..n).map(|k| if k == 0 { b.map_seed } else { seed_from(b.map_seed, k) }).collect();
        self.worker.send(Command::Sample { id, ticket, params: b.params.clone(), seeds });
    }

    /// Adds a body of the selected pose with its pelvis above `at` (on the surface under the
    /// cursor), facing `yaw`, selects it and refines it.
    pub fn add_body(&mut self, pose: usize, at: Vec3, yaw: f32) -> Option<u64> {
        let p = self.library.poses().get(pose)?;
        let mut params = p.to_params();
        params.betas = self.betas.clone();
        let name = p.name.clone();
        self.add_body_with(name.clone(), name, params, at, yaw)
    }

    /// Adds a body posed and shaped by a parameter file (an SMPL-X fit's `.npz` with
    /// `body_pose`, `betas`, ...; or the params JSON an export keeps) in the middle of the view:
    /// the default body takes the SMPL-X joint rotations and shape coefficients.
    pub fn add_params_body(&mut self, path: PathBuf) -> Option<u64> {
        match posa::body::params_file::read_params(&path) {
            Ok(mut params) => {
                params.transl = Vec3::ZERO;
                let name =
                    path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                let at = self.surface_under(self.view_rect.center()).unwrap_or(self.camera.target);
                let yaw = self.camera.yaw;
                self.add_body_with(name, path.display().to_string(), params, at, yaw)
            }
            Err(e) => {
                self.tell(e.to_string(), true);
                None
            }
        }
    }

    fn add_body_with(
        &mut self,
        name: String,
        pose: String,
        params: BodyParams,
        at: Vec3,
        yaw: f32,
    ) -> Option<u64> {
        let posed = match self.body.pose(&params) {
            Ok(posed) => posed,
            Err(e) => {
                self.tell(e.to_string(), true);
                return None;
            }
        };
        let pivot = posed.body_joints[0];
        let lowest = posed.vertices.iter().map(|v| v.y).fold(f32::INFINITY, f32::min);
        let rigid = Rigid {
            translation: Vec3::new(at.x - pivot.x, at.y - lowest, at.z - pivot.z),
            rotation: Quat::from_rotation_y(yaw),
        };
        let params = rigid.apply_to_params(&params);
        self.record("add body");
        let seed = seed_from(self.project.next_id, 7);
        let id = self.project.add_body(name, pose, params, seed);
        self.selected = Some(id);
        self.sync_views();
        self.search_here(id);
        Some(id)
    }

    /// The top centre of a scene part's box (where a body dropped "on" it lands): the part
    /// with that name, or else the first part of the class with that name (`bed`, `sofa`).
    pub fn part_top(&self, name: &str) -> Option<Vec3> {
        let scene = self.scene.as_ref()?;
        let class = class_id(name);
        let part = scene
            .parts
            .iter()
            .position(|p| p.name == name)
            .or_else(|| scene.parts.iter().position(|p| Some(p.label) == class))?;
        let (mut lo, mut hi) = (Vec3::MAX, Vec3::MIN);
        for (t, tri) in scene.triangles.iter().enumerate() {
            if scene.triangle_part[t] as usize == part {
                for &i in tri {
                    lo = lo.min(scene.vertices[i as usize]);
                    hi = hi.max(scene.vertices[i as usize]);
                }
            }
        }
        (lo.x <= hi.x).then(|| Vec3::new((lo.x + hi.x) / 2.0, hi.y, (lo.z + hi.z) / 2.0))
    }

    /// Loads a clothed scan (on a thread) and, once loaded, adds a body of the selected pose
    /// bound to it as its proxy, in the middle of the view.
    pub fn add_scan(&mut self, path: PathBuf) {
        self.pending_scans.push((path.clone(), self.pose));
        self.load_scan(path);
    }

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

    fn poll_scans(&mut self) {
        for (path, r) in super::files::take_ready(&mut self.scan_jobs) {
            match r {
                Ok(scan) => {
                    self.scans.insert(path.clone(), Arc::new(scan));
                    let waiting: Vec<usize> = self
                        .pending_scans
                        .iter()
                        .filter(|(p, _)| *p == path)
                        .map(|(_, pose)| *pose)
                        .collect();
                    self.pending_scans.retain(|(p, _)| *p != path);
                    for pose in waiting {
                        let at = self
                            .surface_under(self.view_rect.center())
                            .unwrap_or(self.camera.target);
                        let yaw = self.camera.yaw;
                        let Some(id) = self.add_body(pose, at, yaw) else { continue };
                        let anchor = self.project.body(id).and_then(|b| self.bind_pelvis(b));
                        if let Some(b) = self.project.body_mut(id) {
                            b.scan = Some(posa::project::ScanBinding {
                                path: path.clone(),
                                offset: Vec3::ZERO,
                                anchor,
                            });
                            b.name = format!(
                                "{} ({})",
                                b.name,
                                path.file_stem().map(|s| s.to_string_lossy()).unwrap_or_default()
                            );
                        }
                    }
                    for v in self.views.values_mut() {
                        v.mesh = None;
                    }
                }
                Err(e) => {
                    self.pending_scans.retain(|(p, _)| *p != path);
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
    fn sync_body_model(&mut self) {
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
        self.worker.send(Command::SetBody { body: super::worker::BodyModel(body) });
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
        let r_bind = Quat::from_scaled_axis(self.library.resolve(&b.pose).ok()?.global_orient);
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

    /// Deletes the selected body.
    pub fn delete_selected(&mut self) {
        if let Some(id) = self.selected.take() {
            self.record("delete body");
            self.project.remove_body(id);
            self.worker.tickets.bump(id);
            self.sync_views();
        }
    }

    /// Duplicates the selected body 0.6 m to the side and refines the copy.
    pub fn duplicate_selected(&mut self) {
        if let Some(id) = self.selected {
            self.record("duplicate body");
            if let Some(new) = self.project.duplicate_body(id, Vec3::new(0.6, 0.0, 0.0)) {
                self.selected = Some(new);
                self.sync_views();
                self.search_here(new);
            }
        }
    }

    /// Turns the selected body about +Y and refines it.
    pub fn turn_selected(&mut self, angle: f32) {
        let Some(id) = self.selected else { return };
        let Some(v) = self.views.get(&id) else { return };
        if self.project.body(id).is_none_or(|b| b.locked) {
            return;
        }
        let pivot = v.pivot;
        let before = self.project.clone();
        if let Some(b) = self.project.body_mut(id) {
            let r = Rigid { translation: Vec3::ZERO, rotation: Quat::from_rotation_y(angle) };
            let _ = pivot;
            b.params = r.apply_to_params(&b.params);
        }
        self.history.record_coalesced(&before, "turn body", id);
        self.sync_views();
        self.refine(id);
    }

    /// Toggles the lock of the selected body.
    pub fn toggle_lock(&mut self) {
        if let Some(id) = self.selected {
            self.record("lock body");
            if let Some(b) = self.project.body_mut(id) {
                b.locked = !b.locked;
            }
        }
    }

    /// Draws a new map for the selected body and refines it with it.
    pub fn resample_selected(&mut self) {
        let Some(id) = self.selected else { return };
        self.record("resample map");
        if let Some(b) = self.project.body_mut(id) {
            b.map_seed = seed_from(b.map_seed, 0x51);
        }
        self.sync_views();
        self.refine(id);
    }

    /// Uses map `seed` (from the strip) for a body and refines it.
    pub fn choose_map(&mut self, id: u64, seed: u64) {
        self.record("choose map");
        if let Some(b) = self.project.body_mut(id) {
            b.map_seed = seed;
        }
        if let Some(v) = self.views.get_mut(&id)
            && let Some((m, _)) = v.strip.iter().find(|(m, _)| m.seed == seed)
        {
            v.contact = Some(m.contact.clone());
            v.class = Some(m.class.clone());
            v.map_seed = seed;
            v.mesh = None;
        }
        self.sync_views();
        self.refine(id);
    }

    /// Shows the next alternative placement of the selected body.
    pub fn next_alternative(&mut self) {
        let Some(id) = self.selected else { return };
        if self.project.body(id).is_none_or(|b| b.locked) {
            return;
        }
        let Some(v) = self.views.get_mut(&id) else { return };
        if v.alternatives.is_empty() {
            return;
        }
        v.alternative = (v.alternative + 1) % v.alternatives.len();
        let params = v.alternatives[v.alternative].0.clone();
        self.record("next alternative");
        if let Some(b) = self.project.body_mut(id) {
            b.params = params;
        }
        self.sync_views();
    }

    /// Gives a scene part a class by hand.
    pub fn set_part_class(&mut self, part: usize, class: u8) {
        let Some(scene) = &self.scene else { return };
        let Some(p) = scene.parts.get(part) else { return };
        let name = p.name.clone();
        self.record("fix label");
        if let Err(e) = self.project.set_label(name, CLASSES[class as usize]) {
            self.tell(e.to_string(), true);
        }
        self.sync_labels();
    }

    /// Sends the worker the label changes of the project since the last call.
    fn sync_labels(&mut self) {
        let Some(scene) = self.scene.clone() else { return };
        let wanted: HashMap<String, u8> = self
            .project
            .labels
            .iter()
            .filter_map(|l| class_id(&l.class).map(|c| (l.part.clone(), c)))
            .collect();
        for (i, p) in scene.parts.iter().enumerate() {
            let want = wanted.get(&p.name).copied();
            let had = self.applied_labels.get(&p.name).copied();
            if want == had {
                continue;
            }
            let class = want.unwrap_or_else(|| self.original_labels.get(i).copied().unwrap_or(0));
            if class != p.label {
                self.worker.send(Command::Relabel { part: i, class });
            }
        }
        self.applied_labels = wanted;
    }

    /// Starts the population search.
    pub fn populate(&mut self) {
        let poses: Vec<usize> =
            self.populate_poses.iter().enumerate().filter(|(_, on)| **on).map(|(i, _)| i).collect();
        if poses.is_empty() {
            self.tell("choose at least one pose to populate with", true);
            return;
        }
        let ticket = self.worker.tickets.bump(POPULATE_SLOT);
        let mut next = self
            .project
            .next_id
            .max(self.project.bodies.iter().map(|b| b.id + 1).max().unwrap_or(0));
        let requests = (0..self.populate_count)
            .map(|k| {
                let p = &self.library.poses()[poses[k % poses.len()]];
                let mut params = p.to_params();
                params.betas = self.betas.clone();
                let id = next;
                next += 1;
                (id, Request { name: p.name.clone(), params })
            })
            .collect::<Vec<_>>();
        self.populating = Some((ticket, 0, requests.len()));
        self.worker.send(Command::Populate {
            ticket,
            requests,
            others: self.others(None),
            seed: self.populate_seed,
        });
    }

    /// Cancels the population.
    pub fn cancel_populate(&mut self) {
        self.worker.tickets.bump(POPULATE_SLOT);
    }

    /// Undoes the last edit.
    pub fn undo(&mut self) {
        if let Some(label) = self.history.undo(&mut self.project) {
            self.tell(format!("undid {label}"), false);
            self.after_document_change();
        }
    }

    /// Redoes the last undone edit.
    pub fn redo(&mut self) {
        if let Some(label) = self.history.redo(&mut self.project) {
            self.tell(format!("redid {label}"), false);
            self.after_document_change();
        }
    }

    fn after_document_change(&mut self) {
        // refinements of states that no longer exist must not land
        for b in &self.project.bodies {
            if self.views.get(&b.id).is_some_and(|v| v.params != b.params) {
                self.worker.tickets.bump(b.id);
            }
        }
        if self.selected.is_some_and(|id| self.project.body(id).is_none()) {
            self.selected = None;
        }
        self.sync_views();
        self.sync_labels();
    }

    /// Makes the views match the project: new bodies posed, moved ones posed again, removed
    /// ones dropped.
    pub fn sync_views(&mut self) {
        let ids: Vec<u64> = self.project.bodies.iter().map(|b| b.id).collect();
        self.views.retain(|id, _| ids.contains(id));
        let mut need_maps = Vec::new();
        for b in &self.project.bodies {
            let stale = self.views.get(&b.id).is_none_or(|v| v.params != b.params);
            if stale {
                let posed = match self.body.pose(&b.params) {
                    Ok(p) => p,
                    Err(e) => {
                        self.messages.push_back(Message {
                            text: format!("{}: {e}", b.name),
                            error: true,
                            at: Instant::now(),
                        });
                        continue;
                    }
                };
                let v = self.views.entry(b.id).or_insert_with(|| BodyView {
                    params: b.params.clone(),
                    map_seed: b.map_seed,
                    vertices: Vec::new(),
                    pivot: Vec3::ZERO,
                    live: Rigid::IDENTITY,
                    contact: None,
                    class: None,
                    observed: None,
                    terms: None,
                    check: None,
                    touches: Vec::new(),
                    alternatives: Vec::new(),
                    alternative: 0,
                    strip: Vec::new(),
                    state: BodyState::Idle,
                    ticket: 0,
                    mesh: None,
                });
                v.params = b.params.clone();
                v.vertices = posed.vertices;
                v.pivot = posed.body_joints[0];
                v.live = Rigid::IDENTITY;
                v.observed = None;
                v.mesh = None;
            }
            let v = self.views.get_mut(&b.id).expect("made above");
            if v.map_seed != b.map_seed {
                v.map_seed = b.map_seed;
                v.contact = None;
                v.class = None;
                v.mesh = None;
            }
            if v.contact.is_none() && v.strip.is_empty() {
                need_maps.push((b.id, b.params.clone(), b.map_seed));
            }
        }
        for (id, params, seed) in need_maps {
            // colours for a body that has none yet (opened from a project, undone to)
            let ticket = self.worker.tickets.bump(id ^ SAMPLE_SALT);
            self.worker.send(Command::Sample { id, ticket, params, seeds: vec![seed] });
        }
    }

    fn apply_placed(&mut self, id: u64, placed: &Placed) {
        if let Some(b) = self.project.body_mut(id) {
            b.params = placed.params.clone();
            // a search whose first map found nothing acceptable placed it with another one
            b.map_seed = placed.map_seed;
        }
        if placed.vertices.len() != self.body.vertex_count() {
            // placed on the body model before a switch: the parameters hold, the view is posed
            // again on the body of now
            self.views.remove(&id);
            self.sync_views();
            return;
        }
        if let Some(v) = self.views.get_mut(&id) {
            v.params = placed.params.clone();
            v.vertices = placed.vertices.clone();
            v.pivot = self.body.pose(&placed.params).map(|p| p.body_joints[0]).unwrap_or(v.pivot);
            v.live = Rigid::IDENTITY;
            v.contact = Some(placed.contact_probability.clone());
            v.observed = Some(placed.observed.clone());
            v.terms = Some(placed.terms);
            v.check = Some(placed.check);
            v.touches = placed.touches.clone();
            if !placed.alternatives.is_empty() {
                v.alternatives = std::iter::once((placed.params.clone(), placed.terms.total()))
                    .chain(placed.alternatives.iter().cloned())
                    .collect();
                v.alternative = 0;
            }
            v.state = BodyState::Idle;
            v.mesh = None;
            if v.map_seed != placed.map_seed {
                // its classes come with the new map's sample (`sync_views` asks for it)
                v.map_seed = placed.map_seed;
                v.contact = None;
                v.class = None;
                self.sync_views();
            }
        }
    }

    /// Handles the worker's events.
    pub fn handle_events(&mut self, ctx: &egui::Context) {
        for e in self.worker.poll() {
            match e {
                Event::SceneLoaded { path, scene, bvh, warnings } => {
                    self.original_labels = scene.parts.iter().map(|p| p.label).collect();
                    let (lo, hi) = scene.bounds();
                    if self.scene.as_ref().is_none_or(|s| s.path != scene.path) {
                        self.camera.frame(lo, hi);
                        self.camera.distance *= 0.75;
                    }
                    self.set_scene(scene);
                    self.bvh = Some(bvh);
                    self.applied_labels.clear();
                    for w in warnings {
                        self.tell(w, false);
                    }
                    self.tell(format!("opened {}", path.display()), false);
                    self.sync_labels();
                }
                Event::SdfProgress(f) => self.field = FieldState::Building(f),
                Event::SdfReady { cached, seconds } => {
                    self.field = FieldState::Ready;
                    self.tell(
                        if cached {
                            format!("distance field read from the cache ({seconds:.1} s)")
                        } else {
                            format!("distance field built in {seconds:.1} s (cached for next time)")
                        },
                        false,
                    );
                    // bodies added before the field was ready
                    let waiting: Vec<u64> = self
                        .views
                        .iter()
                        .filter(|(_, v)| {
                            matches!(v.state, BodyState::Failed(_)) || v.terms.is_none()
                        })
                        .map(|(id, _)| *id)
                        .collect();
                    for id in waiting {
                        if self.project.body(id).is_some_and(|b| !b.locked)
                            && self.views[&id].check.is_none()
                        {
                            self.refine(id);
                        }
                    }
                }
                Event::Relabelled { scene } => self.set_scene(scene),
                Event::Step { id, ticket, rigid, terms } => {
                    if let Some(v) = self.views.get_mut(&id)
                        && v.ticket == ticket
                        && !matches!(self.drag, Some(Drag::Body { id: d, .. }) if d == id)
                    {
                        v.live = rigid;
                        // the figures follow the body as it settles
                        v.terms = Some(terms);
                    }
                }
                Event::Refined { id, ticket, placed, last } => {
                    if self.views.get(&id).is_some_and(|v| v.ticket == ticket) {
                        // the result belongs to the edit that started it: one undo step
                        self.apply_placed(id, &placed);
                        if last {
                            self.refinements += 1;
                        } else if let Some(v) = self.views.get_mut(&id) {
                            v.state = BodyState::Refining(Instant::now());
                        }
                    }
                }
                Event::Sampled { id, ticket, maps } => {
                    if !self.worker.tickets.is_current(id ^ SAMPLE_SALT, ticket) {
                        continue;
                    }
                    let single = maps.len() == 1;
                    if let Some(v) = self.views.get_mut(&id) {
                        if let Some(m) = maps.iter().find(|m| m.seed == v.map_seed)
                            && v.contact.is_none()
                            && m.contact.len() == v.vertices.len()
                        {
                            v.contact = Some(m.contact.clone());
                            v.class = Some(m.class.clone());
                            v.mesh = None;
                        }
                        if !single {
                            v.strip = maps
                                .into_iter()
                                .map(|m| {
                                    let img = egui::ColorImage::from_rgb(
                                        [
                                            m.thumbnail.width() as usize,
                                            m.thumbnail.height() as usize,
                                        ],
                                        m.thumbnail.as_raw(),
                                    );
                                    let tex = ctx.load_texture(
                                        format!("map-{id}-{}", m.seed),
                                        img,
                                        egui::TextureOptions::LINEAR,
                                    );
                                    (m, tex)
                                })
                                .collect();
                        }
                    }
                }
                Event::PopulateProgress { done, of } => {
                    if let Some(p) = &mut self.populating {
                        p.1 = done;
                        p.2 = of;
                    }
                }
                Event::Populated { ticket, outcomes, cancelled } => {
                    if self.populating.is_some_and(|p| p.0 != ticket) && !cancelled {
                        continue;
                    }
                    self.populating = None;
                    let placed = outcomes.iter().filter(|o| o.1.placed().is_some()).count();
                    if placed > 0 {
                        self.record("populate");
                    }
                    let mut failures = Vec::new();
                    for (_, o) in outcomes {
                        match o {
                            Outcome::Placed(p) => {
                                // the map the run placed it with, so that a later refinement
                                // uses the same one
                                let seed = p.map_seed;
                                let id = self.project.add_body(
                                    p.name.clone(),
                                    p.name.clone(),
                                    p.params.clone(),
                                    seed,
                                );
                                self.sync_views();
                                if let Some(v) = self.views.get_mut(&id) {
                                    // the population sampled its own map: show that one
                                    v.map_seed = seed;
                                }
                                self.apply_placed(id, &p);
                            }
                            Outcome::Unplaced { name, reason } => {
                                failures.push(format!("{name}: {reason}"))
                            }
                        }
                    }
                    self.tell(
                        format!(
                            "populated: {placed} placed{}{}",
                            if failures.is_empty() {
                                String::new()
                            } else {
                                format!(", {} not placed", failures.len())
                            },
                            if cancelled { " (cancelled)" } else { "" }
                        ),
                        false,
                    );
                    for f in failures {
                        self.tell(f, true);
                    }
                }
                Event::Failed { id, ticket, message } => {
                    if ticket != 0 && ticket == self.populating.map(|p| p.0).unwrap_or(0) {
                        self.populating = None;
                    }
                    if let Some(id) = id
                        && let Some(v) = self.views.get_mut(&id)
                        && v.ticket == ticket
                    {
                        v.state = BodyState::Failed(message.clone());
                        v.live = Rigid::IDENTITY;
                    }
                    if message.contains("still building") {
                        continue;
                    }
                    if ticket != 0 && self.worker.tickets.is_current(SCENE_SLOT, ticket) {
                        self.field = FieldState::None;
                    }
                    self.tell(message, true);
                }
                Event::Status(s) => self.status = s,
            }
        }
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
        self.sync_body_model();
        for (dialog, path) in self.picker.poll() {
            if let Some(path) = path {
                self.open_path(dialog, path);
            }
        }
    }

    /// Does what a dialog's answer asks.
    pub fn open_path(&mut self, dialog: Dialog, path: PathBuf) {
        match dialog {
            Dialog::OpenScene => self.open_scene(path),
            Dialog::OpenProject => self.open_project(path),
            Dialog::SaveProject => self.save_as(path),
            Dialog::Export => self.export(path),
            Dialog::Scan => self.add_scan(path),
            Dialog::BodyModel => self.use_body_model(Some(path)),
            Dialog::Params => {
                self.add_params_body(path);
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

    /// Exports the populated scene (on a thread).
    pub fn export(&mut self, path: PathBuf) {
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
                    super::files::ExportScan {
                        positions: world,
                        triangles: s.triangles.clone(),
                        base_color: s.base_color,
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
        self.exports.push(export_in_background(path, scene, self.body.clone(), people));
    }

    /// Asks for a file.
    pub fn ask(&mut self, dialog: Dialog) {
        self.picker.ask(dialog);
    }

    /// Whether no job of the worker is pending for any body (tests wait for this).
    pub fn settled(&self) -> bool {
        self.field == FieldState::Ready
            && self.populating.is_none()
            && self.views.values().all(|v| !matches!(v.state, BodyState::Refining(_)))
    }

    /// The colours of a body in the current mode.
    fn colors(&self, v: &BodyView) -> Vec<[u8; 3]> {
        let n = v.vertices.len();
        let plain = [222, 190, 165];
        match self.color_mode {
            ColorMode::Contact => match &v.contact {
                Some(c) => c.iter().map(|&p| contact_probability_color(p)).collect(),
                None => vec![plain; n],
            },
            ColorMode::GeneratedClass => match (&v.contact, &v.class) {
                (Some(c), Some(k)) => {
                    c.iter().zip(k).map(|(&p, &k)| generated_class_color(p, k)).collect()
                }
                _ => vec![plain; n],
            },
            ColorMode::ObservedContact => match &v.observed {
                Some(m) if m.contact.len() == n => {
                    m.contact.iter().map(|&c| contact_color(c)).collect()
                }
                _ => vec![plain; n],
            },
            ColorMode::ObservedClass => match &v.observed {
                Some(m) if m.class.len() == n => m.class.iter().map(|&c| class_color(c)).collect(),
                _ => vec![plain; n],
            },
            ColorMode::Plain => vec![plain; n],
        }
    }

    fn body_mesh(&mut self, id: u64, detail: Detail) -> Option<Arc<MeshData>> {
        let mode = self.color_mode;
        let v = self.views.get(&id)?;
        if let Some((m, d, mesh)) = &v.mesh
            && (*m, *d) == (mode, detail)
        {
            return Some(mesh.clone());
        }
        let colors = self.colors(v);
        let mesh_id = *self.mesh_ids.entry(id).or_insert_with(|| {
            self.next_mesh_id += 1;
            self.next_mesh_id
        });
        self.scene_generation += 1;
        let generation = self.scene_generation;
        let coarse = self
            .body_lod
            .as_ref()
            .and_then(|lod| lod.mesh(detail, &v.vertices, &colors, mesh_id, generation));
        let mesh = Arc::new(coarse.unwrap_or_else(|| {
            colored_mesh(&v.vertices, self.body.faces(), &colors, mesh_id, generation)
        }));
        if let Some(v) = self.views.get_mut(&id) {
            v.mesh = Some((mode, detail, mesh.clone()));
        }
        Some(mesh)
    }

    fn scan_mesh(&mut self, id: u64, scan: &Scan) -> Option<Arc<MeshData>> {
        let v = self.views.get(&id)?;
        if let Some((ColorMode::Plain, Detail::Full, mesh)) = &v.mesh
            && mesh.vertices.len() == scan.vertices.len()
        {
            return Some(mesh.clone());
        }
        let c = posa::render::linear_to_srgb8(scan.base_color);
        let colors = vec![c; scan.vertices.len()];
        let mesh_id = *self.mesh_ids.entry(id).or_insert_with(|| {
            self.next_mesh_id += 1;
            self.next_mesh_id
        });
        self.scene_generation += 1;
        let mesh = Arc::new(colored_mesh(
            &scan.vertices,
            &scan.triangles,
            &colors,
            mesh_id,
            self.scene_generation,
        ));
        if let Some(v) = self.views.get_mut(&id) {
            v.mesh = Some((ColorMode::Plain, Detail::Full, mesh.clone()));
        }
        Some(mesh)
    }

    /// How body `id` is drawn in a view `view_px` pixels high: coarse when far from the camera.
    fn detail_of(&self, id: u64, view_px: f32) -> Detail {
        let Some(v) = self.views.get(&id) else { return Detail::Full };
        let at = Self::body_transform(v).transform_point3(v.pivot);
        let distance = at.distance(self.camera.eye());
        // a body's extent: its height standing, its length lying
        let height = lod::on_screen_height(BODY_EXTENT_M, distance, self.camera.fov_y, view_px);
        Detail::for_height(height)
    }

    /// The world transform of a body's mesh (its live motion about its pivot).
    pub fn body_transform(v: &BodyView) -> Mat4 {
        Mat4::from_translation(v.pivot + v.live.translation)
            * Mat4::from_quat(v.live.rotation)
            * Mat4::from_translation(-v.pivot)
    }

    /// Takes a scene from the worker and builds its mesh for the view.
    fn set_scene(&mut self, scene: Arc<Scene>) {
        self.scene_generation += 1;
        self.scene_mesh =
            Some(Arc::new(scene_mesh(&scene, 1, self.scene_generation, self.scene_colors)));
        self.scene_bounds = scene.bounds();
        self.scene = Some(scene);
    }

    /// Rebuilds the scene mesh's colours (mode change).
    pub fn set_scene_colors(&mut self, c: SceneColors) {
        if self.scene_colors != c {
            self.scene_colors = c;
            if let Some(s) = self.scene.clone() {
                self.set_scene(s);
            }
        }
    }

    /// Sets the colour mode of the bodies.
    pub fn set_color_mode(&mut self, m: ColorMode) {
        self.color_mode = m;
    }

    /// Frames the selection (or the scene).
    pub fn frame_selected(&mut self) {
        if let Some(v) = self.selected.and_then(|id| self.views.get(&id)) {
            let m = Self::body_transform(v);
            let (lo, hi) = v
                .vertices
                .iter()
                .map(|p| m.transform_point3(*p))
                .fold((Vec3::MAX, Vec3::MIN), |(l, h), p| (l.min(p), h.max(p)));
            self.camera.frame(lo, hi);
        } else if let Some(s) = &self.scene {
            let (lo, hi) = s.bounds();
            self.camera.frame(lo, hi);
        }
    }

    /// The frame's draw data.
    fn view_frame(&mut self, rect: egui::Rect, pixels_per_point: f32) -> viewport::ViewFrame {
        use viewport::shaders::{FrameUniform, GridUniform, ObjectUniform};
        let aspect = rect.width() / rect.height().max(1.0);
        let eye = self.camera.eye();
        let view_px = rect.height() * pixels_per_point;
        let mut draws = Vec::new();
        if let Some(m) = &self.scene_mesh {
            draws.push(viewport::Draw {
                mesh: m.clone(),
                object: ObjectUniform {
                    world_from_local: Mat4::IDENTITY.to_cols_array_2d(),
                    rim: [0.0; 4],
                    flags: [1.0, 1.0, 0.0, 0.0],
                },
            });
        }
        let ids: Vec<u64> = self.project.bodies.iter().map(|b| b.id).collect();
        for id in ids {
            let scan = self.scan_transform(id);
            let mesh = match &scan {
                Some((s, _)) => self.scan_mesh(id, s),
                None => {
                    let detail = self.detail_of(id, view_px);
                    self.body_mesh(id, detail)
                }
            };
            let Some(mesh) = mesh else { continue };
            let v = &self.views[&id];
            let selected = self.selected == Some(id);
            let locked = self.project.body(id).is_some_and(|b| b.locked);
            let rim = if selected {
                if locked { [0.6, 0.6, 0.65, 0.9] } else { [1.0, 0.62, 0.1, 1.0] }
            } else if matches!(v.state, BodyState::Failed(_)) {
                [0.9, 0.1, 0.1, 0.6]
            } else if self.hovered_body == Some(id) {
                [1.0, 1.0, 1.0, 0.45]
            } else {
                [0.0; 4]
            };
            let dragging = matches!(&self.drag, Some(Drag::Body { id: d, .. }) if *d == id);
            draws.push(viewport::Draw {
                mesh,
                object: ObjectUniform {
                    world_from_local: scan
                        .as_ref()
                        .map(|s| s.1)
                        .unwrap_or_else(|| Self::body_transform(v))
                        .to_cols_array_2d(),
                    rim,
                    flags: [0.0, if dragging { 0.75 } else { 1.0 }, 0.0, 0.0],
                },
            });
        }
        let (lo, hi) = self.scene_bounds;
        let floor = lo.y;
        viewport::ViewFrame {
            frame: FrameUniform {
                clip_from_world: self.camera.clip_from_world(aspect).to_cols_array_2d(),
                eye: eye.extend(1.0).to_array(),
                light: Vec3::new(0.4, 1.0, 0.3).normalize().extend(0.0).to_array(),
                highlight: [
                    self.hovered_part.map(|p| p as u32).unwrap_or(u32::MAX),
                    self.selected_part.map(|p| p as u32).unwrap_or(u32::MAX),
                    0,
                    0,
                ],
                cutaway: {
                    let c = (lo + hi) * 0.5;
                    [c.x, c.y, c.z, if self.cutaway { 1.0 } else { 0.0 }]
                },
            },
            draws,
            grid: GridUniform {
                center: [
                    self.camera.target.x.round(),
                    floor + 0.002,
                    self.camera.target.z.round(),
                    30.0,
                ],
            },
            show_grid: self.show_grid,
            background: [0.17, 0.18, 0.2],
        }
    }

    /// What lies under a point of the view: a body (id, distance) or a scene point and part.
    fn pick(&self, pos: egui::Pos2) -> (Option<BodyHit>, Option<SceneHit>) {
        let rect = self.view_rect;
        let (o, d) = self.camera.ray(
            glam::Vec2::new(pos.x - rect.min.x, pos.y - rect.min.y),
            glam::Vec2::new(rect.width(), rect.height()),
        );
        let scene_hit = self.ray_scene(o, d);
        let mut body_hit: Option<(u64, f32)> = None;
        for (id, v) in &self.views {
            let m = Self::body_transform(v);
            if let Some(t) = super::picking::ray_mesh(o, d, &v.vertices, self.body.faces(), |p| {
                m.transform_point3(p)
            }) && body_hit.is_none_or(|(_, bt)| t < bt)
            {
                body_hit = Some((*id, t));
            }
        }
        (body_hit, scene_hit)
    }

    /// The first scene hit of a ray that the view shows: walls the cutaway hides (seen from
    /// outside the room) are passed through, as the eye passes through them. Point, part, t.
    fn ray_scene(&self, o: Vec3, d: Vec3) -> Option<SceneHit> {
        let (bvh, scene) = (self.bvh.as_ref()?, self.scene.as_ref()?);
        let (lo, hi) = scene.bounds();
        let center = (lo + hi) * 0.5;
        let mut start = 0.0;
        for _ in 0..16 {
            let h = bvh.ray_cast(o + d * start, d, 1e4)?;
            let t = start + h.t;
            let part = scene.triangle_part[h.triangle as usize] as usize;
            let hidden = self.cutaway
                && scene.parts.get(part).is_some_and(|p| {
                    super::viewport::mesh::CUTAWAY_CLASSES
                        .contains(&CLASSES.get(p.label as usize).copied().unwrap_or(""))
                })
                && {
                    let [a, b, c] =
                        scene.triangles[h.triangle as usize].map(|i| scene.vertices[i as usize]);
                    let mut n = (b - a).cross(c - a);
                    if n.dot(-d) < 0.0 {
                        n = -n;
                    }
                    // the same rule as the shader: the camera-facing side looks away from the centre
                    n.dot(center - h.point) < 0.0
                };
            if !hidden {
                return Some((h.point, part, t));
            }
            start = t + 1e-3;
        }
        None
    }

    /// The point on the scene under the cursor, ignoring bodies.
    fn surface_under(&self, pos: egui::Pos2) -> Option<Vec3> {
        let rect = self.view_rect;
        let (o, d) = self.camera.ray(
            glam::Vec2::new(pos.x - rect.min.x, pos.y - rect.min.y),
            glam::Vec2::new(rect.width(), rect.height()),
        );
        match &self.bvh {
            Some(_) => self.ray_scene(o, d).map(|h| h.0),
            None => {
                // no scene: the ground plane
                (d.y < -1e-4).then(|| o + d * (-o.y / d.y))
            }
        }
    }

    /// The 3D view: draws it and handles the mouse and the pose drop.
    pub fn viewport_ui(&mut self, ui: &mut egui::Ui, frame: &eframe::Frame) {
        let rect = ui.available_rect_before_wrap();
        self.view_rect = rect;
        let response = ui.allocate_rect(rect, egui::Sense::click_and_drag());
        let pointer = response.hover_pos();
        let shift = ui.input(|i| i.modifiers.shift);
        // hover
        if let Some(pos) = pointer
            && self.drag.is_none()
            && ui.input(|i| i.pointer.delta() != egui::Vec2::ZERO || i.pointer.is_moving())
        {
            let (body_hit, scene_hit) = self.pick(pos);
            // a body in front of the scene point takes the hover
            let body_first = body_hit.filter(|b| scene_hit.is_none_or(|s| b.1 <= s.2 + 1e-3));
            self.hovered_body = body_first.map(|b| b.0);
            self.hovered_part = if body_first.is_some() { None } else { scene_hit.map(|h| h.1) };
        }
        if pointer.is_none() && self.drag.is_none() {
            self.hovered_part = None;
            self.hovered_body = None;
        }
        if let Some(id) = self.hovered_body
            && self.drag.is_none()
        {
            let hint = if self.project.body(id).is_some_and(|b| b.locked) {
                "locked: L unlocks it"
            } else {
                "drag to move, R to turn, N for a new map, Tab for the next alternative"
            };
            response.clone().on_hover_text_at_pointer(hint);
        }
        // zoom: wheel and pinch
        if response.hovered() {
            let (scroll, zoom) = ui.input(|i| (i.smooth_scroll_delta, i.zoom_delta()));
            if zoom != 1.0 {
                self.camera.zoom(zoom);
            } else if scroll.y != 0.0 {
                self.camera.zoom((scroll.y * 0.0025).exp());
            }
        }
        // the ring handle of the selected body
        let ring = self.selected.and_then(|id| {
            let v = self.views.get(&id)?;
            let m = Self::body_transform(v);
            let c = m.transform_point3(v.pivot);
            let floor =
                v.vertices.iter().map(|p| m.transform_point3(*p).y).fold(f32::INFINITY, f32::min);
            Some((id, Vec3::new(c.x, floor + 0.02, c.z)))
        });
        let size = glam::Vec2::new(rect.width(), rect.height());
        let to_screen = |p: Vec3| {
            self.camera.project(p, size).map(|s| egui::pos2(rect.min.x + s.x, rect.min.y + s.y))
        };
        let ring_points: Vec<egui::Pos2> = ring
            .map(|(_, c)| {
                (0..=48)
                    .filter_map(|k| {
                        let a = k as f32 / 48.0 * std::f32::consts::TAU;
                        to_screen(c + Vec3::new(a.cos(), 0.0, a.sin()) * 0.55)
                    })
                    .collect()
            })
            .unwrap_or_default();
        let near_ring = |p: egui::Pos2| {
            ring_points.windows(2).any(|w| {
                let (a, b) = (w[0], w[1]);
                let ab = b - a;
                let t = ((p - a).dot(ab) / ab.length_sq().max(1e-6)).clamp(0.0, 1.0);
                (a + ab * t).distance(p) < 7.0
            })
        };
        let ring_center = ring.and_then(|(_, c)| to_screen(c));
        // drag start
        if response.drag_started_by(egui::PointerButton::Primary)
            && let Some(pos) = ui.input(|i| i.pointer.press_origin())
        {
            let (body_hit, _) = self.pick(pos);
            if let (Some((id, _)), Some(c)) = (ring.filter(|_| near_ring(pos)), ring_center) {
                let v = &self.views[&id];
                self.worker.tickets.bump(id);
                self.drag = Some(Drag::Turn {
                    id,
                    before: self.project.clone(),
                    start_angle: (pos - c).angle(),
                    start: v.live,
                });
            } else if let Some((id, _)) = body_hit
                && self.project.body(id).is_some_and(|b| !b.locked)
            {
                self.selected = Some(id);
                self.worker.tickets.bump(id);
                let grab = self.surface_under(pos).unwrap_or(Vec3::ZERO);
                let v = self.views.get_mut(&id).expect("picked");
                v.state = BodyState::Idle;
                self.drag = Some(Drag::Body {
                    id,
                    before: self.project.clone(),
                    grab: grab - v.live.translation,
                });
            } else {
                self.drag = Some(Drag::Camera);
            }
        }
        if response.drag_started_by(egui::PointerButton::Secondary)
            || response.drag_started_by(egui::PointerButton::Middle)
        {
            self.drag = Some(Drag::Camera);
        }
        // dragging
        if response.dragged() || matches!(self.drag, Some(Drag::NewBody { .. })) {
            let delta = response.drag_delta();
            match self.drag.clone() {
                Some(Drag::Camera) => {
                    if shift {
                        self.camera.pan(glam::Vec2::new(delta.x, delta.y), rect.height());
                    } else {
                        self.camera.orbit(glam::Vec2::new(delta.x, delta.y));
                    }
                }
                Some(Drag::Body { id, grab, .. }) => {
                    if let Some(pos) = pointer
                        && let Some(hit) = self.surface_under(pos)
                        && let Some(v) = self.views.get_mut(&id)
                    {
                        // slide along the surface: horizontal follows the cursor, height rests
                        // the body's lowest point on the surface under it
                        let lowest = v.vertices.iter().map(|p| p.y).fold(f32::INFINITY, f32::min);
                        let t = hit - grab;
                        v.live.translation = Vec3::new(t.x, hit.y - lowest, t.z);
                    }
                }
                Some(Drag::Turn { id, start_angle, start, .. }) => {
                    if let (Some(pos), Some(c)) = (pointer, ring_center)
                        && let Some(v) = self.views.get_mut(&id)
                    {
                        let a = (pos - c).angle() - start_angle;
                        // screen angles turn the other way round from +Y seen from above
                        v.live.rotation = Quat::from_rotation_y(-a) * start.rotation;
                    }
                }
                _ => {}
            }
        }
        // drag end
        if response.drag_stopped() {
            match self.drag.take() {
                Some(d @ (Drag::Body { .. } | Drag::Turn { .. })) => {
                    let (id, before, turned) = match d {
                        Drag::Body { id, before, .. } => (id, before, false),
                        Drag::Turn { id, before, .. } => (id, before, true),
                        _ => unreachable!("matched above"),
                    };
                    if let Some(v) = self.views.get(&id) {
                        let params = v.live.apply_to_params(&v.params);
                        if let Some(b) = self.project.body_mut(id) {
                            b.params = params;
                        }
                        self.history.record_coalesced(
                            &before,
                            if turned { "turn body" } else { "move body" },
                            id,
                        );
                        self.history.break_coalescing();
                        self.sync_views();
                        // a move searches around the drop point (seats, beds, floor, all
                        // orientations); a turn keeps the orientation chosen and refines it
                        if turned {
                            self.refine(id);
                        } else {
                            self.search_here(id);
                        }
                    }
                }
                d => self.drag = d.filter(|d| matches!(d, Drag::NewBody { .. })),
            }
        }
        // a pose dragged in from the library: dropped where the pointer last was over the view
        if matches!(self.drag, Some(Drag::NewBody { .. })) {
            let latest = ui.input(|i| i.pointer.latest_pos());
            if latest.is_some() {
                self.drop_pos = latest.filter(|p| rect.contains(*p));
            }
        }
        if let Some(Drag::NewBody { pose }) = self.drag.clone()
            && ui.input(|i| i.pointer.any_released())
        {
            self.drag = None;
            if let Some(pos) = self.drop_pos.take()
                && let Some(at) = self.surface_under(pos)
            {
                let yaw = self.camera.yaw;
                self.add_body(pose, at, yaw);
            }
        }
        // click: select a body or a part
        if response.clicked()
            && let Some(pos) = response.interact_pointer_pos()
        {
            let (body_hit, scene_hit) = self.pick(pos);
            match body_hit {
                Some((id, t)) if scene_hit.is_none_or(|s| t <= s.2 + 1e-3) => {
                    self.selected = Some(id);
                    self.selected_part = None;
                }
                _ => {
                    self.selected = None;
                    self.selected_part = scene_hit.map(|h| h.1);
                }
            }
        }
        if response.double_clicked()
            && let Some(pos) = response.interact_pointer_pos()
            && self.selected.is_none()
            && let Some(at) = self.surface_under(pos)
        {
            let yaw = self.camera.yaw;
            self.add_body(self.pose, at, yaw);
        }
        let view = self.view_frame(rect, ui.ctx().pixels_per_point());
        viewport::show(ui, frame.wgpu_render_state(), rect, view);
        // overlays: the ring, the drop preview, messages
        let painter = ui.painter_at(rect);
        if ring_points.len() > 1 {
            let hot =
                pointer.is_some_and(near_ring) || matches!(self.drag, Some(Drag::Turn { .. }));
            let color = if hot {
                egui::Color32::from_rgb(255, 200, 60)
            } else {
                egui::Color32::from_rgba_unmultiplied(255, 160, 40, 170)
            };
            painter.add(egui::Shape::line(
                ring_points,
                egui::Stroke::new(if hot { 3.0 } else { 2.0 }, color),
            ));
        }
        if let Some(Drag::NewBody { pose }) = &self.drag
            && let Some(pos) = pointer
        {
            let name = self.library.poses().get(*pose).map(|p| p.name.as_str()).unwrap_or("");
            painter.text(
                pos + egui::vec2(12.0, 12.0),
                egui::Align2::LEFT_TOP,
                format!("drop to place {name}"),
                egui::FontId::proportional(14.0),
                egui::Color32::WHITE,
            );
        }
        if self.scene.is_none() {
            painter.text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "opening the scene...",
                egui::FontId::proportional(18.0),
                egui::Color32::GRAY,
            );
        }
        // keep drawing while something moves
        if self.views.values().any(|v| matches!(v.state, BodyState::Refining(_)))
            || self.drag.is_some()
        {
            ui.ctx().request_repaint();
        }
    }

    /// The 3D view's rectangle in the last frame (points).
    #[cfg(test)]
    pub fn view_rect(&self) -> egui::Rect {
        self.view_rect
    }

    /// Starts dragging a pose from the library into the view.
    pub fn begin_pose_drag(&mut self, pose: usize) {
        self.drag = Some(Drag::NewBody { pose });
    }

    /// Keyboard shortcuts (see the help window).
    pub fn shortcuts(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        use egui::{Key, KeyboardShortcut, Modifiers};
        let cmd = |m: Modifiers, k: Key| {
            ctx.input_mut(|i| i.consume_shortcut(&KeyboardShortcut::new(m, k)))
        };
        let shift_cmd = Modifiers::COMMAND | Modifiers::SHIFT;
        if cmd(shift_cmd, Key::Z) || cmd(Modifiers::COMMAND, Key::Y) {
            self.redo();
        }
        if cmd(Modifiers::COMMAND, Key::Z) {
            self.undo();
        }
        if cmd(shift_cmd, Key::S) {
            self.ask(Dialog::SaveProject);
        }
        if cmd(Modifiers::COMMAND, Key::S) {
            self.save();
        }
        if cmd(Modifiers::COMMAND, Key::O) {
            self.ask(Dialog::OpenScene);
        }
        if cmd(Modifiers::COMMAND, Key::E) {
            self.ask(Dialog::Export);
        }
        if cmd(Modifiers::COMMAND, Key::D) {
            self.duplicate_selected();
        }
        let key = |k: Key| ctx.input_mut(|i| i.consume_key(Modifiers::NONE, k));
        let shift_key = |k: Key| ctx.input_mut(|i| i.consume_key(Modifiers::SHIFT, k));
        if key(Key::Delete) || key(Key::Backspace) || key(Key::X) {
            self.delete_selected();
        }
        if shift_key(Key::R) {
            self.turn_selected(-15f32.to_radians());
        }
        if key(Key::R) {
            self.turn_selected(15f32.to_radians());
        }
        if key(Key::F) {
            self.frame_selected();
        }
        if key(Key::Num1) {
            self.camera.standard(super::camera::StandardView::Front);
        }
        if key(Key::Num3) {
            self.camera.standard(super::camera::StandardView::Side);
        }
        if key(Key::Num7) {
            self.camera.standard(super::camera::StandardView::Top);
        }
        if key(Key::L) {
            self.toggle_lock();
        }
        if key(Key::N) {
            self.resample_selected();
        }
        if key(Key::Tab) {
            self.next_alternative();
        }
        if key(Key::W) {
            self.cutaway = !self.cutaway;
        }
        if key(Key::G) {
            self.show_grid = !self.show_grid;
        }
        if key(Key::C) {
            let i = ColorMode::ALL.iter().position(|m| *m == self.color_mode).unwrap_or(0);
            self.color_mode = ColorMode::ALL[(i + 1) % ColorMode::ALL.len()];
        }
        if key(Key::Escape) {
            self.selected = None;
            self.selected_part = None;
            self.drag = None;
        }
        if key(Key::F1)
            || ctx.input_mut(|i| i.consume_key(Modifiers::SHIFT, Key::Questionmark))
            || key(Key::Questionmark)
        {
            self.show_help = !self.show_help;
        }
    }

    /// Files dropped on the window: a project or a scene.
    pub fn dropped_files(&mut self, ctx: &egui::Context) {
        let dropped: Vec<PathBuf> =
            ctx.input(|i| i.raw.dropped_files.iter().map(|f| f.path().to_path_buf()).collect());
        for path in dropped {
            let name = path.to_string_lossy().to_ascii_lowercase();
            if name.ends_with(".json") {
                self.open_project(path);
            } else if [".glb", ".gltf", ".obj", ".ply"].iter().any(|e| name.ends_with(e)) {
                self.open_scene(path);
            } else {
                self.tell(
                    format!(
                        "{}: not a scene (.glb .gltf .obj .ply) or a project (.json)",
                        path.display()
                    ),
                    true,
                );
            }
        }
    }

    /// Autosaves when due.
    pub fn autosave_tick(&mut self) {
        let dirty = self.dirty();
        if let Err(e) = self.autosave.maybe_save(&self.project, Instant::now(), dirty) {
            self.tell(format!("autosave failed: {e}"), true);
        }
    }

    /// Accepts the offered recovery.
    pub fn accept_recovery(&mut self) {
        if let Some(r) = self.recovery.take() {
            self.record("recover");
            let scene_changed = r.project.scene != self.project.scene;
            self.project = r.project;
            if scene_changed {
                self.load_scene();
            }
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
}

impl eframe::App for App {
    /// The panels' colour: they draw no fill of their own (see `panels::all_ui`).
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        visuals.panel_fill.to_normalized_gamma_f32()
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let t0 = Instant::now();
        let ctx = ui.ctx().clone();
        self.handle_events(&ctx);
        self.dropped_files(&ctx);
        self.shortcuts(&ctx);
        super::panels::all_ui(self, ui, frame);
        self.autosave_tick();
        self.frame_ms.push_back(t0.elapsed().as_secs_f32() * 1e3);
        while self.frame_ms.len() > 600 {
            self.frame_ms.pop_front();
        }
    }
}
