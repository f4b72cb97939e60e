//! What kind of pose a body holds (sitting, lying, standing, on the floor), read from its joints
//! so that any pose has one (the library's, one imported from motion capture, a fitted scan),
//! and the main joints that reports and exports carry.

use crate::body::{PosedBody, smplx_joint_index};
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// The use a pose makes of a room.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Category {
    /// Sitting on a seat (pelvis well above the feet, thighs forward).
    Sit,
    /// Lying (the trunk level).
    Lie,
    /// On the floor: sitting on it or kneeling.
    Floor,
    /// On the feet: standing, walking, leaning, reaching.
    Stand,
}

impl Category {
    /// The category of a posed body, from its joints and lowest point:
    /// - the trunk (pelvis to neck) within 57 degrees of level: [`Category::Lie`] with the
    ///   pelvis under 0.35 m above the lowest point; higher, the body bends over its feet:
    ///   [`Category::Stand`] with the pelvis over 0.6 m and the knees off the ground (bending
    ///   at the waist; under 0.75 m with a wrist within 0.25 m of the ground it is on all fours), else
    ///   [`Category::Floor`] (a crouch, or on hands and knees);
    /// - the pelvis under 0.3 m above the lowest point, a knee under 0.15 m (kneeling on one or
    ///   both), or the pelvis under 0.5 m and within 0.12 m of the ankles across (a squat, its
    ///   weight over the feet): [`Category::Floor`];
    /// - the pelvis over 0.72 m above the lowest point: [`Category::Stand`];
    /// - else [`Category::Sit`].
    pub fn of(posed: &PosedBody) -> Category {
        let j = |n: &str| smplx_joint_index(n).and_then(|i| posed.body_joints.get(i).copied());
        let (Some(pelvis), Some(neck)) = (j("pelvis"), j("neck")) else {
            return Category::Stand;
        };
        let lowest = posed.vertices.iter().map(|v| v.y).fold(f32::INFINITY, f32::min);
        // a degenerate trunk (neck on the pelvis) reads as upright
        let trunk = (neck - pelvis).try_normalize().unwrap_or(Vec3::Y);
        let hp = pelvis.y - lowest;
        // the lower knee: kneeling on one knee is on the floor as much as on two
        let knee = match (j("left_knee"), j("right_knee")) {
            (Some(l), Some(r)) => l.y.min(r.y) - lowest,
            _ => f32::INFINITY,
        };
        // a hand at the ground: on all fours when the pelvis is low enough for it
        let hand_down =
            ["left_wrist", "right_wrist"].iter().filter_map(|w| j(w)).any(|w| w.y - lowest < 0.25);
        if trunk.y < 0.55 {
            return if hp < 0.35 {
                Category::Lie
            } else if hp > 0.6 && knee >= 0.15 && !(hp < 0.75 && hand_down) {
                Category::Stand
            } else {
                Category::Floor
            };
        }
        // a squat holds its weight over the feet; a sitter's pelvis rests behind them on a seat
        let over_feet = match (j("left_ankle"), j("right_ankle")) {
            (Some(l), Some(r)) => {
                let d = pelvis - (l + r) * 0.5;
                d.x.hypot(d.z) < 0.12
            }
            _ => false,
        };
        if hp < 0.3 || knee < 0.15 || (hp < 0.5 && over_feet) {
            Category::Floor
        } else if hp > 0.72 {
            Category::Stand
        } else {
            Category::Sit
        }
    }

    /// The category a pose library family names, if it names one.
    pub fn of_family(family: &str) -> Option<Category> {
        Some(match family {
            "sitting" => Category::Sit,
            "lying" => Category::Lie,
            "sitting_floor" | "kneeling" | "crouching" => Category::Floor,
            "standing" | "walking" | "leaning" | "reaching" => Category::Stand,
            _ => return None,
        })
    }

    /// Its name, as reports print it.
    pub fn name(self) -> &'static str {
        match self {
            Category::Sit => "sit",
            Category::Lie => "lie",
            Category::Floor => "floor",
            Category::Stand => "stand",
        }
    }
}

/// The main joints of a placed body, in world metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Joints {
    /// The pelvis joint.
    pub pelvis: [f32; 3],
    /// The head joint.
    pub head: [f32; 3],
    /// The left wrist.
    pub left_hand: [f32; 3],
    /// The right wrist.
    pub right_hand: [f32; 3],
    /// The left ankle.
    pub left_foot: [f32; 3],
    /// The right ankle.
    pub right_foot: [f32; 3],
    /// The unit direction the body faces, level (x, z).
    pub facing: [f32; 2],
}

impl Joints {
    /// The joints of a posed body (SMPL-X's 22 body joints).
    pub fn of(posed: &PosedBody) -> Joints {
        let j = |n: &str| {
            smplx_joint_index(n)
                .and_then(|i| posed.body_joints.get(i).copied())
                .unwrap_or(Vec3::ZERO)
        };
        // the body's left is +X and it faces +Z at rest: forward = left x up
        let left = j("left_hip") - j("right_hip");
        let f = left.cross(Vec3::Y);
        let facing = glam::Vec2::new(f.x, f.z).normalize_or_zero();
        Joints {
            pelvis: j("pelvis").into(),
            head: j("head").into(),
            left_hand: j("left_wrist").into(),
            right_hand: j("right_wrist").into(),
            left_foot: j("left_ankle").into(),
            right_foot: j("right_ankle").into(),
            facing: facing.into(),
        }
    }
}
