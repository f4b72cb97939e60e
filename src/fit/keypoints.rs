//! 2D body keypoints in OpenPose's BODY_25 format, and where each keypoint is on our bodies.
//!
//! The file is OpenPose's per-frame JSON: `{"people": [{"pose_keypoints_2d": [x0, y0, c0, x1,
//! ...]}]}` with 25 keypoints of 3 numbers each (pixels from the image's top-left corner, and a
//! confidence in 0..=1; a keypoint not detected is `0, 0, 0`). Other fields (`version`, face and
//! hand keypoints) are ignored. With several people the one with the largest total confidence is
//! fitted.
//!
//! BODY_25 names joints the body models have (shoulders, elbows, wrists, hips, knees, ankles, the
//! neck and the mid-hip = pelvis) and surface points they do not (nose, eyes, ears, big and small
//! toes, heels): [`Landmarks::for_body`] finds the latter as vertices of the body's zero-shape
//! T-pose by geometry (the most forward vertex of the face, the outermost vertex of the head at
//! eye height, the front and back ends of the feet), so that the same rule works for the default
//! body and SMPL-X.

use super::FitError;
use crate::body::{Body, BodyParams, PosedBody, smplx_joint_index};
use crate::synth::{Region, body_regions};
use glam::{Vec2, Vec3};
use std::path::Path;

/// The 25 BODY_25 keypoints, in OpenPose's order.
pub const BODY_25: [&str; 25] = [
    "Nose",
    "Neck",
    "RShoulder",
    "RElbow",
    "RWrist",
    "LShoulder",
    "LElbow",
    "LWrist",
    "MidHip",
    "RHip",
    "RKnee",
    "RAnkle",
    "LHip",
    "LKnee",
    "LAnkle",
    "REye",
    "LEye",
    "REar",
    "LEar",
    "LBigToe",
    "LSmallToe",
    "LHeel",
    "RBigToe",
    "RSmallToe",
    "RHeel",
];

/// The number of BODY_25 keypoints.
pub const KEYPOINTS: usize = 25;

/// One person's keypoints.
#[derive(Debug, Clone, PartialEq)]
pub struct Keypoints {
    /// Pixel positions, in [`BODY_25`] order.
    pub points: [Vec2; KEYPOINTS],
    /// Confidences in 0..=1 (0: not detected).
    pub confidence: [f32; KEYPOINTS],
}

impl Keypoints {
    /// Reads an OpenPose BODY_25 file; errors name the file (and the person and keypoint).
    pub fn load(path: &Path) -> Result<Self, FitError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| FitError::Io { path: path.into(), source: e })?;
        Self::from_json(path, &text)
    }

    /// Parses an OpenPose BODY_25 file's text; `path` names it in errors.
    pub fn from_json(path: &Path, text: &str) -> Result<Self, FitError> {
        let bad = |problem: String| FitError::Keypoints { path: path.into(), problem };
        let v: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| bad(format!("not JSON: {}", super::json_problem(&e, text))))?;
        let people = v
            .get("people")
            .ok_or_else(|| bad("no `people` list (is this an OpenPose keypoint file?)".into()))?
            .as_array()
            .ok_or_else(|| bad("`people` is not a list".into()))?;
        if people.is_empty() {
            return Err(bad("`people` is empty: no person was detected in this frame".into()));
        }
        let mut best: Option<(f32, Keypoints)> = None;
        for (p, person) in people.iter().enumerate() {
            let flat = person
                .get("pose_keypoints_2d")
                .ok_or_else(|| bad(format!("person {p} has no `pose_keypoints_2d`")))?
                .as_array()
                .ok_or_else(|| bad(format!("person {p}: `pose_keypoints_2d` is not a list")))?;
            if flat.len() != 3 * KEYPOINTS {
                return Err(bad(format!(
                    "person {p}: `pose_keypoints_2d` has {} numbers; BODY_25 has {} (25 \
                     keypoints of x, y, confidence){}",
                    flat.len(),
                    3 * KEYPOINTS,
                    if flat.len() == 54 { " — this looks like the COCO-18 model" } else { "" }
                )));
            }
            let mut k = Keypoints { points: [Vec2::ZERO; KEYPOINTS], confidence: [0.0; KEYPOINTS] };
            for i in 0..KEYPOINTS {
                let mut xyc = [0.0f32; 3];
                for (c, out) in xyc.iter_mut().enumerate() {
                    let field = ["x", "y", "confidence"][c];
                    let n = flat[3 * i + c].as_f64().ok_or_else(|| {
                        bad(format!(
                            "person {p}, keypoint {i} ({}): {field} is {}, not a number",
                            BODY_25[i],
                            flat[3 * i + c]
                        ))
                    })?;
                    if !n.is_finite() || n.abs() > 1e7 {
                        return Err(bad(format!(
                            "person {p}, keypoint {i} ({}): {field} = {n} is not a usable number",
                            BODY_25[i]
                        )));
                    }
                    *out = n as f32;
                }
                if !(0.0..=1.0).contains(&xyc[2]) {
                    return Err(bad(format!(
                        "person {p}, keypoint {i} ({}): confidence {} is outside 0..=1",
                        BODY_25[i], xyc[2]
                    )));
                }
                k.points[i] = Vec2::new(xyc[0], xyc[1]);
                k.confidence[i] = xyc[2];
            }
            let total: f32 = k.confidence.iter().sum();
            if best.as_ref().is_none_or(|(t, _)| total > *t) {
                best = Some((total, k));
            }
        }
        let (_, k) = best.expect("people is not empty");
        let detected = k.detected();
        if detected < MIN_KEYPOINTS {
            return Err(bad(format!(
                "the person has {detected} detected keypoints (confidence above 0); a fit needs \
                 at least {MIN_KEYPOINTS}"
            )));
        }
        Ok(k)
    }

    /// The keypoints detected (confidence above 0).
    pub fn detected(&self) -> usize {
        self.confidence.iter().filter(|c| **c > 0.0).count()
    }

    /// The OpenPose JSON of this one person.
    pub fn to_json(&self) -> String {
        let flat: Vec<f32> = (0..KEYPOINTS)
            .flat_map(|i| [self.points[i].x, self.points[i].y, self.confidence[i]])
            .collect();
        serde_json::json!({"version": 1.3, "people": [{"pose_keypoints_2d": flat}]}).to_string()
    }
}

/// The fewest detected keypoints a fit accepts.
pub const MIN_KEYPOINTS: usize = 6;

/// Where a keypoint is on a body: one of the 22 SMPL-X body joints or a vertex.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Landmark {
    /// A SMPL-X body joint (index into [`PosedBody::body_joints`]).
    Joint(usize),
    /// A vertex of the full body.
    Vertex(usize),
}

/// The [`Landmark`] of every BODY_25 keypoint on one body, and the weight of each keypoint in
/// the re-projection term.
#[derive(Debug, Clone, PartialEq)]
pub struct Landmarks {
    /// In [`BODY_25`] order.
    pub targets: [Landmark; KEYPOINTS],
    /// Per-keypoint weights (the face's five points count half, as their positions on a body
    /// model are less certain than the joints').
    pub weights: [f32; KEYPOINTS],
}

impl Landmarks {
    /// The landmarks of a body (see the module docs for the rule).
    pub fn for_body(body: &dyn Body) -> Result<Self, FitError> {
        let posed = body.pose(&BodyParams::default())?;
        let regions = body_regions(body)?;
        let j = |name: &str| -> Result<Landmark, FitError> {
            smplx_joint_index(name)
                .map(Landmark::Joint)
                .ok_or_else(|| FitError::Input(format!("no joint {name}")))
        };
        let v = &posed.vertices;
        let bj = &posed.body_joints;
        let in_region = |r: Region| -> Vec<usize> {
            (0..v.len()).filter(|&i| regions.region[i] == r).collect()
        };
        let pick = |cands: &[usize], score: &dyn Fn(Vec3) -> f32, what: &str| {
            cands
                .iter()
                .copied()
                .max_by(|&a, &b| score(v[a]).total_cmp(&score(v[b])))
                .map(Landmark::Vertex)
                .ok_or_else(|| FitError::Input(format!("the body has no vertex for the {what}")))
        };
        let head = in_region(Region::Head);
        let neck = bj[smplx_joint_index("neck").unwrap_or(12)];
        let face: Vec<usize> = head.iter().copied().filter(|&i| v[i].y > neck.y + 0.06).collect();
        let nose = pick(&face, &|p| p.z - 4.0 * p.x.abs(), "nose")?;
        let Landmark::Vertex(nose_i) = nose else { unreachable!() };
        let nose_p = v[nose_i];
        // the eyes: 3.2 cm to each side of the nose and 3.5 cm above its tip, on the face's front
        let eye = |side: f32| {
            let target = Vec3::new(nose_p.x + side * 0.032, nose_p.y + 0.035, 0.0);
            pick(&face, &|p| p.z - 3.0 * ((p.x - target.x).abs() + (p.y - target.y).abs()), "eyes")
        };
        // the ears: the head's outermost vertices at eye height, behind the face
        let ear = |side: f32| {
            let y = nose_p.y + 0.03;
            pick(&face, &|p| side * p.x - 2.0 * (p.y - y).abs(), "ears")
        };
        let feet = in_region(Region::Foot);
        let foot = |left: bool| -> Vec<usize> {
            feet.iter().copied().filter(|&i| regions.left[i] == left).collect()
        };
        let toe = |left: bool, big: bool| {
            let f = foot(left);
            let front = f.iter().map(|&i| v[i].z).fold(f32::MIN, f32::max);
            let tips: Vec<usize> = f.iter().copied().filter(|&i| v[i].z > front - 0.03).collect();
            // the big toe is on the inside (towards the midline), the small toe outside
            let out = if left { 1.0 } else { -1.0 };
            let s = if big { -out } else { out };
            pick(&tips, &|p| s * p.x + p.z - 2.0 * p.y, "toes")
        };
        let heel = |left: bool| pick(&foot(left), &|p| -p.z - 0.5 * p.y, "heels");
        let targets = [
            nose,
            j("neck")?,
            j("right_shoulder")?,
            j("right_elbow")?,
            j("right_wrist")?,
            j("left_shoulder")?,
            j("left_elbow")?,
            j("left_wrist")?,
            j("pelvis")?,
            j("right_hip")?,
            j("right_knee")?,
            j("right_ankle")?,
            j("left_hip")?,
            j("left_knee")?,
            j("left_ankle")?,
            eye(-1.0)?,
            eye(1.0)?,
            ear(-1.0)?,
            ear(1.0)?,
            toe(true, true)?,
            toe(true, false)?,
            heel(true)?,
            toe(false, true)?,
            toe(false, false)?,
            heel(false)?,
        ];
        let mut weights = [1.0; KEYPOINTS];
        for w in &mut weights[15..19] {
            *w = 0.5;
        }
        weights[0] = 0.5;
        Ok(Self { targets, weights })
    }

    /// The 3D positions of the landmarks on a posed body.
    pub fn positions(&self, posed: &PosedBody) -> [Vec3; KEYPOINTS] {
        let mut out = [Vec3::ZERO; KEYPOINTS];
        for (o, t) in out.iter_mut().zip(&self.targets) {
            *o = match *t {
                Landmark::Joint(j) => posed.body_joints[j],
                Landmark::Vertex(i) => posed.vertices[i],
            };
        }
        out
    }
}
