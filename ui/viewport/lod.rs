//! Level of detail of bodies in the view.
//!
//! A body far from the camera covers a few hundred pixels; its 27420 triangles are then about
//! one per pixel, and on a software rasteriser their setup is most of a frame with ten bodies.
//! Below [`FULL_DETAIL_PX`] of height on screen a body is drawn with level 1 of the model's
//! mesh hierarchy (`posa::mesh::Hierarchy`: a subset of the body's vertices, a quarter of
//! them, with its own triangles), and below [`FAR_DETAIL_PX`] with level 2 (a sixteenth, the
//! model's own level), which look the same at those sizes (BENCHMARKS.md, "far bodies coarse"
//! and "a level-2 body"). Colours and positions are the body's own at the kept vertices.

use super::MeshData;
use super::mesh::colored_mesh;
use glam::Vec3;
use posa::mesh::Hierarchy;

/// A body at least this tall on screen (pixels) is drawn with every triangle.
pub const FULL_DETAIL_PX: f32 = 360.0;

/// A body shorter than this on screen (pixels) is drawn with level 2 of the hierarchy.
pub const FAR_DETAIL_PX: f32 = 200.0;

/// How a body is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Detail {
    /// Every vertex and triangle of the body.
    Full,
    /// Level 1 of the hierarchy (a quarter of the vertices).
    Coarse,
    /// Level 2 of the hierarchy (a sixteenth: the model's own level).
    Far,
}

impl Detail {
    /// The detail for a body `height_px` tall on screen.
    pub fn for_height(height_px: f32) -> Self {
        if height_px >= FULL_DETAIL_PX {
            Detail::Full
        } else if height_px >= FAR_DETAIL_PX {
            Detail::Coarse
        } else {
            Detail::Far
        }
    }
}

/// The height on screen, in pixels, of `size` metres seen face-on at `distance` metres through
/// a vertical field of view of `fov_y` radians onto a view `view_px` pixels high.
pub fn on_screen_height(size: f32, distance: f32, fov_y: f32, view_px: f32) -> f32 {
    let visible = 2.0 * distance.max(1e-3) * (fov_y * 0.5).tan();
    size / visible * view_px
}

/// The coarser meshes of one body topology: for levels 1 and 2 of the hierarchy, which of the
/// body's vertices each keeps and its triangles.
#[derive(Debug, Clone)]
pub struct BodyLod {
    vertex_count: usize,
    levels: [(Vec<u32>, Vec<[u32; 3]>); 2],
}

impl BodyLod {
    /// Levels 1 and 2 of `hierarchy`, for bodies of its level 0.
    pub fn new(hierarchy: &Hierarchy) -> Self {
        let level = |l: usize| (hierarchy.full_indices(l), hierarchy.faces(l).to_vec());
        Self { vertex_count: hierarchy.vertex_count(0), levels: [level(1), level(2)] }
    }

    /// The mesh at `detail` of a body with these `positions` and per-vertex `colors`; `None`
    /// for [`Detail::Full`] (the body's own mesh) and when the body has another vertex count
    /// than the hierarchy's.
    pub fn mesh(
        &self,
        detail: Detail,
        positions: &[Vec3],
        colors: &[[u8; 3]],
        id: u64,
        generation: u64,
    ) -> Option<MeshData> {
        if positions.len() != self.vertex_count || colors.len() != self.vertex_count {
            return None;
        }
        let (kept, faces) = match detail {
            Detail::Full => return None,
            Detail::Coarse => &self.levels[0],
            Detail::Far => &self.levels[1],
        };
        let p: Vec<Vec3> = kept.iter().map(|&k| positions[k as usize]).collect();
        let c: Vec<[u8; 3]> = kept.iter().map(|&k| colors[k as usize]).collect();
        Some(colored_mesh(&p, faces, &c, id, generation))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use posa::body::{Body, DefaultBody};

    #[test]
    fn the_coarser_bodies_keep_a_quarter_and_a_sixteenth_of_the_vertices_where_they_were() {
        let h = Hierarchy::bundled().unwrap();
        let lod = BodyLod::new(&h);
        let body = DefaultBody::bundled().unwrap();
        let posed = body.pose(&Default::default()).unwrap();
        let positions = posed.vertices.clone();
        let colors: Vec<[u8; 3]> = (0..positions.len()).map(|i| [(i % 251) as u8, 0, 0]).collect();
        for (detail, level) in [(Detail::Coarse, 1), (Detail::Far, 2)] {
            let mesh = lod.mesh(detail, &positions, &colors, 7, 3).unwrap();
            assert_eq!(mesh.vertices.len(), h.vertex_count(level));
            assert!(mesh.vertices.len() * 4usize.pow(level as u32) <= positions.len() + 64);
            assert_eq!(mesh.indices.len(), h.faces(level).len() * 3);
            assert!(mesh.indices.iter().all(|&i| (i as usize) < mesh.vertices.len()));
            for (v, &k) in mesh.vertices.iter().zip(&h.full_indices(level)) {
                assert_eq!(v.position, positions[k as usize].to_array());
                assert_eq!(v.color[0], (k % 251) as u8);
            }
            // another topology gets no coarse mesh
            assert!(lod.mesh(detail, &positions[1..], &colors[1..], 7, 3).is_none());
        }
        assert!(lod.mesh(Detail::Full, &positions, &colors, 7, 3).is_none());
    }

    #[test]
    fn near_bodies_are_drawn_whole_and_far_ones_coarse() {
        let fov = 45f32.to_radians();
        // a person across a room (8 m) in a 670-pixel view, one at 5 m, one framed close up
        let far = on_screen_height(1.75, 8.0, fov, 670.0);
        let mid = on_screen_height(1.75, 5.0, fov, 670.0);
        let near = on_screen_height(1.75, 1.5, fov, 670.0);
        assert!((100.0..200.0).contains(&far), "{far}");
        assert!((200.0..360.0).contains(&mid), "{mid}");
        assert!(near > 500.0, "{near}");
        assert_eq!(Detail::for_height(far), Detail::Far);
        assert_eq!(Detail::for_height(mid), Detail::Coarse);
        assert_eq!(Detail::for_height(near), Detail::Full);
    }
}
