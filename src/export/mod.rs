//! Writing meshes out: glTF 2.0 (`.glb`, or `.gltf` + `.bin`) and Wavefront OBJ, atomically;
//! populated scenes (a room and the bodies placed in it) and reading them back.
//!
//! Every mesh becomes one named node with positions, normals, optional vertex colours
//! (`COLOR_0`) and its parameters in `extras`, so that a file can be read back and edited again.
//! A populated scene's textured parts keep their base colour texture: the image embedded in the
//! file's buffer (for `.gltf` too, in its `.bin`) and the texture coordinates as `TEXCOORD_0`.
//! The world frame is glTF's, so nothing is converted on the way out; vertices are written in
//! world coordinates and node transforms are the identity.
//!
//! A populated scene ([`write_populated`]) puts the room's parts under one node named after the
//! scene's file stem and the bodies under one node `"people"`; the room's original node
//! hierarchy is not kept (a [`Scene`](crate::scene::Scene) holds none), on purpose, to keep the
//! format simple. Nodes carry `{"posa": {"kind": ...}}` extras ([`KIND_BODY`],
//! [`KIND_SCENE_PART`], ...), which [`read_exported`] returns and the scene importer uses to skip
//! the bodies and keep hand-set labels.

mod document;
mod populated;
mod readback;
mod skin;

pub use crate::meshes::{
    KIND_BODY, KIND_GROUP, KIND_PEOPLE, KIND_SCENE, KIND_SCENE_PART, MeshExport,
};
pub use populated::{
    PartMesh, PartTexture, Populated, scene_meshes, scene_part_meshes, write_populated,
};
pub use readback::{Exported, ExportedNode, read_exported};
pub use skin::{BodySkin, INFLUENCES_PER_SET, SkinError};

use crate::atomic::{WriteError, write_atomic};
use document::Builder;
use glam::Vec3;
use std::path::Path;

/// An error exporting.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// Writing the file failed.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// The data cannot be exported as it is.
    #[error("{path}: {problem}")]
    Invalid {
        /// The file that was to be written.
        path: std::path::PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// Reading an export back failed.
    #[error("{path}: {problem}")]
    Read {
        /// The file being read.
        path: std::path::PathBuf,
        /// What is wrong.
        problem: String,
    },
}

/// Refuses a mesh that cannot be written ([`MeshExport::problem`]), naming the file.
fn check_mesh(m: &MeshExport, path: &Path) -> Result<(), ExportError> {
    match m.problem() {
        Some(problem) => Err(ExportError::Invalid { path: path.to_path_buf(), problem }),
        None => Ok(()),
    }
}

/// Area-weighted vertex normals, unit length (a zero normal where a vertex has no area).
pub fn vertex_normals(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    let mut n = vec![Vec3::ZERO; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let f = (b - a).cross(c - a);
        for &i in t {
            n[i as usize] += f;
        }
    }
    n.iter().map(|v| v.try_normalize().unwrap_or(Vec3::Y)).collect()
}

/// Builds a GLB in memory: one node per mesh under one scene.
pub fn glb_bytes(meshes: &[MeshExport], path_for_errors: &Path) -> Result<Vec<u8>, ExportError> {
    let mut doc = Builder::new(path_for_errors);
    let nodes = meshes.iter().map(|m| doc.mesh_node(m, None)).collect::<Result<Vec<_>, _>>()?;
    doc.glb(nodes)
}

/// Writes meshes as a GLB file, atomically.
pub fn write_glb(path: &Path, meshes: &[MeshExport]) -> Result<(), ExportError> {
    let bytes = glb_bytes(meshes, path)?;
    write_atomic(path, &bytes)?;
    Ok(())
}

/// Writes meshes as a `.gltf` with its buffer in a `.bin` beside it (same stem), one node per
/// mesh; both atomically, the `.bin` first.
pub fn write_gltf(path: &Path, meshes: &[MeshExport]) -> Result<(), ExportError> {
    let mut doc = Builder::new(path);
    let nodes = meshes.iter().map(|m| doc.mesh_node(m, None)).collect::<Result<Vec<_>, _>>()?;
    write_gltf_document(path, doc, nodes)
}

/// Writes a built document as `path` (.gltf) + its `.bin`, the `.bin` first.
fn write_gltf_document(
    path: &Path,
    doc: Builder,
    roots: Vec<gltf::json::Index<gltf::json::Node>>,
) -> Result<(), ExportError> {
    let bin_path = path.with_extension("bin");
    let Some(bin_name) = bin_path.file_name().and_then(|n| n.to_str()) else {
        return Err(ExportError::Invalid {
            path: path.to_path_buf(),
            problem: "the file name is not valid UTF-8 (it names the .bin beside it)".into(),
        });
    };
    let (json_text, bin) = doc.gltf(roots, document::uri_encode(bin_name))?;
    write_atomic(&bin_path, &bin)?;
    write_atomic(path, json_text.as_bytes())?;
    Ok(())
}

/// Writes meshes as one Wavefront OBJ (one `o` object each, vertex colours as the common
/// `v x y z r g b` extension), atomically.
pub fn write_obj(path: &Path, meshes: &[MeshExport]) -> Result<(), ExportError> {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "# posa {} (metres, +Y up)", env!("CARGO_PKG_VERSION"));
    let mut base = 1u32;
    for m in meshes {
        check_mesh(m, path)?;
        let _ = writeln!(s, "o {}", m.name);
        for (i, p) in m.positions.iter().enumerate() {
            match &m.colors {
                Some(c) => {
                    let c = c[i].map(|x| x as f32 / 255.0);
                    let _ = writeln!(
                        s,
                        "v {} {} {} {:.4} {:.4} {:.4}",
                        p.x, p.y, p.z, c[0], c[1], c[2]
                    );
                }
                None => {
                    let _ = writeln!(s, "v {} {} {}", p.x, p.y, p.z);
                }
            }
        }
        for t in &m.triangles {
            let _ = writeln!(s, "f {} {} {}", t[0] + base, t[1] + base, t[2] + base);
        }
        base += m.positions.len() as u32;
    }
    write_atomic(path, s.as_bytes())?;
    Ok(())
}

/// Writes `.glb`, `.gltf` (+ `.bin`) or `.obj` by the path's extension.
pub fn write_meshes(path: &Path, meshes: &[MeshExport]) -> Result<(), ExportError> {
    match extension(path).as_deref() {
        Some("glb") => write_glb(path, meshes),
        Some("gltf") => write_gltf(path, meshes),
        Some("obj") => write_obj(path, meshes),
        _ => Err(ExportError::Invalid {
            path: path.to_path_buf(),
            problem: "unknown extension: write .glb, .gltf or .obj".into(),
        }),
    }
}

/// The path's extension in lower case.
fn extension(path: &Path) -> Option<String> {
    path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase)
}
