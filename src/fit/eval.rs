//! An evaluation set for monocular fitting made honestly, and the paper's errors.
//!
//! PROX's recordings are licensed and not here, so [`make_case`] builds each case from parts
//! this project has:
//! 1. a pose and shape drawn by the synthetic generator (a library pose varied within anatomical
//!    limits, shape from `N(0, 1)`), with a generator seed of its own, so that these draws are not
//!    the ones the pose prior was fitted to;
//! 2. placed in the scene by the population search ([`crate::place::place_one`]) with the shipped
//!    model: the body's position and heading are wherever POSA put it (on a chair, the bed, the
//!    floor...), and the checked placement is the ground truth;
//! 3. a camera at a random but sensible position: inside the room, in free space, 1.8 to 4.5 m
//!    from the body horizontally, 0.9 to 2.3 m up, looking at the pelvis give or take 15 cm,
//!    1280 x 720 with a 1000-pixel focal length; redrawn until every keypoint is inside the image
//!    and no more than half of them are hidden by furniture;
//! 4. the 25 BODY_25 landmarks projected, then spoiled the way a detector spoils them: Gaussian
//!    pixel noise that grows as the confidence falls (σ = 3 + 12 (1 - c) px for c in 0.55..0.95),
//!    4% dropped at random, 3% gross outliers (25 to 80 px off, low confidence), and occlusion
//!    found by ray casts: hidden by furniture (the scene's BVH) a keypoint is dropped 60% of the
//!    time and otherwise kept with a low confidence and 15 px noise; hidden by the body itself
//!    (the posed body's own BVH) it is dropped 20% of the time and otherwise kept with 8 px noise.
//!
//! [`errors`] computes the paper's Table 5 errors: the mean per-joint error (22 SMPL-X body
//! joints) and the vertex-to-vertex error in world coordinates (the PROX protocol: no
//! alignment, so that a body at the wrong depth counts), both after a similarity Procrustes
//! alignment to the ground truth; and, between the two, both after aligning the pelvis joints
//! (the pose and shape alone), and the pelvis's own position error.

use super::camera::Camera;
use super::keypoints::{KEYPOINTS, Keypoints, Landmarks};
use super::{FitError, Fitted};
use crate::body::{Body, BodyParams};
use crate::bvh::TriangleBvh;
use crate::model::PosaModel;
use crate::place::{Outcome, Placer, PopulateSettings, Request, World, place_one};
use crate::seed::stream;
use crate::synth::{Generator, SynthSettings, VertexSelection};
use glam::{DVec3, Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// How to make cases.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SetSettings {
    /// The seed of everything random in the set.
    pub seed: u64,
    /// Image width and height (pixels).
    pub image: [u32; 2],
    /// The focal length (pixels).
    pub focal: f32,
    /// The camera's horizontal distance to the body (metres, least and most).
    pub distance: [f32; 2],
    /// The camera's height above the floor (metres).
    pub height: [f32; 2],
    /// Share of keypoints dropped at random.
    pub drop: f32,
    /// Share of keypoints that are gross outliers.
    pub outliers: f32,
}

impl Default for SetSettings {
    fn default() -> Self {
        Self {
            seed: 0,
            image: [1280, 720],
            focal: 1000.0,
            distance: [1.8, 4.5],
            height: [0.9, 2.3],
            drop: 0.04,
            outliers: 0.03,
        }
    }
}

/// One evaluation case.
#[derive(Debug, Clone)]
pub struct Case {
    /// `<index>_<pose variant>`.
    pub name: String,
    /// The ground-truth body.
    pub truth: BodyParams,
    /// The camera.
    pub camera: Camera,
    /// The spoiled keypoints.
    pub keypoints: Keypoints,
    /// Keypoints hidden by furniture.
    pub occluded_by_scene: usize,
    /// Keypoints hidden by the body itself.
    pub occluded_by_body: usize,
    /// Keypoints dropped (confidence 0).
    pub dropped: usize,
}

/// The generator the set's poses come from (its seed derived from the set's, never 0, the seed
/// the shipped prior was fitted with).
pub fn pose_generator(
    body: &dyn Body,
    seed: u64,
    samples: usize,
) -> Result<Generator<'_>, FitError> {
    let settings = SynthSettings {
        samples: samples.max(1),
        seed: stream(seed, 1 << 40) | 1,
        ..Default::default()
    };
    Generator::new(body, VertexSelection::every(97, body.vertex_count()), settings)
        .map_err(|e| FitError::Input(e.to_string()))
}

/// Makes case `index`: `None` when the drawn body could not be placed or no camera position
/// could see it (the caller draws the next index).
pub fn make_case(
    world: &World,
    body: &dyn Body,
    model: &PosaModel,
    landmarks: &Landmarks,
    generator: &Generator,
    index: u64,
    settings: &SetSettings,
) -> Result<Option<Case>, FitError> {
    let g = generator.sample(index).map_err(|e| FitError::Input(e.to_string()))?;
    let variant = generator.variants()[g.sample.variant as usize].name.clone();
    let mut params = g.sample.params.clone();
    params.transl = Vec3::ZERO;
    let request = Request { name: variant.clone(), params };
    let populate = PopulateSettings { seed: stream(settings.seed, index), ..Default::default() };
    let none: &[crate::place::Occupant] = &[];
    let outcome = place_one(
        &Placer { world: *world, body, model, settings: &populate },
        &request,
        none,
        populate.seed,
        &|_| true,
    )
    .map_err(|e| FitError::Input(e.to_string()))?;
    let Outcome::Placed(placed) = outcome else { return Ok(None) };
    let truth = placed.params.clone();
    let posed = body.pose(&truth)?;
    let own = TriangleBvh::build(&posed.vertices, body.faces());
    let points = landmarks.positions(&posed);
    let pelvis = posed.body_joints[0];
    let (lo, hi) = world.scene.bounds();
    let floor = lo.y;
    let mut rng = rand::rngs::StdRng::seed_from_u64(stream(settings.seed ^ 0xCA3E, index));
    let [w, h] = settings.image;
    let intr = [settings.focal, settings.focal, w as f32 / 2.0, h as f32 / 2.0];
    let hidden_by_scene = |cam: &Camera, p: Vec3| {
        let d = p - cam.position;
        let len = d.length();
        world.bvh.ray_cast(cam.position, d / len, len - 0.02).is_some()
    };
    let mut camera = None;
    for _ in 0..300 {
        let az = rng.random_range(0.0..std::f32::consts::TAU);
        let dist = rng.random_range(settings.distance[0]..settings.distance[1]);
        let y = floor + rng.random_range(settings.height[0]..settings.height[1]);
        let pos = Vec3::new(pelvis.x + dist * az.cos(), y, pelvis.z + dist * az.sin());
        let inside =
            pos.x > lo.x + 0.3 && pos.x < hi.x - 0.3 && pos.z > lo.z + 0.3 && pos.z < hi.z - 0.3;
        if !inside || world.sdf.value(pos) < 0.3 {
            continue;
        }
        let jitter = Normal::new(0.0f32, 0.15).expect("a valid sigma");
        let target = pelvis
            + Vec3::new(jitter.sample(&mut rng), jitter.sample(&mut rng), jitter.sample(&mut rng));
        let Ok(cam) = Camera::look_at(intr, settings.image, pos, target, Vec3::Y) else { continue };
        let all_in = points.iter().all(|p| {
            cam.project(*p).is_some_and(|px| {
                px.x > 10.0 && px.y > 10.0 && px.x < w as f32 - 10.0 && px.y < h as f32 - 10.0
            })
        });
        if !all_in {
            continue;
        }
        let hidden = points.iter().filter(|p| hidden_by_scene(&cam, **p)).count();
        if hidden * 2 > KEYPOINTS || hidden_by_scene(&cam, pelvis) && hidden * 3 > KEYPOINTS {
            continue;
        }
        camera = Some(cam);
        break;
    }
    let Some(camera) = camera else { return Ok(None) };
    let mut k = Keypoints { points: [Vec2::ZERO; KEYPOINTS], confidence: [0.0; KEYPOINTS] };
    let (mut by_scene, mut by_body, mut dropped) = (0, 0, 0);
    let unit = Normal::new(0.0f32, 1.0).expect("a valid sigma");
    for (i, p) in points.iter().enumerate() {
        let px = camera.project(*p).expect("checked in front");
        let d = *p - camera.position;
        let len = d.length();
        let is_joint = matches!(landmarks.targets[i], super::Landmark::Joint(_));
        let margin = if is_joint { 0.12 } else { 0.03 };
        let scene_hidden = hidden_by_scene(&camera, *p);
        let body_hidden = own.ray_cast(camera.position, d / len, len - margin).is_some();
        let (drop, c, sigma) = if scene_hidden {
            by_scene += 1;
            (rng.random::<f32>() < 0.6, rng.random_range(0.05..0.35), 15.0)
        } else if body_hidden {
            by_body += 1;
            let c = rng.random_range(0.2..0.6);
            (rng.random::<f32>() < 0.2, c, 8.0)
        } else {
            let c = rng.random_range(0.55..0.95);
            (false, c, 3.0 + 12.0 * (1.0 - c))
        };
        let random_drop = rng.random::<f32>() < settings.drop;
        let outlier = rng.random::<f32>() < settings.outliers;
        let mut q = px + Vec2::new(unit.sample(&mut rng), unit.sample(&mut rng)) * sigma;
        let mut conf: f32 = c;
        if outlier {
            let a = rng.random_range(0.0..std::f32::consts::TAU);
            q = px + Vec2::new(a.cos(), a.sin()) * rng.random_range(25.0..80.0);
            conf = rng.random_range(0.2..0.5);
        }
        if drop || random_drop || !camera.in_image(q) {
            dropped += 1;
            continue;
        }
        k.points[i] = q;
        k.confidence[i] = conf.clamp(0.01, 1.0);
    }
    if k.detected() < super::keypoints::MIN_KEYPOINTS {
        return Ok(None);
    }
    Ok(Some(Case {
        name: format!("{index:04}_{variant}"),
        truth,
        camera,
        keypoints: k,
        occluded_by_scene: by_scene,
        occluded_by_body: by_body,
        dropped,
    }))
}

/// The paper's errors of one fit (millimetres).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Errors {
    /// Mean per-joint error of the 22 body joints in world coordinates, without alignment: the
    /// PROX protocol's PJE, the paper's Table 5.
    pub pje: f64,
    /// Mean vertex-to-vertex error in world coordinates, without alignment (Table 5's V2V).
    pub v2v: f64,
    /// Mean per-joint error after aligning the pelvis joints: the pose and shape alone.
    pub aligned_pje: f64,
    /// Mean vertex-to-vertex error after aligning the pelvis joints.
    pub aligned_v2v: f64,
    /// Mean per-joint error after Procrustes alignment (scale, rotation, translation).
    pub p_pje: f64,
    /// Mean vertex-to-vertex error after Procrustes alignment.
    pub p_v2v: f64,
    /// The pelvis joint's position error, without alignment.
    pub pelvis: f64,
}

impl Errors {
    /// The names of the fields, in the order of [`Errors::values`].
    pub const NAMES: [&'static str; 7] =
        ["PJE", "V2V", "aligned PJE", "aligned V2V", "p.PJE", "p.V2V", "pelvis"];

    /// The errors in the order of [`Errors::NAMES`].
    pub fn values(&self) -> [f64; 7] {
        [
            self.pje,
            self.v2v,
            self.aligned_pje,
            self.aligned_v2v,
            self.p_pje,
            self.p_v2v,
            self.pelvis,
        ]
    }

    /// The mean of several.
    pub fn mean(all: &[Errors]) -> Errors {
        let n = all.len().max(1) as f64;
        let s = |f: fn(&Errors) -> f64| all.iter().map(f).sum::<f64>() / n;
        Errors {
            pje: s(|e| e.pje),
            v2v: s(|e| e.v2v),
            aligned_pje: s(|e| e.aligned_pje),
            aligned_v2v: s(|e| e.aligned_v2v),
            p_pje: s(|e| e.p_pje),
            p_v2v: s(|e| e.p_v2v),
            pelvis: s(|e| e.pelvis),
        }
    }
}

fn mean_distance(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (*x - *y).length()).sum::<f64>() / a.len().max(1) as f64
}

/// The errors of fitted joints and vertices against the truth's.
pub fn errors(
    truth_joints: &[Vec3],
    truth_vertices: &[Vec3],
    joints: &[Vec3],
    vertices: &[Vec3],
) -> Errors {
    let d = |v: &[Vec3]| -> Vec<DVec3> { v.iter().map(|p| p.as_dvec3()).collect() };
    let (tj, tv, fj, fv) = (d(truth_joints), d(truth_vertices), d(joints), d(vertices));
    let tp = tj[0];
    let fp = fj[0];
    let shift = |v: &[DVec3], c: DVec3| -> Vec<DVec3> { v.iter().map(|p| *p - c).collect() };
    let mm = 1000.0;
    Errors {
        pje: mm * mean_distance(&fj, &tj),
        v2v: mm * mean_distance(&fv, &tv),
        aligned_pje: mm * mean_distance(&shift(&fj, fp), &shift(&tj, tp)),
        aligned_v2v: mm * mean_distance(&shift(&fv, fp), &shift(&tv, tp)),
        p_pje: mm * mean_distance(&procrustes(&fj, &tj), &tj),
        p_v2v: mm * mean_distance(&procrustes(&fv, &tv), &tv),
        pelvis: mm * (fp - tp).length(),
    }
}

/// The errors of a fit against the ground truth body.
pub fn errors_of(body: &dyn Body, truth: &BodyParams, fitted: &Fitted) -> Result<Errors, FitError> {
    let t = body.pose(truth)?;
    Ok(errors(&t.body_joints, &t.vertices, &fitted.joints, &fitted.vertices))
}

/// `src` moved by the similarity transform (scale, rotation, translation) that fits it best to
/// `dst` in the least-squares sense (Horn's quaternion method; Umeyama's scale).
pub fn procrustes(src: &[DVec3], dst: &[DVec3]) -> Vec<DVec3> {
    let n = src.len().min(dst.len()).max(1) as f64;
    let cs = src.iter().copied().sum::<DVec3>() / n;
    let cd = dst.iter().copied().sum::<DVec3>() / n;
    let mut s = [[0.0f64; 3]; 3];
    let mut var = 0.0;
    for (a, b) in src.iter().zip(dst) {
        let a = *a - cs;
        let b = *b - cd;
        var += a.length_squared();
        for i in 0..3 {
            for j in 0..3 {
                s[i][j] += a[i] * b[j];
            }
        }
    }
    let [[xx, xy, xz], [yx, yy, yz], [zx, zy, zz]] = s;
    let nm = [
        [xx + yy + zz, yz - zy, zx - xz, xy - yx],
        [yz - zy, xx - yy - zz, xy + yx, zx + xz],
        [zx - xz, xy + yx, -xx + yy - zz, yz + zy],
        [xy - yx, zx + xz, yz + zy, -xx - yy + zz],
    ];
    let q = largest_eigenvector(nm);
    let rot = glam::DQuat::from_xyzw(q[1], q[2], q[3], q[0]).normalize();
    let dot: f64 = src.iter().zip(dst).map(|(a, b)| (rot * (*a - cs)).dot(*b - cd)).sum();
    let scale = if var > 0.0 { dot / var } else { 1.0 };
    src.iter().map(|a| rot * (*a - cs) * scale + cd).collect()
}

/// The eigenvector of a symmetric 4x4 matrix's largest eigenvalue (cyclic Jacobi).
#[expect(
    clippy::needless_range_loop,
    reason = "Jacobi rotations update two rows and two columns at once: clearest with indices"
)]
fn largest_eigenvector(mut a: [[f64; 4]; 4]) -> [f64; 4] {
    let mut v = [[0.0f64; 4]; 4];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _ in 0..50 {
        let off: f64 = (0..4)
            .flat_map(|i| (0..4).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i][j] * a[i][j])
            .sum();
        if off < 1e-22 {
            break;
        }
        for p in 0..4 {
            for q in p + 1..4 {
                if a[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..4 {
                    let akp = a[k][p];
                    let akq = a[k][q];
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for k in 0..4 {
                    let apk = a[p][k];
                    let aqk = a[q][k];
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                for row in v.iter_mut() {
                    let vp = row[p];
                    let vq = row[q];
                    row[p] = c * vp - s * vq;
                    row[q] = s * vp + c * vq;
                }
            }
        }
    }
    let best = (0..4).max_by(|&i, &j| a[i][i].total_cmp(&a[j][j])).unwrap_or(0);
    [v[0][best], v[1][best], v[2][best], v[3][best]]
}
