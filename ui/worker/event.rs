//! What the worker reports: the [`Event`]s, and the sampled maps they carry.

use posa::bvh::TriangleBvh;
use posa::features;
use posa::place::energy::{Rigid, Terms};
use posa::place::populate::{Outcome, Placed};
use posa::scene::Scene;
use std::path::PathBuf;
use std::sync::Arc;

/// A sampled feature map on the full body, with a small picture of it.
#[derive(Debug, Clone)]
pub struct MapSample {
    /// The seed that draws it.
    pub seed: u64,
    /// Contact probability per full-body vertex.
    pub contact: Vec<f32>,
    /// Most likely class per full-body vertex.
    pub class: Vec<u8>,
    /// The body from the side twice, [`THUMBNAIL`] pixels square each: contact probability
    /// on the left, the generated class of the contact vertices on the right (the paper's
    /// Fig. 4 rows side by side; samples of one pose differ mostly in the class).
    pub thumbnail: image::RgbImage,
    /// The classes its contact vertices get, the most frequent first with their shares
    /// ("sofa 52%, floor 41%"), or "no contact".
    pub summary: String,
}

/// What a map's contact vertices touch, in words (see [`MapSample::summary`]).
pub fn contact_summary(contact: &[f32], class: &[u8]) -> String {
    let counts = features::class_counts(
        contact.iter().zip(class).filter(|(p, _)| **p > 0.5).map(|(_, c)| *c),
    );
    let total: usize = counts.iter().map(|(_, n)| n).sum();
    if total == 0 {
        return "no contact".into();
    }
    counts
        .iter()
        .take(3)
        .map(|(name, n)| format!("{name} {:.0}%", 100.0 * *n as f32 / total as f32))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The side of one view of a strip thumbnail (pixels).
pub const THUMBNAIL: u32 = 120;

/// What the worker reports.
#[derive(Clone)]
pub enum Event {
    /// The scene was imported (the field may still be building).
    SceneLoaded {
        /// The file.
        path: PathBuf,
        /// The scene.
        scene: Arc<Scene>,
        /// Its BVH (the UI picks with it).
        bvh: Arc<TriangleBvh>,
        /// Warnings of the import (unlabeled parts, ...).
        warnings: Vec<String>,
    },
    /// Progress of the field's build (0..1).
    SdfProgress(f32),
    /// The field is ready.
    SdfReady {
        /// Read from the cache.
        cached: bool,
        /// Seconds it took.
        seconds: f32,
    },
    /// A labels change was applied (the scene with its new classes).
    Relabelled {
        /// The scene.
        scene: Arc<Scene>,
    },
    /// A state of a refinement in progress.
    Step {
        /// The body.
        id: u64,
        /// The job's ticket.
        ticket: u64,
        /// The motion from where the body stood.
        rigid: Rigid,
        /// The energy there.
        terms: Terms,
    },
    /// A refinement finished.
    Refined {
        /// The body.
        id: u64,
        /// The job's ticket.
        ticket: u64,
        /// The result (its observed feature map with it).
        placed: Box<Placed>,
        /// Whether this is the job's final result (a drop sends the quick refinement first,
        /// then the better of it and the local search).
        last: bool,
    },
    /// Maps sampled for the strip.
    Sampled {
        /// The body.
        id: u64,
        /// The job's ticket.
        ticket: u64,
        /// The maps, in the order of the seeds.
        maps: Vec<MapSample>,
    },
    /// Suggestion progress: the share of the poses ranked.
    SuggestProgress(f32),
    /// The best placements so far while suggestions are ranked, best first (shown as ghosts
    /// before the ranking ends).
    SuggestFound {
        /// The job's ticket.
        ticket: u64,
        /// The best placements so far.
        best: Vec<Placed>,
    },
    /// Suggestions ranked: the best placements, best first (or nothing placed).
    Suggested {
        /// The job's ticket.
        ticket: u64,
        /// The best placements.
        best: Vec<Placed>,
        /// How many poses were ranked.
        of: usize,
    },
    /// Population progress.
    PopulateProgress {
        /// Bodies done.
        done: usize,
        /// Bodies asked for.
        of: usize,
    },
    /// Population finished (or was cancelled: `cancelled` and what was placed until then).
    Populated {
        /// The job's ticket.
        ticket: u64,
        /// (id, outcome) per request handled.
        outcomes: Vec<(u64, Outcome)>,
        /// Whether it was cancelled.
        cancelled: bool,
    },
    /// A job failed.
    Failed {
        /// The body it was for, if any.
        id: Option<u64>,
        /// The job's ticket (0 when none).
        ticket: u64,
        /// What went wrong.
        message: String,
    },
    /// What the worker is doing now (empty: idle).
    Status(String),
}
