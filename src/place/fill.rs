//! Filling named parts or classes with people who suit them, as 3ds Max Populate's seats: a
//! target (`sofa:3`, `bed:1`, `chair:all`) names the seats and beds whose class or part name
//! matches, each seat offers one place per seating slot and each bed one per 0.75 m of its width,
//! and every place takes one person of a pose that suits it (sitters on seats, liers on beds),
//! searched within a small disc around the place with the people already placed as obstacles.

use super::PlaceError;
use super::affordance::{Affordances, Kind, Surface};
use super::populate::{
    Occupant, Outcome, Placer, PopulateSettings, Request, body_seed, place_one_in,
};
use super::posture::Category;
use crate::scene::Scene;
use glam::Vec2;

/// How far from its place a person may start (metres): about a seating slot's width.
pub const PLACE_RADIUS: f32 = 0.45;

/// A target: seats and beds by class or part name, and how many people.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Target {
    /// A class (`sofa`) or a word of a part's name (`armchair_left`), matched ignoring case.
    pub name: String,
    /// How many people; `None`: one per place.
    pub count: Option<usize>,
    /// Only this scene part's seats and beds (the editor's "Fill this part"), whatever its
    /// name; `None`: every part `name` matches.
    pub part: Option<u32>,
}

impl Target {
    /// Parses `NAME`, `NAME:N` or `NAME:all`.
    pub fn parse(text: &str) -> Result<Self, PlaceError> {
        let bad = |why: &str| PlaceError::Input(format!("target `{text}`: {why}"));
        let (name, count) = match text.split_once(':') {
            None => (text, Some(1)),
            Some((n, "all")) => (n, None),
            Some((n, c)) => {
                let c: usize =
                    c.trim().parse().map_err(|_| bad("the count is a number or `all`"))?;
                if c == 0 || c > 1000 {
                    return Err(bad("the count must be 1..=1000 or `all`"));
                }
                (n, Some(c))
            }
        };
        let name = name.trim();
        if name.is_empty() {
            return Err(bad("give a class or a part name before the colon"));
        }
        Ok(Self { name: name.to_ascii_lowercase(), count, part: None })
    }

    /// Every seat and bed place of scene part `part` (named `name` in messages).
    pub fn part(part: u32, name: &str) -> Self {
        Self { name: name.to_string(), count: None, part: Some(part) }
    }
}

/// A place for one person on a target: where the pelvis goes, on which surface, in which
/// category.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Place {
    /// The pelvis's place (x, z).
    pub at: [f32; 2],
    /// The surface's index in [`Affordances::surfaces`].
    pub surface: usize,
    /// Sitting on a seat or lying on a bed.
    pub category: Category,
}

fn matches(s: &Surface, scene: &Scene, target: &Target) -> bool {
    if let Some(part) = target.part {
        return s.part == part;
    }
    let name = target.name.as_str();
    s.class.eq_ignore_ascii_case(name)
        || scene.parts.get(s.part as usize).is_some_and(|p| {
            p.names
                .iter()
                .chain(std::iter::once(&p.name))
                .any(|n| n.to_ascii_lowercase().contains(name))
        })
}

/// The places `target` offers in the room, in the order people fill them: the surfaces'
/// places taken in turn (the first place of every matching surface, then the second, ...), so
/// that `sofa:2` in a room of two sofas puts one on each. Seats give their seating slots, beds
/// one place per 0.75 m of width. The count cuts the list. An error names what the room holds
/// when nothing matches.
pub fn places(
    room: &Affordances,
    scene: &Scene,
    target: &Target,
) -> Result<Vec<Place>, PlaceError> {
    let mut per_surface: Vec<Vec<Place>> = Vec::new();
    for (i, s) in room.surfaces.iter().enumerate() {
        if !matches!(s.kind, Kind::Seat | Kind::Bed) || !matches(s, scene, target) {
            continue;
        }
        let mut these = Vec::new();
        if s.kind == Kind::Seat {
            for (slot, _) in s.seat_slots() {
                these.push(Place { at: slot, surface: i, category: Category::Sit });
            }
        } else {
            let c = Vec2::from(s.centre);
            // across the bed: square to its head end, or to its long side
            let long = match s.head_end {
                Some(h) => Vec2::from(h),
                None if s.half[0] >= s.half[1] => Vec2::from(s.axes[0]),
                None => Vec2::from(s.axes[1]),
            };
            let across = Vec2::new(-long.y, long.x);
            let half_width =
                if Vec2::from(s.axes[0]).dot(long).abs() > 0.7 { s.half[1] } else { s.half[0] };
            let n = ((2.0 * half_width) / 0.75).floor().max(1.0) as usize;
            for k in 0..n {
                let v = (k as f32 + 0.5) / n as f32 * 2.0 - 1.0;
                let p = c + across * (v * half_width);
                these.push(Place { at: p.into(), surface: i, category: Category::Lie });
            }
        }
        per_surface.push(these);
    }
    if per_surface.is_empty() {
        let mut classes: Vec<&str> = room
            .surfaces
            .iter()
            .filter(|s| matches!(s.kind, Kind::Seat | Kind::Bed))
            .map(|s| s.class.as_str())
            .collect();
        classes.sort();
        classes.dedup();
        if target.part.is_some() {
            return Err(PlaceError::NoPlace(format!(
                "`{}` has no seat or bed top to fill: choose a seat cushion, a chair's seat or a \
                 mattress",
                target.name
            )));
        }
        return Err(PlaceError::NoPlace(format!(
            "no seat or bed is a `{}` (by class or part name); the seats and beds here are: {}",
            target.name,
            if classes.is_empty() { "none".to_string() } else { classes.join(", ") }
        )));
    }
    let mut out = Vec::new();
    let longest = per_surface.iter().map(Vec::len).max().unwrap_or(0);
    for k in 0..longest {
        out.extend(per_surface.iter().filter_map(|p| p.get(k).copied()));
    }
    if let Some(n) = target.count {
        out.truncate(n);
    }
    Ok(out)
}

/// Fills the targets' places, one person each, in order: for each place the next pose of its
/// category from `poses` (in turn; `categories[i]` is `poses[i]`'s), searched within
/// [`PLACE_RADIUS`] of the place with everyone placed before as obstacles. A place whose
/// category no pose has is an error naming it. `progress` gets (place, places, fraction) and
/// returns `false` to cancel. Returns each place with its outcome.
pub fn fill(
    placer: &Placer,
    targets: &[Target],
    poses: &[Request],
    categories: &[Category],
    progress: &(dyn Fn(usize, usize, f32) -> bool + Sync),
) -> Result<Vec<(Place, Outcome)>, PlaceError> {
    fill_with(placer, targets, poses, categories, Vec::new(), progress)
}

/// [`fill`] in a room that already holds `occupants` (people placed before, as obstacles).
pub fn fill_with(
    placer: &Placer,
    targets: &[Target],
    poses: &[Request],
    categories: &[Category],
    mut occupants: Vec<Occupant>,
    progress: &(dyn Fn(usize, usize, f32) -> bool + Sync),
) -> Result<Vec<(Place, Outcome)>, PlaceError> {
    let room = Affordances::find(&placer.world);
    let mut todo = Vec::new();
    for t in targets {
        todo.extend(places(&room, placer.world.scene, t)?);
    }
    let mut turn = [0usize; 2];
    let mut out = Vec::with_capacity(todo.len());
    for (i, place) in todo.iter().enumerate() {
        if !progress(i, todo.len(), 0.0) {
            return Err(PlaceError::Cancelled);
        }
        let which = usize::from(place.category == Category::Lie);
        let suits: Vec<usize> =
            (0..poses.len()).filter(|&k| categories[k] == place.category).collect();
        if suits.is_empty() {
            return Err(PlaceError::Input(format!(
                "a {} on `{}` needs a {} pose; the poses given have none",
                if which == 1 { "bed place" } else { "seat" },
                room.surfaces[place.surface].class,
                place.category.name()
            )));
        }
        let request = &poses[suits[turn[which] % suits.len()]];
        turn[which] += 1;
        let mut local: PopulateSettings = *placer.settings;
        local.search.region = Some([place.at[0], place.at[1], PLACE_RADIUS]);
        let here = Placer {
            world: placer.world,
            body: placer.body,
            model: placer.model,
            settings: &local,
        };
        let seed = body_seed(placer.settings.seed, i);
        let o =
            place_one_in(&here, &room, request, &occupants, seed, &|f| progress(i, todo.len(), f))?;
        if let Outcome::Placed(p) = &o {
            occupants.push(Occupant::new(placer.body, &p.params)?);
        }
        out.push((*place, o));
    }
    Ok(out)
}
