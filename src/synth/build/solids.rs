//! The pieces scenes are made of: closed boxes (axis-aligned, or tilted about X for
//! backrests) with a name and a class, and what is made of a list of them: the scene (one
//! labelled part per box) and the exact sign field around the body.

use crate::scene::{LabelSource, Part, Scene};
use crate::sdf::{Sdf, SdfSettings};
use glam::{Quat, UVec3, Vec3};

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
    pub(super) fn aa(name: &'static str, class: u8, lo: Vec3, hi: Vec3, role: Role) -> Self {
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

    pub(super) fn support(name: &'static str, class: u8, lo: Vec3, hi: Vec3) -> Self {
        Self::aa(name, class, lo, hi, Role::Support)
    }

    pub(super) fn lo(&self) -> Vec3 {
        self.center - self.half
    }

    pub(super) fn hi(&self) -> Vec3 {
        self.center + self.half
    }

    pub(super) fn set(&mut self, lo: Vec3, hi: Vec3) {
        self.center = (lo + hi) * 0.5;
        self.half = ((hi - lo) * 0.5).max(Vec3::ZERO);
    }

    pub(super) fn corners(&self) -> [Vec3; 8] {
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

    pub(super) fn shifted(mut self, by: Vec3) -> Self {
        self.center += by;
        self
    }
}

/// The gap between two axis-aligned boxes (0 when they overlap).
pub(super) fn aabb_gap(a: (Vec3, Vec3), b: (Vec3, Vec3)) -> f32 {
    (a.0 - b.1).max(b.0 - a.1).max(Vec3::ZERO).length()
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
/// +1 m. `extra` adds a field of its own (a real piece: its distance and class at a point); the
/// union takes the least distance.
pub(crate) fn sign_field(
    solids: &[Solid],
    points: &[Vec3],
    voxel: f32,
    extra: Option<&dyn Fn(Vec3) -> (f32, u8)>,
) -> Sdf {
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
            if let Some((d, class)) = extra.map(|f| f(x))
                && d < values[k]
            {
                values[k] = d;
                labels[k] = class;
            }
        }
    }
    let settings = SdfSettings { voxel, padding: voxel, sheet_thickness: 0.0 };
    Sdf::new(origin, voxel, dims, &values, labels, settings).expect("one value and label per point")
}

#[cfg(test)]
mod tests {
    use super::*;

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
