//! Scenes: one triangle soup in the world frame, split into named parts, each part carrying the
//! names it came with (node, mesh, group, material), a semantic class and a base colour.
//!
//! Import converts once into the world frame (+Y up, metres). The file's up axis and units are
//! detected from its geometry unless given ([`detect`]: most level area faces along the up axis,
//! with a floor at the bottom; extents of hundreds of units are centimetres, of thousands
//! millimetres); what was applied is kept in [`Scene::frame`] and said in a warning.
//!
//! Parts may carry a base colour texture ([`Scene::part_textures`], with per-vertex texture
//! coordinates in [`Scene::uvs`]): glTF's `baseColorTexture`, embedded or in a file beside the
//! scene, and MTL's `map_Kd`. The part's base colour multiplies it. A texture that cannot be
//! read is a warning naming its file; the part is then drawn in its base colour.
//!
//! Each part's class comes from its names ([`labels`]: own names, then material names, then the
//! enclosing groups'), else from its shape ([`ceiling`] over names, [`shape_labels`] where the
//! names say nothing), else it is unlabeled.

pub mod ceiling;
pub mod detect;
mod gltf_check;
pub mod gltf_import;
pub mod labels;
pub mod obj;
pub mod ply;
pub mod shape_labels;

use crate::texture::Texture;
use glam::{Vec2, Vec3};
use labels::{CLASSES, LabelMap, PartNames, UNLABELED};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// An error importing a scene; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file cannot be read or parsed.
    #[error("{path}: {problem}")]
    Parse {
        /// The scene file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// The file uses something this importer does not support (Draco, a format).
    #[error("{path}: unsupported: {what}")]
    Unsupported {
        /// The scene file.
        path: PathBuf,
        /// What is not supported.
        what: String,
    },
    /// The file parsed but holds nothing usable, or too much.
    #[error("{path}: {problem}")]
    Content {
        /// The scene file.
        path: PathBuf,
        /// What is wrong with its content.
        problem: String,
    },
}

/// The file's up axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UpAxis {
    /// +Y up (glTF, most DCC exports): nothing to convert.
    #[default]
    Y,
    /// +Z up (Blender OBJ exports without axis conversion, PROX, ScanNet, Replica).
    Z,
}

/// How to read a scene.
#[derive(Debug, Clone)]
pub struct ImportOptions {
    /// The file's up axis; `None` detects it from the geometry ([`detect`]).
    pub up: Option<UpAxis>,
    /// Multiplies coordinates into metres (0.01 for centimetres); `None` detects it from the
    /// extents ([`detect::unit_scale`]).
    pub scale: Option<f32>,
    /// Name-to-class synonyms.
    pub labels: LabelMap,
    /// The most triangles accepted (a guard against running out of memory).
    pub max_triangles: usize,
}

impl Default for ImportOptions {
    fn default() -> Self {
        Self { up: None, scale: None, labels: LabelMap::bundled(), max_triangles: 20_000_000 }
    }
}

/// The conversion an import applied: the up axis and scale, and whether each was detected
/// (else given in [`ImportOptions`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameApplied {
    /// The up axis the file was read with.
    pub up: UpAxis,
    /// The factor its coordinates were multiplied by.
    pub scale: f32,
    /// Whether `up` was detected from the geometry.
    pub up_detected: bool,
    /// Whether `scale` was detected from the extents.
    pub scale_detected: bool,
}

impl Default for FrameApplied {
    /// Y-up metres, as given.
    fn default() -> Self {
        Self { up: UpAxis::Y, scale: 1.0, up_detected: false, scale_detected: false }
    }
}

/// Where a part's class came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LabelSource {
    /// Matched a synonym in one of the part's names.
    Name {
        /// The name that matched.
        name: String,
        /// The synonym it matched.
        synonym: String,
    },
    /// Set by hand (the editor's painting, `Scene::set_part_label`).
    Override,
    /// No name matched.
    Unlabeled,
    /// Decided by the part's shape: a ceiling ([`ceiling`], over what its names said), or a
    /// floor or wall where no name said anything ([`shape_labels`]).
    Shape {
        /// The rule that decided it.
        rule: String,
    },
}

/// A named piece of a scene.
#[derive(Debug, Clone)]
pub struct Part {
    /// The display name (the most specific of `names`).
    pub name: String,
    /// Every name the part came with, most specific first (node, mesh, group, material).
    pub names: Vec<String>,
    /// The semantic class (index into [`CLASSES`]).
    pub label: u8,
    /// Why the part has that class.
    pub label_source: LabelSource,
    /// Linear RGBA base colour from the material.
    pub base_color: [f32; 4],
    /// The names of the nodes above the part in the file's hierarchy, outermost first (glTF;
    /// empty for OBJ and PLY, whose parts are flat), so that an export keeps the hierarchy.
    pub groups: Vec<String>,
}

/// A scene in the world frame.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    /// The file it came from.
    pub path: PathBuf,
    /// Vertex positions (metres, +Y up).
    pub vertices: Vec<Vec3>,
    /// Texture coordinates, one per vertex (glTF's convention: `u` right, `v` down from the
    /// image's first row), or empty when no part has any.
    pub uvs: Vec<Vec2>,
    /// The base colour texture of each part, indexed like `parts` (a missing entry is `None`),
    /// multiplied by the part's `base_color`; parts that share an image share the `Arc`.
    pub part_textures: Vec<Option<Arc<Texture>>>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
    /// The part of each triangle.
    pub triangle_part: Vec<u32>,
    /// The parts.
    pub parts: Vec<Part>,
    /// Problems that did not stop the import (missing MTL, degenerate triangles, unlabeled parts),
    /// and the up axis or units detected.
    pub warnings: Vec<String>,
    /// The up axis and scale the file was read with.
    pub frame: FrameApplied,
}

/// A part's geometry as importers collect it, before merging.
pub(crate) struct RawPart {
    /// Every name, most specific first; the last `material_names` of them are material names.
    pub names: Vec<String>,
    /// How many of `names` (at the end) are material names, weaker evidence of the class.
    pub material_names: usize,
    pub groups: Vec<String>,
    pub base_color: [f32; 4],
    pub vertices: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    /// Texture coordinates, one per vertex, or empty.
    pub uvs: Vec<Vec2>,
    /// The base colour texture (used only with `uvs`).
    pub texture: Option<Arc<Texture>>,
}

impl Scene {
    /// Imports OBJ, glTF, GLB or PLY by the file's extension.
    pub fn import(path: &Path, options: &ImportOptions) -> Result<Scene, SceneError> {
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        let mut label_overrides = Vec::new();
        let (raw, warnings) = match ext.as_deref() {
            Some("obj") => obj::read(path, options)?,
            Some("gltf") | Some("glb") => {
                let read = gltf_import::read(path, options)?;
                label_overrides = read.overrides;
                (read.parts, read.warnings)
            }
            Some("ply") => ply::read(path, options)?,
            other => {
                return Err(SceneError::Unsupported {
                    path: path.into(),
                    what: format!(
                        "the extension {:?} (scenes are .obj, .gltf, .glb or .ply)",
                        other.unwrap_or("")
                    ),
                });
            }
        };
        Self::assemble(path, raw, &label_overrides, warnings, options)
    }

    /// Merges the parts into one scene; `label_overrides[i]`, where given, is part `i`'s
    /// hand-set class (kept from a posa export), else its names decide.
    pub(crate) fn assemble(
        path: &Path,
        raw: Vec<RawPart>,
        label_overrides: &[Option<u8>],
        mut warnings: Vec<String>,
        options: &ImportOptions,
    ) -> Result<Scene, SceneError> {
        let content = |problem: String| SceneError::Content { path: path.into(), problem };
        if let Some(scale) = options.scale
            && !(scale.is_finite() && scale > 0.0)
        {
            return Err(content(format!("scale {scale} is not a positive number")));
        }
        let (frame, frame_notes) = detect::frame(&raw, options.up, options.scale);
        let mut scene = Scene { path: path.into(), frame, ..Default::default() };
        let mut degenerate = 0usize;
        let mut near_spellings = Vec::new();
        let textured = raw.iter().any(|p| p.texture.is_some() && p.uvs.len() == p.vertices.len());
        for mut part in raw {
            let base = scene.vertices.len() as u32;
            let p = scene.parts.len() as u32;
            if textured {
                if part.uvs.len() == part.vertices.len() {
                    scene.uvs.extend_from_slice(&part.uvs);
                } else {
                    scene.uvs.resize(scene.uvs.len() + part.vertices.len(), Vec2::ZERO);
                }
            }
            if part.texture.is_some() && part.uvs.len() != part.vertices.len() {
                warnings.push(format!(
                    "part `{}` has a texture but no texture coordinates; it is drawn in its base colour",
                    part.names.first().map(String::as_str).unwrap_or("?")
                ));
                part.texture = None;
            }
            if let Some(t) = part.texture.take() {
                scene.part_textures.resize(p as usize, None);
                scene.part_textures.push(Some(t));
            }
            for v in &part.vertices {
                if !v.is_finite() {
                    return Err(content(format!(
                        "part `{}` has a non-finite vertex {v}",
                        part.names.first().map(String::as_str).unwrap_or("?")
                    )));
                }
                let v = *v * frame.scale;
                scene.vertices.push(match frame.up {
                    UpAxis::Y => v,
                    UpAxis::Z => crate::frame::z_up_to_world(v),
                });
            }
            let n = part.vertices.len() as u32;
            for t in &part.triangles {
                if let Some(i) = t.iter().find(|&&i| i >= n) {
                    return Err(content(format!(
                        "part `{}`: index {i} is out of range (it has {n} vertices)",
                        part.names.first().map(String::as_str).unwrap_or("?")
                    )));
                }
                let [a, b, c] = t.map(|i| scene.vertices[(base + i) as usize]);
                if (b - a).cross(c - a).length_squared() <= 0.0 {
                    degenerate += 1;
                    continue;
                }
                scene.triangles.push(t.map(|i| base + i));
                scene.triangle_part.push(p);
            }
            if scene.triangles.len() > options.max_triangles {
                return Err(content(format!(
                    "more than {} triangles; refusing to load (raise the limit if this machine has the memory)",
                    options.max_triangles
                )));
            }
            let hand_set = label_overrides
                .get(p as usize)
                .copied()
                .flatten()
                .filter(|&id| (id as usize) < CLASSES.len());
            let name = part
                .names
                .first()
                .cloned()
                .unwrap_or_else(|| format!("part_{}", scene.parts.len()));
            let (label, label_source) = match hand_set {
                Some(id) => (id, LabelSource::Override),
                None => {
                    let own = part.names.len() - part.material_names.min(part.names.len());
                    let names = PartNames {
                        own: &part.names[..own],
                        materials: &part.names[own..],
                        groups: &part.groups,
                    };
                    match options.labels.classify_part(names) {
                        Some(m) => {
                            if m.fuzzy {
                                near_spellings
                                    .push(format!("{name} (`{}` read as {})", m.words, m.synonym));
                            }
                            (m.class, LabelSource::Name { name: m.name, synonym: m.synonym })
                        }
                        None => (UNLABELED, LabelSource::Unlabeled),
                    }
                }
            };
            scene.parts.push(Part {
                name,
                names: part.names,
                label,
                label_source,
                base_color: part.base_color,
                groups: part.groups,
            });
        }
        if scene.triangles.is_empty() {
            return Err(content("the scene has no triangles".into()));
        }
        warnings.extend(frame_notes);
        if degenerate > 0 {
            warnings.push(format!("{degenerate} degenerate (zero-area) triangles dropped"));
        }
        if !near_spellings.is_empty() {
            warnings.push(format!(
                "{} part(s) labelled from a near spelling: {}",
                near_spellings.len(),
                near_spellings.join(", ")
            ));
        }
        warnings.extend(ceiling::relabel_ceilings(&mut scene));
        warnings.extend(shape_labels::label_by_shape(&mut scene));
        let unlabeled: Vec<&str> =
            scene.parts.iter().filter(|p| p.label == UNLABELED).map(|p| p.name.as_str()).collect();
        if !unlabeled.is_empty() {
            warnings.push(format!(
                "{} part(s) matched no class and are unlabeled: {}",
                unlabeled.len(),
                unlabeled.join(", ")
            ));
        }
        warnings.extend(scene.frame_warnings());
        scene.warnings = warnings;
        Ok(scene)
    }

    /// Warnings when the scene, read as it was, still looks z-up or in centimetres: the up axis
    /// or scale was given, or detection found no plausible reading.
    fn frame_warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        let (lo, hi) = self.bounds();
        let ext = hi - lo;
        if ext.max_element() > 200.0 {
            out.push(format!(
                "the scene is {:.0} units across: if it is in centimetres, import with --scale 0.01",
                ext.max_element()
            ));
        }
        // Floors face up: the axis along which most triangle area faces is the up axis.
        let mut area = Vec3::ZERO;
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| self.vertices[i as usize]);
            area += (b - a).cross(c - a).abs();
        }
        if area.z > 1.5 * area.y && area.z > 1.5 * area.x {
            let hint = if self.frame.up == UpAxis::Y { "--up z" } else { "--up y" };
            out.push(format!(
                "most surfaces face along Z, so the scene looks z-up in this frame: import with {hint}"
            ));
        }
        out
    }

    /// The axis-aligned bounds of the vertices.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.vertices.iter().fold((Vec3::MAX, Vec3::MIN), |(lo, hi), v| (lo.min(*v), hi.max(*v)))
    }

    /// The class of a triangle.
    pub fn triangle_label(&self, t: usize) -> u8 {
        self.parts[self.triangle_part[t] as usize].label
    }

    /// Sets a part's class by hand (the editor's painting); the label grid must be rebuilt by
    /// whoever holds one.
    pub fn set_part_label(&mut self, part: usize, label: u8) -> Result<(), SceneError> {
        if label as usize >= CLASSES.len() {
            return Err(SceneError::Content {
                path: self.path.clone(),
                problem: format!("class {label} does not exist (0..{})", CLASSES.len()),
            });
        }
        let p = self.parts.get_mut(part).ok_or_else(|| SceneError::Content {
            path: self.path.clone(),
            problem: format!("part {part} does not exist"),
        })?;
        p.label = label;
        p.label_source = LabelSource::Override;
        Ok(())
    }

    /// Which classes some triangle of the scene has, indexed by class id (`CLASSES.len()`
    /// entries): what the model's semantic filter checks a sampled map against.
    pub fn classes_present(&self) -> Vec<bool> {
        let mut present = vec![false; CLASSES.len()];
        for (part, count) in self.parts.iter().zip(self.part_triangle_counts()) {
            if count > 0
                && let Some(p) = present.get_mut(part.label as usize)
            {
                *p = true;
            }
        }
        present
    }

    /// The base colour texture of `part`, when it has one and the scene has texture
    /// coordinates ([`Scene::uvs`], one per vertex).
    pub fn part_texture(&self, part: usize) -> Option<&Arc<Texture>> {
        self.part_textures
            .get(part)
            .and_then(Option::as_ref)
            .filter(|_| self.uvs.len() == self.vertices.len())
    }

    /// Triangle counts per part.
    pub fn part_triangle_counts(&self) -> Vec<usize> {
        let mut c = vec![0; self.parts.len()];
        for &p in &self.triangle_part {
            c[p as usize] += 1;
        }
        c
    }
}
