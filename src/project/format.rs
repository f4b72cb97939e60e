//! The project file: JSON reading and writing ([`Project::load`], [`Project::save`]), the check
//! both make, paths stored relative to the project file's folder, and the compact layout of
//! number arrays.

use super::{PROJECT_VERSION, Project, ProjectError};
use crate::atomic;
use crate::body::{BodyParams, SMPLX_BODY_JOINTS};
use crate::scene::labels::class_id;
use glam::Vec3;
use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};

/// The largest file [`Project::load`] reads: projects are a few kilobytes, so anything bigger is
/// not a project.
const MAX_PROJECT_BYTES: u64 = 64 << 20;

impl Project {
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
    pub(super) fn to_json(&self, file: &Path, relative: bool) -> Result<Vec<u8>, ProjectError> {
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
        if let Some(scale) = self.import.scale
            && !(scale.is_finite() && scale > 0.0)
        {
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
pub(super) fn absolute(p: &Path) -> PathBuf {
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
