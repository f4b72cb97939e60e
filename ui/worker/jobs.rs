//! The jobs the worker runs on its thread: loading a scene and building its field, sampling
//! maps, refining and searching placements, populating; each reports through [`Event`]s and
//! stops when its ticket is superseded. A panic in a job is caught and reported.

use super::command::{BodyModel, Command, Other};
use super::event::{Event, MapSample, THUMBNAIL, contact_summary};
use super::tickets::{POPULATE_SLOT, SAMPLE_SALT, SCENE_SLOT, SUGGEST_SLOT, Tickets};
use glam::Vec3;
use posa::body::{Body, BodyParams, DefaultBody};
use posa::bvh::TriangleBvh;
use posa::features::{contact_probability_color, generated_class_color};
use posa::model::PosaModel;
use posa::place::populate::{Occupant, Outcome, Placed, PopulateSettings, Request, World};
use posa::place::pose_refine::PoseSettings;
use posa::place::search::NearSettings;
use posa::place::{Affordances, PlaceError, Placer, place_one_in, populate_with, refine_one_in};
use posa::render::{ViewDir, render_views};
use posa::scene::{ImportOptions, Scene};
use posa::sdf::{Sdf, SdfSettings};
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::time::Instant;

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

/// The scene's objects the worker keeps.
struct Loaded {
    scene: Arc<Scene>,
    bvh: Arc<TriangleBvh>,
    sdf: Option<Sdf>,
    /// What the room affords, found once its field is ready and again when a part's class
    /// changes (classes decide some kinds: a table is no seat); every placement reads it.
    room: Option<Affordances>,
}

/// The worker's state, on its own thread.
pub(super) struct State {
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

/// What a caught panic said.
fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

impl State {
    /// The worker's state for bodies of `body`, with the shipped model (a model that does not
    /// load is reported on `events`; the jobs that need it fail).
    pub(super) fn new(
        body: Arc<DefaultBody>,
        tickets: Arc<Tickets>,
        events: Sender<Event>,
        wake: Arc<dyn Fn() + Send + Sync>,
    ) -> Self {
        let model = match PosaModel::bundled() {
            Ok(m) => Some(m),
            Err(e) => {
                let _ = events.send(Event::Failed {
                    id: None,
                    ticket: 0,
                    message: format!("the model did not load: {e}"),
                });
                None
            }
        };
        State {
            body: body.clone(),
            default_body: body,
            model,
            retargeted: None,
            loaded: None,
            occupants: HashMap::new(),
            fits: Vec::new(),
            tickets,
            events,
            wake,
        }
    }

    /// Sends an event and wakes the UI.
    fn emit(&self, e: Event) {
        let _ = self.events.send(e);
        (self.wake)();
    }

    /// Runs the commands from `rx` until the UI's handle is dropped: each batch that arrived
    /// together in order, skipping those a newer ticket overtook; a failure or a panic becomes a
    /// [`Event::Failed`].
    pub(super) fn run(&mut self, rx: Receiver<Command>) {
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
                    Command::Populate { ticket, .. }
                    | Command::Fill { ticket, .. }
                    | Command::LoadScene { ticket, .. }
                    | Command::Suggest { ticket, .. } => (None, *ticket),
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
            Command::Populate { ticket, .. } | Command::Fill { ticket, .. } => {
                !t.is_current(POPULATE_SLOT, *ticket)
            }
            Command::Suggest { ticket, .. } => !t.is_current(SUGGEST_SLOT, *ticket),
            Command::LoadScene { ticket, .. } => !t.is_current(SCENE_SLOT, *ticket),
            _ => false,
        }
    }

    /// The model that runs on the current body (or why none does).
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

    /// The open scene with its field, as placement takes it, and what it affords.
    fn world(&self) -> Result<(World<'_>, &Affordances), PlaceError> {
        let l = self.loaded.as_ref().ok_or_else(|| PlaceError::Input("no scene is open".into()))?;
        let building = || PlaceError::Input("the scene's distance field is still building".into());
        let sdf = l.sdf.as_ref().ok_or_else(building)?;
        let room = l.room.as_ref().ok_or_else(building)?;
        Ok((World { scene: &l.scene, bvh: &l.bvh, sdf }, room))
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
            Command::SetBody { body: BodyModel(body) } => self.set_body(body),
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
                self.search_near(id, ticket, &request, &others, map_seed, region)
            }
            Command::Sample { id, ticket, params, seeds } => {
                self.sample(id, ticket, &params, &seeds)
            }
            Command::Populate { ticket, requests, others, seed, variety } => {
                self.populate(ticket, requests, others, seed, variety)
            }
            Command::Fill { ticket, target, requests, others, seed } => {
                self.fill(ticket, target, &requests, &others, seed)
            }
            Command::Suggest { ticket, at, requests, others } => {
                self.suggest(ticket, at, &requests, &others)
            }
            Command::Relabel { part, class } => self.relabel(part, class),
            #[cfg(test)]
            Command::Panic => panic!("a test asked the worker to panic"),
        }
    }

    /// Makes every body of `body`: the model is retargeted to it (unless it is of the default
    /// body's topology).
    fn set_body(&mut self, body: Arc<dyn Body>) -> Result<(), PlaceError> {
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

    /// First the quick local refinement, drawn as it goes, then the search of the disc
    /// `region` around the drop point (every support surface and orientation there); the better
    /// of the two that passes the check stays, the other's placements as its alternatives.
    fn search_near(
        &mut self,
        id: u64,
        ticket: u64,
        request: &Request,
        others: &[Other],
        map_seed: u64,
        region: [f32; 3],
    ) -> Result<(), PlaceError> {
        let near = self.refine_streaming(id, ticket, request, others, map_seed, false);
        if let Ok(placed) = &near {
            self.emit_refined(id, ticket, placed.clone(), false);
        }
        self.emit(Event::Status(format!("searching around {}", request.name)));
        let occupants = self.occupants(others)?;
        let mut settings = PopulateSettings { seed: map_seed, ..Default::default() };
        settings.search.region = Some(region);
        let (world, room) = self.world()?;
        let model = self.model()?;
        let tickets = self.tickets.clone();
        let searched = place_one_in(
            &Placer { world, body: &*self.body, model, settings: &settings },
            room,
            request,
            &occupants,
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

    /// Samples one map per seed for a body (filtered by the open scene's classes), each with
    /// its thumbnail and summary.
    fn sample(
        &mut self,
        id: u64,
        ticket: u64,
        params: &BodyParams,
        seeds: &[u64],
    ) -> Result<(), PlaceError> {
        self.emit(Event::Status("sampling feature maps".into()));
        let posed = self.body.pose(params).map_err(|e| PlaceError::Input(e.to_string()))?;
        let model = self.model()?;
        // the maps placement will use: filtered by the open scene's classes
        let present = self.loaded.as_ref().map(|l| l.scene.classes_present());
        let mut maps = Vec::with_capacity(seeds.len());
        for &seed in seeds {
            if !self.tickets.is_current(id ^ SAMPLE_SALT, ticket) {
                return Err(PlaceError::Cancelled);
            }
            let m = match &present {
                Some(present) => model.sample_in_scene(&posed, params, 1, seed, present),
                None => model.sample(&posed, params, 1, seed),
            }
            .map_err(|e| PlaceError::Input(e.to_string()))?;
            let (contact, class) = model.on_full_body(&m[0]);
            let thumbnail = map_thumbnail(&posed.vertices, self.body.faces(), &contact, &class);
            let summary = contact_summary(&contact, &class);
            maps.push(MapSample { seed, contact, class, thumbnail, summary });
        }
        self.emit(Event::Sampled { id, ticket, maps });
        Ok(())
    }

    /// Gives a scene part a class by hand; the field is built again if the floor changed.
    fn relabel(&mut self, part: usize, class: u8) -> Result<(), PlaceError> {
        let l = self.loaded.as_mut().ok_or_else(|| PlaceError::Input("no scene is open".into()))?;
        let mut scene = (*l.scene).clone();
        scene.set_part_label(part, class).map_err(|e| PlaceError::Input(e.to_string()))?;
        if let Some(sdf) = &mut l.sdf
            && sdf.relabel(&scene).is_err()
        {
            // floor changed: distances change too, build again
            l.sdf = None;
        }
        // the classes changed: so may what the room affords (found again with the field)
        l.room =
            l.sdf.as_ref().map(|sdf| Affordances::find(&World { scene: &scene, bvh: &l.bvh, sdf }));
        l.scene = Arc::new(scene);
        let scene = l.scene.clone();
        let rebuild = l.sdf.is_none();
        self.emit(Event::Relabelled { scene });
        if rebuild {
            self.build_sdf(SCENE_SLOT, self.tickets_current_scene())?;
        }
        Ok(())
    }

    /// Reports a refinement's result (`last`: the job's final one).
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
        let (world, room) = self.world()?;
        let model = self.model()?;
        let tickets = self.tickets.clone();
        let events = self.events.clone();
        let wake = self.wake.clone();
        let mut last = Instant::now();
        let placed = refine_one_in(
            &Placer { world, body: &*self.body, model, settings: &settings },
            room,
            request,
            &occupants,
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

    /// The newest ticket of the scene's slot (0: none).
    fn tickets_current_scene(&self) -> u64 {
        self.tickets.latest(SCENE_SLOT).unwrap_or(0)
    }

    /// Imports a scene, applies the hand-fixed `labels`, builds its BVH and then its field.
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
        self.loaded =
            Some(Loaded { scene: scene.clone(), bvh: bvh.clone(), sdf: None, room: None });
        self.occupants.clear();
        self.emit(Event::SceneLoaded { path, scene, bvh, warnings });
        self.build_sdf(SCENE_SLOT, ticket)
    }

    /// Builds (or reads the cached) field of the open scene, reporting progress; stops when
    /// `ticket` is no longer the newest of `slot`.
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
            posa::sdf::cache::build_cached(&l.scene, &l.bvh, SdfSettings::default(), &progress)
                .map_err(|e| match e {
                    posa::sdf::SdfError::Cancelled => PlaceError::Cancelled,
                    e => PlaceError::Input(e.to_string()),
                })?;
        let cached = matches!(outcome, posa::sdf::cache::CacheOutcome::Hit(_));
        if let Some(l) = &mut self.loaded {
            l.room = Some(Affordances::find(&World { scene: &l.scene, bvh: &l.bvh, sdf: &sdf }));
            l.sdf = Some(sdf);
        }
        self.emit(Event::SdfReady { cached, seconds: t0.elapsed().as_secs_f32() });
        Ok(())
    }

    /// The population search: places `requests` among `others`, reporting progress; what
    /// was placed until a cancel is reported too.
    /// Ranks `requests` at `at` (`posa::place::suggest`) and sends the best three.
    fn suggest(
        &mut self,
        ticket: u64,
        at: glam::Vec3,
        requests: &[Request],
        others: &[Other],
    ) -> Result<(), PlaceError> {
        self.emit(Event::Status(format!("suggesting: {} poses", requests.len())));
        let occupants = self.occupants(others)?;
        let (world, room) = self.world()?;
        let model = self.model()?;
        let settings = PopulateSettings::default();
        let tickets = self.tickets.clone();
        let events = self.events.clone();
        let wake = self.wake.clone();
        let ranked = posa::place::suggest_with(
            &Placer { world, body: &*self.body, model, settings: &settings },
            room,
            requests,
            &occupants,
            &posa::place::SuggestSettings { at, radius: 0.75, seed: 0 },
            &|f| {
                let _ = events.send(Event::SuggestProgress(f));
                wake();
                tickets.is_current(SUGGEST_SLOT, ticket)
            },
            &|best| {
                let best = best.iter().map(|p| (*p).clone()).collect();
                let _ = events.send(Event::SuggestFound { ticket, best });
                wake();
            },
        )?;
        let best: Vec<Placed> = ranked.iter().filter_map(|s| s.placed().cloned()).take(3).collect();
        self.emit(Event::Suggested { ticket, best, of: requests.len() });
        Ok(())
    }

    /// The progress of a population or a fill with `ticket`: given (person, people), it sends
    /// [`Event::PopulateProgress`] when the person changes and says whether to go on.
    fn population_progress(&self, ticket: u64) -> impl Fn(usize, usize) -> bool + Sync + use<> {
        let tickets = self.tickets.clone();
        let events = self.events.clone();
        let wake = self.wake.clone();
        let last_done = Mutex::new(usize::MAX);
        move |i, of| {
            let mut l = last_done.lock().unwrap_or_else(|e| e.into_inner());
            if *l != i {
                *l = i;
                let _ = events.send(Event::PopulateProgress { done: i, of });
                wake();
            }
            tickets.is_current(POPULATE_SLOT, ticket)
        }
    }

    fn fill(
        &mut self,
        ticket: u64,
        target: posa::place::fill::Target,
        requests: &[Request],
        others: &[Other],
        seed: u64,
    ) -> Result<(), PlaceError> {
        self.emit(Event::Status(format!("filling {}", target.name)));
        let occupants = self.occupants(others)?;
        let (world, _) = self.world()?;
        let model = self.model()?;
        let settings = PopulateSettings { seed, ..Default::default() };
        let categories = requests
            .iter()
            .map(|r| {
                let posed =
                    self.body.pose(&r.params).map_err(|e| PlaceError::Input(e.to_string()))?;
                Ok(posa::place::Category::of(&posed))
            })
            .collect::<Result<Vec<_>, PlaceError>>()?;
        let report = self.population_progress(ticket);
        let filled = posa::place::fill::fill_with(
            &Placer { world, body: &*self.body, model, settings: &settings },
            &[target],
            requests,
            &categories,
            occupants,
            &|i, of, _f| report(i, of),
        );
        let (outcomes, cancelled) = match filled {
            Ok(o) => (o.into_iter().map(|(_, o)| (0, o)).collect(), false),
            Err(PlaceError::Cancelled) => (Vec::new(), true),
            Err(e) => return Err(e),
        };
        self.emit(Event::Populated { ticket, outcomes, cancelled });
        Ok(())
    }

    fn populate(
        &mut self,
        ticket: u64,
        mut requests: Vec<(u64, Request)>,
        others: Vec<Other>,
        seed: u64,
        variety: posa::pose::variety::Variety,
    ) -> Result<(), PlaceError> {
        self.emit(Event::Status(format!("populating: {} bodies", requests.len())));
        // varied here, off the UI thread: a shape is solved for its height
        for (k, (_, r)) in requests.iter_mut().enumerate() {
            r.params = posa::pose::variety::vary(&*self.body, &r.params, variety, seed, k)
                .map_err(|e| PlaceError::Input(e.to_string()))?;
        }
        let occupants = self.occupants(&others)?;
        let (world, _) = self.world()?;
        let model = self.model()?;
        let settings = PopulateSettings { seed, ..Default::default() };
        let reqs: Vec<Request> = requests.iter().map(|(_, r)| r.clone()).collect();
        let report = self.population_progress(ticket);
        let of = reqs.len();
        let result = populate_with(
            &Placer { world, body: &*self.body, model, settings: &settings },
            &reqs,
            occupants,
            &|i, _f| report(i, of),
        );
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
