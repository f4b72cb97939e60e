//! Placing people in a scene, one after another (issue #5 "Population"): for each body, sample
//! a feature map for its pose, search the scene ([`super::search`]), refine, check the best
//! placements on the full-resolution body against the exact BVH distances and the bodies
//! already placed, and keep the first that passes; bodies placed become obstacles for the next.
//! [`refine_one`] refines a rough placement without the search (`posa place`, the editor's drag).

use super::PlaceError;
use super::energy::{Energy, EnergyWeights, Obstacle, Rigid, Terms};
use super::metrics::{contact, non_collision};
use super::obstacle::{BodyObstacle, CapsuleFit, FitSettings, MeshVolume};
use super::optimise::Step;
use super::pose_refine::{PoseSettings, refine_pose};
use super::search::{NearSettings, SearchSettings, refine_near, search};
use crate::body::{Body, BodyParams, PosedBody};
use crate::bvh::TriangleBvh;
use crate::features;
use crate::model::{PosaModel, SampledMap};
use crate::scene::Scene;
use crate::sdf::Sdf;
use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Instant;

impl Obstacle for BodyObstacle {
    fn bounds(&self) -> (Vec3, Vec3) {
        self.aabb()
    }

    fn inside(&self, p: Vec3) -> Option<(f32, Vec3)> {
        // a cap just above zero: at exactly zero the box test would answer "far" inside the box
        let (d, g) = self.signed_distance_capped(p, 1e-4);
        (d < 0.0).then_some((d, g))
    }
}

/// A person already in the scene: capsules for the energy (fast, smooth) and the closed mesh
/// for the final check (exact), so that two people never overlap. Cheap to clone (the mesh
/// parts are shared), so that a caller keeping occupants between placements (the editor)
/// hands out copies. The closed mesh's BVH is built the first time a body comes within its
/// box: most placements never need the volumes of people across the room.
#[derive(Clone)]
pub struct Occupant {
    /// The capsules the energy pushes against.
    pub obstacle: BodyObstacle,
    /// Its vertices, tested against the closed mesh of a body placed after it.
    pub vertices: Arc<Vec<Vec3>>,
    faces: Arc<Vec<[u32; 3]>>,
    /// The box of `vertices`.
    bounds: (Vec3, Vec3),
    volume: Arc<std::sync::OnceLock<MeshVolume>>,
}

impl Occupant {
    /// The occupant a body posed with `params` makes.
    pub fn new(body: &dyn Body, params: &BodyParams) -> Result<Self, PlaceError> {
        Self::with_fit(body, params, &Self::fit(body, &params.betas)?)
    }

    /// The capsule fit of `body` with shape `betas`, the part of [`Occupant::new`] that
    /// depends on the shape only (a T-pose and a pass over its vertices, about half the
    /// cost): a caller making many occupants of one shape (the editor, as bodies move) keeps
    /// it and calls [`Occupant::with_fit`].
    pub fn fit(body: &dyn Body, betas: &[f32]) -> Result<CapsuleFit, PlaceError> {
        CapsuleFit::new(body, betas, &FitSettings::default())
            .map_err(|e| PlaceError::Input(e.to_string()))
    }

    /// The occupant a body posed with `params` makes, with `fit` made by [`Occupant::fit`]
    /// for `params.betas`.
    pub fn with_fit(
        body: &dyn Body,
        params: &BodyParams,
        fit: &CapsuleFit,
    ) -> Result<Self, PlaceError> {
        let posed = body.pose(params).map_err(|e| PlaceError::Input(e.to_string()))?;
        let obstacle = fit.obstacle(&posed).map_err(|e| PlaceError::Input(e.to_string()))?;
        let bounds = finite_bounds(&posed.vertices);
        Ok(Self {
            obstacle,
            vertices: Arc::new(posed.vertices),
            faces: Arc::new(body.faces().to_vec()),
            bounds,
            volume: Arc::default(),
        })
    }

    /// The closed mesh (built on first use, shared by clones).
    pub fn volume(&self) -> &MeshVolume {
        self.volume.get_or_init(|| MeshVolume::new(&self.vertices, &self.faces))
    }

    /// How many of `vertices` are inside this person's mesh deeper than `tolerance`
    /// ([`MeshVolume::penetrating_vertices`]); none when their box misses this person's, and
    /// then the mesh is not built.
    pub fn penetrating_vertices(&self, vertices: &[Vec3], tolerance: f32) -> usize {
        self.penetrating_within(vertices, finite_bounds(vertices), tolerance)
    }

    /// [`Occupant::penetrating_vertices`] with the box of `vertices` already known.
    fn penetrating_within(
        &self,
        vertices: &[Vec3],
        (vlo, vhi): (Vec3, Vec3),
        tolerance: f32,
    ) -> usize {
        let (lo, hi) = self.bounds;
        if vlo.cmpgt(hi).any() || vhi.cmplt(lo).any() {
            return 0;
        }
        self.volume().penetrating_vertices(vertices, tolerance)
    }
}

/// The box of the finite points among `points` (inverted, empty, when there are none).
fn finite_bounds(points: &[Vec3]) -> (Vec3, Vec3) {
    points
        .iter()
        .filter(|v| v.is_finite())
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(l, h), v| (l.min(*v), h.max(*v)))
}

/// The scene with the fields placement reads.
#[derive(Clone, Copy)]
pub struct World<'a> {
    /// The scene.
    pub scene: &'a Scene,
    /// Its BVH (exact distances for the final check, ray casts for support surfaces).
    pub bvh: &'a TriangleBvh,
    /// Its signed distance field (the energy).
    pub sdf: &'a Sdf,
}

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

/// The full-resolution check of a placement.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Check {
    /// Non-collision score of the full body against the exact distances.
    pub non_collision: f32,
    /// Contact score (1 if any vertex touches).
    pub contact: f32,
    /// Full-body vertices inside other people's closed meshes (deeper than the tolerance).
    pub overlapping_vertices: usize,
    /// The share of full-body vertices deeper than [`DEEP`] inside the scene: a body sunk into
    /// a cushion has almost none, one through a wall has many.
    pub deep: f32,
    /// Whether the body rests on something: a vertex in the lowest [`SUPPORT_SHARE`] of the
    /// body's height is in contact with an upward-facing surface (the field's gradient within
    /// 45 degrees of +Y): feet on the floor, buttocks on a seat with the feet hanging, a back on
    /// a bed. A body held up by a hand against a cabinet's side is not.
    #[serde(default = "yes")]
    pub supported: bool,
}

fn yes() -> bool {
    true
}

/// The share of a body's height, from its lowest point, whose contacts can hold it up
/// ([`Check::supported`]).
pub const SUPPORT_SHARE: f32 = 1.0 / 3.0;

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

/// The depth (metres) below which a vertex counts as deep inside the scene.
pub const DEEP: f32 = 0.02;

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
        reason: String,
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

/// The full body moved by a motion about the prepared pivot.
fn moved(prep: &Prepared, rigid: &Rigid) -> Vec<Vec3> {
    prep.posed.vertices.iter().map(|v| rigid.apply(*v - prep.pivot, prep.pivot)).collect()
}

/// Checks a placement on the full body: exact distances and the bodies already placed.
fn check(
    world: &World,
    faces: &[[u32; 3]],
    vertices: &[Vec3],
    others: &[Occupant],
    tolerance: f32,
) -> (Check, features::FeatureMap) {
    let map = features::exact(vertices, world.scene, world.bvh, world.sdf);
    // both ways: a hand in someone's torso puts the hand's vertices inside the torso, not the
    // torso's inside the hand
    let (lo, hi) = finite_bounds(vertices);
    let mut overlapping =
        others.iter().map(|o| o.penetrating_within(vertices, (lo, hi), tolerance)).sum::<usize>();
    let near: Vec<&Occupant> =
        others.iter().filter(|o| o.obstacle.may_touch(lo, hi, 0.0)).collect();
    if !near.is_empty() {
        let own = MeshVolume::new(vertices, faces);
        overlapping +=
            near.iter().map(|o| own.penetrating_vertices(&o.vertices, tolerance)).sum::<usize>();
    }
    let c = Check {
        non_collision: non_collision(&map.distance),
        contact: contact(&map.distance),
        overlapping_vertices: overlapping,
        deep: map.distance.iter().filter(|d| **d < -DEEP).count() as f32
            / map.distance.len().max(1) as f32,
        supported: {
            let bottom = lo.y + SUPPORT_SHARE * (hi.y - lo.y);
            let low: Vec<Vec3> = vertices
                .iter()
                .zip(&map.distance)
                .filter(|(v, d)| v.y <= bottom && d.abs() < features::CONTACT_DISTANCE)
                .map(|(v, _)| *v)
                .collect();
            let cos45 = std::f32::consts::FRAC_1_SQRT_2;
            world.sdf.values_and_gradients(&low).iter().any(|(_, g)| g.y > cos45 * g.length())
        },
    };
    (c, map)
}

fn touches(map: &features::FeatureMap) -> Vec<(String, usize)> {
    features::class_counts(map.class.iter().copied())
}

/// The seed of the first feature map tried for the `index`-th body of a population run with
/// `seed` (SplitMix64's mixer). The map a placement ended with is [`Placed::map_seed`] (another
/// one where the first map's placements all failed the check), which a caller keeps (the
/// editor does).
pub fn body_seed(seed: u64, index: usize) -> u64 {
    let mut z = seed.wrapping_add((index as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Places one body in a scene with `others` (bodies already placed) as obstacles.
/// `progress` gets the fraction done and returns `false` to cancel.
#[allow(clippy::too_many_arguments)]
pub fn place_one(
    world: &World,
    body: &dyn Body,
    model: &PosaModel,
    request: &Request,
    others: &[Occupant],
    settings: &PopulateSettings,
    seed: u64,
    progress: &(dyn Fn(f32) -> bool + Sync),
) -> Result<Outcome, PlaceError> {
    let t0 = Instant::now();
    let mut refusal = None;
    for attempt in 0..MAP_ATTEMPTS {
        let map_seed = if attempt == 0 { seed } else { body_seed(seed, RETRY_SALT + attempt) };
        match place_with_maps(world, body, model, request, others, settings, map_seed, progress)? {
            Ok(mut placed) => {
                placed.timing.total_ms = t0.elapsed().as_secs_f64() * 1e3;
                return Ok(Outcome::Placed(placed));
            }
            Err(reason) => {
                refusal.get_or_insert(reason);
            }
        }
    }
    let reason = refusal.unwrap_or_default();
    Ok(Outcome::Unplaced {
        name: request.name.clone(),
        reason: format!(
            "{reason} (tried with {MAP_ATTEMPTS} feature maps; the figures are the first's)"
        ),
    })
}

/// Feature maps [`place_one`] tries, one after another, before it gives up on a body: when no
/// placement found with a map passes the check (a map can ask for contacts this scene only
/// affords with too deep a penetration), another map may fit.
pub const MAP_ATTEMPTS: usize = 3;

/// Mixed into the seed of a retry's map (so that it is no other body's [`body_seed`]).
const RETRY_SALT: usize = 0x5EED_0000;

/// [`place_one`] with the maps of one seed: the placement, or why none passed the check.
#[allow(clippy::too_many_arguments)]
fn place_with_maps(
    world: &World,
    body: &dyn Body,
    model: &PosaModel,
    request: &Request,
    others: &[Occupant],
    settings: &PopulateSettings,
    seed: u64,
    progress: &(dyn Fn(f32) -> bool + Sync),
) -> Result<Result<Box<Placed>, String>, PlaceError> {
    let t0 = Instant::now();
    let prep = prepare(world, body, model, &request.params, settings.maps, seed)?;
    let sample_ms = t0.elapsed().as_secs_f64() * 1e3;
    let obstacles: Vec<&dyn Obstacle> =
        others.iter().map(|o| &o.obstacle as &dyn Obstacle).collect();
    let mut best: Option<(usize, super::search::Found)> = None;
    let n_maps = prep.maps.len();
    for (k, map) in prep.maps.iter().enumerate() {
        let energy = Energy::new(world.sdf, &prep.level, prep.pivot, map, settings.weights)?
            .with_obstacles(obstacles.clone());
        let found = search(
            &energy,
            world.scene,
            world.bvh,
            world.sdf,
            prep.lowest,
            &settings.search,
            &|f| progress(0.9 * (k as f32 + f) / n_maps as f32),
        )?;
        let better = best
            .as_ref()
            .is_none_or(|(_, b)| found.placements[0].terms.total() < b.placements[0].terms.total());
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
    let mut first_failure = None;
    for (i, p) in found.placements.iter().enumerate() {
        let (params, terms, vertices) = match &settings.pose {
            None => (p.rigid.apply_to_params(&request.params), p.terms, moved(&prep, &p.rigid)),
            Some(ps) => {
                let placed = p.rigid.apply_to_params(&request.params);
                let r = refine_pose(&energy, body, &placed, model.level_vertices(), ps)?;
                let v = body.pose(&r.params).map_err(|e| PlaceError::Input(e.to_string()))?;
                (r.params, r.terms, v.vertices)
            }
        };
        let (c, map) = check(world, body.faces(), &vertices, others, settings.body_tolerance);
        if c.passes(settings) {
            chosen = Some((i, params, terms, vertices, c, map));
            break;
        }
        if first_failure.is_none() {
            first_failure = Some((c, p.terms.total()));
        }
    }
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
    let Some((i, params, terms, vertices, c, map)) = chosen else {
        let (c, e) = first_failure.unwrap_or_default();
        return Ok(Err(format!(
            "no placement passed the check: the best of {} found (energy {e:.4}) {}, leaves \
                 {:.1}% of the body free of the scene (at least {:.1}% needed), has {:.1}% deeper \
                 than {} cm inside it (at most {:.1}%) and {} vertices inside other people",
            found.placements.len(),
            match (c.contact > 0.0, c.supported) {
                (false, _) => "touches nothing",
                (true, false) => "does not rest on anything",
                (true, true) => "rests on the scene",
            },
            100.0 * c.non_collision,
            100.0 * settings.min_non_collision,
            100.0 * c.deep,
            DEEP * 100.0,
            100.0 * settings.max_deep,
            c.overlapping_vertices
        )));
    };
    let p = found.placements[i];
    let (contact_probability, _) = model.on_full_body(&prep.maps[k]);
    Ok(Ok(Box::new(Placed {
        name: request.name.clone(),
        params,
        rigid: p.rigid,
        map_seed: seed,
        pivot: prep.pivot,
        terms,
        check: c,
        touches: touches(&map),
        vertices,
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

/// Places bodies one after another, each with the ones before as obstacles. `progress` gets
/// (body index, fraction of that body done) and returns `false` to cancel.
pub fn populate(
    world: &World,
    body: &dyn Body,
    model: &PosaModel,
    requests: &[Request],
    settings: &PopulateSettings,
    progress: &(dyn Fn(usize, f32) -> bool + Sync),
) -> Result<Vec<Outcome>, PlaceError> {
    populate_with(world, body, model, requests, Vec::new(), settings, progress).map_err(|(e, _)| e)
}

/// [`populate`] into a scene that already holds `occupants` (people placed by hand); on an
/// error or a cancel it also returns the outcomes of the bodies handled until then, so that
/// a cancelled run keeps what it placed.
pub fn populate_with(
    world: &World,
    body: &dyn Body,
    model: &PosaModel,
    requests: &[Request],
    mut occupants: Vec<Occupant>,
    settings: &PopulateSettings,
    progress: &(dyn Fn(usize, f32) -> bool + Sync),
) -> Result<Vec<Outcome>, (PlaceError, Vec<Outcome>)> {
    let mut out = Vec::with_capacity(requests.len());
    for (i, r) in requests.iter().enumerate() {
        if !progress(i, 0.0) {
            return Err((PlaceError::Cancelled, out));
        }
        let o = match place_one(
            world,
            body,
            model,
            r,
            &occupants,
            settings,
            body_seed(settings.seed, i),
            &|f| progress(i, f),
        ) {
            Ok(o) => o,
            Err(e) => return Err((e, out)),
        };
        if let Outcome::Placed(p) = &o {
            match Occupant::new(body, &p.params) {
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
#[allow(clippy::too_many_arguments)]
pub fn refine_one(
    world: &World,
    body: &dyn Body,
    model: &PosaModel,
    request: &Request,
    others: &[Occupant],
    settings: &PopulateSettings,
    near: &NearSettings,
    on_step: &mut dyn FnMut(&Step) -> bool,
) -> Result<Placed, PlaceError> {
    let t0 = Instant::now();
    let prep = prepare(world, body, model, &request.params, 1, settings.seed)?;
    let sample_ms = t0.elapsed().as_secs_f64() * 1e3;
    let obstacles: Vec<&dyn Obstacle> =
        others.iter().map(|o| &o.obstacle as &dyn Obstacle).collect();
    let energy = Energy::new(world.sdf, &prep.level, prep.pivot, &prep.maps[0], settings.weights)?
        .with_obstacles(obstacles);
    let (start, settled) = if near.settle {
        super::settle::settle_start(world, &energy, prep.lowest + prep.pivot.y)
    } else {
        (Rigid::IDENTITY, 0)
    };
    let r = refine_near(&energy, start, near, on_step);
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
    let (c, map) = check(world, body.faces(), &vertices, others, settings.body_tolerance);
    let (contact_probability, _) = model.on_full_body(&prep.maps[0]);
    Ok(Placed {
        name: request.name.clone(),
        params,
        rigid: r.rigid,
        map_seed: settings.seed,
        pivot: prep.pivot,
        terms,
        check: c,
        touches: touches(&map),
        vertices,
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
