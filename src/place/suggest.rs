//! "What would a person do here?": library poses ranked at a spot of a room. Each pose is
//! placed alone by the population search limited to a disc around the spot (its map sampled,
//! the starts that suit its category inside the disc scored, the best refined and checked), and
//! the placements are ranked: plausible use first; then those resting on the surface the spot
//! is on (a spot on a chair's seat asks for a sitter, one on a bed for a lier, one on the floor
//! for a stander or a floor pose), as energies of different poses do not compare across
//! categories (a stander touches the floor with its soles only); then energy.

use super::affordance::Affordances;
use super::plausible::describe;
use super::populate::{Occupant, Outcome, Placed, Placer, PopulateSettings, Request, place_one_in};
use super::{PlaceError, Refusal};
use glam::Vec3;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The smallest disc a suggestion searches (metres): a seat's width.
pub const MIN_RADIUS: f32 = 0.2;

/// The largest disc (metres): beyond it a suggestion is no longer "here".
pub const MAX_RADIUS: f32 = 3.0;

/// Where and how to suggest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SuggestSettings {
    /// The spot (world metres): the disc searched is level around it, and the surface it lies on
    /// (within 0.5 m below it) is the one the ranking prefers.
    pub at: Vec3,
    /// The disc's radius (metres, [`MIN_RADIUS`]..=[`MAX_RADIUS`]).
    pub radius: f32,
    /// The seed of each pose's map (the same for every pose, so that a ranking is repeatable).
    pub seed: u64,
}

/// One pose's placement at the spot, or why it found none.
#[derive(Debug, Clone)]
pub enum Suggestion {
    /// Placed inside the disc.
    Placed(Box<Placed>),
    /// No acceptable placement inside the disc.
    Unplaced {
        /// The pose's name.
        name: String,
        /// Why.
        reason: Refusal,
    },
}

impl Suggestion {
    /// The placement, if there is one.
    pub fn placed(&self) -> Option<&Placed> {
        match self {
            Suggestion::Placed(p) => Some(p),
            Suggestion::Unplaced { .. } => None,
        }
    }
}

/// Ranks `requests` at `settings.at`: every request placed alone (with `others`, people already
/// there, as obstacles) inside the disc, in parallel,
/// the placed ones first, plausible before implausible, then by energy; the unplaced ones last,
/// in request order. `progress` gets the fraction done and returns `false` to cancel, which
/// ends the ranking with [`PlaceError::Cancelled`].
pub fn suggest(
    placer: &Placer,
    room: &Affordances,
    requests: &[Request],
    others: &[Occupant],
    settings: &SuggestSettings,
    progress: &(dyn Fn(f32) -> bool + Sync),
) -> Result<Vec<Suggestion>, PlaceError> {
    let SuggestSettings { at, radius, seed } = *settings;
    if !at.is_finite() || !radius.is_finite() || !(MIN_RADIUS..=MAX_RADIUS).contains(&radius) {
        return Err(PlaceError::Input(format!(
            "a suggestion needs a finite spot and a radius of {MIN_RADIUS}..={MAX_RADIUS} m, got \
             {at} and {radius}"
        )));
    }
    let mut local: PopulateSettings = *placer.settings;
    local.search.region = Some([at.x, at.z, radius]);
    let local_placer =
        Placer { world: placer.world, body: placer.body, model: placer.model, settings: &local };
    let done = AtomicUsize::new(0);
    let cancelled = AtomicBool::new(false);
    let n = requests.len().max(1) as f32;
    let results: Vec<Result<Suggestion, PlaceError>> = requests
        .par_iter()
        .map(|r| {
            if cancelled.load(Ordering::Relaxed) {
                return Err(PlaceError::Cancelled);
            }
            let outcome = place_one_in(&local_placer, room, r, others, seed, &|_| {
                !cancelled.load(Ordering::Relaxed)
            })?;
            let k = done.fetch_add(1, Ordering::Relaxed) + 1;
            if !progress(k as f32 / n) {
                cancelled.store(true, Ordering::Relaxed);
            }
            Ok(match outcome {
                Outcome::Placed(p) => Suggestion::Placed(p),
                Outcome::Unplaced { name, reason } => Suggestion::Unplaced { name, reason },
            })
        })
        .collect();
    if cancelled.load(Ordering::Relaxed) {
        return Err(PlaceError::Cancelled);
    }
    let mut out = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    // the surface the spot lies on (or just above): what the user pointed at
    let spot = room.under(at + Vec3::Y * 0.05, 0.5).map(|s| describe(Some(s)));
    let on_spot = |p: &Placed| spot.as_deref() == Some(p.verdict.support.as_str());
    // stable: equal keys keep the request order
    out.sort_by(|a, b| match (a.placed(), b.placed()) {
        (Some(a), Some(b)) => b
            .verdict
            .plausible
            .cmp(&a.verdict.plausible)
            .then(on_spot(b).cmp(&on_spot(a)))
            .then(a.terms.total().total_cmp(&b.terms.total())),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => std::cmp::Ordering::Equal,
    });
    Ok(out)
}
