//! Variety for populations: seeded shapes with adult statistics, poses from the neighbourhood of
//! a library pose and its mirror image, and per-person colours.
//!
//! - **Shape.** A sex is drawn with even odds and a standing height from its adult
//!   distribution (men N(1.755, 0.070) m, women N(1.625, 0.065) m, as adults in Europe and North
//!   America; kept within [`MIN_HEIGHT`]..[`MAX_HEIGHT`]). The shape components other
//!   than the one that sets height the most draw N(0, 0.7), within +/-2; that one is then solved
//!   by bisection so that the body stands the drawn height.
//! - **Pose.** Half of the people take the pose's mirror image (left and right swapped), and
//!   every joint turns by a small seeded rotation (N(0, [`POSE_JITTER`]) radians per axis),
//!   within the neighbourhood the pose regulariser of the refinement allows.
//! - **Look.** Plain bodies take a colour from [`PALETTE`], muted tones that stay apart from
//!   each other and from the rooms' greys and woods in screenshots.

use crate::body::{
    BODY_POSE_JOINTS, Body, BodyError, BodyParams, SMPLX_BODY_JOINTS, smplx_joint_index,
};
use glam::Vec3;
use rand::Rng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

/// The shortest standing height drawn (metres).
pub const MIN_HEIGHT: f32 = 1.5;

/// The tallest standing height drawn (metres).
pub const MAX_HEIGHT: f32 = 1.95;

/// The standard deviation of the per-axis joint turn (radians, about 3 degrees).
pub const POSE_JITTER: f32 = 0.05;

/// Colours for plain bodies, linear RGBA: slate blue, terracotta, sage, ochre, plum, teal,
/// rose, olive.
pub const PALETTE: [[f32; 4]; 8] = [
    [0.20, 0.29, 0.55, 1.0],
    [0.62, 0.24, 0.14, 1.0],
    [0.30, 0.45, 0.30, 1.0],
    [0.70, 0.50, 0.12, 1.0],
    [0.42, 0.22, 0.45, 1.0],
    [0.10, 0.42, 0.45, 1.0],
    [0.70, 0.36, 0.42, 1.0],
    [0.40, 0.42, 0.16, 1.0],
];

/// What varies between people.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Variety {
    /// Body shape ([`adult_shape`]).
    pub shape: bool,
    /// Pose: mirror images and small turns ([`vary_pose`]).
    pub pose: bool,
    /// Per-person colours ([`PALETTE`]).
    pub look: bool,
}

/// The standing height of `body` with shape `betas`: the extent along +Y in the T-pose.
pub fn standing_height(body: &dyn Body, betas: &[f32]) -> Result<f32, BodyError> {
    let posed = body.pose(&BodyParams { betas: betas.to_vec(), ..Default::default() })?;
    let (lo, hi) =
        posed.vertices.iter().fold((f32::MAX, f32::MIN), |(lo, hi), v| (lo.min(v.y), hi.max(v.y)));
    Ok(hi - lo)
}

/// A seeded adult shape for `body` (see the module's docs), and the height it stands.
pub fn adult_shape(body: &dyn Body, rng: &mut StdRng) -> Result<(Vec<f32>, f32), BodyError> {
    let count = body.shape_count().min(10);
    if count == 0 {
        return Ok((Vec::new(), standing_height(body, &[])?));
    }
    let (mean, sd): (f32, f32) = if rng.random_bool(0.5) { (1.755, 0.070) } else { (1.625, 0.065) };
    let height =
        Normal::new(mean, sd).expect("a valid normal").sample(rng).clamp(MIN_HEIGHT, MAX_HEIGHT);
    let other = Normal::new(0.0f32, 0.7).expect("a valid normal");
    let mut betas: Vec<f32> = (0..count).map(|_| other.sample(rng).clamp(-2.0, 2.0)).collect();
    // the component that moves the height most, by finite differences at the drawn shape
    let base = standing_height(body, &betas)?;
    let mut lever = (0, 0.0f32);
    for k in 0..count {
        let mut b = betas.clone();
        b[k] += 0.5;
        let d = (standing_height(body, &b)? - base) / 0.5;
        if d.abs() > lever.1.abs() {
            lever = (k, d);
        }
    }
    let (k, slope) = lever;
    if slope.abs() < 1e-4 {
        return Ok((betas, base));
    }
    // bisection on that component within +/-4 standard deviations (height is monotone in it)
    let (mut lo, mut hi) = (-4.0f32, 4.0f32);
    for _ in 0..24 {
        let mid = 0.5 * (lo + hi);
        betas[k] = mid;
        let h = standing_height(body, &betas)?;
        if (h < height) == (slope > 0.0) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    betas[k] = 0.5 * (lo + hi);
    let got = standing_height(body, &betas)?;
    Ok((betas, got))
}

/// Mirrors an axis-angle rotation across the body's sagittal (YZ) plane: (x, y, z) becomes
/// (x, -y, -z).
pub fn mirror_rotation(r: Vec3) -> Vec3 {
    Vec3::new(r.x, -r.y, -r.z)
}

/// The SMPL-X joint on the other side (itself for the spine and head).
pub fn mirror_joint(j: usize) -> usize {
    let name = SMPLX_BODY_JOINTS[j];
    let other = if let Some(rest) = name.strip_prefix("left_") {
        format!("right_{rest}")
    } else if let Some(rest) = name.strip_prefix("right_") {
        format!("left_{rest}")
    } else {
        name.to_string()
    };
    smplx_joint_index(&other).unwrap_or(j)
}

/// The mirror image of a global orientation and the 21 body joints' rotations.
pub fn mirror_pose(
    orient: Vec3,
    pose: &[Vec3; BODY_POSE_JOINTS],
) -> (Vec3, [Vec3; BODY_POSE_JOINTS]) {
    let mut out = [Vec3::ZERO; BODY_POSE_JOINTS];
    for (j, r) in out.iter_mut().enumerate() {
        *r = mirror_rotation(pose[mirror_joint(j + 1) - 1]);
    }
    (mirror_rotation(orient), out)
}

/// The mirror image of a pose across the body's sagittal plane (x -> -x): left and right joints
/// swap, and each axis-angle rotation (x, y, z) becomes (x, -y, -z).
pub fn mirrored(params: &BodyParams) -> BodyParams {
    let (global_orient, body_pose) = mirror_pose(params.global_orient, &params.body_pose);
    BodyParams { global_orient, body_pose, ..params.clone() }
}

/// A pose from the neighbourhood of `params`: its mirror image with even odds, then every body
/// joint turned by N(0, [`POSE_JITTER`]) per axis.
pub fn vary_pose(params: &BodyParams, rng: &mut StdRng) -> BodyParams {
    let mut out = if rng.random_bool(0.5) { mirrored(params) } else { params.clone() };
    let n = Normal::new(0.0f32, POSE_JITTER).expect("a valid normal");
    for r in out.body_pose.iter_mut() {
        *r += Vec3::new(n.sample(rng), n.sample(rng), n.sample(rng));
    }
    out
}

/// The colour of person `index` ([`PALETTE`], in turn).
pub fn look(index: usize) -> [f32; 4] {
    PALETTE[index % PALETTE.len()]
}

/// The parameters of person `index` of a population drawn with `seed`, varied as `variety`
/// asks (its shape and pose; the look is [`look`]). The same seed and index give the same
/// person, whatever else the population holds.
pub fn vary(
    body: &dyn Body,
    params: &BodyParams,
    variety: Variety,
    seed: u64,
    index: usize,
) -> Result<BodyParams, BodyError> {
    use rand::SeedableRng;
    // a stream of its own, apart from the placement's map seeds
    let mut rng = StdRng::seed_from_u64(crate::seed::stream(seed ^ 0x7661_7279, index as u64));
    let mut out = if variety.pose { vary_pose(params, &mut rng) } else { params.clone() };
    if variety.shape {
        out.betas = adult_shape(body, &mut rng)?.0;
    }
    Ok(out)
}
