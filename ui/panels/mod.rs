//! The panels around the 3D view: the menu bar ([`menu`]), the body library ([`library`]:
//! poses and shape), the panel on the right ([`inspector`]: the selected body with its maps,
//! alternatives and figures, the population, the selected part's class), the status bar, the
//! messages, the help window and the recovery prompt. Each is a `*_ui(ui, state)` function
//! given only the state it shows (the fields it switches borrowed mutably); it returns the
//! [`Action`]s its buttons ask for, which [`all_ui`] applies once the panel is laid out.

mod inspector;
mod library;
mod menu;
mod suggest;

use super::app::{Action, App, FieldState, Message};
use eframe::egui;
use inspector::{
    inspector_state, inspector_ui, populate_state, populate_ui, scene_state, scene_ui,
};
use library::{library_state, library_ui};
use menu::{menu_state, menu_ui};
use posa::project::Recovery;
use std::collections::VecDeque;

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
    egui::Panel::top("menu").frame(bare).show(ui, |ui| {
        let asked = menu_ui(ui, menu_state(app));
        app.apply_all(ui.ctx(), asked);
    });
    egui::Panel::bottom("status").frame(bare).show(ui, |ui| status_ui(ui, &status_state(app)));
    egui::Panel::left("library").frame(bare).resizable(true).default_size(230.0).show(ui, |ui| {
        egui::ScrollArea::vertical().id_salt("library-scroll").show(ui, |ui| {
            let asked = library_ui(ui, library_state(app));
            app.apply_all(ui.ctx(), asked);
        });
    });
    egui::Panel::right("inspector").frame(bare).resizable(true).default_size(300.0).show(
        ui,
        |ui| {
            egui::ScrollArea::vertical().id_salt("inspector-scroll").show(ui, |ui| {
                let asked = inspector_ui(ui, inspector_state(app));
                app.apply_all(ui.ctx(), asked);
                ui.separator();
                let asked = populate_ui(ui, populate_state(app));
                app.apply_all(ui.ctx(), asked);
                ui.separator();
                let asked = suggest::suggest_ui(ui, suggest::suggest_state(app));
                app.apply_all(ui.ctx(), asked);
                ui.separator();
                let asked = scene_ui(ui, scene_state(app));
                app.apply_all(ui.ctx(), asked);
            });
        },
    );
    egui::CentralPanel::no_frame().show(ui, |ui| {
        app.viewport_ui(ui, frame);
        messages_ui(ui, &mut app.messages);
    });
    help_ui(ui.ctx(), &mut app.show_help);
    let asked = recovery_ui(ui.ctx(), app.recovery.as_ref());
    app.apply_all(ui.ctx(), asked);
}

/// What the status bar shows.
struct StatusState<'a> {
    /// Where the distance field stands.
    field: &'a FieldState,
    /// What the worker is doing (empty: idle).
    status: &'a str,
    /// Frame times of the UI thread (ms).
    frame_ms: &'a VecDeque<f32>,
    /// Whether timings are shown.
    show_timings: bool,
    /// Bodies in the room.
    people: usize,
}

/// The status bar's state in `app`.
fn status_state(app: &App) -> StatusState<'_> {
    StatusState {
        field: &app.field,
        status: &app.status,
        frame_ms: &app.frame_ms,
        show_timings: app.show_timings,
        people: app.project.bodies.len(),
    }
}

/// The status bar: the field, the worker, frame times, people.
fn status_ui(ui: &mut egui::Ui, s: &StatusState<'_>) {
    ui.horizontal(|ui| {
        match s.field {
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
            FieldState::Failed(why) => {
                ui.label("no field").on_hover_text(why.as_str());
            }
        }
        ui.separator();
        if s.status.is_empty() {
            ui.label("worker idle");
        } else {
            ui.spinner();
            ui.label(s.status);
        }
        ui.separator();
        let mut ms: Vec<f32> = s.frame_ms.iter().copied().collect();
        if !ms.is_empty() && s.show_timings {
            ms.sort_by(f32::total_cmp);
            let p95 = ms[(ms.len() * 95 / 100).min(ms.len() - 1)];
            ui.label(format!("UI {p95:.1} ms p95"));
        }
        ui.separator();
        ui.label(people(s.people));
        ui.with_layout(egui::Layout::right_to_left(egui::Align::Center), |ui| {
            ui.label("F1: shortcuts");
        });
    });
}

/// The messages over the top left of the view: errors stay until dismissed, the rest fade
/// after 6 s.
fn messages_ui(ui: &mut egui::Ui, messages: &mut VecDeque<Message>) {
    let rect = ui.max_rect();
    let mut dismiss = None;
    let now = std::time::Instant::now();
    messages.retain(|m| m.error || now.duration_since(m.at).as_secs_f32() < 6.0);
    egui::Area::new(egui::Id::unique("messages"))
        .fixed_pos(rect.left_top() + egui::vec2(10.0, 10.0))
        .show(ui.ctx(), |ui| {
            ui.set_max_width(rect.width() * 0.6);
            for (i, m) in messages.iter().enumerate() {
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
        messages.remove(i);
    }
    if messages.iter().any(|m| !m.error) {
        ui.ctx().request_repaint_after(std::time::Duration::from_millis(500));
    }
}

/// The shortcuts window, while `open`.
fn help_ui(ctx: &egui::Context, open: &mut bool) {
    egui::Window::new("Shortcuts").open(open).resizable(false).show(ctx, |ui| {
        egui::Grid::new("shortcuts").striped(true).show(ui, |ui| {
            for (k, what) in SHORTCUTS {
                ui.strong(k);
                ui.label(what);
                ui.end_row();
            }
        });
    });
}

/// The prompt to recover autosaved work, while one is offered.
fn recovery_ui(ctx: &egui::Context, recovery: Option<&Recovery>) -> Vec<Action> {
    let Some(r) = recovery else { return Vec::new() };
    let when = r
        .modified
        .elapsed()
        .map(|d| match d.as_secs() / 60 {
            0 => "less than a minute ago".to_string(),
            1 => "1 minute ago".to_string(),
            m => format!("{m} minutes ago"),
        })
        .unwrap_or_else(|_| "recently".into());
    let bodies = r.project.bodies.len();
    let mut accept = false;
    let mut decline = false;
    egui::Modal::new(egui::Id::unique("recovery")).show(ctx, |ui| {
        ui.heading("Recover unsaved work?");
        ui.label(format!("An autosave from {when} holds unsaved work: {}.", people(bodies)));
        ui.horizontal(|ui| {
            accept = ui.button("Recover").clicked();
            decline = ui.button("Discard").clicked();
        });
    });
    if accept {
        vec![Action::AcceptRecovery]
    } else if decline {
        vec![Action::DeclineRecovery]
    } else {
        Vec::new()
    }
}

/// "1 person", "2 people": a count of people as a sentence says it.
pub(crate) fn people(n: usize) -> String {
    if n == 1 { "1 person".into() } else { format!("{n} people") }
}
