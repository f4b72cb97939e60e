//! Scenes built around a posed body, so that its supports are real: a floor under the feet, a
//! seat whose top is at the lowest buttock/thigh vertex, a backrest tangent to the back, a
//! mattress under a lying body, a table top under a reaching hand, a wall at a leaning back;
//! then a room (floor and walls) and distractor furniture out of reach.
//!
//! Every piece is a closed box (axis-aligned, or tilted about X for backrests), labelled through
//! a name that `assets/labels.json` classifies to the piece's class. Support surfaces are
//! jittered by up to 2 cm (`N(0, 1 cm)` clamped): positive floats the body above its support,
//! negative sinks it in, as real fits do.
//!
//! The body frame here: the body faces +Z (lying bodies have their head towards -Z), its left is
//! +X, +Y is up; the caller shifts everything so that the floor is at y = 0 afterwards.

use super::regions::{BodyRegions, Region};
use super::rng::Rng;
use crate::scene::{LabelSource, Part, Scene};
use crate::sdf::{Sdf, SdfSettings};
use glam::{Quat, UVec3, Vec3};

/// Class ids used by the builder (checked against `scene::labels` by a test).
pub(crate) mod class {
    pub const WALL: u8 = 1;
    pub const FLOOR: u8 = 2;
    pub const CHAIR: u8 = 3;
    pub const DOOR: u8 = 4;
    pub const TABLE: u8 = 5;
    pub const CABINET: u8 = 7;
    pub const CUSHION: u8 = 8;
    pub const SOFA: u8 = 10;
    pub const BED: u8 = 11;
    pub const CHEST: u8 = 13;
    pub const PLANT: u8 = 14;
    pub const TOILET: u8 = 18;
    pub const STOOL: u8 = 19;
    pub const TV: u8 = 22;
    pub const COUNTER: u8 = 26;
    pub const LIGHTING: u8 = 28;
    pub const SHELVING: u8 = 31;
    pub const SEATING: u8 = 34;
    pub const OBJECTS: u8 = 39;
}
use class::*;

/// Body vertices deeper than this inside a solid make the layout fail (supports sink by at most
/// 2 cm by construction).
pub(crate) const PENETRATION: f32 = 0.03;
/// The least distance between a distractor and the body.
pub(crate) const CLEARANCE: f32 = 0.3;

/// Why a layout was refused (a short reason, counted in the stats).
pub(crate) type Reject = &'static str;

/// What a solid is to the sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Role {
    /// Something the body rests or leans on.
    Support,
    /// The room's floor and walls.
    Room,
    /// Furniture out of reach.
    Distractor,
}

/// A closed box.
#[derive(Debug, Clone)]
pub(crate) struct Solid {
    pub name: &'static str,
    pub class: u8,
    pub center: Vec3,
    pub half: Vec3,
    pub rot: Quat,
    pub role: Role,
}

impl Solid {
    fn aa(name: &'static str, class: u8, lo: Vec3, hi: Vec3, role: Role) -> Self {
        let (lo, hi) = (lo.min(hi), lo.max(hi));
        Self {
            name,
            class,
            center: (lo + hi) * 0.5,
            half: (hi - lo) * 0.5,
            rot: Quat::IDENTITY,
            role,
        }
    }

    fn support(name: &'static str, class: u8, lo: Vec3, hi: Vec3) -> Self {
        Self::aa(name, class, lo, hi, Role::Support)
    }

    fn lo(&self) -> Vec3 {
        self.center - self.half
    }

    fn hi(&self) -> Vec3 {
        self.center + self.half
    }

    fn set(&mut self, lo: Vec3, hi: Vec3) {
        self.center = (lo + hi) * 0.5;
        self.half = ((hi - lo) * 0.5).max(Vec3::ZERO);
    }

    fn corners(&self) -> [Vec3; 8] {
        std::array::from_fn(|i| {
            let s = Vec3::new(
                if i & 1 != 0 { 1.0 } else { -1.0 },
                if i & 2 != 0 { 1.0 } else { -1.0 },
                if i & 4 != 0 { 1.0 } else { -1.0 },
            );
            self.center + self.rot * (s * self.half)
        })
    }

    /// The axis-aligned bounds.
    pub fn aabb(&self) -> (Vec3, Vec3) {
        self.corners().iter().fold((Vec3::MAX, Vec3::MIN), |(l, h), c| (l.min(*c), h.max(*c)))
    }

    /// The exact signed distance of the box (negative inside).
    pub fn sdf(&self, p: Vec3) -> f32 {
        let q = self.rot.inverse() * (p - self.center);
        let d = q.abs() - self.half;
        d.max(Vec3::ZERO).length() + d.max_element().min(0.0)
    }

    fn shifted(mut self, by: Vec3) -> Self {
        self.center += by;
        self
    }
}

fn aabb_gap(a: (Vec3, Vec3), b: (Vec3, Vec3)) -> f32 {
    (a.0 - b.1).max(b.0 - a.1).max(Vec3::ZERO).length()
}

/// The posed body the scene is built around.
pub(crate) struct BodyView<'a> {
    pub v: &'a [Vec3],
    pub regions: &'a BodyRegions,
    pub joints: &'a [Vec3],
    pub lo: Vec3,
    pub hi: Vec3,
}

impl<'a> BodyView<'a> {
    pub fn new(v: &'a [Vec3], regions: &'a BodyRegions, joints: &'a [Vec3]) -> Self {
        let (lo, hi) = v.iter().fold((Vec3::MAX, Vec3::MIN), |(l, h), p| (l.min(*p), h.max(*p)));
        Self { v, regions, joints, lo, hi }
    }

    fn pts<'b>(&'b self, rs: &'b [Region]) -> impl Iterator<Item = Vec3> + 'b {
        self.v.iter().zip(&self.regions.region).filter(|(_, r)| rs.contains(r)).map(|(v, _)| *v)
    }

    fn pts_where<'b>(&'b self, f: impl Fn(Vec3) -> bool + 'b) -> impl Iterator<Item = Vec3> + 'b {
        self.v.iter().copied().filter(move |v| f(*v))
    }

    /// Whether any vertex is deeper than [`PENETRATION`] inside the solid.
    pub fn penetrates(&self, s: &Solid) -> bool {
        let (lo, hi) = s.aabb();
        if aabb_gap((lo, hi), (self.lo, self.hi)) > 0.0 {
            return false;
        }
        self.v
            .iter()
            .filter(|v| v.cmpgt(lo).all() && v.cmplt(hi).all())
            .any(|v| s.sdf(*v) < -PENETRATION)
    }

    /// The least distance from the body to an axis-aligned box.
    fn clearance(&self, lo: Vec3, hi: Vec3) -> f32 {
        if aabb_gap((lo, hi), (self.lo, self.hi)) >= CLEARANCE {
            return CLEARANCE;
        }
        self.v
            .iter()
            .map(|v| (lo - *v).max(*v - hi).max(Vec3::ZERO).length())
            .fold(f32::INFINITY, f32::min)
    }
}

fn min_of(it: impl Iterator<Item = f32>) -> Option<f32> {
    it.fold(None, |m, x| Some(m.map_or(x, |m: f32| m.min(x))))
}

fn max_of(it: impl Iterator<Item = f32>) -> Option<f32> {
    it.fold(None, |m, x| Some(m.map_or(x, |m: f32| m.max(x))))
}

/// A contact the sample must show: at least `min` selected vertices of `regions` in contact
/// with one of `classes`.
#[derive(Debug, Clone)]
pub(crate) struct Expect {
    pub regions: &'static [Region],
    pub classes: Vec<u8>,
    pub min: usize,
    pub reason: Reject,
}

/// A room wall that is also a support: the room's side at `z` (the wall's face), on the -Z
/// side of the room when `negative`, with an optional door `(x0, x1, height, protrusion)`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RoomWall {
    pub z: f32,
    pub negative: bool,
    pub door: Option<(f32, f32, f32, f32)>,
}

/// A layout built around the body.
#[derive(Debug, Clone)]
pub(crate) struct Built {
    pub solids: Vec<Solid>,
    pub floor_y: f32,
    pub expect: Vec<Expect>,
    pub wall: Option<RoomWall>,
    /// The class of what the body rests on (lying) or `FLOOR`.
    pub rest_class: u8,
}

/// The kinds of support set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    Floor,
    Rug,
    Counter,
    Cabinet,
    Table,
    CounterUnderHand,
    WallAtHand,
    LeanWall,
    LeanDoor,
    LeanWardrobe,
    Chair,
    Armchair,
    Stool,
    Sofa,
    BedEdge,
    Toilet,
    Bench,
    LieBed,
    LieSofa,
}

/// A scene layout template: a support set for one family.
#[derive(Debug, Clone, PartialEq)]
pub struct LayoutSpec {
    /// The template's name.
    pub name: &'static str,
    /// The family it serves.
    pub family: &'static str,
    /// Whether it is held out of training.
    pub held_out: bool,
    /// Whether it has a backrest (reclined sitting poses need one).
    pub backrest: bool,
    /// What it builds.
    pub description: &'static str,
    pub(crate) kind: Kind,
}

const fn layout(
    name: &'static str,
    family: &'static str,
    kind: Kind,
    held_out: bool,
    backrest: bool,
    description: &'static str,
) -> LayoutSpec {
    LayoutSpec { name, family, held_out, backrest, description, kind }
}

/// The layout templates, in id order (the `layout` ids of a dataset).
pub const LAYOUTS: [LayoutSpec; 26] = [
    layout("stand_floor", "standing", Kind::Floor, false, false, "floor under the feet"),
    layout("stand_rug", "standing", Kind::Rug, false, false, "a rug (1-2.5 cm) under the feet"),
    layout(
        "stand_counter",
        "standing",
        Kind::Counter,
        false,
        false,
        "a kitchen counter 0-10 cm in front of the body",
    ),
    layout(
        "stand_cabinet",
        "standing",
        Kind::Cabinet,
        true,
        false,
        "a cabinet 0-8 cm beside the body",
    ),
    layout("walk_floor", "walking", Kind::Floor, false, false, "floor under the feet"),
    layout("walk_rug", "walking", Kind::Rug, true, false, "a rug under the feet"),
    layout(
        "reach_table",
        "reaching",
        Kind::Table,
        false,
        false,
        "a table top under the reaching hand",
    ),
    layout(
        "reach_counter",
        "reaching",
        Kind::CounterUnderHand,
        false,
        false,
        "a counter top under the reaching hand",
    ),
    layout(
        "reach_wall",
        "reaching",
        Kind::WallAtHand,
        true,
        false,
        "a wall at the reaching fingertips",
    ),
    layout("lean_wall", "leaning", Kind::LeanWall, false, false, "a wall at the back"),
    layout("lean_door", "leaning", Kind::LeanDoor, false, false, "a door in a wall at the back"),
    layout("lean_wardrobe", "leaning", Kind::LeanWardrobe, true, false, "a wardrobe at the back"),
    layout(
        "sit_chair",
        "sitting",
        Kind::Chair,
        false,
        true,
        "a chair: seat at the buttocks, legs, a backrest tangent to the back or 3-15 cm behind it",
    ),
    layout(
        "sit_armchair",
        "sitting",
        Kind::Armchair,
        true,
        true,
        "an upholstered armchair with armrests beside the arms",
    ),
    layout("sit_stool", "sitting", Kind::Stool, false, false, "a stool, no backrest"),
    layout(
        "sit_sofa",
        "sitting",
        Kind::Sofa,
        false,
        true,
        "a sofa 1.5-2.2 m wide with a thick backrest and armrests",
    ),
    layout("sit_bed_edge", "sitting", Kind::BedEdge, false, false, "the edge of a bed"),
    layout("sit_toilet", "sitting", Kind::Toilet, false, false, "a toilet bowl and its tank"),
    layout("sit_bench", "sitting", Kind::Bench, false, false, "a bench 1.2-2 m long, no backrest"),
    layout("floor_sit_floor", "sitting_floor", Kind::Floor, false, false, "the floor"),
    layout("floor_sit_rug", "sitting_floor", Kind::Rug, true, false, "a rug on the floor"),
    layout("kneel_floor", "kneeling", Kind::Floor, false, false, "the floor"),
    layout("kneel_rug", "kneeling", Kind::Rug, true, false, "a rug on the floor"),
    layout("lie_bed", "lying", Kind::LieBed, false, false, "a bed: mattress, frame, headboard"),
    layout("lie_sofa", "lying", Kind::LieSofa, true, true, "a sofa with backrest and armrests"),
    layout("lie_floor", "lying", Kind::Floor, false, false, "the floor"),
];

/// Support jitter: `N(0, 1 cm)` clamped to 2 cm; positive is a gap, negative a sink.
fn jit(rng: &mut Rng) -> f32 {
    rng.gauss(0.01, 0.02)
}

const FEET_ON_FLOOR: &[Region] = &[Region::Foot];

fn expect(regions: &'static [Region], classes: &[u8], min: usize, reason: Reject) -> Expect {
    Expect { regions, classes: classes.to_vec(), min, reason }
}

/// Builds the support set of `kind` around the body.
pub(crate) fn build(
    kind: Kind,
    family: &str,
    b: &BodyView,
    rng: &mut Rng,
    needs_backrest: bool,
) -> Result<Built, Reject> {
    // what the body rests on is at its resting regions' lowest point (minus the jitter), but
    // never more than 2.5 cm above its lowest vertex: a hand or an arm under a lying body sinks
    // into the mattress as it would, within the penetration bound
    let rests_on: &[Region] = match family {
        "sitting_floor" => &[Region::Buttocks, Region::Thigh],
        "kneeling" => &[Region::Shin],
        "lying" => &Region::TRUNK,
        _ => &[],
    };
    let support_top = match min_of(b.pts(rests_on).map(|v| v.y)) {
        Some(y) => (y - jit(rng)).min(b.lo.y + 0.025),
        None => b.lo.y - jit(rng),
    };
    let mut out = Built {
        solids: Vec::new(),
        floor_y: support_top,
        expect: Vec::new(),
        wall: None,
        rest_class: FLOOR,
    };
    match kind {
        Kind::Floor => {}
        Kind::Rug => rug(b, rng, &mut out),
        Kind::Counter => counter_in_front(b, rng, &mut out)?,
        Kind::Cabinet => cabinet_beside(b, rng, &mut out)?,
        Kind::Table | Kind::CounterUnderHand => under_hand(kind, b, rng, &mut out)?,
        Kind::WallAtHand => wall_at_hand(b, rng, &mut out)?,
        Kind::LeanWall | Kind::LeanDoor | Kind::LeanWardrobe => lean(kind, b, rng, &mut out)?,
        Kind::Chair
        | Kind::Armchair
        | Kind::Stool
        | Kind::Sofa
        | Kind::BedEdge
        | Kind::Toilet
        | Kind::Bench => seat(kind, b, rng, needs_backrest, &mut out)?,
        Kind::LieBed => lie_bed(b, rng, &mut out)?,
        Kind::LieSofa => lie_sofa(b, rng, &mut out)?,
    }
    match family {
        "sitting_floor" => out.expect.push(expect(
            &[Region::Buttocks, Region::Thigh],
            &[FLOOR],
            2,
            "buttocks off the floor",
        )),
        "kneeling" => out.expect.push(expect(&[Region::Shin], &[FLOOR], 2, "knees off the floor")),
        "lying" => {
            out.expect.push(expect(&Region::TRUNK, &[out.rest_class], 3, "trunk unsupported"))
        }
        _ => out.expect.push(expect(FEET_ON_FLOOR, &[FLOOR], 1, "feet off the floor")),
    }
    Ok(out)
}

fn rug(b: &BodyView, rng: &mut Rng, out: &mut Built) {
    let top = out.floor_y;
    out.floor_y = top - rng.range(0.008, 0.025);
    let size = Vec3::new(rng.range(1.2, 2.4), 0.0, rng.range(1.2, 3.0))
        .max(b.hi - b.lo + Vec3::splat(0.3));
    let slack = size - (b.hi - b.lo) - Vec3::splat(0.3);
    let centre = (b.lo + b.hi) * 0.5
        + Vec3::new(rng.range(-0.5, 0.5) * slack.x, 0.0, rng.range(-0.5, 0.5) * slack.z);
    out.solids.push(Solid::support(
        "rug",
        FLOOR,
        Vec3::new(centre.x - size.x * 0.5, out.floor_y, centre.z - size.z * 0.5),
        Vec3::new(centre.x + size.x * 0.5, top, centre.z + size.z * 0.5),
    ));
}

fn counter_in_front(b: &BodyView, rng: &mut Rng, out: &mut Built) -> Result<(), Reject> {
    let top = out.floor_y + rng.range(0.85, 0.95);
    let w = rng.range(1.0, 2.4);
    let cx = b.joints[0].x + rng.range(-0.3, 0.3) * (w - 0.6);
    let (x0, x1) = (cx - w * 0.5, cx + w * 0.5);
    let front = max_of(b.pts_where(|v| v.y < top + 0.03 && v.x > x0 && v.x < x1).map(|v| v.z))
        .ok_or("no body in front of the counter")?;
    let z = front + rng.range(0.0, 0.1) + jit(rng) * 0.5;
    let depth = 0.6;
    out.solids.push(Solid::support(
        "kitchen_counter",
        COUNTER,
        Vec3::new(x0, out.floor_y, z),
        Vec3::new(x1, top, z + depth),
    ));
    out.wall = Some(RoomWall { z: z + depth, negative: false, door: None });
    Ok(())
}

fn cabinet_beside(b: &BodyView, rng: &mut Rng, out: &mut Built) -> Result<(), Reject> {
    let s = rng.sign();
    let h = rng.range(0.8, 2.0);
    let (d, w) = (rng.range(0.4, 0.6), rng.range(0.5, 1.2));
    let cz = b.joints[0].z + rng.range(-0.2, 0.2);
    let (z0, z1) = (cz - w * 0.5, cz + w * 0.5);
    let pts =
        b.pts_where(|v| v.y < out.floor_y + h + 0.03 && v.z > z0 && v.z < z1).map(|v| v.x * s);
    let side = max_of(pts).ok_or("no body beside the cabinet")? * s;
    let x = side + s * (rng.range(0.0, 0.08) + jit(rng) * 0.5);
    out.solids.push(Solid::support(
        if rng.chance(0.5) { "cabinet" } else { "wardrobe" },
        CABINET,
        Vec3::new(x, out.floor_y, z0),
        Vec3::new(x + s * d, out.floor_y + h, z1),
    ));
    Ok(())
}

/// The reaching hand: the one that reaches furthest forwards.
fn reaching_hand(b: &BodyView) -> (bool, Vec<Vec3>) {
    let side = |left: bool| -> Vec<Vec3> {
        (0..b.v.len())
            .filter(|&i| b.regions.region[i] == Region::Hand && b.regions.left[i] == left)
            .map(|i| b.v[i])
            .collect()
    };
    let (l, r) = (side(true), side(false));
    let reach = |h: &[Vec3]| max_of(h.iter().map(|v| v.z)).unwrap_or(f32::MIN);
    if reach(&l) > reach(&r) { (true, l) } else { (false, r) }
}

fn legs_under(
    out: &mut Built,
    b: &BodyView,
    (name, class): (&'static str, u8),
    lo: Vec3,
    hi: Vec3,
    size: f32,
    inset: f32,
) {
    for (sx, sz) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)] {
        let x = lo.x + inset + sx * (hi.x - lo.x - 2.0 * inset - size);
        let z = lo.z + inset + sz * (hi.z - lo.z - 2.0 * inset - size);
        let leg = Solid::support(
            name,
            class,
            Vec3::new(x, out.floor_y, z),
            Vec3::new(x + size, lo.y, z + size),
        );
        // a leg that a foot or a calf would go through is left out, as the body would
        if leg.half.y > 0.005 && !b.penetrates(&leg) {
            out.solids.push(leg);
        }
    }
}

fn under_hand(kind: Kind, b: &BodyView, rng: &mut Rng, out: &mut Built) -> Result<(), Reject> {
    let (left, hand) = reaching_hand(b);
    let hand_low = min_of(hand.iter().map(|v| v.y)).ok_or("no hand")?;
    let hand_front = max_of(hand.iter().map(|v| v.z)).ok_or("no hand")?;
    let hand_x = hand.iter().map(|v| v.x).sum::<f32>() / hand.len() as f32;
    let top = hand_low - jit(rng);
    let height = top - out.floor_y;
    let counter = kind == Kind::CounterUnderHand;
    let range = if counter { 0.8..1.15 } else { 0.55..1.15 };
    if !range.contains(&height) {
        return Err("hand at no table height");
    }
    let w = rng.range(0.8, 1.6);
    let cx = hand_x + rng.range(-0.25, 0.25);
    let (x0, x1) = (cx - w * 0.5, cx + w * 0.5);
    // the rest of the body (the reaching arm aside) stays in front of the near edge
    let arm = |i: usize| {
        b.regions.left[i] == left
            && matches!(b.regions.region[i], Region::Hand | Region::Forearm | Region::UpperArm)
    };
    let body_front = max_of(
        (0..b.v.len())
            .filter(|&i| !arm(i))
            .map(|i| b.v[i])
            .filter(|v| v.y < top + 0.03 && v.x > x0 && v.x < x1)
            .map(|v| v.z),
    )
    .unwrap_or(b.joints[0].z);
    let near = (body_front + rng.range(0.02, 0.12)).max(hand_front - 0.25);
    if near > hand_front - 0.05 {
        return Err("hand beyond the table edge");
    }
    let depth = rng.range(0.6, 1.0);
    if counter {
        out.solids.push(Solid::support(
            "kitchen_counter",
            COUNTER,
            Vec3::new(x0, out.floor_y, near),
            Vec3::new(x1, top, near + depth),
        ));
        out.wall = Some(RoomWall { z: near + depth, negative: false, door: None });
        out.expect.push(expect(&[Region::Hand], &[COUNTER], 1, "hand off the counter"));
    } else {
        let t = rng.range(0.025, 0.05);
        let lo = Vec3::new(x0, top - t, near);
        let hi = Vec3::new(x1, top, near + depth);
        out.solids.push(Solid::support("table_top", TABLE, lo, hi));
        legs_under(out, b, ("table_leg", TABLE), lo, hi, rng.range(0.04, 0.07), 0.03);
        out.expect.push(expect(&[Region::Hand], &[TABLE], 1, "hand off the table"));
    }
    Ok(())
}

fn wall_at_hand(b: &BodyView, rng: &mut Rng, out: &mut Built) -> Result<(), Reject> {
    let (_, hand) = reaching_hand(b);
    let front = max_of(hand.iter().map(|v| v.z)).ok_or("no hand")?;
    if b.hi.z > front + 0.01 {
        return Err("the hand is not the front-most point");
    }
    out.wall = Some(RoomWall { z: front + jit(rng), negative: false, door: None });
    out.expect.push(expect(&[Region::Hand], &[WALL], 1, "hand off the wall"));
    Ok(())
}

fn lean(kind: Kind, b: &BodyView, rng: &mut Rng, out: &mut Built) -> Result<(), Reject> {
    let z = b.lo.z - jit(rng);
    let class = match kind {
        Kind::LeanWall => {
            out.wall = Some(RoomWall { z, negative: true, door: None });
            WALL
        }
        Kind::LeanDoor => {
            let w = rng.range(0.8, 0.95);
            let cx = b.joints[0].x + rng.range(-0.12, 0.12);
            let top = out.floor_y + rng.range(2.0, 2.1);
            out.wall = Some(RoomWall {
                z: z - 0.005,
                negative: true,
                door: Some((cx - w * 0.5, cx + w * 0.5, top, 0.005)),
            });
            DOOR
        }
        _ => {
            let w = rng.range(0.8, 1.6);
            let cx = b.joints[0].x + rng.range(-0.2, 0.2);
            let depth = rng.range(0.5, 0.62);
            out.solids.push(Solid::support(
                "wardrobe",
                CABINET,
                Vec3::new(cx - w * 0.5, out.floor_y, z - depth),
                Vec3::new(cx + w * 0.5, out.floor_y + rng.range(1.7, 2.2), z),
            ));
            out.wall = Some(RoomWall { z: z - depth, negative: true, door: None });
            CABINET
        }
    };
    out.expect.push(expect(&Region::BACK, &[class], 2, "back off the wall"));
    Ok(())
}

/// Where a seated body sits.
struct SeatFrame {
    top: f32,
    knee_z: f32,
    back_z: f32,
    thigh_x: (f32, f32),
    trunk_tilt: f32,
}

fn seat_frame(b: &BodyView, rng: &mut Rng, floor_y: f32) -> Result<SeatFrame, Reject> {
    let low = min_of(b.pts(&Region::SEAT).map(|v| v.y)).ok_or("no seat regions")?;
    let top = low - jit(rng);
    if !(0.25..=0.75).contains(&(top - floor_y)) {
        return Err("seat height out of range");
    }
    let j = b.joints;
    let knee_z = (j[4].z + j[5].z) * 0.5;
    let near = |v: &Vec3| v.y < low + 0.12;
    let back_z = min_of(b.pts(&[Region::Buttocks, Region::Thigh]).filter(near).map(|v| v.z))
        .ok_or("no buttocks")?;
    let xs: Vec<f32> = b
        .pts(&[Region::Buttocks, Region::Thigh])
        .filter(|v| v.y < low + 0.15)
        .map(|v| v.x)
        .collect();
    let thigh_x = (
        min_of(xs.iter().copied()).ok_or("no thighs")?,
        max_of(xs.iter().copied()).ok_or("no thighs")?,
    );
    let trunk = j[12] - j[0];
    Ok(SeatFrame { top, knee_z, back_z, thigh_x, trunk_tilt: (-trunk.z).atan2(trunk.y) })
}

/// A backrest tilted back by `tilt` whose front face is `gap` behind the body's back-most point
/// (along its normal) between the seat and the backrest's top. Returns it and where its front
/// face meets the seat (z).
#[allow(clippy::too_many_arguments)]
fn backrest(
    b: &BodyView,
    name: &'static str,
    class: u8,
    (x0, x1): (f32, f32),
    seat_top: f32,
    tilt: f32,
    height: f32,
    thick: f32,
    gap: f32,
) -> Result<(Solid, f32), Reject> {
    let n = Vec3::new(0.0, tilt.sin(), tilt.cos());
    let u = Vec3::new(0.0, tilt.cos(), -tilt.sin());
    let y_max = seat_top + height * tilt.cos() + 0.02;
    let d = min_of(
        b.pts_where(|v| v.x > x0 && v.x < x1 && v.y > seat_top - 0.01 && v.y < y_max)
            .map(|v| n.dot(v)),
    )
    .ok_or("nothing to lean on")?
        - gap;
    let z0 = (d - tilt.sin() * seat_top) / tilt.cos();
    let p0 = Vec3::new((x0 + x1) * 0.5, seat_top, z0);
    let s = Solid {
        name,
        class,
        center: p0 + u * (height * 0.5) - n * (thick * 0.5),
        half: Vec3::new((x1 - x0) * 0.5, height * 0.5, thick * 0.5),
        rot: Quat::from_rotation_x(-tilt),
        role: Role::Support,
    };
    Ok((s, z0))
}

/// Moves `faces` (axis, +1 for the max face / -1 for the min face) of an axis-aligned support
/// inwards until no vertex is deeper than [`PENETRATION`] inside; false if it gets smaller than
/// `min` along any axis.
fn fit(s: &mut Solid, b: &BodyView, faces: &[(usize, f32)], min: Vec3) -> bool {
    for _ in 0..8 {
        let (mut lo, mut hi) = (s.lo(), s.hi());
        let mut moved = false;
        for v in b.v {
            if !(v.cmpgt(lo).all() && v.cmplt(hi).all()) {
                continue;
            }
            if (*v - lo).min(hi - *v).min_element() < PENETRATION {
                continue;
            }
            let mut best: Option<(f32, usize, f32)> = None;
            for &(axis, sign) in faces {
                let need = if sign > 0.0 { hi[axis] - v[axis] } else { v[axis] - lo[axis] };
                if best.is_none_or(|x| need < x.0) {
                    best = Some((need, axis, sign));
                }
            }
            let Some((_, axis, sign)) = best else { return false };
            if sign > 0.0 {
                hi[axis] = v[axis] - 0.005;
            } else {
                lo[axis] = v[axis] + 0.005;
            }
            moved = true;
        }
        s.set(lo, hi);
        if (hi - lo).cmplt(min).any() {
            return false;
        }
        if !moved {
            return true;
        }
    }
    false
}

const X: usize = 0;
const Z: usize = 2;

fn seat(
    kind: Kind,
    b: &BodyView,
    rng: &mut Rng,
    needs_backrest: bool,
    out: &mut Built,
) -> Result<(), Reject> {
    let f = seat_frame(b, rng, out.floor_y)?;
    let fy = out.floor_y;
    let thigh_c = (f.thigh_x.0 + f.thigh_x.1) * 0.5;
    let thigh_w = f.thigh_x.1 - f.thigh_x.0;
    let touching = needs_backrest || rng.chance(0.65);
    let lean_tilt = (f.trunk_tilt + rng.gauss(2f32.to_radians(), 4f32.to_radians()))
        .clamp(-5f32.to_radians(), 35f32.to_radians());
    let (tilt, gap) = if touching {
        (lean_tilt, jit(rng))
    } else {
        (rng.range(0.0, 12f32.to_radians()), rng.range(0.03, 0.15))
    };
    let front = f.knee_z - rng.range(0.03, 0.12);
    let (seat_class, seat_name) = match kind {
        Kind::Chair => (CHAIR, "chair_seat"),
        Kind::Armchair => (CHAIR, "armchair_seat"),
        Kind::Stool => (STOOL, "stool_seat"),
        Kind::Sofa => (SOFA, "sofa_seat"),
        Kind::BedEdge => (BED, "bed_mattress"),
        Kind::Toilet => (TOILET, "toilet_bowl"),
        _ => (SEATING, "bench_seat"),
    };
    let min_seat = Vec3::new(0.25, 0.02, 0.2);
    let seat_box = |lo: Vec3, hi: Vec3, faces: &[(usize, f32)]| -> Result<Solid, Reject> {
        let mut s = Solid::support(seat_name, seat_class, lo, hi);
        if !fit(&mut s, b, faces, min_seat) {
            return Err("the seat would cut the legs");
        }
        Ok(s)
    };
    let sides = [(Z, 1.0), (X, 1.0), (X, -1.0)];
    match kind {
        Kind::Chair | Kind::Armchair | Kind::Sofa => {
            let (w, cx, back_h, back_t, name) = match kind {
                Kind::Chair => {
                    let w = (thigh_w + 2.0 * rng.range(0.01, 0.06)).max(rng.range(0.4, 0.5));
                    (w, thigh_c, rng.range(0.35, 0.55), rng.range(0.025, 0.05), "chair_back")
                }
                Kind::Armchair => {
                    let w = thigh_w + 2.0 * rng.range(0.02, 0.06);
                    (w, thigh_c, rng.range(0.4, 0.55), rng.range(0.1, 0.15), "armchair_back")
                }
                _ => {
                    let w = rng.range(1.5, 2.2);
                    let slack = (w - thigh_w) * 0.5 - 0.05;
                    let cx = thigh_c + rng.range(-slack, slack);
                    (w, cx, rng.range(0.35, 0.5), rng.range(0.15, 0.25), "sofa_back")
                }
            };
            let (x0, x1) = (cx - w * 0.5, cx + w * 0.5);
            let (back, z0) =
                backrest(b, name, seat_class, (x0, x1), f.top, tilt, back_h, back_t, gap)?;
            if front - z0 < 0.15 {
                return Err("seat too shallow");
            }
            let bottom = if kind == Kind::Chair { f.top - rng.range(0.03, 0.06) } else { fy + 0.1 };
            let s =
                seat_box(Vec3::new(x0, bottom, z0 - back_t), Vec3::new(x1, f.top, front), &sides)?;
            let (lo, hi) = (s.lo(), s.hi());
            out.solids.push(s);
            out.solids.push(back);
            let (leg_name, leg_size) = match kind {
                Kind::Chair => ("chair_leg", rng.range(0.025, 0.04)),
                Kind::Armchair => ("armchair_leg", 0.05),
                _ => ("sofa_leg", 0.05),
            };
            legs_under(out, b, (leg_name, seat_class), lo, hi, leg_size, 0.01);
            if kind != Kind::Chair {
                let arm_h = f.top + rng.range(0.15, 0.25);
                let arm_w = rng.range(0.1, 0.2);
                let arm_name = if kind == Kind::Sofa { "sofa_arm" } else { "armchair_arm" };
                for s in [-1.0f32, 1.0] {
                    let edge = if s > 0.0 { hi.x } else { lo.x };
                    let body = max_of(
                        b.pts_where(|v| v.y < arm_h + 0.03 && v.z > lo.z && v.z < hi.z)
                            .map(|v| v.x * s),
                    )
                    .unwrap_or(f32::MIN);
                    let inner = (edge * s).max(body + rng.range(0.0, 0.04) + jit(rng) * 0.5) * s;
                    let arm = Solid::support(
                        arm_name,
                        seat_class,
                        Vec3::new(inner, fy + 0.1, lo.z),
                        Vec3::new(inner + s * arm_w, arm_h, hi.z),
                    );
                    out.solids.push(arm);
                }
            }
            out.expect.push(expect(&Region::SEAT, &[seat_class], 3, "no seat contact"));
        }
        Kind::Stool | Kind::Bench | Kind::BedEdge => {
            let (w, depth, t) = match kind {
                Kind::Stool => {
                    let s = rng.range(0.32, 0.42);
                    (s, s, 0.04)
                }
                Kind::Bench => (rng.range(1.2, 2.0), rng.range(0.35, 0.45), 0.05),
                _ => (rng.range(0.9, 1.8), rng.range(1.9, 2.1), rng.range(0.15, 0.25)),
            };
            let slack = ((w - thigh_w) * 0.5 - 0.05).max(0.0);
            let cx =
                thigh_c + rng.range(-slack, slack) * if kind == Kind::Stool { 0.2 } else { 1.0 };
            let (z0, z1) = if kind == Kind::BedEdge {
                let z1 = f.knee_z - rng.range(0.05, 0.15);
                (z1 - depth, z1)
            } else {
                let z0 = f.back_z - rng.range(0.0, 0.06);
                (z0, (z0 + depth).min(front.max(z0 + 0.2)))
            };
            let lo = Vec3::new(cx - w * 0.5, f.top - t, z0);
            let hi = Vec3::new(cx + w * 0.5, f.top, z1);
            let s = seat_box(lo, hi, &sides)?;
            let (lo, hi) = (s.lo(), s.hi());
            out.solids.push(s);
            match kind {
                Kind::Stool => legs_under(out, b, ("stool_leg", STOOL), lo, hi, 0.03, 0.02),
                Kind::Bench => {
                    for x in [lo.x + 0.05, hi.x - 0.1] {
                        let leg = Solid::support(
                            "bench_leg",
                            SEATING,
                            Vec3::new(x, fy, lo.z + 0.02),
                            Vec3::new(x + 0.05, lo.y, hi.z - 0.02),
                        );
                        if !b.penetrates(&leg) {
                            out.solids.push(leg);
                        }
                    }
                }
                _ => {
                    let mut frame = Solid::support(
                        "bed_frame",
                        BED,
                        Vec3::new(lo.x + 0.02, fy + 0.1, lo.z + 0.02),
                        Vec3::new(hi.x - 0.02, lo.y, hi.z - 0.02),
                    );
                    if frame.half.y > 0.01 && fit(&mut frame, b, &[(Z, 1.0)], Vec3::splat(0.02)) {
                        out.solids.push(frame);
                    }
                    out.solids.push(Solid::support(
                        "bed_headboard",
                        BED,
                        Vec3::new(lo.x, fy, lo.z - 0.06),
                        Vec3::new(hi.x, hi.y + rng.range(0.4, 0.7), lo.z),
                    ));
                }
            }
            out.expect.push(expect(&Region::SEAT, &[seat_class], 3, "no seat contact"));
        }
        _ => {
            // a toilet: the bowl from the floor to the seat, the tank behind the back
            let w = rng.range(0.36, 0.42);
            let (tank_t, tank_h) = (rng.range(0.18, 0.22), rng.range(0.3, 0.45));
            let tank_gap = if rng.chance(0.5) { jit(rng) } else { rng.range(0.03, 0.15) };
            let (tank, z0) = backrest(
                b,
                "toilet_tank",
                TOILET,
                (thigh_c - 0.25, thigh_c + 0.25),
                f.top,
                0.0,
                tank_h,
                tank_t,
                tank_gap,
            )?;
            let z1 = (f.knee_z - 0.12).min(z0 + 0.55);
            if z1 - z0 < 0.25 {
                return Err("seat too shallow");
            }
            let s = seat_box(
                Vec3::new(thigh_c - w * 0.5, fy, z0 - tank_t),
                Vec3::new(thigh_c + w * 0.5, f.top, z1),
                &sides,
            )?;
            out.solids.push(s);
            out.solids.push(tank);
            out.expect.push(expect(&Region::SEAT, &[TOILET], 3, "no seat contact"));
        }
    }
    Ok(())
}

fn lie_bed(b: &BodyView, rng: &mut Rng, out: &mut Built) -> Result<(), Reject> {
    let top = out.floor_y;
    let size = b.hi - b.lo;
    let w = rng.range(0.9, 1.8).max(size.x + 0.1);
    let len = rng.range(1.95, 2.15).max(size.z + 0.1);
    let cx = (b.lo.x + b.hi.x) * 0.5 + rng.range(-0.5, 0.5) * (w - size.x - 0.1);
    let head_gap = rng.range(0.03, (len - size.z).clamp(0.04, 0.35));
    let z0 = b.lo.z - head_gap;
    let t = rng.range(0.15, 0.25);
    let fy = top - rng.range(0.45, 0.65);
    out.floor_y = fy;
    let (x0, x1) = (cx - w * 0.5, cx + w * 0.5);
    out.solids.push(Solid::support(
        "bed_mattress",
        BED,
        Vec3::new(x0, top - t, z0),
        Vec3::new(x1, top, z0 + len),
    ));
    out.solids.push(Solid::support(
        "bed_frame",
        BED,
        Vec3::new(x0 + 0.02, fy + 0.1, z0 + 0.02),
        Vec3::new(x1 - 0.02, top - t, z0 + len - 0.02),
    ));
    out.solids.push(Solid::support(
        "bed_headboard",
        BED,
        Vec3::new(x0, fy, z0 - 0.06),
        Vec3::new(x1, top + rng.range(0.4, 0.7), z0),
    ));
    out.rest_class = BED;
    Ok(())
}

fn lie_sofa(b: &BodyView, rng: &mut Rng, out: &mut Built) -> Result<(), Reject> {
    let top = out.floor_y;
    let fy = top - rng.range(0.38, 0.45);
    out.floor_y = fy;
    let size = b.hi - b.lo;
    // the backrest is behind the body: opposite the chest when lying on a side
    let centroid = |r: Region| {
        let p: Vec<Vec3> = b.pts(&[r]).collect();
        p.iter().sum::<Vec3>() / p.len().max(1) as f32
    };
    let facing = centroid(Region::TorsoFront).x - centroid(Region::TorsoBack).x;
    let s = if facing.abs() > 0.05 { -facing.signum() } else { rng.sign() };
    let back_top = top + rng.range(0.3, 0.45);
    let body_edge =
        max_of(b.pts_where(|v| v.y < back_top + 0.03).map(|v| v.x * s)).ok_or("empty")?;
    let inner = (body_edge + rng.range(0.0, 0.08) + jit(rng) * 0.5) * s;
    let depth = rng.range(0.55, 0.75).max(size.x + 0.06);
    let (g0, g1) = (rng.range(0.0, 0.2), rng.range(0.0, 0.2));
    let (z0, z1) = (b.lo.z - g0, b.hi.z + g1);
    let outer = inner - s * depth;
    out.solids.push(Solid::support(
        "sofa_seat",
        SOFA,
        Vec3::new(inner, fy + 0.08, z0),
        Vec3::new(outer, top, z1),
    ));
    let back_t = rng.range(0.15, 0.25);
    out.solids.push(Solid::support(
        "sofa_back",
        SOFA,
        Vec3::new(inner, fy + 0.08, z0),
        Vec3::new(inner + s * back_t, back_top, z1),
    ));
    let arm_top = top + rng.range(0.12, 0.22);
    let arm_t = rng.range(0.15, 0.2);
    for (a, b2) in [(z0 - arm_t, z0), (z1, z1 + arm_t)] {
        out.solids.push(Solid::support(
            "sofa_arm",
            SOFA,
            Vec3::new(inner + s * back_t, fy + 0.08, a),
            Vec3::new(outer, arm_top, b2),
        ));
    }
    if b.penetrates(out.solids.last().ok_or("empty")?) {
        return Err("the armrest cuts the body");
    }
    out.rest_class = SOFA;
    Ok(())
}

/// The room (floor and four walls, one of them `built.wall` if there is one) and distractor
/// furniture, `count` pieces at most, each at least [`CLEARANCE`] from the body.
pub(crate) fn furnish(built: &mut Built, b: &BodyView, rng: &mut Rng, count: usize) {
    let fy = built.floor_y;
    let mut occ = (b.lo, b.hi);
    for s in &built.solids {
        let (lo, hi) = s.aabb();
        occ = (occ.0.min(lo), occ.1.max(hi));
    }
    let mut margin = || rng.range(0.35, 2.0);
    let (mut x0, mut x1, mut z0, mut z1) =
        (occ.0.x - margin(), occ.1.x + margin(), occ.0.z - margin(), occ.1.z + margin());
    if let Some(w) = built.wall {
        if w.negative {
            z0 = w.z;
        } else {
            z1 = w.z;
        }
    }
    x0 = x0.min(x1 - 1.5);
    x1 = x1.max(x0 + 1.5);
    let t = 0.12;
    let h = fy + rng.range(2.4, 3.0);
    let room = |name, class, lo: Vec3, hi: Vec3| Solid::aa(name, class, lo, hi, Role::Room);
    built.solids.push(room(
        "floor",
        FLOOR,
        Vec3::new(x0 - t, fy - 0.2, z0 - t),
        Vec3::new(x1 + t, fy, z1 + t),
    ));
    for negative in [true, false] {
        let z = if negative { z0 } else { z1 };
        let (za, zb) = if negative { (z - t, z) } else { (z, z + t) };
        let door = built.wall.filter(|w| w.negative == negative).and_then(|w| w.door);
        match door {
            Some((dx0, dx1, top, prot)) => {
                let (dz0, dz1) = if negative { (z - 0.04, z + prot) } else { (z - prot, z + 0.04) };
                built.solids.push(Solid::support(
                    "door",
                    DOOR,
                    Vec3::new(dx0, fy, dz0),
                    Vec3::new(dx1, top, dz1),
                ));
                let wall = |lo, hi| room("wall", WALL, lo, hi);
                built.solids.push(wall(Vec3::new(x0 - t, fy, za), Vec3::new(dx0, h, zb)));
                built.solids.push(wall(Vec3::new(dx1, fy, za), Vec3::new(x1 + t, h, zb)));
                built.solids.push(wall(Vec3::new(dx0, top, za), Vec3::new(dx1, h, zb)));
            }
            None => built.solids.push(room(
                "wall",
                WALL,
                Vec3::new(x0 - t, fy, za),
                Vec3::new(x1 + t, h, zb),
            )),
        }
    }
    built.solids.push(room("wall", WALL, Vec3::new(x0 - t, fy, z0), Vec3::new(x0, h, z1)));
    built.solids.push(room("wall", WALL, Vec3::new(x1, fy, z0), Vec3::new(x1 + t, h, z1)));
    // a room wall that is a support counts as one
    if let Some(w) = built.wall {
        for s in built.solids.iter_mut() {
            let face = if w.negative { s.hi().z } else { s.lo().z };
            if s.class == WALL && (face - w.z).abs() < 1e-4 && s.rot == Quat::IDENTITY {
                s.role = Role::Support;
            }
        }
    }

    let mut boxes: Vec<(Vec3, Vec3)> = built
        .solids
        .iter()
        .filter(|s| s.role == Role::Support && s.class != WALL && s.class != DOOR)
        .map(|s| s.aabb())
        .collect();
    let mut placed = 0;
    for _ in 0..count * 8 {
        if placed == count {
            break;
        }
        let (parts, size) = distractor(rng);
        let swap = rng.chance(0.5);
        let size = if swap { Vec3::new(size.z, size.y, size.x) } else { size };
        let (fx, fz) = (rng.chance(0.5), rng.chance(0.5));
        let free = Vec3::new(x1 - x0 - size.x, 0.0, z1 - z0 - size.z);
        if free.x < 0.02 || free.z < 0.02 {
            continue;
        }
        let mut at = Vec3::new(x0 + rng.f32() * free.x, fy, z0 + rng.f32() * free.z);
        if rng.chance(0.6) {
            // against a wall
            match rng.index(4) {
                0 => at.x = x0,
                1 => at.x = x1 - size.x,
                2 => at.z = z0,
                _ => at.z = z1 - size.z,
            }
        }
        let (lo, hi) = (at, at + size);
        if b.clearance(lo, hi) < CLEARANCE || boxes.iter().any(|o| aabb_gap(*o, (lo, hi)) < 0.05) {
            continue;
        }
        boxes.push((lo, hi));
        placed += 1;
        for mut p in parts {
            let (mut plo, mut phi) = (p.lo(), p.hi());
            if swap {
                plo = Vec3::new(plo.z, plo.y, plo.x);
                phi = Vec3::new(phi.z, phi.y, phi.x);
            }
            if fx {
                (plo.x, phi.x) = (size.x - phi.x, size.x - plo.x);
            }
            if fz {
                (plo.z, phi.z) = (size.z - phi.z, size.z - plo.z);
            }
            p.set(plo, phi);
            built.solids.push(p.shifted(at));
        }
    }
}

/// One piece of distractor furniture: its parts in a footprint `[0, size]` (y = 0 the floor).
fn distractor(rng: &mut Rng) -> (Vec<Solid>, Vec3) {
    let d = |name, class, lo: Vec3, hi: Vec3| Solid::aa(name, class, lo, hi, Role::Distractor);
    let v = Vec3::new;
    let legs = |parts: &mut Vec<Solid>, name, class, size: Vec3, top: f32, s: f32| {
        for (x, z) in [(0.02, 0.02), (size.x - s - 0.02, 0.02), (0.02, size.z - s - 0.02)] {
            parts.push(d(name, class, v(x, 0.0, z), v(x + s, top, z + s)));
        }
        let (x, z) = (size.x - s - 0.02, size.z - s - 0.02);
        parts.push(d(name, class, v(x, 0.0, z), v(x + s, top, z + s)));
    };
    let mut p = Vec::new();
    let size;
    match rng.weighted(&[3.0, 3.0, 2.0, 1.5, 1.5, 1.5, 1.0, 1.0, 1.0, 1.0, 1.0]) {
        0 => {
            size = v(rng.range(0.8, 1.6), rng.range(0.7, 0.78), rng.range(0.6, 1.0));
            p.push(d("table_top", TABLE, v(0.0, size.y - 0.04, 0.0), size));
            legs(&mut p, "table_leg", TABLE, size, size.y - 0.04, 0.05);
        }
        1 => {
            size = v(0.45, 0.9, 0.45);
            p.push(d("chair_seat", CHAIR, v(0.0, 0.42, 0.0), v(0.45, 0.46, 0.45)));
            p.push(d("chair_back", CHAIR, v(0.0, 0.46, 0.0), v(0.45, 0.9, 0.03)));
            legs(&mut p, "chair_leg", CHAIR, size, 0.42, 0.03);
        }
        2 => {
            size = v(rng.range(0.4, 1.2), rng.range(0.6, 2.0), rng.range(0.35, 0.6));
            p.push(d("cabinet", CABINET, Vec3::ZERO, size));
        }
        3 => {
            size = v(rng.range(0.6, 1.2), rng.range(1.4, 2.1), rng.range(0.25, 0.4));
            p.push(d("bookshelf", SHELVING, Vec3::ZERO, size));
        }
        4 => {
            size = v(rng.range(1.5, 2.2), 0.85, rng.range(0.8, 0.95));
            p.push(d("sofa_seat", SOFA, v(0.0, 0.1, 0.0), v(size.x, 0.42, size.z)));
            p.push(d("sofa_back", SOFA, v(0.0, 0.42, 0.0), v(size.x, 0.85, 0.2)));
            p.push(d("sofa_arm", SOFA, v(0.0, 0.42, 0.2), v(0.18, 0.62, size.z)));
            p.push(d("sofa_arm", SOFA, v(size.x - 0.18, 0.42, 0.2), v(size.x, 0.62, size.z)));
            legs(&mut p, "sofa_leg", SOFA, size, 0.1, 0.05);
        }
        5 => {
            size = v(rng.range(1.4, 1.8), rng.range(0.9, 1.2), rng.range(2.0, 2.2));
            p.push(d("bed_frame", BED, v(0.0, 0.0, 0.06), v(size.x, 0.3, size.z)));
            p.push(d("bed_mattress", BED, v(0.02, 0.3, 0.08), v(size.x - 0.02, 0.52, size.z)));
            p.push(d("bed_headboard", BED, Vec3::ZERO, v(size.x, size.y, 0.06)));
            p.push(d("pillow", CUSHION, v(0.1, 0.52, 0.1), v(0.6, 0.64, 0.5)));
        }
        6 => {
            size = v(0.5, rng.range(0.8, 1.6), 0.5);
            p.push(d("plant_pot", PLANT, v(0.1, 0.0, 0.1), v(0.4, 0.35, 0.4)));
            p.push(d("plant_leaves", PLANT, v(0.0, 0.35, 0.0), v(0.5, size.y, 0.5)));
        }
        7 => {
            size = v(rng.range(1.0, 1.8), 1.15, 0.4);
            p.push(d("media_cabinet", CABINET, Vec3::ZERO, v(size.x, 0.5, 0.4)));
            p.push(d("tv_screen", TV, v(0.15 * size.x, 0.55, 0.15), v(0.85 * size.x, 1.15, 0.2)));
        }
        8 => {
            size = v(0.36, rng.range(1.4, 1.8), 0.36);
            p.push(d("lamp_pole", LIGHTING, v(0.16, 0.0, 0.16), v(0.2, size.y - 0.3, 0.2)));
            p.push(d("lamp_shade", LIGHTING, v(0.0, size.y - 0.3, 0.0), size));
        }
        9 => {
            let s = rng.range(0.3, 0.6);
            size = v(s, s * rng.range(0.6, 1.0), s * rng.range(0.7, 1.0));
            p.push(d("storage_box", OBJECTS, Vec3::ZERO, size));
        }
        _ => {
            size = v(rng.range(0.8, 1.2), rng.range(0.8, 1.1), 0.45);
            p.push(d("chest_of_drawers", CHEST, Vec3::ZERO, size));
        }
    }
    (p, size)
}

/// The corners of each box face, outwards (corner i has +x if bit 0, +y if bit 1, +z if bit 2).
const FACES: [[u32; 4]; 6] =
    [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]];

/// The scene of the solids: one labelled part per solid, 12 triangles each.
pub(crate) fn scene_of(solids: &[Solid]) -> Scene {
    let mut scene = Scene { path: "synthetic".into(), ..Default::default() };
    for (p, s) in solids.iter().enumerate() {
        let base = scene.vertices.len() as u32;
        scene.vertices.extend(s.corners());
        for f in FACES {
            let [a, b, c, d] = f.map(|i| base + i);
            scene.triangles.push([a, b, c]);
            scene.triangles.push([a, c, d]);
            scene.triangle_part.extend([p as u32, p as u32]);
        }
        let c = crate::features::class_color(s.class).map(|x| (x as f32 / 255.0).powf(2.2));
        scene.parts.push(Part {
            name: s.name.to_string(),
            names: vec![s.name.to_string()],
            label: s.class,
            label_source: LabelSource::Override,
            base_color: [c[0], c[1], c[2], 1.0],
            groups: Vec::new(),
        });
    }
    scene
}

/// A signed distance field over the box of `points`, evaluated exactly from the solids (the
/// union of closed boxes: negative inside any box), labels from the nearest box. For closed boxes
/// this is what [`Sdf::build`]'s connectivity rule gives (their insides are enclosed, the floor is
/// ground), without building a room-sized grid per sample. Only the grid points whose cells hold
/// one of `points` are evaluated (the field is sampled there and nowhere else); the others read
/// +1 m.
pub(crate) fn sign_field(solids: &[Solid], points: &[Vec3], voxel: f32) -> Sdf {
    let (lo, hi) = points.iter().fold((Vec3::MAX, Vec3::MIN), |(l, h), v| (l.min(*v), h.max(*v)));
    let origin = lo - Vec3::splat(voxel);
    let dims = (((hi - lo) / voxel).ceil().as_uvec3() + UVec3::splat(3)).max(UVec3::splat(2));
    let reach = (origin - Vec3::splat(voxel), origin + dims.as_vec3() * voxel + Vec3::splat(voxel));
    let near: Vec<&Solid> = solids.iter().filter(|s| aabb_gap(s.aabb(), reach) <= 0.0).collect();
    let n = (dims.x * dims.y * dims.z) as usize;
    let mut values = vec![1.0f32; n];
    let mut labels = vec![crate::scene::labels::VOID; n];
    let mut done = vec![false; n];
    let max = (dims - UVec3::ONE).as_vec3();
    let (nx, ny) = (dims.x as usize, dims.y as usize);
    for p in points {
        // the cell `Sdf::value_and_gradient` interpolates in
        let g = ((*p - origin) / voxel).clamp(Vec3::ZERO, max);
        let i = g.floor().min(max - Vec3::ONE).max(Vec3::ZERO).as_uvec3();
        for c in 0..8u32 {
            let q = i + UVec3::new(c & 1, (c >> 1) & 1, (c >> 2) & 1);
            let k = q.x as usize + nx * (q.y as usize + ny * q.z as usize);
            if std::mem::replace(&mut done[k], true) {
                continue;
            }
            let x = origin + q.as_vec3() * voxel;
            for s in &near {
                let d = s.sdf(x);
                if d < values[k] {
                    values[k] = d;
                    labels[k] = s.class;
                }
            }
        }
    }
    let settings = SdfSettings { voxel, padding: voxel, sheet_thickness: 0.0 };
    Sdf::new(origin, voxel, dims, &values, labels, settings).expect("one value and label per point")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::labels::{LabelMap, class_id};

    #[test]
    fn class_ids_match_the_label_list() {
        for (id, name) in [
            (WALL, "wall"),
            (FLOOR, "floor"),
            (CHAIR, "chair"),
            (DOOR, "door"),
            (TABLE, "table"),
            (CABINET, "cabinet"),
            (CUSHION, "cushion"),
            (SOFA, "sofa"),
            (BED, "bed"),
            (CHEST, "chest_of_drawers"),
            (PLANT, "plant"),
            (TOILET, "toilet"),
            (STOOL, "stool"),
            (TV, "tv_monitor"),
            (COUNTER, "counter"),
            (LIGHTING, "lighting"),
            (SHELVING, "shelving"),
            (SEATING, "seating"),
            (OBJECTS, "objects"),
        ] {
            assert_eq!(class_id(name), Some(id), "{name}");
        }
        // every distractor's names label themselves
        let m = LabelMap::bundled();
        for i in 0..400 {
            let mut rng = Rng::new(5, i, 0);
            for p in distractor(&mut rng).0 {
                assert_eq!(m.classify_name(p.name).map(|c| c.0), Some(p.class), "{}", p.name);
            }
        }
    }

    #[test]
    fn boxes_face_outwards_and_their_distance_is_exact() {
        let s = Solid {
            name: "x",
            class: 1,
            center: Vec3::new(1.0, 2.0, 3.0),
            half: Vec3::new(0.5, 0.2, 0.1),
            rot: Quat::from_rotation_x(0.3),
            role: Role::Support,
        };
        let scene = scene_of(std::slice::from_ref(&s));
        for t in &scene.triangles {
            let [a, b, c] = t.map(|i| scene.vertices[i as usize]);
            let n = (b - a).cross(c - a);
            assert!(n.dot((a + b + c) / 3.0 - s.center) > 0.0);
        }
        assert!((s.sdf(s.center) + 0.1).abs() < 1e-5);
        let top = s.center + s.rot * Vec3::new(0.0, 0.2 + 0.07, 0.0);
        assert!((s.sdf(top) - 0.07).abs() < 1e-5);
    }
}
