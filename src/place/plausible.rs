//! The judge of plausible use: whether a person placed in a pose uses the room as a person
//! would. Non-collision and contact say nothing about that (a sitter perched on an armrest
//! touches and penetrates nothing). One documented rule per pose category, read from the
//! room's surfaces ([`Affordances`]) and the body's main joints:
//!
//! - **sit**: the surface under the pelvis (within 0.35 m; a seat's outline counts 10 cm wider,
//!   as the joint lies forward of the buttocks) is a seat, never a table, a ledge
//!   (an armrest, a back's top) or the floor; where the seat has a backrest, the person faces
//!   away from it (within 60 degrees) and the pelvis is within 0.45 m of it (sitting back into
//!   the seat), or, on a seat deeper than the body's legs allow, sits as far back as they do:
//!   the rearmost point of the lower legs (the body below the seat top by
//!   [`CALF_DEPTH`](super::anchors::CALF_DEPTH)) hangs within [`CALF_SLACK`] in front of the
//!   seat's front edge (only [`judge`], which has the vertices, sees the legs).
//! - **lie**: the surface under the pelvis is a bed, or a seat long enough to lie on (a sofa);
//!   the head lies over that surface too (within 0.15 m of its outline), and the feet (within
//!   0.2 m); the trunk runs along its long axis (within 30 degrees, [`LIE_ALIGNMENT`]); and
//!   where the pillows or the headboard mark a head end, the head is towards it. In a room with
//!   no bed and no sofa long enough ([`LIE_LENGTH`](super::affordance::LIE_LENGTH)), lying on
//!   the open floor (by the floor rule) is what is left, and counts.
//! - **floor** (sitting on the floor, kneeling): the surface under the pelvis is the floor, and
//!   the body's lowest point is on it (within 5 cm).
//! - **stand**: the surface under each foot is the floor, and the body's lowest point is on it
//!   (within 8 cm).

use super::affordance::{Affordances, Kind, Surface};
use super::posture::{Category, Joints};
use glam::{Vec2, Vec3};
use serde::Serialize;

/// The least cosine between a lier's trunk (pelvis to head, level) and its bed's long axis:
/// within 30 degrees.
pub const LIE_ALIGNMENT: f32 = 0.866;

/// How far in front of a deep seat's front edge a sitter's calves may hang and still count as
/// sat back as far as its legs allow (metres).
pub const CALF_SLACK: f32 = 0.1;

/// A verdict on one placement.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// Whether the rule holds.
    pub plausible: bool,
    /// The pose's category.
    pub category: Category,
    /// What the body rests on: the surface kind and class under the pelvis (`seat/sofa`), or
    /// `none`.
    pub support: String,
    /// Why not, or what held (one line).
    pub reason: String,
}

/// How [`Verdict::support`] names a surface: `kind/class`, or `none`.
pub fn describe(s: Option<&Surface>) -> String {
    match s {
        Some(s) => format!("{}/{}", kind_name(s.kind), s.class),
        None => "none".into(),
    }
}

/// The name of a surface kind in reports.
pub fn kind_name(k: Kind) -> &'static str {
    match k {
        Kind::Floor => "floor",
        Kind::Seat => "seat",
        Kind::Bed => "bed",
        Kind::Table => "table",
        Kind::Ledge => "ledge",
        Kind::OnTop => "on_top",
        Kind::Other => "other",
    }
}

/// Judges one placed body: its category, its main joints and its full-body vertices.
pub fn judge(
    room: &Affordances,
    category: Category,
    joints: &Joints,
    vertices: &[Vec3],
) -> Verdict {
    let lowest = vertices.iter().map(|v| v.y).fold(f32::INFINITY, f32::min);
    let verdict = judge_lowest(room, category, joints, lowest);
    if verdict.plausible || category != Category::Sit {
        return verdict;
    }
    // sat as far back as the legs allow, on a seat deeper than they do
    let pelvis = Vec3::from(joints.pelvis);
    let Some(s) = room.near(pelvis, &[Kind::Seat], 0.1, 0.35) else { return verdict };
    let Some(back) = s.backrest.map(Vec2::from) else { return verdict };
    if Vec2::from(joints.facing).dot(-back) < 0.5 {
        return verdict;
    }
    let depth_half = seat_depth_half(s, back);
    let centre = Vec2::from(s.centre);
    let calves = vertices
        .iter()
        .filter(|v| v.y < s.y - super::anchors::CALF_DEPTH)
        .map(|v| (Vec2::new(v.x, v.z) - centre).dot(back))
        .max_by(f32::total_cmp);
    match calves {
        Some(t) if t >= -depth_half - CALF_SLACK => Verdict {
            plausible: true,
            reason: "sits on a seat, as far back as the legs allow".into(),
            ..verdict
        },
        _ => verdict,
    }
}

/// Half a seat's depth, from its backrest (unit direction `back`) to its front edge.
fn seat_depth_half(s: &Surface, back: Vec2) -> f32 {
    if back.dot(Vec2::from(s.axes[0])).abs() > 0.7 { s.half[0] } else { s.half[1] }
}

/// [`judge`] with the height of the body's lowest point given instead of its vertices (the
/// search ranks refined placements with it, before the full body is moved). Without the
/// vertices it cannot see the legs: a sitter on a seat deeper than they allow must be within
/// 0.45 m of the backrest here.
pub fn judge_lowest(
    room: &Affordances,
    category: Category,
    joints: &Joints,
    lowest: f32,
) -> Verdict {
    let pelvis = Vec3::from(joints.pelvis);
    let head = Vec3::from(joints.head);
    let resting = match category {
        Category::Sit => room.near(pelvis, &[Kind::Seat], 0.1, 0.35),
        Category::Lie => room.near(pelvis, &[Kind::Bed, Kind::Seat], 0.1, 0.5),
        _ => None,
    };
    let under = resting.or(room.under(pelvis, if category == Category::Lie { 0.5 } else { 0.8 }));
    let support = match category {
        Category::Stand => describe(room.under(Vec3::from(joints.left_foot) + Vec3::Y * 0.05, 0.4)),
        _ => describe(under),
    };
    let verdict = |ok: bool, reason: String| Verdict {
        plausible: ok,
        category,
        support: support.clone(),
        reason,
    };
    let on_floor = |y: f32, tol: f32| room.floor.is_some_and(|f| (y - f).abs() <= tol);
    match category {
        Category::Sit => {
            let Some(s) = under else {
                return verdict(false, "nothing under the pelvis".into());
            };
            if s.kind != Kind::Seat {
                return verdict(false, format!("sits on a {}", kind_name(s.kind)));
            }
            if pelvis.y - s.y > 0.35 {
                return verdict(
                    false,
                    format!(
                        "the pelvis is {:.2} m above the seat top: the seat is too low for the pose",
                        pelvis.y - s.y
                    ),
                );
            }
            if let Some(back) = s.backrest.map(Vec2::from) {
                let facing = Vec2::from(joints.facing);
                if facing.dot(-back) < 0.5 {
                    return verdict(false, "does not face away from the backrest".into());
                }
                // the backrest's line: the seat's edge on that side
                let along_back = seat_depth_half(s, back);
                let p = Vec2::new(pelvis.x, pelvis.z) - Vec2::from(s.centre);
                let from_back = along_back - p.dot(back);
                if from_back > 0.45 {
                    return verdict(false, format!("pelvis {from_back:.2} m from the backrest"));
                }
            }
            verdict(true, "sits on a seat".into())
        }
        Category::Lie if !room.has_lie_surface() => match under {
            Some(s) if s.kind == Kind::Floor && on_floor(lowest, 0.05) => verdict(
                true,
                "lies on the floor: the room has no bed, nor a sofa long enough".into(),
            ),
            Some(s) => verdict(false, format!("lies on a {}", kind_name(s.kind))),
            None => verdict(false, "nothing under the pelvis".into()),
        },
        Category::Lie => {
            let Some(s) = under else {
                return verdict(false, "nothing under the pelvis".into());
            };
            if !(s.kind == Kind::Bed || (s.kind == Kind::Seat && s.lie_able)) {
                return verdict(false, format!("lies on a {}", kind_name(s.kind)));
            }
            if !s.contains(head.x, head.z, 0.15) {
                return verdict(false, "the head is off the surface".into());
            }
            let feet = [joints.left_foot, joints.right_foot].map(Vec3::from);
            if feet.iter().any(|f| !s.contains(f.x, f.z, 0.2)) {
                return verdict(false, "the feet hang off the surface".into());
            }
            let trunk = Vec2::new(head.x - pelvis.x, head.z - pelvis.z).normalize_or_zero();
            if trunk.dot(Vec2::from(s.axes[0])).abs() < LIE_ALIGNMENT {
                return verdict(false, "lies across the surface".into());
            }
            if let Some(end) = s.head_end.map(Vec2::from)
                && trunk.dot(end) < 0.0
            {
                return verdict(false, "the head is at the foot end".into());
            }
            verdict(true, format!("lies on a {}", kind_name(s.kind)))
        }
        Category::Floor => match under {
            Some(s) if s.kind == Kind::Floor && on_floor(lowest, 0.05) => {
                verdict(true, "on the floor".into())
            }
            Some(s) => verdict(false, format!("on a {}, not the floor", kind_name(s.kind))),
            None => verdict(false, "nothing under the pelvis".into()),
        },
        Category::Stand => {
            for foot in [joints.left_foot, joints.right_foot].map(Vec3::from) {
                match room.under(foot + Vec3::Y * 0.05, 0.4) {
                    Some(s) if s.kind == Kind::Floor => {}
                    Some(s) => {
                        return verdict(false, format!("stands on a {}", kind_name(s.kind)));
                    }
                    None => return verdict(false, "nothing under a foot".into()),
                }
            }
            if !on_floor(lowest, 0.08) {
                return verdict(false, "the feet are off the floor".into());
            }
            verdict(true, "stands on the floor".into())
        }
    }
}

/// Plausible use over many placements: the share per category and over all.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct UseScore {
    /// Placements judged.
    pub judged: usize,
    /// Placements whose rule held.
    pub plausible: usize,
}

impl UseScore {
    /// Adds a verdict.
    pub fn add(&mut self, v: &Verdict) {
        self.judged += 1;
        self.plausible += usize::from(v.plausible);
    }

    /// The share plausible (0 when nothing was judged).
    pub fn share(&self) -> f32 {
        if self.judged == 0 { 0.0 } else { self.plausible as f32 / self.judged as f32 }
    }
}

/// How a population uses a room: the seats and beds it sits and lies on, and how close people
/// are to each other.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Spread {
    /// Seats and beds (distinct surfaces) someone sits or lies on plausibly.
    pub pieces_used: usize,
    /// How many could have been used: the room's seats and beds, or the people who sit or lie,
    /// whichever is fewer.
    pub pieces_usable: usize,
    /// The smallest distance from a person to the nearest other one (pelvis joints,
    /// horizontal, metres; 0 with fewer than two people).
    pub nearest_min: f32,
    /// The median of those distances.
    pub nearest_median: f32,
}

impl Spread {
    /// Measures a population placed in a room: each person's category, main joints and verdict.
    pub fn of(room: &Affordances, placed: &[(Category, Joints, &Verdict)]) -> Spread {
        let pieces: Vec<usize> = room
            .surfaces
            .iter()
            .enumerate()
            .filter(|(_, s)| matches!(s.kind, Kind::Seat | Kind::Bed) && s.area >= 0.06)
            .map(|(i, _)| i)
            .collect();
        let mut used: Vec<usize> = Vec::new();
        let mut users = 0;
        for (category, joints, verdict) in placed {
            if !matches!(category, Category::Sit | Category::Lie) {
                continue;
            }
            users += 1;
            if !verdict.plausible {
                continue;
            }
            let at = Vec3::from(joints.pelvis);
            if let Some(s) = room.near(at, &[Kind::Seat, Kind::Bed], 0.1, 0.5)
                && let Some(i) = room.surfaces.iter().position(|t| std::ptr::eq(t, s))
                && pieces.contains(&i)
                && !used.contains(&i)
            {
                used.push(i);
            }
        }
        let mut nearest: Vec<f32> = placed
            .iter()
            .enumerate()
            .filter_map(|(i, a)| {
                placed
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| *j != i)
                    .map(|(_, b)| {
                        let (a, b) = (Vec3::from(a.1.pelvis), Vec3::from(b.1.pelvis));
                        Vec2::new(a.x - b.x, a.z - b.z).length()
                    })
                    .min_by(f32::total_cmp)
            })
            .collect();
        nearest.sort_by(f32::total_cmp);
        Spread {
            pieces_used: used.len(),
            pieces_usable: pieces.len().min(users),
            nearest_min: nearest.first().copied().unwrap_or(0.0),
            nearest_median: nearest.get(nearest.len() / 2).copied().unwrap_or(0.0),
        }
    }

    /// The share of usable seats and beds used (1 when none could be).
    pub fn share_used(&self) -> f32 {
        if self.pieces_usable == 0 {
            1.0
        } else {
            self.pieces_used as f32 / self.pieces_usable as f32
        }
    }
}
