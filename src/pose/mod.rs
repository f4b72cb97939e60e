//! Named poses: JSON files that set the rotations of the 22 SMPL-X body joints, so that one pose
//! drives either body model. The library artists drag into rooms lives in `assets/poses/` and is
//! compiled into the binary: the designed poses (one file each) and the poses retargeted from
//! motion capture (`assets/poses/captured/poses.jsonl`, one pose per line, with their sources in
//! that folder's `manifest.json`).
//!
//! ## Format
//! ```json
//! {
//!   "name": "sit_upright",
//!   "family": "sitting",
//!   "description": "Sitting on a chair, back straight, hands on the thighs.",
//!   "global_orient": [0.0, 0.0, 0.0],
//!   "body_pose": { "left_hip": [-1.57, 0.0, 0.0], "left_knee": [1.57, 0.0, 0.0] }
//! }
//! ```
//! Rotations are axis-angle vectors in radians, in the world frame of the T-pose (+Y up, the body
//! facing +Z, its left at +X), each relative to the joint's parent, as SMPL-X's. Joints not named
//! stay at zero (the T-pose). `global_orient` turns the whole body about the pelvis. Unknown
//! joints, `pelvis` inside `body_pose`, and non-finite numbers are errors naming the file.

pub mod bvh;
pub mod retarget;
pub mod variety;

use crate::body::{BodyParams, SMPLX_BODY_JOINTS, smplx_joint_index};
use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// An error reading a pose.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {problem}")]
pub struct PoseError {
    /// The pose file.
    pub path: PathBuf,
    /// What is wrong, naming the field.
    pub problem: String,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseFile {
    name: String,
    #[serde(default)]
    family: String,
    #[serde(default)]
    description: String,
    #[serde(default)]
    global_orient: [f64; 3],
    #[serde(default)]
    body_pose: BTreeMap<String, [f64; 3]>,
}

/// A named pose of the 22 SMPL-X body joints.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// The pose's name (`sit_upright`).
    pub name: String,
    /// Its family (`standing`, `sitting`, `lying`, ...), which the synthetic data varies.
    pub family: String,
    /// One sentence for the library panel.
    pub description: String,
    /// Rotation of the whole body about the pelvis, axis-angle.
    pub global_orient: Vec3,
    /// Rotations of joints 1..=21 (left_hip .. right_wrist).
    pub body_pose: [Vec3; 21],
}

impl Pose {
    /// Reads a pose file.
    pub fn load(path: &Path) -> Result<Self, PoseError> {
        let text = std::fs::read_to_string(path).map_err(|e| PoseError {
            path: path.to_path_buf(),
            problem: format!("cannot read: {e}"),
        })?;
        Self::from_json(path, &text)
    }

    /// Parses a pose from JSON text; `path` names it in errors.
    pub fn from_json(path: &Path, text: &str) -> Result<Self, PoseError> {
        let err = |problem: String| PoseError { path: path.to_path_buf(), problem };
        let file: PoseFile =
            serde_json::from_str(text).map_err(|e| err(format!("not a pose file: {e}")))?;
        if file.name.trim().is_empty() {
            return Err(err("`name` is empty".into()));
        }
        let vec = |field: &str, v: [f64; 3]| {
            if v.iter().all(|x| x.is_finite() && x.abs() < 1e3) {
                Ok(Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32))
            } else {
                Err(err(format!("`{field}` holds a non-finite or absurd angle {v:?}")))
            }
        };
        let global_orient = vec("global_orient", file.global_orient)?;
        let mut body_pose = [Vec3::ZERO; 21];
        for (joint, r) in &file.body_pose {
            match smplx_joint_index(joint) {
                Some(0) => {
                    return Err(err(
                        "`body_pose.pelvis`: the pelvis rotation is `global_orient`".into()
                    ));
                }
                Some(j) => body_pose[j - 1] = vec(&format!("body_pose.{joint}"), *r)?,
                None => {
                    return Err(err(format!(
                        "`body_pose` names unknown joint `{joint}`; the joints are {}",
                        SMPLX_BODY_JOINTS[1..].join(", ")
                    )));
                }
            }
        }
        Ok(Self {
            name: file.name,
            family: file.family,
            description: file.description,
            global_orient,
            body_pose,
        })
    }

    /// The pose as JSON in the file format (zero rotations left out).
    pub fn to_json(&self) -> String {
        let f = |v: Vec3| [v.x as f64, v.y as f64, v.z as f64];
        let file = PoseFile {
            name: self.name.clone(),
            family: self.family.clone(),
            description: self.description.clone(),
            global_orient: f(self.global_orient),
            body_pose: self
                .body_pose
                .iter()
                .enumerate()
                .filter(|(_, r)| **r != Vec3::ZERO)
                .map(|(j, r)| (SMPLX_BODY_JOINTS[j + 1].to_string(), f(*r)))
                .collect(),
        };
        serde_json::to_string_pretty(&file).expect("serialisable")
    }

    /// Body parameters with this pose, zero shape and no translation.
    pub fn to_params(&self) -> BodyParams {
        BodyParams {
            global_orient: self.global_orient,
            body_pose: self.body_pose,
            ..Default::default()
        }
    }
}

macro_rules! bundled_poses {
    ($($file:literal),* $(,)?) => {
        /// The file names of the bundled pose library, in display order.
        pub const BUNDLED_POSE_FILES: &[&str] = &[$($file),*];
        const BUNDLED_POSE_TEXT: &[&str] = &[$(include_str!(concat!("../../assets/poses/", $file))),*];
    };
}

bundled_poses!(
    "stand_arms_down.json",
    "stand_a_pose.json",
    "stand_t_pose.json",
    "stand_hands_on_hips.json",
    "stand_arms_crossed.json",
    "stand_wave.json",
    "walk_stance.json",
    "reach_forward.json",
    "lean_back.json",
    "sit_upright.json",
    "sit_relaxed.json",
    "sit_reclined.json",
    "sit_floor.json",
    "kneel.json",
    "lie_back.json",
    "lie_side.json",
    "lie_front.json",
);

/// The poses retargeted from motion capture, one JSON pose per line.
const CAPTURED_POSE_TEXT: &str = include_str!("../../assets/poses/captured/poses.jsonl");

/// A set of named poses.
#[derive(Debug, Clone, Default)]
pub struct PoseLibrary {
    poses: Vec<Pose>,
}

impl PoseLibrary {
    /// The library artists use, compiled into the binary: the designed poses, then the poses
    /// from motion capture.
    pub fn bundled() -> Result<Self, PoseError> {
        let mut lib = Self::designed()?;
        lib.poses.extend(Self::captured()?.poses);
        Ok(lib)
    }

    /// The designed poses (`assets/poses/*.json`, [`BUNDLED_POSE_FILES`]): the synthetic data's
    /// pose variants and the fitting's starting poses are built on these, so that the library
    /// can grow without changing the training data or the fits.
    pub fn designed() -> Result<Self, PoseError> {
        let poses = BUNDLED_POSE_FILES
            .iter()
            .zip(BUNDLED_POSE_TEXT)
            .map(|(f, t)| Pose::from_json(&Path::new("assets/poses").join(f), t))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self { poses })
    }

    /// The poses retargeted from motion capture (`assets/poses/captured/poses.jsonl`).
    pub fn captured() -> Result<Self, PoseError> {
        Self::from_json_lines(Path::new("assets/poses/captured/poses.jsonl"), CAPTURED_POSE_TEXT)
    }

    /// Poses from JSON lines, one pose object per line (blank lines skipped); errors name `path`
    /// and the line.
    pub fn from_json_lines(path: &Path, text: &str) -> Result<Self, PoseError> {
        let mut poses = Vec::new();
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let at = PathBuf::from(format!("{}:{}", path.display(), i + 1));
            poses.push(Pose::from_json(&at, line)?);
        }
        let mut seen = std::collections::BTreeSet::new();
        for p in &poses {
            if !seen.insert(p.name.as_str()) {
                return Err(PoseError {
                    path: path.to_path_buf(),
                    problem: format!("the pose name `{}` appears twice", p.name),
                });
            }
        }
        Ok(Self { poses })
    }

    /// The families of the library's poses, each once, in the order they first appear.
    pub fn families(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        for p in &self.poses {
            if !out.contains(&p.family.as_str()) {
                out.push(&p.family);
            }
        }
        out
    }

    /// The indices of the poses of `family` (any when `None`) whose name or description holds
    /// every word of `query`, ignoring case (an empty query matches all).
    pub fn matching(&self, query: &str, family: Option<&str>) -> Vec<usize> {
        let words: Vec<String> = query.split_whitespace().map(str::to_lowercase).collect();
        self.poses
            .iter()
            .enumerate()
            .filter(|(_, p)| family.is_none_or(|f| p.family == f))
            .filter(|(_, p)| {
                let text = format!("{} {} {}", p.name, p.family, p.description).to_lowercase();
                words.iter().all(|w| text.contains(w.as_str()))
            })
            .map(|(i, _)| i)
            .collect()
    }

    /// Every `.json` in a folder, sorted by file name.
    pub fn load_dir(dir: &Path) -> Result<Self, PoseError> {
        let err = |problem: String| PoseError { path: dir.to_path_buf(), problem };
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| err(format!("cannot list: {e}")))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "json"))
            .collect();
        files.sort();
        let poses = files.iter().map(|f| Pose::load(f)).collect::<Result<Vec<_>, _>>()?;
        Ok(Self { poses })
    }

    /// The poses, in order.
    pub fn poses(&self) -> &[Pose] {
        &self.poses
    }

    /// A pose by name.
    pub fn get(&self, name: &str) -> Option<&Pose> {
        self.poses.iter().find(|p| p.name == name)
    }

    /// Resolves a name from the library or, failing that, a path to a pose file.
    pub fn resolve(&self, name_or_path: &str) -> Result<Pose, PoseError> {
        if let Some(p) = self.get(name_or_path) {
            return Ok(p.clone());
        }
        let path = Path::new(name_or_path);
        if path.exists() {
            return Pose::load(path);
        }
        Err(PoseError {
            path: path.to_path_buf(),
            problem: format!(
                "no such pose in the library and no such file; the library has {}",
                self.poses.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(", ")
            ),
        })
    }
}
