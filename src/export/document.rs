//! The glTF document both containers share: a JSON root and one binary buffer, built node by
//! node, then packed as a GLB or written as `.gltf` + `.bin`. Base colour textures go into
//! the same buffer (an image in a buffer view, as a GLB holds them), each image once however
//! many parts use it.

use super::skin::{BodySkin, INFLUENCES_PER_SET};
use super::{ExportError, MeshExport, PartTexture, vertex_normals};
use crate::texture::Wrap;
use glam::Vec3;
use gltf::json;
use json::validation::Checked::Valid;
use json::validation::USize64;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Builds one glTF document: meshes, their materials and accessors in `root`, their bytes in
/// `bin` (one buffer, views 4-byte aligned).
pub(super) struct Builder {
    root: json::Root,
    bin: Vec<u8>,
    path: PathBuf,
    /// The images written, by the address of what they were written from (the file's bytes,
    /// else the texture).
    images: std::collections::HashMap<usize, json::Index<json::Image>>,
    /// The textures written, by image and wrap modes.
    textures: std::collections::HashMap<(u32, [Wrap; 2]), json::Index<json::Texture>>,
}

impl Builder {
    /// An empty document; `path` names the file in errors.
    pub(super) fn new(path: &Path) -> Self {
        let root = json::Root {
            asset: json::Asset {
                generator: Some(format!("posa {}", env!("CARGO_PKG_VERSION"))),
                ..Default::default()
            },
            ..Default::default()
        };
        Self {
            root,
            bin: Vec::new(),
            path: path.to_path_buf(),
            images: Default::default(),
            textures: Default::default(),
        }
    }

    fn invalid(&self, problem: String) -> ExportError {
        ExportError::Invalid { path: self.path.clone(), problem }
    }

    /// Adds `bytes` as a buffer view; `target` is what it holds (none for an image).
    fn view(
        &mut self,
        bytes: &[u8],
        target: Option<json::buffer::Target>,
    ) -> json::Index<json::buffer::View> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        self.root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(bytes.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            extensions: Default::default(),
            extras: Default::default(),
            name: None,
            target: target.map(Valid),
        })
    }

    /// Adds `bytes` as a buffer view and an accessor over it, laid out as `layout` says.
    fn accessor(&mut self, bytes: &[u8], layout: Layout) -> json::Index<json::Accessor> {
        let Layout { target, count, component, type_, normalized, bounds } = layout;
        let view = self.view(bytes, Some(target));
        self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(count),
            component_type: Valid(json::accessor::GenericComponentType(component)),
            extensions: Default::default(),
            extras: Default::default(),
            type_: Valid(type_),
            min: bounds.map(|b| serde_json::json!(b.0.to_array())),
            max: bounds.map(|b| serde_json::json!(b.1.to_array())),
            name: None,
            normalized,
            sparse: None,
        })
    }

    fn extras(
        &self,
        name: &str,
        extras: Option<&serde_json::Value>,
    ) -> Result<json::Extras, ExportError> {
        match extras {
            Some(v) => serde_json::value::to_raw_value(v)
                .map(Some)
                .map_err(|e| self.invalid(format!("extras of `{name}`: {e}"))),
            None => Ok(None),
        }
    }

    /// The texture of `t`'s image with its wrap modes, written on first use (the image in a
    /// buffer view, a sampler that filters linearly with mipmaps).
    fn texture(&mut self, t: &PartTexture) -> Result<json::Index<json::Texture>, ExportError> {
        let key = match &t.texture.encoded {
            Some(e) => e.bytes.as_ptr() as usize,
            None => std::sync::Arc::as_ptr(&t.texture) as usize,
        };
        let image = match self.images.get(&key) {
            Some(i) => *i,
            None => {
                let file = t.texture.file_bytes().map_err(|e| self.invalid(e.to_string()))?;
                let view = self.view(&file.bytes, None);
                let i = self.root.push(json::Image {
                    buffer_view: Some(view),
                    mime_type: Some(json::image::MimeType(file.mime_type.to_string())),
                    name: None,
                    uri: None,
                    extensions: Default::default(),
                    extras: Default::default(),
                });
                self.images.insert(key, i);
                i
            }
        };
        let modes = t.texture.wrap;
        if let Some(i) = self.textures.get(&(image.value() as u32, modes)) {
            return Ok(*i);
        }
        let wrap = |w: Wrap| {
            Valid(match w {
                Wrap::Repeat => json::texture::WrappingMode::Repeat,
                Wrap::ClampToEdge => json::texture::WrappingMode::ClampToEdge,
                Wrap::MirroredRepeat => json::texture::WrappingMode::MirroredRepeat,
            })
        };
        let sampler = self.root.push(json::texture::Sampler {
            mag_filter: Some(Valid(json::texture::MagFilter::Linear)),
            min_filter: Some(Valid(json::texture::MinFilter::LinearMipmapLinear)),
            name: None,
            wrap_s: wrap(modes[0]),
            wrap_t: wrap(modes[1]),
            extensions: Default::default(),
            extras: Default::default(),
        });
        let texture = self.root.push(json::Texture {
            name: None,
            sampler: Some(sampler),
            source: image,
            extensions: Default::default(),
            extras: Default::default(),
        });
        self.textures.insert((image.value() as u32, modes), texture);
        Ok(texture)
    }

    /// Adds a mesh as a node (positions, normals, optional `COLOR_0`, indices, a material with
    /// its base colour, its `extras` on the node) and returns the node, not yet placed. With
    /// `texture`, the material's `baseColorTexture` is its image and the mesh has its texture
    /// coordinates as `TEXCOORD_0`.
    pub(super) fn mesh_node(
        &mut self,
        m: &MeshExport,
        texture: Option<&PartTexture>,
    ) -> Result<json::Index<json::Node>, ExportError> {
        self.skinned_node(m, texture, None)
    }

    /// [`Self::mesh_node`], skinned where `skin` is given: the mesh holds the bind vertices and
    /// `JOINTS_n`/`WEIGHTS_n`, the node the skin, and the skeleton's joint nodes hang under it
    /// (so that moving the node moves the person).
    pub(super) fn skinned_node(
        &mut self,
        m: &MeshExport,
        texture: Option<&PartTexture>,
        skin: Option<&BodySkin>,
    ) -> Result<json::Index<json::Node>, ExportError> {
        super::check_mesh(m, &self.path)?;
        if let Some(s) = skin {
            self.check_skin(m, s)?;
        }
        let m = &match skin {
            Some(s) => MeshExport { positions: s.bind_positions.clone(), ..m.clone() },
            None => m.clone(),
        };
        if let Some(t) = texture
            && (t.uvs.len() != m.positions.len() || t.uvs.iter().any(|uv| !uv.is_finite()))
        {
            return Err(self.invalid(format!(
                "mesh `{}`: its texture needs one finite texture coordinate per vertex",
                m.name
            )));
        }
        use json::accessor::{ComponentType as C, Type as T};
        use json::buffer::Target::ElementArrayBuffer;
        let bounds =
            m.positions.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(l, h), p| {
                (l.min(*p), h.max(*p))
            });
        let n = m.positions.len();
        let positions =
            self.accessor(bytemuck::cast_slice(&m.positions), Layout::vec3(n, Some(bounds)));
        let normals = vertex_normals(&m.positions, &m.triangles);
        let normals = self.accessor(bytemuck::cast_slice(&normals), Layout::vec3(n, None));
        let mut attributes = BTreeMap::new();
        attributes.insert(Valid(json::mesh::Semantic::Positions), positions);
        attributes.insert(Valid(json::mesh::Semantic::Normals), normals);
        if let Some(colors) = &m.colors {
            let rgba: Vec<[u8; 4]> = colors.iter().map(|c| [c[0], c[1], c[2], 255]).collect();
            let acc = self
                .accessor(bytemuck::cast_slice(&rgba), Layout::attribute(n, C::U8, T::Vec4, true));
            attributes.insert(Valid(json::mesh::Semantic::Colors(0)), acc);
        }
        if let Some(skin) = skin {
            for set in 0..skin.sets() {
                let (joints, weights) = skin_set(skin, set);
                let j = self.accessor(
                    bytemuck::cast_slice(&joints),
                    Layout::attribute(n, C::U16, T::Vec4, false),
                );
                let w = self.accessor(
                    bytemuck::cast_slice(&weights),
                    Layout::attribute(n, C::F32, T::Vec4, false),
                );
                attributes.insert(Valid(json::mesh::Semantic::Joints(set as u32)), j);
                attributes.insert(Valid(json::mesh::Semantic::Weights(set as u32)), w);
            }
        }
        let mut base_color_texture = None;
        if let Some(t) = texture {
            let acc = self.accessor(
                bytemuck::cast_slice(&t.uvs),
                Layout::attribute(n, C::F32, T::Vec2, false),
            );
            attributes.insert(Valid(json::mesh::Semantic::TexCoords(0)), acc);
            base_color_texture = Some(json::texture::Info {
                index: self.texture(t)?,
                tex_coord: 0,
                extensions: Default::default(),
                extras: Default::default(),
            });
        }
        let indices = self.accessor(
            bytemuck::cast_slice(&m.triangles),
            Layout {
                target: ElementArrayBuffer,
                count: m.triangles.len() * 3,
                component: C::U32,
                type_: T::Scalar,
                normalized: false,
                bounds: None,
            },
        );
        let material = self.root.push(json::Material {
            name: Some(format!("{}_material", m.name)),
            pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                // glTF wants factors in 0..1; `check` refused non-finite ones
                base_color_factor: json::material::PbrBaseColorFactor(
                    m.base_color.map(|c| c.clamp(0.0, 1.0)),
                ),
                base_color_texture,
                metallic_factor: json::material::StrengthFactor(0.0),
                roughness_factor: json::material::StrengthFactor(0.8),
                ..Default::default()
            },
            ..Default::default()
        });
        let mesh = self.root.push(json::Mesh {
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
        let extras = self.extras(&m.name, m.extras.as_ref())?;
        let (skin, children) = match skin {
            Some(s) => {
                let (skin, roots) = self.skeleton(s);
                (Some(skin), Some(roots))
            }
            None => (None, None),
        };
        Ok(self.root.push(json::Node {
            mesh: Some(mesh),
            name: Some(m.name.clone()),
            extras,
            skin,
            children,
            ..Default::default()
        }))
    }

    /// Refuses a skin that does not fit its mesh, naming the mesh.
    fn check_skin(&self, m: &MeshExport, s: &BodySkin) -> Result<(), ExportError> {
        let n = s.parents.len();
        let problem = if s.bind_positions.len() != m.positions.len() {
            Some(format!(
                "{} bind vertices for {} vertices",
                s.bind_positions.len(),
                m.positions.len()
            ))
        } else if s.influences.len() != m.positions.len() {
            Some(format!(
                "{} influence lists for {} vertices",
                s.influences.len(),
                m.positions.len()
            ))
        } else if n == 0 || n > usize::from(u16::MAX) {
            Some(format!("{n} joints (1 to 65535 can be written)"))
        } else if [
            s.joint_names.len(),
            s.rest_joints.len(),
            s.posed_joints.len(),
            s.rotations.len(),
        ]
        .iter()
        .any(|&k| k != n)
        {
            Some("the joints' names, positions and rotations differ in number".into())
        } else if s.parents.iter().enumerate().any(|(j, &p)| p >= j as i32) {
            Some("a joint comes before its parent".into())
        } else if s.influences.iter().flatten().any(|&(j, w)| usize::from(j) >= n || !w.is_finite())
        {
            Some("an influence names a missing joint or has a weight that is not finite".into())
        } else if s.bind_positions.iter().any(|p| !p.is_finite())
            || s.rest_joints.iter().chain(&s.posed_joints).any(|p| !p.is_finite())
            || s.rotations.iter().any(|q| !q.is_finite())
        {
            Some("a bind vertex, joint position or rotation is not finite".into())
        } else {
            None
        };
        match problem {
            Some(p) => Err(self.invalid(format!("mesh `{}`: its skin: {p}", m.name))),
            None => Ok(()),
        }
    }

    /// Adds the joint nodes of `s` (parents before children) and the skin over them; returns
    /// the skin and the skeleton's root nodes.
    fn skeleton(
        &mut self,
        s: &BodySkin,
    ) -> (json::Index<json::Skin>, Vec<json::Index<json::Node>>) {
        let base = self.root.nodes.len() as u32;
        let n = s.parents.len();
        let mut children: Vec<Vec<json::Index<json::Node>>> = vec![Vec::new(); n];
        let mut roots = Vec::new();
        for (j, &p) in s.parents.iter().enumerate() {
            let index = json::Index::new(base + j as u32);
            match usize::try_from(p) {
                Ok(p) => children[p].push(index),
                Err(_) => roots.push(index),
            }
        }
        let joints: Vec<json::Index<json::Node>> = (0..n)
            .map(|j| {
                let t = s.local_translation(j);
                let q = s.rotations[j];
                self.root.push(json::Node {
                    name: Some(s.joint_names[j].clone()),
                    translation: Some(t.to_array()),
                    rotation: Some(json::scene::UnitQuaternion(q.to_array())),
                    children: (!children[j].is_empty()).then(|| std::mem::take(&mut children[j])),
                    ..Default::default()
                })
            })
            .collect();
        let matrices: Vec<[f32; 16]> = s
            .rest_joints
            .iter()
            .map(|&p| glam::Mat4::from_translation(-p).to_cols_array())
            .collect();
        // inverse bind matrices are read by the skin, not by a vertex stage: no view target
        let view = self.view(bytemuck::cast_slice(&matrices), None);
        let ibm = self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(n),
            component_type: Valid(json::accessor::GenericComponentType(
                json::accessor::ComponentType::F32,
            )),
            extensions: Default::default(),
            extras: Default::default(),
            type_: Valid(json::accessor::Type::Mat4),
            min: None,
            max: None,
            name: None,
            normalized: false,
            sparse: None,
        });
        let skin = self.root.push(json::Skin {
            extensions: Default::default(),
            extras: Default::default(),
            inverse_bind_matrices: Some(ibm),
            joints,
            name: None,
            skeleton: roots.first().copied(),
        });
        (skin, roots)
    }

    /// Adds a node without a mesh holding `children`, with `extras`.
    pub(super) fn group_node(
        &mut self,
        name: &str,
        children: Vec<json::Index<json::Node>>,
        extras: Option<&serde_json::Value>,
    ) -> Result<json::Index<json::Node>, ExportError> {
        let extras = self.extras(name, extras)?;
        Ok(self.root.push(json::Node {
            name: Some(name.to_string()),
            // glTF forbids an empty `children` array
            children: (!children.is_empty()).then_some(children),
            extras,
            ..Default::default()
        }))
    }

    /// Closes the document: the buffer (embedded when `uri` is None, else at `uri`) and the one
    /// scene holding `roots`.
    fn finish(
        mut self,
        roots: Vec<json::Index<json::Node>>,
        uri: Option<String>,
    ) -> Result<(String, Vec<u8>), ExportError> {
        if roots.is_empty() {
            return Err(self.invalid("nothing to export".into()));
        }
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        self.root.push(json::Buffer {
            byte_length: USize64::from(self.bin.len()),
            extensions: Default::default(),
            extras: Default::default(),
            name: None,
            uri,
        });
        let scene = self.root.push(json::Scene {
            extensions: Default::default(),
            extras: Default::default(),
            name: Some("posa".into()),
            nodes: roots,
        });
        self.root.scene = Some(scene);
        let json_string = json::serialize::to_string(&self.root)
            .map_err(|e| self.invalid(format!("the glTF JSON does not serialise: {e}")))?;
        Ok((json_string, self.bin))
    }

    /// Packs the document as GLB bytes.
    pub(super) fn glb(self, roots: Vec<json::Index<json::Node>>) -> Result<Vec<u8>, ExportError> {
        let path = self.path.clone();
        let (json_string, bin) = self.finish(roots, None)?;
        let glb = gltf::binary::Glb {
            header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 },
            bin: Some(Cow::Owned(bin)),
            json: Cow::Owned(json_string.into_bytes()),
        };
        glb.to_vec().map_err(|e| ExportError::Invalid { path, problem: e.to_string() })
    }

    /// The document as `.gltf` JSON and the bytes of the `.bin` it names by `bin_uri`.
    pub(super) fn gltf(
        self,
        roots: Vec<json::Index<json::Node>>,
        bin_uri: String,
    ) -> Result<(String, Vec<u8>), ExportError> {
        self.finish(roots, Some(bin_uri))
    }
}

/// Percent-encodes a file name for a glTF `uri` (RFC 3986: unreserved characters kept).
pub(super) fn uri_encode(name: &str) -> String {
    let mut out = String::with_capacity(name.len());
    for b in name.bytes() {
        if b.is_ascii_alphanumeric() || matches!(b, b'-' | b'.' | b'_' | b'~') {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

/// Set `set` of a skin's influences as `JOINTS_set` and `WEIGHTS_set` hold them: up to
/// [`INFLUENCES_PER_SET`] per vertex, padded with joint 0 at weight 0.
fn skin_set(skin: &BodySkin, set: usize) -> (Vec<[u16; 4]>, Vec<[f32; 4]>) {
    skin.influences
        .iter()
        .map(|list| {
            let (mut j, mut w) = ([0u16; 4], [0f32; 4]);
            let from = set * INFLUENCES_PER_SET;
            for (k, &(joint, weight)) in list.iter().skip(from).take(INFLUENCES_PER_SET).enumerate()
            {
                j[k] = joint;
                w[k] = weight;
            }
            (j, w)
        })
        .unzip()
}

/// How an accessor reads its buffer view.
struct Layout {
    /// What the view holds (vertex attributes or indices).
    target: json::buffer::Target,
    /// Elements.
    count: usize,
    /// The component type.
    component: json::accessor::ComponentType,
    /// Scalar, vector or matrix.
    type_: json::accessor::Type,
    /// Whether integer components are normalised to 0..1.
    normalized: bool,
    /// The element-wise minimum and maximum (required for positions).
    bounds: Option<(Vec3, Vec3)>,
}

impl Layout {
    /// `count` vertex attributes of `component`s as `type_`, without bounds.
    fn attribute(
        count: usize,
        component: json::accessor::ComponentType,
        type_: json::accessor::Type,
        normalized: bool,
    ) -> Self {
        Layout {
            target: json::buffer::Target::ArrayBuffer,
            count,
            component,
            type_,
            normalized,
            bounds: None,
        }
    }

    /// `count` vertex attributes of three floats (positions, normals), with their bounds where
    /// the attribute needs them.
    fn vec3(count: usize, bounds: Option<(Vec3, Vec3)>) -> Self {
        Layout {
            target: json::buffer::Target::ArrayBuffer,
            count,
            component: json::accessor::ComponentType::F32,
            type_: json::accessor::Type::Vec3,
            normalized: false,
            bounds,
        }
    }
}
