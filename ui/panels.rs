//! The panels around the 3D view: the menu bar, the body library (poses and shape), the
//! inspector (the selected body: its maps, alternatives, figures; the selected part's class),
//! population, the status bar, the help window and the recovery prompt. Each is a
//! `*_ui(ui, app)` function that calls the app's actions.

use super::app::{App, BodyState, ColorMode, FieldState};
use super::files::Dialog;
use super::viewport::mesh::SceneColors;
use eframe::egui;
use posa::scene::labels::CLASSES;

/// The shortcuts, as the help window lists them.
pub const SHORTCUTS: [(&str, &str); 25] = [
    ("Left drag on a body", "move it along the surface under the cursor; it settles when released"),
    ("Left drag on the ring", "turn the selected body"),
    ("Left drag elsewhere / right drag", "orbit"),
    ("Shift + drag", "pan"),
    ("Wheel / pinch", "zoom"),
    ("Click", "select a body or a scene part"),
    ("Double click", "place the library's pose there"),
    ("Drag a pose from the library", "place it where it is dropped"),
    ("R / Shift+R", "turn the selection by +15 / -15 degrees"),
    ("N", "new feature map for the selection (resample)"),
    ("Tab", "next alternative placement"),
    ("L", "lock / unlock the selection"),
    ("Delete, X", "delete the selection"),
    ("Ctrl+D", "duplicate the selection"),
    ("F", "frame the selection (or the room)"),
    ("1 / 3 / 7", "front / side / top view"),
    ("C", "next body colour mode"),
    ("G", "grid on / off"),
    ("W", "cut away the walls on the camera's side"),
    ("Ctrl+Z / Ctrl+Shift+Z, Ctrl+Y", "undo / redo"),
    ("Ctrl+S / Ctrl+Shift+S", "save / save as"),
    ("Ctrl+O", "open a scene"),
    ("Ctrl+E", "export to glTF"),
    ("Esc", "clear the selection"),
    ("F1, ?", "this help"),
];

/// Lays out the whole window.
pub fn all_ui(app: &mut App, ui: &mut egui::Ui, frame: &eframe::Frame) {
    // the panels' background is the frame's clear colour (`App::clear_color`), not a filled
    // rectangle: under a software rasteriser every egui pixel is a filtered texture fetch and
    // a blend, and the four panels' fills were about a third of an idle frame
    let bare = egui::Frame::side_top_panel(ui.style()).fill(egui::Color32::TRANSPARENT);
    if app.paint_background {
        let fill = ui.style().visuals.panel_fill;
        let ctx = ui.ctx().clone();
        ctx.layer_painter(egui::LayerId::background()).rect_filled(ctx.content_rect(), 0.0, fill);
    }
    egui::Panel::top("menu").frame(bare).show(ui, |ui| menu_ui(ui, app));
    egui::Panel::bottom("status").frame(bare).show(ui, |ui| status_ui(ui, app));
    egui::Panel::left("library").frame(bare).resizable(true).default_size(230.0).show(ui, |ui| {
        egui::ScrollArea::vertical().id_salt("library-scroll").show(ui, |ui| library_ui(ui, app));
    });
    egui::Panel::right("inspector").frame(bare).resizable(true).default_size(300.0).show(
        ui,
        |ui| {
            egui::ScrollArea::vertical().id_salt("inspector-scroll").show(ui, |ui| {
                inspector_ui(ui, app);
                ui.separator();
                populate_ui(ui, app);
                ui.separator();
                scene_ui(ui, app);
            });
        },
    );
    egui::CentralPanel::no_frame().show(ui, |ui| {
        app.viewport_ui(ui, frame);
        messages_ui(ui, app);
    });
    help_ui(ui.ctx(), app);
    recovery_ui(ui.ctx(), app);
}

fn menu_ui(ui: &mut egui::Ui, app: &mut App) {
    egui::MenuBar::new().ui(ui, |ui| {
        ui.menu_button("File", |ui| {
            if ui.button("Open scene...  Ctrl+O").clicked() {
                app.ask(Dialog::OpenScene);
            }
            if ui.button("Open project...").clicked() {
                app.ask(Dialog::OpenProject);
            }
            if ui.button("Save project  Ctrl+S").clicked() {
                app.save();
            }
            if ui.button("Save project as...  Ctrl+Shift+S").clicked() {
                app.ask(Dialog::SaveProject);
            }
            if ui.button("Export glTF...  Ctrl+E").clicked() {
                app.ask(Dialog::Export);
            }
        });
        ui.menu_button("Edit", |ui| {
            let undo =
                app.history.undo_label().map(|l| format!("Undo {l}")).unwrap_or("Undo".into());
            if ui.add_enabled(app.history.can_undo(), egui::Button::new(undo)).clicked() {
                app.undo();
            }
            let redo =
                app.history.redo_label().map(|l| format!("Redo {l}")).unwrap_or("Redo".into());
            if ui.add_enabled(app.history.can_redo(), egui::Button::new(redo)).clicked() {
                app.redo();
            }
            ui.separator();
            let has = app.selected.is_some();
            if ui.add_enabled(has, egui::Button::new("Duplicate  Ctrl+D")).clicked() {
                app.duplicate_selected();
            }
            if ui.add_enabled(has, egui::Button::new("Delete  Del")).clicked() {
                app.delete_selected();
            }
        });
        ui.menu_button("View", |ui| {
            for m in ColorMode::ALL {
                if ui.radio(app.color_mode == m, m.label()).clicked() {
                    app.set_color_mode(m);
                }
            }
            ui.separator();
            let mut by_class = app.scene_colors == SceneColors::Classes;
            if ui.checkbox(&mut by_class, "Scene by class").changed() {
                app.set_scene_colors(if by_class {
                    SceneColors::Classes
                } else {
                    SceneColors::Materials
                });
            }
            ui.checkbox(&mut app.show_grid, "Grid  G");
            ui.checkbox(&mut app.cutaway, "Cut away near walls  W");
            ui.separator();
            if ui.button("Frame selection  F").clicked() {
                app.frame_selected();
            }
            use super::camera::StandardView;
            for (name, v) in [
                ("Front  1", StandardView::Front),
                ("Side  3", StandardView::Side),
                ("Top  7", StandardView::Top),
            ] {
                if ui.button(name).clicked() {
                    app.camera.standard(v);
                }
            }
        });
        ui.menu_button("Help", |ui| {
            if ui.button("Shortcuts  F1").clicked() {
                app.show_help = true;
            }
        });
        ui.separator();
        let title = app
            .project_path
            .as_ref()
            .and_then(|p| p.file_name())
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_else(|| "unsaved project".into());
        ui.label(format!("{title}{}", if app.dirty() { " *" } else { "" }));
    });
}

fn library_ui(ui: &mut egui::Ui, app: &mut App) {
    ui.heading("Poses");
    ui.small("Drag one into the view, or double-click the floor.");
    let poses: Vec<(String, String)> =
        app.library.poses().iter().map(|p| (p.name.clone(), p.description.clone())).collect();
    for (i, (name, description)) in poses.iter().enumerate() {
        let r = ui
            .add(egui::Button::selectable(app.pose == i, name).sense(egui::Sense::click_and_drag()))
            .on_hover_text(description);
        if r.clicked() {
            app.pose = i;
        }
        if r.drag_started() {
            app.pose = i;
            app.begin_pose_drag(i);
        }
    }
    ui.separator();
    // folded by default, as in Blender's side panels: the sliders are for new bodies' shape,
    // not every placement, and under a software rasteriser the ten of them cost about 2 ms
    // of every frame (BENCHMARKS.md)
    let changed = app.betas.iter().any(|b| *b != 0.0);
    let title = if changed { "Shape (changed)" } else { "Shape" };
    egui::CollapsingHeader::new(egui::RichText::new(title).heading()).id_salt("shape").show(
        ui,
        |ui| {
            ui.small(format!(
                "{}: shape coefficients of new bodies (standard deviations)",
                app.body.name()
            ));
            for (k, b) in app.betas.iter_mut().enumerate() {
                ui.add(egui::Slider::new(b, -3.0..=3.0).text(format!("shape {k}")));
            }
            if ui.button("Reset shape").clicked() {
                app.betas.iter_mut().for_each(|b| *b = 0.0);
            }
        },
    );
    ui.separator();
    body_model_ui(ui, app);
    ui.separator();
    if ui
        .button("Add body from parameters...")
        .on_hover_text("an SMPL-X fit (.npz: body_pose, betas, ...) or a params .json: the default body takes its pose and shape")
        .clicked()
    {
        app.ask(Dialog::Params);
    }
    if ui
        .button("Add clothed scan...")
        .on_hover_text("a mesh bound to the selected pose as its proxy: the proxy is placed, the scan moves with it and is exported instead")
        .clicked()
    {
        app.ask(Dialog::Scan);
    }
    ui.separator();
    ui.checkbox(&mut app.optimise_pose, "Refine the pose too (slower)");
    if app.body_model().0.is_none() {
        ui.small(app.default_body_attribution());
    }
}

/// Which body model the people are made of: the default body or the user's SMPL-X model.
fn body_model_ui(ui: &mut egui::Ui, app: &mut App) {
    let (file, loading) = app.body_model();
    let file = file.map(|f| f.file_name().unwrap_or_default().to_string_lossy().into_owned());
    let vertices = app.body.vertex_count();
    match &file {
        None => ui.label(format!("Bodies: the default body ({vertices} vertices)")),
        Some(f) => ui.label(format!("Bodies: SMPL-X {f} ({vertices} vertices)")),
    };
    if loading {
        ui.horizontal(|ui| {
            ui.spinner();
            ui.small("loading the SMPL-X model...");
        });
    }
    ui.horizontal(|ui| {
        if ui
            .button("Use SMPL-X model...")
            .on_hover_text("your own SMPLX_NEUTRAL / MALE / FEMALE .npz: every body is made of it, and the model runs on it through a correspondence with the default body")
            .clicked()
        {
            app.ask(Dialog::BodyModel);
        }
        if file.is_some() && ui.button("Default body").clicked() {
            app.use_body_model(None);
        }
    });
}

fn inspector_ui(ui: &mut egui::Ui, app: &mut App) {
    ui.heading("Body");
    let Some(id) = app.selected else {
        ui.label("Nothing selected: click a body.");
        ui.label(format!("{} bodies in the room", app.project.bodies.len()));
        return;
    };
    let Some(b) = app.project.body(id).cloned() else { return };
    ui.horizontal(|ui| {
        ui.strong(&b.name);
        if b.locked {
            ui.label("(locked)");
        }
    });
    let (state, terms, check, touches, n_alt, alt, strip_seeds) = match app.views.get(&id) {
        Some(v) => (
            v.state.clone(),
            v.terms,
            v.check,
            v.touches.clone(),
            v.alternatives.len(),
            v.alternative,
            v.strip.iter().map(|(m, t)| (m.seed, t.clone(), m.summary.clone())).collect::<Vec<_>>(),
        ),
        None => return,
    };
    match &state {
        BodyState::Refining(t) => {
            ui.horizontal(|ui| {
                ui.spinner();
                ui.label(format!("refining... {:.0} ms", t.elapsed().as_secs_f32() * 1e3));
            });
        }
        BodyState::Failed(m) => {
            ui.colored_label(egui::Color32::LIGHT_RED, m);
        }
        BodyState::Idle => {}
    }
    if let Some(t) = terms {
        egui::Grid::new("figures").num_columns(2).show(ui, |ui| {
            ui.label("energy");
            ui.label(format!("{:.4}", t.total()));
            ui.end_row();
            ui.label("contact / penetration");
            ui.label(format!("{:.4} / {:.4}", t.contact, t.penetration));
            ui.end_row();
            if let Some(c) = check {
                ui.label("non-collision");
                ui.label(format!("{:.3}", c.non_collision));
                ui.end_row();
                ui.label("contact");
                ui.label(format!("{:.0}", c.contact));
                ui.end_row();
                ui.label("inside other people");
                ui.label(format!("{} vertices", c.overlapping_vertices));
                ui.end_row();
            }
        });
    }
    if !touches.is_empty() {
        ui.label(format!(
            "touches: {}",
            touches
                .iter()
                .take(4)
                .map(|(c, n)| format!("{c} ({n})"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    ui.horizontal_wrapped(|ui| {
        if ui.button("Resample  N").on_hover_text("a new feature map, then refine").clicked() {
            app.resample_selected();
        }
        if ui.button("Refine").clicked() {
            app.refine(id);
        }
        if ui
            .add_enabled(
                n_alt > 1,
                egui::Button::new(format!("Alternative {}/{}  Tab", alt + 1, n_alt.max(1))),
            )
            .clicked()
        {
            app.next_alternative();
        }
        let lock = if b.locked { "Unlock  L" } else { "Lock  L" };
        if ui.button(lock).clicked() {
            app.toggle_lock();
        }
        if ui.button("Turn  R").clicked() {
            app.turn_selected(15f32.to_radians());
        }
        if ui
            .button("Find placements here")
            .on_hover_text("search around this spot, with alternatives")
            .clicked()
        {
            app.search_here(id);
        }
    });
    ui.separator();
    ui.horizontal(|ui| {
        let l = ui.label("Sampled maps");
        ui.add(egui::DragValue::new(&mut app.strip_size).range(2..=12)).labelled_by(l.id);
        if ui
            .button("Sample")
            .on_hover_text("the model's feature maps for this pose; click one to use it")
            .clicked()
        {
            app.sample_strip(id);
        }
    });
    if !strip_seeds.is_empty() {
        ui.horizontal_wrapped(|ui| {
            for (seed, tex, summary) in strip_seeds {
                let chosen = seed == b.map_seed;
                // contact | class, each view square
                let img = egui::Image::new((tex.id(), egui::vec2(120.0, 60.0)));
                let r = ui
                    .add(egui::Button::image(img).selected(chosen))
                    .on_hover_text(format!("map seed {seed}: touches {summary}"));
                if r.clicked() && !chosen {
                    app.choose_map(id, seed);
                }
            }
        });
    }
}

fn populate_ui(ui: &mut egui::Ui, app: &mut App) {
    ui.heading("Populate");
    ui.horizontal(|ui| {
        let l = ui.label("people");
        ui.add(egui::DragValue::new(&mut app.populate_count).range(1..=50)).labelled_by(l.id);
        let l = ui.label("seed");
        ui.add(egui::DragValue::new(&mut app.populate_seed)).labelled_by(l.id);
    });
    egui::CollapsingHeader::new("poses").default_open(false).show(ui, |ui| {
        let names: Vec<String> = app.library.poses().iter().map(|p| p.name.clone()).collect();
        for (i, n) in names.iter().enumerate() {
            if let Some(on) = app.populate_poses.get_mut(i) {
                ui.checkbox(on, n);
            }
        }
    });
    match app.populating {
        Some((_, done, of)) => {
            ui.horizontal(|ui| {
                ui.add(
                    egui::ProgressBar::new(done as f32 / of.max(1) as f32)
                        .text(format!("{done}/{of}"))
                        .desired_width(160.0),
                );
                if ui.button("Cancel").clicked() {
                    app.cancel_populate();
                }
            });
        }
        None => {
            let ready = app.field == FieldState::Ready;
            if ui.add_enabled(ready, egui::Button::new("Populate")).clicked() {
                app.populate();
            }
        }
    }
}

fn scene_ui(ui: &mut egui::Ui, app: &mut App) {
    ui.heading("Scene");
    let Some(scene) = app.scene.clone() else {
        ui.label("no scene");
        return;
    };
    ui.label(format!(
        "{}: {} parts, {} triangles",
        scene.path.file_name().map(|f| f.to_string_lossy()).unwrap_or_default(),
        scene.parts.len(),
        scene.triangles.len()
    ));
    if let Some(part) = app.selected_part.filter(|p| *p < scene.parts.len()) {
        let p = &scene.parts[part];
        ui.horizontal(|ui| {
            ui.label(format!("part `{}`", p.name));
            let mut class = p.label;
            egui::ComboBox::from_id_salt("class")
                .selected_text(CLASSES[class as usize])
                .height(300.0)
                .show_ui(ui, |ui| {
                    for (c, name) in CLASSES.iter().enumerate() {
                        ui.selectable_value(&mut class, c as u8, *name);
                    }
                });
            if class != p.label {
                app.set_part_class(part, class);
            }
        });
    } else {
        ui.small("Click a part in the view to fix its class.");
    }
    egui::CollapsingHeader::new("parts").default_open(false).show(ui, |ui| {
        egui::Grid::new("parts-grid").striped(true).show(ui, |ui| {
            for (i, p) in scene.parts.iter().enumerate() {
                if ui.selectable_label(app.selected_part == Some(i), &p.name).clicked() {
                    app.selected_part = Some(i);
                    app.selected = None;
                }
                ui.label(CLASSES[p.label as usize]);
                ui.end_row();
            }
        });
    });
}

fn status_ui(ui: &mut egui::Ui, app: &mut App) {
    ui.horizontal(|ui| {
        match &app.field {
            FieldState::Building(f) => {
                ui.add(
                    egui::ProgressBar::new(*f)
                        .text(format!("distance field {:.0}%", f * 100.0))
                        .desired_width(200.0),
                );
            }
            FieldState::Ready => {
                ui.label("field ready");
            }
            FieldState::None => {
                ui.label("no field");
            }
        }
        ui.separator();
        if app.status.is_empty() {
            ui.label("worker idle");
        } else {
            ui.spinner();
            ui.label(&app.status);
        }
        ui.separator();
        let mut ms: Vec<f32> = app.frame_ms.iter().copied().collect();
        if !ms.is_empty() && app.show_timings {
            ms.sort_by(f32::total_cmp);
            let p95 = ms[(ms.len() * 95 / 100).min(ms.len() - 1)];
            ui.label(format!("UI {p95:.1} ms p95"));
        }
        ui.separator();
        ui.label(format!("{} people", app.project.bodies.len()));
        ui.with_layout(egui::Layout::right_to_left(egui::Align::Center), |ui| {
            ui.label("F1: shortcuts");
        });
    });
}

fn messages_ui(ui: &mut egui::Ui, app: &mut App) {
    let rect = ui.max_rect();
    let mut dismiss = None;
    let now = std::time::Instant::now();
    app.messages.retain(|m| m.error || now.duration_since(m.at).as_secs_f32() < 6.0);
    egui::Area::new(egui::Id::unique("messages"))
        .fixed_pos(rect.left_top() + egui::vec2(10.0, 10.0))
        .show(ui.ctx(), |ui| {
            ui.set_max_width(rect.width() * 0.6);
            for (i, m) in app.messages.iter().enumerate() {
                egui::Frame::popup(ui.style()).show(ui, |ui| {
                    ui.horizontal(|ui| {
                        let color = if m.error {
                            egui::Color32::LIGHT_RED
                        } else {
                            ui.visuals().text_color()
                        };
                        ui.colored_label(color, &m.text);
                        if m.error && ui.small_button("x").clicked() {
                            dismiss = Some(i);
                        }
                    });
                });
            }
        });
    if let Some(i) = dismiss {
        app.messages.remove(i);
    }
    if app.messages.iter().any(|m| !m.error) {
        ui.ctx().request_repaint_after(std::time::Duration::from_millis(500));
    }
}

fn help_ui(ctx: &egui::Context, app: &mut App) {
    let mut open = app.show_help;
    egui::Window::new("Shortcuts").open(&mut open).resizable(false).show(ctx, |ui| {
        egui::Grid::new("shortcuts").striped(true).show(ui, |ui| {
            for (k, what) in SHORTCUTS {
                ui.strong(k);
                ui.label(what);
                ui.end_row();
            }
        });
    });
    app.show_help = open;
}

fn recovery_ui(ctx: &egui::Context, app: &mut App) {
    let Some(r) = &app.recovery else { return };
    let when = r
        .modified
        .elapsed()
        .map(|d| format!("{} min ago", d.as_secs() / 60))
        .unwrap_or_else(|_| "recently".into());
    let bodies = r.project.bodies.len();
    let mut accept = false;
    let mut decline = false;
    egui::Modal::new(egui::Id::unique("recovery")).show(ctx, |ui| {
        ui.heading("Recover unsaved work?");
        ui.label(format!("An autosave from {when} holds {bodies} people that were not saved."));
        ui.horizontal(|ui| {
            accept = ui.button("Recover").clicked();
            decline = ui.button("Discard").clicked();
        });
    });
    if accept {
        app.accept_recovery();
    } else if decline {
        app.decline_recovery();
    }
}
