//! Meshes as the writers take them, and the tags of the nodes they become.
//!
//! This sits below both placement, which makes meshes of placed bodies and scans, and
//! [`export`](crate::export), which writes them: neither needs the other for it.

use glam::Vec3;

/// `posa.kind` of a body's node.
pub const KIND_BODY: &str = "body";
/// `posa.kind` of a scene part's node.
pub const KIND_SCENE_PART: &str = "scene_part";
/// `posa.kind` of the node holding a scene's parts.
pub const KIND_SCENE: &str = "scene";
/// `posa.kind` of the node holding the bodies.
pub const KIND_PEOPLE: &str = "people";
/// `posa.kind` of a node of the scene's own hierarchy (a group of parts in the file it came
/// from).
pub const KIND_GROUP: &str = "group";

/// One mesh to export, in world coordinates.
#[derive(Debug, Clone, Default)]
pub struct MeshExport {
    /// The node's name.
    pub name: String,
    /// Vertex positions (metres).
    pub positions: Vec<Vec3>,
    /// Triangles.
    pub triangles: Vec<[u32; 3]>,
    /// Optional per-vertex colours (sRGB, 0..255).
    pub colors: Option<Vec<[u8; 3]>>,
    /// The material's base colour (linear RGBA).
    pub base_color: [f32; 4],
    /// JSON stored in the node's `extras` (the body's parameters, say).
    pub extras: Option<serde_json::Value>,
}

impl MeshExport {
    /// What makes this mesh unwritable, if anything: no vertices or triangles, a non-finite
    /// vertex or colour, a triangle past the vertices, or colours that are not one per vertex.
    pub fn problem(&self) -> Option<String> {
        if self.positions.is_empty() || self.triangles.is_empty() {
            return Some(format!("mesh `{}` is empty", self.name));
        }
        if let Some(i) = self.positions.iter().position(|p| !p.is_finite()) {
            return Some(format!("mesh `{}`: vertex {i} is not finite", self.name));
        }
        let n = self.positions.len() as u32;
        if let Some(t) = self.triangles.iter().position(|t| t.iter().any(|&i| i >= n)) {
            return Some(format!("mesh `{}`: triangle {t} indexes past {n} vertices", self.name));
        }
        if !self.base_color.iter().all(|c| c.is_finite()) {
            return Some(format!("mesh `{}`: base colour is not finite", self.name));
        }
        if self.colors.as_ref().is_some_and(|c| c.len() != self.positions.len()) {
            return Some(format!("mesh `{}`: one colour per vertex expected", self.name));
        }
        None
    }
}
