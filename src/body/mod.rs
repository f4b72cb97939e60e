//! Skinned bodies with a fixed topology behind one posing API.
//!
//! Two models implement [`Body`]: the free default body ([`DefaultBody`], MakeHuman CC0 data via
//! anny, shipped in `assets/body/`) and SMPL-X ([`SmplxBody`], loaded from a `.npz` the user owns).
//! Both are posed by the same [`BodyParams`]: per-joint axis-angle rotations named by the 22
//! SMPL-X body joints, a global orientation about the pelvis and a translation, in the world frame
//! (see [`crate::frame`]). A zero pose is SMPL-X's T-pose on both: the default body's A-pose rest
//! is corrected at load (see [`default_body`]).

pub mod convert;
pub mod default_body;
pub mod params_file;
pub mod rig;
pub mod smplx;

pub use default_body::DefaultBody;
pub use smplx::SmplxBody;

use crate::npz::NpzError;
use glam::{Affine3A, Vec3};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

/// The 22 SMPL-X body joints, in SMPL-X order; poses name their joints from this list.
pub const SMPLX_BODY_JOINTS: [&str; 22] = [
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
];

/// The parent of each SMPL-X body joint (-1 for the pelvis).
pub const SMPLX_BODY_PARENTS: [i32; 22] =
    [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19];

/// The number of rotated body joints in a pose (the 22 less the pelvis, whose rotation is the
/// global orientation).
pub const BODY_POSE_JOINTS: usize = 21;

/// The index of a SMPL-X body joint by name.
pub fn smplx_joint_index(name: &str) -> Option<usize> {
    SMPLX_BODY_JOINTS.iter().position(|n| *n == name)
}

/// An error loading or posing a body.
#[derive(Debug, thiserror::Error)]
pub enum BodyError {
    /// An array of a `.npz` file is missing or unusable.
    #[error(transparent)]
    Npz(#[from] NpzError),
    /// A side file (the JSON that names the joints) is missing or wrong.
    #[error("{path}: {problem}")]
    Meta {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// The parameters cannot pose this body.
    #[error("body parameters: {0}")]
    Params(String),
}

/// Everything that poses a body, in the world frame, metres and radians.
///
/// `betas` are shape coefficients in standard deviations (SMPL-X's are; the default body's PCA
/// coefficients are divided by their standard deviation), so `N(0, 1)` draws plausible people
/// for either model. Fields a model does not have (the default body has no expression, jaw, eyes
/// or finger mapping) are ignored by it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct BodyParams {
    /// Shape coefficients (standard deviations); missing ones are zero.
    pub betas: Vec<f32>,
    /// Facial expression coefficients (SMPL-X only).
    pub expression: Vec<f32>,
    /// Rotation of the whole body about the pelvis joint, axis-angle.
    pub global_orient: Vec3,
    /// Translation added after the global orientation.
    pub transl: Vec3,
    /// Axis-angle rotations of the SMPL-X body joints 1..=21 (left_hip .. right_wrist), each
    /// relative to its parent.
    pub body_pose: [Vec3; BODY_POSE_JOINTS],
    /// Jaw rotation (SMPL-X only).
    pub jaw_pose: Vec3,
    /// Left eye rotation (SMPL-X only).
    pub leye_pose: Vec3,
    /// Right eye rotation (SMPL-X only).
    pub reye_pose: Vec3,
    /// The 15 left-hand joints, axis-angle (SMPL-X only; see [`SmplxBody::hand_pose_from_pca`]).
    pub left_hand_pose: Vec<Vec3>,
    /// The 15 right-hand joints, axis-angle (SMPL-X only).
    pub right_hand_pose: Vec<Vec3>,
}

impl Default for BodyParams {
    fn default() -> Self {
        Self {
            betas: Vec::new(),
            expression: Vec::new(),
            global_orient: Vec3::ZERO,
            transl: Vec3::ZERO,
            body_pose: [Vec3::ZERO; BODY_POSE_JOINTS],
            jaw_pose: Vec3::ZERO,
            leye_pose: Vec3::ZERO,
            reye_pose: Vec3::ZERO,
            left_hand_pose: Vec::new(),
            right_hand_pose: Vec::new(),
        }
    }
}

impl BodyParams {
    /// The rotation of SMPL-X body joint `j` (0 = pelvis = global orientation).
    pub fn joint_rotation(&self, j: usize) -> Vec3 {
        if j == 0 { self.global_orient } else { self.body_pose[j - 1] }
    }

    /// Sets the rotation of SMPL-X body joint `j` (0 = pelvis = global orientation).
    pub fn set_joint_rotation(&mut self, j: usize, r: Vec3) {
        if j == 0 {
            self.global_orient = r;
        } else {
            self.body_pose[j - 1] = r;
        }
    }

    /// Checks that every number is finite and that no list is longer than the model allows.
    pub fn validate(&self, max_betas: usize, max_expression: usize) -> Result<(), BodyError> {
        let bad = |what: &str| Err(BodyError::Params(format!("{what} is not finite")));
        if let Some(i) = self.betas.iter().position(|b| !b.is_finite()) {
            return bad(&format!("betas[{i}]"));
        }
        if let Some(i) = self.expression.iter().position(|b| !b.is_finite()) {
            return bad(&format!("expression[{i}]"));
        }
        for (name, v) in [
            ("global_orient", self.global_orient),
            ("transl", self.transl),
            ("jaw_pose", self.jaw_pose),
            ("leye_pose", self.leye_pose),
            ("reye_pose", self.reye_pose),
        ] {
            if !v.is_finite() {
                return bad(name);
            }
        }
        for (j, r) in self.body_pose.iter().enumerate() {
            if !r.is_finite() {
                return bad(&format!("the rotation of {}", SMPLX_BODY_JOINTS[j + 1]));
            }
        }
        for (side, hand) in [("left", &self.left_hand_pose), ("right", &self.right_hand_pose)] {
            if hand.len() > 15 {
                return Err(BodyError::Params(format!(
                    "{side}_hand_pose has {} joints, a hand has 15",
                    hand.len()
                )));
            }
            if hand.iter().any(|r| !r.is_finite()) {
                return bad(&format!("{side}_hand_pose"));
            }
        }
        if self.betas.len() > max_betas {
            return Err(BodyError::Params(format!(
                "{} shape coefficients given, this body has {max_betas}",
                self.betas.len()
            )));
        }
        if self.expression.len() > max_expression {
            return Err(BodyError::Params(format!(
                "{} expression coefficients given, this body has {max_expression}",
                self.expression.len()
            )));
        }
        Ok(())
    }
}

/// A posed body: vertices and joints in the world frame, plus reusable scratch space so that
/// posing the same body again allocates nothing.
#[derive(Debug, Clone, Default)]
pub struct PosedBody {
    /// Posed vertex positions (metres, world frame).
    pub vertices: Vec<Vec3>,
    /// Posed positions of every joint of the model's own rig.
    pub joints: Vec<Vec3>,
    /// Posed positions of the 22 SMPL-X body joints (on the default body, mapped onto its rig).
    pub body_joints: Vec<Vec3>,
    /// The skinning transform of every rig joint (rest pose to posed).
    pub transforms: Vec<Affine3A>,
    pub(crate) cache: ShapeCache,
}

/// The shaped rest body of the last shape posed, kept with the posed body.
#[derive(Debug, Clone, Default)]
pub(crate) struct ShapeCache {
    pub model: u64,
    pub key: Vec<f32>,
    pub vertices: Vec<Vec3>,
    pub joints: Vec<Vec3>,
    /// Model-specific derived data of the shaped rest pose (the default body's T-pose
    /// correction, one rotation per joint).
    pub corrections: Vec<glam::Mat3>,
    pub valid: bool,
}

impl ShapeCache {
    /// Whether the cache holds this model's body for this shape.
    pub fn holds(&self, model: u64, key: &[f32]) -> bool {
        self.valid && self.model == model && self.key == key
    }
}

static NEXT_MODEL_ID: AtomicU64 = AtomicU64::new(1);

/// A process-unique id for a loaded model, so that shape caches never mix two models.
pub(crate) fn next_model_id() -> u64 {
    NEXT_MODEL_ID.fetch_add(1, Ordering::Relaxed)
}

/// A skinned body with fixed topology.
pub trait Body: Send + Sync {
    /// A short name for messages and exports ("default", "smplx-neutral").
    fn name(&self) -> &str;
    /// The rest-pose template (zero shape), world frame.
    fn template(&self) -> &[Vec3];
    /// The triangles, as indices into the vertices.
    fn faces(&self) -> &[[u32; 3]];
    /// The names of the model's own rig joints.
    fn joint_names(&self) -> &[String];
    /// The parent of each rig joint (-1 for the root).
    fn joint_parents(&self) -> &[i32];
    /// How many shape coefficients the model takes.
    fn shape_count(&self) -> usize;
    /// How many expression coefficients the model takes (0 for the default body).
    fn expression_count(&self) -> usize {
        0
    }
    /// The linear blend skinning table that moves the rest vertices, where the model has one
    /// (a skinned export needs it).
    fn skinning(&self) -> Option<&rig::Skin> {
        None
    }
    /// Poses the body into `out`, reusing its buffers.
    fn pose_into(&self, params: &BodyParams, out: &mut PosedBody) -> Result<(), BodyError>;

    /// Poses the body into a new [`PosedBody`].
    fn pose(&self, params: &BodyParams) -> Result<PosedBody, BodyError> {
        let mut out = PosedBody::default();
        self.pose_into(params, &mut out)?;
        Ok(out)
    }
    /// The number of vertices.
    fn vertex_count(&self) -> usize {
        self.template().len()
    }
}

/// Blend-shape directions stored vertex-major (`dirs[v * count + k]`), so that blending reads
/// memory once, front to back, and keeps each output vertex in registers: about twice as fast as one
/// pass per component over component-major arrays (measured by `benches/posing.rs`).
#[derive(Debug, Clone, Default)]
pub(crate) struct ShapeBasis {
    count: usize,
    dirs: Vec<Vec3>,
}

impl ShapeBasis {
    /// Builds the basis from component-major directions (`components[k][v]`).
    pub fn from_components(components: &[Vec<Vec3>], vertices: usize) -> Self {
        let count = components.len();
        let mut dirs = vec![Vec3::ZERO; vertices * count];
        for (k, comp) in components.iter().enumerate() {
            for (v, d) in comp.iter().enumerate() {
                dirs[v * count + k] = *d;
            }
        }
        Self { count, dirs }
    }

    /// `out = base + Σ_k coeffs[k] dirs[k]` (missing coefficients are zero).
    pub fn blend(&self, base: &[Vec3], coeffs: &[f32], out: &mut Vec<Vec3>) {
        out.clear();
        let used = coeffs.len().min(self.count);
        if used == 0 || coeffs[..used].iter().all(|c| *c == 0.0) {
            out.extend_from_slice(base);
            return;
        }
        let c = &coeffs[..used];
        out.extend(base.iter().zip(self.dirs.chunks_exact(self.count)).map(|(b, d)| {
            let mut acc = *b;
            for (dk, ck) in d[..used].iter().zip(c) {
                acc += *dk * *ck;
            }
            acc
        }));
    }
}

/// Poses a body standing on a level surface: turns it by `yaw` about +Y (after its own global
/// orientation), then translates it so that its pelvis is above `at.x, at.z` and its lowest
/// vertex at height `at.y`. Returns the parameters that reproduce it and the posed body (posed
/// once; the translation is applied to the result).
pub fn place_on_ground(
    body: &dyn Body,
    params: &BodyParams,
    at: Vec3,
    yaw: f32,
) -> Result<(BodyParams, PosedBody), BodyError> {
    if !(at.is_finite() && yaw.is_finite()) {
        return Err(BodyError::Params(format!("placement {at} yaw {yaw} is not finite")));
    }
    let mut params = params.clone();
    params.global_orient = (glam::Quat::from_rotation_y(yaw)
        * glam::Quat::from_scaled_axis(params.global_orient))
    .to_scaled_axis();
    let mut posed = body.pose(&params)?;
    let lowest = posed.vertices.iter().map(|v| v.y).fold(f32::MAX, f32::min);
    let pelvis = posed.body_joints[0];
    let shift = Vec3::new(at.x - pelvis.x, at.y - lowest, at.z - pelvis.z);
    for v in posed.vertices.iter_mut().chain(&mut posed.joints).chain(&mut posed.body_joints) {
        *v += shift;
    }
    for t in &mut posed.transforms {
        t.translation += glam::Vec3A::from(shift);
    }
    params.transl += shift;
    Ok((params, posed))
}

/// The model's canonical frame for a posed body (REFERENCE.md §1): the rigid transform that
/// moves the pelvis joint to the origin and removes the rotation about the gravity axis (yaw),
/// keeping the tilt, so that standing and lying stay different. The yaw is the twist about +Y of
/// the global orientation (swing-twist decomposition), which is defined for lying bodies too.
pub fn canonical_frame(global_orient: Vec3, pelvis: Vec3) -> Affine3A {
    let yaw = yaw_of(global_orient);
    Affine3A::from_rotation_y(-yaw) * Affine3A::from_translation(-pelvis)
}

/// The rotation about +Y (radians) in a global orientation (the twist of its swing-twist
/// decomposition about +Y); 0 where the rotation is a half turn about a level axis.
pub fn yaw_of(global_orient: Vec3) -> f32 {
    let q = glam::Quat::from_scaled_axis(global_orient);
    if q.w.abs() < 1e-6 && q.y.abs() < 1e-6 {
        return 0.0;
    }
    2.0 * q.y.atan2(q.w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    #[test]
    fn the_canonical_frame_removes_yaw_and_keeps_tilt() {
        for (yaw, tilt) in [(0.7f32, -1.4f32), (-2.9, 0.3), (0.0, 1.5), (3.0, -1.57)] {
            let q = Quat::from_rotation_y(yaw) * Quat::from_rotation_x(tilt);
            assert!((yaw_of(q.to_scaled_axis()) - yaw).abs() < 1e-4, "{yaw} {tilt}");
            let pelvis = Vec3::new(1.0, 0.9, -2.0);
            let f = canonical_frame(q.to_scaled_axis(), pelvis);
            assert!(f.transform_point3(pelvis).length() < 1e-5);
            // the body's own forward axis, after canonicalisation, has no sideways (x) part
            let fwd = f.transform_vector3(q * Vec3::Z);
            assert!(fwd.x.abs() < 1e-4, "{fwd}");
            let expected = Quat::from_rotation_x(tilt) * Vec3::Z;
            assert!((fwd - expected).length() < 1e-4, "{fwd} {expected}");
        }
    }
}
