//! A placed body as a skinned mesh: the skeleton the glTF file carries (a node per rig joint,
//! the placed pose as their rotations), the inverse bind matrices and the skin weights, so that
//! Blender and other tools import a rigged person that can be posed again.
//!
//! The rig's rest frames are world-aligned (see [`crate::body::rig`]): joint `j`'s skinning
//! transform is `A_j = A_parent ∘ (x ↦ R_j (x - p_j) + p_j)`. A glTF joint node with the local
//! translation `p_j - p_parent` (the root: its posed position), the rotation `R_j` and the inverse
//! bind matrix `T(-p_j)` then has `world_j · IBM_j = A_j` exactly, and each bind vertex is the
//! posed vertex brought back through its blended transform, so that skinning the file reproduces
//! the placed body, pose-dependent corrections included.

use crate::body::{Body, BodyParams};
use glam::{Mat3, Quat, Vec3};

/// The most joints glTF lets one `JOINTS_n`/`WEIGHTS_n` pair name per vertex.
pub const INFLUENCES_PER_SET: usize = 4;

/// A blended skinning matrix whose determinant is below this cannot be inverted reliably.
const MIN_DETERMINANT: f32 = 1e-6;

/// One body's skeleton and skin, ready to be written with its mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct BodySkin {
    /// The rig joints' names (the joint nodes' names).
    pub joint_names: Vec<String>,
    /// Each joint's parent (-1 for a root); parents come before their children.
    pub parents: Vec<i32>,
    /// Each joint's rest (bind) position, world frame, metres.
    pub rest_joints: Vec<Vec3>,
    /// Each root joint's posed position, world frame (unused for the others).
    pub posed_joints: Vec<Vec3>,
    /// Each joint's rotation relative to its parent: the placed pose.
    pub rotations: Vec<Quat>,
    /// The mesh's vertices in the bind pose: skinned, they give the placed body.
    pub bind_positions: Vec<Vec3>,
    /// Each vertex's influences, `(joint, weight)`, the weights summing to one.
    pub influences: Vec<Vec<(u16, f32)>>,
}

/// Why a body cannot be exported skinned.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SkinError {
    /// The body model carries no skinning table.
    #[error("the body model `{0}` has no skinning table to export")]
    NoSkin(String),
    /// Posing failed.
    #[error("posing the body: {0}")]
    Pose(String),
    /// The model's data do not fit together.
    #[error("the body model `{model}`: {problem}")]
    Inconsistent {
        /// The model.
        model: String,
        /// What does not fit.
        problem: String,
    },
    /// A vertex's blended transform is singular, so its bind position is undefined.
    #[error("vertex {0}: its blended skinning transform is singular")]
    Singular(usize),
}

impl BodySkin {
    /// The skeleton and skin of `body` posed by `params`.
    pub fn of(body: &dyn Body, params: &BodyParams) -> Result<Self, SkinError> {
        let model = body.name().to_string();
        let skin = body.skinning().ok_or_else(|| SkinError::NoSkin(model.clone()))?;
        let posed = body.pose(params).map_err(|e| SkinError::Pose(e.to_string()))?;
        let parents = body.joint_parents().to_vec();
        let n = parents.len();
        let inconsistent =
            |problem: String| SkinError::Inconsistent { model: model.clone(), problem };
        if posed.transforms.len() != n || posed.joints.len() != n || body.joint_names().len() != n {
            return Err(inconsistent(format!(
                "{n} parents, {} joint names, {} transforms, {} joints",
                body.joint_names().len(),
                posed.transforms.len(),
                posed.joints.len()
            )));
        }
        if skin.vertex_count() != posed.vertices.len() {
            return Err(inconsistent(format!(
                "the skin covers {} vertices, the mesh has {}",
                skin.vertex_count(),
                posed.vertices.len()
            )));
        }
        if let Some(j) = parents.iter().enumerate().position(|(j, &p)| p >= j as i32) {
            return Err(inconsistent(format!("joint {j} comes before its parent")));
        }
        if let Some(&j) = skin.joints.iter().find(|&&j| j as usize >= n) {
            return Err(inconsistent(format!("the skin names joint {j} of {n}")));
        }
        let a = &posed.transforms;
        // A_j fixes its own pivot up to the parent's motion: A_j(p_j) = A_parent(p_j) = J_j
        let rest_joints: Vec<Vec3> =
            (0..n).map(|j| a[j].inverse().transform_point3(posed.joints[j])).collect();
        let rotations: Vec<Quat> = (0..n)
            .map(|j| {
                let local = match parents[j] {
                    p if p < 0 => Mat3::from(a[j].matrix3),
                    p => Mat3::from(a[p as usize].matrix3).transpose() * Mat3::from(a[j].matrix3),
                };
                Quat::from_mat3(&local).normalize()
            })
            .collect();
        let mut bind_positions = Vec::with_capacity(posed.vertices.len());
        let mut influences = Vec::with_capacity(posed.vertices.len());
        for (v, &x) in posed.vertices.iter().enumerate() {
            let (mut m, mut t) = (Mat3::ZERO, Vec3::ZERO);
            let mut list = Vec::new();
            for (j, w) in skin.influences(v) {
                m += Mat3::from(a[j].matrix3) * w;
                t += Vec3::from(a[j].translation) * w;
                list.push((j as u16, w));
            }
            let det = m.determinant().abs();
            if det.is_nan() || det <= MIN_DETERMINANT {
                return Err(SkinError::Singular(v));
            }
            bind_positions.push(m.inverse() * (x - t));
            influences.push(list);
        }
        Ok(Self {
            joint_names: body.joint_names().to_vec(),
            parents,
            rest_joints,
            posed_joints: posed.joints,
            rotations,
            bind_positions,
            influences,
        })
    }

    /// Each joint's local translation as its node carries it: the offset from its parent's rest
    /// position, or a root's posed position.
    pub fn local_translation(&self, j: usize) -> Vec3 {
        match self.parents[j] {
            p if p < 0 => self.posed_joints[j],
            p => self.rest_joints[j] - self.rest_joints[p as usize],
        }
    }

    /// How many `JOINTS_n`/`WEIGHTS_n` pairs the mesh needs ([`INFLUENCES_PER_SET`] each).
    pub fn sets(&self) -> usize {
        let most = self.influences.iter().map(Vec::len).max().unwrap_or(0);
        most.div_ceil(INFLUENCES_PER_SET).max(1)
    }
}
