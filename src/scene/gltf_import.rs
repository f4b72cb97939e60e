//! glTF 2.0 and GLB through the `gltf` crate: the node hierarchy with its transforms, each
//! triangle primitive a part named by its node, mesh and material, base colours from the
//! materials. Compressed geometry (Draco, meshopt) is refused with a clear error; images are not
//! decoded (only geometry and colours are needed).

use super::{ImportOptions, RawPart, SceneError};
use glam::{Mat4, Vec3};
use std::path::Path;

const REFUSED: [&str; 2] = ["KHR_draco_mesh_compression", "EXT_meshopt_compression"];

pub(crate) fn read(
    path: &Path,
    _options: &ImportOptions,
) -> Result<(Vec<RawPart>, Vec<String>), SceneError> {
    let parse = |problem: String| SceneError::Parse { path: path.into(), problem };
    let gltf = gltf::Gltf::open(path).map_err(|e| parse(format!("not a readable glTF: {e}")))?;
    for ext in gltf.document.extensions_required() {
        if REFUSED.contains(&ext) {
            return Err(SceneError::Unsupported {
                path: path.into(),
                what: format!(
                    "the extension {ext} (decompress the file first, e.g. with gltf-transform)"
                ),
            });
        }
    }
    let base = path.parent().unwrap_or(Path::new("."));
    let buffers = gltf::import_buffers(&gltf.document, Some(base), gltf.blob.clone())
        .map_err(|e| parse(format!("cannot load its buffers: {e}")))?;
    let mut parts = Vec::new();
    let mut warnings = Vec::new();
    let scene = gltf.document.default_scene().or_else(|| gltf.document.scenes().next());
    let Some(scene) = scene else {
        return Err(SceneError::Content {
            path: path.into(),
            problem: "the file has no scene".into(),
        });
    };
    let mut stack: Vec<(gltf::Node, Mat4)> = scene.nodes().map(|n| (n, Mat4::IDENTITY)).collect();
    stack.reverse(); // depth first in file order: children are pushed in reverse too
    let mut visited = 0usize;
    while let Some((node, parent)) = stack.pop() {
        visited += 1;
        if visited > 1_000_000 {
            return Err(parse("the node hierarchy does not end (a cycle?)".into()));
        }
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        let children: Vec<_> = node.children().collect();
        for child in children.into_iter().rev() {
            stack.push((child, world));
        }
        let Some(mesh) = node.mesh() else { continue };
        for (k, prim) in mesh.primitives().enumerate() {
            if prim.mode() != gltf::mesh::Mode::Triangles {
                warnings.push(format!(
                    "mesh `{}` primitive {k}: mode {:?} skipped (only triangles are used)",
                    mesh.name().unwrap_or("?"),
                    prim.mode()
                ));
                continue;
            }
            let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
            let Some(positions) = reader.read_positions() else {
                warnings.push(format!(
                    "mesh `{}` primitive {k} has no positions",
                    mesh.name().unwrap_or("?")
                ));
                continue;
            };
            let vertices: Vec<Vec3> =
                positions.map(|p| world.transform_point3(Vec3::from(p))).collect();
            let indices: Vec<u32> = match reader.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..vertices.len() as u32).collect(),
            };
            if !indices.len().is_multiple_of(3) {
                return Err(parse(format!(
                    "mesh `{}`: index count not a multiple of 3",
                    mesh.name().unwrap_or("?")
                )));
            }
            // a mirroring transform flips the winding; keep outward normals outward
            let flip = world.determinant() < 0.0;
            let triangles = indices
                .chunks_exact(3)
                .map(|t| if flip { [t[0], t[2], t[1]] } else { [t[0], t[1], t[2]] })
                .collect();
            let mat = prim.material();
            let mut names: Vec<String> = Vec::new();
            names.extend(node.name().map(String::from));
            names.extend(mesh.name().map(String::from));
            names.extend(mat.name().map(String::from));
            names.retain(|n| !n.trim().is_empty());
            parts.push(RawPart {
                names,
                base_color: mat.pbr_metallic_roughness().base_color_factor(),
                vertices,
                triangles,
            });
        }
    }
    Ok((parts, warnings))
}
