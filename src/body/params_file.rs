//! Body parameter files: a body's shape, pose and placement from a fit or an export, as a
//! proxy for placement (`posa place --pose fit.npz`) or to drive either body.
//!
//! Two formats:
//! - `.npz` with SMPL-X's parameter names, as fitting code (SMPLify-X, PROX) writes them:
//!   `global_orient` (3), `body_pose` (63, the 21 body joints' axis-angles), and optionally
//!   `betas`, `transl` (3), `expression`, `jaw_pose` (3); each may carry a leading batch axis of
//!   one (`(1, 63)`) or be `(21, 3)`.
//! - `.json`: [`BodyParams`] as serde writes it, which is what exports keep in a body node's
//!   `extras.posa.params`.

use super::{BODY_POSE_JOINTS, BodyError, BodyParams};
use crate::npz::Npz;
use glam::Vec3;
use std::path::Path;

/// Reads a parameter file (`.npz` or `.json`, by extension).
pub fn read_params(path: &Path) -> Result<BodyParams, BodyError> {
    let err = |problem: String| BodyError::Params(format!("{}: {problem}", path.display()));
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let params = match ext.as_deref() {
        Some("json") => {
            let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
            serde_json::from_str::<BodyParams>(&text)
                .map_err(|e| err(format!("not a body parameter file: {e}")))?
        }
        Some("npz") => read_npz(path)?,
        _ => return Err(err("a parameter file is .npz or .json".into())),
    };
    params.validate(usize::MAX, usize::MAX).map_err(|e| err(e.to_string()))?;
    Ok(params)
}

fn read_npz(path: &Path) -> Result<BodyParams, BodyError> {
    let mut npz = Npz::open(path)?;
    // any rank: read flat, then check the element count
    let flat = |npz: &mut Npz, field: &str| -> Result<Option<Vec<f32>>, BodyError> {
        if !npz.has(field) {
            return Ok(None);
        }
        for shape in [&[None][..], &[None, None][..], &[None, None, None][..]] {
            if let Ok(a) = npz.f32(field, shape) {
                return Ok(Some(a.iter().copied().collect()));
            }
        }
        // the last attempt's error names the problem (non-finite, not a float array, ...)
        Err(npz.f32(field, &[None]).err().map(BodyError::from).unwrap_or_else(|| {
            BodyError::Params(format!("{}: `{field}` cannot be read", path.display()))
        }))
    };
    let vec3 = |npz: &Npz, field: &str, v: Option<Vec<f32>>| -> Result<Option<Vec3>, BodyError> {
        match v {
            None => Ok(None),
            Some(v) if v.len() == 3 => Ok(Some(Vec3::from_slice(&v))),
            Some(v) => {
                Err(npz.field_error(field, format!("has {} values, 3 expected", v.len())).into())
            }
        }
    };
    let mut p = BodyParams::default();
    let go = flat(&mut npz, "global_orient")?;
    p.global_orient = vec3(&npz, "global_orient", go)?
        .ok_or_else(|| BodyError::from(npz.field_error("global_orient", "is missing")))?;
    let bp = flat(&mut npz, "body_pose")?
        .ok_or_else(|| BodyError::from(npz.field_error("body_pose", "is missing")))?;
    if bp.len() != BODY_POSE_JOINTS * 3 {
        return Err(npz
            .field_error(
                "body_pose",
                format!("has {} values, 63 (21 joints x 3) expected", bp.len()),
            )
            .into());
    }
    for j in 0..BODY_POSE_JOINTS {
        p.body_pose[j] = Vec3::from_slice(&bp[3 * j..3 * j + 3]);
    }
    let t = flat(&mut npz, "transl")?;
    p.transl = vec3(&npz, "transl", t)?.unwrap_or(Vec3::ZERO);
    let jaw = flat(&mut npz, "jaw_pose")?;
    p.jaw_pose = vec3(&npz, "jaw_pose", jaw)?.unwrap_or(Vec3::ZERO);
    p.betas = flat(&mut npz, "betas")?.unwrap_or_default();
    p.expression = flat(&mut npz, "expression")?.unwrap_or_default();
    Ok(p)
}
