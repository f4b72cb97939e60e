//! The free default body: MakeHuman/MPFB2 (CC0) via anny, 13718 vertices, a 104-joint rig,
//! 10 PCA shapes, shipped in `assets/body/` (made by [`super::convert`]).
//!
//! ## Rest-pose correction
//! The MakeHuman rest pose is an A-pose (arms about 45 degrees down); SMPL-X's is a T-pose, and
//! SMPL-X poses are rotations away from it. So that one pose drives either body the same way, the
//! loader computes for every rig joint `a` a world rotation `K_a` that turns the A-pose into a
//! T-pose: the arm chains (upper arm, forearm, hand) are turned onto ±X by the smallest rotations,
//! each after its parent's; every other joint inherits its parent's `K`. A SMPL-X rotation `θ` of
//! the joint mapped onto `a` then becomes the local rotation `K_parent(a)ᵀ θ K_a`, so that the
//! global rotation of every bone is SMPL-X's global rotation composed with the correction. Rig
//! joints with no SMPL-X counterpart (twist bones, the extra spine and neck joints, fingers, toes
//! but for the foot mapping) stay at rest. The SMPL-X foot joint, which has no single bone here,
//! rotates the five toe roots; its position is the mean of their heads.

use super::rig::{
    Skin, axis_angle_to_mat3, check_parents, forward_kinematics, rotation_between, skin_vertices,
};
use super::{
    BODY_POSE_JOINTS, Body, BodyError, BodyParams, PosedBody, SMPLX_BODY_JOINTS, ShapeBasis,
    next_model_id,
};
use crate::npz::{Npz, indices_u32};
use glam::{Mat3, Vec3};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The `format` string of the asset's JSON.
pub const ASSET_FORMAT: &str = "posa-body";
/// The asset version this code reads.
pub const ASSET_VERSION: u32 = 1;

const BUNDLED_NPZ: &[u8] = include_bytes!("../../assets/body/default_body.npz");
const BUNDLED_JSON: &str = include_str!("../../assets/body/default_body.json");

/// One step of the T-pose alignment: turn `joint` (and everything below it) so that the
/// direction from `joint` to `toward` becomes `direction`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TposeAlignment {
    /// The rig joint that turns.
    pub joint: String,
    /// A descendant whose direction from `joint` is aligned.
    pub toward: String,
    /// The target direction in the world frame.
    pub direction: [f32; 3],
}

/// The JSON half of the asset: names, the SMPL-X mapping, provenance.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AssetMeta {
    /// Always [`ASSET_FORMAT`].
    pub format: String,
    /// The asset version, [`ASSET_VERSION`].
    pub version: u32,
    /// The body's name.
    pub name: String,
    /// Where the data came from.
    pub source: String,
    /// The attribution the data's licence asks for.
    pub attribution: String,
    /// The frame the arrays are in.
    pub frame: String,
    /// What a unit of `betas` means.
    pub betas_unit: String,
    /// The rig's joint names, in array order.
    pub joint_names: Vec<String>,
    /// For each SMPL-X body joint, the rig joints its rotation drives (position: their mean).
    pub smplx_body_joints: BTreeMap<String, Vec<String>>,
    /// The A-pose to T-pose correction, parents first.
    pub tpose_alignment: Vec<TposeAlignment>,
}

/// [`AssetMeta`] with names resolved to indices.
pub(crate) struct ResolvedMeta {
    pub smplx_to_rig: Vec<Vec<usize>>,
    pub alignments: Vec<(usize, usize, Vec3)>,
}

impl AssetMeta {
    pub(crate) fn resolve(&self, path: &Path) -> Result<ResolvedMeta, BodyError> {
        let err = |p: String| BodyError::Meta { path: path.to_path_buf(), problem: p };
        if self.format != ASSET_FORMAT {
            return Err(err(format!("format is `{}`, expected `{ASSET_FORMAT}`", self.format)));
        }
        if self.version != ASSET_VERSION {
            return Err(err(format!(
                "asset version {} (this build reads {ASSET_VERSION})",
                self.version
            )));
        }
        let index = |n: &str, what: &str| {
            self.joint_names
                .iter()
                .position(|j| j == n)
                .ok_or_else(|| err(format!("{what} names unknown rig joint `{n}`")))
        };
        let mut smplx_to_rig = Vec::with_capacity(SMPLX_BODY_JOINTS.len());
        for name in SMPLX_BODY_JOINTS {
            let list = self
                .smplx_body_joints
                .get(name)
                .ok_or_else(|| err(format!("smplx_body_joints has no entry for `{name}`")))?;
            if list.is_empty() {
                return Err(err(format!("smplx_body_joints.{name} is empty")));
            }
            smplx_to_rig.push(
                list.iter()
                    .map(|n| index(n, &format!("smplx_body_joints.{name}")))
                    .collect::<Result<_, _>>()?,
            );
        }
        if let Some(k) =
            self.smplx_body_joints.keys().find(|k| !SMPLX_BODY_JOINTS.contains(&k.as_str()))
        {
            return Err(err(format!(
                "smplx_body_joints names `{k}`, which is not a SMPL-X body joint"
            )));
        }
        let mut alignments = Vec::new();
        for a in &self.tpose_alignment {
            let d = Vec3::from(a.direction);
            if !d.is_finite() || d.length() < 1e-6 {
                return Err(err(format!("tpose_alignment of `{}` has no direction", a.joint)));
            }
            alignments.push((
                index(&a.joint, "tpose_alignment")?,
                index(&a.toward, "tpose_alignment")?,
                d,
            ));
        }
        alignments.sort_by_key(|a| a.0);
        Ok(ResolvedMeta { smplx_to_rig, alignments })
    }
}

/// The default body model.
pub struct DefaultBody {
    id: u64,
    meta: AssetMeta,
    template: Vec<Vec3>,
    faces: Vec<[u32; 3]>,
    parents: Vec<i32>,
    rest_joints: Vec<Vec3>,
    skin: Skin,
    shape_dirs: ShapeBasis,
    shape_joint_dirs: ShapeBasis,
    shape_std: Vec<f32>,
    /// For each SMPL-X body joint, the rig joints it drives.
    smplx_to_rig: Vec<Vec<usize>>,
    /// For each rig joint, the SMPL-X body joint that rotates it, if any.
    rig_to_smplx: Vec<Option<usize>>,
    alignments: Vec<(usize, usize, Vec3)>,
}

fn vec3s(a: &ndarray::ArrayD<f32>) -> Vec<Vec3> {
    let n = a.shape()[0];
    (0..n).map(|i| Vec3::new(a[[i, 0]], a[[i, 1]], a[[i, 2]])).collect()
}

fn dirs(a: &ndarray::ArrayD<f32>) -> Vec<Vec<Vec3>> {
    (0..a.shape()[0])
        .map(|s| {
            (0..a.shape()[1]).map(|i| Vec3::new(a[[s, i, 0]], a[[s, i, 1]], a[[s, i, 2]])).collect()
        })
        .collect()
}

impl DefaultBody {
    /// The body compiled into the binary (`assets/body/default_body.npz`).
    pub fn bundled() -> Result<Self, BodyError> {
        let path = Path::new("assets/body/default_body.npz");
        let meta: AssetMeta = serde_json::from_str(BUNDLED_JSON).map_err(|e| BodyError::Meta {
            path: path.with_extension("json"),
            problem: format!("not a body asset: {e}"),
        })?;
        Self::from_parts(Npz::from_bytes(path, BUNDLED_NPZ)?, meta, &path.with_extension("json"))
    }

    /// Loads an asset written by [`super::convert::convert_anny`]: `path` is the `.npz`, the
    /// `.json` of the same stem sits beside it.
    pub fn load(path: &Path) -> Result<Self, BodyError> {
        let meta_path: PathBuf = path.with_extension("json");
        let text = std::fs::read_to_string(&meta_path).map_err(|e| BodyError::Meta {
            path: meta_path.clone(),
            problem: format!("cannot read: {e}"),
        })?;
        let meta: AssetMeta = serde_json::from_str(&text).map_err(|e| BodyError::Meta {
            path: meta_path.clone(),
            problem: format!("not a body asset: {e}"),
        })?;
        Self::from_parts(Npz::open(path)?, meta, &meta_path)
    }

    fn from_parts(mut npz: Npz, meta: AssetMeta, meta_path: &Path) -> Result<Self, BodyError> {
        let resolved = meta.resolve(meta_path)?;
        let nj = meta.joint_names.len();
        let template = vec3s(&npz.f32("vertices", &[None, Some(3)])?);
        let nv = template.len();
        if nv == 0 {
            return Err(npz.field_error("vertices", "is empty").into());
        }
        let faces = npz.i64("faces", &[None, Some(3)])?;
        let faces = indices_u32(&npz, "faces", &faces, nv)?;
        let faces: Vec<[u32; 3]> = faces.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let parents: Vec<i32> =
            npz.i64("joint_parents", &[Some(nj)])?.iter().map(|&p| p as i32).collect();
        check_parents(&parents).map_err(|p| npz.field_error("joint_parents", p))?;
        let rest_joints = vec3s(&npz.f32("joint_positions", &[Some(nj), Some(3)])?);
        let offsets = npz.i64("skin_offsets", &[Some(nv + 1)])?;
        let n_infl = *offsets.iter().last().unwrap_or(&0);
        let offsets: Vec<u32> = offsets.iter().map(|&o| o as u32).collect();
        if offsets[0] != 0 || offsets.windows(2).any(|w| w[1] < w[0]) || n_infl < nv as i64 {
            return Err(npz
                .field_error("skin_offsets", "is not a non-decreasing offset table starting at 0")
                .into());
        }
        let joints = npz.i64("skin_joints", &[Some(n_infl as usize)])?;
        let joints: Vec<u16> =
            indices_u32(&npz, "skin_joints", &joints, nj)?.into_iter().map(|j| j as u16).collect();
        let weights: Vec<f32> =
            npz.f32("skin_weights", &[Some(n_infl as usize)])?.iter().copied().collect();
        let skin = Skin { offsets, joints, weights };
        for v in 0..nv {
            let sum: f32 = skin.influences(v).map(|(_, w)| w).sum();
            if (sum - 1.0).abs() > 1e-3 {
                return Err(npz
                    .field_error(
                        "skin_weights",
                        format!("the weights of vertex {v} sum to {sum}, not 1"),
                    )
                    .into());
            }
        }
        let sd = npz.f32("shape_dirs", &[None, Some(nv), Some(3)])?;
        let ns = sd.shape()[0];
        let shape_dirs = ShapeBasis::from_components(&dirs(&sd), nv);
        let shape_joint_dirs = ShapeBasis::from_components(
            &dirs(&npz.f32("shape_joint_dirs", &[Some(ns), Some(nj), Some(3)])?),
            nj,
        );
        let shape_std: Vec<f32> = npz.f32("shape_std", &[Some(ns)])?.iter().copied().collect();
        let mut rig_to_smplx = vec![None; nj];
        for (s, rig) in resolved.smplx_to_rig.iter().enumerate() {
            for &r in rig {
                rig_to_smplx[r] = Some(s);
            }
        }
        Ok(Self {
            id: next_model_id(),
            meta,
            template,
            faces,
            parents,
            rest_joints,
            skin,
            shape_dirs,
            shape_joint_dirs,
            shape_std,
            smplx_to_rig: resolved.smplx_to_rig,
            rig_to_smplx,
            alignments: resolved.alignments,
        })
    }

    /// The asset's description (provenance, attribution, mapping).
    pub fn meta(&self) -> &AssetMeta {
        &self.meta
    }

    /// The standard deviation of each PCA shape coefficient.
    pub fn shape_std(&self) -> &[f32] {
        &self.shape_std
    }

    /// The skinning table.
    pub fn skin(&self) -> &Skin {
        &self.skin
    }

    /// The rest (A-pose) joint positions of the zero shape.
    pub fn rest_joints(&self) -> &[Vec3] {
        &self.rest_joints
    }

    /// The rig joints that each SMPL-X body joint drives.
    pub fn smplx_to_rig(&self) -> &[Vec<usize>] {
        &self.smplx_to_rig
    }

    /// The rig's index of a joint name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.meta.joint_names.iter().position(|n| n == name)
    }

    /// The world rotations that turn the shaped A-pose into a T-pose (see the module docs).
    fn corrections(&self, joints: &[Vec3]) -> Vec<Mat3> {
        let mut k = vec![Mat3::IDENTITY; joints.len()];
        let mut next = self.alignments.iter().peekable();
        for j in 0..joints.len() {
            if self.parents[j] >= 0 {
                k[j] = k[self.parents[j] as usize];
            }
            while let Some(&&(a, toward, dir)) = next.peek() {
                if a != j {
                    break;
                }
                let d = k[j] * (joints[toward] - joints[j]);
                k[j] = rotation_between(d, dir) * k[j];
                next.next();
            }
        }
        k
    }

    fn shape_key(&self, params: &BodyParams) -> Vec<f32> {
        let mut key = params.betas.clone();
        while key.last() == Some(&0.0) {
            key.pop();
        }
        key
    }

    /// Poses the body without the T-pose correction: a zero pose is the A-pose the data was made
    /// in. For checks and for replaying poses written against the MakeHuman rest pose.
    pub fn pose_uncorrected(&self, params: &BodyParams) -> Result<PosedBody, BodyError> {
        let mut out = PosedBody::default();
        self.pose_impl(params, &mut out, false)?;
        Ok(out)
    }

    fn pose_impl(
        &self,
        params: &BodyParams,
        out: &mut PosedBody,
        correct: bool,
    ) -> Result<(), BodyError> {
        params.validate(self.shape_std.len(), 0)?;
        let key = self.shape_key(params);
        let cache = &mut out.cache;
        if !cache.holds(self.id, &key) || !correct {
            let coeffs: Vec<f32> = key.iter().zip(&self.shape_std).map(|(b, s)| b * s).collect();
            self.shape_dirs.blend(&self.template, &coeffs, &mut cache.vertices);
            self.shape_joint_dirs.blend(&self.rest_joints, &coeffs, &mut cache.joints);
            cache.corrections = if correct {
                self.corrections(&cache.joints)
            } else {
                vec![Mat3::IDENTITY; self.parents.len()]
            };
            cache.model = self.id;
            cache.key = key;
            cache.valid = correct;
        }
        let smplx_rot: [Mat3; BODY_POSE_JOINTS + 1] =
            std::array::from_fn(|s| axis_angle_to_mat3(params.joint_rotation(s)));
        let k = &cache.corrections;
        let local: Vec<Mat3> = (0..self.parents.len())
            .map(|a| {
                let theta = self.rig_to_smplx[a].map_or(Mat3::IDENTITY, |s| smplx_rot[s]);
                let kp =
                    if self.parents[a] >= 0 { k[self.parents[a] as usize] } else { Mat3::IDENTITY };
                if self.rig_to_smplx[a].is_none() && k[a] == kp {
                    Mat3::IDENTITY // exact, so that an identity pose reproduces the rest pose
                } else {
                    kp.transpose() * theta * k[a]
                }
            })
            .collect();
        forward_kinematics(
            &self.parents,
            &cache.joints,
            &local,
            params.transl,
            &mut out.transforms,
            &mut out.joints,
        );
        skin_vertices(&self.skin, &out.transforms, &cache.vertices, &mut out.vertices);
        out.body_joints.clear();
        for rig in &self.smplx_to_rig {
            let sum: Vec3 = rig.iter().map(|&r| out.joints[r]).sum();
            out.body_joints.push(sum / rig.len() as f32);
        }
        Ok(())
    }
}

impl Body for DefaultBody {
    fn skinning(&self) -> Option<&Skin> {
        Some(&self.skin)
    }
    fn name(&self) -> &str {
        &self.meta.name
    }
    fn template(&self) -> &[Vec3] {
        &self.template
    }
    fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }
    fn joint_names(&self) -> &[String] {
        &self.meta.joint_names
    }
    fn joint_parents(&self) -> &[i32] {
        &self.parents
    }
    fn shape_count(&self) -> usize {
        self.shape_std.len()
    }
    fn pose_into(&self, params: &BodyParams, out: &mut PosedBody) -> Result<(), BodyError> {
        self.pose_impl(params, out, true)
    }
}
