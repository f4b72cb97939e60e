//! Where the search starts for a pose: on the surfaces that suit its category, as an artist
//! would put the person down. Sitters start on every seating place of every seat (one per
//! [`SEAT_WIDTH`](super::affordance::SEAT_WIDTH), set back towards the backrest, facing away
//! from it), liers along every bed and sofa with the head towards the pillows, standers and
//! floor poses on the open floor. The energy then chooses among them and refines.
//!
//! A sitter rests where a body let down onto the seat would: with the buttocks on the seat top
//! (or on a loose cushion lying there), or with the feet on the floor where the seat is lower
//! than the body's knees, whichever holds it first; never with the pelvis below the seat top,
//! which the refinement may not sink past by more than [`SEAT_GIVE`] (a seat higher than the
//! knees leaves the feet hanging, as on a bar stool). On a seat deeper than the thighs, it also
//! starts as far forward as its calves need to hang clear of the seat's front.

use super::affordance::{Affordances, Kind, Surface};
use super::energy::Rigid;
use super::posture::Category;
use super::search::{Start, Support, SupportHeight};
use glam::{Vec2, Vec3};
use std::f32::consts::TAU;

/// What the anchors need to know of the posed body (all relative to its pivot, the pelvis).
#[derive(Debug, Clone, Copy)]
pub struct BodyShape {
    /// The pivot (pelvis joint) as posed.
    pub pivot: Vec3,
    /// The height of the lowest vertex above the pivot (negative).
    pub lowest: f32,
    /// How far the pelvis joint is above the lowest vertex near it (the buttocks): where it
    /// sits above a seat top.
    pub seat_drop: f32,
    /// The direction the body faces as posed (unit, x-z).
    pub facing: Vec2,
    /// The direction from the pelvis to the head as posed (unit, x-z; lying poses).
    pub head: Vec2,
    /// How far forward of the pelvis joint (along `facing`, metres) the rearmost point of the
    /// body lower than the seat top by [`CALF_DEPTH`] lies: a sitter's calves, which hang in
    /// front of a seat's front edge; `None` when no part of the body is that low.
    pub calf_reach: Option<f32>,
}

/// How far a sitter's buttocks may sink below the top of the seat it was started on (metres):
/// a cushion gives that much, as the full-body check's [`DEEP`](super::check::DEEP) allows.
pub const SEAT_GIVE: f32 = 0.02;

/// How far below the seat top the body's points count as its lower legs (metres), for
/// [`BodyShape::calf_reach`].
pub const CALF_DEPTH: f32 = 0.08;

/// The most a loose cushion's top lies above the seat it lies on (metres).
pub const CUSHION_HEIGHT: f32 = 0.2;

/// The room left between a sitter's calves and the seat's front edge (metres).
const CALF_CLEARANCE: f32 = 0.03;

impl BodyShape {
    /// Reads them from the posed body's full vertices and joints.
    pub fn of(posed: &crate::body::PosedBody) -> BodyShape {
        let joints = super::posture::Joints::of(posed);
        let pivot = Vec3::from(joints.pelvis);
        let lowest = posed.vertices.iter().map(|v| v.y).fold(f32::INFINITY, f32::min) - pivot.y;
        let near = posed
            .vertices
            .iter()
            .filter(|v| Vec2::new(v.x - pivot.x, v.z - pivot.z).length() < 0.2)
            .map(|v| v.y)
            .fold(f32::INFINITY, f32::min);
        let seat_drop = if near.is_finite() { pivot.y - near } else { -lowest };
        let h = Vec3::from(joints.head) - pivot;
        let facing = Vec2::from(joints.facing);
        let calf_reach = posed
            .vertices
            .iter()
            .filter(|v| v.y - pivot.y < -seat_drop - CALF_DEPTH)
            .map(|v| Vec2::new(v.x - pivot.x, v.z - pivot.z).dot(facing))
            .min_by(f32::total_cmp);
        BodyShape {
            pivot,
            lowest,
            seat_drop,
            facing,
            head: Vec2::new(h.x, h.z).normalize_or_zero(),
            calf_reach,
        }
    }
}

/// The yaw that turns `from` onto `to` (both x-z directions) about +Y.
fn yaw_between(from: Vec2, to: Vec2) -> f32 {
    // a turn by θ about +Y takes +Z to (sin θ, cos θ) in (x, z)
    to.x.atan2(to.y) - from.x.atan2(from.y)
}

/// The starts for a body of `category` in a room, with the surface heights they rest on;
/// empty when the room has no surface that suits it. Liers go on the open floor when the room
/// has no bed and no sofa. `region` limits them to a disc (centre
/// x, z and radius).
pub fn starts(
    room: &Affordances,
    category: Category,
    support: Support,
    body: &BodyShape,
    region: Option<[f32; 3]>,
    yaws: usize,
) -> (Vec<Start>, Vec<SupportHeight>) {
    let mut out = Vec::new();
    let mut heights = Vec::new();
    let in_region =
        |p: Vec2| region.is_none_or(|[x, z, r]| (p - Vec2::new(x, z)).length() <= r + 1e-4);
    let at = |p: Vec2, y: f32| Vec3::new(p.x - body.pivot.x, y - body.pivot.y, p.y - body.pivot.z);
    let yaws = yaws.max(1);
    let every_yaw = |group: u32, p: Vec2, y: f32, out: &mut Vec<Start>| {
        for k in 0..yaws {
            out.push(Start {
                rigid: Rigid::from_yaw(at(p, y), k as f32 * TAU / yaws as f32),
                group,
                lowest: None,
            });
        }
    };
    let category = if support == Support::Floor { Category::Floor } else { category };
    match (support, category) {
        (Support::Anywhere, _) => {}
        (_, Category::Sit) => {
            for (_, s) in room.of_kind(Kind::Seat) {
                let g = heights.len() as u32;
                heights.push(SupportHeight { height: s.y, area: s.area });
                let on_top = s.y + body.seat_drop;
                for (slot, facing) in s.seat_slots() {
                    for p in seat_depths(s, Vec2::from(slot), body) {
                        if !in_region(p) {
                            continue;
                        }
                        // the buttocks on the seat top, or on a cushion lying on it; the feet on
                        // the floor where they reach it first (a seat lower than the knees). Each
                        // with the least pelvis height: no deeper into what it rests on than
                        // SEAT_GIVE (the feet's start may sink until the buttocks are seated)
                        let mut ys = vec![(on_top, on_top)];
                        for c in room.of_kind(Kind::OnTop).map(|(_, c)| c) {
                            if cushion_on(c, s) && c.contains(p.x, p.y, 0.05) {
                                ys.push((c.y + body.seat_drop, c.y + body.seat_drop));
                            }
                        }
                        if let Some(f) = room.floor
                            && f - body.lowest > on_top + 0.01
                        {
                            ys.push((f - body.lowest, on_top));
                        }
                        for dx in [-0.06f32, 0.0, 0.06] {
                            for dz in [-0.06f32, 0.0, 0.06] {
                                let p = p + Vec2::new(dx, dz);
                                for &(y, least) in &ys {
                                    let lowest = Some(least - body.pivot.y - SEAT_GIVE);
                                    let yaws: Vec<f32> = match facing {
                                        Some(f) => {
                                            let yaw = yaw_between(body.facing, Vec2::from(f));
                                            [-0.25f32, 0.0, 0.25].map(|d| yaw + d).to_vec()
                                        }
                                        None => (0..yaws)
                                            .map(|k| k as f32 * TAU / yaws as f32)
                                            .collect(),
                                    };
                                    for yaw in yaws {
                                        out.push(Start {
                                            rigid: Rigid::from_yaw(at(p, y), yaw),
                                            group: g,
                                            lowest,
                                        });
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        (_, Category::Lie) => {
            for s in room
                .surfaces
                .iter()
                .filter(|s| s.kind == Kind::Bed || (s.kind == Kind::Seat && s.lie_able))
            {
                let g = heights.len() as u32;
                heights.push(SupportHeight { height: s.y, area: s.area });
                let [a, b] = s.axes.map(Vec2::from);
                let ends: Vec<Vec2> = match s.head_end {
                    Some(e) => vec![Vec2::from(e)],
                    None => vec![a, -a],
                };
                // a double bed holds two side by side
                let across: Vec<f32> = if 2.0 * s.half[1] >= 1.2 {
                    vec![-s.half[1] / 2.0, s.half[1] / 2.0]
                } else {
                    vec![0.0]
                };
                for end in ends {
                    let yaw = yaw_between(body.head, end);
                    for u in [-0.25f32, -0.1, 0.05, 0.2] {
                        for &v in &across {
                            let p = Vec2::from(s.centre) + end * u + b * v;
                            if !in_region(p) {
                                continue;
                            }
                            for d in [-0.15f32, 0.0, 0.15] {
                                out.push(Start {
                                    rigid: Rigid::from_yaw(at(p, s.y - body.lowest), yaw + d),
                                    group: g,
                                    lowest: None,
                                });
                            }
                        }
                    }
                }
            }
        }
        (_, Category::Floor | Category::Stand) => {}
    }
    // floor poses and standers on the open floor; liers too where nothing can be lain on
    let floor_pose = matches!(category, Category::Floor | Category::Stand);
    let no_bed = category == Category::Lie && !room.has_lie_surface();
    if support != Support::Anywhere
        && (floor_pose || no_bed)
        && let Some(f) = room.floor
    {
        let g = heights.len() as u32;
        let before = out.len();
        for p in room.open_floor(0.2) {
            let p = Vec2::from(p);
            if in_region(p) {
                every_yaw(g, p, f - body.lowest, &mut out);
            }
        }
        let area = (out.len() - before) as f32 / yaws as f32 * 0.04;
        heights.push(SupportHeight { height: f, area });
    }
    (out, heights)
}

/// The places along a seat's depth a sitter's pelvis starts at, from one of its seating places
/// (set back towards the backrest): that place, and, where the seat is deeper than the body's
/// thighs, the place as far back as the calves allow while hanging clear of the seat's front
/// edge (a solid armchair's base would take them in).
fn seat_depths(seat: &Surface, slot: Vec2, body: &BodyShape) -> Vec<Vec2> {
    let mut out = vec![slot];
    let (Some(back), Some(reach)) = (seat.backrest.map(Vec2::from), body.calf_reach) else {
        return out;
    };
    let depth_half =
        if back.dot(Vec2::from(seat.axes[0])).abs() > 0.7 { seat.half[0] } else { seat.half[1] };
    let at = (slot - Vec2::from(seat.centre)).dot(back);
    let forward = -depth_half + reach.max(0.0) - CALF_CLEARANCE;
    if forward < at - 0.04 {
        out.push(slot + back * (forward - at));
    }
    out
}

/// Whether `c` is a loose cushion lying on the seat `s`: a little above its top
/// ([`CUSHION_HEIGHT`] at most) and inside its outline (every corner, 5 cm of slack), not the
/// ring of a sofa's back and arms around it.
fn cushion_on(c: &Surface, s: &Surface) -> bool {
    let [a, b] = c.axes.map(Vec2::from);
    let centre = Vec2::from(c.centre);
    (0.02..=CUSHION_HEIGHT).contains(&(c.y - s.y))
        && [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)].iter().all(|&(u, v)| {
            let q = centre + a * (u * c.half[0]) + b * (v * c.half[1]);
            s.contains(q.x, q.y, 0.05)
        })
}

/// The least height (translation, +Y, metres) a sitter whose pelvis joint is at `pelvis` may be
/// refined to, if a seat lies under it (within 0.35 m below): its buttocks no deeper than
/// [`SEAT_GIVE`] into the seat top, as the search's seat starts hold them. The translation is
/// that of a motion of the body as `body` was read (about its pivot).
pub fn seat_floor(room: &Affordances, body: &BodyShape, pelvis: Vec3) -> Option<f32> {
    let seat = room.near(pelvis, &[Kind::Seat], 0.1, 0.35)?;
    Some(seat.y + body.seat_drop - body.pivot.y - SEAT_GIVE)
}
