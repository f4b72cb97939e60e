//! The body library on the left: the poses to drag in, the shape of new bodies, the body
//! model, bodies from parameter files and clothed scans.

use crate::ui::app::{Action, App};
use crate::ui::files::Dialog;
use eframe::egui;
use posa::pose::PoseLibrary;

/// What the body library shows and switches: the poses, the shape of new bodies, the body
/// model.
pub(super) struct LibraryState<'a> {
    /// The pose library.
    library: &'a PoseLibrary,
    /// The pose selected in it.
    pose: &'a mut usize,
    /// The search words.
    query: &'a mut String,
    /// The family shown (all when `None`).
    family: &'a mut Option<String>,
    /// Shape of new bodies (standard deviations).
    betas: &'a mut [f32],
    /// The body model's name.
    body_name: &'a str,
    /// Its vertex count.
    vertices: usize,
    /// The file name of the SMPL-X model the bodies are made of (none: the default body).
    body_file: Option<String>,
    /// Whether the project's SMPL-X model is still loading.
    loading: bool,
    /// The default body's attribution (its data's licence and source), shown while the
    /// bodies are made of it.
    attribution: Option<String>,
    /// Refine poses too.
    optimise_pose: &'a mut bool,
    /// The loaded motion capture: its file name, frame count and the frame shown.
    capture: Option<(String, usize, &'a mut usize)>,
}

/// The library's state in `app`.
pub(super) fn library_state(app: &mut App) -> LibraryState<'_> {
    let (file, loading) = app.body_model();
    let body_file = file.map(|f| f.file_name().unwrap_or_default().to_string_lossy().into_owned());
    let attribution = file.is_none().then(|| app.default_body_attribution().to_owned());
    LibraryState {
        library: &app.library,
        pose: &mut app.pose,
        query: &mut app.library_query,
        family: &mut app.library_family,
        betas: &mut app.betas,
        body_name: app.body.name(),
        vertices: app.body.vertex_count(),
        body_file,
        loading,
        attribution,
        optimise_pose: &mut app.optimise_pose,
        capture: app.capture.as_mut().map(|c| {
            let name = c.path.file_name().unwrap_or_default().to_string_lossy().into_owned();
            (name, c.bvh.frames.len(), &mut c.frame)
        }),
    }
}

/// The body library: poses, shape, body model, bodies from files.
pub(super) fn library_ui(ui: &mut egui::Ui, s: LibraryState<'_>) -> Vec<Action> {
    let mut asked = Vec::new();
    ui.heading("Poses");
    ui.small("Drag one into the view, or double-click the floor.");
    ui.horizontal(|ui| {
        let l = ui.label("search");
        ui.add(
            egui::TextEdit::singleline(s.query).desired_width(140.0).hint_text("stool, lying side"),
        )
        .labelled_by(l.id);
    });
    let shown = s.family.clone().unwrap_or_else(|| "all".into());
    egui::ComboBox::new("pose family", "family").selected_text(shown).show_ui(ui, |ui| {
        ui.selectable_value(s.family, None, "all");
        for f in s.library.families() {
            ui.selectable_value(s.family, Some(f.to_owned()), f);
        }
    });
    let shown = s.library.matching(s.query, s.family.as_deref());
    let poses = s.library.poses();
    ui.small(format!("{} of {} poses", shown.len(), poses.len()));
    // a list of a hundred poses scrolls on its own, so the panels below stay in reach
    egui::ScrollArea::vertical().id_salt("pose list").max_height(260.0).show(ui, |ui| {
        for &i in &shown {
            let p = &poses[i];
            let r = ui
                .add(
                    egui::Button::selectable(*s.pose == i, &p.name)
                        .sense(egui::Sense::click_and_drag()),
                )
                .on_hover_text(format!("{} ({})", p.description, p.family));
            if r.clicked() {
                *s.pose = i;
            }
            if r.drag_started() {
                *s.pose = i;
                asked.push(Action::BeginPoseDrag(i));
            }
        }
    });
    ui.separator();
    // folded by default, as in Blender's side panels: the sliders are for new bodies' shape,
    // not every placement, and under a software rasteriser the ten of them cost about 2 ms
    // of every frame (BENCHMARKS.md)
    let changed = s.betas.iter().any(|b| *b != 0.0);
    let title = if changed { "Shape (changed)" } else { "Shape" };
    egui::CollapsingHeader::new(egui::RichText::new(title).heading()).id_salt("shape").show(
        ui,
        |ui| {
            ui.small(format!(
                "{}: shape coefficients of new bodies (standard deviations)",
                s.body_name
            ));
            for (k, b) in s.betas.iter_mut().enumerate() {
                ui.add(egui::Slider::new(b, -3.0..=3.0).text(format!("shape {k}")));
            }
            if ui.button("Reset shape").clicked() {
                s.betas.iter_mut().for_each(|b| *b = 0.0);
            }
        },
    );
    ui.separator();
    asked.extend(body_model_ui(ui, s.body_file.as_deref(), s.vertices, s.loading));
    ui.separator();
    if ui
        .button("Add body from parameters...")
        .on_hover_text("an SMPL-X fit (.npz: body_pose, betas, ...) or a params .json: the default body takes its pose and shape")
        .clicked()
    {
        asked.push(Action::Ask(Dialog::Params));
    }
    if ui
        .button("Add clothed scan...")
        .on_hover_text("a posed, clothed person (any mesh): a body proxy is fitted to it and placed in the pose the scan has; the scan moves with it and is exported instead (a mesh no pose fits is bound to the selected pose)")
        .clicked()
    {
        asked.push(Action::Ask(Dialog::Scan));
    }
    if ui
        .button("Add body from motion capture...")
        .on_hover_text("a BVH capture (CMU, Mixamo, Character Creator, Unreal or Blender joint names): a frame is retargeted onto the body and added; then pick other frames below")
        .clicked()
    {
        asked.push(Action::Ask(Dialog::Capture));
    }
    if let Some((name, frames, frame)) = s.capture {
        ui.small(format!("{name}: {frames} frames"));
        ui.add(egui::Slider::new(frame, 0..=frames.saturating_sub(1)).text("frame"));
        if ui.button("Add this frame").clicked() {
            asked.push(Action::AddCaptureFrame);
        }
    }
    ui.separator();
    ui.checkbox(s.optimise_pose, "Refine the pose too (slower)");
    if let Some(a) = &s.attribution {
        ui.small(a);
    }
    asked
}

/// Which body model the people are made of: the default body or the user's SMPL-X model
/// (`file`, its name), of `vertices` vertices, still `loading` or not.
fn body_model_ui(
    ui: &mut egui::Ui,
    file: Option<&str>,
    vertices: usize,
    loading: bool,
) -> Vec<Action> {
    let mut asked = Vec::new();
    match file {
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
            asked.push(Action::Ask(Dialog::BodyModel));
        }
        if file.is_some() && ui.button("Default body").clicked() {
            asked.push(Action::UseBodyModel(None));
        }
    });
    asked
}
