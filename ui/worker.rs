//! The background worker: it owns the library's heavy objects (the model, the scene's BVH and
//! signed distance field, the occupants of placed bodies) and does everything slow — loading
//! and building fields, sampling feature maps, refining placements, populating — on its own
//! thread. The UI sends [`Command`]s and reads [`Event`]s; it never waits and never locks the
//! worker's state. A newer ticket for the same slot (a body grabbed again, a cancel) stops the
//! job that holds the older one. A panic in a job is caught and reported as an event.

use glam::Vec3;
use posa::body::{Body, BodyParams, DefaultBody};
use posa::bvh::TriangleBvh;
use posa::features::{self, contact_probability_color, generated_class_color};
use posa::model::PosaModel;
use posa::place::energy::{Rigid, Terms};
use posa::place::populate::{Occupant, Outcome, Placed, PopulateSettings, Request, World};
use posa::place::pose_refine::PoseSettings;
use posa::place::search::NearSettings;
use posa::place::{PlaceError, place_one, populate_with, refine_one};
use posa::render::{ViewDir, render_views};
use posa::scene::{ImportOptions, Scene};
use posa::sdf::{Sdf, SdfSettings};
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// The slot of the population job in [`Tickets`].
pub const POPULATE_SLOT: u64 = u64::MAX;
/// The slot of scene loading in [`Tickets`].
pub const SCENE_SLOT: u64 = u64::MAX - 1;

/// The newest ticket per slot (a body id, or one of the job slots). Jobs poll it to learn
/// that they were superseded; the lock is held for a map lookup only.
#[derive(Debug, Default)]
pub struct Tickets {
    latest: Mutex<HashMap<u64, u64>>,
    counter: std::sync::atomic::AtomicU64,
}

impl Tickets {
    /// A new ticket for `slot`; jobs holding older ones for it stop.
    pub fn bump(&self, slot: u64) -> u64 {
        let t = self.counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        self.latest.lock().unwrap_or_else(|e| e.into_inner()).insert(slot, t);
        t
    }

    /// Whether `ticket` is still the newest for `slot`.
    pub fn is_current(&self, slot: u64, ticket: u64) -> bool {
        self.latest.lock().unwrap_or_else(|e| e.into_inner()).get(&slot) == Some(&ticket)
    }
}

/// A body already in the scene, as an obstacle for the one being placed.
#[derive(Debug, Clone, PartialEq)]
pub struct Other {
    /// The body's id.
    pub id: u64,
    /// Its placed parameters.
    pub params: BodyParams,
}

/// What the UI asks of the worker.
#[derive(Debug, Clone)]
pub enum Command {
    /// Import a scene, fix labels by hand, build (or read the cached) BVH and field.
    LoadScene {
        /// The file.
        path: PathBuf,
        /// Import options.
        import: ImportOptions,
        /// (part name, class id) fixed by hand.
        labels: Vec<(String, u8)>,
        /// Ticket in [`SCENE_SLOT`].
        ticket: u64,
    },
    /// Sample a map for a body and refine its placement from where it is.
    Refine {
        /// The body's id (its ticket slot).
        id: u64,
        /// The ticket.
        ticket: u64,
        /// The body as it stands now.
        request: Request,
        /// The other bodies.
        others: Vec<Other>,
        /// The seed of its feature map.
        map_seed: u64,
        /// Also refine the pose.
        optimise_pose: bool,
    },
    /// Search for placements of a body in a disc around where it stands (the population
    /// search, local), keeping the alternatives.
    SearchNear {
        /// The body's id (its ticket slot).
        id: u64,
        /// The ticket.
        ticket: u64,
        /// The body as it stands now.
        request: Request,
        /// The other bodies.
        others: Vec<Other>,
        /// The seed of its feature map.
        map_seed: u64,
        /// Centre x, centre z and radius of the disc (metres).
        region: [f32; 3],
    },
    /// Sample `seeds.len()` maps for a body (the strip to choose from), one per seed.
    Sample {
        /// The body's id.
        id: u64,
        /// The ticket (in slot `id ^ SAMPLE_SALT`).
        ticket: u64,
        /// The body's parameters.
        params: BodyParams,
        /// One map per seed.
        seeds: Vec<u64>,
    },
    /// Place bodies automatically (the population search).
    Populate {
        /// Ticket in [`POPULATE_SLOT`].
        ticket: u64,
        /// The bodies to place, with the ids they will get.
        requests: Vec<(u64, Request)>,
        /// Bodies already there.
        others: Vec<Other>,
        /// The run's seed.
        seed: u64,
    },
    /// Make every body of this body model (the model runs on it through its correspondence
    /// with the default body).
    SetBody {
        /// The body model.
        body: BodyModel,
    },
    /// Give a scene part a class by hand.
    Relabel {
        /// The part's index.
        part: usize,
        /// The class id.
        class: u8,
    },
    /// Panic on purpose (tests that a panic is caught).
    #[cfg(test)]
    Panic,
}

/// A body model in a [`Command`] (shown by its name).
#[derive(Clone)]
pub struct BodyModel(pub Arc<dyn Body>);

impl std::fmt::Debug for BodyModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "BodyModel({:?}, {} vertices)", self.0.name(), self.0.vertex_count())
    }
}

/// Salt of the sampling slots, so a sample job and a refine job of one body do not cancel
/// each other.
pub const SAMPLE_SALT: u64 = 0x5a5a_0000_0000_0000;

/// A sampled feature map on the full body, with a small picture of it.
#[derive(Debug, Clone)]
pub struct MapSample {
    /// The seed that draws it.
    pub seed: u64,
    /// Contact probability per full-body vertex.
    pub contact: Vec<f32>,
    /// Most likely class per full-body vertex.
    pub class: Vec<u8>,
    /// The body from the side twice, [`THUMBNAIL`] pixels square each: contact probability
    /// on the left, the generated class of the contact vertices on the right (the paper's
    /// Fig. 4 rows side by side; samples of one pose differ mostly in the class).
    pub thumbnail: image::RgbImage,
    /// The classes its contact vertices get, the most frequent first with their shares
    /// ("sofa 52%, floor 41%"), or "no contact".
    pub summary: String,
}

/// What a map's contact vertices touch, in words (see [`MapSample::summary`]).
pub fn contact_summary(contact: &[f32], class: &[u8]) -> String {
    let counts = features::class_counts(
        contact.iter().zip(class).filter(|(p, _)| **p > 0.5).map(|(_, c)| *c),
    );
    let total: usize = counts.iter().map(|(_, n)| n).sum();
    if total == 0 {
        return "no contact".into();
    }
    counts
        .iter()
        .take(3)
        .map(|(name, n)| format!("{name} {:.0}%", 100.0 * *n as f32 / total as f32))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The side of one view of a strip thumbnail (pixels).
pub const THUMBNAIL: u32 = 120;

/// A strip thumbnail (see [`MapSample::thumbnail`]).
fn map_thumbnail(
    vertices: &[Vec3],
    faces: &[[u32; 3]],
    contact: &[f32],
    class: &[u8],
) -> image::RgbImage {
    let contact_rgb: Vec<[u8; 3]> = contact.iter().map(|&p| contact_probability_color(p)).collect();
    let class_rgb: Vec<[u8; 3]> =
        contact.iter().zip(class).map(|(&p, &k)| generated_class_color(p, k)).collect();
    let mut out = image::RgbImage::new(2 * THUMBNAIL, THUMBNAIL);
    for (k, colors) in [contact_rgb, class_rgb].iter().enumerate() {
        let view = render_views(vertices, faces, Some(colors), &[ViewDir::Left], THUMBNAIL);
        image::imageops::replace(&mut out, &view, i64::from(k as u32 * THUMBNAIL), 0);
    }
    out
}

/// What the worker reports.
#[derive(Clone)]
pub enum Event {
    /// The scene was imported (the field may still be building).
    SceneLoaded {
        /// The file.
        path: PathBuf,
        /// The scene.
        scene: Arc<Scene>,
        /// Its BVH (the UI picks with it).
        bvh: Arc<TriangleBvh>,
        /// Warnings of the import (unlabeled parts, ...).
        warnings: Vec<String>,
    },
    /// Progress of the field's build (0..1).
    SdfProgress(f32),
    /// The field is ready.
    SdfReady {
        /// Read from the cache.
        cached: bool,
        /// Seconds it took.
        seconds: f32,
    },
    /// A labels change was applied (the scene with its new classes).
    Relabelled {
        /// The scene.
        scene: Arc<Scene>,
    },
    /// A state of a refinement in progress.
    Step {
        /// The body.
        id: u64,
        /// The job's ticket.
        ticket: u64,
        /// The motion from where the body stood.
        rigid: Rigid,
        /// The energy there.
        terms: Terms,
    },
    /// A refinement finished.
    Refined {
        /// The body.
        id: u64,
        /// The job's ticket.
        ticket: u64,
        /// The result (its observed feature map with it).
        placed: Box<Placed>,
        /// Whether this is the job's final result (a drop sends the quick refinement first,
        /// then the better of it and the local search).
        last: bool,
    },
    /// Maps sampled for the strip.
    Sampled {
        /// The body.
        id: u64,
        /// The job's ticket.
        ticket: u64,
        /// The maps, in the order of the seeds.
        maps: Vec<MapSample>,
    },
    /// Population progress.
    PopulateProgress {
        /// Bodies done.
        done: usize,
        /// Bodies asked for.
        of: usize,
    },
    /// Population finished (or was cancelled: `cancelled` and what was placed until then).
    Populated {
        /// The job's ticket.
        ticket: u64,
        /// (id, outcome) per request handled.
        outcomes: Vec<(u64, Outcome)>,
        /// Whether it was cancelled.
        cancelled: bool,
    },
    /// A job failed.
    Failed {
        /// The body it was for, if any.
        id: Option<u64>,
        /// The job's ticket (0 when none).
        ticket: u64,
        /// What went wrong.
        message: String,
    },
    /// What the worker is doing now (empty: idle).
    Status(String),
}

/// The scene's objects the worker keeps.
struct Loaded {
    scene: Arc<Scene>,
    bvh: Arc<TriangleBvh>,
    sdf: Option<Sdf>,
}

/// The worker's state, on its own thread.
struct State {
    /// The body model every body is made of.
    body: Arc<dyn Body>,
    /// The default body: the model's own.
    default_body: Arc<DefaultBody>,
    /// The model as shipped (on the default body).
    model: Option<PosaModel>,
    /// The model run on `body` where it is of another topology (none: `model` itself), or why
    /// it cannot run there.
    retargeted: Option<Result<PosaModel, String>>,
    loaded: Option<Loaded>,
    occupants: HashMap<u64, (BodyParams, Occupant)>,
    /// Capsule fits by shape (the betas' bits), for the occupants.
    fits: Vec<(Vec<u32>, Arc<posa::place::obstacle::CapsuleFit>)>,
    tickets: Arc<Tickets>,
    events: Sender<Event>,
    wake: Arc<dyn Fn() + Send + Sync>,
}

/// The UI's handle on the worker.
pub struct Worker {
    commands: Sender<Command>,
    events: Receiver<Event>,
    /// Tickets shared with the worker.
    pub tickets: Arc<Tickets>,
}

/// Lowers the calling thread's scheduling priority by 10 nice levels (Linux; elsewhere
/// nothing). A thread starts with its creator's value.
fn lower_priority() {
    #[cfg(target_os = "linux")]
    // SAFETY: plain system calls on the calling thread, no memory is passed
    unsafe {
        let tid = libc::gettid() as libc::id_t;
        let now = libc::getpriority(libc::PRIO_PROCESS, tid);
        libc::setpriority(libc::PRIO_PROCESS, tid, (now + 10).min(19));
    }
}

impl Worker {
    /// Starts the worker thread. `wake` is called after each event (the app's repaint request).
    pub fn spawn(body: Arc<DefaultBody>, wake: Arc<dyn Fn() + Send + Sync>) -> Self {
        let (commands, rx) = channel::<Command>();
        let (events_tx, events) = channel::<Event>();
        let tickets = Arc::new(Tickets::default());
        let t = tickets.clone();
        std::thread::Builder::new()
            .name("posa worker".into())
            .spawn(move || {
                let model = match PosaModel::bundled() {
                    Ok(m) => Some(m),
                    Err(e) => {
                        let _ = events_tx.send(Event::Failed {
                            id: None,
                            ticket: 0,
                            message: format!("the model did not load: {e}"),
                        });
                        None
                    }
                };
                let mut state = State {
                    body: body.clone(),
                    default_body: body,
                    model,
                    retargeted: None,
                    loaded: None,
                    occupants: HashMap::new(),
                    fits: Vec::new(),
                    tickets: t,
                    events: events_tx,
                    wake,
                };
                // the worker's own pool, below the UI's priority: a refinement yields the cores
                // to the UI thread and the rasteriser when they need them
                let pool = rayon::ThreadPoolBuilder::new()
                    .thread_name(|i| format!("posa worker {i}"))
                    .start_handler(|_| lower_priority())
                    .build();
                match pool {
                    Ok(pool) => pool.install(|| state.run(rx)),
                    Err(_) => state.run(rx),
                }
            })
            .expect("spawning a thread");
        Self { commands, events, tickets }
    }

    /// Sends a command (a stopped worker is reported by [`Worker::poll`]).
    pub fn send(&self, command: Command) {
        let _ = self.commands.send(command);
    }

    /// The events that arrived since the last call.
    pub fn poll(&self) -> Vec<Event> {
        let mut out = Vec::new();
        loop {
            match self.events.try_recv() {
                Ok(e) => out.push(e),
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    out.push(Event::Failed {
                        id: None,
                        ticket: 0,
                        message: "the worker stopped; restart the editor".into(),
                    });
                    break;
                }
            }
        }
        out
    }
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

impl State {
    fn emit(&self, e: Event) {
        let _ = self.events.send(e);
        (self.wake)();
    }

    fn run(&mut self, rx: Receiver<Command>) {
        while let Ok(first) = rx.recv() {
            let mut queue = vec![first];
            while let Ok(c) = rx.try_recv() {
                queue.push(c);
            }
            for c in queue {
                if self.superseded(&c) {
                    continue;
                }
                let (id, ticket) = match &c {
                    Command::Refine { id, ticket, .. }
                    | Command::SearchNear { id, ticket, .. }
                    | Command::Sample { id, ticket, .. } => (Some(*id), *ticket),
                    Command::Populate { ticket, .. } | Command::LoadScene { ticket, .. } => {
                        (None, *ticket)
                    }
                    _ => (None, 0),
                };
                let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| self.handle(c)));
                let message = match r {
                    Ok(Ok(())) => None,
                    Ok(Err(PlaceError::Cancelled)) => None,
                    Ok(Err(e)) => Some(e.to_string()),
                    Err(p) => Some(format!("the worker panicked: {}", panic_message(&*p))),
                };
                if let Some(message) = message {
                    self.emit(Event::Failed { id, ticket, message });
                }
                self.emit(Event::Status(String::new()));
            }
        }
    }

    /// Whether a queued command was overtaken by a newer ticket before it started.
    fn superseded(&self, c: &Command) -> bool {
        let t = &self.tickets;
        match c {
            Command::Refine { id, ticket, .. } | Command::SearchNear { id, ticket, .. } => {
                !t.is_current(*id, *ticket)
            }
            Command::Sample { id, ticket, .. } => !t.is_current(id ^ SAMPLE_SALT, *ticket),
            Command::Populate { ticket, .. } => !t.is_current(POPULATE_SLOT, *ticket),
            Command::LoadScene { ticket, .. } => !t.is_current(SCENE_SLOT, *ticket),
            _ => false,
        }
    }

    fn model(&self) -> Result<&PosaModel, PlaceError> {
        match &self.retargeted {
            Some(Ok(m)) => Ok(m),
            Some(Err(e)) => Err(PlaceError::Input(e.clone())),
            None => self
                .model
                .as_ref()
                .ok_or_else(|| PlaceError::Input("the model did not load".into())),
        }
    }

    fn world(&self) -> Result<World<'_>, PlaceError> {
        let l = self.loaded.as_ref().ok_or_else(|| PlaceError::Input("no scene is open".into()))?;
        let sdf = l.sdf.as_ref().ok_or_else(|| {
            PlaceError::Input("the scene's distance field is still building".into())
        })?;
        Ok(World { scene: &l.scene, bvh: &l.bvh, sdf })
    }

    /// Occupants of the other bodies, made once per body and parameters.
    fn occupants(&mut self, others: &[Other]) -> Result<Vec<Occupant>, PlaceError> {
        let mut out = Vec::with_capacity(others.len());
        for o in others {
            match self.occupants.get(&o.id) {
                Some((p, occ)) if *p == o.params => out.push(occ.clone()),
                _ => {
                    let key: Vec<u32> = o.params.betas.iter().map(|b| b.to_bits()).collect();
                    let fit = match self.fits.iter().find(|(k, _)| *k == key) {
                        Some((_, f)) => f.clone(),
                        None => {
                            let f = Arc::new(Occupant::fit(&*self.body, &o.params.betas)?);
                            // a few shapes at a time: the default and the ones being tried
                            if self.fits.len() >= 8 {
                                self.fits.remove(0);
                            }
                            self.fits.push((key, f.clone()));
                            f
                        }
                    };
                    let occ = Occupant::with_fit(&*self.body, &o.params, &fit)?;
                    self.occupants.insert(o.id, (o.params.clone(), occ.clone()));
                    out.push(occ);
                }
            }
        }
        let keep: Vec<u64> = others.iter().map(|o| o.id).collect();
        self.occupants.retain(|id, _| keep.contains(id));
        Ok(out)
    }

    fn handle(&mut self, c: Command) -> Result<(), PlaceError> {
        match c {
            Command::SetBody { body: BodyModel(body) } => {
                // the obstacles of other bodies were fitted to the old body
                self.occupants.clear();
                self.fits.clear();
                self.body = body;
                let Some(base) = &self.model else { return Ok(()) };
                let r = base
                    .retargeted(&*self.default_body, &*self.body)
                    .map_err(|e| format!("the model cannot run on this body: {e}"));
                // the default body's own topology runs the model as it is
                self.retargeted = match r {
                    Ok(m) if m.correspondence().is_none() => None,
                    r => Some(r),
                };
                match &self.retargeted {
                    Some(Err(e)) => Err(PlaceError::Input(e.clone())),
                    _ => Ok(()),
                }
            }
            Command::LoadScene { path, import, labels, ticket } => {
                self.load_scene(path, import, labels, ticket)
            }
            Command::Refine { id, ticket, request, others, map_seed, optimise_pose } => {
                let placed =
                    self.refine_streaming(id, ticket, &request, &others, map_seed, optimise_pose)?;
                self.emit_refined(id, ticket, placed, true);
                Ok(())
            }
            Command::SearchNear { id, ticket, request, others, map_seed, region } => {
                // first the quick local refinement, drawn as it goes, then the search of the
                // disc around the drop point (every support surface and orientation there);
                // the better of the two that passes the check stays
                let near = self.refine_streaming(id, ticket, &request, &others, map_seed, false);
                if let Ok(placed) = &near {
                    self.emit_refined(id, ticket, placed.clone(), false);
                }
                self.emit(Event::Status(format!("searching around {}", request.name)));
                let occupants = self.occupants(&others)?;
                let mut settings = PopulateSettings { seed: map_seed, ..Default::default() };
                settings.search.region = Some(region);
                let world = self.world()?;
                let model = self.model()?;
                let tickets = self.tickets.clone();
                let searched = place_one(
                    &world,
                    &*self.body,
                    model,
                    &request,
                    &occupants,
                    &settings,
                    map_seed,
                    &|_| tickets.is_current(id, ticket),
                );
                if !self.tickets.is_current(id, ticket) {
                    return Err(PlaceError::Cancelled);
                }
                let acceptable = |p: &Placed| p.check.passes(&settings);
                let found = match searched {
                    Ok(Outcome::Placed(p)) => Some(p),
                    Ok(Outcome::Unplaced { .. }) | Err(PlaceError::NoPlace(_)) => None,
                    Err(e) => return Err(e),
                };
                let placed = match (near, found) {
                    (Ok(n), Some(f)) => {
                        let search_wins = !acceptable(&n) || f.terms.total() < n.terms.total();
                        if search_wins {
                            *f
                        } else {
                            let mut n = n;
                            n.alternatives = std::iter::once((f.params.clone(), f.terms.total()))
                                .chain(f.alternatives.iter().cloned())
                                .collect();
                            n
                        }
                    }
                    (Ok(n), None) => n,
                    (Err(_), Some(f)) => *f,
                    (Err(e), None) => return Err(e),
                };
                self.emit_refined(id, ticket, placed, true);
                Ok(())
            }
            Command::Sample { id, ticket, params, seeds } => {
                self.emit(Event::Status("sampling feature maps".into()));
                let posed =
                    self.body.pose(&params).map_err(|e| PlaceError::Input(e.to_string()))?;
                let model = self.model()?;
                // the maps placement will use: filtered by the open scene's classes
                let present = self.loaded.as_ref().map(|l| l.scene.classes_present());
                let mut maps = Vec::with_capacity(seeds.len());
                for &seed in &seeds {
                    if !self.tickets.is_current(id ^ SAMPLE_SALT, ticket) {
                        return Err(PlaceError::Cancelled);
                    }
                    let m = match &present {
                        Some(present) => model.sample_in_scene(&posed, &params, 1, seed, present),
                        None => model.sample(&posed, &params, 1, seed),
                    }
                    .map_err(|e| PlaceError::Input(e.to_string()))?;
                    let (contact, class) = model.on_full_body(&m[0]);
                    let thumbnail =
                        map_thumbnail(&posed.vertices, self.body.faces(), &contact, &class);
                    let summary = contact_summary(&contact, &class);
                    maps.push(MapSample { seed, contact, class, thumbnail, summary });
                }
                self.emit(Event::Sampled { id, ticket, maps });
                Ok(())
            }
            Command::Populate { ticket, requests, others, seed } => {
                self.populate(ticket, requests, others, seed)
            }
            Command::Relabel { part, class } => {
                let l = self
                    .loaded
                    .as_mut()
                    .ok_or_else(|| PlaceError::Input("no scene is open".into()))?;
                let mut scene = (*l.scene).clone();
                scene.set_part_label(part, class).map_err(|e| PlaceError::Input(e.to_string()))?;
                if let Some(sdf) = &mut l.sdf
                    && sdf.relabel(&scene).is_err()
                {
                    // floor changed: distances change too, build again
                    l.sdf = None;
                }
                l.scene = Arc::new(scene);
                let scene = l.scene.clone();
                let rebuild = l.sdf.is_none();
                self.emit(Event::Relabelled { scene });
                if rebuild {
                    self.build_sdf(SCENE_SLOT, self.tickets_current_scene())?;
                }
                Ok(())
            }
            #[cfg(test)]
            Command::Panic => panic!("a test asked the worker to panic"),
        }
    }

    fn emit_refined(&self, id: u64, ticket: u64, placed: Placed, last: bool) {
        self.emit(Event::Refined { id, ticket, placed: Box::new(placed), last });
    }

    /// Samples the body's map and refines it from where it stands (after choosing its start
    /// height: [`posa::place::settle_start`]), sending the intermediate states to the UI.
    fn refine_streaming(
        &mut self,
        id: u64,
        ticket: u64,
        request: &Request,
        others: &[Other],
        map_seed: u64,
        optimise_pose: bool,
    ) -> Result<Placed, PlaceError> {
        self.emit(Event::Status(format!("refining {}", request.name)));
        let occupants = self.occupants(others)?;
        let settings = PopulateSettings {
            seed: map_seed,
            pose: optimise_pose.then(PoseSettings::default),
            ..Default::default()
        };
        let world = self.world()?;
        let model = self.model()?;
        let tickets = self.tickets.clone();
        let events = self.events.clone();
        let wake = self.wake.clone();
        let mut last = Instant::now();
        let placed = refine_one(
            &world,
            &*self.body,
            model,
            request,
            &occupants,
            &settings,
            &NearSettings { settle: true, ..Default::default() },
            &mut |s| {
                if !tickets.is_current(id, ticket) {
                    return false;
                }
                // at most one state per 8 ms: the UI draws at most that often
                if last.elapsed().as_secs_f32() > 0.008 {
                    last = Instant::now();
                    let _ = events.send(Event::Step { id, ticket, rigid: s.rigid, terms: s.terms });
                    wake();
                }
                true
            },
        )?;
        if !self.tickets.is_current(id, ticket) {
            return Err(PlaceError::Cancelled);
        }
        Ok(placed)
    }

    fn tickets_current_scene(&self) -> u64 {
        self.tickets
            .latest
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get(&SCENE_SLOT)
            .copied()
            .unwrap_or(0)
    }

    fn load_scene(
        &mut self,
        path: PathBuf,
        import: ImportOptions,
        labels: Vec<(String, u8)>,
        ticket: u64,
    ) -> Result<(), PlaceError> {
        self.emit(Event::Status(format!("opening {}", path.display())));
        let mut scene =
            Scene::import(&path, &import).map_err(|e| PlaceError::Input(e.to_string()))?;
        let mut warnings: Vec<String> =
            scene.warnings.iter().map(|w| format!("{}: {w}", path.display())).collect();
        for (name, class) in &labels {
            match scene.parts.iter().position(|p| &p.name == name) {
                Some(i) => {
                    scene.set_part_label(i, *class).map_err(|e| PlaceError::Input(e.to_string()))?
                }
                None => warnings.push(format!(
                    "{}: the project fixes the label of part `{name}`, which the scene does not have",
                    path.display()
                )),
            }
        }
        let bvh = Arc::new(TriangleBvh::build(&scene.vertices, &scene.triangles));
        let scene = Arc::new(scene);
        self.loaded = Some(Loaded { scene: scene.clone(), bvh: bvh.clone(), sdf: None });
        self.occupants.clear();
        self.emit(Event::SceneLoaded { path, scene, bvh, warnings });
        self.build_sdf(SCENE_SLOT, ticket)
    }

    fn build_sdf(&mut self, slot: u64, ticket: u64) -> Result<(), PlaceError> {
        let Some(l) = &self.loaded else { return Ok(()) };
        self.emit(Event::Status("building the distance field".into()));
        let t0 = Instant::now();
        let tickets = self.tickets.clone();
        let events = self.events.clone();
        let wake = self.wake.clone();
        let last = Mutex::new(Instant::now());
        let progress = move |f: f32| {
            let mut l = last.lock().unwrap_or_else(|e| e.into_inner());
            if l.elapsed().as_secs_f32() > 0.05 {
                *l = Instant::now();
                let _ = events.send(Event::SdfProgress(f));
                wake();
            }
            tickets.is_current(slot, ticket)
        };
        let (sdf, outcome) =
            posa::sdf_cache::build_cached(&l.scene, &l.bvh, SdfSettings::default(), &progress)
                .map_err(|e| match e {
                    posa::sdf::SdfError::Cancelled => PlaceError::Cancelled,
                    e => PlaceError::Input(e.to_string()),
                })?;
        let cached = matches!(outcome, posa::sdf_cache::CacheOutcome::Hit(_));
        if let Some(l) = &mut self.loaded {
            l.sdf = Some(sdf);
        }
        self.emit(Event::SdfReady { cached, seconds: t0.elapsed().as_secs_f32() });
        Ok(())
    }

    fn populate(
        &mut self,
        ticket: u64,
        requests: Vec<(u64, Request)>,
        others: Vec<Other>,
        seed: u64,
    ) -> Result<(), PlaceError> {
        self.emit(Event::Status(format!("populating: {} bodies", requests.len())));
        let occupants = self.occupants(&others)?;
        let world = self.world()?;
        let model = self.model()?;
        let settings = PopulateSettings { seed, ..Default::default() };
        let reqs: Vec<Request> = requests.iter().map(|(_, r)| r.clone()).collect();
        let tickets = self.tickets.clone();
        let events = self.events.clone();
        let wake = self.wake.clone();
        let of = reqs.len();
        let last_done = Mutex::new(usize::MAX);
        let result =
            populate_with(&world, &*self.body, model, &reqs, occupants, &settings, &|i, _f| {
                let mut l = last_done.lock().unwrap_or_else(|e| e.into_inner());
                if *l != i {
                    *l = i;
                    let _ = events.send(Event::PopulateProgress { done: i, of });
                    wake();
                }
                tickets.is_current(POPULATE_SLOT, ticket)
            });
        let (outcomes, cancelled) = match result {
            Ok(o) => (o, false),
            Err((PlaceError::Cancelled, partial)) => (partial, true),
            Err((e, _)) => return Err(e),
        };
        let outcomes = outcomes.into_iter().zip(&requests).map(|(o, (id, _))| (*id, o)).collect();
        self.emit(Event::Populated { ticket, outcomes, cancelled });
        Ok(())
    }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    /// The nice value in a `/proc/.../stat` file.
    fn nice_in(stat: &std::path::Path) -> i64 {
        let stat = std::fs::read_to_string(stat).unwrap();
        // after the name in parentheses: state is field 3, nice field 19
        let rest = &stat[stat.rfind(')').unwrap() + 2..];
        rest.split(' ').nth(16).unwrap().parse().unwrap()
    }

    /// The nice value of each thread of this process whose name starts with `prefix`.
    fn nice_of_threads(prefix: &str) -> Vec<i64> {
        let mut out = Vec::new();
        for task in std::fs::read_dir("/proc/self/task").unwrap().flatten() {
            let comm = std::fs::read_to_string(task.path().join("comm")).unwrap_or_default();
            if comm.starts_with(prefix) {
                out.push(nice_in(&task.path().join("stat")));
            }
        }
        out
    }

    #[test]
    fn the_worker_pool_runs_below_the_ui_priority() {
        let body = Arc::new(DefaultBody::bundled().unwrap());
        let _worker = Worker::spawn(body, Arc::new(|| {}));
        let t0 = std::time::Instant::now();
        let mut nice = Vec::new();
        while nice.is_empty() && t0.elapsed().as_secs() < 20 {
            std::thread::sleep(std::time::Duration::from_millis(20));
            nice = nice_of_threads("posa worker ");
        }
        assert!(!nice.is_empty(), "no worker pool threads");
        // the thread that started it (the UI's, here the test's) keeps its priority
        let own = nice_in(std::path::Path::new("/proc/thread-self/stat"));
        assert!(nice.iter().all(|&n| n == (own + 10).min(19)), "{nice:?}, own {own}");
    }
}
