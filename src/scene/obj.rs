//! Wavefront OBJ (+MTL) through tobj: each object or group becomes a part named by it, by the
//! object it lies in (a `g` after an `o`) and by its material (the `usemtl` name, whether or not
//! the MTL file loaded); a missing MTL is a warning, not an error.
//!
//! A material's `map_Kd` (any case of the keyword) is its base colour texture: the file name
//! after any options (`-s 1 1 1`, `-clamp on`, ...), spaces kept, backslashes read as `/`, found
//! beside the MTL file or the OBJ, in the name's case or another. Texture coordinates are the
//! `vt` lines with `v` flipped into glTF's convention (OBJ's `v` runs up the image). A texture
//! that cannot be read is a warning naming the file.

use super::{ImportOptions, RawPart, SceneError};
use crate::texture::{MAX_SIZE, Texture, Wrap};
use glam::{Vec2, Vec3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub(crate) fn read(
    path: &Path,
    options: &ImportOptions,
) -> Result<(Vec<RawPart>, Vec<String>), SceneError> {
    let scan = scan(path).map_err(|e| SceneError::Parse {
        path: path.into(),
        problem: format!("cannot read: {e}"),
    })?;
    let faces = scan.faces;
    if faces > options.max_triangles {
        return Err(SceneError::Content {
            path: path.into(),
            problem: format!(
                "{faces} faces, more than the limit of {} triangles; refusing to load (raise the \
                 limit if this machine has the memory)",
                options.max_triangles
            ),
        });
    }
    let opts = tobj::LoadOptions { triangulate: true, single_index: true, ..Default::default() };
    let (models, materials) = tobj::load_obj(path, &opts).map_err(|e| SceneError::Parse {
        path: path.into(),
        problem: format!("not a readable OBJ: {e}"),
    })?;
    let mut warnings = Vec::new();
    let materials = match materials {
        Ok(m) => m,
        Err(e) => {
            warnings.push(format!(
                "materials not loaded ({e}); parts keep their names, colours are grey"
            ));
            Vec::new()
        }
    };
    // the names of each model, from the lines tobj read them from (tobj keeps only the last
    // `o` or `g` name, and a material's name only when its MTL loaded); where the replay does
    // not give as many models as tobj did, tobj's names alone
    let known: std::collections::HashSet<&str> =
        materials.iter().map(|m| m.name.as_str()).collect();
    let replayed = scan.model_names(&known);
    let replayed = (replayed.len() == models.len()).then_some(replayed);
    let dirs = texture_dirs(path, &scan.libraries);
    let mut textures = Textures::default();
    let mut parts = Vec::new();
    for (k, m) in models.into_iter().enumerate() {
        let mesh = &m.mesh;
        if !mesh.positions.len().is_multiple_of(3) || !mesh.indices.len().is_multiple_of(3) {
            return Err(SceneError::Parse {
                path: path.into(),
                problem: format!("object `{}` has a ragged position or index list", m.name),
            });
        }
        let vertices: Vec<Vec3> =
            mesh.positions.chunks_exact(3).map(|p| Vec3::new(p[0], p[1], p[2])).collect();
        let triangles = mesh.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
        let mut names = vec![m.name.clone()];
        let mut mats = Vec::new();
        let mut base_color = [0.7, 0.7, 0.7, 1.0];
        let mut texture = None;
        let material = mesh.material_id.and_then(|i| materials.get(i));
        if let Some(mat) = material {
            mats.push(mat.name.clone());
            if let Some(d) = mat.diffuse {
                base_color = [d[0], d[1], d[2], mat.dissolve.unwrap_or(1.0)];
            }
            if let Some(map) = diffuse_map(mat) {
                texture = textures.get(&map, &dirs, &mut warnings);
                // a `map_Kd` without `Kd`: the texture alone gives the colour
                if texture.is_some() && mat.diffuse.is_none() {
                    base_color = [1.0, 1.0, 1.0, mat.dissolve.unwrap_or(1.0)];
                }
            }
        }
        // OBJ's v runs up the image, glTF's down
        let uvs: Vec<Vec2> = if mesh.texcoords.len() == 2 * vertices.len() {
            mesh.texcoords.chunks_exact(2).map(|t| Vec2::new(t[0], 1.0 - t[1])).collect()
        } else {
            Vec::new()
        };
        if let Some(r) = replayed.as_ref().map(|r| &r[k]) {
            names.extend(r.own.iter().filter(|n| **n != m.name).cloned());
            mats.extend(
                r.materials.iter().filter(|n| material.is_none_or(|mat| mat.name != **n)).cloned(),
            );
        }
        let keep = |n: &String| !n.trim().is_empty() && n != "unnamed_object";
        names.retain(keep);
        mats.retain(keep);
        let material_names = mats.len();
        names.extend(mats);
        parts.push(RawPart {
            names,
            material_names,
            groups: Vec::new(),
            base_color,
            vertices,
            triangles,
            uvs,
            texture,
        });
    }
    Ok((parts, warnings))
}

/// A material's `map_Kd` line, parsed: the file name and whether `-clamp on` was given.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct DiffuseMap {
    file: String,
    clamp: bool,
}

/// The material's `map_Kd` (tobj keeps the exact keyword; other cases land among its unknown
/// parameters), options parsed off.
fn diffuse_map(mat: &tobj::Material) -> Option<DiffuseMap> {
    let line = mat.diffuse_texture.clone().or_else(|| {
        mat.unknown_param
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case("map_kd"))
            .map(|(_, v)| v.clone())
    })?;
    parse_map(&line)
}

/// Splits `-option args... file name` (the MTL texture options, each with its argument count)
/// into the file name, spaces inside it kept, and whether `-clamp on` was among them.
fn parse_map(line: &str) -> Option<DiffuseMap> {
    let mut rest = line.trim();
    let mut clamp = false;
    // the next whitespace-separated word of `rest`, and what follows it
    let word = |s: &str| -> (String, usize) {
        let end = s.find(char::is_whitespace).unwrap_or(s.len());
        (s[..end].to_string(), end)
    };
    while rest.starts_with('-') {
        let (option, end) = word(rest);
        // how many arguments an option takes: fixed, or up to three numbers
        let (fixed, numbers) = match option.to_ascii_lowercase().as_str() {
            "-blendu" | "-blendv" | "-cc" | "-clamp" | "-imfchan" | "-texres" | "-type"
            | "-boost" | "-bm" => (1, 0),
            "-mm" => (2, 0),
            "-o" | "-s" | "-t" => (0, 3),
            _ => break, // a file name that starts with '-'
        };
        rest = rest[end..].trim_start();
        for _ in 0..fixed {
            let (arg, end) = word(rest);
            if option.eq_ignore_ascii_case("-clamp") {
                clamp = arg.eq_ignore_ascii_case("on");
            }
            rest = rest[end..].trim_start();
        }
        for _ in 0..numbers {
            let (arg, end) = word(rest);
            if arg.parse::<f32>().is_err() {
                break;
            }
            rest = rest[end..].trim_start();
        }
    }
    let file = rest.trim().trim_matches('"').replace('\\', "/");
    (!file.is_empty()).then_some(DiffuseMap { file, clamp })
}

/// The folders a texture's relative name is looked up in: each MTL file's, then the OBJ's.
fn texture_dirs(obj: &Path, libraries: &[String]) -> Vec<PathBuf> {
    let base = obj.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut dirs: Vec<PathBuf> = libraries
        .iter()
        .filter_map(|l| base.join(l.replace('\\', "/")).parent().map(Path::to_path_buf))
        .collect();
    dirs.push(base);
    dirs.dedup();
    dirs
}

/// `name` in `dir`: as written, else a file of the same name in another case (an export made
/// on a case-insensitive file system), else its bare file name there.
fn find_file(dir: &Path, name: &str) -> Option<PathBuf> {
    let exact = dir.join(name);
    if exact.is_file() {
        return Some(exact);
    }
    let path = Path::new(name);
    let (folder, file) = (dir.join(path.parent().unwrap_or(Path::new(""))), path.file_name()?);
    let same_case = |d: &Path| {
        std::fs::read_dir(d).ok()?.flatten().map(|e| e.path()).find(|p| {
            p.is_file()
                && p.file_name().is_some_and(|n| {
                    n.to_string_lossy().eq_ignore_ascii_case(&file.to_string_lossy())
                })
        })
    };
    same_case(&folder).or_else(|| same_case(dir))
}

/// Textures read so far, by map: each file is decoded once however many materials use it.
#[derive(Default)]
struct Textures {
    read: HashMap<DiffuseMap, Option<Arc<Texture>>>,
}

impl Textures {
    /// The texture of `map`, read and decoded on first use; a file that is missing or does not
    /// decode is a warning (once) and `None`.
    fn get(
        &mut self,
        map: &DiffuseMap,
        dirs: &[PathBuf],
        warnings: &mut Vec<String>,
    ) -> Option<Arc<Texture>> {
        if let Some(t) = self.read.get(map) {
            return t.clone();
        }
        let found = dirs.iter().find_map(|d| find_file(d, &map.file));
        let texture = match found {
            None => {
                let looked: Vec<String> = dirs.iter().map(|d| d.display().to_string()).collect();
                warnings.push(format!(
                    "texture `{}` not found (looked in {}); its parts are drawn in their base colour",
                    map.file,
                    looked.join(", ")
                ));
                None
            }
            Some(file) => match Texture::read(&file, MAX_SIZE) {
                Ok(mut t) => {
                    if map.clamp {
                        t.wrap = [Wrap::ClampToEdge; 2];
                    }
                    Some(Arc::new(t))
                }
                Err(e) => {
                    warnings.push(format!(
                        "texture not loaded ({e}); its parts are drawn in their base colour"
                    ));
                    None
                }
            },
        };
        self.read.insert(map.clone(), texture.clone());
        texture
    }
}

/// What one streaming pass over an OBJ finds before tobj parses it: the face lines (`f ...`,
/// every face at least a triangle), so that a huge file is refused before it is parsed into
/// memory, and the lines that name models.
struct Scan {
    faces: usize,
    events: Vec<Event>,
    /// The `mtllib` file names, as written.
    libraries: Vec<String>,
}

/// An OBJ line that bears on how tobj splits the file into models and names them.
enum Event {
    /// `o name` (`object: true`) or `g name`.
    Name { object: bool, name: String },
    /// `usemtl name`.
    UseMaterial(String),
    /// `mtllib ...`: the materials named after it can be known.
    Library,
    /// One or more face lines (`f`, `l`) in a row.
    Faces,
}

/// The names of one model of a replayed file.
#[derive(Debug, Default)]
struct ModelNames {
    /// The last `o`/`g` name (tobj's name), then the object's if a group's came after it.
    own: Vec<String>,
    /// The materials its faces were drawn with.
    materials: Vec<String>,
}

impl Scan {
    /// Replays tobj's splitting of the file into models (a new one at `o` or `g`, or at a
    /// `usemtl` of another known material, after faces; and one at the end) with the names of
    /// each; `known` holds the materials the MTL files gave.
    fn model_names(&self, known: &std::collections::HashSet<&str>) -> Vec<ModelNames> {
        let mut out = Vec::new();
        let (mut current, mut object, mut group) = (None::<String>, None::<String>, None::<String>);
        let mut material: Option<String> = None;
        let mut key: Option<String> = None; // the material tobj knows, which splits models
        let mut libraries = false;
        let mut faces = false;
        let mut used: Vec<String> = Vec::new();
        let emit = |current: &Option<String>,
                    object: &Option<String>,
                    group: &Option<String>,
                    used: &mut Vec<String>,
                    out: &mut Vec<ModelNames>| {
            let mut own: Vec<String> = Vec::new();
            for n in [current, group, object].into_iter().flatten() {
                if !own.contains(n) {
                    own.push(n.clone());
                }
            }
            out.push(ModelNames { own, materials: std::mem::take(used) });
        };
        for e in &self.events {
            match e {
                Event::Name { object: is_object, name } => {
                    if faces {
                        emit(&current, &object, &group, &mut used, &mut out);
                        faces = false;
                    }
                    if *is_object {
                        object = Some(name.clone());
                        group = None;
                    } else {
                        group = Some(name.clone());
                    }
                    current = Some(name.clone());
                }
                Event::UseMaterial(name) => {
                    let new_key =
                        (libraries && known.contains(name.as_str())).then(|| name.clone());
                    if new_key != key && faces {
                        emit(&current, &object, &group, &mut used, &mut out);
                        faces = false;
                    }
                    key = new_key;
                    material = Some(name.clone());
                }
                Event::Library => libraries = true,
                Event::Faces => {
                    faces = true;
                    if let Some(m) = &material
                        && !used.contains(m)
                    {
                        used.push(m.clone());
                    }
                }
            }
        }
        emit(&current, &object, &group, &mut used, &mut out);
        out
    }
}

/// Scans an OBJ line by line in one streaming pass (the face count at about 1 GB/s).
fn scan(path: &Path) -> std::io::Result<Scan> {
    use std::io::Read;
    let mut file = std::fs::File::open(path)?;
    let mut buf = vec![0u8; 1 << 20];
    let mut scan = Scan { faces: 0, events: Vec::new(), libraries: Vec::new() };
    let mut line: Vec<u8> = Vec::new(); // a line cut by the end of a chunk
    loop {
        let n = file.read(&mut buf)?;
        if n == 0 {
            break;
        }
        let mut rest = &buf[..n];
        while let Some(end) = rest.iter().position(|&b| b == b'\n') {
            if line.is_empty() {
                scan.line(&rest[..end]);
            } else {
                line.extend_from_slice(&rest[..end]);
                scan.line(&std::mem::take(&mut line));
            }
            rest = &rest[end + 1..];
        }
        line.extend_from_slice(rest);
    }
    if !line.is_empty() {
        scan.line(&line);
    }
    Ok(scan)
}

impl Scan {
    /// Reads one line (without its newline), as tobj would: its first whitespace-separated word
    /// says what it is.
    fn line(&mut self, line: &[u8]) {
        if line.len() > 1 && line[0] == b'f' && (line[1] == b' ' || line[1] == b'\t') {
            self.faces += 1;
        }
        let start = line.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(line.len());
        let word_end = line[start..]
            .iter()
            .position(|b| b.is_ascii_whitespace())
            .map_or(line.len(), |e| start + e);
        let text = |line: &[u8]| String::from_utf8_lossy(line).trim().to_string();
        match &line[start..word_end] {
            // one event for a run of face lines
            b"f" | b"l" if matches!(self.events.last(), Some(Event::Faces)) => {}
            b"f" | b"l" => self.events.push(Event::Faces),
            // tobj's name: the line after its first character, trimmed
            w @ (b"o" | b"g") => {
                let mut name = text(&line[1..]);
                if name.is_empty() {
                    name = "unnamed_object".into();
                }
                self.events.push(Event::Name { object: w == b"o", name });
            }
            b"usemtl" => {
                let after =
                    line.iter().position(|&b| b == b' ').map_or(&[][..], |i| &line[i + 1..]);
                let name = text(after);
                if !name.is_empty() {
                    self.events.push(Event::UseMaterial(name));
                }
            }
            b"mtllib" => {
                self.events.push(Event::Library);
                // tobj's reading: the rest of the line after the first space
                let after =
                    line.iter().position(|&b| b == b' ').map_or(&[][..], |i| &line[i + 1..]);
                let name = text(after);
                if !name.is_empty() {
                    self.libraries.push(name);
                }
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_options_are_parsed_off_and_spaces_kept() {
        let map = |s: &str| parse_map(s).map(|m| (m.file, m.clamp));
        assert_eq!(map("wood.png"), Some(("wood.png".into(), false)));
        assert_eq!(map("-s 1 1 1 -o 0.5 0.5 my wood.png"), Some(("my wood.png".into(), false)));
        assert_eq!(map("-clamp on -bm 0.3 tex\\oak.JPG"), Some(("tex/oak.JPG".into(), true)));
        assert_eq!(map("-s 2 wood.png"), Some(("wood.png".into(), false)));
        assert_eq!(map("-mm 0 1 -blendu off -weird.png"), Some(("-weird.png".into(), false)));
        assert_eq!(map("-s 1 1"), None);
    }
}
