//! Edits of the document: adding, moving, turning, locking and deleting bodies, their maps and
//! alternatives, hand-fixed part classes, the population, undo/redo, and keeping the views of
//! the bodies in step with the project.

use super::state::{App, BodyState, BodyView, FieldState, Message};
use crate::ui::worker::{Command, Other, POPULATE_SLOT, SAMPLE_SALT, SUGGEST_SLOT};
use glam::{Quat, Vec3};
use posa::body::BodyParams;
use posa::place::Rigid;
use posa::place::populate::Request;
use posa::scene::labels::{CLASSES, class_id};
use std::collections::HashMap;
use std::path::PathBuf;
use std::time::Instant;

/// The poses "Fill this part" fills seats and beds with (the designed sitters and liers, as
/// `posa populate --on` by default).
const FILL_POSES: [&str; 5] =
    ["sit_upright", "sit_relaxed", "sit_reclined", "lie_back", "lie_side"];

impl App {
    /// Records an edit for undo (call before changing the project).
    pub(super) fn record(&mut self, label: &str) {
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
        let seeds = (0..n)
            .map(|k| if k == 0 { b.map_seed } else { posa::seed::pair(b.map_seed, k) })
            .collect();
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

    /// Adds a body of `params` (named `name`, its pose called `pose`) with its pelvis above
    /// `at` and its lowest point on it, turned by `yaw`, selects it and refines it.
    pub(super) fn add_body_with(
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
        let seed = posa::seed::pair(self.project.next_id, 7);
        let id = self.project.add_body(name, pose, params, seed);
        self.selected = Some(id);
        self.sync_views();
        self.search_here(id);
        Some(id)
    }

    /// The top centre of a scene part's box (where a body dropped "on" it lands): the part
    /// with that name, or else the first part of the class with that name (`bed`, `sofa`).
    /// Drops a pose on a scene part as a drag from the library would: `POSE@PART`, or
    /// `POSE@CLASS` for the first part of a class (`lie_back@bed`). The error says which half
    /// of the spec names nothing.
    pub fn place_spec(&mut self, spec: &str) -> Result<u64, String> {
        let Some((pose, part)) = spec.split_once('@') else {
            return Err(format!("--place {spec}: expected POSE@PART"));
        };
        let Some(i) = self.library.poses().iter().position(|p| p.name == pose) else {
            return Err(format!("--place {spec}: no pose `{pose}` in the library"));
        };
        let Some(at) = self.part_top(part) else {
            return Err(format!("--place {spec}: the scene has no part or class `{part}`"));
        };
        let yaw = self.camera.yaw;
        self.add_body(i, at, yaw).ok_or_else(|| format!("--place {spec}: the body was not added"))
    }

    /// Drops the poses asked for at start ([`super::Options::place`]) once the field is
    /// ready; a spec that names nothing is said in the status bar.
    pub(super) fn place_pending(&mut self) {
        if self.pending_place.is_empty() || self.field != FieldState::Ready || self.scene.is_none()
        {
            return;
        }
        for spec in std::mem::take(&mut self.pending_place) {
            if let Err(e) = self.place_spec(&spec) {
                self.tell(e, true);
            }
        }
    }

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
            b.map_seed = posa::seed::pair(b.map_seed, 0x51);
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
        // the people on it settle again under its new class (the worker relabels first: it
        // takes commands in order)
        for id in self.bodies_on_part(part) {
            self.refine(id);
        }
    }

    /// The bodies touching scene part `part` or within 5 cm of its bounding box.
    pub fn bodies_on_part(&self, part: usize) -> Vec<u64> {
        let Some(scene) = &self.scene else { return Vec::new() };
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for (t, &p) in scene.triangles.iter().zip(&scene.triangle_part) {
            if p as usize == part {
                for &i in t {
                    let v = scene.vertices[i as usize];
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
        }
        if !lo.is_finite() || !hi.is_finite() {
            return Vec::new();
        }
        let (lo, hi) = (lo - Vec3::splat(0.05), hi + Vec3::splat(0.05));
        self.project
            .bodies
            .iter()
            .filter(|b| {
                self.views.get(&b.id).is_some_and(|v| {
                    let m = Self::body_transform(v);
                    v.vertices.iter().any(|p| {
                        let w = m.transform_point3(*p);
                        w.cmpge(lo).all() && w.cmple(hi).all()
                    })
                })
            })
            .map(|b| b.id)
            .collect()
    }

    /// Sends the worker the label changes of the project since the last call.
    pub(super) fn sync_labels(&mut self) {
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
            variety: posa::pose::variety::Variety {
                shape: self.populate_vary_shape,
                pose: self.populate_vary_pose,
                look: false,
            },
        });
    }

    /// Fills scene part `part`'s seats and beds on the worker, one person per place: the
    /// designed sitting poses on seats and lying poses on beds, with the people already there
    /// as obstacles (as `posa populate --on`).
    pub fn fill_part(&mut self, part: usize) {
        let Some(name) =
            self.scene.as_ref().and_then(|s| s.parts.get(part)).map(|p| p.name.clone())
        else {
            self.tell("choose a part of the scene to fill", true);
            return;
        };
        let requests: Vec<Request> = FILL_POSES
            .iter()
            .filter_map(|n| self.library.poses().iter().find(|p| p.name == *n))
            .map(|p| {
                let mut params = p.to_params();
                params.betas = self.betas.clone();
                Request { name: p.name.clone(), params }
            })
            .collect();
        let ticket = self.worker.tickets.bump(POPULATE_SLOT);
        self.populating = Some((ticket, 0, 0));
        self.worker.send(Command::Fill {
            ticket,
            target: posa::place::fill::Target::part(part as u32, &name),
            requests,
            others: self.others(None),
            seed: self.populate_seed,
        });
    }

    /// Ranks the library's poses at the point last clicked on the scene, on the worker.
    pub fn suggest_here(&mut self) {
        let Some(at) = self.picked_point else {
            self.tell("click a spot of the scene first", true);
            return;
        };
        let ticket = self.worker.tickets.bump(SUGGEST_SLOT);
        let requests = self
            .library
            .poses()
            .iter()
            .map(|p| {
                let mut params = p.to_params();
                params.betas = self.betas.clone();
                Request { name: p.name.clone(), params }
            })
            .collect();
        self.set_suggestions(Vec::new());
        self.suggesting = Some((ticket, 0.0));
        self.worker.send(Command::Suggest { ticket, at, requests, others: self.others(None) });
    }

    /// Cancels the suggestion.
    pub fn cancel_suggest(&mut self) {
        self.worker.tickets.bump(SUGGEST_SLOT);
        self.suggesting = None;
    }

    /// Keeps suggestion `i` as a body (undoable).
    pub fn keep_suggestion(&mut self, i: usize) -> Option<u64> {
        let p = self.suggestions.get(i)?.clone();
        self.record("keep suggestion");
        let id =
            self.project.add_body(p.name.clone(), p.name.clone(), p.params.clone(), p.map_seed);
        self.sync_views();
        if let Some(v) = self.views.get_mut(&id) {
            v.map_seed = p.map_seed;
        }
        self.apply_placed(id, &p);
        self.selected = Some(id);
        let mut rest = std::mem::take(&mut self.suggestions);
        rest.remove(i);
        self.set_suggestions(rest);
        Some(id)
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
        self.reload_if_changed();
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
}
