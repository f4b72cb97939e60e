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
//! - `import` (optional, default `{}`): how the scene is read. `up` is `"y"` or `"z"` (the
//!   file's up axis), `scale` multiplies the file's coordinates into metres (0.01 for
//!   centimetres; finite and above zero). Each left out (or `null`) is detected from the scene's
//!   geometry at every import ([`crate::scene::detect`]); files that give them keep them.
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

mod autosave;
mod document;
mod format;
mod history;

pub use autosave::{Autosave, Recovery, autosave_path, recovery, state_dir};
pub use document::{LabelFix, Project, ProjectBody, ScanBinding, SceneImport};
pub use history::History;

use crate::atomic::WriteError;
use crate::scene::labels::CLASSES;
use std::path::PathBuf;

/// The project format version this build writes and the newest it reads.
pub const PROJECT_VERSION: u32 = 1;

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
