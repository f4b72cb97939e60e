//! The editor's state: the [`App`] with the project document (undo/redo, autosave), the views
//! of the bodies (posed meshes, live motion from the worker, colours), the camera and the
//! settings the panels show, and the plain types they are made of.

use crate::ui::camera::OrbitCamera;
use crate::ui::files::{FilePicker, NativePicker};
use crate::ui::viewport;
use crate::ui::viewport::MeshData;
use crate::ui::viewport::lod::{BodyLod, Detail};
use crate::ui::viewport::mesh::SceneColors;
use crate::ui::worker::{MapSample, Worker};
use eframe::egui;
use glam::Vec3;
use posa::body::{Body, BodyParams, DefaultBody, SmplxBody};
use posa::bvh::TriangleBvh;
use posa::features::FeatureMap;
use posa::place::{Check, Rigid, Scan, Terms};
use posa::pose::PoseLibrary;
use posa::project::{Autosave, History, Project, Recovery, autosave_path, recovery};
use posa::scene::Scene;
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
    pub(super) mesh: Option<(ColorMode, Detail, Arc<MeshData>)>,
}

/// A drag in the viewport.
#[derive(Debug, Clone)]
pub(super) enum Drag {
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
    /// The scene's up axis and scale where given (over the project's; else detected).
    pub import: posa::project::SceneImport,
    /// Poses to drop on scene parts once the field is ready (`POSE@PART` or `POSE@CLASS`),
    /// as drags from the library would.
    pub place: Vec<String>,
    /// How long the document stays dirty before it is written aside, and then between writes.
    pub autosave_interval: Duration,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            scene: None,
            project: None,
            picker: Box::new(NativePicker::default()),
            offer_recovery: true,
            body_model: None,
            import: posa::project::SceneImport::default(),
            place: Vec::new(),
            autosave_interval: Duration::from_secs(20),
        }
    }
}

/// A scan loaded and fitted on a thread, for "Add clothed scan...".
pub(super) struct FittedScan {
    /// The scan's file.
    pub path: PathBuf,
    /// The library pose to bind it to if no fit is found.
    pub fallback: usize,
    /// The scan, or why it did not load.
    pub scan: Result<Scan, String>,
    /// The proxy fitted to it, or why none was.
    pub fit: Result<posa::fit::ScanFit, String>,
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
    /// The scene or its field could not be made (why).
    Failed(String),
}

/// A motion capture read for the library: its frames become bodies ("Add this frame").
pub struct LoadedCapture {
    /// The file.
    pub path: PathBuf,
    /// Its skeleton and frames.
    pub bvh: posa::pose::bvh::Bvh,
    /// Its joints mapped onto the body's.
    pub map: posa::pose::retarget::JointMap,
    /// The frame the library shows.
    pub frame: usize,
}

/// The editor.
pub struct App {
    /// The document.
    pub project: Project,
    /// Where it is saved.
    pub project_path: Option<PathBuf>,
    /// The document as last saved or opened.
    pub(super) saved: Project,
    /// Undo/redo.
    pub history: History,
    /// Writes the document aside while it is dirty (every 20 s unless told otherwise).
    pub(super) autosave: Autosave,
    /// Offered recovery of autosaved work.
    pub recovery: Option<Recovery>,
    /// The scene (from the worker).
    pub scene: Option<Arc<Scene>>,
    /// The scene's BVH (from the worker): picking casts rays on it.
    pub(super) bvh: Option<Arc<TriangleBvh>>,
    /// The scene's mesh for the view.
    pub(super) scene_mesh: Option<Arc<MeshData>>,
    /// The scene's textures as the view samples them, kept while the scene is coloured by
    /// class so that going back to materials does not make them again.
    pub(super) scene_textures: Option<Arc<crate::ui::viewport::textures::TextureLayers>>,
    /// The scene's box, kept with the scene: the view needs it every frame.
    pub(super) scene_bounds: (Vec3, Vec3),
    /// The last generation given to a mesh (a new one is uploaded again).
    pub(super) scene_generation: u64,
    /// Classes of the parts as imported (before hand fixes).
    pub(super) original_labels: Vec<u8>,
    /// Hand fixes already sent to the worker (part name -> class).
    pub(super) applied_labels: HashMap<String, u8>,
    /// Field state.
    pub field: FieldState,
    /// The body model every body is made of: the default body, or the project's SMPL-X model
    /// once loaded.
    pub body: Arc<dyn Body>,
    /// The default body (the model's own; kept for switching back).
    pub(super) default_body: Arc<DefaultBody>,
    /// The SMPL-X file `body` was loaded from (none: the default body).
    pub(super) body_model: Option<PathBuf>,
    /// A body model file being loaded on a thread.
    pub(super) body_job: Option<Receiver<(PathBuf, Result<SmplxBody, String>)>>,
    /// Body model files of the project that failed to load (not tried again every frame).
    pub(super) failed_body_models: Vec<PathBuf>,
    /// A body model file the user chose, loading: it joins the project once loaded.
    pub(super) asked_body_model: Option<PathBuf>,
    /// The body's coarse mesh for far bodies (none if the hierarchy asset did not load).
    pub(super) body_lod: Option<BodyLod>,
    /// The pose library.
    pub library: PoseLibrary,
    /// Views per body id.
    pub views: HashMap<u64, BodyView>,
    /// The selected body.
    pub selected: Option<u64>,
    /// The selected scene part.
    pub selected_part: Option<usize>,
    /// The scene part under the pointer.
    pub(super) hovered_part: Option<usize>,
    /// The body under the pointer.
    pub(super) hovered_body: Option<u64>,
    /// The camera.
    pub camera: OrbitCamera,
    /// The drag going on in the view.
    pub(super) drag: Option<Drag>,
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
    /// The motion capture whose frames the library adds as bodies.
    pub capture: Option<LoadedCapture>,
    /// A motion capture being read on a thread.
    pub capture_job: Option<std::sync::mpsc::Receiver<Result<LoadedCapture, String>>>,
    /// The pose selected in the library.
    pub pose: usize,
    /// The library's search words.
    pub library_query: String,
    /// The family the library shows (all when `None`).
    pub library_family: Option<String>,
    /// Shape of new bodies (standard deviations).
    pub betas: Vec<f32>,
    /// Maps per strip.
    pub strip_size: usize,
    /// Population settings: count, poses, seed.
    pub populate_count: usize,
    /// The scene point last clicked (where "Suggest poses here" ranks poses).
    pub picked_point: Option<Vec3>,
    /// A running suggestion: its ticket and the share done.
    pub suggesting: Option<(u64, f32)>,
    /// The best placements suggested at `picked_point`, best first.
    pub suggestions: Vec<posa::place::Placed>,
    /// The ghost of each suggestion as the view draws it (made when the suggestions change).
    pub suggestion_meshes: Vec<std::sync::Arc<crate::ui::viewport::MeshData>>,
    /// Whether a population draws each person's shape (adult heights).
    pub populate_vary_shape: bool,
    /// Whether a population varies each person's pose (mirror images, small turns).
    pub populate_vary_pose: bool,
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
    /// How files are asked for.
    pub(super) picker: Box<dyn FilePicker>,
    /// Scan files already tried (not loaded again every frame when they fail).
    pub(super) failed_scans: Vec<PathBuf>,
    /// Exports running on threads (their messages when done).
    pub(super) exports: Vec<Receiver<Result<String, String>>>,
    /// Clothed scans by file (loaded on a thread, shared by the bodies bound to them).
    pub(super) scans: HashMap<PathBuf, Arc<Scan>>,
    /// Scans being loaded on threads.
    pub(super) scan_jobs: Vec<Receiver<(PathBuf, Result<Scan, String>)>>,
    /// Scans being loaded and fitted for "Add clothed scan...".
    pub(super) fit_jobs: Vec<Receiver<FittedScan>>,
    /// Show the help window.
    pub show_help: bool,
    /// Frame times of the UI thread (ms), newest last.
    pub frame_ms: VecDeque<f32>,
    /// Refinements finished (tests wait for them).
    pub refinements: usize,
    /// The last mesh id given to a body.
    pub(super) next_mesh_id: u64,
    /// Mesh ids per body id.
    pub(super) mesh_ids: HashMap<u64, u64>,
    /// The 3D view's rectangle in the last frame (points).
    pub(super) view_rect: egui::Rect,
    /// Where a pose dragged from the library would drop (the pointer's last place over the
    /// view).
    pub(super) drop_pos: Option<egui::Pos2>,
    /// Poses to drop once the field is ready ([`Options::place`]).
    pub(super) pending_place: Vec<String>,
    /// The scene file and import settings the field was last asked for: an undo that changes
    /// them loads the scene again.
    pub(super) loaded: Option<(PathBuf, posa::project::SceneImport)>,
}

/// The first mesh id of the bodies' meshes (the scene's is 1).
const BODY_MESH_BASE: u64 = 1 << 32;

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
        let scene_path = options.scene.clone().unwrap_or_else(crate::ui::demo_room_path);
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
        if options.import.up.is_some() {
            project.import.up = options.import.up;
        }
        if options.import.scale.is_some() {
            project.import.scale = options.import.scale;
        }
        let recovered = if options.offer_recovery {
            recovery(project_path.as_deref(), &project.scene)
        } else {
            None
        };
        let autosave = Autosave::new(
            autosave_path(project_path.as_deref(), &project.scene),
            options.autosave_interval,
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
            scene_textures: None,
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
            capture: None,
            capture_job: None,
            pose,
            library_query: String::new(),
            library_family: None,
            betas: vec![0.0; 10],
            strip_size: 6,
            populate_count: 5,
            populate_poses: (0..n_poses).map(|i| i == pose).collect(),
            populate_seed: 0,
            picked_point: None,
            suggesting: None,
            suggestions: Vec::new(),
            suggestion_meshes: Vec::new(),
            populate_vary_shape: false,
            populate_vary_pose: false,
            populating: None,
            worker,
            status: String::new(),
            messages,
            picker: options.picker,
            failed_scans: Vec::new(),
            exports: Vec::new(),
            scans: HashMap::new(),
            scan_jobs: Vec::new(),
            fit_jobs: Vec::new(),
            show_help: false,
            frame_ms: VecDeque::new(),
            refinements: 0,
            next_mesh_id: BODY_MESH_BASE,
            mesh_ids: HashMap::new(),
            view_rect: egui::Rect::NOTHING,
            drop_pos: None,
            pending_place: options.place,
            loaded: None,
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

    /// Whether the document differs from its saved file.
    pub fn dirty(&self) -> bool {
        self.project != self.saved
    }

    /// Whether no job of the worker is pending for any body (tests wait for this).
    pub fn settled(&self) -> bool {
        self.field == FieldState::Ready
            && self.populating.is_none()
            && self.views.values().all(|v| !matches!(v.state, BodyState::Refining(_)))
    }

    /// The 3D view's rectangle in the last frame (points).
    #[cfg(test)]
    pub fn view_rect(&self) -> egui::Rect {
        self.view_rect
    }
}
