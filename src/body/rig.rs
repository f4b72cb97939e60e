//! The machinery both body models share: forward kinematics over a joint tree whose rest frames
//! are world-aligned (SMPL's convention), and linear blend skinning with a compressed influence
//! table.
//!
//! With rest joint positions `p` and local rotations `R`, each joint's skinning transform is
//! `A_j = A_parent(j) ∘ (x ↦ R_j (x - p_j) + p_j)`, the root's is preceded by the translation, and a
//! vertex moves to `Σ_k w_k A_k v`. A joint's posed position is `A_parent(j)(p_j)`, so joints
//! follow exactly the transforms that move the mesh.

use glam::{Affine3A, Mat3, Mat3A, Vec3, Vec3A};

/// Per-vertex joint influences in compressed-row form: vertex `v` is moved by
/// `joints[offsets[v]..offsets[v+1]]` with the matching `weights`, which sum to one.
#[derive(Debug, Clone, Default)]
pub struct Skin {
    /// `offsets[v]..offsets[v+1]` is the range of vertex `v`'s influences; `len = V + 1`.
    pub offsets: Vec<u32>,
    /// The joint of each influence.
    pub joints: Vec<u16>,
    /// The weight of each influence.
    pub weights: Vec<f32>,
}

impl Skin {
    /// Builds the table from dense rows (`weights[v][j]`), dropping weights below `min_weight` and
    /// renormalising each row to sum to one. Returns the vertex of the first empty row on failure.
    pub fn from_dense_rows<'a>(
        rows: impl Iterator<Item = &'a [f32]>,
        min_weight: f32,
    ) -> Result<Self, usize> {
        let mut skin = Skin { offsets: vec![0], ..Default::default() };
        for (v, row) in rows.enumerate() {
            let start = skin.joints.len();
            for (j, &w) in row.iter().enumerate() {
                if w > min_weight {
                    skin.joints.push(j as u16);
                    skin.weights.push(w);
                }
            }
            let sum: f32 = skin.weights[start..].iter().sum();
            if sum <= 0.0 {
                return Err(v);
            }
            skin.weights[start..].iter_mut().for_each(|w| *w /= sum);
            skin.offsets.push(skin.joints.len() as u32);
        }
        Ok(skin)
    }

    /// The number of vertices the table covers.
    pub fn vertex_count(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// The influences of vertex `v` as `(joint, weight)` pairs.
    pub fn influences(&self, v: usize) -> impl Iterator<Item = (usize, f32)> + '_ {
        let r = self.offsets[v] as usize..self.offsets[v + 1] as usize;
        self.joints[r.clone()].iter().map(|&j| j as usize).zip(self.weights[r].iter().copied())
    }
}

/// Computes every joint's skinning transform and posed position.
///
/// `parents[j] < j` for every non-root joint (checked at load), `local[j]` is joint `j`'s rotation
/// relative to its parent, `translation` is added to everything.
pub fn forward_kinematics(
    parents: &[i32],
    rest_joints: &[Vec3],
    local: &[Mat3],
    translation: Vec3,
    transforms: &mut Vec<Affine3A>,
    posed_joints: &mut Vec<Vec3>,
) {
    let n = parents.len();
    transforms.clear();
    posed_joints.clear();
    for j in 0..n {
        let p = rest_joints[j];
        let r = Mat3A::from(local[j]);
        let about_joint = Affine3A { matrix3: r, translation: Vec3A::from(p) - r * Vec3A::from(p) };
        let parent = parents[j];
        let (a, joint) = if parent < 0 {
            let t = Affine3A::from_translation(translation);
            (t * about_joint, p + translation)
        } else {
            let ap = transforms[parent as usize];
            (ap * about_joint, ap.transform_point3(p))
        };
        transforms.push(a);
        posed_joints.push(joint);
    }
}

/// Linear blend skinning: `out[v] = Σ_k w_k A_k rest[v]`.
///
/// The hot path of posing: blends the 3x4 matrices of a vertex's influences (2.5 on average for
/// the default body), then applies the blend once.
pub fn skin_vertices(skin: &Skin, transforms: &[Affine3A], rest: &[Vec3], out: &mut Vec<Vec3>) {
    out.clear();
    out.reserve(rest.len());
    let offsets = &skin.offsets;
    for (v, &x) in rest.iter().enumerate() {
        let (s, e) = (offsets[v] as usize, offsets[v + 1] as usize);
        let mut m = Mat3A::ZERO;
        let mut t = Vec3A::ZERO;
        for k in s..e {
            let a = &transforms[skin.joints[k] as usize];
            let w = skin.weights[k];
            m.x_axis += a.matrix3.x_axis * w;
            m.y_axis += a.matrix3.y_axis * w;
            m.z_axis += a.matrix3.z_axis * w;
            t += a.translation * w;
        }
        out.push(Vec3::from(m * Vec3A::from(x) + t));
    }
}

/// Rodrigues' formula: the rotation matrix of an axis-angle vector (radians). Exact identity for
/// the zero vector, well-conditioned for tiny angles.
pub fn axis_angle_to_mat3(r: Vec3) -> Mat3 {
    let theta = r.length();
    if theta < 1e-12 {
        // first order: I + [r]x, which is exactly I for r = 0
        return Mat3::from_cols(
            Vec3::new(1.0, r.z, -r.y),
            Vec3::new(-r.z, 1.0, r.x),
            Vec3::new(r.y, -r.x, 1.0),
        );
    }
    Mat3::from_axis_angle(r / theta, theta)
}

/// The smallest rotation that takes direction `from` onto direction `to` (both non-zero).
pub fn rotation_between(from: Vec3, to: Vec3) -> Mat3 {
    Mat3::from_quat(glam::Quat::from_rotation_arc(from.normalize(), to.normalize()))
}

/// Checks that parents precede their children and that there is exactly one root.
pub fn check_parents(parents: &[i32]) -> Result<(), String> {
    let mut roots = 0;
    for (j, &p) in parents.iter().enumerate() {
        if p < 0 {
            roots += 1;
        } else if p as usize >= j {
            return Err(format!("joint {j} has parent {p}, which does not come before it"));
        }
    }
    if roots != 1 {
        return Err(format!("{roots} root joints (expected exactly one)"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rodrigues_matches_glam_and_is_exact_at_zero() {
        assert_eq!(axis_angle_to_mat3(Vec3::ZERO), Mat3::IDENTITY);
        let r = Vec3::new(0.3, -1.2, 0.5);
        let m = axis_angle_to_mat3(r);
        let q = Mat3::from_quat(glam::Quat::from_scaled_axis(r));
        assert!((m - q).abs_diff_eq(Mat3::ZERO, 1e-6));
    }

    #[test]
    fn parents_after_children_are_refused() {
        assert!(check_parents(&[-1, 0, 1]).is_ok());
        assert!(check_parents(&[-1, 2, 0]).is_err());
        assert!(check_parents(&[-1, -1]).is_err());
    }
}
