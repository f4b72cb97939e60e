//! The menu bar: files, undo/redo, duplicate and delete, the view's colours and toggles, help.

use crate::ui::app::{Action, App, ColorMode};
use crate::ui::camera::StandardView;
use crate::ui::files::Dialog;
use crate::ui::viewport::mesh::SceneColors;
use eframe::egui;
use posa::project::History;
use std::path::Path;

/// What the menu bar shows and switches.
pub(super) struct MenuState<'a> {
    /// Undo and redo, with the labels of their edits.
    history: &'a History,
    /// Whether a body is selected (duplicate, delete).
    has_selection: bool,
    /// How bodies are coloured.
    color_mode: ColorMode,
    /// How the scene is coloured.
    scene_colors: SceneColors,
    /// Draw the floor grid.
    show_grid: &'a mut bool,
    /// Cut away the walls between the camera and the room.
    cutaway: &'a mut bool,
    /// Show the help window.
    show_help: &'a mut bool,
    /// Where the project is saved (none: never).
    project_path: Option<&'a Path>,
    /// Whether it differs from its file.
    dirty: bool,
}

/// The menu bar's state in `app`.
pub(super) fn menu_state(app: &mut App) -> MenuState<'_> {
    let dirty = app.dirty();
    MenuState {
        history: &app.history,
        has_selection: app.selected.is_some(),
        color_mode: app.color_mode,
        scene_colors: app.scene_colors,
        show_grid: &mut app.show_grid,
        cutaway: &mut app.cutaway,
        show_help: &mut app.show_help,
        project_path: app.project_path.as_deref(),
        dirty,
    }
}

/// The menu bar.
pub(super) fn menu_ui(ui: &mut egui::Ui, m: MenuState<'_>) -> Vec<Action> {
    let mut asked = Vec::new();
    egui::MenuBar::new().ui(ui, |ui| {
        ui.menu_button("File", |ui| {
            if ui.button("Open scene...  Ctrl+O").clicked() {
                asked.push(Action::Ask(Dialog::OpenScene));
            }
            if ui.button("Open project...").clicked() {
                asked.push(Action::Ask(Dialog::OpenProject));
            }
            if ui.button("Save project  Ctrl+S").clicked() {
                asked.push(Action::Save);
            }
            if ui.button("Save project as...  Ctrl+Shift+S").clicked() {
                asked.push(Action::Ask(Dialog::SaveProject));
            }
            if ui.button("Export glTF...  Ctrl+E").clicked() {
                asked.push(Action::Ask(Dialog::Export));
            }
            if ui
                .button("Export glTF, people skinned...")
                .on_hover_text(
                    "Each person a rigged mesh in the placed pose, to pose again in Blender",
                )
                .clicked()
            {
                asked.push(Action::Ask(Dialog::ExportSkinned));
            }
        });
        ui.menu_button("Edit", |ui| {
            let undo = m.history.undo_label().map(|l| format!("Undo {l}")).unwrap_or("Undo".into());
            if ui.add_enabled(m.history.can_undo(), egui::Button::new(undo)).clicked() {
                asked.push(Action::Undo);
            }
            let redo = m.history.redo_label().map(|l| format!("Redo {l}")).unwrap_or("Redo".into());
            if ui.add_enabled(m.history.can_redo(), egui::Button::new(redo)).clicked() {
                asked.push(Action::Redo);
            }
            ui.separator();
            let has = m.has_selection;
            if ui.add_enabled(has, egui::Button::new("Duplicate  Ctrl+D")).clicked() {
                asked.push(Action::DuplicateSelected);
            }
            if ui.add_enabled(has, egui::Button::new("Delete  Del")).clicked() {
                asked.push(Action::DeleteSelected);
            }
        });
        ui.menu_button("View", |ui| {
            for mode in ColorMode::ALL {
                if ui.radio(m.color_mode == mode, mode.label()).clicked() {
                    asked.push(Action::SetColorMode(mode));
                }
            }
            ui.separator();
            let mut by_class = m.scene_colors == SceneColors::Classes;
            if ui.checkbox(&mut by_class, "Scene by class").changed() {
                asked.push(Action::SetSceneColors(if by_class {
                    SceneColors::Classes
                } else {
                    SceneColors::Materials
                }));
            }
            ui.checkbox(m.show_grid, "Grid  G");
            ui.checkbox(m.cutaway, "Cut away near walls  W");
            ui.separator();
            if ui.button("Frame selection  F").clicked() {
                asked.push(Action::FrameSelected);
            }
            for (name, v) in [
                ("Front  1", StandardView::Front),
                ("Side  3", StandardView::Side),
                ("Top  7", StandardView::Top),
            ] {
                if ui.button(name).clicked() {
                    asked.push(Action::StandardView(v));
                }
            }
        });
        ui.menu_button("Help", |ui| {
            if ui.button("Shortcuts  F1").clicked() {
                *m.show_help = true;
            }
        });
        ui.separator();
        let title = m
            .project_path
            .and_then(|p| p.file_name())
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_else(|| "unsaved project".into());
        ui.label(format!("{title}{}", if m.dirty { " *" } else { "" }));
    });
    asked
}
