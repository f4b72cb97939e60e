//! Wavefront OBJ (+MTL) through tobj: each object or group becomes a part named by it and by its
//! material; a missing MTL is a warning, not an error.

use super::{ImportOptions, RawPart, SceneError};
use glam::Vec3;
use std::path::Path;

pub(crate) fn read(
    path: &Path,
    options: &ImportOptions,
) -> Result<(Vec<RawPart>, Vec<String>), SceneError> {
    let faces = count_faces(path).map_err(|e| SceneError::Parse {
        path: path.into(),
        problem: format!("cannot read: {e}"),
    })?;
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
    let mut parts = Vec::new();
    for m in models {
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
        let mut base_color = [0.7, 0.7, 0.7, 1.0];
        if let Some(mat) = mesh.material_id.and_then(|i| materials.get(i)) {
            names.push(mat.name.clone());
            if let Some(d) = mat.diffuse {
                base_color = [d[0], d[1], d[2], mat.dissolve.unwrap_or(1.0)];
            }
        }
        names.retain(|n| !n.trim().is_empty() && n != "unnamed_object");
        parts.push(RawPart { names, groups: Vec::new(), base_color, vertices, triangles });
    }
    Ok((parts, warnings))
}

/// Counts the face lines (`f ...`) of an OBJ in one streaming pass (about 1 GB/s), so that a
/// huge file is refused before tobj parses it into memory; every face is at least a triangle.
fn count_faces(path: &Path) -> std::io::Result<usize> {
    use std::io::Read;
    let mut file = std::fs::File::open(path)?;
    let mut buf = vec![0u8; 1 << 20];
    let mut count = 0;
    // the two bytes before the chunk's start; a line start counts as after a newline
    let (mut prev2, mut prev1) = (b'\n', b'\n');
    loop {
        let n = file.read(&mut buf)?;
        if n == 0 {
            break;
        }
        for &b in &buf[..n] {
            if prev2 == b'\n' && prev1 == b'f' && (b == b' ' || b == b'\t') {
                count += 1;
            }
            prev2 = prev1;
            prev1 = b;
        }
    }
    Ok(count)
}
