//! The editor's input: picking under the pointer (bodies, the scene as the cutaway shows it),
//! the mouse in the 3D view (hover, zoom, drags of the camera, a body, the ring or a pose from
//! the library, clicks), the keyboard shortcuts and files dropped on the window.

use super::state::{App, BodyState, ColorMode, Drag};
use super::view::Ring;
use crate::ui::files::Dialog;
use eframe::egui;
use glam::{Quat, Vec3};
use posa::scene::labels::CLASSES;
use std::path::PathBuf;

/// A body under the cursor: its id and the distance along the ray.
type BodyHit = (u64, f32);
/// A scene point under the cursor: the point, its part and the distance along the ray.
type SceneHit = (Vec3, usize, f32);

impl App {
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
            if let Some(t) =
                crate::ui::picking::ray_mesh(o, d, &v.vertices, self.body.faces(), |p| {
                    m.transform_point3(p)
                })
                && body_hit.is_none_or(|(_, bt)| t < bt)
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
                    crate::ui::viewport::mesh::CUTAWAY_CLASSES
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
    pub(super) fn surface_under(&self, pos: egui::Pos2) -> Option<Vec3> {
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

    /// The hovered body or scene part under the pointer, and the hint of a hovered body.
    pub(super) fn hover(&mut self, ui: &egui::Ui, response: &egui::Response) {
        let pointer = response.hover_pos();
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
    }

    /// Zoom: the wheel and the pinch over the view.
    pub(super) fn zoom(&mut self, ui: &egui::Ui, response: &egui::Response) {
        if response.hovered() {
            let (scroll, zoom) = ui.input(|i| (i.smooth_scroll_delta, i.zoom_delta()));
            if zoom != 1.0 {
                self.camera.zoom(zoom);
            } else if scroll.y != 0.0 {
                self.camera.zoom((scroll.y * 0.0025).exp());
            }
        }
    }

    /// Drags (the camera, a body, the ring, a pose from the library), clicks and double clicks
    /// in view `rect`; `ring` is the selected body's handle as drawn this frame.
    pub(super) fn drag_and_click(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        rect: egui::Rect,
        ring: Option<&Ring>,
    ) {
        self.start_drag(ui, response, ring);
        if response.dragged() || matches!(self.drag, Some(Drag::NewBody { .. })) {
            let shift = ui.input(|i| i.modifiers.shift);
            self.continue_drag(response, rect, shift, ring.and_then(|r| r.center));
        }
        if response.drag_stopped() {
            self.end_drag();
        }
        self.drop_pose(ui, rect);
        self.click(response);
    }

    /// A drag starting: on the ring it turns the body, on an unlocked body it moves it, elsewhere
    /// (or with another button) it orbits.
    fn start_drag(&mut self, ui: &egui::Ui, response: &egui::Response, ring: Option<&Ring>) {
        if response.drag_started_by(egui::PointerButton::Primary)
            && let Some(pos) = ui.input(|i| i.pointer.press_origin())
        {
            let (body_hit, _) = self.pick(pos);
            let on_ring = ring.filter(|r| r.near(pos)).and_then(|r| Some((r.id, r.center?)));
            if let Some((id, c)) = on_ring {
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
    }

    /// A drag going on: the camera orbits (pans with `shift`), a body slides along the surface
    /// under the pointer, the ring (centred at `ring_center`) turns its body.
    fn continue_drag(
        &mut self,
        response: &egui::Response,
        rect: egui::Rect,
        shift: bool,
        ring_center: Option<egui::Pos2>,
    ) {
        let pointer = response.hover_pos();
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

    /// A drag ending: a moved or turned body becomes an edit (one undo step) and settles.
    fn end_drag(&mut self) {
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

    /// A pose dragged in from the library: dropped where the pointer last was over the view.
    fn drop_pose(&mut self, ui: &egui::Ui, rect: egui::Rect) {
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
    }

    /// A click selects a body or a scene part; a double click on the scene with nothing
    /// selected places the library's pose there.
    fn click(&mut self, response: &egui::Response) {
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
                    self.picked_point = scene_hit.map(|h| h.0);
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
            self.camera.standard(crate::ui::camera::StandardView::Front);
        }
        if key(Key::Num3) {
            self.camera.standard(crate::ui::camera::StandardView::Side);
        }
        if key(Key::Num7) {
            self.camera.standard(crate::ui::camera::StandardView::Top);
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
}
