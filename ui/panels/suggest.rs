//! "What would a person do here?": the library's poses ranked at the spot last clicked, the
//! best three listed with their energy and what they touch, each kept with one click.

use crate::ui::app::{Action, App};
use eframe::egui;
use glam::Vec3;
use posa::place::Placed;

/// What the suggestion panel shows.
pub(super) struct SuggestState<'a> {
    /// The spot last clicked on the scene.
    at: Option<Vec3>,
    /// A running ranking: the share done.
    running: Option<f32>,
    /// The best placements there.
    best: &'a [Placed],
    /// Whether the field is ready (placement needs it).
    field_ready: bool,
}

/// The panel's state in `app`.
pub(super) fn suggest_state(app: &App) -> SuggestState<'_> {
    SuggestState {
        at: app.picked_point,
        running: app.suggesting.map(|s| s.1),
        best: &app.suggestions,
        field_ready: app.field == crate::ui::app::FieldState::Ready,
    }
}

/// The suggestion panel: the spot, "Suggest poses here", progress and the best three.
pub(super) fn suggest_ui(ui: &mut egui::Ui, s: SuggestState<'_>) -> Vec<Action> {
    let mut asked = Vec::new();
    ui.heading("Suggest");
    match s.at {
        Some(p) => {
            ui.small(format!("at ({:.2}, {:.2}, {:.2}): the spot last clicked", p.x, p.y, p.z))
        }
        None => ui.small("click a seat, a bed or the floor, then ask what a person would do there"),
    };
    match s.running {
        Some(f) => {
            ui.horizontal(|ui| {
                ui.add(egui::ProgressBar::new(f).show_percentage().desired_width(160.0));
                if ui.button("Cancel").clicked() {
                    asked.push(Action::CancelSuggest);
                }
            });
        }
        None => {
            let can = s.at.is_some() && s.field_ready;
            if ui.add_enabled(can, egui::Button::new("Suggest poses here")).clicked() {
                asked.push(Action::Suggest);
            }
        }
    }
    for (i, p) in s.best.iter().enumerate() {
        let touches: Vec<String> = p.touches.iter().take(2).map(|(c, _)| c.clone()).collect();
        ui.horizontal(|ui| {
            if ui.small_button("Keep").on_hover_text(&p.verdict.reason).clicked() {
                asked.push(Action::KeepSuggestion(i));
            }
            ui.small(format!(
                "{}. {}  energy {:.2}  touches {}",
                i + 1,
                p.name,
                p.terms.total(),
                touches.join(", ")
            ));
        });
    }
    asked
}
