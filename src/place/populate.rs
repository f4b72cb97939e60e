//! Placing people in a scene, one after another: for each body, sample
//! a feature map for its pose, search the scene ([`super::search`]), refine, check the best
//! placements on the full-resolution body against the exact BVH distances and the bodies
//! already placed, and keep the first that passes; bodies placed become obstacles for the next.
//! [`refine_one`] refines a rough placement without the search (`posa place`, the editor's drag).

use super::PlaceError;
use super::affordance::Affordances;
use super::anchors::{BodyShape, starts as anchored_starts};
use super::check::check;
pub use super::check::{Check, DEEP, SUPPORT_SHARE};
use super::energy::{Energy, EnergyWeights, Obstacle, Rigid, Terms};
pub use super::occupant::Occupant;
use super::optimise::Step;
use super::plausible::{Verdict, judge, judge_lowest};
use super::pose_refine::{PoseSettings, refine_pose};
use super::posture::{Category, Joints};
use super::refusal::Refusal;
use super::search::{
    NearSettings, Ranking, SearchSettings, Support, grid_starts, refine_near, search_starts,
};
pub use super::world::World;
use crate::body::{Body, BodyParams, PosedBody};
use crate::features;
use crate::model::{PosaModel, SampledMap};
use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// One body to place: a name for reports and its parameters (the pose and shape are kept; the
/// placement replaces the translation and turns the global orientation about +Y).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Request {
    /// The pose's name.
    pub name: String,
    /// The body's parameters as posed before placement.
    pub params: BodyParams,
}

/// How to populate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PopulateSettings {
    /// The search.
    pub search: SearchSettings,
    /// The energy's weights.
    pub weights: EnergyWeights,
    /// Feature maps sampled per body; the one whose best placement has the lowest energy wins.
    pub maps: usize,
    /// The seed of the feature-map sampling.
    pub seed: u64,
    /// A placement is refused when fewer of the full body's vertices are free of the scene
    /// (the non-collision score, REFERENCE.md §6).
    pub min_non_collision: f32,
    /// Vertices deeper than this inside another person's mesh count as an overlap (metres).
    pub body_tolerance: f32,
    /// A placement is refused when a larger share of the full body is deeper than [`DEEP`]
    /// inside the scene.
    pub max_deep: f32,
    /// Also refine the body pose (the paper's Eq. 10 with its regulariser); `None`: the pose
    /// stays as given (the reference code's default, and always for clothed scans).
    pub pose: Option<PoseSettings>,
}

impl Default for PopulateSettings {
    fn default() -> Self {
        Self {
            search: SearchSettings::default(),
            weights: EnergyWeights::default(),
            maps: 1,
            seed: 0,
            min_non_collision: 0.9,
            body_tolerance: 0.01,
            max_deep: 0.01,
            pose: None,
        }
    }
}

/// How long each stage took (milliseconds).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Timing {
    /// Sampling the feature map(s).
    pub sample_ms: f64,
    /// The search and refinement.
    pub search_ms: f64,
    /// The full-resolution check.
    pub check_ms: f64,
    /// Everything for this body.
    pub total_ms: f64,
}

impl Check {
    /// Whether a placement with this check is accepted: it touches the scene (a body resting on
    /// nothing is no interaction, whatever its energy) and rests on it, leaves enough of the
    /// body free of it, sinks no more than allowed and is inside nobody.
    pub fn passes(&self, settings: &PopulateSettings) -> bool {
        self.contact > 0.0
            && self.supported
            && self.non_collision >= settings.min_non_collision
            && self.deep <= settings.max_deep
            && self.overlapping_vertices == 0
    }
}

/// A body placed.
#[derive(Debug, Clone)]
pub struct Placed {
    /// The request's name.
    pub name: String,
    /// The parameters that pose the placed body.
    pub params: BodyParams,
    /// The motion from the request's pose.
    pub rigid: Rigid,
    /// The seed of the feature map it was placed with (`sample_in_scene(.., 1, map_seed, ..)`
    /// draws it, with `maps` = 1): the one asked for, or a retry's ([`MAP_ATTEMPTS`]).
    pub map_seed: u64,
    /// The point the motion turns about: the pelvis joint of the body as the request posed it.
    pub pivot: Vec3,
    /// Its energy (model-level vertices).
    pub terms: Terms,
    /// The full-resolution check.
    pub check: Check,
    /// The scene classes the body touches (within the contact distance), with vertex counts,
    /// most first.
    pub touches: Vec<(String, usize)>,
    /// The placed body's full-resolution vertices.
    pub vertices: Vec<Vec3>,
    /// The pose's category, read from its joints.
    pub category: Category,
    /// The placed body's main joints (world metres).
    pub joints: Joints,
    /// Whether the placement uses the room plausibly for its category ([`super::plausible`]).
    pub verdict: Verdict,
    /// The observed features of those vertices (the check's exact map: each vertex's distance
    /// to the scene and the class it touches), for colours and figures.
    pub observed: features::FeatureMap,
    /// The generated contact probability on every full-body vertex (for colours).
    pub contact_probability: Vec<f32>,
    /// The other distinct placements found that pass the check too, best first, with their
    /// energies (ranked after the chosen one).
    pub alternatives: Vec<(BodyParams, f32)>,
    /// Candidates scored.
    pub candidates: usize,
    /// Energy evaluations of the search and refinements.
    pub evaluations: usize,
    /// Time per stage.
    pub timing: Timing,
}

/// What became of a request.
#[derive(Debug, Clone)]
pub enum Outcome {
    /// The body was placed.
    Placed(Box<Placed>),
    /// No acceptable placement was found; nothing was placed.
    Unplaced {
        /// The request's name.
        name: String,
        /// Why.
        reason: Refusal,
    },
}

impl Outcome {
    /// The placed body, if it was placed.
    pub fn placed(&self) -> Option<&Placed> {
        match self {
            Outcome::Placed(p) => Some(p),
            Outcome::Unplaced { .. } => None,
        }
    }
}

/// A posed body ready for placement: its full and model-level vertices and sampled maps.
struct Prepared {
    posed: PosedBody,
    level: Vec<Vec3>,
    pivot: Vec3,
    lowest: f32,
    maps: Vec<SampledMap>,
}

fn prepare(
    world: &World,
    body: &dyn Body,
    model: &PosaModel,
    params: &BodyParams,
    maps: usize,
    seed: u64,
) -> Result<Prepared, PlaceError> {
    let posed = body.pose(params).map_err(|e| PlaceError::Input(e.to_string()))?;
    // the reference's semantic filter: a map whose main contact class the scene lacks is
    // swapped for one that the scene can satisfy
    let maps = model
        .sample_in_scene(&posed, params, maps.max(1), seed, &world.scene.classes_present())
        .map_err(|e| PlaceError::Input(e.to_string()))?;
    let level: Vec<Vec3> =
        model.level_vertices().iter().map(|&i| posed.vertices[i as usize]).collect();
    let pivot = posed.body_joints[0];
    let lowest = posed.vertices.iter().map(|v| v.y).fold(f32::INFINITY, f32::min) - pivot.y;
    Ok(Prepared { posed, level, pivot, lowest, maps })
}

/// What a person costs the placement of another by being near (energy units, added to the
/// search's ranking): a population spreads over the room's furniture rather than piling onto
/// the best seat's neighbours, and a group forms only where its places are clearly better.
pub const CROWD_WEIGHT: f32 = 3.0;

/// The distance (metres, horizontal, between pelvis joints) within which a person crowds
/// another; the cost falls linearly from [`CROWD_WEIGHT`] at 0 to nothing here.
pub const CROWD_RADIUS: f32 = 1.5;

/// The crowding of a pelvis at `at` by the people already placed.
pub fn crowding(at: Vec3, others: &[Occupant]) -> f32 {
    others
        .iter()
        .map(|o| {
            let d = Vec3::new(at.x - o.pelvis.x, 0.0, at.z - o.pelvis.z).length();
            CROWD_WEIGHT * (1.0 - d / CROWD_RADIUS).max(0.0)
        })
        .sum()
}

/// Joints moved by a motion about `pivot` (a yaw-only motion keeps heights, so the lowest
/// point moves by the translation's height).
fn moved_joints(j: &Joints, r: &Rigid, pivot: Vec3) -> Joints {
    let m = |p: [f32; 3]| r.apply(Vec3::from(p) - pivot, pivot).into();
    let f = r.rotation * Vec3::new(j.facing[0], 0.0, j.facing[1]);
    Joints {
        pelvis: m(j.pelvis),
        head: m(j.head),
        left_hand: m(j.left_hand),
        right_hand: m(j.right_hand),
        left_foot: m(j.left_foot),
        right_foot: m(j.right_foot),
        facing: glam::Vec2::new(f.x, f.z).normalize_or_zero().into(),
    }
}

/// The main joints of a body posed by `params`.
fn joints_of(body: &dyn Body, params: &BodyParams) -> Result<Joints, PlaceError> {
    let posed = body.pose(params).map_err(|e| PlaceError::Input(e.to_string()))?;
    Ok(Joints::of(&posed))
}

/// The full body moved by a motion about the prepared pivot.
fn moved(prep: &Prepared, rigid: &Rigid) -> Vec<Vec3> {
    prep.posed.vertices.iter().map(|v| rigid.apply(*v - prep.pivot, prep.pivot)).collect()
}

fn touches(map: &features::FeatureMap) -> Vec<(String, usize)> {
    features::class_counts(map.class.iter().copied())
}

/// The seed of the first feature map tried for the `index`-th body of a population run with
/// `seed` (SplitMix64's mixer). The map a placement ended with is [`Placed::map_seed`] (another
/// one where the first map's placements all failed the check), which a caller keeps (the
/// editor does).
pub fn body_seed(seed: u64, index: usize) -> u64 {
    crate::seed::stream(seed, index as u64)
}

/// What the placements in one scene share: the scene and its fields, the body model, the POSA
/// model and the settings.
#[derive(Clone, Copy)]
pub struct Placer<'a> {
    /// The scene and its fields.
    pub world: World<'a>,
    /// The body model the requests pose.
    pub body: &'a dyn Body,
    /// The model that samples the feature maps.
    pub model: &'a PosaModel,
    /// How to place.
    pub settings: &'a PopulateSettings,
}

/// Places one body in a scene with `others` (bodies already placed) as obstacles, its first
/// map drawn with `seed`. `progress` gets the fraction done and returns `false` to cancel.
pub fn place_one(
    placer: &Placer,
    request: &Request,
    others: &[Occupant],
    seed: u64,
    progress: &(dyn Fn(f32) -> bool + Sync),
) -> Result<Outcome, PlaceError> {
    let room = Affordances::find(&placer.world);
    place_one_in(placer, &room, request, others, seed, progress)
}

/// [`place_one`] in a room whose affordances are already found (`room`: what
/// [`Affordances::find`] gives for `placer.world`), so that a caller placing many bodies in
/// one scene (the editor) finds them once.
pub fn place_one_in(
    placer: &Placer,
    room: &Affordances,
    request: &Request,
    others: &[Occupant],
    seed: u64,
    progress: &(dyn Fn(f32) -> bool + Sync),
) -> Result<Outcome, PlaceError> {
    let t0 = Instant::now();
    let mut refusal = None;
    // the suited surfaces with every map first; then, for a lier none of whose placements
    // passed the check there (the beds already full), the open floor once, which the judge
    // reports as such (a sitter is better not placed than put on a table)
    let lier = Category::of(
        &placer.body.pose(&request.params).map_err(|e| PlaceError::Input(e.to_string()))?,
    ) == Category::Lie;
    let attempts =
        MAP_ATTEMPTS + usize::from(lier && placer.settings.search.support == Support::Suited);
    for attempt in 0..attempts {
        let on_floor = attempt == MAP_ATTEMPTS;
        let map_seed = match attempt {
            0 => seed,
            _ if on_floor => seed,
            _ => body_seed(seed, RETRY_SALT + attempt),
        };
        match place_with_maps(placer, room, request, others, map_seed, on_floor, progress)? {
            Ok(mut placed) => {
                placed.timing.total_ms = t0.elapsed().as_secs_f64() * 1e3;
                return Ok(Outcome::Placed(placed));
            }
            Err(reason) => {
                refusal.get_or_insert(reason);
            }
        }
    }
    let Some(mut reason) = refusal else {
        return Err(PlaceError::Input("no feature map was tried".into()));
    };
    match &mut reason {
        Refusal::FailedCheck { maps_tried, .. } => *maps_tried = MAP_ATTEMPTS,
    }
    Ok(Outcome::Unplaced { name: request.name.clone(), reason })
}

/// The starts on the part a sitter or lier is dropped on that [`refine_one`] settles with the
/// optimiser before choosing where it begins (the best by score, distinct places).
const ON_PART_STARTS: usize = 3;

/// Feature maps [`place_one`] tries, one after another, before it gives up on a body: when no
/// placement found with a map passes the check (a map can ask for contacts this scene only
/// affords with too deep a penetration), another map may fit.
pub const MAP_ATTEMPTS: usize = 3;

/// Mixed into the seed of a retry's map (so that it is no other body's [`body_seed`]).
const RETRY_SALT: usize = 0x5EED_0000;

/// [`place_one`] with the maps of one seed: the placement, or why none passed the check.
fn place_with_maps(
    placer: &Placer,
    room: &Affordances,
    request: &Request,
    others: &[Occupant],
    seed: u64,
    on_floor: bool,
    progress: &(dyn Fn(f32) -> bool + Sync),
) -> Result<Result<Box<Placed>, Refusal>, PlaceError> {
    let &Placer { ref world, body, model, settings } = placer;
    let t0 = Instant::now();
    let prep = prepare(world, body, model, &request.params, settings.maps, seed)?;
    let sample_ms = t0.elapsed().as_secs_f64() * 1e3;
    let obstacles: Vec<&dyn Obstacle> =
        others.iter().map(|o| &o.obstacle as &dyn Obstacle).collect();
    let mut best: Option<(usize, super::search::Found)> = None;
    let n_maps = prep.maps.len();
    let category = Category::of(&prep.posed);
    let shape = BodyShape::of(&prep.posed);
    let s = &settings.search;
    let support = if on_floor { Support::Floor } else { s.support };
    let anchored = anchored_starts(room, category, support, &shape, s.region, s.yaws);
    let judged =
        if s.support == super::search::Support::Floor { Category::Floor } else { category };
    let posed_joints = Joints::of(&prep.posed);
    for (k, map) in prep.maps.iter().enumerate() {
        let energy = Energy::new(world.sdf, &prep.level, prep.pivot, map, settings.weights)?
            .with_obstacles(obstacles.clone());
        // no surface suits the pose (a sitter in a room without seats): anywhere it fits
        let (starts, heights) = if anchored.0.is_empty() {
            grid_starts(&energy, world.scene, world.bvh, world.sdf, prep.lowest, s)?
        } else {
            anchored.clone()
        };
        let crowd = |r: &Rigid| crowding(prep.pivot + r.translation, others);
        let uses = |r: &Rigid| {
            let j = moved_joints(&posed_joints, r, prep.pivot);
            judge_lowest(room, judged, &j, prep.pivot.y + r.translation.y + prep.lowest).plausible
        };
        let ranking = Ranking { penalty: &crowd, plausible: &uses };
        let found = search_starts(&energy, world.scene, starts, heights, s, ranking, &|f| {
            progress(0.9 * (k as f32 + f) / n_maps as f32)
        })?;
        let ranked = |p: &super::search::Placement| {
            p.terms.total() + crowding(prep.pivot + p.rigid.translation, others)
        };
        let better = best
            .as_ref()
            .is_none_or(|(_, b)| ranked(&found.placements[0]) < ranked(&b.placements[0]));
        if better {
            best = Some((k, found));
        }
    }
    let (k, found) = best.ok_or_else(|| PlaceError::Input("no feature map sampled".into()))?;
    let search_ms = t0.elapsed().as_secs_f64() * 1e3 - sample_ms;
    let t1 = Instant::now();
    let energy = Energy::new(world.sdf, &prep.level, prep.pivot, &prep.maps[k], settings.weights)?
        .with_obstacles(obstacles.clone());
    let mut chosen = None;
    let mut implausible = None;
    let mut first_failure = None;
    for (i, p) in found.placements.iter().enumerate() {
        let (mut params, terms, mut vertices) = match &settings.pose {
            None => (p.rigid.apply_to_params(&request.params), p.terms, moved(&prep, &p.rigid)),
            Some(ps) => {
                let placed = p.rigid.apply_to_params(&request.params);
                let r = refine_pose(&energy, body, &placed, model.level_vertices(), ps)?;
                let v = body.pose(&r.params).map_err(|e| PlaceError::Input(e.to_string()))?;
                (r.params, r.terms, v.vertices)
            }
        };
        let mut rigid = p.rigid;
        let (c, map) = rested_check(world, body.faces(), &mut vertices, others, settings, |l| {
            params.transl.y += l;
            rigid.translation.y += l;
        });
        if c.passes(settings) {
            let joints = joints_of(body, &params)?;
            let verdict = judge(room, judged, &joints, &vertices);
            let plausible = verdict.plausible;
            let candidate = (i, rigid, params, terms, vertices, c, map, joints, verdict);
            if plausible {
                chosen = Some(candidate);
                break;
            }
            implausible.get_or_insert(candidate);
            continue;
        }
        if first_failure.is_none() {
            first_failure = Some((c, p.terms.total()));
        }
    }
    // nothing plausible passed the check: the best that passed it, with its verdict
    let chosen = chosen.or(implausible);
    // the other placements the artist may flip to: those after the chosen one that pass the
    // check too (the ones before it failed it)
    let alternatives = match &chosen {
        Some((i, ..)) => found.placements[i + 1..]
            .iter()
            .filter(|a| {
                let vertices = moved(&prep, &a.rigid);
                check(world, body.faces(), &vertices, others, settings.body_tolerance)
                    .0
                    .passes(settings)
            })
            .map(|a| (a.rigid.apply_to_params(&request.params), a.terms.total()))
            .collect(),
        None => Vec::new(),
    };
    let check_ms = t1.elapsed().as_secs_f64() * 1e3;
    let _ = progress(1.0);
    let Some((_, rigid, params, terms, vertices, c, map, joints, verdict)) = chosen else {
        let (c, e) = first_failure.unwrap_or_default();
        return Ok(Err(Refusal::FailedCheck {
            found: found.placements.len(),
            energy: e,
            check: c,
            min_non_collision: settings.min_non_collision,
            max_deep: settings.max_deep,
            maps_tried: 1,
        }));
    };
    let (contact_probability, _) = model.on_full_body(&prep.maps[k]);
    Ok(Ok(Box::new(Placed {
        name: request.name.clone(),
        params,
        rigid,
        map_seed: seed,
        pivot: prep.pivot,
        terms,
        check: c,
        touches: touches(&map),
        vertices,
        category,
        joints,
        verdict,
        observed: map,
        contact_probability,
        alternatives,
        candidates: found.candidates,
        evaluations: found.evaluations,
        timing: Timing {
            sample_ms,
            search_ms,
            check_ms,
            total_ms: t0.elapsed().as_secs_f64() * 1e3,
        },
    })))
}

/// The check of a placement after raising it out of the surfaces it rests on by up to
/// [`MAX_LIFT`](super::check::MAX_LIFT) ([`rest_lift`](super::check::rest_lift)), or by half
/// that, where that does not make the check worse nor lift it off anything it touches;
/// `lifted` gets the lift applied (to move the parameters with the vertices).
fn rested_check(
    world: &World,
    faces: &[[u32; 3]],
    vertices: &mut [Vec3],
    others: &[Occupant],
    settings: &PopulateSettings,
    lifted: impl FnOnce(f32),
) -> (Check, features::FeatureMap) {
    let (c, map) = check(world, faces, vertices, others, settings.body_tolerance);
    let Some(lift) = super::check::rest_lift(world, vertices, &map.distance) else {
        return (c, map);
    };
    // what it touches with a few vertices at least: a raise must not lift the feet off the
    // floor while it takes the buttocks out of the seat
    let touched = |m: &features::FeatureMap| -> Vec<String> {
        touches(m).into_iter().filter(|(_, n)| *n >= TOUCH_KEPT).map(|(c, _)| c).collect()
    };
    let before = touched(&map);
    for raise in [lift, 0.5 * lift] {
        let raised: Vec<Vec3> = vertices.iter().map(|v| *v + Vec3::Y * raise).collect();
        let (c2, map2) = check(world, faces, &raised, others, settings.body_tolerance);
        let after = touched(&map2);
        let better = c2.non_collision >= c.non_collision
            && c2.contact >= c.contact
            && c2.overlapping_vertices <= c.overlapping_vertices
            && (c2.supported || !c.supported)
            && before.iter().all(|t| after.contains(t));
        if better {
            vertices.copy_from_slice(&raised);
            lifted(raise);
            return (c2, map2);
        }
    }
    (c, map)
}

/// The vertices a class must have in contact to count as touched when a raise is judged.
const TOUCH_KEPT: usize = 20;

/// Places bodies one after another, each with the ones before as obstacles. `progress` gets
/// (body index, fraction of that body done) and returns `false` to cancel.
pub fn populate(
    placer: &Placer,
    requests: &[Request],
    progress: &(dyn Fn(usize, f32) -> bool + Sync),
) -> Result<Vec<Outcome>, PlaceError> {
    populate_with(placer, requests, Vec::new(), progress).map_err(|(e, _)| e)
}

/// [`populate`] into a scene that already holds `occupants` (people placed by hand); on an
/// error or a cancel it also returns the outcomes of the bodies handled until then, so that
/// a cancelled run keeps what it placed.
pub fn populate_with(
    placer: &Placer,
    requests: &[Request],
    mut occupants: Vec<Occupant>,
    progress: &(dyn Fn(usize, f32) -> bool + Sync),
) -> Result<Vec<Outcome>, (PlaceError, Vec<Outcome>)> {
    let mut out = Vec::with_capacity(requests.len());
    let room = Affordances::find(&placer.world);
    for (i, r) in requests.iter().enumerate() {
        if !progress(i, 0.0) {
            return Err((PlaceError::Cancelled, out));
        }
        let seed = body_seed(placer.settings.seed, i);
        let o = match place_one_in(placer, &room, r, &occupants, seed, &|f| progress(i, f)) {
            Ok(o) => o,
            Err(e) => return Err((e, out)),
        };
        if let Outcome::Placed(p) = &o {
            match Occupant::new(placer.body, &p.params) {
                Ok(occ) => occupants.push(occ),
                Err(e) => return Err((e, out)),
            }
        }
        out.push(o);
    }
    Ok(out)
}

/// Refines a rough placement (the body posed by `request.params`, already about where it
/// should be, within about 0.3 m and 30 degrees) without the scene-wide search: sample a map,
/// choose the start's height if `near.settle` asks ([`super::settle_start`]: a body put down by
/// hand), [`refine_near`] from there, check the result. The placement's motion is from the
/// request as given. `on_step` sees every accepted state (the editor draws them) and returns
/// `false` to cancel.
pub fn refine_one(
    placer: &Placer,
    request: &Request,
    others: &[Occupant],
    near: &NearSettings,
    on_step: &mut dyn FnMut(&Step) -> bool,
) -> Result<Placed, PlaceError> {
    let room = Affordances::find(&placer.world);
    refine_one_in(placer, &room, request, others, near, on_step)
}

/// [`refine_one`] in a room whose affordances are already found (see [`place_one_in`]).
pub fn refine_one_in(
    placer: &Placer,
    room: &Affordances,
    request: &Request,
    others: &[Occupant],
    near: &NearSettings,
    on_step: &mut dyn FnMut(&Step) -> bool,
) -> Result<Placed, PlaceError> {
    let &Placer { ref world, body, model, settings } = placer;
    let t0 = Instant::now();
    let prep = prepare(world, body, model, &request.params, 1, settings.seed)?;
    let sample_ms = t0.elapsed().as_secs_f64() * 1e3;
    let obstacles: Vec<&dyn Obstacle> =
        others.iter().map(|o| &o.obstacle as &dyn Obstacle).collect();
    let energy = Energy::new(world.sdf, &prep.level, prep.pivot, &prep.maps[0], settings.weights)?
        .with_obstacles(obstacles);
    let category = Category::of(&prep.posed);
    let (start, settled, lowest) = if near.settle {
        let (settled, n) = super::settle::settle_start(world, &energy, prep.lowest + prep.pivot.y);
        // dropped on a seat or a bed it can use, a sitter or a lier starts on its best place
        // there (within 0.6 m of where it was let go), not wherever it happened to land
        let on_part = match category {
            Category::Sit | Category::Lie => {
                let shape = BodyShape::of(&prep.posed);
                let p = prep.pivot + settled.translation;
                let disc = Some([p.x, p.z, 0.6]);
                let (starts, _) = anchored_starts(
                    room,
                    category,
                    settings.search.support,
                    &shape,
                    disc,
                    settings.search.yaws,
                );
                // the best few distinct starts by score, each settled by the optimiser: a
                // score before settling cannot tell a seat's set-back place from the one
                // further forward
                let mut scored: Vec<(f32, &super::search::Start)> = starts
                    .iter()
                    .map(|s| (energy.score_bounded(&s.rigid, f32::INFINITY), s))
                    .filter(|s| s.0.is_finite())
                    .collect();
                scored.sort_by(|a, b| a.0.total_cmp(&b.0));
                let mut spent = n + starts.len();
                super::search::distinct(scored, |s| s.1.rigid, ON_PART_STARTS)
                    .into_iter()
                    .map(|(_, s)| {
                        let rs =
                            super::optimise::RefineSettings { lowest: s.lowest, ..near.refine };
                        let r = super::optimise::refine(&energy, s.rigid, &rs, &mut |_| true);
                        spent += r.evaluations;
                        (r.terms.smooth() + energy.semantic(&r.rigid), s)
                    })
                    .collect::<Vec<_>>()
                    .into_iter()
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                    .map(|(_, s)| (s.rigid, spent, s.lowest))
            }
            Category::Floor | Category::Stand => None,
        };
        on_part.unwrap_or((settled, n, None))
    } else {
        (Rigid::IDENTITY, 0, None)
    };
    // a sitter on a seat stays on it, as in the search
    let lowest = match category {
        Category::Sit => lowest.or_else(|| {
            let shape = BodyShape::of(&prep.posed);
            super::anchors::seat_floor(room, &shape, prep.pivot + start.translation)
        }),
        _ => lowest,
    };
    let mut near = *near;
    near.refine.lowest = near.refine.lowest.or(lowest);
    let r = refine_near(&energy, start, &near, on_step);
    if r.cancelled {
        return Err(PlaceError::Cancelled);
    }
    let mut params = r.rigid.apply_to_params(&request.params);
    let mut terms = r.terms;
    terms.semantic = energy.semantic(&r.rigid);
    let mut vertices = moved(&prep, &r.rigid);
    if let Some(ps) = &settings.pose {
        let pr = refine_pose(&energy, body, &params, model.level_vertices(), ps)?;
        vertices = body.pose(&pr.params).map_err(|e| PlaceError::Input(e.to_string()))?.vertices;
        params = pr.params;
        terms = pr.terms;
    }
    let search_ms = t0.elapsed().as_secs_f64() * 1e3 - sample_ms;
    let t1 = Instant::now();
    let mut rigid = r.rigid;
    let (c, map) = rested_check(world, body.faces(), &mut vertices, others, settings, |l| {
        params.transl.y += l;
        rigid.translation.y += l;
    });
    let (contact_probability, _) = model.on_full_body(&prep.maps[0]);
    let joints = joints_of(body, &params)?;
    let judged = if settings.search.support == super::search::Support::Floor {
        Category::Floor
    } else {
        category
    };
    let verdict = judge(room, judged, &joints, &vertices);
    Ok(Placed {
        name: request.name.clone(),
        params,
        rigid,
        map_seed: settings.seed,
        pivot: prep.pivot,
        terms,
        check: c,
        touches: touches(&map),
        vertices,
        category,
        joints,
        verdict,
        observed: map,
        contact_probability,
        alternatives: Vec::new(),
        candidates: 1,
        evaluations: r.evaluations + settled,
        timing: Timing {
            sample_ms,
            search_ms,
            check_ms: t1.elapsed().as_secs_f64() * 1e3,
            total_ms: t0.elapsed().as_secs_f64() * 1e3,
        },
    })
}
