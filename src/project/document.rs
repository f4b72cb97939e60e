//! The project document itself: the scene import options, the hand-fixed part classes, the
//! people placed in the scene, and the edits the editor makes to them.

use super::{PROJECT_VERSION, ProjectError};
use crate::body::BodyParams;
use crate::scene::labels::class_id;
use crate::scene::{ImportOptions, Scene, UpAxis};
use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// How the project's scene file is imported: what is left out (`None`) is detected from the
/// scene's geometry at each import ([`crate::scene::detect`]), what is given is kept.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneImport {
    /// The file's up axis, `"y"` or `"z"` in JSON; absent: detected.
    #[serde(with = "up_axis", skip_serializing_if = "Option::is_none")]
    pub up: Option<UpAxis>,
    /// Multiplies the file's coordinates into metres (0.01 for centimetres); absent: detected.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scale: Option<f32>,
}

/// (De)serialises an optional [`UpAxis`] as `"y"` or `"z"` (absent or `null`: none).
mod up_axis {
    use super::UpAxis;
    use serde::{Deserialize, Deserializer, Serializer, de::Error};

    pub fn serialize<S: Serializer>(up: &Option<UpAxis>, s: S) -> Result<S::Ok, S::Error> {
        match up {
            Some(UpAxis::Y) => s.serialize_str("y"),
            Some(UpAxis::Z) => s.serialize_str("z"),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<UpAxis>, D::Error> {
        let s = Option::<String>::deserialize(d)?;
        match s.as_deref() {
            None => Ok(None),
            Some("y") => Ok(Some(UpAxis::Y)),
            Some("z") => Ok(Some(UpAxis::Z)),
            Some(s) => Err(D::Error::custom(format!(
                "the up axis \"{s}\" is not \"y\" or \"z\" (leave it out to detect it)"
            ))),
        }
    }
}

/// A part's class fixed by hand.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelFix {
    /// The part's display name ([`crate::scene::Part::name`]).
    pub part: String,
    /// The MPCAT40 class name (one of [`CLASSES`](crate::scene::labels::CLASSES)).
    pub class: String,
}

/// A clothed scan bound to a body as its proxy (see [`crate::place::scan`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScanBinding {
    /// The scan's mesh file (stored relative to the project file like the scene).
    pub path: PathBuf,
    /// Added to the scan's vertices to put it into the proxy's frame (metres).
    pub offset: Vec3,
    /// The proxy's pelvis in that frame when the scan was bound (metres): the scan keeps this
    /// point on the proxy's pelvis, so it stays on its proxy when the bodies are made of
    /// another body model (whose own frame puts the pelvis elsewhere) or of another shape.
    /// Absent (a binding written by hand): the pelvis of the proxy as it is posed now.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub anchor: Option<Vec3>,
    /// The proxy's global orientation (axis-angle) in that frame when the scan was bound: a
    /// proxy fitted to the scan has its own. Absent: the pose-library pose's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orient: Option<Vec3>,
}

/// A person placed in the project.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProjectBody {
    /// Unique within the project and stable across edits and undo.
    pub id: u64,
    /// The display name.
    pub name: String,
    /// The pose-library name or pose file the body's pose came from.
    pub pose: String,
    /// The placed parameters: `global_orient` and `transl` include the placement.
    pub params: BodyParams,
    /// The seed of its sampled feature map.
    pub map_seed: u64,
    /// Whether the editor leaves it where it is (no drag, no refinement).
    #[serde(default)]
    pub locked: bool,
    /// A clothed scan that replaces the body in exports, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scan: Option<ScanBinding>,
}

/// The project document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Project {
    /// The format version ([`PROJECT_VERSION`]).
    pub version: u32,
    /// The scene file (absolute after [`Project::load`]).
    pub scene: PathBuf,
    /// How the scene is imported.
    #[serde(default)]
    pub import: SceneImport,
    /// Part classes fixed by hand, at most one per part.
    #[serde(default)]
    pub labels: Vec<LabelFix>,
    /// The people, in display order.
    #[serde(default)]
    pub bodies: Vec<ProjectBody>,
    /// The SMPL-X model file the people are made of (none: the default body); absolute after
    /// [`Project::load`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub body_model: Option<PathBuf>,
    /// The id the next added body gets.
    pub next_id: u64,
}

impl Project {
    /// An empty project on a scene file, imported with the default options (its up axis and
    /// units detected).
    pub fn new(scene: impl Into<PathBuf>) -> Project {
        Project {
            version: PROJECT_VERSION,
            scene: scene.into(),
            import: SceneImport::default(),
            labels: Vec::new(),
            bodies: Vec::new(),
            body_model: None,
            next_id: 1,
        }
    }

    /// Adds an unlocked body without a scan at the end of the list and returns its new id.
    pub fn add_body(
        &mut self,
        name: impl Into<String>,
        pose: impl Into<String>,
        params: BodyParams,
        map_seed: u64,
    ) -> u64 {
        let id = self.take_id();
        self.bodies.push(ProjectBody {
            id,
            name: name.into(),
            pose: pose.into(),
            params,
            map_seed,
            locked: false,
            scan: None,
        });
        id
    }

    /// A fresh id: `next_id`, or above every id in use should `next_id` have been set too low.
    fn take_id(&mut self) -> u64 {
        let above_all = self.bodies.iter().map(|b| b.id + 1).max().unwrap_or(0);
        let id = self.next_id.max(above_all);
        self.next_id = id + 1;
        id
    }

    /// The body with this id.
    pub fn body(&self, id: u64) -> Option<&ProjectBody> {
        self.bodies.iter().find(|b| b.id == id)
    }

    /// The body with this id, to edit.
    pub fn body_mut(&mut self, id: u64) -> Option<&mut ProjectBody> {
        self.bodies.iter_mut().find(|b| b.id == id)
    }

    /// Removes the body with this id and returns it.
    pub fn remove_body(&mut self, id: u64) -> Option<ProjectBody> {
        let i = self.bodies.iter().position(|b| b.id == id)?;
        Some(self.bodies.remove(i))
    }

    /// Copies a body, moved by `offset` (world frame, metres), and returns the copy's new id. The
    /// copy keeps the pose, shape, feature-map seed and scan, is named "NAME copy", is unlocked
    /// (it is a new placement to refine) and goes right after the original in the list.
    pub fn duplicate_body(&mut self, id: u64, offset: Vec3) -> Option<u64> {
        let i = self.bodies.iter().position(|b| b.id == id)?;
        let mut copy = self.bodies[i].clone();
        copy.id = self.take_id();
        copy.name = format!("{} copy", copy.name);
        copy.params.transl += offset;
        copy.locked = false;
        let new_id = copy.id;
        self.bodies.insert(i + 1, copy);
        Some(new_id)
    }

    /// Fixes a part's class by hand, replacing an earlier fix of the same part. Fails for a
    /// class that is not one of [`CLASSES`](crate::scene::labels::CLASSES).
    pub fn set_label(
        &mut self,
        part: impl Into<String>,
        class: impl Into<String>,
    ) -> Result<(), ProjectError> {
        let (part, class) = (part.into(), class.into());
        if class_id(&class).is_none() {
            return Err(ProjectError::UnknownClass { class });
        }
        match self.labels.iter_mut().find(|l| l.part == part) {
            Some(fix) => fix.class = class,
            None => self.labels.push(LabelFix { part, class }),
        }
        Ok(())
    }

    /// Forgets the hand-fixed class of a part (the next import labels it by name again); whether
    /// there was one.
    pub fn clear_label(&mut self, part: &str) -> bool {
        let before = self.labels.len();
        self.labels.retain(|l| l.part != part);
        self.labels.len() != before
    }

    /// The options to import the scene with: the project's up axis and scale (each detected
    /// where the project leaves it out), the bundled label synonyms and the default triangle
    /// limit.
    pub fn import_options(&self) -> ImportOptions {
        ImportOptions { up: self.import.up, scale: self.import.scale, ..ImportOptions::default() }
    }

    /// Gives the scene's parts the classes fixed by hand (every part whose display name matches
    /// a fix). Returns a warning for each fix whose part the scene does not have; fails for a
    /// fix whose class is unknown (nothing is changed then).
    pub fn apply_labels(&self, scene: &mut Scene) -> Result<Vec<String>, ProjectError> {
        let mut fixes = Vec::with_capacity(self.labels.len());
        for fix in &self.labels {
            let id = class_id(&fix.class)
                .ok_or_else(|| ProjectError::UnknownClass { class: fix.class.clone() })?;
            fixes.push((fix, id));
        }
        let mut warnings = Vec::new();
        for (fix, id) in fixes {
            let parts: Vec<usize> =
                (0..scene.parts.len()).filter(|&i| scene.parts[i].name == fix.part).collect();
            if parts.is_empty() {
                warnings.push(format!(
                    "{} has no part \"{}\": its class fix ({}) was not applied",
                    scene.path.display(),
                    fix.part,
                    fix.class
                ));
            }
            for i in parts {
                // `i` is a part of the scene and `id` a class, so this cannot fail.
                scene
                    .set_part_label(i, id)
                    .map_err(|_| ProjectError::UnknownClass { class: fix.class.clone() })?;
            }
        }
        Ok(warnings)
    }
}
