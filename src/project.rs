//! The editor's project document: a scene, how to import it, the part classes fixed by hand and
//! the people placed in it, saved as JSON; undo/redo of whole-document snapshots ([`History`]);
//! autosave with recovery after a crash ([`Autosave`], [`recovery`]).
//!
//! ## The file format (version 1)
//!
//! A project is one UTF-8 JSON object (`docs/project-format.md` has the full reference):
//!
//! ```json
//! {
//!   "version": 1,
//!   "scene": "scenes/demo_room.glb",
//!   "import": { "up": "y", "scale": 1.0 },
//!   "labels": [
//!     { "part": "stool_top", "class": "table" }
//!   ],
//!   "bodies": [
//!     {
//!       "id": 1,
//!       "name": "reader",
//!       "pose": "sit_upright",
//!       "params": {
//!         "betas": [0.5, -0.2],
//!         "global_orient": [0.0, 1.5708, 0.0],
//!         "transl": [1.2, 0.0, -0.4]
//!       },
//!       "map_seed": 7,
//!       "locked": false,
//!       "scan": { "path": "scans/reader.ply", "offset": [0.0, 0.0, 0.0] }
//!     }
//!   ],
//!   "next_id": 2
//! }
//! ```
//!
//! - `version` (required): the format version, [`PROJECT_VERSION`]. A file from a newer posa is
//!   refused with a message saying so.
//! - `scene` (required): the scene file. Written relative to the project file's folder (with `/`
//!   separators) whenever the two share a folder below the filesystem root, so that a project
//!   moved together with its scene still opens; otherwise absolute. Read relative to the project
//!   file's folder.
//! - `import` (optional, default `{"up": "y", "scale": 1.0}`): how the scene is read. `up` is
//!   `"y"` or `"z"` (the file's up axis), `scale` multiplies the file's coordinates into metres
//!   (0.01 for centimetres; finite and above zero).
//! - `labels` (optional, default `[]`): classes fixed by hand. `part` is a part's display name
//!   ([`crate::scene::Part::name`]; every part of that name gets the class), `class` one of the
//!   MPCAT40 names of [`crate::scene::labels::CLASSES`]. A part is fixed at most once.
//! - `bodies` (optional, default `[]`): the people, in list order.
//!   - `id`: unique within the project and below `next_id`; it never changes, so a selection
//!     survives undo.
//!   - `name`: the display name. `pose`: the pose-library name or pose file it came from.
//!   - `params`: [`crate::body::BodyParams`] (metres, radians, axis-angle), with the placement
//!     already in `global_orient` and `transl`; missing fields are zero. Every number is finite.
//!   - `map_seed`: the seed its POSA feature map was sampled with.
//!   - `locked` (optional, default `false`): the editor does not move or refine it.
//!   - `scan` (optional): a clothed scan bound to the body as a proxy: `path` (a mesh file,
//!     stored like `scene`) and `offset` (metres, in the proxy's frame, see
//!     [`crate::place::scan`]).
//! - `body_model` (optional, default none: the default body): an SMPL-X model file
//!   (`SMPLX_NEUTRAL.npz`, MALE or FEMALE; licensed, the user's own) that every body is made of,
//!   stored like `scene`. The shipped model runs on it through a vertex correspondence
//!   ([`crate::model::retarget`]).
//! - `next_id` (required): the id the next body gets.
//!
//! Unknown fields are refused everywhere except inside `params`, which follows
//! [`crate::body::BodyParams`]'s own rules.
//!
//! ## Saving, undo and autosave
//! [`Project::save`] writes atomically (temporary file, then rename: [`crate::atomic`]), so a
//! crash or a full disk leaves the previous file as it was. [`History`] keeps snapshots of the
//! whole document (a few kilobytes each). [`Autosave`] writes the document every so often while it
//! has unsaved changes, to [`autosave_path`]; [`recovery`] finds such a file after a crash.

use crate::atomic::{self, WriteError};
use crate::body::{BodyParams, SMPLX_BODY_JOINTS};
use crate::scene::labels::{CLASSES, class_id};
use crate::scene::{ImportOptions, Scene, UpAxis};
use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, VecDeque};
use std::path::{Component, Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

/// The project format version this build writes and the newest it reads.
pub const PROJECT_VERSION: u32 = 1;

/// The largest file [`Project::load`] reads: projects are a few kilobytes, so anything bigger is
/// not a project.
const MAX_PROJECT_BYTES: u64 = 64 << 20;

/// An error reading, checking or writing a project.
#[derive(Debug, thiserror::Error)]
pub enum ProjectError {
    /// A file or folder could not be read, created or removed.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What was being done ("read", "remove", "create the folder").
        action: &'static str,
        /// What went wrong.
        #[source]
        source: std::io::Error,
    },
    /// A file could not be written (nothing was replaced).
    #[error(transparent)]
    Write(#[from] WriteError),
    /// The file is not JSON, or not JSON of the project's shape (serde's message gives the line
    /// and column).
    #[error("{}: {source}{hint}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The line of the problem (1-based).
        line: usize,
        /// The column of the problem (1-based).
        column: usize,
        /// A hint added to serde's message (empty or starting with a separator).
        hint: &'static str,
        /// serde's error.
        #[source]
        source: serde_json::Error,
    },
    /// The file was written by a newer posa.
    #[error(
        "{}: this is a version {found} project, written by a newer posa; this posa reads \
         versions up to {supported}: update posa to open it",
        path.display()
    )]
    NewerVersion {
        /// The file.
        path: PathBuf,
        /// The version the file has.
        found: u64,
        /// The newest version this build reads ([`PROJECT_VERSION`]).
        supported: u32,
    },
    /// The document is well-formed JSON but its content is wrong (a non-finite number, a
    /// duplicate id, an unknown class, ...).
    #[error("{}: {problem}", path.display())]
    Invalid {
        /// The file being read or written.
        path: PathBuf,
        /// What is wrong, naming the entry and field.
        problem: String,
    },
    /// A class name that is not one of [`CLASSES`].
    #[error("\"{class}\" is not a class; the classes are: {}", CLASSES.join(", "))]
    UnknownClass {
        /// The name given.
        class: String,
    },
}

/// How the project's scene file is imported.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneImport {
    /// The file's up axis, `"y"` or `"z"` in JSON.
    #[serde(with = "up_axis")]
    pub up: UpAxis,
    /// Multiplies the file's coordinates into metres (0.01 for centimetres).
    pub scale: f32,
}

impl Default for SceneImport {
    fn default() -> Self {
        Self { up: UpAxis::Y, scale: 1.0 }
    }
}

/// (De)serialises [`UpAxis`] as `"y"` or `"z"`.
mod up_axis {
    use super::UpAxis;
    use serde::{Deserialize, Deserializer, Serializer, de::Error};

    pub fn serialize<S: Serializer>(up: &UpAxis, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(match up {
            UpAxis::Y => "y",
            UpAxis::Z => "z",
        })
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<UpAxis, D::Error> {
        let s = String::deserialize(d)?;
        match s.as_str() {
            "y" => Ok(UpAxis::Y),
            "z" => Ok(UpAxis::Z),
            _ => Err(D::Error::custom(format!("the up axis \"{s}\" is not \"y\" or \"z\""))),
        }
    }
}

/// A part's class fixed by hand.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelFix {
    /// The part's display name ([`crate::scene::Part::name`]).
    pub part: String,
    /// The MPCAT40 class name (one of [`CLASSES`]).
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
    /// An empty project on a scene file, imported with the default options (y-up, metres).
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
    /// class that is not one of [`CLASSES`].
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

    /// The options to import the scene with: the project's up axis and scale, the bundled label
    /// synonyms and the default triangle limit.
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

    /// Reads and checks a project file. The scene and scan paths come back absolute; an error
    /// names the file and the problem (with the line and column for malformed JSON).
    pub fn load(path: &Path) -> Result<Project, ProjectError> {
        let io = |source| ProjectError::Io { path: path.to_path_buf(), action: "read", source };
        let size = std::fs::metadata(path).map_err(io)?.len();
        if size > MAX_PROJECT_BYTES {
            return Err(ProjectError::Invalid {
                path: path.to_path_buf(),
                problem: format!(
                    "the file has {size} bytes; a project has a few kilobytes: is it a project?"
                ),
            });
        }
        let bytes = std::fs::read(path).map_err(io)?;
        let parse = |source: serde_json::Error| {
            let hint = if source.to_string().contains("null, expected f32") {
                " (JSON has no NaN or infinity: every number must be finite)"
            } else {
                ""
            };
            ProjectError::Parse {
                path: path.to_path_buf(),
                line: source.line(),
                column: source.column(),
                hint,
                source,
            }
        };
        // Syntax first, then the version (a newer file may have fields this build refuses),
        // then the shape.
        let value: serde_json::Value = serde_json::from_slice(&bytes).map_err(parse)?;
        if let Some(found) = value.get("version").and_then(serde_json::Value::as_u64)
            && found > u64::from(PROJECT_VERSION)
        {
            return Err(ProjectError::NewerVersion {
                path: path.to_path_buf(),
                found,
                supported: PROJECT_VERSION,
            });
        }
        let mut project: Project = serde_json::from_slice(&bytes).map_err(parse)?;
        let dir = folder_of(path);
        project.scene = resolve(&dir, &project.scene);
        if let Some(m) = &mut project.body_model {
            *m = resolve(&dir, m);
        }
        for b in &mut project.bodies {
            if let Some(scan) = &mut b.scan {
                scan.path = resolve(&dir, &scan.path);
            }
        }
        project
            .check()
            .map_err(|problem| ProjectError::Invalid { path: path.to_path_buf(), problem })?;
        Ok(project)
    }

    /// Checks the project and writes it to `path` atomically: on any failure the file that was
    /// there is left as it was. The scene and scan paths are written relative to `path`'s
    /// folder where they can be (see the module docs).
    pub fn save(&self, path: &Path) -> Result<(), ProjectError> {
        let bytes = self.to_json(path, true)?;
        atomic::write_atomic(path, &bytes)?;
        Ok(())
    }

    /// The document as written to `file` (checked first); paths relative to `file`'s folder
    /// where they can be if `relative`, else absolute.
    fn to_json(&self, file: &Path, relative: bool) -> Result<Vec<u8>, ProjectError> {
        let invalid = |problem| ProjectError::Invalid { path: file.to_path_buf(), problem };
        self.check().map_err(invalid)?;
        let dir = folder_of(file);
        let store = |p: &Path| if relative { stored_path(p, &dir) } else { absolute(p) };
        let mut doc = self.clone();
        doc.scene = store(&self.scene);
        if let Some(m) = &mut doc.body_model {
            *m = store(m);
        }
        for b in &mut doc.bodies {
            if let Some(scan) = &mut b.scan {
                scan.path = store(&scan.path);
            }
        }
        let text = serde_json::to_string_pretty(&doc)
            .map_err(|e| invalid(format!("cannot encode the project: {e}")))?;
        let mut text = inline_scalar_arrays(&text);
        text.push('\n');
        Ok(text.into_bytes())
    }

    /// Everything [`Project::load`] and [`Project::save`] refuse, as a message naming the entry
    /// and field.
    fn check(&self) -> Result<(), String> {
        if self.version == 0 || self.version > PROJECT_VERSION {
            return Err(format!(
                "version {} does not exist: versions start at 1 and this posa reads up to \
                 {PROJECT_VERSION}",
                self.version
            ));
        }
        if self.scene.as_os_str().is_empty() {
            return Err("the scene path is empty".into());
        }
        if self.body_model.as_ref().is_some_and(|m| m.as_os_str().is_empty()) {
            return Err(
                "the body_model path is empty (leave the field out for the default body)".into()
            );
        }
        let scale = self.import.scale;
        if !(scale.is_finite() && scale > 0.0) {
            return Err(format!("import.scale is {scale}: it must be a finite number above zero"));
        }
        let mut fixed: HashMap<&str, usize> = HashMap::new();
        for (i, fix) in self.labels.iter().enumerate() {
            if fix.part.is_empty() {
                return Err(format!("labels[{i}]: the part name is empty"));
            }
            if class_id(&fix.class).is_none() {
                return Err(format!(
                    "labels[{i}] (part \"{}\"): {}",
                    fix.part,
                    ProjectError::UnknownClass { class: fix.class.clone() }
                ));
            }
            if let Some(first) = fixed.insert(&fix.part, i) {
                return Err(format!(
                    "labels[{i}] fixes the part \"{}\" again (labels[{first}] already does)",
                    fix.part
                ));
            }
        }
        let mut ids: HashMap<u64, usize> = HashMap::new();
        for (i, b) in self.bodies.iter().enumerate() {
            let at = format!("bodies[{i}] (id {}, \"{}\")", b.id, b.name);
            if let Some(first) = ids.insert(b.id, i) {
                return Err(format!("{at}: the id {} is already bodies[{first}]'s", b.id));
            }
            if b.id >= self.next_id {
                return Err(format!(
                    "{at}: next_id is {}, it must be above every body id",
                    self.next_id
                ));
            }
            if let Some(field) = non_finite_param(&b.params) {
                return Err(format!("{at}: params.{field} is not finite"));
            }
            if let Err(e) = b.params.validate(usize::MAX, usize::MAX) {
                return Err(format!("{at}: {e}"));
            }
            if let Some(scan) = &b.scan {
                if scan.path.as_os_str().is_empty() {
                    return Err(format!("{at}: scan.path is empty"));
                }
                if !scan.offset.is_finite() {
                    return Err(format!("{at}: scan.offset {} is not finite", scan.offset));
                }
            }
        }
        Ok(())
    }
}

/// The first non-finite number of a body's parameters, as its JSON field path.
fn non_finite_param(p: &BodyParams) -> Option<String> {
    let list = |name: &str, v: &[f32]| {
        v.iter().position(|x| !x.is_finite()).map(|i| format!("{name}[{i}]"))
    };
    let vecs = |name: &str, v: &[Vec3]| {
        v.iter().position(|x| !x.is_finite()).map(|i| format!("{name}[{i}]"))
    };
    if let Some(f) = list("betas", &p.betas).or_else(|| list("expression", &p.expression)) {
        return Some(f);
    }
    for (name, v) in [("global_orient", p.global_orient), ("transl", p.transl)] {
        if !v.is_finite() {
            return Some(name.into());
        }
    }
    if let Some(j) = p.body_pose.iter().position(|r| !r.is_finite()) {
        return Some(format!("body_pose[{j}] (the rotation of {})", SMPLX_BODY_JOINTS[j + 1]));
    }
    for (name, v) in
        [("jaw_pose", p.jaw_pose), ("leye_pose", p.leye_pose), ("reye_pose", p.reye_pose)]
    {
        if !v.is_finite() {
            return Some(name.into());
        }
    }
    vecs("left_hand_pose", &p.left_hand_pose)
        .or_else(|| vecs("right_hand_pose", &p.right_hand_pose))
}

/// Puts arrays of plain numbers (and booleans and nulls) of serde's pretty output on one line,
/// so that a vector reads `[0.0, 1.0, 0.0]` instead of taking five lines.
fn inline_scalar_arrays(pretty: &str) -> String {
    let scalar = |s: &str| matches!(s, "null" | "true" | "false") || s.parse::<f64>().is_ok();
    let lines: Vec<&str> = pretty.lines().collect();
    let mut out = String::with_capacity(pretty.len());
    let mut i = 0;
    while i < lines.len() {
        // In serde's pretty output only an array's opening line ends with `[` (a string's
        // closing quote comes after any `[` inside it).
        if lines[i].ends_with('[') {
            let mut items = Vec::new();
            let mut j = i + 1;
            let mut closed = false;
            while let Some(line) = lines.get(j) {
                let t = line.trim();
                if t == "]" || t == "]," {
                    closed = true;
                    break;
                }
                let item = t.strip_suffix(',').unwrap_or(t);
                if !scalar(item) {
                    break;
                }
                items.push(item);
                j += 1;
            }
            if closed && !items.is_empty() {
                out.push_str(lines[i]);
                out.push_str(&items.join(", "));
                out.push_str(lines[j].trim());
                out.push('\n');
                i = j + 1;
                continue;
            }
        }
        out.push_str(lines[i]);
        out.push('\n');
        i += 1;
    }
    out.pop();
    out
}

/// The folder a file is in, absolute.
fn folder_of(file: &Path) -> PathBuf {
    let file = absolute(file);
    file.parent().map(Path::to_path_buf).unwrap_or(file)
}

/// `p` made absolute against the current folder, with `.` and `..` removed lexically.
fn absolute(p: &Path) -> PathBuf {
    normalize(&std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf()))
}

/// Removes `.` and resolves `..` lexically (symbolic links are not followed).
fn normalize(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() {
                    out.push(c);
                }
            }
            _ => out.push(c),
        }
    }
    out
}

/// A stored path read back: relative ones are relative to `dir`.
fn resolve(dir: &Path, stored: &Path) -> PathBuf {
    if stored.is_absolute() { normalize(stored) } else { normalize(&dir.join(stored)) }
}

/// How a path is stored in a project file in `dir`: relative with `/` separators when the two
/// share a folder below the root (and the same drive), else absolute.
fn stored_path(p: &Path, dir: &Path) -> PathBuf {
    let target = absolute(p);
    let base = absolute(dir);
    let t: Vec<Component> = target.components().collect();
    let b: Vec<Component> = base.components().collect();
    let common = t.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let shares_a_folder = t[..common].iter().any(|c| matches!(c, Component::Normal(_)));
    if !shares_a_folder || common == t.len() {
        return target;
    }
    let mut parts: Vec<String> = vec!["..".to_string(); b.len() - common];
    for c in &t[common..] {
        match c.as_os_str().to_str() {
            Some(s) => parts.push(s.to_string()),
            // Not UTF-8: JSON cannot hold it relative either way; keep it absolute.
            None => return target,
        }
    }
    PathBuf::from(parts.join("/"))
}

/// Undo and redo of whole-document snapshots.
///
/// Call [`History::record`] with the document as it is *before* each edit; [`History::undo`]
/// swaps the current document for the snapshot. A drag records with
/// [`History::record_coalesced`] on every step and becomes one undo step.
#[derive(Debug, Clone)]
pub struct History {
    limit: usize,
    undo: VecDeque<Entry>,
    redo: Vec<Entry>,
    /// The key and label of the newest undo entry while later edits may merge into it.
    coalescing: Option<(u64, String)>,
}

/// A snapshot and the label of the edit that came after it.
#[derive(Debug, Clone)]
struct Entry {
    label: String,
    snapshot: Project,
}

impl History {
    /// An empty history that keeps the newest `limit` undo steps (0 keeps none).
    pub fn new(limit: usize) -> History {
        History { limit, undo: VecDeque::new(), redo: Vec::new(), coalescing: None }
    }

    /// Records the document before an edit named `label` ("Move body", "Set class"); clears the
    /// redo steps and drops the oldest undo step beyond the limit.
    pub fn record(&mut self, before: &Project, label: &str) {
        self.coalescing = None;
        self.push(before, label);
    }

    /// Like [`History::record`], except that nothing is recorded when the newest undo step was
    /// recorded here with the same `key` and `label` and nothing came between (no other
    /// record, undo, redo or [`History::break_coalescing`]): the steps of one drag undo together.
    pub fn record_coalesced(&mut self, before: &Project, label: &str, key: u64) {
        if let Some((k, l)) = &self.coalescing
            && *k == key
            && l == label
            && !self.undo.is_empty()
        {
            return;
        }
        self.push(before, label);
        self.coalescing = Some((key, label.to_string()));
    }

    /// Ends a coalesced edit (the drag was released): the next coalesced record is a new step.
    pub fn break_coalescing(&mut self) {
        self.coalescing = None;
    }

    fn push(&mut self, before: &Project, label: &str) {
        self.redo.clear();
        self.undo.push_back(Entry { label: label.to_string(), snapshot: before.clone() });
        while self.undo.len() > self.limit {
            self.undo.pop_front();
        }
    }

    /// Puts back the document from before the newest edit and returns that edit's label.
    pub fn undo(&mut self, current: &mut Project) -> Option<String> {
        let entry = self.undo.pop_back()?;
        self.coalescing = None;
        let redo = std::mem::replace(current, entry.snapshot);
        self.redo.push(Entry { label: entry.label.clone(), snapshot: redo });
        Some(entry.label)
    }

    /// Applies again the newest undone edit and returns its label.
    pub fn redo(&mut self, current: &mut Project) -> Option<String> {
        let entry = self.redo.pop()?;
        self.coalescing = None;
        let undo = std::mem::replace(current, entry.snapshot);
        self.undo.push_back(Entry { label: entry.label.clone(), snapshot: undo });
        Some(entry.label)
    }

    /// Whether there is an edit to undo.
    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    /// Whether there is an undone edit to redo.
    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    /// The label of the edit [`History::undo`] would undo ("Undo Move body").
    pub fn undo_label(&self) -> Option<&str> {
        self.undo.back().map(|e| e.label.as_str())
    }

    /// The label of the edit [`History::redo`] would redo.
    pub fn redo_label(&self) -> Option<&str> {
        self.redo.last().map(|e| e.label.as_str())
    }

    /// Forgets every step (a project was opened or created).
    pub fn clear(&mut self) {
        self.undo.clear();
        self.redo.clear();
        self.coalescing = None;
    }
}

/// The folder for files of unsaved projects: `$POSA_STATE_DIR` if set, else
/// `$XDG_STATE_HOME/posa`, else `~/.local/state/posa`, else `posa` in the temporary folder.
pub fn state_dir() -> PathBuf {
    let set = |name: &str| std::env::var_os(name).filter(|v| !v.is_empty()).map(PathBuf::from);
    if let Some(dir) = set("POSA_STATE_DIR") {
        return dir;
    }
    // The XDG base-directory specification ignores relative paths.
    if let Some(dir) = set("XDG_STATE_HOME").filter(|d| d.is_absolute()) {
        return dir.join("posa");
    }
    match set("HOME") {
        Some(home) => home.join(".local").join("state").join("posa"),
        None => std::env::temp_dir().join("posa"),
    }
}

/// Where a project's autosave goes: beside the project file as `NAME.autosave.json` (`NAME` the
/// file name without its last extension), or for a project never saved, in [`state_dir`] as
/// `autosave-HASH.json`, `HASH` a stable hash of the scene's absolute path.
pub fn autosave_path(project_path: Option<&Path>, scene: &Path) -> PathBuf {
    match project_path {
        Some(p) => {
            let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            p.with_file_name(format!("{stem}.autosave.json"))
        }
        None => {
            // FNV-1a: the same scene maps to the same file in every build and run.
            let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
            for &byte in absolute(scene).as_os_str().as_encoded_bytes() {
                hash = (hash ^ u64::from(byte)).wrapping_mul(0x0100_0000_01b3);
            }
            state_dir().join(format!("autosave-{hash:016x}.json"))
        }
    }
}

/// Writes a project's autosave every `interval` while it has unsaved changes.
#[derive(Debug, Clone)]
pub struct Autosave {
    /// The least time between two autosaves, and from the first unsaved change to the first.
    pub interval: Duration,
    path: PathBuf,
    /// Since when the clock runs: the first dirty check after a clean one, or the last write.
    since: Option<Instant>,
    /// What the file holds now, if this writer wrote it.
    written: Option<Vec<u8>>,
}

impl Autosave {
    /// An autosave writing to `path` (usually [`autosave_path`]'s).
    pub fn new(path: PathBuf, interval: Duration) -> Autosave {
        Autosave { interval, path, since: None, written: None }
    }

    /// The file it writes.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes to another file from now on (the project was saved under a new name); the old
    /// file is left alone.
    pub fn set_path(&mut self, path: PathBuf) {
        self.path = path;
        self.written = None;
    }

    /// Writes the project (atomically, with absolute paths, creating the folder) if it is
    /// `dirty` (differs from its saved file), `interval` has passed since the document became
    /// dirty or since the last autosave, and it differs from what the file already holds.
    /// Returns whether it wrote. Call it often (every frame is fine): it costs nothing until
    /// the interval has passed.
    pub fn maybe_save(
        &mut self,
        project: &Project,
        now: Instant,
        dirty: bool,
    ) -> Result<bool, ProjectError> {
        if !dirty {
            self.since = None;
            return Ok(false);
        }
        let since = *self.since.get_or_insert(now);
        if now.saturating_duration_since(since) < self.interval {
            return Ok(false);
        }
        let bytes = project.to_json(&self.path, false)?;
        if self.written.as_ref() == Some(&bytes) {
            return Ok(false);
        }
        if let Some(dir) = self.path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| ProjectError::Io {
                path: dir.to_path_buf(),
                action: "create the folder",
                source,
            })?;
        }
        atomic::write_atomic(&self.path, &bytes)?;
        self.since = Some(now);
        self.written = Some(bytes);
        Ok(true)
    }

    /// Removes the autosave file (after a clean save, or when the user declined the recovery);
    /// a file that is not there is fine.
    pub fn discard(&mut self) -> Result<(), ProjectError> {
        self.written = None;
        remove_if_there(&self.path)
    }
}

fn remove_if_there(path: &Path) -> Result<(), ProjectError> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(ProjectError::Io { path: path.to_path_buf(), action: "remove", source: e })
        }
        _ => Ok(()),
    }
}

/// An autosave found at start-up that holds unsaved work.
#[derive(Debug, Clone)]
pub struct Recovery {
    /// The autosave file.
    pub path: PathBuf,
    /// The document it holds.
    pub project: Project,
    /// When it was written.
    pub modified: SystemTime,
}

impl Recovery {
    /// Removes the autosave file (the user declined the recovery).
    pub fn discard(&self) -> Result<(), ProjectError> {
        remove_if_there(&self.path)
    }
}

/// The autosave of a project (see [`autosave_path`]) if it holds unsaved work: it exists, it is
/// newer than the project file (or there is no project file) and it reads as a valid project.
pub fn recovery(project_path: Option<&Path>, scene: &Path) -> Option<Recovery> {
    let path = autosave_path(project_path, scene);
    let modified = std::fs::metadata(&path).and_then(|m| m.modified()).ok()?;
    if let Some(saved) = project_path.and_then(|p| std::fs::metadata(p).ok()) {
        match saved.modified() {
            Ok(t) if modified > t => {}
            _ => return None,
        }
    }
    let project = Project::load(&path).ok()?;
    Some(Recovery { path, project, modified })
}
