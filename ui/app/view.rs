//! What the 3D view draws: the meshes of the scene and the bodies (coloured by the current
//! mode, coarse when far), the [`viewport::ViewFrame`] made of them each frame, the ring handle
//! and the overlays over the view.

use super::state::{App, BodyState, BodyView, ColorMode, Drag};
use crate::ui::viewport::lod::{self, Detail};
use crate::ui::viewport::mesh::{SceneColors, colored_mesh, scene_mesh_with};
use crate::ui::viewport::{self, MeshData};
use eframe::egui;
use glam::{Mat4, Vec3};
use posa::features::{
    class_color, contact_color, contact_probability_color, generated_class_color,
};
use posa::place::Scan;
use posa::scene::Scene;
use std::sync::Arc;

/// A body's extent for its level of detail (metres): about its height standing.
const BODY_EXTENT_M: f32 = 1.75;

/// The ring handle of the selected body, on screen: drag it to turn the body.
pub(super) struct Ring {
    /// The body it turns.
    pub(super) id: u64,
    /// Its outline (points of the view).
    pub(super) points: Vec<egui::Pos2>,
    /// Its centre, when in front of the camera.
    pub(super) center: Option<egui::Pos2>,
}

impl Ring {
    /// Whether `p` is on the ring (within 7 points of its outline).
    pub(super) fn near(&self, p: egui::Pos2) -> bool {
        self.points.windows(2).any(|w| {
            let (a, b) = (w[0], w[1]);
            let ab = b - a;
            let t = ((p - a).dot(ab) / ab.length_sq().max(1e-6)).clamp(0.0, 1.0);
            (a + ab * t).distance(p) < 7.0
        })
    }
}

impl App {
    /// The 3D view: handles the mouse and the pose drop, then draws it and its overlays.
    pub fn viewport_ui(&mut self, ui: &mut egui::Ui, frame: &eframe::Frame) {
        let rect = ui.available_rect_before_wrap();
        self.view_rect = rect;
        let response = ui.allocate_rect(rect, egui::Sense::click_and_drag());
        let pointer = response.hover_pos();
        self.hover(ui, &response);
        self.zoom(ui, &response);
        let ring = self.ring(rect);
        self.drag_and_click(ui, &response, rect, ring.as_ref());
        let view = self.view_frame(rect, ui.ctx().pixels_per_point());
        viewport::show(ui, frame.wgpu_render_state(), rect, view);
        self.overlays(ui, rect, pointer, ring);
        // keep drawing while something moves
        if self.views.values().any(|v| matches!(v.state, BodyState::Refining(_)))
            || self.drag.is_some()
        {
            ui.ctx().request_repaint();
        }
    }

    /// The ring handle of the selected body in view `rect`, at its feet.
    fn ring(&self, rect: egui::Rect) -> Option<Ring> {
        let (id, c) = self.selected.and_then(|id| {
            let v = self.views.get(&id)?;
            let m = Self::body_transform(v);
            let c = m.transform_point3(v.pivot);
            let floor =
                v.vertices.iter().map(|p| m.transform_point3(*p).y).fold(f32::INFINITY, f32::min);
            Some((id, Vec3::new(c.x, floor + 0.02, c.z)))
        })?;
        let size = glam::Vec2::new(rect.width(), rect.height());
        let to_screen = |p: Vec3| {
            self.camera.project(p, size).map(|s| egui::pos2(rect.min.x + s.x, rect.min.y + s.y))
        };
        let points = (0..=48)
            .filter_map(|k| {
                let a = k as f32 / 48.0 * std::f32::consts::TAU;
                to_screen(c + Vec3::new(a.cos(), 0.0, a.sin()) * 0.55)
            })
            .collect();
        Some(Ring { id, points, center: to_screen(c) })
    }

    /// Over the view: the ring, the name of a pose being dropped, and a note while the scene
    /// opens.
    fn overlays(
        &self,
        ui: &egui::Ui,
        rect: egui::Rect,
        pointer: Option<egui::Pos2>,
        ring: Option<Ring>,
    ) {
        let painter = ui.painter_at(rect);
        if let Some(ring) = ring.filter(|r| r.points.len() > 1) {
            let hot = pointer.is_some_and(|p| ring.near(p))
                || matches!(self.drag, Some(Drag::Turn { .. }));
            let color = if hot {
                egui::Color32::from_rgb(255, 200, 60)
            } else {
                egui::Color32::from_rgba_unmultiplied(255, 160, 40, 170)
            };
            painter.add(egui::Shape::line(
                ring.points,
                egui::Stroke::new(if hot { 3.0 } else { 2.0 }, color),
            ));
        }
        self.ghost_labels(&painter, rect);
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

    /// The mesh of body `id` at `detail` in the current colour mode (made again when either
    /// changed).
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

    /// The mesh of the clothed scan that body `id` is bound to (`world_from_scan` placing it):
    /// in the current colour mode, its proxy's colours carried over vertex by vertex, or its
    /// own colours (its materials and texture, per vertex) in the plain mode.
    fn scan_mesh(&mut self, id: u64, scan: &Scan, world_from_scan: Mat4) -> Option<Arc<MeshData>> {
        let mode = self.color_mode;
        let v = self.views.get(&id)?;
        if let Some((m, Detail::Full, mesh)) = &v.mesh
            && *m == mode
            && mesh.vertices.len() == scan.vertices.len()
        {
            return Some(mesh.clone());
        }
        let colors = if mode == ColorMode::Plain {
            scan.colors.clone()
        } else {
            let to_world = Self::body_transform(v);
            let proxy: Vec<Vec3> =
                v.vertices.iter().map(|p| to_world.transform_point3(*p)).collect();
            let on_scan: Vec<Vec3> =
                scan.vertices.iter().map(|p| world_from_scan.transform_point3(*p)).collect();
            posa::place::scan::transfer_colors(&on_scan, &proxy, self.body.faces(), &self.colors(v))
        };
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
            v.mesh = Some((mode, Detail::Full, mesh.clone()));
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
    pub(super) fn set_scene(&mut self, scene: Arc<Scene>) {
        self.scene_generation += 1;
        let previous = self.scene_textures.take();
        let mesh =
            scene_mesh_with(&scene, 1, self.scene_generation, self.scene_colors, previous.as_ref());
        // by class the mesh has none: keep the ones made for the materials
        self.scene_textures = match self.scene_colors {
            SceneColors::Materials => mesh.textures.clone(),
            SceneColors::Classes => previous,
        };
        self.scene_mesh = Some(Arc::new(mesh));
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

    /// Shows `best` as the suggestions: listed in the panel and drawn as ghosts in the view
    /// (see-through, in their contact colours, each labelled with its rank, energy and what it
    /// touches).
    pub(super) fn set_suggestions(&mut self, best: Vec<posa::place::Placed>) {
        self.suggestion_meshes = best
            .iter()
            .map(|p| {
                let colors: Vec<[u8; 3]> =
                    p.contact_probability.iter().map(|&c| contact_probability_color(c)).collect();
                let colors = if colors.len() == p.vertices.len() {
                    colors
                } else {
                    vec![[222, 190, 165]; p.vertices.len()]
                };
                self.next_mesh_id += 1;
                self.scene_generation += 1;
                Arc::new(colored_mesh(
                    &p.vertices,
                    self.body.faces(),
                    &colors,
                    self.next_mesh_id,
                    self.scene_generation,
                ))
            })
            .collect();
        self.suggestions = best;
    }

    /// The labels of the suggestion ghosts: rank, pose, energy and what it touches, over the
    /// head of each.
    fn ghost_labels(&self, painter: &egui::Painter, rect: egui::Rect) {
        let size = glam::Vec2::new(rect.width(), rect.height());
        for (i, p) in self.suggestions.iter().enumerate() {
            let head = Vec3::from(p.joints.head) + Vec3::Y * 0.25;
            let Some(s) = self.camera.project(head, size) else { continue };
            let touches: Vec<&str> = p.touches.iter().take(2).map(|(c, _)| c.as_str()).collect();
            let text = format!(
                "{}. {}  energy {:.2}  {}",
                i + 1,
                p.name,
                p.terms.total(),
                touches.join(", ")
            );
            let at = egui::pos2(rect.min.x + s.x, rect.min.y + s.y);
            let galley = painter.layout_no_wrap(
                text,
                egui::FontId::proportional(13.0),
                egui::Color32::from_rgb(170, 235, 255),
            );
            let r = egui::Align2::CENTER_BOTTOM.anchor_size(at, galley.size()).expand(3.0);
            painter.rect_filled(r, 3.0, egui::Color32::from_black_alpha(150));
            painter.galley(r.min + egui::vec2(3.0, 3.0), galley, egui::Color32::WHITE);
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
                Some((s, m)) => self.scan_mesh(id, s, *m),
                None => {
                    let detail = self.detail_of(id, view_px);
                    self.body_mesh(id, detail)
                }
            };
            let Some(mesh) = mesh else { continue };
            let v = &self.views[&id];
            let rim = self.rim(id, v);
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
        // the suggestions' ghosts: see-through, with a cyan rim
        for mesh in &self.suggestion_meshes {
            draws.push(viewport::Draw {
                mesh: mesh.clone(),
                object: ObjectUniform {
                    world_from_local: Mat4::IDENTITY.to_cols_array_2d(),
                    rim: [0.3, 0.85, 1.0, 0.9],
                    flags: [0.0, 0.5, 0.0, 0.0],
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

    /// The rim highlight of body `id`: selected (grey when locked), failed, hovered or none.
    fn rim(&self, id: u64, v: &BodyView) -> [f32; 4] {
        let selected = self.selected == Some(id);
        let locked = self.project.body(id).is_some_and(|b| b.locked);
        if selected {
            if locked { [0.6, 0.6, 0.65, 0.9] } else { [1.0, 0.62, 0.1, 1.0] }
        } else if matches!(v.state, BodyState::Failed(_)) {
            [0.9, 0.1, 0.1, 0.6]
        } else if self.hovered_body == Some(id) {
            [1.0, 1.0, 1.0, 0.45]
        } else {
            [0.0; 4]
        }
    }
}
