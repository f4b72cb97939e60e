//! Motion capture frames retargeted onto the 22 SMPL-X body joints, by joint name.
//!
//! A frame's joints are placed by forward kinematics ([`Bvh::positions`]); then, from the
//! pelvis down the body's tree, every body joint is turned so that its bone points where the
//! capture's bone points (the shortest turn from where the parent carried it), and the pelvis
//! takes the frame of the capture's hips (left to right across the thighs, up the spine). Only
//! directions are used, so the capture's units, bone lengths and rest pose do not matter; a
//! bone's twist about its own axis is not recovered (forearm roll, for one), which moves no
//! joint.
//!
//! ## Joint names
//! Names are compared lower-cased, without a namespace before `:` (`mixamorig:`), the prefixes
//! `cc_base_`, `bip01`/`bip001`, and without `_`, `.`, `-` and spaces. Each body joint accepts
//! these names, with the side as a prefix (`left`, `l`) or a suffix (`l`, `left`):
//!
//! | body joint | names (left side shown) | CMU | Mixamo |
//! | --- | --- | --- | --- |
//! | pelvis | `hips`, `hip`, `pelvis` | `Hips` | `mixamorig:Hips` |
//! | left_hip | `leftupleg`, `lthigh`, `thighl`, `upperlegl`, `lefthip` | `LeftUpLeg` | `mixamorig:LeftUpLeg` |
//! | left_knee | `leftleg`, `lcalf`, `lshin`, `lowerlegl`, `leftknee` | `LeftLeg` | `mixamorig:LeftLeg` |
//! | left_ankle | `leftfoot`, `footl`, `leftankle` | `LeftFoot` | `mixamorig:LeftFoot` |
//! | left_foot (optional) | `lefttoebase`, `lefttoe`, `balll`, `toel` | `LeftToeBase` | `mixamorig:LeftToeBase` |
//! | left_collar (optional) | `leftshoulder`, `lclavicle`, `claviclel`, `lcollar` | `LeftShoulder` | `mixamorig:LeftShoulder` |
//! | left_shoulder | `leftarm`, `lupperarm`, `upperarml`, `lshldr` | `LeftArm` | `mixamorig:LeftArm` |
//! | left_elbow | `leftforearm`, `lforearm`, `lowerarml`, `lelbow` | `LeftForeArm` | `mixamorig:LeftForeArm` |
//! | left_wrist | `lefthand`, `lhand`, `handl`, `lwrist` | `LeftHand` | `mixamorig:LeftHand` |
//! | neck (optional) | `neck`, `neck1`, `necktwist01` | `Neck` | `mixamorig:Neck` |
//! | head | `head` | `Head` | `mixamorig:Head` |
//!
//! The spine joints (spine1 to spine3, and the neck when none is named) are read off the
//! capture's chain from the hips to the neck at the body's own proportions, so a rig with one
//! spine bone or five retargets alike. A skeleton without one of the required joints is refused
//! with the list of those it could not map.

use super::Pose;
use super::bvh::Bvh;
use crate::body::{Body, BodyParams, SMPLX_BODY_PARENTS};
use glam::{Mat3, Quat, Vec3};
use std::path::{Path, PathBuf};

/// An error retargeting a frame; it names the file.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {problem}")]
pub struct RetargetError {
    /// The capture file.
    pub path: PathBuf,
    /// What is wrong.
    pub problem: String,
}

/// The capture's up axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CaptureUp {
    /// +Y up (the BVH convention: CMU, Mixamo, Blender's BVH export).
    #[default]
    Y,
    /// +Z up.
    Z,
}

/// Which capture joint plays each role (indices into [`Bvh::joints`]).
#[derive(Debug, Clone, PartialEq)]
pub struct JointMap {
    /// The body joint's name and the capture joint mapped to it.
    pub roles: Vec<(&'static str, Option<usize>)>,
}

/// Body joints (SMPL-X names) that a capture must have.
const REQUIRED: [&str; 14] = [
    "pelvis",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "head",
];

/// Body joints a capture may have.
const OPTIONAL: [&str; 5] = ["neck", "left_foot", "right_foot", "left_collar", "right_collar"];

/// The names (normalised, side-less) each sided role accepts.
fn sided_bases(role: &str) -> &'static [&'static str] {
    match role {
        "hip" => &["upleg", "thigh", "upperleg", "hip"],
        "knee" => &["leg", "calf", "shin", "lowerleg", "knee"],
        "ankle" => &["foot", "ankle"],
        "foot" => &["toebase", "toe", "ball", "toebasesharebone"],
        "collar" => &["shoulder", "clavicle", "collar"],
        "shoulder" => &["arm", "upperarm", "shldr"],
        "elbow" => &["forearm", "lowerarm", "elbow"],
        "wrist" => &["hand", "wrist"],
        _ => &[],
    }
}

/// A joint name lower-cased, without namespace, rig prefixes and separators.
pub fn normalise(name: &str) -> String {
    let tail = name.rsplit(':').next().unwrap_or(name).to_ascii_lowercase();
    let mut s: String =
        tail.chars().filter(|c| !matches!(c, '_' | '.' | '-' | ' ')).collect::<String>();
    for prefix in ["ccbase", "bip001", "bip01"] {
        if let Some(rest) = s.strip_prefix(prefix) {
            s = rest.to_string();
        }
    }
    s
}

/// The names a body joint accepts, normalised.
fn accepted(role: &str) -> Vec<String> {
    match role {
        "pelvis" => vec!["hips".into(), "hip".into(), "pelvis".into()],
        "head" => vec!["head".into()],
        "neck" => vec!["neck".into(), "neck1".into(), "necktwist01".into()],
        _ => {
            let (side, part) = role.split_once('_').unwrap_or(("", role));
            let short = &side[..1];
            sided_bases(part)
                .iter()
                .flat_map(|b| {
                    [
                        format!("{side}{b}"),
                        format!("{short}{b}"),
                        format!("{b}{short}"),
                        format!("{b}{side}"),
                    ]
                })
                .collect()
        }
    }
}

impl JointMap {
    /// Maps the body's joints onto a capture's by name; a required joint with no match is an
    /// error listing every one missing. The neck may be missing: it is then read off the spine.
    pub fn of(bvh: &Bvh, path: &Path) -> Result<JointMap, RetargetError> {
        let names: Vec<String> = bvh.joints.iter().map(|j| normalise(&j.name)).collect();
        let find = |role: &str| -> Option<usize> {
            // the first name in the list's order wins, then the first joint in the file's
            accepted(role).iter().find_map(|a| names.iter().position(|n| n == a))
        };
        let mut roles: Vec<(&'static str, Option<usize>)> =
            REQUIRED.iter().chain(OPTIONAL.iter()).map(|r| (*r, find(r))).collect();
        // a role mapped to a joint another role already holds is a naming clash: keep the first
        let mut used = std::collections::HashSet::new();
        for (_, j) in roles.iter_mut() {
            if let Some(i) = *j
                && !used.insert(i)
            {
                *j = None;
            }
        }
        let missing: Vec<&str> = roles
            .iter()
            .filter(|(r, j)| j.is_none() && REQUIRED.contains(r))
            .map(|(r, _)| *r)
            .collect();
        if !missing.is_empty() {
            let all: Vec<&str> = bvh.joints.iter().map(|j| j.name.as_str()).collect();
            return Err(RetargetError {
                path: path.to_path_buf(),
                problem: format!(
                    "the skeleton has no joint for {} (its joints: {}); see the name table in \
                     posa::pose::retarget",
                    missing.join(", "),
                    all.join(", ")
                ),
            });
        }
        Ok(JointMap { roles })
    }

    fn get(&self, role: &str) -> Option<usize> {
        self.roles.iter().find(|(r, _)| *r == role).and_then(|(_, j)| *j)
    }
}

/// The turn taking direction `from` onto `to` (both non-zero).
fn turn(from: Vec3, to: Vec3) -> Quat {
    match (from.try_normalize(), to.try_normalize()) {
        (Some(a), Some(b)) => Quat::from_rotation_arc(a, b),
        _ => Quat::IDENTITY,
    }
}

/// An orthonormal frame from a left-to-right axis and an up axis (Gram-Schmidt on the up).
fn axes(across: Vec3, up: Vec3) -> Option<Quat> {
    let x = across.try_normalize()?;
    let y = (up - x * up.dot(x)).try_normalize()?;
    Some(Quat::from_mat3(&Mat3::from_cols(x, y, x.cross(y))))
}

/// Retargets frame `frame` of a capture onto `body` as a pose named `name` of the library's
/// format: the rotations of its 21 body joints and its global orientation, without the heading
/// (a pose from a library is turned by whoever places it), so that the body faces +Z where it
/// stands and keeps its tilt where it lies. Its family is left empty for the caller.
pub fn pose_from_frame(
    bvh: &Bvh,
    map: &JointMap,
    frame: usize,
    up: CaptureUp,
    body: &dyn Body,
    path: &Path,
    name: &str,
) -> Result<Pose, RetargetError> {
    let err = |problem: String| RetargetError { path: path.to_path_buf(), problem };
    let (raw, ends) = bvh.positions(frame).ok_or_else(|| {
        err(format!("frame {frame} does not exist: the file has {} frames", bvh.frames.len()))
    })?;
    let conv = |p: Vec3| match up {
        CaptureUp::Y => p,
        CaptureUp::Z => Vec3::new(p.x, p.z, -p.y),
    };
    let pos: Vec<Vec3> = raw.into_iter().map(conv).collect();
    let ends: Vec<Option<Vec3>> = ends.into_iter().map(|e| e.map(conv)).collect();
    let at = |role: &str| map.get(role).map(|i| pos[i]);
    let must = |role: &str| at(role).ok_or_else(|| err(format!("no joint for {role}")));
    let rest = body.pose(&BodyParams::default()).map_err(|e| err(e.to_string()))?;
    let r = &rest.body_joints;
    if r.len() < 22 {
        return Err(err("the body has fewer than 22 body joints".into()));
    }
    let pelvis = must("pelvis")?;
    let (lhip, rhip) = (must("left_hip")?, must("right_hip")?);
    // the neck base: the named neck, else the joint the upper arms hang from
    let neck = match at("neck") {
        Some(n) => n,
        None => {
            let arm = map.get("left_shoulder").and_then(|i| bvh.joints[i].parent);
            let collar = arm.and_then(|c| bvh.joints[c].parent);
            collar.or(arm).map(|i| pos[i]).ok_or_else(|| err("no neck and no spine".into()))?
        }
    };
    // the spine chain from the hips to the neck, read at the body's proportions
    let chain: Vec<Vec3> = {
        let start = map.get("pelvis");
        let end = map.get("neck").or_else(|| {
            map.get("left_shoulder")
                .and_then(|i| bvh.joints[i].parent)
                .and_then(|c| bvh.joints[c].parent)
        });
        let mut c = vec![neck];
        let mut j = end.and_then(|e| bvh.joints[e].parent);
        while let Some(i) = j {
            if Some(i) == start {
                break;
            }
            c.push(pos[i]);
            j = bvh.joints[i].parent;
        }
        c.push(pelvis);
        c.reverse();
        c
    };
    let spine_at = |fraction: f32| -> Vec3 {
        let lengths: Vec<f32> = chain.windows(2).map(|w| (w[1] - w[0]).length()).collect();
        let total: f32 = lengths.iter().sum();
        if total <= 0.0 {
            return pelvis.lerp(neck, fraction);
        }
        let mut left = fraction * total;
        for (k, l) in lengths.iter().enumerate() {
            if left <= *l || k + 1 == lengths.len() {
                return chain[k].lerp(chain[k + 1], (left / l.max(1e-9)).min(1.0));
            }
            left -= l;
        }
        neck
    };
    // the body's spine proportions: pelvis, spine1, spine2, spine3, neck
    let body_chain = [r[0], r[3], r[6], r[9], r[12]];
    let seg: Vec<f32> = body_chain.windows(2).map(|w| (w[1] - w[0]).length()).collect();
    let total: f32 = seg.iter().sum::<f32>().max(1e-6);
    let frac = |k: usize| seg[..k].iter().sum::<f32>() / total;
    let mut target: [Option<Vec3>; 22] = [None; 22];
    target[0] = Some(pelvis);
    target[3] = Some(spine_at(frac(1)));
    target[6] = Some(spine_at(frac(2)));
    target[9] = Some(spine_at(frac(3)));
    target[12] = Some(neck);
    for (k, role) in crate::body::SMPLX_BODY_JOINTS.iter().enumerate() {
        if target[k].is_none() {
            target[k] = at(role);
        }
    }
    // toes: the named toe, else the ankle's end site
    for (toe, ankle) in [(10, "left_ankle"), (11, "right_ankle")] {
        if target[toe].is_none() {
            target[toe] = map.get(ankle).and_then(|i| ends[i]);
        }
    }
    // the tip beyond a joint with no body child: its end site, else its children's mean
    let tip = |role: &str| -> Option<Vec3> {
        let i = map.get(role)?;
        if let Some(e) = ends[i] {
            return Some(e);
        }
        let kids: Vec<Vec3> = (0..bvh.joints.len())
            .filter(|&k| bvh.joints[k].parent == Some(i))
            .map(|k| pos[k])
            .collect();
        (!kids.is_empty()).then(|| kids.iter().copied().sum::<Vec3>() / kids.len() as f32)
    };
    // the pelvis: across the thighs, up its own spine bone (not to the neck, which a bent
    // back tips forward)
    let spine1 = target[3].unwrap_or(neck);
    let g_pelvis = match (axes(lhip - rhip, spine1 - pelvis), axes(r[1] - r[2], r[3] - r[0])) {
        (Some(capture), Some(rest_frame)) => capture * rest_frame.inverse(),
        _ => return Err(err(format!("frame {frame}: the hips or the spine have no length"))),
    };
    // each joint's bone: (joint, child joint or tip, rest direction)
    let bone = |k: usize| -> Option<(Vec3, Vec3)> {
        let child = match k {
            1 => 4,
            2 => 5,
            3 => 6,
            4 => 7,
            5 => 8,
            6 => 9,
            7 => 10,
            8 => 11,
            9 => 12,
            12 => 15,
            13 => 16,
            14 => 17,
            16 => 18,
            17 => 19,
            18 => 20,
            19 => 21,
            // head: up; wrists: on along the straight T-pose arm
            // the head's own end site only: rigs hang eyes and jaws from the head, whose
            // mean would tip it back
            15 => {
                let end = ends[map.get("head")?]?;
                return Some((end - target[15]?, Vec3::Y));
            }
            20 => return Some((tip("left_wrist")? - target[20]?, r[20] - r[18])),
            21 => return Some((tip("right_wrist")? - target[21]?, r[21] - r[19])),
            _ => return None,
        };
        // the collars: from the collar joint, or from the neck base when the rig has none
        let from = match k {
            13 | 14 => target[k].unwrap_or(neck),
            _ => target[k]?,
        };
        Some((target[child]? - from, r[child] - r[k]))
    };
    // the chest (spine3) holds the neck and both collars: its twist about the spine moves the
    // shoulders, so it takes a frame too (across the collars, or the upper arms where the rig's
    // collars start on the spine, up to the neck)
    let across = match (target[13], target[14]) {
        (Some(l), Some(r)) if (l - r).length() > 0.05 * (neck - pelvis).length() => l - r,
        _ => must("left_shoulder")? - must("right_shoulder")?,
    };
    let rest_across = if target[13].is_some() && target[14].is_some() && across != Vec3::ZERO {
        r[13] - r[14]
    } else {
        r[16] - r[17]
    };
    let chest = target[9].unwrap_or(neck);
    let g_chest = axes(across, neck - chest)
        .zip(axes(rest_across, r[12] - r[9]))
        .map(|(capture, rest_frame)| capture * rest_frame.inverse());
    let mut world = [Quat::IDENTITY; 22];
    world[0] = g_pelvis;
    let mut body_pose = [Vec3::ZERO; 21];
    for k in 1..22 {
        let parent = world[SMPLX_BODY_PARENTS[k] as usize];
        world[k] = match (k, g_chest, bone(k)) {
            (9, Some(g), _) => g,
            (_, _, Some((capture, rest_dir))) => turn(parent * rest_dir, capture) * parent,
            _ => parent,
        };
        let local = (parent.inverse() * world[k]).normalize();
        body_pose[k - 1] = local.to_scaled_axis();
    }
    // drop the heading: the body faces +Z (or, lying, has its head towards +Z)
    let forward = g_pelvis * Vec3::Z;
    let heading_dir = if forward.y.abs() < 0.7 { forward } else { g_pelvis * Vec3::Y };
    let yaw = heading_dir.x.atan2(heading_dir.z);
    let orient = (Quat::from_rotation_y(-yaw) * g_pelvis).normalize();
    if !body_pose.iter().all(|v| v.is_finite()) || !orient.is_finite() {
        return Err(err(format!("frame {frame}: the retarget is not finite")));
    }
    let file = path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    Ok(Pose {
        name: name.to_string(),
        family: String::new(),
        description: format!("Frame {frame} of {file}, retargeted from motion capture."),
        global_orient: orient.to_scaled_axis(),
        body_pose,
    })
}
