//! POSA feature maps: for each body vertex the signed distance to the scene, contact
//! (`distance < 5 cm`) and the class of the closest scene point, class 0 (void) where there is no
//! contact (REFERENCE.md §1). Two ways: from the SDF (fast: trilinear samples, the label of the
//! nearest grid point) and exact (the BVH's nearest triangle for distance and class, the SDF for
//! the sign only).

use crate::bvh::TriangleBvh;
use crate::scene::Scene;
use crate::scene::labels::{CLASSES, VOID};
use crate::sdf::Sdf;
use glam::Vec3;
use rayon::prelude::*;

/// The contact threshold (metres).
pub const CONTACT_DISTANCE: f32 = 0.05;

/// A feature map on a body's vertices.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FeatureMap {
    /// Signed distance to the scene (negative inside).
    pub distance: Vec<f32>,
    /// Whether the vertex is in contact (`distance < CONTACT_DISTANCE`).
    pub contact: Vec<bool>,
    /// The class of the closest scene point where in contact, else 0 (void).
    pub class: Vec<u8>,
}

impl FeatureMap {
    fn from_parts(distance: Vec<f32>, labels: Vec<u8>) -> Self {
        let contact: Vec<bool> = distance.iter().map(|d| *d < CONTACT_DISTANCE).collect();
        let class = contact.iter().zip(labels).map(|(c, l)| if *c { l } else { VOID }).collect();
        Self { distance, contact, class }
    }

    /// The number of vertices in contact.
    pub fn contact_count(&self) -> usize {
        self.contact.iter().filter(|c| **c).count()
    }
}

/// The feature map from the SDF alone.
pub fn from_sdf(vertices: &[Vec3], sdf: &Sdf) -> FeatureMap {
    let distance = vertices
        .par_chunks(1024)
        .flat_map_iter(|c| sdf.values_and_gradients(c).into_iter().map(|(d, _)| d))
        .collect();
    let labels = vertices.par_iter().map(|v| sdf.label(*v)).collect();
    FeatureMap::from_parts(distance, labels)
}

/// The exact feature map: distances and classes of the nearest triangle (BVH), signs from the
/// SDF (which knows what is enclosed).
pub fn exact(vertices: &[Vec3], scene: &Scene, bvh: &TriangleBvh, sdf: &Sdf) -> FeatureMap {
    // The field's value is near the true distance (within about a voxel, more where a sheet
    // was thickened), so the search starts with a radius a little beyond it and prunes most of
    // the tree at once; when nothing lies within that radius it searches again without one, so
    // the answer is the nearest triangle either way.
    let slack = 4.0 * sdf.voxel + 0.05;
    let (distance, labels): (Vec<f32>, Vec<u8>) = vertices
        .par_iter()
        .map(|v| {
            let field = sdf.value(*v);
            let reach = if field.is_finite() { field.abs() + slack } else { f32::INFINITY };
            let nearest = bvh.nearest(*v, reach).or_else(|| bvh.nearest(*v, f32::INFINITY));
            match nearest {
                Some(n) => {
                    let signed = if field < 0.0 { -n.distance } else { n.distance };
                    (signed, scene.triangle_label(n.triangle as usize))
                }
                None => (f32::INFINITY, VOID),
            }
        })
        .unzip();
    FeatureMap::from_parts(distance, labels)
}

/// The colour of a contact probability for pictures: the blue-to-pink ramp of the paper's
/// figures (0: light blue, 1: pink), sRGB.
pub fn contact_probability_color(p: f32) -> [u8; 3] {
    let t = if p.is_finite() { p.clamp(0.0, 1.0) } else { 0.0 };
    let lo = [150.0, 190.0, 235.0];
    let hi = [235.0, 40.0, 150.0];
    std::array::from_fn(|i| (lo[i] + (hi[i] - lo[i]) * t).round() as u8)
}

/// The colour of a generated map's vertex for pictures of its classes: the class's colour
/// where the vertex is in contact (probability above one half), void's grey elsewhere.
pub fn generated_class_color(probability: f32, class: u8) -> [u8; 3] {
    if probability > 0.5 { class_color(class) } else { class_color(VOID) }
}

/// How many of `classes` fall in each non-void class, by MPCAT40 name, the most first (equal
/// counts by name).
pub fn class_counts(classes: impl IntoIterator<Item = u8>) -> Vec<(String, usize)> {
    let mut counts = [0usize; 256];
    for c in classes.into_iter().filter(|c| *c != VOID) {
        counts[c as usize] += 1;
    }
    let mut out: Vec<(String, usize)> = counts
        .iter()
        .enumerate()
        .filter(|(_, n)| **n > 0)
        .map(|(c, n)| (CLASSES.get(c).copied().unwrap_or("?").to_string(), *n))
        .collect();
    out.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    out
}

/// A colour per class for pictures (class 0, void, is light grey).
pub fn class_color(class: u8) -> [u8; 3] {
    // the classes people touch most get colours that are easy to tell apart
    const FIXED: [(u8, [u8; 3]); 12] = [
        (VOID, [215, 215, 220]),
        (1, [120, 140, 170]),  // wall: slate
        (2, [230, 190, 60]),   // floor: ochre
        (3, [240, 120, 40]),   // chair: orange
        (5, [60, 170, 90]),    // table: green
        (8, [250, 150, 200]),  // cushion: pink
        (10, [150, 80, 200]),  // sofa: purple
        (11, [210, 50, 60]),   // bed: red
        (18, [40, 170, 180]),  // toilet: teal
        (19, [70, 200, 240]),  // stool: sky
        (26, [140, 110, 70]),  // counter: brown
        (34, [200, 100, 150]), // seating: plum
    ];
    if let Some((_, c)) = FIXED.iter().find(|(id, _)| *id == class) {
        return *c;
    }
    // golden-angle hues: neighbouring ids get distinct colours
    let h = (class as f32 * 137.508).rem_euclid(360.0) / 60.0;
    let (s, v) = (0.65, 0.9);
    let c = v * s;
    let x = c * (1.0 - (h % 2.0 - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r + m, g + m, b + m].map(|u| (u * 255.0) as u8)
}

/// The contact colour of the paper's figures: pink in contact, light blue elsewhere.
pub fn contact_color(contact: bool) -> [u8; 3] {
    if contact { [235, 80, 160] } else { [150, 190, 235] }
}
