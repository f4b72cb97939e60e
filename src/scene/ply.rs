//! PLY (ascii and binary, through ply-rs-bw), as Replica, ScanNet and PROX scenes come.
//!
//! Triangles (and polygons, fanned) are grouped into parts by a per-face id (`object_id`,
//! `label`, `category_id`, `segment_id`) or, failing that, by the per-vertex `label` / `objectId`
//! of their first vertex; with neither, the file is one part named by its stem. A part is named
//! `<property>_<id>`; a JSON file beside the scene, `<stem>.names.json` (`{"12": "sofa", ...}`),
//! gives ids names, which then label the parts through the usual mapping.

use super::{ImportOptions, RawPart, SceneError};
use glam::Vec3;
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{
    ElementDef, Encoding, Property, PropertyAccess, PropertyAccessResult, PropertyType, ScalarType,
};
use std::collections::BTreeMap;
use std::path::Path;

const ID_KEYS: [&str; 6] =
    ["object_id", "objectId", "label", "category_id", "segment_id", "instance"];

fn as_f64(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => v as f64,
        Property::UChar(v) => v as f64,
        Property::Short(v) => v as f64,
        Property::UShort(v) => v as f64,
        Property::Int(v) => v as f64,
        Property::UInt(v) => v as f64,
        Property::Float(v) => v as f64,
        Property::Double(v) => v,
        _ => return None,
    })
}

fn as_list(p: Property) -> Option<Vec<i64>> {
    Some(match p {
        Property::ListChar(v) => v.into_iter().map(i64::from).collect(),
        Property::ListUChar(v) => v.into_iter().map(i64::from).collect(),
        Property::ListShort(v) => v.into_iter().map(i64::from).collect(),
        Property::ListUShort(v) => v.into_iter().map(i64::from).collect(),
        Property::ListInt(v) => v.into_iter().map(i64::from).collect(),
        Property::ListUInt(v) => v.into_iter().map(i64::from).collect(),
        _ => return None,
    })
}

struct PlyVertex {
    p: [f64; 3],
    id: Option<(String, i64)>,
}

impl PropertyAccess for PlyVertex {
    fn new() -> Self {
        Self { p: [0.0; 3], id: None }
    }
    fn set_property(&mut self, key: &str, property: Property) -> PropertyAccessResult {
        match key {
            "x" | "y" | "z" => {
                let k = (key.as_bytes()[0] - b'x') as usize;
                self.p[k] = as_f64(&property).unwrap_or(f64::NAN);
                PropertyAccessResult::Set
            }
            k if ID_KEYS.contains(&k) => {
                self.id = as_f64(&property).map(|v| (k.to_string(), v as i64));
                PropertyAccessResult::Set
            }
            _ => PropertyAccessResult::Ignored,
        }
    }
}

struct PlyFace {
    indices: Vec<i64>,
    id: Option<(String, i64)>,
}

impl PropertyAccess for PlyFace {
    fn new() -> Self {
        Self { indices: Vec::new(), id: None }
    }
    fn set_property(&mut self, key: &str, property: Property) -> PropertyAccessResult {
        match key {
            "vertex_indices" | "vertex_index" => {
                self.indices = as_list(property).unwrap_or_default();
                PropertyAccessResult::Set
            }
            k if ID_KEYS.contains(&k) => {
                self.id = as_f64(&property).map(|v| (k.to_string(), v as i64));
                PropertyAccessResult::Set
            }
            _ => PropertyAccessResult::Ignored,
        }
    }
}

pub(crate) fn read(
    path: &Path,
    options: &ImportOptions,
) -> Result<(Vec<RawPart>, Vec<String>), SceneError> {
    let parse = |problem: String| SceneError::Parse { path: path.into(), problem };
    let file = std::fs::File::open(path).map_err(|e| parse(format!("cannot open: {e}")))?;
    let mut reader = Reader::new(std::io::BufReader::new(file));
    let vp = Parser::<PlyVertex>::new();
    let fp = Parser::<PlyFace>::new();
    let header = vp.read_header(&mut reader).map_err(|e| parse(format!("not a PLY file: {e}")))?;
    // Refuse a huge mesh from its header, before reading (and allocating for) its payload:
    // every face is at least one triangle.
    let faces_declared = header.elements.get("face").map_or(0, |e| e.count);
    if faces_declared > options.max_triangles {
        return Err(SceneError::Content {
            path: path.into(),
            problem: format!(
                "the header declares {faces_declared} faces, more than the limit of {} \
                 triangles; refusing to load (raise the limit if this machine has the memory)",
                options.max_triangles
            ),
        });
    }
    check_payload_size(path, &header, options)?;
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for element in header.elements.values() {
        match element.name.as_str() {
            "vertex" => {
                vertices = vp
                    .read_payload_for_element(&mut reader, element, &header)
                    .map_err(|e| parse(format!("vertex data: {e}")))?
            }
            "face" => {
                faces = fp
                    .read_payload_for_element(&mut reader, element, &header)
                    .map_err(|e| parse(format!("face data: {e}")))?
            }
            // other elements (edges, materials) would have to be read past; stop instead
            other => {
                if vertices.is_empty() || faces.is_empty() {
                    return Err(SceneError::Unsupported {
                        path: path.into(),
                        what: format!("the PLY element `{other}` before vertex and face data"),
                    });
                }
                break;
            }
        }
    }
    let names_path = path.with_extension("names.json");
    let names: BTreeMap<String, String> = match std::fs::read_to_string(&names_path) {
        Ok(t) => serde_json::from_str(&t).map_err(|e| SceneError::Parse {
            path: names_path.clone(),
            problem: format!("not an id-to-name map: {e}"),
        })?,
        Err(_) => BTreeMap::new(),
    };
    let n = vertices.len() as i64;
    let positions: Vec<Vec3> =
        vertices.iter().map(|v| Vec3::new(v.p[0] as f32, v.p[1] as f32, v.p[2] as f32)).collect();
    // part key per face: its own id, else its first vertex's, else none
    let mut parts: BTreeMap<Option<(String, i64)>, Vec<[u32; 3]>> = BTreeMap::new();
    for (fi, f) in faces.iter().enumerate() {
        if f.indices.len() < 3 {
            continue;
        }
        if let Some(bad) = f.indices.iter().find(|&&i| i < 0 || i >= n) {
            return Err(SceneError::Content {
                path: path.into(),
                problem: format!(
                    "face {fi}: vertex index {bad} is out of range (the file has {n} vertices)"
                ),
            });
        }
        let key = f.id.clone().or_else(|| vertices[f.indices[0] as usize].id.clone());
        let tris = parts.entry(key).or_default();
        for k in 1..f.indices.len() - 1 {
            tris.push([f.indices[0] as u32, f.indices[k] as u32, f.indices[k + 1] as u32]);
        }
    }
    let stem = path.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    let raw = parts
        .into_iter()
        .map(|(key, triangles)| {
            let mut part_names = Vec::new();
            match key {
                Some((prop, id)) => {
                    if let Some(n) = names.get(&id.to_string()) {
                        part_names.push(n.clone());
                    }
                    part_names.push(format!("{prop}_{id}"));
                }
                None => part_names.push(stem.clone()),
            }
            RawPart {
                names: part_names,
                material_names: 0,
                groups: Vec::new(),
                base_color: [0.7, 0.7, 0.7, 1.0],
                vertices: Vec::new(),
                triangles,
                uvs: Vec::new(),
                texture: None,
            }
        })
        .collect::<Vec<_>>();
    Ok((share_vertices(raw, positions), Vec::new()))
}

/// The fewest payload bytes one entry of `e` can take: in binary, the sizes of its scalars and
/// of its lists' lengths (a list may be empty); in ascii, two characters per property (a digit
/// and a separator).
fn min_entry_bytes(e: &ElementDef, encoding: &Encoding) -> u64 {
    let size = |t: &ScalarType| match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    };
    e.properties
        .values()
        .map(|p| match (encoding, &p.data_type) {
            (Encoding::Ascii, _) => 2,
            (_, PropertyType::Scalar(t)) | (_, PropertyType::List(t, _)) => size(t),
        })
        .sum()
}

/// Refuses a header whose declared entries cannot be in the file, before anything is read or
/// allocated for them: a vertex element without coordinates, an element without properties
/// (its entries take no bytes, so a parser would make as many as the header says from
/// nothing), more vertices than the triangle limit allows, or more payload than the file holds.
fn check_payload_size(
    path: &Path,
    header: &ply_rs_bw::ply::Header,
    options: &ImportOptions,
) -> Result<(), SceneError> {
    let content = |problem: String| SceneError::Content { path: path.into(), problem };
    let mut need = 0u128;
    for e in header.elements.values() {
        if e.count == 0 {
            continue;
        }
        if e.name == "vertex" && !["x", "y", "z"].iter().all(|k| e.properties.contains_key(*k)) {
            return Err(content(format!(
                "the vertex element ({} vertices) has no x, y, z coordinates",
                e.count
            )));
        }
        let min = min_entry_bytes(e, &header.encoding);
        if min == 0 {
            return Err(content(format!(
                "the PLY element `{}` declares {} entries but no properties",
                e.name, e.count
            )));
        }
        need += e.count as u128 * u128::from(min);
    }
    let vertices = header.elements.get("vertex").map_or(0, |e| e.count);
    let vertex_limit = options.max_triangles.saturating_mul(3);
    if vertices > vertex_limit {
        return Err(content(format!(
            "the header declares {vertices} vertices, more than the limit of {vertex_limit} (three \
             per triangle of the {}-triangle limit); refusing to load",
            options.max_triangles
        )));
    }
    let len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(u64::MAX);
    if need > u128::from(len) {
        return Err(content(format!(
            "the header declares entries that need at least {need} bytes, but the file has only \
             {len}: truncated, or a wrong count in the header"
        )));
    }
    Ok(())
}

/// Gives each part its own compact vertex list (the parts of a PLY share one); resets only the
/// entries it used, so many parts over a large mesh stay linear in the mesh's size.
fn share_vertices(parts: Vec<RawPart>, positions: Vec<Vec3>) -> Vec<RawPart> {
    let mut remap = vec![u32::MAX; positions.len()];
    parts
        .into_iter()
        .map(|mut p| {
            let mut used: Vec<u32> = Vec::new();
            for t in p.triangles.iter_mut() {
                for i in t.iter_mut() {
                    let g = *i as usize;
                    if remap[g] == u32::MAX {
                        remap[g] = used.len() as u32;
                        used.push(g as u32);
                    }
                    *i = remap[g];
                }
            }
            p.vertices = used.iter().map(|&g| positions[g as usize]).collect();
            for &g in &used {
                remap[g as usize] = u32::MAX;
            }
            p
        })
        .collect()
}
