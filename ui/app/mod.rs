//! The editor's state and its frame: the project document with undo/redo and autosave, the
//! views of the bodies (posed meshes, live motion from the worker, colours), the camera, and
//! the handling of the worker's events. Panels live in [`crate::ui::panels`], the 3D view's
//! drawing in [`crate::ui::viewport`].
//!
//! [`App`] and its plain types are in [`state`]; its methods are split by what they do:
//! [`edit`] (edits of the bodies and labels, undo/redo), [`document`] (opening, saving,
//! exporting, the scan and body-model loaders), [`events`] (the reducer of the worker's
//! events), [`input`] (picking, the mouse in the view, shortcuts, dropped files) and [`view`]
//! (the meshes and the frame the viewport draws). Panels ask for changes with [`Action`]s.

mod document;
mod edit;
mod events;
mod input;
mod state;
mod view;

pub use state::{App, BodyState, BodyView, ColorMode, FieldState, Message, Options};

use super::camera::StandardView;
use super::files::Dialog;
use super::viewport::mesh::SceneColors;
use eframe::egui;
use std::path::PathBuf;
use std::time::Instant;

/// What a panel asks of the app: applied by [`App::apply`] once the panel is laid out.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Ask for a file ([`App::ask`]).
    Ask(Dialog),
    /// Save the project where it was saved ([`App::save`]).
    Save,
    /// Undo the last edit.
    Undo,
    /// Redo the last undone edit.
    Redo,
    /// Duplicate the selected body.
    DuplicateSelected,
    /// Delete the selected body.
    DeleteSelected,
    /// Colour the bodies so.
    SetColorMode(ColorMode),
    /// Colour the scene so.
    SetSceneColors(SceneColors),
    /// Frame the selection (or the scene).
    FrameSelected,
    /// Look along an axis.
    StandardView(StandardView),
    /// Start dragging this pose of the library into the view.
    BeginPoseDrag(usize),
    /// Add the loaded motion capture's current frame as a body.
    AddCaptureFrame,
    /// Make the bodies of this SMPL-X model file (none: the default body).
    UseBodyModel(Option<PathBuf>),
    /// Draw a new map for the selected body and refine it.
    ResampleSelected,
    /// Refine this body from where it stands.
    Refine(u64),
    /// Show the selected body's next alternative placement.
    NextAlternative,
    /// Lock or unlock the selected body.
    ToggleLock,
    /// Turn the selected body about +Y by this angle (radians).
    TurnSelected(f32),
    /// Search for placements around this body.
    SearchHere(u64),
    /// Sample the strip of maps of this body.
    SampleStrip(u64),
    /// Use map `seed` of the strip for body `id`.
    ChooseMap {
        /// The body.
        id: u64,
        /// The map's seed.
        seed: u64,
    },
    /// Start the population search.
    Populate,
    /// Cancel the population search.
    CancelPopulate,
    /// Fill a scene part's seats and beds with sitters and liers, one per place.
    FillPart(usize),
    /// Rank the library's poses at the spot last clicked.
    Suggest,
    /// Cancel the suggestion.
    CancelSuggest,
    /// Keep a suggestion as a body.
    KeepSuggestion(usize),
    /// Give a scene part a class by hand.
    SetPartClass {
        /// The part's index.
        part: usize,
        /// The class id.
        class: u8,
    },
    /// Read the scene with these import settings (up axis, scale).
    SetImport(posa::project::SceneImport),
    /// Accept the offered recovery.
    AcceptRecovery,
    /// Decline the offered recovery.
    DeclineRecovery,
}

impl App {
    /// Does what a panel asked.
    pub fn apply(&mut self, action: Action) {
        match action {
            Action::Ask(dialog) => self.ask(dialog),
            Action::AddCaptureFrame => {
                self.add_capture_frame();
            }
            Action::Save => self.save(),
            Action::Undo => self.undo(),
            Action::Redo => self.redo(),
            Action::DuplicateSelected => self.duplicate_selected(),
            Action::DeleteSelected => self.delete_selected(),
            Action::SetColorMode(m) => self.set_color_mode(m),
            Action::SetSceneColors(c) => self.set_scene_colors(c),
            Action::FrameSelected => self.frame_selected(),
            Action::StandardView(v) => self.camera.standard(v),
            Action::BeginPoseDrag(pose) => self.begin_pose_drag(pose),
            Action::UseBodyModel(path) => self.use_body_model(path),
            Action::ResampleSelected => self.resample_selected(),
            Action::Refine(id) => self.refine(id),
            Action::NextAlternative => self.next_alternative(),
            Action::ToggleLock => self.toggle_lock(),
            Action::TurnSelected(angle) => self.turn_selected(angle),
            Action::SearchHere(id) => self.search_here(id),
            Action::SampleStrip(id) => self.sample_strip(id),
            Action::ChooseMap { id, seed } => self.choose_map(id, seed),
            Action::Populate => self.populate(),
            Action::CancelPopulate => self.cancel_populate(),
            Action::FillPart(part) => self.fill_part(part),
            Action::Suggest => self.suggest_here(),
            Action::CancelSuggest => self.cancel_suggest(),
            Action::KeepSuggestion(i) => {
                self.keep_suggestion(i);
            }
            Action::SetPartClass { part, class } => self.set_part_class(part, class),
            Action::SetImport(import) => self.set_import(import),
            Action::AcceptRecovery => self.accept_recovery(),
            Action::DeclineRecovery => self.decline_recovery(),
        }
    }

    /// Does what a panel asked, in order; when it asked anything, the next frame shows the
    /// outcome (the panel was laid out with the state before).
    pub fn apply_all(&mut self, ctx: &egui::Context, actions: Vec<Action>) {
        if actions.is_empty() {
            return;
        }
        for a in actions {
            self.apply(a);
        }
        ctx.request_repaint();
    }
}

impl eframe::App for App {
    /// The panels' colour: they draw no fill of their own (see `panels::all_ui`).
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        visuals.panel_fill.to_normalized_gamma_f32()
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let t0 = Instant::now();
        let ctx = ui.ctx().clone();
        self.handle_events(&ctx);
        self.place_pending();
        self.dropped_files(&ctx);
        self.shortcuts(&ctx);
        super::panels::all_ui(self, ui, frame);
        self.picker.show(&ctx);
        self.autosave_tick(&ctx);
        self.frame_ms.push_back(t0.elapsed().as_secs_f32() * 1e3);
        while self.frame_ms.len() > 600 {
            self.frame_ms.pop_front();
        }
    }
}
