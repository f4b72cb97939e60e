//! What a room affords a person, found by geometry: the floor, seat tops with the side their
//! backrest is on, beds with their head end, table tops, and the narrow ledges (armrests, the
//! tops of backs and headboards) nobody sits on. Names only help: a part labelled `table` is
//! no seat, a part labelled `bed` is a bed even where it is short.
//!
//! The scene is seen from above through [`columns`] (rays straight down every 5 cm), the hits
//! are grown into level [`regions`], and each region is classified by its height above the
//! floor, its extents and its class ([`Kind`]); [`sides`] then finds the backs of seats and the
//! head ends of beds. Placement starts its search on the surfaces that suit a pose
//! (`place::search`), and the judge of plausible use (`place::plausible`) reads them too.

pub mod columns;
pub mod regions;
pub mod sides;

use super::world::World;
use crate::scene::labels::class_id;
use columns::Columns;
use glam::{Vec2, Vec3};
use regions::Region;
use serde::Serialize;

/// The spacing of the downward rays (metres).
pub const COLUMN_STEP: f32 = 0.05;

/// The width one person takes on a seat (metres): a sofa 1.9 m long seats three.
pub const SEAT_WIDTH: f32 = 0.6;

/// How far in front of its backrest a seated person's pelvis joint is (metres).
pub const PELVIS_FROM_BACK: f32 = 0.17;

/// What a surface affords.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// The floor (and whatever lies level with it: rugs, mats).
    Floor,
    /// A seat top: 0.2-0.85 m above the floor, at least 0.25 m deep, with head room.
    Seat,
    /// A bed's top: long and wide enough to lie on.
    Bed,
    /// A table, desk or counter top (or a cabinet's): things go there, people do not.
    Table,
    /// Narrower than [`LEDGE_WIDTH`]: an armrest, the top of a back or a headboard, a rail.
    Ledge,
    /// A surface lying on a seat or bed inside its outline: a pillow, a loose cushion.
    OnTop,
    /// Anything else (shelves, the top of a wardrobe, a low step).
    Other,
}

/// The least length of a seat a person can lie on (metres): an adult is about 1.75 m long, so
/// a two-seater is no bed.
pub const LIE_LENGTH: f32 = 1.75;

/// Surfaces narrower than this are ledges (metres).
pub const LEDGE_WIDTH: f32 = 0.2;

/// A classified surface.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Surface {
    /// What it affords.
    pub kind: Kind,
    /// Height above the floor (metres; the absolute height where there is no floor).
    pub height: f32,
    /// Absolute height (metres, +Y).
    pub y: f32,
    /// Centre of its outline, x and z.
    pub centre: [f32; 2],
    /// Its long axis and its short one (unit, x-z).
    pub axes: [[f32; 2]; 2],
    /// Half length and half width (metres).
    pub half: [f32; 2],
    /// Area (m²).
    pub area: f32,
    /// The class most of it has.
    pub class: String,
    /// The scene part most of it belongs to.
    pub part: u32,
    /// Seats: the unit direction from the centre towards the backrest, if any.
    pub backrest: Option<[f32; 2]>,
    /// Beds and seats long enough to lie on: the unit direction along the long axis towards
    /// the head end, if the pillows or boards tell.
    pub head_end: Option<[f32; 2]>,
    /// Seats: long enough ([`LIE_LENGTH`]) and deep enough (0.45 m) to lie on, as a sofa.
    pub lie_able: bool,
}

impl Surface {
    /// Whether the point (x, z) lies inside the surface's outline, grown by `margin`.
    pub fn contains(&self, x: f32, z: f32, margin: f32) -> bool {
        let d = Vec2::new(x, z) - Vec2::from(self.centre);
        d.dot(Vec2::from(self.axes[0])).abs() <= self.half[0] + margin
            && d.dot(Vec2::from(self.axes[1])).abs() <= self.half[1] + margin
    }

    /// The seating places along a seat: one per [`SEAT_WIDTH`], each where a pelvis sits (set
    /// back towards the backrest) with the direction the person faces.
    pub fn seat_slots(&self) -> Vec<([f32; 2], Option<[f32; 2]>)> {
        let c = Vec2::from(self.centre);
        let a = Vec2::from(self.axes[0]);
        let (along, depth_half, back) = match self.backrest.map(Vec2::from) {
            Some(back) => {
                let along = Vec2::new(-back.y, back.x);
                let (len, depth) = if back.dot(a).abs() > 0.7 {
                    (self.half[1], self.half[0])
                } else {
                    (self.half[0], self.half[1])
                };
                (along * len, depth, Some(back))
            }
            None => (a * self.half[0], self.half[1], None),
        };
        let length = 2.0 * along.length();
        let n = ((length + 0.1) / SEAT_WIDTH).floor().max(1.0) as usize;
        let dir = along.normalize_or_zero();
        (0..n)
            .map(|k| {
                let s = -length / 2.0 + (k as f32 + 0.5) * length / n as f32;
                let mut p = c + dir * s;
                if let Some(back) = back {
                    p += back * (depth_half - PELVIS_FROM_BACK).max(0.0);
                }
                (p.into(), back.map(|b| (-b).into()))
            })
            .collect()
    }
}

/// What a scene affords.
#[derive(Debug, Clone, Default)]
pub struct Affordances {
    /// The floor's height, if the scene has a floor.
    pub floor: Option<f32>,
    /// The surfaces.
    pub surfaces: Vec<Surface>,
    /// The downward rays behind them.
    pub columns: Columns,
    /// The surface of each column hit (index into `surfaces`).
    pub of_hit: Vec<Vec<u32>>,
}

const NOT_SEATS: [&str; 14] = [
    "table",
    "counter",
    "cabinet",
    "chest_of_drawers",
    "shelving",
    "sink",
    "appliances",
    "tv_monitor",
    "fireplace",
    "bathtub",
    "shower",
    "wall",
    "ceiling",
    "window",
];

const BEDS: [&str; 1] = ["bed"];

/// Classes of things people sit on: never taken for a bed by their size alone.
const SEATS: [&str; 5] = ["chair", "sofa", "stool", "seating", "toilet"];

impl Affordances {
    /// Finds the surfaces of a scene.
    pub fn find(world: &World) -> Affordances {
        let columns = Columns::cast(world.scene, world.bvh, world.sdf, COLUMN_STEP);
        let (regions, of_hit) = regions::grow(&columns);
        let floor = floor_height(&regions);
        let ids = |names: &[&str]| names.iter().filter_map(|n| class_id(n)).collect::<Vec<u8>>();
        let (not_seats, beds, seats) = (ids(&NOT_SEATS), ids(&BEDS), ids(&SEATS));
        let class_of = |r: &Region| {
            // the most common named class; unlabeled only when nothing else is there
            let unl = crate::scene::labels::UNLABELED;
            r.labels.iter().find(|(l, _)| *l != unl).or(r.labels.first()).map_or(unl, |l| l.0)
        };
        let mut surfaces: Vec<Surface> = regions
            .iter()
            .map(|r| {
                let class = class_of(r);
                let h = r.height - floor.unwrap_or(0.0);
                let [len, wid] = r.half.map(|x| 2.0 * x);
                let kind = if floor.is_some() && h.abs() < 0.04 {
                    Kind::Floor
                } else if wid < LEDGE_WIDTH {
                    Kind::Ledge
                } else if not_seats.contains(&class) {
                    // a chair its names call a desk (`chair_desk`): seat-sized, seat-high, and
                    // with a back of its own rising behind it
                    let seat_like = (0.3..=0.65).contains(&h) && wid >= 0.3 && r.area <= 0.5;
                    if seat_like && sides::backrest(world.bvh, world.scene, r).is_some() {
                        Kind::Seat
                    } else if h > 0.3 {
                        Kind::Table
                    } else {
                        Kind::Other
                    }
                } else if (0.15..=1.0).contains(&h)
                    && len >= 1.5
                    && wid >= 0.6
                    && (beds.contains(&class)
                        || (!seats.contains(&class) && len >= 1.7 && wid >= 0.8 && h <= 0.75))
                {
                    Kind::Bed
                } else if h >= 0.55 && r.area >= 0.25 && !seats.contains(&class) {
                    Kind::Table
                } else if (0.2..=0.85).contains(&h)
                    && wid >= 0.25
                    && r.area >= 0.06
                    && head_room(world, &columns, r) >= 0.6
                {
                    Kind::Seat
                } else {
                    Kind::Other
                };
                Surface {
                    kind,
                    height: h,
                    y: r.height,
                    centre: r.centre.into(),
                    axes: r.axes.map(Into::into),
                    half: r.half,
                    area: r.area,
                    class: crate::scene::labels::CLASSES[class as usize].to_string(),
                    part: r.parts.first().map_or(0, |p| p.0),
                    backrest: None,
                    head_end: None,
                    lie_able: false,
                }
            })
            .collect();
        // pillows and loose cushions: inside a lower seat's or bed's outline, a little above it
        let holders: Vec<usize> = (0..surfaces.len())
            .filter(|&i| matches!(surfaces[i].kind, Kind::Seat | Kind::Bed))
            .collect();
        for i in 0..surfaces.len() {
            if !matches!(surfaces[i].kind, Kind::Seat | Kind::Other | Kind::Ledge) {
                continue;
            }
            let [x, z] = surfaces[i].centre;
            let on = holders.iter().any(|&j| {
                let above = surfaces[i].y - surfaces[j].y;
                j != i
                    && (0.0..=0.4).contains(&above)
                    && surfaces[j].area > surfaces[i].area
                    && surfaces[j].contains(x, z, 0.0)
            });
            if on {
                surfaces[i].kind = Kind::OnTop;
            }
        }
        let cell = columns.step * columns.step;
        for i in 0..surfaces.len() {
            let r = &regions[i];
            match surfaces[i].kind {
                Kind::Seat => {
                    let s = &mut surfaces[i];
                    s.backrest = sides::backrest(world.bvh, world.scene, r).map(Into::into);
                    s.lie_able = 2.0 * s.half[0] >= LIE_LENGTH && 2.0 * s.half[1] >= 0.45;
                    if s.lie_able {
                        s.head_end = sides::head_end(&columns, world.bvh, world.scene, r, r.height)
                            .map(Into::into);
                    }
                }
                Kind::Bed => {
                    // the bed's outline takes in the pillows lying on it: they can cover a
                    // third of a double bed, which would leave it wider than long
                    let mut samples = r.samples.clone();
                    for (j, t) in surfaces.iter().enumerate() {
                        let [x, z] = t.centre;
                        if t.kind == Kind::OnTop
                            && (0.0..=0.4).contains(&(t.y - r.height))
                            && surfaces[i].contains(x, z, 0.0)
                        {
                            samples.extend_from_slice(&regions[j].samples);
                        }
                    }
                    let mut whole = regions::stats(&columns, samples, cell);
                    whole.height = r.height;
                    let end = sides::head_end(&columns, world.bvh, world.scene, &whole, r.height);
                    // the long axis is the one the head end lies on
                    if let Some(e) = end
                        && e.dot(whole.axes[1]).abs() > 0.7
                    {
                        whole.axes = [whole.axes[1], -whole.axes[0]];
                        whole.half = [whole.half[1], whole.half[0]];
                    }
                    let s = &mut surfaces[i];
                    s.centre = whole.centre.into();
                    s.axes = whole.axes.map(Into::into);
                    s.half = whole.half;
                    s.area = whole.area;
                    s.head_end = end.map(Into::into);
                }
                _ => {}
            }
        }
        Affordances { floor, surfaces, columns, of_hit }
    }

    /// The surface right under a point: the highest one of its column at or below it (within
    /// `reach` metres), if any.
    pub fn under(&self, p: Vec3, reach: f32) -> Option<&Surface> {
        let c = self.columns.column(p.x, p.z)?;
        self.columns.hits[c]
            .iter()
            .zip(&self.of_hit[c])
            .find(|(h, _)| h.y <= p.y + 0.02 && p.y - h.y <= reach)
            .map(|(_, &s)| &self.surfaces[s as usize])
    }

    /// The highest surface of one of `kinds` whose outline, grown by `margin`, holds the point
    /// (x, z) and whose top lies at most `reach` below it: what a pelvis joint sits or lies on
    /// (the joint can be a few centimetres past a small stool's edge while the buttocks are on
    /// it).
    pub fn near(&self, p: Vec3, kinds: &[Kind], margin: f32, reach: f32) -> Option<&Surface> {
        self.surfaces
            .iter()
            .filter(|s| kinds.contains(&s.kind) && s.contains(p.x, p.z, margin))
            .filter(|s| s.y <= p.y + 0.02 && p.y - s.y <= reach)
            .max_by(|a, b| a.y.total_cmp(&b.y))
    }

    /// Whether anything can be lain on: a bed, or a seat long enough (a sofa).
    pub fn has_lie_surface(&self) -> bool {
        self.surfaces.iter().any(|s| s.kind == Kind::Bed || (s.kind == Kind::Seat && s.lie_able))
    }

    /// The surfaces of a kind.
    pub fn of_kind(&self, kind: Kind) -> impl Iterator<Item = (usize, &Surface)> {
        self.surfaces.iter().enumerate().filter(move |(_, s)| s.kind == kind)
    }

    /// The columns whose highest surface within 2 m above the floor is the floor itself: open
    /// floor, where a person can stand (centres in x and z, on a `step` grid).
    pub fn open_floor(&self, step: f32) -> Vec<[f32; 2]> {
        let Some(floor) = self.floor else { return Vec::new() };
        let every = ((step / self.columns.step).round() as usize).max(1);
        let mut out = Vec::new();
        for iz in (0..self.columns.nz).step_by(every) {
            for ix in (0..self.columns.nx).step_by(every) {
                let c = ix + self.columns.nx * iz;
                let first = self.columns.hits[c]
                    .iter()
                    .zip(&self.of_hit[c])
                    .find(|(h, _)| h.y <= floor + 2.0);
                if let Some((_, &s)) = first
                    && self.surfaces[s as usize].kind == Kind::Floor
                {
                    out.push(self.columns.centre(c));
                }
            }
        }
        out
    }
}

/// The floor: the largest surface among the lowest ones (within 15 cm of the lowest level
/// surface), if it is at least 1 m².
fn floor_height(regions: &[Region]) -> Option<f32> {
    let lowest = regions.iter().map(|r| r.height).fold(f32::INFINITY, f32::min);
    regions
        .iter()
        .filter(|r| r.height <= lowest + 0.15 && r.area >= 1.0)
        .max_by(|a, b| a.area.total_cmp(&b.area))
        .map(|r| r.height)
}

/// The share of a surface's samples with 0.25 m of free space above them.
fn head_room(world: &World, columns: &Columns, r: &Region) -> f32 {
    let free = r
        .samples
        .iter()
        .filter(|&&(c, k)| {
            let [x, z] = columns.centre(c);
            world.sdf.value(Vec3::new(x, columns.hits[c][k].y + 0.25, z)) > 0.05
        })
        .count();
    free as f32 / r.samples.len().max(1) as f32
}
