//! Pose variants (the library's poses and the mirror images of the asymmetric ones) and the
//! random variation of their joint angles within anatomical limits.

use super::rng::Rng;
use crate::body::{BODY_POSE_JOINTS, BodyParams, SMPLX_BODY_JOINTS};
use crate::pose::PoseLibrary;
use crate::pose::variety::mirror_pose as mirrored;
use glam::{Quat, Vec3};

/// The pose families the generator draws from, in id order (the `family` ids of a dataset).
pub const FAMILIES: [&str; 8] =
    ["standing", "walking", "reaching", "leaning", "sitting", "sitting_floor", "kneeling", "lying"];

/// Variants held out of training entirely (every family keeps other variants for training).
pub const HELD_OUT_VARIANTS: [&str; 5] = [
    "stand_hands_on_hips",
    "walk_stance_mirrored",
    "reach_forward_mirrored",
    "sit_relaxed",
    "lie_side_mirrored",
];

/// A pose variant: a library pose, possibly mirrored left to right.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// `<pose>` or `<pose>_mirrored`.
    pub name: String,
    /// The pose family.
    pub family: String,
    /// The library pose it comes from.
    pub pose: String,
    /// Whether left and right are swapped.
    pub mirrored: bool,
    /// Whether the variant is held out of training.
    pub held_out: bool,
    /// The pose's global orientation.
    pub global_orient: Vec3,
    /// The pose's joint rotations (joints 1..=21).
    pub body_pose: [Vec3; BODY_POSE_JOINTS],
}

/// The variants of the families in [`FAMILIES`]: every library pose of those families, and the
/// mirror image of each asymmetric one (`<pose>_mirrored`). Poses of other families are skipped.
pub fn variants(library: &PoseLibrary) -> Vec<Variant> {
    let mut out = Vec::new();
    for p in library.poses().iter().filter(|p| FAMILIES.contains(&p.family.as_str())) {
        let mut push = |name: String, mirrored: bool, orient: Vec3, pose: [Vec3; 21]| {
            out.push(Variant {
                held_out: HELD_OUT_VARIANTS.contains(&name.as_str()),
                name,
                family: p.family.clone(),
                pose: p.name.clone(),
                mirrored,
                global_orient: orient,
                body_pose: pose,
            });
        };
        push(p.name.clone(), false, p.global_orient, p.body_pose);
        let (mo, mp) = mirrored(p.global_orient, &p.body_pose);
        let asymmetric = (mo - p.global_orient).length() > 1e-3
            || mp.iter().zip(&p.body_pose).any(|(a, b)| (*a - *b).length() > 1e-3);
        if asymmetric {
            push(format!("{}_mirrored", p.name), true, mo, mp);
        }
    }
    out
}

/// How a joint varies: Gaussian sigma (degrees), the largest total rotation (degrees), and for
/// hinges the flexion axis (the angle about it is kept in 0..=max).
struct Limit {
    sigma: f32,
    max: f32,
    hinge: Option<Vec3>,
}

fn limit(joint: usize) -> Limit {
    let ball = |sigma, max| Limit { sigma, max, hinge: None };
    let hinge = |sigma, max, axis| Limit { sigma, max, hinge: Some(axis) };
    match SMPLX_BODY_JOINTS[joint] {
        "left_hip" | "right_hip" => ball(6.0, 130.0),
        "spine1" | "spine2" => ball(4.0, 40.0),
        "spine3" => ball(3.0, 40.0),
        "left_knee" | "right_knee" => hinge(6.0, 150.0, Vec3::X),
        "left_ankle" | "right_ankle" => ball(6.0, 60.0),
        "left_foot" | "right_foot" => ball(3.0, 30.0),
        "neck" => ball(6.0, 60.0),
        "head" => ball(8.0, 60.0),
        "left_collar" | "right_collar" => ball(3.0, 30.0),
        "left_shoulder" | "right_shoulder" => ball(12.0, 170.0),
        // the left elbow flexes about -Y in the T-pose, the right about +Y (tools/make_poses.py)
        "left_elbow" => hinge(12.0, 150.0, -Vec3::Y),
        "right_elbow" => hinge(12.0, 150.0, Vec3::Y),
        "left_wrist" | "right_wrist" => ball(12.0, 80.0),
        _ => ball(0.0, 180.0),
    }
}

/// The angle of a rotation's twist about a unit axis (radians, in -pi..pi).
fn twist_angle(q: Quat, axis: Vec3) -> f32 {
    let q = if q.w < 0.0 { -q } else { q };
    let p = Vec3::new(q.x, q.y, q.z).dot(axis);
    2.0 * p.atan2(q.w)
}

/// One joint's rotation varied within its limits.
fn vary_joint(rng: &mut Rng, joint: usize, base: Vec3) -> Vec3 {
    let l = limit(joint);
    if l.sigma <= 0.0 {
        return base;
    }
    let sigma = l.sigma.to_radians();
    let q = Quat::from_scaled_axis(base);
    let varied = match l.hinge {
        Some(axis) => {
            let theta = twist_angle(q, axis);
            let n = rng.gauss(sigma, 2.0 * sigma);
            let target = (theta + n).clamp(0.0, l.max.to_radians());
            Quat::from_axis_angle(axis, target - theta) * q
        }
        None => {
            let n = Vec3::new(
                rng.gauss(sigma, 2.0 * sigma),
                rng.gauss(sigma, 2.0 * sigma),
                rng.gauss(sigma, 2.0 * sigma),
            );
            Quat::from_scaled_axis(n) * q
        }
    };
    let r = super::axis_angle(varied);
    if r.length() > l.max.to_radians() && r.length() > base.length() { base } else { r }
}

impl Variant {
    /// Body parameters with this variant's pose, every joint varied within anatomical limits
    /// (small Gaussians, clamped at two sigma: a few degrees for the legs and spine, 12 degrees
    /// for the arms; knees and elbows bend only forwards), the whole body tilted by up to 6
    /// degrees, and `betas` shape coefficients drawn from `N(0, 1)` clamped at 2.5.
    pub(crate) fn draw(&self, rng: &mut Rng, betas: usize) -> BodyParams {
        let mut p = BodyParams {
            global_orient: self.global_orient,
            body_pose: self.body_pose,
            ..Default::default()
        };
        for j in 1..=BODY_POSE_JOINTS {
            p.body_pose[j - 1] = vary_joint(rng, j, self.body_pose[j - 1]);
        }
        let tilt = 3f32.to_radians();
        let t = Quat::from_rotation_x(rng.gauss(tilt, 2.0 * tilt))
            * Quat::from_rotation_z(rng.gauss(tilt, 2.0 * tilt));
        p.global_orient = super::axis_angle(t * Quat::from_scaled_axis(self.global_orient));
        p.betas = (0..betas).map(|_| rng.gauss(1.0, 2.5)).collect();
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::smplx_joint_index;
    use crate::pose::variety::mirror_rotation;

    #[test]
    fn mirroring_twice_is_the_identity_and_swaps_sides() {
        let lib = PoseLibrary::designed().unwrap();
        let wave = lib.get("stand_wave").unwrap();
        let (o, m) = mirrored(wave.global_orient, &wave.body_pose);
        let (o2, m2) = mirrored(o, &m);
        assert!((o2 - wave.global_orient).length() < 1e-6);
        assert!(m2.iter().zip(&wave.body_pose).all(|(a, b)| (*a - *b).length() < 1e-6));
        let rs = smplx_joint_index("right_shoulder").unwrap() - 1;
        let ls = smplx_joint_index("left_shoulder").unwrap() - 1;
        assert!((m[ls] - mirror_rotation(wave.body_pose[rs])).length() < 1e-6);
        let vs = variants(&lib);
        assert!(vs.iter().any(|v| v.name == "stand_wave_mirrored"));
        assert!(
            !vs.iter().any(|v| v.name == "sit_upright_mirrored"),
            "symmetric poses stay single"
        );
    }

    #[test]
    fn hinges_bend_forwards_only() {
        let knee = smplx_joint_index("left_knee").unwrap();
        let elbow = smplx_joint_index("right_elbow").unwrap();
        for i in 0..500 {
            let mut rng = Rng::new(3, i, 0);
            let k = vary_joint(&mut rng, knee, Vec3::ZERO);
            assert!(twist_angle(Quat::from_scaled_axis(k), Vec3::X) >= -1e-4, "{k}");
            let e = vary_joint(&mut rng, elbow, Vec3::new(0.0, 0.2, 0.0));
            assert!(twist_angle(Quat::from_scaled_axis(e), Vec3::Y) >= -1e-4, "{e}");
            assert!(e.length() < 150f32.to_radians() + 1e-3);
        }
    }
}
