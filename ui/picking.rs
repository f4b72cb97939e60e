//! Picking: which body or scene part lies under the cursor. Scene parts go through the
//! scene's BVH; bodies (a few tens of thousands of triangles each, moving every frame while
//! refined) are tested directly, after a box test.

use glam::Vec3;

/// The distance along a ray to a triangle (Möller–Trumbore), if it hits in front.
pub fn ray_triangle(origin: Vec3, dir: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Option<f32> {
    let e1 = b - a;
    let e2 = c - a;
    let p = dir.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-12 {
        return None;
    }
    let inv = 1.0 / det;
    let s = origin - a;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = dir.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(q) * inv;
    (t > 1e-6).then_some(t)
}

/// Whether a ray meets a box, and where it enters.
pub fn ray_box(origin: Vec3, dir: Vec3, lo: Vec3, hi: Vec3) -> Option<f32> {
    let inv = dir.recip();
    let t0 = (lo - origin) * inv;
    let t1 = (hi - origin) * inv;
    let near = t0.min(t1).max_element();
    let far = t0.max(t1).min_element();
    (far >= near.max(0.0) && far.is_finite()).then_some(near.max(0.0))
}

/// The nearest hit of a ray on a mesh whose vertices are transformed by `to_world`.
pub fn ray_mesh(
    origin: Vec3,
    dir: Vec3,
    vertices: &[Vec3],
    faces: &[[u32; 3]],
    to_world: impl Fn(Vec3) -> Vec3,
) -> Option<f32> {
    let world: Vec<Vec3> = vertices.iter().map(|&v| to_world(v)).collect();
    let (lo, hi) = world.iter().fold((Vec3::MAX, Vec3::MIN), |(l, h), v| (l.min(*v), h.max(*v)));
    ray_box(origin, dir, lo, hi)?;
    faces
        .iter()
        .filter_map(|f| {
            let [a, b, c] = f.map(|i| world.get(i as usize).copied());
            ray_triangle(origin, dir, a?, b?, c?)
        })
        .min_by(f32::total_cmp)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_hit_what_they_cross_and_miss_the_rest() {
        let (a, b, c) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        let t = ray_triangle(Vec3::new(0.2, 0.2, 1.0), Vec3::NEG_Z, a, b, c).unwrap();
        assert!((t - 1.0).abs() < 1e-6);
        assert!(ray_triangle(Vec3::new(0.8, 0.8, 1.0), Vec3::NEG_Z, a, b, c).is_none());
        assert!(ray_triangle(Vec3::new(0.2, 0.2, 1.0), Vec3::Z, a, b, c).is_none());
        assert!(ray_box(Vec3::new(0.5, 0.5, 5.0), Vec3::NEG_Z, Vec3::ZERO, Vec3::ONE).is_some());
        assert!(ray_box(Vec3::new(2.0, 0.5, 5.0), Vec3::NEG_Z, Vec3::ZERO, Vec3::ONE).is_none());
        let quad = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y];
        let hit =
            ray_mesh(Vec3::new(0.7, 0.6, 3.0), Vec3::NEG_Z, &quad, &[[0, 1, 2], [0, 2, 3]], |v| {
                v + Vec3::Z
            });
        assert!((hit.unwrap() - 2.0).abs() < 1e-5);
    }
}
