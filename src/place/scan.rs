//! Clothed scans (the paper's clothed mode, Sup. Mat.): a mesh of any topology bound to a posed
//! body proxy. Placement optimises the proxy with its pose fixed (translation and yaw only, no
//! pose regulariser), and the scan moves rigidly with it; exports hold the scan, not the proxy.
//!
//! The scan is given in the frame of the proxy as its request poses it (the body posed by the
//! request's parameters, before placement), shifted by an offset: a scan captured with the
//! person at the origin and the proxy fitted to it there needs offset zero.

use super::PlaceError;
use super::populate::Placed;
use crate::body::{Body, BodyParams};
use crate::meshes::MeshExport;
use crate::scene::{ImportOptions, Scene};
use crate::texture::Texture;
use glam::{Quat, Vec2, Vec3};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A scan bound to a body proxy.
#[derive(Debug, Clone)]
pub struct Scan {
    /// The file it came from.
    pub path: PathBuf,
    /// A name for exports (the file stem).
    pub name: String,
    /// Vertices in the proxy's frame, the offset already added (metres).
    pub vertices: Vec<Vec3>,
    /// Triangles.
    pub triangles: Vec<[u32; 3]>,
    /// The base colour of its first part (linear RGBA).
    pub base_color: [f32; 4],
    /// Each vertex's own colour (sRGB): its part's base colour, times the part's texture at
    /// the vertex where it has one.
    pub colors: Vec<[u8; 3]>,
    /// The scan's base colour texture where every triangle is of a part with that one image (a
    /// scan's atlas), with `uvs`; exports keep it.
    pub texture: Option<Arc<Texture>>,
    /// One texture coordinate per vertex where `texture` is set, else empty.
    pub uvs: Vec<Vec2>,
}

impl Scan {
    /// Loads a scan (any mesh format the scene importer reads, every part merged) and shifts it
    /// by `offset` into the proxy's frame.
    pub fn load(path: &Path, options: &ImportOptions, offset: Vec3) -> Result<Scan, PlaceError> {
        if !offset.is_finite() {
            return Err(PlaceError::Input(format!(
                "{}: the scan offset {offset} is not finite",
                path.display()
            )));
        }
        let mesh = Scene::import(path, options)
            .map_err(|e| PlaceError::Input(format!("the scan {}: {e}", path.display())))?;
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned());
        let colors = vertex_colors(&mesh);
        // one image under every triangle: the scan's atlas, kept as a texture
        let first = mesh.triangle_part.first().and_then(|&p| mesh.part_texture(p as usize));
        let texture = first.filter(|t| {
            mesh.uvs.len() == mesh.vertices.len()
                && mesh
                    .triangle_part
                    .iter()
                    .all(|&p| mesh.part_texture(p as usize).is_some_and(|u| Arc::ptr_eq(u, t)))
        });
        let base_color = match (&texture, mesh.triangle_part.first()) {
            (Some(_), Some(&p)) => mesh.parts[p as usize].base_color,
            _ => mesh.parts.first().map(|p| p.base_color).unwrap_or([0.8, 0.8, 0.8, 1.0]),
        };
        Ok(Scan {
            path: path.to_path_buf(),
            name: name.unwrap_or_else(|| "scan".into()),
            vertices: mesh.vertices.iter().map(|v| *v + offset).collect(),
            uvs: if texture.is_some() { mesh.uvs.clone() } else { Vec::new() },
            texture: texture.cloned(),
            triangles: mesh.triangles,
            base_color,
            colors,
        })
    }

    /// Moves the scan with its proxy from the parameters `from` to `to` (a new translation and
    /// heading, as a rough placement gives): the rigid motion that takes the proxy's pelvis and
    /// orientation from one to the other.
    pub fn follow(
        &mut self,
        body: &dyn Body,
        from: &BodyParams,
        to: &BodyParams,
    ) -> Result<(), PlaceError> {
        let pelvis = |p: &BodyParams| -> Result<Vec3, PlaceError> {
            let posed = body.pose(p).map_err(|e| PlaceError::Input(e.to_string()))?;
            Ok(posed.joints.first().copied().unwrap_or(p.transl))
        };
        let (a, b) = (pelvis(from)?, pelvis(to)?);
        let turn = Quat::from_scaled_axis(to.global_orient)
            * Quat::from_scaled_axis(from.global_orient).inverse();
        for v in &mut self.vertices {
            *v = turn * (*v - a) + b;
        }
        Ok(())
    }

    /// The scan's vertices moved with a placed proxy.
    pub fn placed_vertices(&self, placed: &Placed) -> Vec<Vec3> {
        self.vertices.iter().map(|v| placed.rigid.apply(*v - placed.pivot, placed.pivot)).collect()
    }

    /// The scan as an export node, moved with a placed proxy, in its own colours (the texture,
    /// where it has one, goes beside it: [`Scan::texture`]), with `extras` as given.
    pub fn export(&self, placed: &Placed, name: String, extras: serde_json::Value) -> MeshExport {
        let textured = self.texture.is_some();
        MeshExport {
            name,
            positions: self.placed_vertices(placed),
            triangles: self.triangles.clone(),
            // vertex colours multiply the base colour in glTF: white lets them show as they are
            colors: (!textured).then(|| self.colors.clone()),
            base_color: if textured { self.base_color } else { [1.0; 4] },
            extras: Some(extras),
        }
    }
}

/// Each vertex's colour (sRGB) from the part of the first triangle that uses it: the part's
/// base colour, times its texture at the vertex where it has one.
fn vertex_colors(mesh: &Scene) -> Vec<[u8; 3]> {
    let mut out = vec![[200, 200, 200]; mesh.vertices.len()];
    let mut done = vec![false; mesh.vertices.len()];
    for (t, &p) in mesh.triangles.iter().zip(&mesh.triangle_part) {
        let Some(part) = mesh.parts.get(p as usize) else { continue };
        let base = crate::render::linear_to_srgb8(part.base_color);
        let texture =
            mesh.part_texture(p as usize).filter(|_| mesh.uvs.len() == mesh.vertices.len());
        for &i in t {
            let i = i as usize;
            if std::mem::replace(&mut done[i], true) {
                continue;
            }
            out[i] = match texture {
                Some(tex) => {
                    let c = tex.sample(mesh.uvs[i]);
                    [0, 1, 2].map(|k| (u16::from(c[k]) * u16::from(base[k]) / 255) as u8)
                }
                None => base,
            };
        }
    }
    out
}

/// Colours for a scan's vertices from its proxy's (contact colours, say), both meshes in one
/// frame: each scan vertex takes the colour of the proxy vertex nearest to it, found through
/// the nearest triangle of the proxy's surface.
pub fn transfer_colors(
    scan: &[Vec3],
    proxy: &[Vec3],
    faces: &[[u32; 3]],
    proxy_colors: &[[u8; 3]],
) -> Vec<[u8; 3]> {
    let grey = [200, 200, 200];
    if proxy.is_empty() || faces.is_empty() || proxy_colors.len() != proxy.len() {
        return vec![grey; scan.len()];
    }
    let bvh = crate::bvh::TriangleBvh::build(proxy, faces);
    scan.iter()
        .map(|p| {
            let Some(n) = bvh.nearest(*p, f32::INFINITY) else { return grey };
            let f = faces[n.triangle as usize];
            let best = f
                .iter()
                .copied()
                .min_by(|a, b| {
                    proxy[*a as usize]
                        .distance_squared(*p)
                        .total_cmp(&proxy[*b as usize].distance_squared(*p))
                })
                .unwrap_or(f[0]);
            proxy_colors[best as usize]
        })
        .collect()
}
