//! A populated scene as one glTF file: the room's parts and the bodies placed in it.
//!
//! The parts hang under one node named after the scene's file stem (`"scene"` when it has none),
//! nested in group nodes as the file they came from nested them ([`Part::groups`]: glTF node
//! names; OBJ and PLY parts are flat), and every body under one node named `"people"`. Vertices
//! are in world coordinates, so every node transform is the identity: the hierarchy's names and
//! nesting are kept, its transforms are baked into the vertices.
//!
//! [`Part::groups`]: crate::scene::Part::groups
//!
//! Each node carries `{"posa": {"kind": ...}}` in its `extras`: `"scene"` and `"people"` for the
//! two roots, `"group"` for the scene's own group nodes, `"scene_part"` for a part (with its class, where the class came from and its
//! names, so that a re-import labels it the same way) and whatever the caller gave a body (by
//! convention `"body"` with its parameters).
//!
//! A body given a [`BodySkin`] is a skinned mesh: its node holds the skin and, as children, the
//! skeleton's joint nodes with the placed pose as their rotations.
//!
//! A textured part ([`Scene::part_texture`]) is written with its texture coordinates as
//! `TEXCOORD_0` and its material's `baseColorTexture`; each image is embedded once, as the file
//! it came from where it was not downscaled, else as PNG.

use super::document::Builder;
use super::skin::BodySkin;
use super::{
    ExportError, KIND_GROUP, KIND_PEOPLE, KIND_SCENE, KIND_SCENE_PART, MeshExport, extension,
    write_gltf_document,
};
use crate::atomic::write_atomic;
use crate::scene::labels::CLASSES;
use crate::scene::{LabelSource, Scene};
use crate::texture::Texture;
use glam::Vec2;
use std::path::Path;
use std::sync::Arc;

/// A scene part's base colour texture as written: the image and one texture coordinate per
/// vertex of the part's mesh (glTF's convention).
#[derive(Debug, Clone)]
pub struct PartTexture {
    /// Texture coordinates, one per vertex of the mesh.
    pub uvs: Vec<Vec2>,
    /// The image and its wrap modes.
    pub texture: Arc<Texture>,
}

/// A scene part as written: its mesh and, where it has one, its texture.
#[derive(Debug, Clone)]
pub struct PartMesh {
    /// The mesh ([`scene_meshes`] gives these alone).
    pub mesh: MeshExport,
    /// The base colour texture, which `mesh.base_color` multiplies.
    pub texture: Option<PartTexture>,
}

/// What a populated-scene file holds.
#[derive(Debug, Clone, Copy)]
pub struct Populated<'a> {
    /// The room, exported part by part (none: the bodies alone).
    pub scene: Option<&'a Scene>,
    /// The bodies, each a node with its `extras` as given (by convention
    /// `{"posa": {"kind": "body", ...}}`).
    pub bodies: &'a [MeshExport],
    /// The base colour texture of each body, by index into `bodies` (a clothed scan's; a
    /// missing entry is none).
    pub body_textures: &'a [Option<PartTexture>],
    /// The skeleton and skin of each body written as a skinned mesh, by index into `bodies`
    /// (a missing entry is a plain mesh).
    pub body_skins: &'a [Option<BodySkin>],
}

/// `label_source` in a scene part's extras.
fn label_source_name(source: &LabelSource) -> &'static str {
    match source {
        LabelSource::Override => "override",
        LabelSource::Name { .. } => "name",
        LabelSource::Unlabeled => "unlabeled",
        LabelSource::Shape { .. } => "shape",
    }
}

/// One mesh per scene part: its triangles with their vertices compacted, the part's name and
/// base colour, and `extras` `{"posa": {"kind": "scene_part", "label": <class name>,
/// "label_source": "override" | "name" | "unlabeled", "names": [<every name it came with>]}}`.
/// Parts without triangles are left out (a glTF mesh cannot be empty).
pub fn scene_meshes(scene: &Scene) -> Vec<MeshExport> {
    scene_part_meshes(scene).into_iter().map(|p| p.mesh).collect()
}

/// [`scene_meshes`] with each part's texture and its texture coordinates, where it has one.
pub fn scene_part_meshes(scene: &Scene) -> Vec<PartMesh> {
    let mut per_part: Vec<Vec<[u32; 3]>> = vec![Vec::new(); scene.parts.len()];
    let nv = scene.vertices.len();
    for (t, &p) in scene.triangles.iter().zip(&scene.triangle_part) {
        if let Some(list) = per_part.get_mut(p as usize)
            && t.iter().all(|&i| (i as usize) < nv)
        {
            list.push(*t);
        }
    }
    let mut remap = vec![u32::MAX; nv];
    let mut out = Vec::new();
    for (k, (part, tris)) in scene.parts.iter().zip(per_part).enumerate() {
        if tris.is_empty() {
            continue;
        }
        let mut positions = Vec::new();
        let mut used = Vec::new();
        let triangles: Vec<[u32; 3]> = tris
            .iter()
            .map(|t| {
                t.map(|i| {
                    let slot = &mut remap[i as usize];
                    if *slot == u32::MAX {
                        *slot = positions.len() as u32;
                        positions.push(scene.vertices[i as usize]);
                        used.push(i);
                    }
                    *slot
                })
            })
            .collect();
        for &i in &used {
            remap[i as usize] = u32::MAX;
        }
        let positions_of = used;
        let label = CLASSES.get(part.label as usize).copied().unwrap_or("unlabeled");
        let texture = scene.part_texture(k).map(|t| PartTexture {
            uvs: positions_of.iter().map(|&i| scene.uvs[i as usize]).collect(),
            texture: t.clone(),
        });
        let mesh = MeshExport {
            name: part.name.clone(),
            positions,
            triangles,
            colors: None,
            base_color: part.base_color,
            extras: Some(serde_json::json!({ "posa": {
                "kind": KIND_SCENE_PART,
                "label": label,
                "label_source": label_source_name(&part.label_source),
                "names": part.names,
            }})),
        };
        out.push(PartMesh { mesh, texture });
    }
    out
}

/// The nodes of one level of the scene's hierarchy: leaves whose group path ends at `depth`
/// directly, the others under a group node per name at `depth`, in order of first appearance.
fn nest(
    doc: &mut Builder,
    leaves: &[(&[String], gltf::json::Index<gltf::json::Node>)],
    depth: usize,
) -> Result<Vec<gltf::json::Index<gltf::json::Node>>, ExportError> {
    let mut out = Vec::new();
    let mut done: Vec<&str> = Vec::new();
    for (k, (groups, node)) in leaves.iter().enumerate() {
        match groups.get(depth) {
            None => out.push(*node),
            Some(name) if !done.contains(&name.as_str()) => {
                done.push(name);
                let inner: Vec<_> = leaves[k..]
                    .iter()
                    .filter(|(g, _)| g.get(depth) == Some(name))
                    .cloned()
                    .collect();
                let children = nest(doc, &inner, depth + 1)?;
                let extras = serde_json::json!({ "posa": { "kind": KIND_GROUP } });
                out.push(doc.group_node(name, children, Some(&extras))?);
            }
            Some(_) => {}
        }
    }
    Ok(out)
}

/// Writes a populated scene as `.glb`, or as `.gltf` with its buffer in a `.bin` beside it
/// (same stem; the `.bin` is written first), atomically. Everything is checked before anything
/// is written, so bad input leaves no file behind and an existing file untouched.
pub fn write_populated(path: &Path, p: &Populated) -> Result<(), ExportError> {
    let ext = extension(path);
    if !matches!(ext.as_deref(), Some("glb") | Some("gltf")) {
        return Err(ExportError::Invalid {
            path: path.to_path_buf(),
            problem: "unknown extension: write a populated scene as .glb or .gltf".into(),
        });
    }
    let mut doc = Builder::new(path);
    let mut roots = Vec::new();
    if let Some(scene) = p.scene {
        // the parts scene_meshes keeps (those with triangles), with their groups
        let counts = scene.part_triangle_counts();
        let groups: Vec<&[String]> = scene
            .parts
            .iter()
            .zip(&counts)
            .filter(|(_, n)| **n > 0)
            .map(|(part, _)| part.groups.as_slice())
            .collect();
        let leaves = scene_part_meshes(scene)
            .iter()
            .zip(groups)
            .map(|(m, g)| Ok((g, doc.mesh_node(&m.mesh, m.texture.as_ref())?)))
            .collect::<Result<Vec<_>, ExportError>>()?;
        let parts = nest(&mut doc, &leaves, 0)?;
        let stem = scene
            .path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .filter(|s| !s.is_empty())
            .unwrap_or_else(|| "scene".into());
        let source = scene.path.file_name().map(|s| s.to_string_lossy().into_owned());
        let extras = serde_json::json!({ "posa": { "kind": KIND_SCENE, "source": source } });
        roots.push(doc.group_node(&stem, parts, Some(&extras))?);
    }
    if !p.bodies.is_empty() {
        let bodies = p
            .bodies
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let texture = p.body_textures.get(i).and_then(Option::as_ref);
                doc.skinned_node(m, texture, p.body_skins.get(i).and_then(Option::as_ref))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let extras = serde_json::json!({ "posa": { "kind": KIND_PEOPLE } });
        roots.push(doc.group_node("people", bodies, Some(&extras))?);
    }
    if ext.as_deref() == Some("glb") {
        let bytes = doc.glb(roots)?;
        write_atomic(path, &bytes)?;
        Ok(())
    } else {
        write_gltf_document(path, doc, roots)
    }
}
