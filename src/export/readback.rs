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
    /// The vertices of its mesh's triangle primitives (0 for a node without a mesh).
    pub vertex_count: usize,
    /// The node's world transform (its parents' composed with its own).
    pub transform: Mat4,
    /// The vertex positions in world coordinates (`transform` applied), primitives in order.
    pub positions: Vec<Vec3>,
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
    let mut stack: Vec<(gltf::Node, Mat4)> = scene.nodes().map(|n| (n, Mat4::IDENTITY)).collect();
    stack.reverse();
    let mut visited = 0usize;
    while let Some((node, parent)) = stack.pop() {
        visited += 1;
        if visited > 1_000_000 {
            return Err(err("the node hierarchy does not end (a cycle?)".into()));
        }
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        let children: Vec<_> = node.children().collect();
        for child in children.into_iter().rev() {
            stack.push((child, world));
        }
        let Some((extras, posa)) = posa_extras(&node) else { continue };
        let Some(kind) = posa.get("kind").and_then(|k| k.as_str()).map(String::from) else {
            continue;
        };
        let mut positions = Vec::new();
        let (mut texture, mut uvs, mut warnings) = (None, Vec::new(), Vec::new());
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives().filter(|p| p.mode() == gltf::mesh::Mode::Triangles) {
                let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
                if let Some(p) = reader.read_positions() {
                    positions.extend(p.map(|p| world.transform_point3(Vec3::from(p))));
                }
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
            extras,
            vertex_count: positions.len(),
            transform: world,
            positions,
            texture,
            uvs,
            warnings,
        });
    }
    Ok(out)
}
