//! Real data into the dataset format: body parameters per frame and a labelled scene mesh.
//!
//! ## The frames file (JSON lines)
//! One JSON object per line (blank lines and lines starting with `#` are skipped):
//! ```json
//! {"betas": [0.1, -0.3], "global_orient": [0, 3.14, 0], "transl": [2.1, 0.0, 1.4],
//!  "body_pose": [[-1.57, 0, 0], [-1.57, 0, 0], ... 21 triples ...],
//!  "family": "sitting", "split": "train"}
//! ```
//! - `global_orient`, `transl` (required): the body's placement in the scene's world frame,
//!   +Y up, metres (convert z-up fits such as PROX's with [`frames_from_z_up`] or
//!   `posa synth --from-frames ... --up z`, which turns scene and frames alike);
//! - `body_pose` (required): 21 axis-angle triples (SMPL-X body joints 1..=21) or 63 numbers;
//! - `betas` (up to 10), `expression`, `jaw_pose`, `leye_pose`, `reye_pose`, `left_hand_pose`,
//!   `right_hand_pose` (optional, as [`BodyParams`]);
//! - `family` (optional, default `"real"`): any name; the manifest lists the families found;
//! - `split` (optional): `"train"` (default) or `"held_out"`.
//!
//! Unknown keys are errors (a typo would otherwise be a silently ignored field).

use super::format::{BETAS, DatasetWriter, Header, LayoutInfo, Manifest, VariantInfo};
use super::{Sample, SynthError, VertexSelection};
use crate::body::{BODY_POSE_JOINTS, Body, BodyParams, canonical_frame};
use crate::bvh::TriangleBvh;
use crate::features::exact;
use crate::scene::Scene;
use crate::sdf::Sdf;
use glam::{Quat, Vec3};
use serde::Deserialize;
use std::path::Path;

/// One frame of real data.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The body's parameters in the scene's world frame.
    pub params: BodyParams,
    /// The frame's family name.
    pub family: String,
    /// Whether it belongs to the held-out split.
    pub held_out: bool,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum PoseField {
    Triples(Vec<[f32; 3]>),
    Flat(Vec<f32>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Record {
    #[serde(default)]
    betas: Vec<f32>,
    #[serde(default)]
    expression: Vec<f32>,
    global_orient: [f32; 3],
    transl: [f32; 3],
    body_pose: PoseField,
    #[serde(default)]
    jaw_pose: Option<[f32; 3]>,
    #[serde(default)]
    leye_pose: Option<[f32; 3]>,
    #[serde(default)]
    reye_pose: Option<[f32; 3]>,
    #[serde(default)]
    left_hand_pose: Vec<[f32; 3]>,
    #[serde(default)]
    right_hand_pose: Vec<[f32; 3]>,
    #[serde(default)]
    family: Option<String>,
    #[serde(default)]
    split: Option<String>,
}

impl Record {
    fn into_frame(self) -> Result<Frame, String> {
        let pose: Vec<Vec3> = match self.body_pose {
            PoseField::Triples(t) => t.into_iter().map(Vec3::from).collect(),
            PoseField::Flat(f) if f.len() % 3 == 0 => {
                f.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect()
            }
            PoseField::Flat(f) => {
                return Err(format!("`body_pose` has {} numbers, expected 63", f.len()));
            }
        };
        if pose.len() != BODY_POSE_JOINTS {
            return Err(format!(
                "`body_pose` has {} rotations, expected {BODY_POSE_JOINTS}",
                pose.len()
            ));
        }
        if self.betas.len() > BETAS {
            return Err(format!(
                "`betas` has {} values, at most {BETAS} are stored",
                self.betas.len()
            ));
        }
        let v = |o: Option<[f32; 3]>| o.map(Vec3::from).unwrap_or(Vec3::ZERO);
        let params = BodyParams {
            betas: self.betas,
            expression: self.expression,
            global_orient: Vec3::from(self.global_orient),
            transl: Vec3::from(self.transl),
            body_pose: std::array::from_fn(|j| pose[j]),
            jaw_pose: v(self.jaw_pose),
            leye_pose: v(self.leye_pose),
            reye_pose: v(self.reye_pose),
            left_hand_pose: self.left_hand_pose.into_iter().map(Vec3::from).collect(),
            right_hand_pose: self.right_hand_pose.into_iter().map(Vec3::from).collect(),
        };
        params.validate(BETAS, usize::MAX).map_err(|e| e.to_string())?;
        let held_out = match self.split.as_deref() {
            None | Some("train") => false,
            Some("held_out") => true,
            Some(other) => {
                return Err(format!("`split` is {other:?}: \"train\" or \"held_out\""));
            }
        };
        let family = self.family.unwrap_or_else(|| "real".into());
        if family.trim().is_empty() {
            return Err("`family` is empty".into());
        }
        Ok(Frame { params, family, held_out })
    }
}

/// Reads a frames file (JSON lines, see the module docs); errors name the file and the line.
pub fn read_frames(path: &Path) -> Result<Vec<Frame>, SynthError> {
    let text = std::fs::read_to_string(path).map_err(|e| SynthError::Io {
        path: path.to_path_buf(),
        problem: format!("cannot read: {e}"),
    })?;
    let mut frames = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let err =
            |problem: String| SynthError::Frames { path: path.to_path_buf(), line: k + 1, problem };
        let record: Record =
            serde_json::from_str(line).map_err(|e| err(format!("not a frame record: {e}")))?;
        frames.push(record.into_frame().map_err(err)?);
    }
    if frames.is_empty() {
        return Err(SynthError::Frames {
            path: path.to_path_buf(),
            line: 0,
            problem: "no frames".into(),
        });
    }
    Ok(frames)
}

/// Converts frames fitted in a +Z-up frame (PROX, Blender) into the world frame, as
/// `Scene::import` with `UpAxis::Z` converts their scene: the whole posed body turns by
/// [`crate::frame::world_from_z_up`]. The global orientation turns about the pelvis joint, so the
/// translation changes by where the turn takes the shaped rest pelvis.
pub fn frames_from_z_up(body: &dyn Body, frames: &mut [Frame]) -> Result<(), SynthError> {
    let r = Quat::from_mat3(&crate::frame::world_from_z_up());
    for f in frames {
        let rest = BodyParams { betas: f.params.betas.clone(), ..Default::default() };
        let pelvis = body.pose(&rest)?.body_joints[0];
        f.params.global_orient =
            super::axis_angle(r * Quat::from_scaled_axis(f.params.global_orient));
        f.params.transl = r * (pelvis + f.params.transl) - pelvis;
    }
    Ok(())
}

/// Frames turned into samples, ready to write.
#[derive(Debug, Clone, PartialEq)]
pub struct Imported {
    /// The samples (family ids index `families`; one variant per family, one layout).
    pub samples: Vec<Sample>,
    /// The family names, in id order (order of first appearance).
    pub families: Vec<String>,
    /// The layout's name (the scene's file stem).
    pub scene_name: String,
}

/// Computes the feature maps of real frames in a labelled scene with the code inference uses
/// ([`exact`]: BVH distances and classes, the scene's SDF for the sign) and stores the selected
/// vertices in the canonical frame, as the generator does. `progress` gets the fraction done and
/// returns `false` to cancel.
pub fn import_frames(
    body: &dyn Body,
    selection: &VertexSelection,
    frames: &[Frame],
    scene: &Scene,
    bvh: &TriangleBvh,
    sdf: &Sdf,
    progress: &(dyn Fn(f32) -> bool + Sync),
) -> Result<Imported, SynthError> {
    selection.validate(body.vertex_count())?;
    if frames.is_empty() {
        return Err(SynthError::Settings("no frames to import".into()));
    }
    let mut families: Vec<String> = Vec::new();
    let mut samples = Vec::with_capacity(frames.len());
    for (k, f) in frames.iter().enumerate() {
        let family = match families.iter().position(|x| *x == f.family) {
            Some(i) => i,
            None => {
                families.push(f.family.clone());
                families.len() - 1
            }
        };
        if families.len() > 256 {
            return Err(SynthError::Settings("more than 256 families".into()));
        }
        let posed = body.pose(&f.params)?;
        let selected: Vec<Vec3> =
            selection.indices.iter().map(|&i| posed.vertices[i as usize]).collect();
        let features = exact(&selected, scene, bvh, sdf);
        let frame = canonical_frame(f.params.global_orient, posed.body_joints[0]);
        let mut params = f.params.clone();
        params.betas.resize(BETAS, 0.0);
        samples.push(Sample {
            index: k as u64,
            family: family as u8,
            variant: family as u16,
            layout: 0,
            split: f.held_out as u8,
            params,
            vertices: selected.iter().map(|v| frame.transform_point3(*v)).collect(),
            features,
        });
        if !progress((k + 1) as f32 / frames.len() as f32) {
            return Err(SynthError::Cancelled);
        }
    }
    let scene_name = scene
        .path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "scene".into());
    Ok(Imported { samples, families, scene_name })
}

impl Imported {
    /// Writes the samples as a dataset (shards of `shard_size`, then the manifest). `body` is
    /// the body model's name, `source` goes into the manifest's `generator`.
    pub fn write(
        &self,
        out: &Path,
        body: &str,
        selection: &VertexSelection,
        shard_size: usize,
        source: serde_json::Value,
    ) -> Result<Manifest, SynthError> {
        if shard_size == 0 {
            return Err(SynthError::Settings("shard_size must be at least 1".into()));
        }
        let mut writer = DatasetWriter::create(out, selection.indices.len())?;
        for chunk in self.samples.chunks(shard_size) {
            writer.shard(chunk)?;
        }
        writer.finish(Header {
            body: body.to_string(),
            selection: selection.clone(),
            families: self.families.clone(),
            variants: self
                .families
                .iter()
                .map(|f| VariantInfo {
                    name: f.clone(),
                    family: f.clone(),
                    pose: String::new(),
                    mirrored: false,
                    held_out: false,
                })
                .collect(),
            layouts: vec![LayoutInfo {
                name: self.scene_name.clone(),
                family: String::new(),
                held_out: false,
                description: "a real, labelled scene".into(),
            }],
            split_rule: "split as given per frame (`split` in the frames file, train by default)"
                .into(),
            generator: source,
            stats: serde_json::Value::Null,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::DefaultBody;

    #[test]
    fn z_up_frames_pose_the_turned_body() {
        let body = DefaultBody::bundled().unwrap();
        let mut params = BodyParams {
            betas: vec![0.8, -0.4],
            global_orient: Vec3::new(0.3, -0.5, 1.1),
            transl: Vec3::new(1.0, 2.0, 0.5),
            ..Default::default()
        };
        params.body_pose[0] = Vec3::new(-0.6, 0.1, 0.0);
        let z_up = body.pose(&params).unwrap();
        let mut frames = [Frame { params, family: "x".into(), held_out: false }];
        frames_from_z_up(&body, &mut frames).unwrap();
        let world = body.pose(&frames[0].params).unwrap();
        for (a, b) in z_up.vertices.iter().zip(&world.vertices) {
            assert!((crate::frame::z_up_to_world(*a) - *b).length() < 1e-4, "{a} {b}");
        }
    }
}
