//! "What would a person do here?": library poses ranked at a spot of a room. Each pose is
//! placed alone by the population search limited to a disc around the spot (its map sampled,
//! the starts that suit its category inside the disc scored, the best refined and checked), and
//! the placements are ranked: plausible use first; then those resting on the surface the spot
//! is on (a spot on a chair's seat asks for a sitter, one on a bed for a lier, one on the floor
//! for a stander or a floor pose), as energies of different poses do not compare across
//! categories (a stander touches the floor with its soles only); then energy.

use super::affordance::{Affordances, Kind};
use super::plausible::describe;
use super::populate::{Occupant, Outcome, Placed, Placer, PopulateSettings, Request, place_one_in};
use super::posture::Category;
use super::{PlaceError, Refusal};
use glam::Vec3;
use rayon::prelude::*;
use std::sync::Mutex;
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

/// How many of the best suggestions [`suggest_with`] reports as they change.
pub const REPORTED: usize = 3;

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
    suggest_with(placer, room, requests, others, settings, progress, &|_| {})
}

/// [`suggest`], also telling `found` the best [`REPORTED`] placements so far, ranked, each
/// time they change, so that a caller can show the first ones while the rest are placed. The
/// poses that suit the surface under the spot are placed first (sitters for a seat, liers then
/// sitters for a bed, standers and floor poses for the floor), so the first reports are already
/// good ones.
pub fn suggest_with(
    placer: &Placer,
    room: &Affordances,
    requests: &[Request],
    others: &[Occupant],
    settings: &SuggestSettings,
    progress: &(dyn Fn(f32) -> bool + Sync),
    found: &(dyn Fn(&[&Placed]) + Sync),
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
    // the surface the spot lies on (or just above): what the user pointed at
    let under = room.under(at + Vec3::Y * 0.05, 0.5);
    let spot = under.map(|s| describe(Some(s)));
    let on_spot = |p: &Placed| spot.as_deref() == Some(p.verdict.support.as_str());
    let mut order: Vec<(u8, usize)> = requests
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let category = placer.body.pose(&r.params).map(|p| Category::of(&p));
            (category.map_or(3, |c| priority(under.map(|s| s.kind), c)), i)
        })
        .collect();
    order.sort();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let cancelled = AtomicBool::new(false);
    let n = requests.len().max(1) as f32;
    let results: Mutex<Vec<Option<Result<Suggestion, PlaceError>>>> =
        Mutex::new((0..requests.len()).map(|_| None).collect());
    let best: Mutex<Vec<Placed>> = Mutex::new(Vec::new());
    // as many workers as rayon has threads, each taking the next request in priority order
    (0..rayon::current_num_threads().max(1)).into_par_iter().for_each(|_| {
        loop {
            let k = next.fetch_add(1, Ordering::Relaxed);
            let Some(&(_, i)) = order.get(k) else { break };
            if cancelled.load(Ordering::Relaxed) {
                break;
            }
            let outcome = place_one_in(&local_placer, room, &requests[i], others, seed, &|_| {
                !cancelled.load(Ordering::Relaxed)
            });
            let d = done.fetch_add(1, Ordering::Relaxed) + 1;
            if !progress(d as f32 / n) {
                cancelled.store(true, Ordering::Relaxed);
            }
            let suggestion = outcome.map(|o| match o {
                Outcome::Placed(p) => Suggestion::Placed(p),
                Outcome::Unplaced { name, reason } => Suggestion::Unplaced { name, reason },
            });
            if let Ok(Suggestion::Placed(p)) = &suggestion {
                let mut b = best.lock().unwrap_or_else(|e| e.into_inner());
                let place = b.partition_point(|q| ranks_before(q, p, &on_spot));
                if place < REPORTED {
                    b.insert(place, (**p).clone());
                    b.truncate(REPORTED);
                    found(&b.iter().collect::<Vec<_>>());
                }
            }
            results.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(suggestion);
        }
    });
    if cancelled.load(Ordering::Relaxed) {
        return Err(PlaceError::Cancelled);
    }
    let results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    let mut out = results
        .into_iter()
        .map(|r| r.unwrap_or(Err(PlaceError::Cancelled)))
        .collect::<Result<Vec<_>, _>>()?;
    // stable: equal keys keep the request order
    out.sort_by(|a, b| match (a.placed(), b.placed()) {
        (Some(a), Some(b)) => rank_key(b, a, &on_spot),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => std::cmp::Ordering::Equal,
    });
    Ok(out)
}

/// The order of two placements, the better first: plausible, then on the spot's surface, then
/// lower energy. `rank_key(b, a)` is `Less` when `a` comes first.
fn rank_key(b: &Placed, a: &Placed, on_spot: &impl Fn(&Placed) -> bool) -> std::cmp::Ordering {
    b.verdict
        .plausible
        .cmp(&a.verdict.plausible)
        .then(on_spot(b).cmp(&on_spot(a)))
        .then(a.terms.total().total_cmp(&b.terms.total()))
}

/// Whether `q` ranks before `p` (or with it: the one found first stays first).
fn ranks_before(q: &Placed, p: &Placed, on_spot: &impl Fn(&Placed) -> bool) -> bool {
    rank_key(p, q, on_spot) != std::cmp::Ordering::Greater
}

/// Which poses are placed first at a spot on a surface of `kind` (lower first).
fn priority(kind: Option<Kind>, c: Category) -> u8 {
    match (kind, c) {
        (Some(Kind::Seat), Category::Sit) => 0,
        (Some(Kind::Bed), Category::Lie) => 0,
        (Some(Kind::Bed), Category::Sit) => 1,
        (Some(Kind::Floor), Category::Stand | Category::Floor) => 0,
        _ => 2,
    }
}
