//! glTF 2.0 and GLB through the `gltf` crate: the node hierarchy with its transforms, each
//! triangle primitive a part named by its node, mesh and material (the nodes above it kept as
//! its groups), base colours from the
//! materials. Compressed geometry (Draco, meshopt) is refused with a clear error.
//!
//! A material's `baseColorTexture` is decoded with its sampler's wrap modes and the primitive's
//! texture coordinates (the set the texture names, `TEXCOORD_0` by default): images in buffer
//! views (GLB), in `data:` URIs or in files beside the scene. Each image is decoded once
//! however many primitives use it. One that cannot be read or decoded is a warning naming it,
//! and its parts keep their base colour factor.
//!
//! posa's own exports (`crate::export`) mark their nodes with `{"posa": {"kind": ...}}` extras:
//! nodes of kind `"body"` are skipped with their subtree, so that reopening a populated scene
//! gives the room alone, and a `"scene_part"` whose label was set by hand keeps it.

use super::labels::class_id;
use super::{ImportOptions, RawPart, SceneError};
use crate::texture::{MAX_SIZE, Texture, Wrap};
use glam::{Mat4, Vec2, Vec3};
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

const REFUSED: [&str; 2] = ["KHR_draco_mesh_compression", "EXT_meshopt_compression"];

/// A node's extras when they are a JSON object with a `posa` object: `(extras, extras.posa)`.
pub(crate) fn posa_extras(node: &gltf::Node) -> Option<(serde_json::Value, serde_json::Value)> {
    let raw = node.extras().as_ref()?;
    let extras: serde_json::Value = serde_json::from_str(raw.get()).ok()?;
    let posa = extras.get("posa").filter(|p| p.is_object())?.clone();
    Some((extras, posa))
}

/// A URI's percent-encoding decoded (`%20` is a space; a `%` without two hex digits stays).
fn percent_decode(uri: &str) -> Vec<u8> {
    let bytes = uri.as_bytes();
    let mut decoded = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        match (
            bytes[i],
            bytes.get(i + 1).and_then(|&c| hex(c)),
            bytes.get(i + 2).and_then(|&c| hex(c)),
        ) {
            (b'%', Some(h), Some(l)) => {
                decoded.push((h * 16 + l) as u8);
                i += 3;
            }
            (c, _, _) => {
                decoded.push(c);
                i += 1;
            }
        }
    }
    decoded
}

/// Refuses buffer URIs the `gltf` crate cannot decode (it would panic on a percent-encoding
/// that is not UTF-8).
pub(crate) fn check_buffer_uris(doc: &gltf::Document) -> Result<(), String> {
    for b in doc.buffers() {
        if let gltf::buffer::Source::Uri(uri) = b.source()
            && !uri.contains(':')
        {
            let decoded = percent_decode(uri);
            if std::str::from_utf8(&decoded).is_err() {
                return Err(format!(
                    "buffer {}: the uri {uri:?} is not UTF-8 once decoded",
                    b.index()
                ));
            }
        }
    }
    Ok(())
}

/// What a glTF file gives the importer.
pub(crate) struct Read {
    /// The parts.
    pub parts: Vec<RawPart>,
    /// A hand-set class for each part, where its `posa` extras keep one.
    pub overrides: Vec<Option<u8>>,
    /// Warnings for the user.
    pub warnings: Vec<String>,
}

/// Reads the parts, a hand-set class for each part where its `posa` extras keep one, and
/// warnings.
pub(crate) fn read(path: &Path, options: &ImportOptions) -> Result<Read, SceneError> {
    let parse = |problem: String| SceneError::Parse { path: path.into(), problem };
    let bytes = std::fs::read(path).map_err(|e| parse(format!("cannot read it: {e}")))?;
    let json = super::gltf_check::json_of(&bytes).map_err(|e| parse(format!("not a glTF: {e}")))?;
    super::gltf_check::check_document(&json).map_err(parse)?;
    // the checks above refuse what the crate is known to panic on; a panic it still has is
    // turned into an error naming the file, as a last guard
    let read = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        read_checked(path, &bytes, options)
    }));
    read.unwrap_or_else(|panic| {
        let why = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "no message".into());
        Err(parse(format!("the glTF reader failed on it ({why}); the file is malformed")))
    })
}

/// [`read`] on a document that passed [`super::gltf_check`].
fn read_checked(path: &Path, bytes: &[u8], _options: &ImportOptions) -> Result<Read, SceneError> {
    let parse = |problem: String| SceneError::Parse { path: path.into(), problem };
    let gltf =
        gltf::Gltf::from_slice(bytes).map_err(|e| parse(format!("not a readable glTF: {e}")))?;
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
    check_buffer_uris(&gltf.document).map_err(parse)?;
    let base = path.parent().unwrap_or(Path::new("."));
    let buffers = gltf::import_buffers(&gltf.document, Some(base), gltf.blob.clone())
        .map_err(|e| parse(format!("cannot load its buffers: {e}")))?;
    let mut parts = Vec::new();
    let mut overrides = Vec::new();
    let mut warnings = Vec::new();
    let mut images = Images::new(path, base);
    if gltf.document.extensions_used().any(|e| e == "KHR_texture_transform") {
        warnings.push(
            "KHR_texture_transform is not applied: transformed textures may be misplaced".into(),
        );
    }
    let scene = gltf.document.default_scene().or_else(|| gltf.document.scenes().next());
    let Some(scene) = scene else {
        return Err(SceneError::Content {
            path: path.into(),
            problem: "the file has no scene".into(),
        });
    };
    // each node with the names of the nodes above it (a posa export's own root group, kind
    // "scene", is not part of the file's hierarchy and is left out)
    let mut stack: Vec<(gltf::Node, Mat4, Vec<String>)> =
        scene.nodes().map(|n| (n, Mat4::IDENTITY, Vec::new())).collect();
    stack.reverse(); // depth first in file order: children are pushed in reverse too
    let mut visited = 0usize;
    while let Some((node, parent, groups)) = stack.pop() {
        visited += 1;
        if visited > 1_000_000 {
            return Err(parse("the node hierarchy does not end (a cycle?)".into()));
        }
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        let posa = posa_extras(&node).map(|(_, p)| p);
        let kind = posa.as_ref().and_then(|p| p.get("kind")).and_then(|k| k.as_str());
        if kind == Some("body") {
            continue; // a body placed in a populated scene: not part of the room
        }
        let (label_override, extra_names) = match (kind, &posa) {
            (Some("scene_part"), Some(p)) => scene_part_extras(&node, p, &mut warnings),
            _ => (None, Vec::new()),
        };
        let children: Vec<_> = node.children().collect();
        let mut below = groups.clone();
        if kind != Some("scene") {
            below.push(
                node.name().map(String::from).unwrap_or_else(|| format!("node_{}", node.index())),
            );
        }
        for child in children.into_iter().rev() {
            stack.push((child, world, below.clone()));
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
            let (uvs, texture) = match mat.pbr_metallic_roughness().base_color_texture() {
                Some(info) => {
                    let uvs: Vec<Vec2> = reader
                        .read_tex_coords(info.tex_coord())
                        .map(|t| t.into_f32().map(Vec2::from).collect())
                        .unwrap_or_default();
                    let texture = images.texture(&info.texture(), &buffers, &mut warnings);
                    (uvs, texture)
                }
                None => (Vec::new(), None),
            };
            let mut names: Vec<String> = Vec::new();
            names.extend(node.name().map(String::from));
            let mut material_names = 0;
            if extra_names.is_empty() {
                names.extend(mesh.name().map(String::from));
                names.retain(|n| !n.trim().is_empty());
                if let Some(m) = mat.name().filter(|n| !n.trim().is_empty()) {
                    names.push(m.to_string());
                    material_names = 1;
                }
            } else {
                // the names the part was exported with, after the node's own (perhaps renamed);
                // which of them were materials' is not kept: importers put a material's name
                // last, so the last of several is read as one
                let same_first = extra_names.first().map(String::as_str) == node.name();
                names.extend(extra_names.iter().skip(usize::from(same_first)).cloned());
                names.retain(|n| !n.trim().is_empty());
                material_names = usize::from(names.len() >= 2);
            }
            parts.push(RawPart {
                names,
                material_names,
                groups: groups.clone(),
                base_color: mat.pbr_metallic_roughness().base_color_factor(),
                vertices,
                triangles,
                uvs,
                texture,
            });
            overrides.push(label_override);
        }
    }
    Ok(Read { parts, overrides, warnings })
}

/// A scene part's hand-set class (when `label_source` is `"override"` and `label` a known
/// class; an unknown one warns and leaves the class to the names) and its exported names.
fn scene_part_extras(
    node: &gltf::Node,
    posa: &serde_json::Value,
    warnings: &mut Vec<String>,
) -> (Option<u8>, Vec<String>) {
    let names = posa
        .get("names")
        .and_then(|n| n.as_array())
        .map(|a| a.iter().filter_map(|n| n.as_str().map(String::from)).collect())
        .unwrap_or_default();
    if posa.get("label_source").and_then(|s| s.as_str()) != Some("override") {
        return (None, names);
    }
    let label = posa.get("label").and_then(|l| l.as_str());
    match label.and_then(class_id) {
        Some(id) => (Some(id), names),
        None => {
            warnings.push(format!(
                "node `{}`: its hand-set class {} is not a known class; labelled from its names",
                node.name().unwrap_or("?"),
                label.map(|l| format!("`{l}`")).unwrap_or_else(|| "(missing)".into())
            ));
            (None, names)
        }
    }
}

/// The images of one glTF file, decoded on first use.
pub(crate) struct Images<'a> {
    /// The file (its name is in messages).
    path: &'a Path,
    /// Where relative URIs point.
    base: &'a Path,
    /// Decoded images by index (`None`: it failed, and said so once).
    decoded: HashMap<usize, Option<Arc<Texture>>>,
    /// The textures made of them, by image and wrap modes.
    textures: HashMap<(usize, [Wrap; 2]), Arc<Texture>>,
}

impl<'a> Images<'a> {
    /// No image decoded yet; `base` is the folder of `path`.
    pub(crate) fn new(path: &'a Path, base: &'a Path) -> Self {
        Self { path, base, decoded: HashMap::new(), textures: HashMap::new() }
    }

    /// `texture`'s image with its sampler's wrap modes; a warning and `None` when the image
    /// cannot be had.
    pub(crate) fn texture(
        &mut self,
        texture: &gltf::Texture,
        buffers: &[gltf::buffer::Data],
        warnings: &mut Vec<String>,
    ) -> Option<Arc<Texture>> {
        let image = texture.source();
        let sampler = texture.sampler();
        let wrap = |w: gltf::texture::WrappingMode| match w {
            gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
            gltf::texture::WrappingMode::ClampToEdge => Wrap::ClampToEdge,
            gltf::texture::WrappingMode::MirroredRepeat => Wrap::MirroredRepeat,
        };
        let modes = [wrap(sampler.wrap_s()), wrap(sampler.wrap_t())];
        if let Some(t) = self.textures.get(&(image.index(), modes)) {
            return Some(t.clone());
        }
        let decoded = match self.decoded.get(&image.index()) {
            Some(d) => d.clone(),
            None => {
                let d = match self.decode(&image, buffers) {
                    Ok(t) => Some(Arc::new(t)),
                    Err(problem) => {
                        warnings.push(format!(
                            "{}: texture not loaded ({problem}); its parts are drawn in their base colour",
                            self.path.display()
                        ));
                        None
                    }
                };
                self.decoded.insert(image.index(), d.clone());
                d
            }
        }?;
        let t = if decoded.wrap == modes {
            decoded
        } else {
            Arc::new(Texture { wrap: modes, ..(*decoded).clone() })
        };
        self.textures.insert((image.index(), modes), t.clone());
        Some(t)
    }

    /// Reads and decodes one image; the error names it.
    fn decode(
        &self,
        image: &gltf::Image,
        buffers: &[gltf::buffer::Data],
    ) -> Result<Texture, String> {
        let file =
            self.path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
        let label = match image.name() {
            Some(n) if !n.is_empty() => format!("image {} (`{n}`) of {file}", image.index()),
            _ => format!("image {} of {file}", image.index()),
        };
        match image.source() {
            gltf::image::Source::View { view, .. } => {
                let data = buffers
                    .get(view.buffer().index())
                    .ok_or_else(|| format!("{label}: its buffer is not loaded"))?;
                let bytes = data
                    .0
                    .get(view.offset()..view.offset().saturating_add(view.length()))
                    .ok_or_else(|| format!("{label}: its buffer view is past its buffer"))?;
                Texture::decode(bytes, &label, MAX_SIZE).map_err(|e| e.to_string())
            }
            gltf::image::Source::Uri { uri, .. } => {
                if let Some(data) = uri.strip_prefix("data:") {
                    let bytes = data_uri_bytes(data).map_err(|e| format!("{label}: {e}"))?;
                    return Texture::decode(&bytes, &label, MAX_SIZE).map_err(|e| e.to_string());
                }
                if uri.contains("://") {
                    return Err(format!("{label}: {uri:?} is not a local file"));
                }
                let name = String::from_utf8(percent_decode(uri))
                    .map_err(|_| format!("{label}: the uri {uri:?} is not UTF-8 once decoded"))?;
                let file = self.base.join(name);
                Texture::read(&file, MAX_SIZE).map_err(|e| e.to_string())
            }
        }
    }
}

/// The bytes of a `data:` URI's payload (what follows `data:`): base64 after `;base64,`,
/// else percent-encoded.
fn data_uri_bytes(data: &str) -> Result<Vec<u8>, String> {
    use base64::Engine;
    let (header, payload) =
        data.split_once(',').ok_or_else(|| "a data: uri without a comma".to_string())?;
    if header.ends_with(";base64") {
        base64::engine::general_purpose::STANDARD
            .decode(payload.trim())
            .map_err(|e| format!("its data: uri is not valid base64 ({e})"))
    } else {
        Ok(percent_decode(payload))
    }
}
