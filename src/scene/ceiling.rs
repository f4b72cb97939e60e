//! Ceilings found by their shape, whatever their names say: real exporters name a room's
//! ceiling like its floor (`room_1_floor`), or not at all, and a ceiling labelled floor would
//! make the sign rule call the room's air inside.
//!
//! A part is a ceiling when most of its area is level (within about 25 degrees of horizontal)
//! and lies in the top [`TOP_BAND`] of a scene at least [`MIN_ROOM_HEIGHT`] tall, and that area
//! spreads over at least [`MIN_COVER`] of the scene's footprint. Normals are not consulted:
//! real files flip them. Parts labelled by hand keep their class.

use super::labels::class_id;
use super::{LabelSource, Scene};
use glam::Vec3;

/// How far below the scene's top a ceiling's level surfaces lie (metres).
pub const TOP_BAND: f32 = 0.3;

/// A scene lower than this (metres) is no room: nothing in it is a ceiling.
pub const MIN_ROOM_HEIGHT: f32 = 1.8;

/// The least share of the scene's footprint (its bounding box in x and z) a ceiling covers.
pub const MIN_COVER: f32 = 0.25;

/// The least share of a part's area that must be level and in the top band.
const MIN_SHARE: f32 = 0.6;

/// Relabels the parts that are ceilings by shape as `ceiling` and returns a warning for each
/// one whose names said otherwise.
pub(crate) fn relabel_ceilings(scene: &mut Scene) -> Vec<String> {
    let Some(ceiling) = class_id("ceiling") else { return Vec::new() };
    let (lo, hi) = scene.bounds();
    // (the importer refuses non-finite vertices, so the bounds are finite)
    let footprint = (hi.x - lo.x) * (hi.z - lo.z);
    if hi.y - lo.y < MIN_ROOM_HEIGHT || footprint <= 0.0 {
        return Vec::new();
    }
    // per part: its whole area, and the area of its level triangles in the top band
    let mut area = vec![0.0f64; scene.parts.len()];
    let mut top = vec![0.0f64; scene.parts.len()];
    for (t, tri) in scene.triangles.iter().enumerate() {
        let [a, b, c] = tri.map(|i| scene.vertices[i as usize]);
        let n = (b - a).cross(c - a);
        let len = n.length();
        let p = scene.triangle_part[t] as usize;
        area[p] += 0.5 * f64::from(len);
        let level = len > 0.0 && n.y.abs() > 0.9 * len;
        if level && (a + b + c).y / 3.0 >= hi.y - TOP_BAND {
            // its footprint is its own area: level triangles project onto x-z almost unshrunk
            top[p] += 0.5 * f64::from(len);
        }
    }
    let mut warnings = Vec::new();
    for (p, part) in scene.parts.iter_mut().enumerate() {
        if part.label == ceiling || part.label_source == LabelSource::Override {
            continue;
        }
        let is_ceiling = area[p] > 0.0
            && top[p] >= f64::from(MIN_SHARE) * area[p]
            && top[p] >= f64::from(MIN_COVER * footprint);
        if !is_ceiling {
            continue;
        }
        let was = super::labels::CLASSES.get(part.label as usize).copied().unwrap_or("?");
        if matches!(part.label_source, LabelSource::Name { .. }) {
            warnings.push(format!(
                "part `{}` is named like {was}, but it is a large level surface at the top of the \
                 room: labelled ceiling",
                part.name
            ));
        }
        part.label = ceiling;
        part.label_source = LabelSource::Shape { rule: "a large level surface at the top".into() };
    }
    warnings
}

/// Whether a level triangle centred at `centre`, in a scene with bounds `lo`-`hi`, lies where
/// a ceiling lies ([`TOP_BAND`] below the top of a scene at least [`MIN_ROOM_HEIGHT`] tall):
/// the sign rule never takes such a triangle for ground, whatever its label.
pub fn in_ceiling_band(centre: Vec3, lo: Vec3, hi: Vec3) -> bool {
    hi.y - lo.y >= MIN_ROOM_HEIGHT && centre.y >= hi.y - TOP_BAND
}
