//! Body regions (head, back, buttocks, thighs, feet, hands, ...) per vertex, for building supports
//! around a posed body and for checking that its contacts make sense.
//!
//! A vertex belongs to the bone it is nearest to in the zero-shape T-pose (the 22 SMPL-X body
//! joints give the bones; the head, hands and toes get a short bone past their joint), which needs
//! nothing but [`Body::pose`] and so works for any body model. The torso and the pelvis are split
//! front/back by the side of their bone a vertex lies on (the T-pose faces +Z).

use crate::body::{Body, BodyError, BodyParams};
use crate::math::closest_on_segment;
use glam::Vec3;

/// A body region.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Region {
    /// The head and the neck.
    Head,
    /// The chest, belly and the front of the shoulders.
    TorsoFront,
    /// The back and the back of the shoulders.
    TorsoBack,
    /// The front of the pelvis (groin, lower belly).
    PelvisFront,
    /// The back of the pelvis: buttocks and lower back.
    Buttocks,
    /// Hip to knee.
    Thigh,
    /// Knee to ankle, knees included.
    Shin,
    /// Ankle to toes.
    Foot,
    /// Shoulder to elbow.
    UpperArm,
    /// Elbow to wrist.
    Forearm,
    /// Wrist to fingertips.
    Hand,
}

impl Region {
    /// Every region, in declaration order.
    pub const ALL: [Region; 11] = [
        Region::Head,
        Region::TorsoFront,
        Region::TorsoBack,
        Region::PelvisFront,
        Region::Buttocks,
        Region::Thigh,
        Region::Shin,
        Region::Foot,
        Region::UpperArm,
        Region::Forearm,
        Region::Hand,
    ];

    /// The regions a seated body rests on.
    pub const SEAT: [Region; 3] = [Region::Buttocks, Region::Thigh, Region::PelvisFront];
    /// The regions of the back a backrest or a wall touches.
    pub const BACK: [Region; 3] = [Region::TorsoBack, Region::Buttocks, Region::Head];
    /// The trunk and thighs, what a lying body rests on.
    pub const TRUNK: [Region; 5] = [
        Region::TorsoBack,
        Region::TorsoFront,
        Region::Buttocks,
        Region::PelvisFront,
        Region::Thigh,
    ];

    /// A short lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Region::Head => "head",
            Region::TorsoFront => "torso_front",
            Region::TorsoBack => "torso_back",
            Region::PelvisFront => "pelvis_front",
            Region::Buttocks => "buttocks",
            Region::Thigh => "thigh",
            Region::Shin => "shin",
            Region::Foot => "foot",
            Region::UpperArm => "upper_arm",
            Region::Forearm => "forearm",
            Region::Hand => "hand",
        }
    }
}

/// The region and side of every vertex of a body.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyRegions {
    /// The region of each vertex.
    pub region: Vec<Region>,
    /// Whether each vertex is on the body's left (+X in the T-pose).
    pub left: Vec<bool>,
}

impl BodyRegions {
    /// The vertices of any of `regions`.
    pub fn vertices_in(&self, regions: &[Region]) -> Vec<usize> {
        (0..self.region.len()).filter(|&i| regions.contains(&self.region[i])).collect()
    }
}

/// The regions of a body's vertices (see the module docs).
pub fn body_regions(body: &dyn Body) -> Result<BodyRegions, BodyError> {
    let posed = body.pose(&BodyParams::default())?;
    let j = &posed.body_joints;
    if j.len() < 22 {
        return Err(BodyError::Params(format!("{} body joints, expected 22", j.len())));
    }
    // a hand bone along the forearm (straight down should the forearm have no length)
    let hand = |w: usize, e: usize| j[w] + (j[w] - j[e]).try_normalize().unwrap_or(-Vec3::Y) * 0.17;
    let split = |front: Region, back: Region| (front, Some(back));
    let one = |r: Region| (r, None);
    let bones: Vec<(Vec3, Vec3, (Region, Option<Region>))> = vec![
        (j[0], j[1], split(Region::PelvisFront, Region::Buttocks)),
        (j[0], j[2], split(Region::PelvisFront, Region::Buttocks)),
        (j[0], j[3], split(Region::PelvisFront, Region::Buttocks)),
        (j[1], j[4], one(Region::Thigh)),
        (j[2], j[5], one(Region::Thigh)),
        (j[4], j[7], one(Region::Shin)),
        (j[5], j[8], one(Region::Shin)),
        (j[7], j[10], one(Region::Foot)),
        (j[8], j[11], one(Region::Foot)),
        (j[10], j[10] + Vec3::Z * 0.07, one(Region::Foot)),
        (j[11], j[11] + Vec3::Z * 0.07, one(Region::Foot)),
        (j[3], j[6], split(Region::TorsoFront, Region::TorsoBack)),
        (j[6], j[9], split(Region::TorsoFront, Region::TorsoBack)),
        (j[9], j[12], split(Region::TorsoFront, Region::TorsoBack)),
        (j[9], j[13], split(Region::TorsoFront, Region::TorsoBack)),
        (j[9], j[14], split(Region::TorsoFront, Region::TorsoBack)),
        (j[13], j[16], split(Region::TorsoFront, Region::TorsoBack)),
        (j[14], j[17], split(Region::TorsoFront, Region::TorsoBack)),
        (j[12], j[15], one(Region::Head)),
        (j[15], j[15] + Vec3::Y * 0.12, one(Region::Head)),
        (j[16], j[18], one(Region::UpperArm)),
        (j[17], j[19], one(Region::UpperArm)),
        (j[18], j[20], one(Region::Forearm)),
        (j[19], j[21], one(Region::Forearm)),
        (j[20], hand(20, 18), one(Region::Hand)),
        (j[21], hand(21, 19), one(Region::Hand)),
    ];
    let centre_x = j[0].x;
    let mut region = Vec::with_capacity(posed.vertices.len());
    let mut left = Vec::with_capacity(posed.vertices.len());
    for v in &posed.vertices {
        let mut best = (f32::INFINITY, Region::Head);
        for (a, b, (front, back)) in &bones {
            let c = closest_on_segment(*v, *a, *b);
            let d = (*v - c).length_squared();
            if d < best.0 {
                let r = match back {
                    Some(back) if v.z < c.z => *back,
                    _ => *front,
                };
                best = (d, r);
            }
        }
        region.push(best.1);
        left.push(v.x > centre_x);
    }
    Ok(BodyRegions { region, left })
}
