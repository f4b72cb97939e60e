//! SMPL-X, loaded from a `SMPLX_{NEUTRAL,MALE,FEMALE}.npz` that the user owns (licensed, never
//! shipped). The forward pass is SMPL-X's own: shape and expression blend shapes, joints from the
//! regressor on the shaped mesh, pose blend shapes from `(R - I)` of joints 1..54, the rigid
//! chain, linear blend skinning. SMPL-X is y-up and faces +Z, which is the world frame, so
//! nothing is converted.

use super::rig::{Skin, axis_angle_to_mat3, check_parents, forward_kinematics, skin_vertices};
use super::{Body, BodyError, BodyParams, PosedBody, SMPLX_BODY_JOINTS, ShapeBasis, next_model_id};
use crate::npz::{Npz, indices_u32};
use glam::{Mat3, Vec3};
use std::path::Path;

/// The number of SMPL-X joints.
pub const SMPLX_JOINTS: usize = 55;
/// Shape components in a full SMPL-X file, before the expression components start.
const SHAPE_SPACE_DIM: usize = 300;
/// Expression components in a full SMPL-X file.
const EXPRESSION_SPACE_DIM: usize = 100;
const FINGERS: [&str; 5] = ["index", "middle", "pinky", "ring", "thumb"];

/// The names of all 55 SMPL-X joints, in file order.
pub fn smplx_joint_names() -> Vec<String> {
    let mut names: Vec<String> = SMPLX_BODY_JOINTS.iter().map(|s| s.to_string()).collect();
    names.extend(["jaw", "left_eye_smplhf", "right_eye_smplhf"].map(String::from));
    for side in ["left", "right"] {
        for f in FINGERS {
            for k in 1..=3 {
                names.push(format!("{side}_{f}{k}"));
            }
        }
    }
    names
}

/// Which hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hand {
    /// The left hand.
    Left,
    /// The right hand.
    Right,
}

/// Options for loading SMPL-X.
#[derive(Debug, Clone)]
pub struct SmplxOptions {
    /// How many shape coefficients to use (at most what the file has; 10 is SMPL-X's default).
    pub num_betas: usize,
    /// How many expression coefficients to use.
    pub num_expression: usize,
    /// Whether a zero hand pose is a flat hand (true) or the file's mean hand (false, SMPL-X's
    /// default).
    pub flat_hand_mean: bool,
}

impl Default for SmplxOptions {
    fn default() -> Self {
        Self { num_betas: 10, num_expression: 10, flat_hand_mean: false }
    }
}

/// A SMPL-X body.
pub struct SmplxBody {
    id: u64,
    name: String,
    template: Vec<Vec3>,
    faces: Vec<[u32; 3]>,
    joint_names: Vec<String>,
    parents: Vec<i32>,
    num_betas: usize,
    num_expression: usize,
    /// Shape components, then expression components.
    blend_basis: ShapeBasis,
    /// `posedirs[k]` is the (V*3) offset of pose feature `k` (486 = 54 joints x 9).
    posedirs: Vec<Vec<f32>>,
    /// Sparse rows of the joint regressor: `(vertex, weight)`.
    regressor: Vec<Vec<(u32, f32)>>,
    skin: Skin,
    hands_components: [Vec<[f32; 45]>; 2],
    hands_mean: [[f32; 45]; 2],
    options: SmplxOptions,
}

fn rows3(a: &ndarray::ArrayD<f32>) -> Vec<Vec3> {
    (0..a.shape()[0]).map(|i| Vec3::new(a[[i, 0]], a[[i, 1]], a[[i, 2]])).collect()
}

impl SmplxBody {
    /// Loads a SMPL-X `.npz` (schema: `shared/REFERENCE.md` §7) with the default options.
    pub fn load(path: &Path) -> Result<Self, BodyError> {
        Self::load_with(path, SmplxOptions::default())
    }

    /// Loads a SMPL-X `.npz` with the given options.
    pub fn load_with(path: &Path, options: SmplxOptions) -> Result<Self, BodyError> {
        let mut npz = Npz::open(path)?;
        let template = rows3(&npz.f32("v_template", &[None, Some(3)])?);
        let nv = template.len();
        if nv == 0 {
            return Err(npz.field_error("v_template", "is empty").into());
        }
        let f = npz.i64("f", &[None, Some(3)])?;
        let f = indices_u32(&npz, "f", &f, nv)?;
        let faces = f.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();

        let sd = npz.f32("shapedirs", &[Some(nv), Some(3), None])?;
        let total = sd.shape()[2];
        // Full SMPL-X files hold 300 shape + 100 expression components; reduced ones 10 + 10.
        let (expr_start, expr_max) = if total >= SHAPE_SPACE_DIM + EXPRESSION_SPACE_DIM {
            (SHAPE_SPACE_DIM, total - SHAPE_SPACE_DIM)
        } else if total >= 20 {
            // what SMPL-X's own loader does with reduced files: 10 shape + 10 expression
            (10, 10)
        } else {
            (total, 0)
        };
        let num_betas = options.num_betas.min(expr_start);
        let num_expr = options.num_expression.min(expr_max);
        let column = |k: usize| {
            (0..nv).map(|v| Vec3::new(sd[[v, 0, k]], sd[[v, 1, k]], sd[[v, 2, k]])).collect()
        };
        let components: Vec<Vec<Vec3>> =
            (0..num_betas).chain(expr_start..expr_start + num_expr).map(column).collect();
        let blend_basis = ShapeBasis::from_components(&components, nv);

        let pd = npz.f32("posedirs", &[Some(nv), Some(3), Some(9 * (SMPLX_JOINTS - 1))])?;
        let posedirs = (0..9 * (SMPLX_JOINTS - 1))
            .map(|k| {
                (0..nv)
                    .flat_map(|v| (0..3).map(move |c| (v, c)))
                    .map(|(v, c)| pd[[v, c, k]])
                    .collect()
            })
            .collect();

        let jr = npz.f32("J_regressor", &[Some(SMPLX_JOINTS), Some(nv)])?;
        let regressor = (0..SMPLX_JOINTS)
            .map(|j| {
                (0..nv)
                    .filter(|&v| jr[[j, v]] != 0.0)
                    .map(|v| (v as u32, jr[[j, v]]))
                    .collect::<Vec<_>>()
            })
            .collect::<Vec<_>>();
        if let Some(j) = regressor.iter().position(|r| r.is_empty()) {
            return Err(npz.field_error("J_regressor", format!("row {j} is all zero")).into());
        }

        let w = npz.f32("weights", &[Some(nv), Some(SMPLX_JOINTS)])?;
        let rows: Vec<Vec<f32>> =
            (0..nv).map(|v| (0..SMPLX_JOINTS).map(|j| w[[v, j]]).collect()).collect();
        let skin = Skin::from_dense_rows(rows.iter().map(|r| r.as_slice()), 0.0).map_err(|v| {
            npz.field_error("weights", format!("vertex {v} has no positive weight"))
        })?;

        let kt = npz.i64("kintree_table", &[Some(2), Some(SMPLX_JOINTS)])?;
        let parents: Vec<i32> = (0..SMPLX_JOINTS)
            .map(|j| {
                let p = kt[[0, j]];
                if p < 0 || p >= SMPLX_JOINTS as i64 { -1 } else { p as i32 }
            })
            .collect();
        check_parents(&parents).map_err(|p| npz.field_error("kintree_table", p))?;

        let mut hands_components = [Vec::new(), Vec::new()];
        let mut hands_mean = [[0f32; 45]; 2];
        for (i, s) in ["l", "r"].iter().enumerate() {
            let c = npz.f32(&format!("hands_components{s}"), &[None, Some(45)])?;
            hands_components[i] =
                (0..c.shape()[0]).map(|r| std::array::from_fn(|k| c[[r, k]])).collect();
            let m = npz.f32(&format!("hands_mean{s}"), &[Some(45)])?;
            hands_mean[i] = std::array::from_fn(|k| m[[k]]);
        }
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().to_lowercase().replace('_', "-"))
            .unwrap_or_else(|| "smplx".into());
        Ok(Self {
            id: next_model_id(),
            name,
            template,
            faces,
            joint_names: smplx_joint_names(),
            parents,
            num_betas,
            num_expression: num_expr,
            blend_basis,
            posedirs,
            regressor,
            skin,
            hands_components,
            hands_mean,
            options,
        })
    }

    /// Turns hand PCA coefficients (at most as many as the file has components) into the 15
    /// axis-angle rotations of [`BodyParams::left_hand_pose`] / `right_hand_pose`. The mean hand
    /// is added when posing (unless `flat_hand_mean`), as SMPL-X does.
    pub fn hand_pose_from_pca(&self, hand: Hand, coeffs: &[f32]) -> Result<Vec<Vec3>, BodyError> {
        let comps = &self.hands_components[hand as usize];
        if coeffs.len() > comps.len() {
            return Err(BodyError::Params(format!(
                "{} hand PCA coefficients given, the file has {}",
                coeffs.len(),
                comps.len()
            )));
        }
        let mut full = [0f32; 45];
        for (c, row) in coeffs.iter().zip(comps) {
            for k in 0..45 {
                full[k] += c * row[k];
            }
        }
        Ok((0..15).map(|j| Vec3::new(full[3 * j], full[3 * j + 1], full[3 * j + 2])).collect())
    }

    fn full_pose(&self, params: &BodyParams) -> Vec<Mat3> {
        let mut rots = Vec::with_capacity(SMPLX_JOINTS);
        rots.push(params.global_orient);
        rots.extend_from_slice(&params.body_pose);
        rots.extend([params.jaw_pose, params.leye_pose, params.reye_pose]);
        for (h, hand) in [&params.left_hand_pose, &params.right_hand_pose].into_iter().enumerate() {
            for j in 0..15 {
                let mut r = hand.get(j).copied().unwrap_or(Vec3::ZERO);
                if !self.options.flat_hand_mean {
                    let m = &self.hands_mean[h];
                    r += Vec3::new(m[3 * j], m[3 * j + 1], m[3 * j + 2]);
                }
                rots.push(r);
            }
        }
        rots.into_iter().map(axis_angle_to_mat3).collect()
    }
}

impl Body for SmplxBody {
    fn skinning(&self) -> Option<&Skin> {
        Some(&self.skin)
    }
    fn name(&self) -> &str {
        &self.name
    }
    fn template(&self) -> &[Vec3] {
        &self.template
    }
    fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }
    fn joint_names(&self) -> &[String] {
        &self.joint_names
    }
    fn joint_parents(&self) -> &[i32] {
        &self.parents
    }
    fn shape_count(&self) -> usize {
        self.num_betas
    }
    fn expression_count(&self) -> usize {
        self.num_expression
    }

    fn pose_into(&self, params: &BodyParams, out: &mut PosedBody) -> Result<(), BodyError> {
        params.validate(self.num_betas, self.num_expression)?;
        let mut key = params.betas.clone();
        key.resize(self.num_betas, 0.0);
        key.extend(params.expression.iter().copied());
        key.resize(self.num_betas + self.num_expression, 0.0);
        let cache = &mut out.cache;
        if !cache.holds(self.id, &key) {
            self.blend_basis.blend(&self.template, &key, &mut cache.vertices);
            cache.joints = self
                .regressor
                .iter()
                .map(|row| row.iter().map(|&(v, w)| cache.vertices[v as usize] * w).sum())
                .collect();
            cache.model = self.id;
            cache.key = key;
            cache.valid = true;
        }
        let rots = self.full_pose(params);
        // pose blend shapes: v += Σ_k posedirs[k] * (R_j - I)[k] for joints 1..54
        let mut posed_rest = cache.vertices.clone();
        let mut offsets = vec![0f32; posed_rest.len() * 3];
        for (j, r) in rots.iter().enumerate().skip(1) {
            let d = *r - Mat3::IDENTITY;
            let rows = [d.row(0), d.row(1), d.row(2)];
            for (a, row) in rows.iter().enumerate() {
                for (b, &x) in row.to_array().iter().enumerate() {
                    if x != 0.0 {
                        let k = (j - 1) * 9 + a * 3 + b;
                        for (o, p) in offsets.iter_mut().zip(&self.posedirs[k]) {
                            *o += x * p;
                        }
                    }
                }
            }
        }
        for (v, p) in posed_rest.iter_mut().enumerate() {
            *p += Vec3::new(offsets[3 * v], offsets[3 * v + 1], offsets[3 * v + 2]);
        }
        forward_kinematics(
            &self.parents,
            &cache.joints,
            &rots,
            params.transl,
            &mut out.transforms,
            &mut out.joints,
        );
        skin_vertices(&self.skin, &out.transforms, &posed_rest, &mut out.vertices);
        out.body_joints.clear();
        out.body_joints.extend_from_slice(&out.joints[..SMPLX_BODY_JOINTS.len()]);
        Ok(())
    }
}
