//! Entry points shared by the fuzz targets (`fuzz/`) and the regression tests that replay the
//! inputs they found (`tests/regression.rs`): each takes raw bytes and must return, never panic.

use std::io::Write;

fn with_file(data: &[u8], ext: &str, f: impl FnOnce(&std::path::Path)) {
    let dir = std::env::temp_dir().join(format!("posa-fuzz-{}", std::process::id()));
    let path = dir.join(format!("input.{ext}"));
    let written = std::fs::create_dir_all(&dir)
        .and_then(|_| std::fs::File::create(&path))
        .and_then(|mut file| file.write_all(data));
    if written.is_ok() {
        f(&path);
    }
}

/// Imports bytes as a scene file with extension `ext` (`obj`, `glb`, `gltf`, `ply`).
pub fn import_bytes(data: &[u8], ext: &str) {
    with_file(data, ext, |p| {
        let options = crate::scene::ImportOptions { max_triangles: 100_000, ..Default::default() };
        let _ = crate::scene::Scene::import(p, &options);
    });
}

/// Loads bytes as a SMPL-X `.npz` and, if that works, poses it.
pub fn load_smplx_bytes(data: &[u8]) {
    with_file(data, "npz", |p| {
        if let Ok(b) = crate::body::SmplxBody::load(p) {
            use crate::body::Body;
            let _ = b.pose(&crate::body::BodyParams::default());
        }
    });
}

/// Parses bytes as a pose file and, if that works, poses the default body with it.
pub fn pose_bytes(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(p) = crate::pose::Pose::from_json(std::path::Path::new("fuzz.json"), text) {
        use crate::body::Body;
        if let Ok(b) = crate::body::DefaultBody::bundled() {
            let _ = b.pose(&p.to_params());
        }
    }
}

/// A valid GLB with one to three of the numbers in its JSON chunk replaced, as `choices`
/// picks them: the kind of damage (an accessor index, a component type, a count off by a
/// little or a lot) that random bytes rarely produce, since they seldom get past the JSON
/// parser. The binary chunk is kept and the header's lengths are made right again. `None`
/// when `glb` is no GLB with a JSON chunk.
pub fn mutate_glb(glb: &[u8], choices: &[u8]) -> Option<Vec<u8>> {
    let u32_at = |i: usize| Some(u32::from_le_bytes(glb.get(i..i + 4)?.try_into().ok()?));
    if glb.get(..4)? != b"glTF" || u32_at(16)? != 0x4E4F_534A {
        return None;
    }
    let json_len = u32_at(12)? as usize;
    let json = std::str::from_utf8(glb.get(20..20 + json_len)?).ok()?;
    let rest = glb.get(20 + json_len..)?;
    // the numbers of the JSON text: runs of digits (with a sign), as byte ranges
    let mut numbers = Vec::new();
    let bytes = json.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i].is_ascii_digit() {
            let start = if i > 0 && bytes[i - 1] == b'-' { i - 1 } else { i };
            while i < bytes.len() && (bytes[i].is_ascii_digit() || bytes[i] == b'.') {
                i += 1;
            }
            numbers.push(start..i);
        } else {
            i += 1;
        }
    }
    if numbers.is_empty() {
        return None;
    }
    const VALUES: [&str; 12] =
        ["0", "1", "2", "3", "-1", "5121", "5123", "5126", "4294967295", "65536", "210", "1e9"];
    let mut picks = choices.chunks(3).take(1 + usize::from(*choices.first()?) % 3);
    let mut edits: Vec<(std::ops::Range<usize>, String)> = Vec::new();
    for c in picks.by_ref() {
        let which = usize::from(c[0]) | usize::from(*c.get(1).unwrap_or(&0)) << 8;
        let range = numbers[which % numbers.len()].clone();
        let old: f64 = json[range.clone()].parse().unwrap_or(0.0);
        let value = match c.get(2).copied().unwrap_or(0) % 16 {
            k @ 0..12 => VALUES[k as usize].to_string(),
            12 => format!("{}", old + 1.0),
            13 => format!("{}", old - 1.0),
            14 => format!("{}", old * 2.0),
            _ => format!("{}", (old / 2.0).floor()),
        };
        if edits.iter().all(|(r, _)| r.end <= range.start || range.end <= r.start) {
            edits.push((range, value));
        }
    }
    edits.sort_by_key(|(r, _)| std::cmp::Reverse(r.start));
    let mut text = json.to_string();
    for (r, v) in edits {
        text.replace_range(r, &v);
    }
    while !text.len().is_multiple_of(4) {
        text.push(' ');
    }
    let mut out = Vec::with_capacity(20 + text.len() + rest.len());
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&((20 + text.len() + rest.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x4E4F_534Au32.to_le_bytes());
    out.extend_from_slice(text.as_bytes());
    out.extend_from_slice(rest);
    Some(out)
}
