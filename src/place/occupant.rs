//! People already in the scene, as placement sees them: capsules for the energy and the closed
//! mesh for the final check.

use super::PlaceError;
use super::energy::Obstacle;
use super::obstacle::{BodyObstacle, CapsuleFit, FitSettings, MeshVolume};
use crate::body::{Body, BodyParams};
use glam::Vec3;
use std::sync::Arc;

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
    /// Its pelvis joint (world metres): where it is, for spreading a population.
    pub pelvis: Vec3,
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
            pelvis: posed.body_joints.first().copied().unwrap_or(Vec3::ZERO),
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
    pub(crate) fn penetrating_within(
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
pub(crate) fn finite_bounds(points: &[Vec3]) -> (Vec3, Vec3) {
    points
        .iter()
        .filter(|v| v.is_finite())
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(l, h), v| (l.min(*v), h.max(*v)))
}
