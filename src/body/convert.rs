//! Converts the anny export of the MakeHuman body (`shared/body/default_body_adult.npz` and its
//! `.json`, z-up, facing -Y) into the default-body asset (`assets/body/default_body.npz` and
//! `.json`, in the world frame). Run by `posa body convert`; the asset can always be rebuilt.
//!
//! What changes: positions and shape directions are rotated into the world frame once; the full
//! skinning table (at most 9 influences) is stored compressed-row and renormalised; the joint
//! names, the SMPL-X 22-joint mapping and the T-pose alignment (see [`super::default_body`]) go
//! into the JSON. Unused arrays (anny's bone frames, one-parameter axes, UVs) are dropped.

use super::BodyError;
use super::default_body::{ASSET_FORMAT, ASSET_VERSION, AssetMeta, TposeAlignment};
use super::rig::{Skin, check_parents};
use crate::frame::z_up_to_world;
use crate::npz::{Npz, indices_u32};
use glam::Vec3;
use ndarray::{Array1, Array2, Array3};
use std::collections::BTreeMap;
use std::path::Path;

/// A summary of a conversion, for the CLI to print.
#[derive(Debug, Clone)]
pub struct ConvertSummary {
    /// Vertices in the asset.
    pub vertices: usize,
    /// Triangles in the asset.
    pub triangles: usize,
    /// Joints in the rig.
    pub joints: usize,
    /// Skin influences kept.
    pub influences: usize,
    /// Shape components kept.
    pub shapes: usize,
}

fn meta_err(path: &Path, problem: impl Into<String>) -> BodyError {
    BodyError::Meta { path: path.to_path_buf(), problem: problem.into() }
}

/// The T-pose alignment of the default rig: the arm chains are turned to point along the body's
/// left (+X) and right (-X), which is SMPL-X's rest pose. Legs, spine and head are left as they are.
fn default_alignments() -> Vec<TposeAlignment> {
    let mut out = Vec::new();
    for (side, sign) in [("L", 1.0f32), ("R", -1.0)] {
        for (joint, toward) in
            [("upperarm01", "lowerarm01"), ("lowerarm01", "wrist"), ("wrist", "finger3-1")]
        {
            out.push(TposeAlignment {
                joint: format!("{joint}.{side}"),
                toward: format!("{toward}.{side}"),
                direction: [sign, 0.0, 0.0],
            });
        }
    }
    out
}

/// Reads the anny export at `src` (with `src` stem + `.json` beside it) and writes the asset to
/// `out` (an `.npz`, with the `.json` beside it), both atomically.
pub fn convert_anny(src: &Path, out: &Path) -> Result<ConvertSummary, BodyError> {
    let meta_path = src.with_extension("json");
    let text = std::fs::read_to_string(&meta_path)
        .map_err(|e| meta_err(&meta_path, format!("cannot read: {e}")))?;
    let meta: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| meta_err(&meta_path, format!("not valid JSON: {e}")))?;
    let names: Vec<String> = meta["joint_names"]
        .as_array()
        .ok_or_else(|| meta_err(&meta_path, "no `joint_names` list"))?
        .iter()
        .map(|n| n.as_str().map(str::to_string))
        .collect::<Option<_>>()
        .ok_or_else(|| meta_err(&meta_path, "`joint_names` holds a non-string"))?;
    let mapping = meta["smplx22_to_anny"]
        .as_object()
        .ok_or_else(|| meta_err(&meta_path, "no `smplx22_to_anny` mapping"))?;
    let mut smplx_body_joints = BTreeMap::new();
    for (k, v) in mapping {
        let list: Vec<String> = match v {
            serde_json::Value::String(s) => vec![s.clone()],
            serde_json::Value::Array(a) => {
                a.iter().filter_map(|x| x.as_str()).map(str::to_string).collect()
            }
            _ => {
                return Err(meta_err(
                    &meta_path,
                    format!("`smplx22_to_anny.{k}` is neither a name nor a list"),
                ));
            }
        };
        smplx_body_joints.insert(k.clone(), list);
    }

    let mut npz = Npz::open(src)?;
    let verts = npz.f32("vertices", &[None, Some(3)])?;
    let nv = verts.shape()[0];
    let faces = npz.i64("faces", &[None, Some(3)])?;
    let faces = indices_u32(&npz, "faces", &faces, nv)?;
    let nj = names.len();
    let parents = npz.i64("joint_parents", &[Some(nj)])?;
    let parents: Vec<i32> = parents.iter().map(|&p| p as i32).collect();
    check_parents(&parents).map_err(|p| npz.field_error("joint_parents", p))?;
    let joints = npz.f32("joint_positions", &[Some(nj), Some(3)])?;
    let skin_idx = npz.i64("skin_indices_full", &[Some(nv), None])?;
    let skin_w = npz.f32("skin_weights_full", &[Some(nv), None])?;
    let shape_dirs = npz.f32("shape_dirs", &[None, Some(nv), Some(3)])?;
    let ns = shape_dirs.shape()[0];
    let shape_joint_dirs = npz.f32("shape_joint_dirs", &[Some(ns), Some(nj), Some(3)])?;
    let shape_std = npz.f32("shape_std", &[Some(ns)])?;

    // dense rows from the (index, weight) lists, so that repeated indices add up
    let k = skin_idx.shape()[1];
    let mut dense = vec![0f32; nj];
    let mut rows: Vec<Vec<f32>> = Vec::with_capacity(nv);
    for v in 0..nv {
        dense.iter_mut().for_each(|x| *x = 0.0);
        for i in 0..k {
            let j = skin_idx[[v, i]];
            let w = skin_w[[v, i]];
            if w > 0.0 {
                if j < 0 || j as usize >= nj {
                    return Err(npz
                        .field_error(
                            "skin_indices_full",
                            format!("vertex {v} names joint {j} of {nj}"),
                        )
                        .into());
                }
                dense[j as usize] += w;
            }
        }
        rows.push(dense.clone());
    }
    let skin = Skin::from_dense_rows(rows.iter().map(|r| r.as_slice()), 0.0)
        .map_err(|v| npz.field_error("skin_weights_full", format!("vertex {v} has no weight")))?;

    let to_world = |a: &ndarray::ArrayD<f32>, n: usize| -> Array2<f32> {
        let mut o = Array2::zeros((n, 3));
        for i in 0..n {
            let p = z_up_to_world(Vec3::new(a[[i, 0]], a[[i, 1]], a[[i, 2]]));
            o[[i, 0]] = p.x;
            o[[i, 1]] = p.y;
            o[[i, 2]] = p.z;
        }
        o
    };
    let dirs_to_world = |a: &ndarray::ArrayD<f32>, n: usize| -> Array3<f32> {
        let mut o = Array3::zeros((ns, n, 3));
        for s in 0..ns {
            for i in 0..n {
                let p = z_up_to_world(Vec3::new(a[[s, i, 0]], a[[s, i, 1]], a[[s, i, 2]]));
                o[[s, i, 0]] = p.x;
                o[[s, i, 1]] = p.y;
                o[[s, i, 2]] = p.z;
            }
        }
        o
    };

    let asset_meta = AssetMeta {
        format: ASSET_FORMAT.to_string(),
        version: ASSET_VERSION,
        name: "default".to_string(),
        source: format!(
            "{} ({})",
            meta["source"].as_str().unwrap_or("anny"),
            src.file_name().map(|s| s.to_string_lossy().to_string()).unwrap_or_default()
        ),
        attribution: "Body model data derived from MakeHuman/MPFB2 (CC0) via anny by NAVER Corporation (Apache-2.0)".to_string(),
        frame: "world: +Y up, metres, faces +Z, left +X (converted from z-up, facing -Y)".to_string(),
        betas_unit: "standard deviations: PCA coefficient = beta * shape_std".to_string(),
        joint_names: names,
        smplx_body_joints,
        tpose_alignment: default_alignments(),
    };
    // validate the mapping and alignment names before writing anything
    asset_meta.resolve(&meta_path)?;

    let summary = ConvertSummary {
        vertices: nv,
        triangles: faces.len() / 3,
        joints: nj,
        influences: skin.joints.len(),
        shapes: ns,
    };
    let faces = Array2::from_shape_vec((faces.len() / 3, 3), faces).expect("checked length");
    let write_err = |e: String| meta_err(out, e);
    crate::atomic::write_atomic_with(out, |w| {
        let mut buf = std::io::Cursor::new(Vec::new());
        {
            let mut z = ndarray_npy::NpzWriter::new_compressed(&mut buf);
            let e = |e: ndarray_npy::WriteNpzError| std::io::Error::other(e.to_string());
            z.add_array("vertices", &to_world(&verts, nv)).map_err(e)?;
            z.add_array("faces", &faces).map_err(e)?;
            z.add_array("joint_parents", &Array1::from(parents.clone())).map_err(e)?;
            z.add_array("joint_positions", &to_world(&joints, nj)).map_err(e)?;
            z.add_array("skin_offsets", &Array1::from(skin.offsets.clone())).map_err(e)?;
            z.add_array("skin_joints", &Array1::from(skin.joints.clone())).map_err(e)?;
            z.add_array("skin_weights", &Array1::from(skin.weights.clone())).map_err(e)?;
            z.add_array("shape_dirs", &dirs_to_world(&shape_dirs, nv)).map_err(e)?;
            z.add_array("shape_joint_dirs", &dirs_to_world(&shape_joint_dirs, nj)).map_err(e)?;
            z.add_array(
                "shape_std",
                &shape_std.clone().into_dimensionality::<ndarray::Ix1>().expect("checked shape"),
            )
            .map_err(e)?;
            z.finish().map_err(e)?;
        }
        w.write_all(&buf.into_inner())
    })
    .map_err(|e| write_err(e.to_string()))?;
    let json = serde_json::to_string_pretty(&asset_meta).expect("serialisable");
    crate::atomic::write_atomic(&out.with_extension("json"), json.as_bytes())
        .map_err(|e| write_err(e.to_string()))?;
    Ok(summary)
}
