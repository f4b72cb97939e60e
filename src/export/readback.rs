//! Reading an export back: every node carrying `posa` extras with its name, kind, extras, world
//! transform, vertices and base colour texture; this is how the editor reopens a populated
//! scene.

use super::{ExportError, KIND_BODY, KIND_SCENE_PART};
use crate::scene::gltf_import::{Images, check_buffer_uris, posa_extras};
use crate::texture::Texture;
use glam::{Mat4, Vec2, Vec3};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A node of an export that carries `{"posa": {"kind": ...}}` in its extras.
#[derive(Debug, Clone)]
pub struct ExportedNode {
    /// The node's name (empty when it has none).
    pub name: String,
    /// `posa.kind`: `"body"`, `"scene_part"`, `"scene"`, `"people"` or whatever wrote it.
    pub kind: String,
    /// The node's whole `extras` value (`{"posa": {...}}`).
    pub extras: serde_json::Value,
    /// Whether its mesh is skinned (its positions are then the skinned ones).
    pub skinned: bool,
    /// The vertices of its mesh's triangle primitives (0 for a node without a mesh).
    pub vertex_count: usize,
    /// The node's world transform (its parents' composed with its own).
    pub transform: Mat4,
    /// The vertex positions in world coordinates (`transform` applied, or a skinned mesh's
    /// skin), primitives in order.
    pub positions: Vec<Vec3>,
    /// The triangles of its mesh's triangle primitives, as indices into `positions`.
    pub triangles: Vec<[u32; 3]>,
    /// The base colour texture of its first textured primitive, decoded.
    pub texture: Option<Arc<Texture>>,
    /// That primitive's texture coordinates, one per vertex of it (empty without a texture).
    pub uvs: Vec<Vec2>,
    /// Problems reading the texture (an image that does not decode), for the user.
    pub warnings: Vec<String>,
}

/// What [`read_exported`] found.
#[derive(Debug, Clone, Default)]
pub struct Exported {
    /// The file read.
    pub path: PathBuf,
    /// Every node with `posa` extras, depth first in file order.
    pub nodes: Vec<ExportedNode>,
}

impl Exported {
    /// The bodies (`posa.kind == "body"`).
    pub fn bodies(&self) -> impl Iterator<Item = &ExportedNode> {
        self.nodes.iter().filter(|n| n.kind == KIND_BODY)
    }

    /// The scene's parts (`posa.kind == "scene_part"`).
    pub fn scene_parts(&self) -> impl Iterator<Item = &ExportedNode> {
        self.nodes.iter().filter(|n| n.kind == KIND_SCENE_PART)
    }
}

/// Reads a `.glb` or `.gltf` (its buffers beside it) and returns every node whose extras hold
/// `posa.kind`. Files written elsewhere read too; nodes without `posa` extras are skipped.
pub fn read_exported(path: &Path) -> Result<Exported, ExportError> {
    let err = |problem: String| ExportError::Read { path: path.to_path_buf(), problem };
    let gltf = gltf::Gltf::open(path).map_err(|e| err(format!("not a readable glTF: {e}")))?;
    check_buffer_uris(&gltf.document).map_err(err)?;
    let base = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let buffers = gltf::import_buffers(&gltf.document, Some(base), gltf.blob.clone())
        .map_err(|e| err(format!("cannot load its buffers: {e}")))?;
    let scene = gltf.document.default_scene().or_else(|| gltf.document.scenes().next());
    let Some(scene) = scene else {
        return Err(err("the file has no scene".into()));
    };
    let mut out = Exported { path: path.to_path_buf(), nodes: Vec::new() };
    let mut images = Images::new(path, base);
    // every node's world transform first: a skin's joints may come after its mesh's node
    let mut order: Vec<(gltf::Node, Mat4)> = Vec::new();
    let mut worlds: Vec<Option<Mat4>> = vec![None; gltf.document.nodes().len()];
    let mut stack: Vec<(gltf::Node, Mat4)> = scene.nodes().map(|n| (n, Mat4::IDENTITY)).collect();
    stack.reverse();
    while let Some((node, parent)) = stack.pop() {
        if order.len() >= 1_000_000 {
            return Err(err("the node hierarchy does not end (a cycle?)".into()));
        }
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        worlds[node.index()] = Some(world);
        let children: Vec<_> = node.children().collect();
        for child in children.into_iter().rev() {
            stack.push((child, world));
        }
        order.push((node, world));
    }
    for (node, world) in order {
        let skinning = match node.skin() {
            Some(skin) => Some(joint_matrices(&skin, &worlds, &buffers).map_err(|p| {
                err(format!("node `{}`: its skin: {p}", node.name().unwrap_or("?")))
            })?),
            None => None,
        };
        let Some((extras, posa)) = posa_extras(&node) else { continue };
        let Some(kind) = posa.get("kind").and_then(|k| k.as_str()).map(String::from) else {
            continue;
        };
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        let (mut texture, mut uvs, mut warnings) = (None, Vec::new(), Vec::new());
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives().filter(|p| p.mode() == gltf::mesh::Mode::Triangles) {
                let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
                let base = positions.len() as u32;
                if let Some(p) = reader.read_positions() {
                    match &skinning {
                        // a skinned mesh ignores its node's transform (glTF 2.0, 3.7.3)
                        Some(m) => positions.extend(skinned(&reader, p, m).map_err(|p| {
                            err(format!("node `{}`: {p}", node.name().unwrap_or("?")))
                        })?),
                        None => positions.extend(p.map(|p| world.transform_point3(Vec3::from(p)))),
                    }
                }
                let count = positions.len() as u32 - base;
                let indices: Vec<u32> = match reader.read_indices() {
                    Some(i) => i.into_u32().collect(),
                    None => (0..count).collect(),
                };
                if let Some(&i) = indices.iter().find(|&&i| i >= count) {
                    return Err(err(format!(
                        "node `{}`: index {i} of a primitive with {count} vertices",
                        node.name().unwrap_or("?")
                    )));
                }
                triangles
                    .extend(indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]].map(|i| i + base)));
                let info = prim.material().pbr_metallic_roughness().base_color_texture();
                if let Some(info) = info.filter(|_| texture.is_none()) {
                    texture = images.texture(&info.texture(), &buffers, &mut warnings);
                    uvs = reader
                        .read_tex_coords(info.tex_coord())
                        .map(|t| t.into_f32().map(Vec2::from).collect())
                        .unwrap_or_default();
                }
            }
        }
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            return Err(err(format!(
                "node `{}`: vertex {i} is not finite",
                node.name().unwrap_or("?")
            )));
        }
        out.nodes.push(ExportedNode {
            name: node.name().unwrap_or_default().to_string(),
            kind,
            skinned: skinning.is_some(),
            extras,
            vertex_count: positions.len(),
            transform: world,
            positions,
            triangles,
            texture,
            uvs,
            warnings,
        });
    }
    Ok(out)
}

/// Each joint's skinning matrix (its world transform times its inverse bind matrix).
fn joint_matrices(
    skin: &gltf::Skin,
    worlds: &[Option<Mat4>],
    buffers: &[gltf::buffer::Data],
) -> Result<Vec<Mat4>, String> {
    let reader = skin.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
    let ibms: Vec<Mat4> = match reader.read_inverse_bind_matrices() {
        Some(m) => m.map(|m| Mat4::from_cols_array_2d(&m)).collect(),
        None => vec![Mat4::IDENTITY; skin.joints().len()],
    };
    if ibms.len() != skin.joints().len() {
        return Err(format!(
            "{} inverse bind matrices for {} joints",
            ibms.len(),
            skin.joints().len()
        ));
    }
    skin.joints()
        .zip(ibms)
        .map(|(joint, ibm)| match worlds.get(joint.index()).copied().flatten() {
            Some(w) => Ok(w * ibm),
            None => Err(format!("joint node {} is not in the scene", joint.index())),
        })
        .collect()
}

/// A primitive's positions skinned by `matrices`: every `JOINTS_n`/`WEIGHTS_n` pair it has.
fn skinned<'a, 's, F>(
    reader: &gltf::mesh::Reader<'a, 's, F>,
    positions: impl Iterator<Item = [f32; 3]>,
    matrices: &[Mat4],
) -> Result<Vec<Vec3>, String>
where
    F: Clone + Fn(gltf::Buffer<'a>) -> Option<&'s [u8]>,
{
    let rest: Vec<Vec3> = positions.map(Vec3::from).collect();
    let mut blended = vec![Mat4::ZERO; rest.len()];
    let mut set = 0;
    while let (Some(joints), Some(weights)) = (reader.read_joints(set), reader.read_weights(set)) {
        let joints: Vec<[u16; 4]> = joints.into_u16().collect();
        let weights: Vec<[f32; 4]> = weights.into_f32().collect();
        if joints.len() != rest.len() || weights.len() != rest.len() {
            return Err(format!("JOINTS_{set} or WEIGHTS_{set} does not cover every vertex"));
        }
        for (m, (j, w)) in blended.iter_mut().zip(joints.iter().zip(&weights)) {
            for k in 0..4 {
                if w[k] != 0.0 {
                    let Some(joint) = matrices.get(usize::from(j[k])) else {
                        return Err(format!(
                            "JOINTS_{set} names joint {} of {}",
                            j[k],
                            matrices.len()
                        ));
                    };
                    *m += *joint * w[k];
                }
            }
        }
        set += 1;
    }
    if set == 0 {
        return Err("a skinned mesh without JOINTS_0 and WEIGHTS_0".into());
    }
    Ok(rest.iter().zip(&blended).map(|(p, m)| m.transform_point3(*p)).collect())
}
