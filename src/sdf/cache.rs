//! The SDF's disk cache: a compressed `.npz` beside the scene (`room.glb` -> `room.glb.sdf.npz`),
//! or in the user's cache folder when the scene's folder is read-only, keyed by a hash of the
//! mesh, its floor parts and the settings. A second load of the same scene is a file read. The
//! label grid is not stored: it is derived from the stored part grid and the scene's current
//! labels, so relabelling a part (other than to or from floor) still hits the cache.

use crate::bvh::TriangleBvh;
use crate::npz::Npz;
use crate::scene::Scene;
use crate::sdf::{Sdf, SdfError, SdfSettings};
use glam::{UVec3, Vec3};
use ndarray::{Array1, Array3};
use std::path::{Path, PathBuf};

/// The cache format's version; bump it when the field's meaning changes.
const VERSION: u64 = 3;

/// Where a field came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CacheOutcome {
    /// Read from this cache file.
    Hit(PathBuf),
    /// Built, and saved to this file.
    Built(PathBuf),
    /// Built; saving failed (the reason), the field is still good.
    BuiltUnsaved(String),
}

/// FNV-1a, 64 bits: stable across Rust versions and platforms (std's hasher is not promised to
/// be), and fast enough for a key (tens of ms for a million triangles).
struct Fnv(u64);

impl Fnv {
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x100000001b3);
        }
    }
}

/// The key of a scene's field with these settings.
pub fn cache_key(scene: &Scene, settings: &SdfSettings) -> u64 {
    let mut h = Fnv(0xcbf29ce484222325);
    h.bytes(&VERSION.to_le_bytes());
    h.bytes(bytemuck::cast_slice(&scene.vertices));
    h.bytes(bytemuck::cast_slice(&scene.triangles));
    h.bytes(bytemuck::cast_slice(&scene.triangle_part));
    h.bytes(bytemuck::cast_slice(&crate::sdf::ground_parts(scene)));
    for v in [settings.voxel, settings.padding, settings.sheet_thickness] {
        h.bytes(&v.to_le_bytes());
    }
    h.0
}

/// The cache file for a scene file: beside it if that folder is writable, else in the user's
/// cache folder.
pub fn cache_path(scene_path: &Path) -> PathBuf {
    let name = format!(
        "{}.sdf.npz",
        scene_path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default()
    );
    let beside = scene_path.with_file_name(&name);
    let dir = beside.parent().map(Path::to_path_buf).unwrap_or_default();
    let writable =
        std::fs::metadata(if dir.as_os_str().is_empty() { Path::new(".") } else { &dir })
            .map(|m| !m.permissions().readonly())
            .unwrap_or(false);
    if writable {
        return beside;
    }
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir);
    base.join("posa").join(name)
}

/// Reads a cached field if the file exists and holds the field for `key` (the scene's), with
/// its labels from the scene's current part labels.
pub fn load(path: &Path, key: u64, scene: &Scene) -> Option<Sdf> {
    let mut npz = Npz::open(path).ok()?;
    let meta = npz.f32("meta", &[Some(10)]).ok()?;
    let stored = npz.i64("key", &[Some(2)]).ok()?;
    let stored = ((stored[[0]] as u64) << 32) | (stored[[1]] as u64 & 0xffff_ffff);
    if stored != key {
        return None;
    }
    let dims = UVec3::new(meta[[4]] as u32, meta[[5]] as u32, meta[[6]] as u32);
    let shape = [Some(dims.z as usize), Some(dims.y as usize), Some(dims.x as usize)];
    let values = npz.f32("values", &shape).ok()?.into_raw_vec_and_offset().0;
    let parts: Vec<u32> = npz
        .i64("parts", &shape)
        .ok()?
        .iter()
        .map(|&p| p.clamp(0, u32::MAX as i64) as u32)
        .collect();
    let settings = SdfSettings { voxel: meta[[7]], padding: meta[[8]], sheet_thickness: meta[[9]] };
    let origin = Vec3::new(meta[[0]], meta[[1]], meta[[2]]);
    let mut sdf = Sdf::new(origin, meta[[3]], dims, &values, vec![0; values.len()], settings)
        .ok()?
        .with_parts(parts, crate::sdf::ground_parts(scene));
    sdf.relabel(scene).ok()?;
    Some(sdf)
}

/// Writes a field to the cache file, atomically.
pub fn save(path: &Path, key: u64, sdf: &Sdf) -> Result<(), String> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let d = sdf.dims;
    let shape = (d.z as usize, d.y as usize, d.x as usize);
    let values = Array3::from_shape_vec(shape, sdf.values()).map_err(|e| e.to_string())?;
    let parts = Array3::from_shape_vec(shape, sdf.parts.clone()).map_err(|e| e.to_string())?;
    let s = sdf.settings;
    let meta = Array1::from(vec![
        sdf.origin.x,
        sdf.origin.y,
        sdf.origin.z,
        sdf.voxel,
        d.x as f32,
        d.y as f32,
        d.z as f32,
        s.voxel,
        s.padding,
        s.sheet_thickness,
    ]);
    let key = Array1::from(vec![(key >> 32) as i64, (key & 0xffff_ffff) as i64]);
    crate::atomic::write_atomic_with(path, |w| {
        let mut buf = std::io::Cursor::new(Vec::new());
        {
            let e = |e: ndarray_npy::WriteNpzError| std::io::Error::other(e.to_string());
            let mut z = ndarray_npy::NpzWriter::new_compressed(&mut buf);
            z.add_array("meta", &meta).map_err(e)?;
            z.add_array("key", &key).map_err(e)?;
            z.add_array("values", &values).map_err(e)?;
            z.add_array("parts", &parts).map_err(e)?;
            z.finish().map_err(e)?;
        }
        w.write_all(&buf.into_inner())
    })
    .map_err(|e| e.to_string())
}

/// The field of a scene, from the cache when it holds it, else built (with `progress`) and saved.
pub fn build_cached(
    scene: &Scene,
    bvh: &TriangleBvh,
    settings: SdfSettings,
    progress: &(dyn Fn(f32) -> bool + Sync),
) -> Result<(Sdf, CacheOutcome), SdfError> {
    let key = cache_key(scene, &settings);
    let path = cache_path(&scene.path);
    if let Some(sdf) = load(&path, key, scene) {
        progress(1.0);
        return Ok((sdf, CacheOutcome::Hit(path)));
    }
    let sdf = Sdf::build(scene, bvh, settings, progress)?;
    let outcome = match save(&path, key, &sdf) {
        Ok(()) => CacheOutcome::Built(path),
        Err(e) => CacheOutcome::BuiltUnsaved(e),
    };
    Ok((sdf, outcome))
}
