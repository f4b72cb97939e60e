//! Placement (REFERENCE.md §4, §6): the POSA energy of a body against a scene, its optimiser,
//! the population search, bodies as obstacles to each other, and the plausibility metrics.
//!
//! Data flows scene -> fields (SDF) -> [`energy`] -> [`optimise`] -> placements; nothing here
//! reaches back upstream (the model is used only through its sampled maps).

pub mod affordance;
pub mod anchors;
pub mod check;
pub mod energy;
pub mod extras;
pub mod fill;
pub mod metrics;
pub mod obstacle;
pub mod occupant;
pub mod optimise;
pub mod plausible;
pub mod populate;
pub mod pose_refine;
pub mod posture;
pub mod refusal;
pub mod scan;
pub mod search;
pub mod settle;
pub mod suggest;
pub mod world;

pub use affordance::{Affordances, Kind, Surface};
pub use energy::{Dof, Energy, EnergyWeights, Obstacle, Rigid, Terms};
pub use extras::body_extras;
pub use optimise::{Method, RefineSettings, Refined, Step, refine};
pub use plausible::{Spread, UseScore, Verdict, judge};
pub use populate::{
    Check, DEEP, MAP_ATTEMPTS, Occupant, Outcome, Placed, Placer, PopulateSettings, Request,
    Timing, World, body_seed, place_one, place_one_in, populate, populate_with, refine_one,
    refine_one_in,
};
pub use pose_refine::{PoseRefined, PoseSettings, refine_pose};
pub use posture::{Category, Joints};
pub use refusal::Refusal;
pub use scan::Scan;
pub use search::{
    Found, NearSettings, Placement, Ranking, SearchSettings, Start, Support, SupportHeight,
    grid_starts, refine_near, search, search_starts, support_heights,
};
pub use settle::{settle_start, surfaces_below};
pub use suggest::{SuggestSettings, Suggestion, suggest, suggest_with};

/// An error placing a body.
#[derive(Debug, thiserror::Error)]
pub enum PlaceError {
    /// The inputs cannot be used (empty body, map of another size, non-finite numbers).
    #[error("{0}")]
    Input(String),
    /// The scene offers nowhere to put a body (no support surface, nothing free).
    #[error("{0}")]
    NoPlace(String),
    /// The caller cancelled.
    #[error("cancelled")]
    Cancelled,
}
