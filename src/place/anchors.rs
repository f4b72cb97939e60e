//! Where the search starts for a pose: on the surfaces that suit its category, as an artist
//! would put the person down. Sitters start on every seating place of every seat (one per
//! [`SEAT_WIDTH`](super::affordance::SEAT_WIDTH), set back towards the backrest, facing away
//! from it), liers along every bed and sofa with the head towards the pillows, standers and
//! floor poses on the open floor. The energy then chooses among them and refines.

use super::affordance::{Affordances, Kind};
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
}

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
        BodyShape {
            pivot,
            lowest,
            seat_drop,
            facing: Vec2::from(joints.facing),
            head: Vec2::new(h.x, h.z).normalize_or_zero(),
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
                for (slot, facing) in s.seat_slots() {
                    let slot = Vec2::from(slot);
                    if !in_region(slot) {
                        continue;
                    }
                    // the buttocks on the seat top, or the feet on the floor
                    let mut ys = vec![s.y + body.seat_drop];
                    if let Some(f) = room.floor {
                        ys.push(f - body.lowest);
                    }
                    for dx in [-0.06f32, 0.0, 0.06] {
                        for dz in [-0.06f32, 0.0, 0.06] {
                            let p = slot + Vec2::new(dx, dz);
                            for &y in &ys {
                                match facing {
                                    Some(f) => {
                                        let yaw = yaw_between(body.facing, Vec2::from(f));
                                        for d in [-0.25f32, 0.0, 0.25] {
                                            out.push(Start {
                                                rigid: Rigid::from_yaw(at(p, y), yaw + d),
                                                group: g,
                                            });
                                        }
                                    }
                                    None => every_yaw(g, p, y, &mut out),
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
