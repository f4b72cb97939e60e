//! Floors and walls found by their shape where no name said anything (`Mesh_0`, `Object001`,
//! `Cube.003`): only parts still unlabeled after every name was read, never parts labelled by
//! hand, and after [`super::ceiling`] (which takes the level surfaces at the top first).
//!
//! - A **floor** is a part most of whose area ([`MIN_SHARE`]) is level (within about 25 degrees
//!   of horizontal) and lies in the bottom [`BOTTOM_BAND`] of the scene, that area covering at
//!   least [`MIN_FLOOR_COVER`] of the scene's footprint (its bounding box in x and z) and
//!   [`MIN_FLOOR_AREA`] in all.
//! - A **wall** is a part, in a scene at least [`MIN_ROOM_HEIGHT`](super::ceiling::MIN_ROOM_HEIGHT) tall, most of whose area
//!   ([`MIN_SHARE`]) is vertical (within about 12 degrees), whose height is at least
//!   [`WALL_HEIGHT_SHARE`] of the scene's, whose vertical area is at least [`MIN_WALL_AREA`],
//!   and at least [`MIN_BOUNDARY_SHARE`] of that area lies within [`BOUNDARY_BAND`] of one side
//!   of the scene's footprint (each of its triangles wholly within it): a wall at the room's
//!   edge, not a wardrobe standing against it, whose sides reach into the room.
//!
//! Normals are not consulted (real files flip them). Each part labelled so gets
//! [`LabelSource::Shape`] and a warning names it.

use super::labels::{CLASSES, UNLABELED, class_id};
use super::{LabelSource, Scene};
use glam::Vec3;

use super::ceiling::MIN_ROOM_HEIGHT;

/// How far above the scene's lowest point a floor's level surfaces lie (metres).
pub const BOTTOM_BAND: f32 = 0.3;

/// The least share of the scene's footprint a floor covers.
pub const MIN_FLOOR_COVER: f32 = 0.25;

/// The least level area of a floor in the bottom band (square metres): a sofa's flat base in a
/// file of the sofa alone is no floor.
pub const MIN_FLOOR_AREA: f32 = 2.0;

/// The least share of a part's area that must be level and low (a floor) or vertical (a wall).
pub const MIN_SHARE: f32 = 0.6;

/// The least height of a wall, as a share of the scene's height.
pub const WALL_HEIGHT_SHARE: f32 = 0.8;

/// The least vertical area of a wall (square metres).
pub const MIN_WALL_AREA: f32 = 1.5;

/// How far inside a side of the scene's footprint a wall's triangles lie (metres): a wall's
/// thickness, less than a wardrobe's depth.
pub const BOUNDARY_BAND: f32 = 0.45;

/// The least share of a wall's vertical area that lies in the band at the boundary.
pub const MIN_BOUNDARY_SHARE: f32 = 0.7;

/// The rule a floor found by shape records in [`LabelSource::Shape`].
pub const FLOOR_RULE: &str = "a large level surface at the bottom";

/// The rule a wall found by shape records in [`LabelSource::Shape`].
pub const WALL_RULE: &str = "a large vertical surface at the edge, the room's height";

/// Labels the unlabeled parts that are floors or walls by shape, and returns one warning naming
/// them (none when there are none).
pub(crate) fn label_by_shape(scene: &mut Scene) -> Vec<String> {
    let (Some(floor), Some(wall)) = (class_id("floor"), class_id("wall")) else {
        return Vec::new();
    };
    let candidates: Vec<bool> = scene
        .parts
        .iter()
        .map(|p| p.label == UNLABELED && p.label_source == LabelSource::Unlabeled)
        .collect();
    if !candidates.contains(&true) {
        return Vec::new();
    }
    let (lo, hi) = scene.bounds();
    let footprint = (hi.x - lo.x) * (hi.z - lo.z);
    let height = hi.y - lo.y;
    let n = scene.parts.len();
    // per part: its whole area, its level area in the bottom band, its vertical area, the part
    // of that in a band at the boundary, and its lowest and highest points
    let mut area = vec![0.0f64; n];
    let mut low = vec![0.0f64; n];
    let mut vertical = vec![0.0f64; n];
    let mut edge = vec![0.0f64; n];
    let mut y_range = vec![(f32::MAX, f32::MIN); n];
    let in_band = |c: [Vec3; 3]| {
        let near = |f: &dyn Fn(Vec3) -> f32| c.iter().all(|p| f(*p) <= BOUNDARY_BAND);
        near(&|p| p.x - lo.x)
            || near(&|p| hi.x - p.x)
            || near(&|p| p.z - lo.z)
            || near(&|p| hi.z - p.z)
    };
    for (t, tri) in scene.triangles.iter().enumerate() {
        let p = scene.triangle_part[t] as usize;
        if !candidates[p] {
            continue;
        }
        let c = tri.map(|i| scene.vertices[i as usize]);
        let [a, b, cc] = c;
        let nrm = (b - a).cross(cc - a);
        let len = nrm.length();
        let half = 0.5 * f64::from(len);
        area[p] += half;
        for v in c {
            y_range[p] = (y_range[p].0.min(v.y), y_range[p].1.max(v.y));
        }
        if len <= 0.0 {
            continue;
        }
        if nrm.y.abs() > 0.9 * len && (a + b + cc).y / 3.0 <= lo.y + BOTTOM_BAND {
            low[p] += half;
        }
        if nrm.y.abs() < 0.2 * len {
            vertical[p] += half;
            if in_band(c) {
                edge[p] += half;
            }
        }
    }
    let share = f64::from(MIN_SHARE);
    let mut found = Vec::new();
    for (p, part) in scene.parts.iter_mut().enumerate() {
        if !candidates[p] || area[p] <= 0.0 {
            continue;
        }
        let is_floor = footprint > 0.0
            && low[p] >= share * area[p]
            && low[p] >= f64::from(MIN_FLOOR_COVER * footprint)
            && low[p] >= f64::from(MIN_FLOOR_AREA);
        let is_wall = height >= MIN_ROOM_HEIGHT
            && vertical[p] >= share * area[p]
            && vertical[p] >= f64::from(MIN_WALL_AREA)
            && y_range[p].1 - y_range[p].0 >= WALL_HEIGHT_SHARE * height
            && edge[p] >= f64::from(MIN_BOUNDARY_SHARE) * vertical[p];
        let (label, rule) = match (is_floor, is_wall) {
            (true, _) => (floor, FLOOR_RULE),
            (false, true) => (wall, WALL_RULE),
            (false, false) => continue,
        };
        part.label = label;
        part.label_source = LabelSource::Shape { rule: rule.into() };
        found.push(format!("{} ({})", part.name, CLASSES[label as usize]));
    }
    if found.is_empty() {
        return Vec::new();
    }
    vec![format!(
        "{} part(s) whose names say nothing labelled by their shape: {}",
        found.len(),
        found.join(", ")
    )]
}
