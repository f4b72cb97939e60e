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
//!
//! The files: `solids` (the boxes, and the scene and sign field made of them), `layouts` (the
//! layout templates), `supports` (what the body stands, reaches, leans or lies on), `seats`
//! (chairs, sofas, stools, benches, bed edges and toilets) and `furnishing` (the room and its
//! distractor furniture).

mod furnishing;
mod layouts;
mod seats;
mod solids;
mod supports;

pub(crate) use furnishing::furnish;
pub(crate) use layouts::Kind;
pub(crate) use layouts::is_real;
pub use layouts::{LAYOUTS, LayoutSpec};
pub(crate) use solids::{Role, Solid, scene_of, sign_field};
pub(crate) use supports::build;

use super::regions::{BodyRegions, Region};
use super::rng::Rng;
use crate::scene::labels;
use glam::Vec3;
use solids::aabb_gap;
use std::sync::LazyLock;

/// The class ids the builder gives its pieces, looked up by name in [`crate::scene::labels`]
/// (whose class list is the one source of the numbers).
pub(crate) struct Classes {
    pub wall: u8,
    pub floor: u8,
    pub chair: u8,
    pub door: u8,
    pub table: u8,
    pub cabinet: u8,
    pub cushion: u8,
    pub sofa: u8,
    pub bed: u8,
    /// `chest_of_drawers`.
    pub chest: u8,
    pub plant: u8,
    pub toilet: u8,
    pub stool: u8,
    /// `tv_monitor`.
    pub tv: u8,
    pub counter: u8,
    pub lighting: u8,
    pub shelving: u8,
    pub seating: u8,
    pub objects: u8,
}

impl Classes {
    /// Looks every class up by name.
    fn look_up() -> Self {
        let id = |name: &str| {
            labels::class_id(name).unwrap_or_else(|| panic!("`{name}` is not a scene class"))
        };
        Self {
            wall: id("wall"),
            floor: id("floor"),
            chair: id("chair"),
            door: id("door"),
            table: id("table"),
            cabinet: id("cabinet"),
            cushion: id("cushion"),
            sofa: id("sofa"),
            bed: id("bed"),
            chest: id("chest_of_drawers"),
            plant: id("plant"),
            toilet: id("toilet"),
            stool: id("stool"),
            tv: id("tv_monitor"),
            counter: id("counter"),
            lighting: id("lighting"),
            shelving: id("shelving"),
            seating: id("seating"),
            objects: id("objects"),
        }
    }
}

/// The builder's class ids, looked up once.
pub(crate) static CLASS: LazyLock<Classes> = LazyLock::new(Classes::look_up);

/// Body vertices deeper than this inside a solid make the layout fail (supports sink by at most
/// 2 cm by construction).
pub(crate) const PENETRATION: f32 = 0.03;
/// The least distance between a distractor and the body.
pub(crate) const CLEARANCE: f32 = 0.3;

/// Why a layout was refused (a short reason, counted in the stats).
pub(crate) type Reject = &'static str;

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
    /// The class of what the body rests on (lying) or the floor's.
    pub rest_class: u8,
    /// Boxes the room must hold and distractors keep clear of: real pieces, which are not
    /// solids.
    pub keep_clear: Vec<(Vec3, Vec3)>,
}

/// Support jitter: `N(0, 1 cm)` clamped to 2 cm; positive is a gap, negative a sink.
pub(crate) fn jit(rng: &mut Rng) -> f32 {
    rng.gauss(0.01, 0.02)
}

/// A contact the sample must show ([`Expect`]).
fn expect(regions: &'static [Region], classes: &[u8], min: usize, reason: Reject) -> Expect {
    Expect { regions, classes: classes.to_vec(), min, reason }
}

/// Four legs of `size` square, `inset` in from the corners of the top from `lo` to `hi`, from the
/// floor to the top's underside (`(name, class)` their part).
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::labels::{LabelMap, class_id};
    use crate::synth::rng::Rng;

    #[test]
    fn class_ids_match_the_label_list() {
        let c = &*CLASS;
        for (id, name) in [
            (c.wall, "wall"),
            (c.floor, "floor"),
            (c.chair, "chair"),
            (c.door, "door"),
            (c.table, "table"),
            (c.cabinet, "cabinet"),
            (c.cushion, "cushion"),
            (c.sofa, "sofa"),
            (c.bed, "bed"),
            (c.chest, "chest_of_drawers"),
            (c.plant, "plant"),
            (c.toilet, "toilet"),
            (c.stool, "stool"),
            (c.tv, "tv_monitor"),
            (c.counter, "counter"),
            (c.lighting, "lighting"),
            (c.shelving, "shelving"),
            (c.seating, "seating"),
            (c.objects, "objects"),
        ] {
            assert_eq!(class_id(name), Some(id), "{name}");
        }
        // every distractor's names label themselves
        let m = LabelMap::bundled();
        for i in 0..400 {
            let mut rng = Rng::new(5, i, 0);
            for p in furnishing::distractor(&mut rng).0 {
                assert_eq!(m.classify_name(p.name).map(|c| c.0), Some(p.class), "{}", p.name);
            }
        }
    }
}
