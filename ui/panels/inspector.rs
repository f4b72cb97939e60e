//! The panel on the right: the inspector of the selected body (its state, figures,
//! alternatives and strip of maps), the population, and the scene's parts with their classes.

use crate::ui::app::{Action, App, BodyState, BodyView, FieldState};
use eframe::egui;
use posa::pose::Pose;
use posa::project::{ProjectBody, SceneImport};
use posa::scene::labels::CLASSES;
use posa::scene::{Scene, UpAxis};

/// What the inspector shows: the selected body and its view.
pub(super) struct InspectorState<'a> {
    /// The selected body's id.
    selected: Option<u64>,
    /// Its entry in the project.
    body: Option<&'a ProjectBody>,
    /// Its view (state, figures, alternatives, strip).
    view: Option<&'a BodyView>,
    /// Bodies in the room.
    bodies: usize,
    /// Maps per strip.
    strip_size: &'a mut usize,
}

/// The inspector's state in `app`.
pub(super) fn inspector_state(app: &mut App) -> InspectorState<'_> {
    let id = app.selected;
    InspectorState {
        selected: id,
        body: id.and_then(|id| app.project.body(id)),
        view: id.and_then(|id| app.views.get(&id)),
        bodies: app.project.bodies.len(),
        strip_size: &mut app.strip_size,
    }
}

/// The selected body: its state, figures, contacts, edits and strip of maps.
pub(super) fn inspector_ui(ui: &mut egui::Ui, s: InspectorState<'_>) -> Vec<Action> {
    let mut asked = Vec::new();
    ui.heading("Body");
    let Some(id) = s.selected else {
        ui.label("Nothing selected: click a body.");
        ui.label(format!("{} in the room", super::people(s.bodies)));
        return asked;
    };
    let Some(b) = s.body else { return asked };
    ui.horizontal(|ui| {
        ui.strong(&b.name);
        if b.locked {
            ui.label("(locked)");
        }
    });
    let Some(v) = s.view else { return asked };
    match &v.state {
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
    if let Some(t) = v.terms {
        figures_ui(ui, t, v.check);
    }
    if !v.touches.is_empty() {
        ui.label(format!(
            "touches: {}",
            v.touches
                .iter()
                .take(4)
                .map(|(c, n)| format!("{c} ({n})"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let (n_alt, alt) = (v.alternatives.len(), v.alternative);
    ui.horizontal_wrapped(|ui| {
        if ui.button("Resample  N").on_hover_text("a new feature map, then refine").clicked() {
            asked.push(Action::ResampleSelected);
        }
        if ui.button("Refine").clicked() {
            asked.push(Action::Refine(id));
        }
        if ui
            .add_enabled(
                n_alt > 1,
                egui::Button::new(format!("Alternative {}/{}  Tab", alt + 1, n_alt.max(1))),
            )
            .clicked()
        {
            asked.push(Action::NextAlternative);
        }
        let lock = if b.locked { "Unlock  L" } else { "Lock  L" };
        if ui.button(lock).clicked() {
            asked.push(Action::ToggleLock);
        }
        if ui.button("Turn  R").clicked() {
            asked.push(Action::TurnSelected(15f32.to_radians()));
        }
        if ui
            .button("Find placements here")
            .on_hover_text("search around this spot, with alternatives")
            .clicked()
        {
            asked.push(Action::SearchHere(id));
        }
    });
    ui.separator();
    ui.horizontal(|ui| {
        let l = ui.label("Sampled maps");
        ui.add(egui::DragValue::new(s.strip_size).range(2..=12)).labelled_by(l.id);
        if ui
            .button("Sample")
            .on_hover_text("the model's feature maps for this pose; click one to use it")
            .clicked()
        {
            asked.push(Action::SampleStrip(id));
        }
    });
    if !v.strip.is_empty() {
        ui.horizontal_wrapped(|ui| {
            for (m, tex) in &v.strip {
                let (seed, summary) = (m.seed, &m.summary);
                let chosen = seed == b.map_seed;
                // contact | class, each view square
                let img = egui::Image::new((tex.id(), egui::vec2(120.0, 60.0)));
                let r = ui
                    .add(egui::Button::image(img).selected(chosen))
                    .on_hover_text(format!("map seed {seed}: touches {summary}"));
                if r.clicked() && !chosen {
                    asked.push(Action::ChooseMap { id, seed });
                }
            }
        });
    }
    asked
}

/// The energy of a body's last refinement and the check of its placement.
fn figures_ui(ui: &mut egui::Ui, t: posa::place::Terms, check: Option<posa::place::Check>) {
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

/// What the population panel shows and switches.
pub(super) struct PopulateState<'a> {
    /// People to place.
    count: &'a mut usize,
    /// The run's seed.
    seed: &'a mut u64,
    /// The pose library.
    poses: &'a [Pose],
    /// Which of its poses are populated.
    chosen: &'a mut [bool],
    /// Vary the people's shapes.
    vary_shape: &'a mut bool,
    /// Vary their poses.
    vary_pose: &'a mut bool,
    /// A running population: (ticket, done, of).
    populating: Option<(u64, usize, usize)>,
    /// Whether the field is ready (a population needs it).
    field_ready: bool,
}

/// The population panel's state in `app`.
pub(super) fn populate_state(app: &mut App) -> PopulateState<'_> {
    PopulateState {
        count: &mut app.populate_count,
        seed: &mut app.populate_seed,
        poses: app.library.poses(),
        chosen: &mut app.populate_poses,
        vary_shape: &mut app.populate_vary_shape,
        vary_pose: &mut app.populate_vary_pose,
        populating: app.populating,
        field_ready: app.field == FieldState::Ready,
    }
}

/// The population: how many people, which poses, the seed, progress.
pub(super) fn populate_ui(ui: &mut egui::Ui, s: PopulateState<'_>) -> Vec<Action> {
    let mut asked = Vec::new();
    ui.heading("Populate");
    ui.horizontal(|ui| {
        let l = ui.label("people");
        ui.add(egui::DragValue::new(s.count).range(1..=50)).labelled_by(l.id);
        let l = ui.label("seed");
        ui.add(egui::DragValue::new(s.seed)).labelled_by(l.id);
    });
    let chosen = s.chosen.iter().filter(|c| **c).count();
    egui::CollapsingHeader::new(format!("poses ({chosen} chosen)"))
        .id_salt("populate poses")
        .default_open(false)
        .show(ui, |ui| {
            // a hundred poses read as families: each folds, with its count and all/none
            let mut families: Vec<&str> = Vec::new();
            for p in s.poses {
                if !families.contains(&p.family.as_str()) {
                    families.push(&p.family);
                }
            }
            for family in families {
                let members: Vec<usize> =
                    (0..s.poses.len()).filter(|&i| s.poses[i].family == family).collect();
                let on = members.iter().filter(|&&i| s.chosen.get(i).is_some_and(|c| *c)).count();
                egui::CollapsingHeader::new(format!("{family} ({on}/{})", members.len()))
                    .id_salt(("populate family", family))
                    .show(ui, |ui| {
                        ui.horizontal(|ui| {
                            for (label, value) in [("all", true), ("none", false)] {
                                if ui.small_button(label).clicked() {
                                    for &i in &members {
                                        if let Some(c) = s.chosen.get_mut(i) {
                                            *c = value;
                                        }
                                    }
                                }
                            }
                        });
                        for &i in &members {
                            if let Some(on) = s.chosen.get_mut(i) {
                                ui.checkbox(on, &s.poses[i].name)
                                    .on_hover_text(&s.poses[i].description);
                            }
                        }
                    });
            }
        });
    ui.horizontal(|ui| {
        ui.label("vary");
        ui.checkbox(s.vary_shape, "shape").on_hover_text(
            "each person's height and build drawn from adult statistics (1.5-1.95 m), seeded",
        );
        ui.checkbox(s.vary_pose, "pose")
            .on_hover_text("mirror images and small turns of each joint, seeded");
    });
    match s.populating {
        Some((_, done, of)) => {
            ui.horizontal(|ui| {
                ui.add(
                    egui::ProgressBar::new(done as f32 / of.max(1) as f32)
                        .text(format!("{done}/{of}"))
                        .desired_width(160.0),
                );
                if ui.button("Cancel").clicked() {
                    asked.push(Action::CancelPopulate);
                }
            });
        }
        None => {
            if ui.add_enabled(s.field_ready, egui::Button::new("Populate")).clicked() {
                asked.push(Action::Populate);
            }
        }
    }
    asked
}

/// What the scene panel shows and switches: the scene's parts and which is selected.
pub(super) struct SceneState<'a> {
    /// The scene (none: not opened yet).
    scene: Option<&'a Scene>,
    /// The selected part.
    selected_part: &'a mut Option<usize>,
    /// The selected body (selecting a part clears it).
    selected: &'a mut Option<u64>,
    /// The project's import settings (what is not given is detected).
    import: &'a SceneImport,
    /// Whether a part can be filled now (the field is ready and no population runs).
    can_fill: bool,
}

/// The scene panel's state in `app`.
pub(super) fn scene_state(app: &mut App) -> SceneState<'_> {
    SceneState {
        scene: app.scene.as_deref(),
        selected_part: &mut app.selected_part,
        selected: &mut app.selected,
        import: &app.project.import,
        can_fill: app.field == crate::ui::app::FieldState::Ready && app.populating.is_none(),
    }
}

/// Units the scene panel offers by name: (name, metres per file unit).
const UNITS: [(&str, f32); 5] = [
    ("metres", 1.0),
    ("centimetres", 0.01),
    ("millimetres", 0.001),
    ("inches", 0.0254),
    ("feet", 0.3048),
];

/// The name of a scale among [`UNITS`], or the factor itself.
fn unit_name(scale: f32) -> String {
    UNITS
        .iter()
        .find(|(_, f)| (scale / f - 1.0).abs() < 1e-4)
        .map(|(n, _)| (*n).to_string())
        .unwrap_or_else(|| format!("x{scale}"))
}

/// How the scene file is read: its up axis and units, each given or detected (what the last
/// import applied is shown beside "detect"). Returns the settings when the user changed them.
fn import_ui(
    ui: &mut egui::Ui,
    import: &SceneImport,
    applied: Option<posa::scene::FrameApplied>,
) -> Option<SceneImport> {
    let mut next = import.clone();
    let axis = |u: UpAxis| if u == UpAxis::Y { "Y" } else { "Z" };
    let detected_up = applied.filter(|f| f.up_detected).map(|f| axis(f.up));
    let detected_scale = applied.filter(|f| f.scale_detected).map(|f| unit_name(f.scale));
    let shown = match import.up {
        Some(u) => format!("{} up", axis(u)),
        None => format!("detect ({} up)", detected_up.unwrap_or("?")),
    };
    egui::ComboBox::new("up-axis", "up axis")
        .selected_text(shown)
        .show_ui(ui, |ui| {
            ui.selectable_value(&mut next.up, None, "detect");
            ui.selectable_value(&mut next.up, Some(UpAxis::Y), "Y up");
            ui.selectable_value(&mut next.up, Some(UpAxis::Z), "Z up");
        })
        .response
        .on_hover_text(
            "The file's up axis. \"detect\" reads it from the floor, as `posa scene info` does.",
        );
    ui.horizontal(|ui| {
        let shown = match import.scale {
            Some(f) => unit_name(f),
            None => format!("detect ({})", detected_scale.as_deref().unwrap_or("?")),
        };
        egui::ComboBox::new("units", "units")
            .selected_text(shown)
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut next.scale, None, "detect");
                for (name, f) in UNITS {
                    ui.selectable_value(&mut next.scale, Some(f), name);
                }
            })
            .response
            .on_hover_text(
                "What one unit of the file is. \"detect\" reads it from the room's extents \
                 (a room 600 units wide is in centimetres).",
            );
        if let Some(f) = next.scale {
            // the draft is committed when the drag or the typing ends: each commit reads the
            // scene and builds its field again
            let id = ui.scope_id().with("scale-draft");
            let mut draft = ui.data(|d| d.get_temp::<f32>(id)).unwrap_or(f);
            let r = ui
                .add(
                    egui::DragValue::new(&mut draft)
                        .speed(0.0005)
                        .range(1e-5..=1000.0)
                        .max_decimals(5)
                        .prefix("x"),
                )
                .on_hover_text("metres per file unit");
            if r.drag_stopped() || r.lost_focus() {
                ui.data_mut(|d| d.remove::<f32>(id));
                next.scale = Some(draft);
            } else if r.changed() {
                ui.data_mut(|d| d.insert_temp(id, draft));
            }
        }
    });
    (next != *import).then_some(next)
}

/// The scene: its parts, the selected part's class (a hand fix).
pub(super) fn scene_ui(ui: &mut egui::Ui, s: SceneState<'_>) -> Vec<Action> {
    let mut asked = Vec::new();
    ui.heading("Scene");
    // before the scene: a file in the wrong units may not load at all until they are set
    if let Some(import) = import_ui(ui, s.import, s.scene.map(|sc| sc.frame)) {
        asked.push(Action::SetImport(import));
    }
    let Some(scene) = s.scene else {
        ui.label("no scene");
        return asked;
    };
    ui.label(format!(
        "{}: {} parts, {} triangles",
        scene.path.file_name().map(|f| f.to_string_lossy()).unwrap_or_default(),
        scene.parts.len(),
        scene.triangles.len()
    ));
    if let Some(part) = s.selected_part.filter(|p| *p < scene.parts.len()) {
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
                asked.push(Action::SetPartClass { part, class });
            }
        });
        let fill = ui
            .add_enabled(s.can_fill, egui::Button::new("Fill this part"))
            .on_hover_text("Sitters on its seats and liers on its bed top, one person per place");
        if fill.clicked() {
            asked.push(Action::FillPart(part));
        }
    } else {
        ui.small("Click a part in the view to fix its class.");
    }
    egui::CollapsingHeader::new("parts").default_open(false).show(ui, |ui| {
        egui::Grid::new("parts-grid").striped(true).show(ui, |ui| {
            for (i, p) in scene.parts.iter().enumerate() {
                if ui.selectable_label(*s.selected_part == Some(i), &p.name).clicked() {
                    *s.selected_part = Some(i);
                    *s.selected = None;
                }
                ui.label(CLASSES[p.label as usize]);
                ui.end_row();
            }
        });
    });
    asked
}
