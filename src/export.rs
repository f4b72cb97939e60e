//! Writing meshes out: GLB (binary glTF 2.0) and Wavefront OBJ, atomically.
//!
//! Every mesh becomes one named node with positions, normals, optional vertex colours
//! (`COLOR_0`) and its parameters in `extras`, so that a file can be read back and edited again.
//! The world frame is glTF's, so nothing is converted on the way out.

use crate::atomic::{WriteError, write_atomic};
use glam::Vec3;
use gltf::json;
use json::validation::Checked::Valid;
use json::validation::USize64;
use std::borrow::Cow;
use std::collections::BTreeMap;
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
}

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
    fn check(&self, path: &Path) -> Result<(), ExportError> {
        let invalid = |problem: String| ExportError::Invalid { path: path.to_path_buf(), problem };
        if self.positions.is_empty() || self.triangles.is_empty() {
            return Err(invalid(format!("mesh `{}` is empty", self.name)));
        }
        if let Some(i) = self.positions.iter().position(|p| !p.is_finite()) {
            return Err(invalid(format!("mesh `{}`: vertex {i} is not finite", self.name)));
        }
        let n = self.positions.len() as u32;
        if let Some(t) = self.triangles.iter().position(|t| t.iter().any(|&i| i >= n)) {
            return Err(invalid(format!(
                "mesh `{}`: triangle {t} indexes past {n} vertices",
                self.name
            )));
        }
        if self.colors.as_ref().is_some_and(|c| c.len() != self.positions.len()) {
            return Err(invalid(format!("mesh `{}`: one colour per vertex expected", self.name)));
        }
        Ok(())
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

struct BinBuilder {
    bin: Vec<u8>,
}

impl BinBuilder {
    fn view(
        &mut self,
        root: &mut json::Root,
        bytes: &[u8],
        target: json::buffer::Target,
    ) -> json::Index<json::buffer::View> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(bytes.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            extensions: Default::default(),
            extras: Default::default(),
            name: None,
            target: Some(Valid(target)),
        })
    }
}

#[allow(clippy::too_many_arguments)]
fn accessor(
    root: &mut json::Root,
    view: json::Index<json::buffer::View>,
    count: usize,
    component: json::accessor::ComponentType,
    type_: json::accessor::Type,
    normalized: bool,
    min: Option<serde_json::Value>,
    max: Option<serde_json::Value>,
) -> json::Index<json::Accessor> {
    root.push(json::Accessor {
        buffer_view: Some(view),
        byte_offset: None,
        count: USize64::from(count),
        component_type: Valid(json::accessor::GenericComponentType(component)),
        extensions: Default::default(),
        extras: Default::default(),
        type_: Valid(type_),
        min,
        max,
        name: None,
        normalized,
        sparse: None,
    })
}

/// Builds a GLB in memory: one node per mesh under one scene.
pub fn glb_bytes(meshes: &[MeshExport], path_for_errors: &Path) -> Result<Vec<u8>, ExportError> {
    let mut root = json::Root {
        asset: json::Asset {
            generator: Some(format!("posa {}", env!("CARGO_PKG_VERSION"))),
            ..Default::default()
        },
        ..Default::default()
    };
    let mut bin = BinBuilder { bin: Vec::new() };
    let mut nodes = Vec::new();
    for m in meshes {
        m.check(path_for_errors)?;
        let (lo, hi) =
            m.positions.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(l, h), p| {
                (l.min(*p), h.max(*p))
            });
        let normals = vertex_normals(&m.positions, &m.triangles);
        let pos_view = bin.view(
            &mut root,
            bytemuck::cast_slice(&m.positions),
            json::buffer::Target::ArrayBuffer,
        );
        let positions = accessor(
            &mut root,
            pos_view,
            m.positions.len(),
            json::accessor::ComponentType::F32,
            json::accessor::Type::Vec3,
            false,
            Some(serde_json::json!(lo.to_array())),
            Some(serde_json::json!(hi.to_array())),
        );
        let nrm_view =
            bin.view(&mut root, bytemuck::cast_slice(&normals), json::buffer::Target::ArrayBuffer);
        let normals = accessor(
            &mut root,
            nrm_view,
            m.positions.len(),
            json::accessor::ComponentType::F32,
            json::accessor::Type::Vec3,
            false,
            None,
            None,
        );
        let mut attributes = BTreeMap::new();
        attributes.insert(Valid(json::mesh::Semantic::Positions), positions);
        attributes.insert(Valid(json::mesh::Semantic::Normals), normals);
        if let Some(colors) = &m.colors {
            let rgba: Vec<[u8; 4]> = colors.iter().map(|c| [c[0], c[1], c[2], 255]).collect();
            let view =
                bin.view(&mut root, bytemuck::cast_slice(&rgba), json::buffer::Target::ArrayBuffer);
            let acc = accessor(
                &mut root,
                view,
                rgba.len(),
                json::accessor::ComponentType::U8,
                json::accessor::Type::Vec4,
                true,
                None,
                None,
            );
            attributes.insert(Valid(json::mesh::Semantic::Colors(0)), acc);
        }
        let idx_view = bin.view(
            &mut root,
            bytemuck::cast_slice(&m.triangles),
            json::buffer::Target::ElementArrayBuffer,
        );
        let indices = accessor(
            &mut root,
            idx_view,
            m.triangles.len() * 3,
            json::accessor::ComponentType::U32,
            json::accessor::Type::Scalar,
            false,
            None,
            None,
        );
        let material = root.push(json::Material {
            name: Some(format!("{}_material", m.name)),
            pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                base_color_factor: json::material::PbrBaseColorFactor(m.base_color),
                metallic_factor: json::material::StrengthFactor(0.0),
                roughness_factor: json::material::StrengthFactor(0.8),
                ..Default::default()
            },
            ..Default::default()
        });
        let mesh = root.push(json::Mesh {
            extensions: Default::default(),
            extras: Default::default(),
            name: Some(m.name.clone()),
            primitives: vec![json::mesh::Primitive {
                attributes,
                extensions: Default::default(),
                extras: Default::default(),
                indices: Some(indices),
                material: Some(material),
                mode: Valid(json::mesh::Mode::Triangles),
                targets: None,
            }],
            weights: None,
        });
        let extras = match &m.extras {
            Some(v) => {
                Some(serde_json::value::to_raw_value(v).map_err(|e| ExportError::Invalid {
                    path: path_for_errors.to_path_buf(),
                    problem: format!("extras of `{}`: {e}", m.name),
                })?)
            }
            None => None,
        };
        nodes.push(root.push(json::Node {
            mesh: Some(mesh),
            name: Some(m.name.clone()),
            extras,
            ..Default::default()
        }));
    }
    while !bin.bin.len().is_multiple_of(4) {
        bin.bin.push(0);
    }
    root.push(json::Buffer {
        byte_length: USize64::from(bin.bin.len()),
        extensions: Default::default(),
        extras: Default::default(),
        name: None,
        uri: None,
    });
    let scene = root.push(json::Scene {
        extensions: Default::default(),
        extras: Default::default(),
        name: Some("posa".into()),
        nodes,
    });
    root.scene = Some(scene);
    let json_string = json::serialize::to_string(&root).expect("a glTF root serialises");
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 },
        bin: Some(Cow::Owned(bin.bin)),
        json: Cow::Owned(json_string.into_bytes()),
    };
    glb.to_vec().map_err(|e| ExportError::Invalid {
        path: path_for_errors.to_path_buf(),
        problem: e.to_string(),
    })
}

/// Writes meshes as a GLB file, atomically.
pub fn write_glb(path: &Path, meshes: &[MeshExport]) -> Result<(), ExportError> {
    let bytes = glb_bytes(meshes, path)?;
    write_atomic(path, &bytes)?;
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
        m.check(path)?;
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

/// Writes `.glb` or `.obj` by the path's extension.
pub fn write_meshes(path: &Path, meshes: &[MeshExport]) -> Result<(), ExportError> {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("glb") => write_glb(path, meshes),
        Some("obj") => write_obj(path, meshes),
        _ => Err(ExportError::Invalid {
            path: path.to_path_buf(),
            problem: "unknown extension: write .glb or .obj".into(),
        }),
    }
}
