//! The reducer of the worker's [`Event`]s: each one lands in the app's state (the scene and its
//! field, a body's intermediate and final placements, sampled maps, the population), unless a
//! newer ticket made it stale.

use super::state::{App, BodyState, Drag, FieldState};
use crate::ui::worker::{Event, MapSample, SAMPLE_SALT, SCENE_SLOT};
use eframe::egui;
use posa::bvh::TriangleBvh;
use posa::place::populate::{Outcome, Placed};
use posa::place::{Rigid, Terms};
use posa::scene::Scene;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

impl App {
    /// Handles the worker's events, then polls the editor's own jobs (exports, scans, the body
    /// model, the file dialogs).
    pub fn handle_events(&mut self, ctx: &egui::Context) {
        for e in self.worker.poll() {
            self.on_event(ctx, e);
        }
        self.poll_jobs();
    }

    /// Applies one event of the worker.
    fn on_event(&mut self, ctx: &egui::Context, e: Event) {
        match e {
            Event::SceneLoaded { path, scene, bvh, warnings } => {
                self.on_scene_loaded(path, scene, bvh, warnings)
            }
            Event::SdfProgress(f) => self.field = FieldState::Building(f),
            Event::SdfReady { cached, seconds } => self.on_field_ready(cached, seconds),
            Event::Relabelled { scene } => self.set_scene(scene),
            Event::Step { id, ticket, rigid, terms } => self.on_step(id, ticket, rigid, terms),
            Event::Refined { id, ticket, placed, last } => {
                self.on_refined(id, ticket, &placed, last)
            }
            Event::Sampled { id, ticket, maps } => self.on_sampled(ctx, id, ticket, maps),
            Event::SuggestProgress(f) => {
                if let Some(s) = &mut self.suggesting {
                    s.1 = f;
                }
            }
            Event::SuggestFound { ticket, best } => {
                if self.suggesting.is_some_and(|s| s.0 == ticket) {
                    self.set_suggestions(best);
                }
            }
            Event::Suggested { ticket, best, of } => {
                if self.suggesting.is_some_and(|s| s.0 == ticket) {
                    self.suggesting = None;
                    self.tell(
                        format!("suggested: the best {} of {of} poses here", best.len()),
                        false,
                    );
                    self.set_suggestions(best);
                }
            }
            Event::PopulateProgress { done, of } => {
                if let Some(p) = &mut self.populating {
                    p.1 = done;
                    p.2 = of;
                }
            }
            Event::Populated { ticket, outcomes, cancelled } => {
                self.on_populated(ticket, outcomes, cancelled)
            }
            Event::Failed { id, ticket, message } => self.on_failed(id, ticket, message),
            Event::Status(s) => self.status = s,
        }
    }

    /// A scene was imported: frame it if it is another one, and send the hand-fixed labels.
    fn on_scene_loaded(
        &mut self,
        path: PathBuf,
        scene: Arc<Scene>,
        bvh: Arc<TriangleBvh>,
        warnings: Vec<String>,
    ) {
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

    /// The field is ready: the bodies that waited for it are refined.
    fn on_field_ready(&mut self, cached: bool, seconds: f32) {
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
            .filter(|(_, v)| matches!(v.state, BodyState::Failed(_)) || v.terms.is_none())
            .map(|(id, _)| *id)
            .collect();
        for id in waiting {
            if self.project.body(id).is_some_and(|b| !b.locked) && self.views[&id].check.is_none() {
                self.refine(id);
            }
        }
    }

    /// A state of a refinement in progress: drawn unless the body is being dragged.
    fn on_step(&mut self, id: u64, ticket: u64, rigid: Rigid, terms: Terms) {
        if let Some(v) = self.views.get_mut(&id)
            && v.ticket == ticket
            && !matches!(self.drag, Some(Drag::Body { id: d, .. }) if d == id)
        {
            v.live = rigid;
            // the figures follow the body as it settles
            v.terms = Some(terms);
        }
    }

    /// A refinement's result (the last one of its job or a quicker one before it).
    fn on_refined(&mut self, id: u64, ticket: u64, placed: &Placed, last: bool) {
        if self.views.get(&id).is_some_and(|v| v.ticket == ticket) {
            // the result belongs to the edit that started it: one undo step
            self.apply_placed(id, placed);
            if last {
                self.refinements += 1;
            } else if let Some(v) = self.views.get_mut(&id) {
                v.state = BodyState::Refining(Instant::now());
            }
        }
    }

    /// Maps sampled for a body: its colours if it has none, and the strip (with its
    /// thumbnails as textures) when more than one was asked for.
    fn on_sampled(&mut self, ctx: &egui::Context, id: u64, ticket: u64, maps: Vec<MapSample>) {
        if !self.worker.tickets.is_current(id ^ SAMPLE_SALT, ticket) {
            return;
        }
        let single = maps.len() == 1;
        let Some(v) = self.views.get_mut(&id) else { return };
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
                        [m.thumbnail.width() as usize, m.thumbnail.height() as usize],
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

    /// The population finished (or was cancelled): its bodies join the project as one edit.
    fn on_populated(&mut self, ticket: u64, outcomes: Vec<(u64, Outcome)>, cancelled: bool) {
        if self.populating.is_some_and(|p| p.0 != ticket) && !cancelled {
            return;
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
                    // the map the run placed it with, so that a later refinement uses the
                    // same one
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
                Outcome::Unplaced { name, reason } => failures.push(format!("{name}: {reason}")),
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

    /// A job failed: its body (or the population, or the field) says so.
    fn on_failed(&mut self, id: Option<u64>, ticket: u64, message: String) {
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
            return;
        }
        if ticket != 0 && self.worker.tickets.is_current(SCENE_SLOT, ticket) {
            self.field = FieldState::Failed(message.clone());
        }
        self.tell(message, true);
    }

    /// Makes a placement the body's: its parameters in the project, its view posed there.
    pub(super) fn apply_placed(&mut self, id: u64, placed: &Placed) {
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
}
