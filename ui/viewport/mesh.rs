//! Mesh data for the viewport from the library's objects: the scene coloured by material (with
//! its textures) or by class, and bodies with per-vertex colours; smooth normals by
//! area-weighted accumulation.

use super::MeshData;
use super::shaders::{NO_TEXTURE, Vertex, WALL_BIT, texture_slot};
use super::textures::TextureLayers;
use posa::scene::labels::CLASSES;
use std::sync::Arc;

/// Classes the cutaway removes on the camera's side of the room.
pub const CUTAWAY_CLASSES: [&str; 6] = ["wall", "ceiling", "door", "window", "curtain", "blinds"];
use glam::Vec3;
use posa::features::class_color;
use posa::render::linear_to_srgb8;
use posa::scene::Scene;

/// Vertex normals: the area-weighted sum of the normals of the triangles around each vertex.
pub fn vertex_normals(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    let mut n = vec![Vec3::ZERO; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| i as usize);
        if a >= n.len() || b >= n.len() || c >= n.len() {
            continue;
        }
        let face = (positions[b] - positions[a]).cross(positions[c] - positions[a]);
        if face.is_finite() {
            for i in [a, b, c] {
                n[i] += face;
            }
        }
    }
    n
}

/// How the scene is coloured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SceneColors {
    /// The materials' base colours.
    Materials,
    /// The semantic class of each part.
    Classes,
}

/// The scene as one mesh. Every vertex takes its part's colour (a vertex shared by parts of
/// different colours takes the last one's; imports keep parts' vertices apart). Textures are
/// made afresh (the app keeps them across meshes with [`scene_mesh_with`]).
#[cfg(test)]
pub fn scene_mesh(scene: &Scene, id: u64, generation: u64, colors: SceneColors) -> MeshData {
    scene_mesh_with(scene, id, generation, colors, None)
}

/// [`scene_mesh`]; coloured by material, textured parts sample their layer of the scene's
/// [`TextureLayers`], which are `previous` when it holds the same textures (made afresh
/// otherwise). Coloured by class, nothing is textured.
pub fn scene_mesh_with(
    scene: &Scene,
    id: u64,
    generation: u64,
    colors: SceneColors,
    previous: Option<&Arc<TextureLayers>>,
) -> MeshData {
    let normals = vertex_normals(&scene.vertices, &scene.triangles);
    let textures = match colors {
        SceneColors::Materials => TextureLayers::of_scene(scene, previous),
        SceneColors::Classes => None,
    };
    let uvs = (scene.uvs.len() == scene.vertices.len()).then_some(&scene.uvs);
    let mut vertices: Vec<Vertex> = scene
        .vertices
        .iter()
        .zip(&normals)
        .enumerate()
        .map(|(i, (p, n))| Vertex {
            position: p.to_array(),
            normal: n.to_array(),
            color: [180, 180, 180, 255],
            part: u32::MAX,
            uv: uvs.map_or([0.0; 2], |uv| uv[i].to_array()),
            texture: NO_TEXTURE,
        })
        .collect();
    // each part's texture slot (its layer and wrap modes)
    let slots: Vec<u32> = (0..scene.parts.len())
        .map(|p| {
            let layers = textures.as_ref();
            let slot = scene.part_texture(p).and_then(|t| {
                let layer = layers?.layer_of(t)?;
                Some(texture_slot(layer, t.wrap))
            });
            slot.unwrap_or(NO_TEXTURE)
        })
        .collect();
    for (t, tri) in scene.triangles.iter().enumerate() {
        let part = scene.triangle_part[t];
        let p = &scene.parts[part as usize];
        let wall = CUTAWAY_CLASSES.contains(&CLASSES.get(p.label as usize).copied().unwrap_or(""));
        let tag = if wall { part | WALL_BIT } else { part };
        let [r, g, b] = match colors {
            SceneColors::Materials => linear_to_srgb8(p.base_color),
            SceneColors::Classes => class_color(p.label),
        };
        for &i in tri {
            if let Some(v) = vertices.get_mut(i as usize) {
                v.color = [r, g, b, 255];
                v.part = tag;
                v.texture = slots[part as usize];
            }
        }
    }
    MeshData {
        id,
        generation,
        vertices,
        indices: scene.triangles.iter().flatten().copied().collect(),
        textures,
    }
}

/// A body (or a scan) as a mesh with one sRGB colour per vertex.
pub fn colored_mesh(
    positions: &[Vec3],
    faces: &[[u32; 3]],
    colors: &[[u8; 3]],
    id: u64,
    generation: u64,
) -> MeshData {
    let normals = vertex_normals(positions, faces);
    let vertices = positions
        .iter()
        .zip(&normals)
        .enumerate()
        .map(|(i, (p, n))| {
            let [r, g, b] = colors.get(i).copied().unwrap_or([200, 200, 200]);
            Vertex {
                position: p.to_array(),
                normal: n.to_array(),
                color: [r, g, b, 255],
                part: u32::MAX,
                uv: [0.0; 2],
                texture: NO_TEXTURE,
            }
        })
        .collect();
    MeshData {
        id,
        generation,
        vertices,
        indices: faces.iter().flatten().copied().collect(),
        textures: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normals_of_a_flat_square_point_up_and_skip_bad_indices() {
        let p = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 0.0, -1.0), Vec3::new(0.0, 0.0, -1.0)];
        let n = vertex_normals(&p, &[[0, 1, 2], [0, 2, 3], [0, 1, 9]]);
        for v in n {
            assert!(v.normalize().abs_diff_eq(Vec3::Y, 1e-6), "{v}");
        }
    }

    #[test]
    fn scene_colours_follow_parts_and_classes() {
        let scene = posa::scene::Scene::import(
            &crate::ui::demo_room_path(),
            &posa::scene::ImportOptions::default(),
        )
        .unwrap();
        let wall = scene.parts.iter().position(|p| CLASSES[p.label as usize] == "wall").unwrap();
        let m0 = scene_mesh(&scene, 1, 1, SceneColors::Materials);
        let t = scene.triangle_part.iter().position(|&p| p as usize == wall).unwrap();
        assert_ne!(m0.vertices[scene.triangles[t][0] as usize].part & WALL_BIT, 0);
        let m = scene_mesh(&scene, 1, 1, SceneColors::Classes);
        assert_eq!(m.indices.len(), scene.triangles.len() * 3);
        let t = scene.triangles.len() / 2;
        let v = &m.vertices[scene.triangles[t][0] as usize];
        assert_eq!(v.part & !WALL_BIT, scene.triangle_part[t]);
        let [r, g, b] = class_color(scene.triangle_label(t));
        assert_eq!(v.color, [r, g, b, 255]);
    }
}
