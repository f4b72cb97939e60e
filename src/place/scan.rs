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
use glam::{Quat, Vec3};
use std::path::{Path, PathBuf};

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
        Ok(Scan {
            path: path.to_path_buf(),
            name: name.unwrap_or_else(|| "scan".into()),
            vertices: mesh.vertices.iter().map(|v| *v + offset).collect(),
            triangles: mesh.triangles,
            base_color: mesh.parts.first().map(|p| p.base_color).unwrap_or([0.8, 0.8, 0.8, 1.0]),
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

    /// The scan as an export node, moved with a placed proxy, with `extras` as given and, with
    /// `proxy_colors` (one per proxy vertex, as the placed body would be exported), those
    /// colours carried over to the scan ([`transfer_colors`]).
    pub fn export(
        &self,
        placed: &Placed,
        proxy: (&[[u32; 3]], Option<&[[u8; 3]]>),
        name: String,
        extras: serde_json::Value,
    ) -> MeshExport {
        let positions = self.placed_vertices(placed);
        let (faces, proxy_colors) = proxy;
        let colors = proxy_colors.map(|c| transfer_colors(&positions, &placed.vertices, faces, c));
        // vertex colours multiply the base colour in glTF: white lets them show as they are
        let base_color = if colors.is_some() { [1.0; 4] } else { self.base_color };
        MeshExport {
            name,
            positions,
            triangles: self.triangles.clone(),
            colors,
            base_color,
            extras: Some(extras),
        }
    }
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
