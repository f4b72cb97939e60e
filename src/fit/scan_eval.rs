//! The synthetic clothed-body set of `posa fit-scan-eval`: bodies of known pose and shape
//! (library poses varied within anatomical limits, shapes from `N(0, 1)`, any heading), dressed
//! as a scanner would see them, then fitted with [`ScanFitter`] and scored by their joint
//! errors.
//!
//! Dressing: the posed body's surface offset along its normals by a thickness per region (bare
//! head and hands, 1-2.5 cm of clothing elsewhere, shoes), rippled by a few millimetres, and by
//! case: nothing more, a thick jacket (3.5-5 cm over the torso and arms), a skirt (an open tube
//! from the hips towards the knees) or a hood (a shell behind the head). The skirt's radius
//! encloses the body's surface in its slab, so the clothing is outside the body, as on a person.

use super::FitError;
use super::scan::{ScanFit, ScanFitSettings, ScanFitter};
use crate::body::{Body, BodyParams, PosedBody};
use crate::synth::{Region, Rng, body_regions};
use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The loose part a case wears over its clothes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Garment {
    /// Fitted clothes only.
    Fitted,
    /// A thick jacket over the torso, hips and arms.
    Jacket,
    /// A skirt: a tube from the hips towards the knees (on standing, walking and reaching
    /// bodies only).
    Skirt,
    /// A hood: a half shell behind the head.
    Hood,
}

impl Garment {
    /// Every garment, in the order cases cycle through them.
    pub const ALL: [Garment; 4] = [Garment::Fitted, Garment::Jacket, Garment::Skirt, Garment::Hood];

    /// Its name in tables.
    pub fn name(self) -> &'static str {
        match self {
            Garment::Fitted => "fitted",
            Garment::Jacket => "jacket",
            Garment::Skirt => "skirt",
            Garment::Hood => "hood",
        }
    }
}

/// One dressed body of known parameters.
#[derive(Debug, Clone)]
pub struct DressedCase {
    /// The library pose (or mirror image) it was varied from.
    pub variant: String,
    /// Its pose family (sit, lie, stand, ...).
    pub family: String,
    /// The loose part it wears.
    pub garment: Garment,
    /// The body's true parameters.
    pub truth: BodyParams,
    /// The scan's vertices (metres, +Y up).
    pub vertices: Vec<Vec3>,
    /// The scan's triangles.
    pub triangles: Vec<[u32; 3]>,
}

/// The clothing's thickness on a region (metres), a jacket's over the torso and arms.
fn thickness(region: Region, garment: Garment) -> f32 {
    let jacket = garment == Garment::Jacket;
    match region {
        Region::TorsoFront | Region::TorsoBack if jacket => 0.05,
        Region::PelvisFront | Region::Buttocks if jacket => 0.04,
        Region::UpperArm | Region::Forearm if jacket => 0.035,
        Region::Head | Region::Hand => 0.0,
        Region::Foot => 0.02,
        Region::TorsoFront | Region::TorsoBack => 0.022,
        Region::PelvisFront | Region::Buttocks => 0.018,
        Region::Thigh | Region::Shin => 0.012,
        Region::UpperArm | Region::Forearm => 0.01,
    }
}

/// A unit vector perpendicular to `a`.
fn perpendicular(a: Vec3) -> Vec3 {
    let t = if a.x.abs() < 0.9 { Vec3::X } else { Vec3::Y };
    a.cross(t).normalize()
}

/// An open tube along `from -> to` whose radius at each of its rings encloses the `enclose`
/// points in the ring's slab, plus `margin` (and `flare` more at the `to` end). Triangles wind
/// outwards.
fn tube(
    from: Vec3,
    to: Vec3,
    enclose: &[Vec3],
    margin: f32,
    flare: f32,
    out: (&mut Vec<Vec3>, &mut Vec<[u32; 3]>),
) {
    const RINGS: usize = 8;
    const SEGMENTS: usize = 28;
    let (vertices, triangles) = out;
    let axis = to - from;
    let len = axis.length().max(1e-3);
    let a = axis / len;
    let u = perpendicular(a);
    let w = a.cross(u);
    let slab = len / RINGS as f32;
    let base = vertices.len() as u32;
    for r in 0..=RINGS {
        let t = r as f32 / RINGS as f32;
        let centre = from + axis * t;
        let radius = enclose
            .iter()
            .filter(|p| ((**p - from).dot(a) - t * len).abs() <= slab)
            .map(|p| {
                let d = *p - centre;
                (d - a * d.dot(a)).length()
            })
            .fold(0.1f32, f32::max)
            + margin
            + flare * t;
        for s in 0..SEGMENTS {
            let phi = s as f32 / SEGMENTS as f32 * std::f32::consts::TAU;
            vertices.push(centre + (u * phi.cos() + w * phi.sin()) * radius);
        }
    }
    let at = |r: usize, s: usize| base + (r * SEGMENTS + s % SEGMENTS) as u32;
    for r in 0..RINGS {
        for s in 0..SEGMENTS {
            // (u, w, a) is right-handed: this winding faces away from the axis
            triangles.push([at(r, s), at(r + 1, s), at(r, s + 1)]);
            triangles.push([at(r, s + 1), at(r + 1, s), at(r + 1, s + 1)]);
        }
    }
}

/// A half shell of `radius` about `centre`, open towards `front`. Triangles wind outwards.
fn hood(
    centre: Vec3,
    front: Vec3,
    up: Vec3,
    radius: f32,
    out: (&mut Vec<Vec3>, &mut Vec<[u32; 3]>),
) {
    const RINGS: usize = 10;
    const SEGMENTS: usize = 20;
    let (vertices, triangles) = out;
    let back = -front;
    let side = up.cross(back).normalize();
    let up = back.cross(side).normalize();
    let base = vertices.len() as u32;
    // theta from the back pole (0) to the rim (pi/2), phi around
    for r in 0..=RINGS {
        let theta = r as f32 / RINGS as f32 * std::f32::consts::FRAC_PI_2;
        for s in 0..SEGMENTS {
            let phi = s as f32 / SEGMENTS as f32 * std::f32::consts::TAU;
            let d = back * theta.cos() + (side * phi.cos() + up * phi.sin()) * theta.sin();
            vertices.push(centre + d * radius);
        }
    }
    let at = |r: usize, s: usize| base + (r * SEGMENTS + s % SEGMENTS) as u32;
    for r in 0..RINGS {
        for s in 0..SEGMENTS {
            triangles.push([at(r, s), at(r, s + 1), at(r + 1, s)]);
            triangles.push([at(r, s + 1), at(r + 1, s + 1), at(r + 1, s)]);
        }
    }
}

/// A dressed scan of a posed body: the clothed surface and the garment's part.
fn dress(
    body: &dyn Body,
    posed: &PosedBody,
    regions: &[Region],
    garment: Garment,
    rng: &mut Rng,
) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let normals = crate::export::vertex_normals(&posed.vertices, body.faces());
    let phase = Vec3::new(rng.range(0.0, 6.3), rng.range(0.0, 6.3), rng.range(0.0, 6.3));
    let mut vertices: Vec<Vec3> = posed
        .vertices
        .iter()
        .zip(&normals)
        .zip(regions)
        .map(|((v, n), r)| {
            let t = thickness(*r, garment);
            let ripple = if t > 0.0 {
                0.003
                    * ((v.x * 23.0 + phase.x).sin()
                        + (v.y * 17.0 + phase.y).sin() * (v.z * 19.0 + phase.z).cos())
            } else {
                0.0
            };
            *v + *n * (t + ripple).max(0.0)
        })
        .collect();
    let mut triangles = body.faces().to_vec();
    let j = &posed.body_joints;
    match garment {
        Garment::Fitted | Garment::Jacket => {}
        Garment::Skirt => {
            let hips: Vec<Vec3> = vertices
                .iter()
                .zip(regions)
                .filter(|(_, r)| {
                    matches!(r, Region::PelvisFront | Region::Buttocks | Region::Thigh)
                })
                .map(|(v, _)| *v)
                .collect();
            let knees = (j[4] + j[5]) * 0.5;
            let to = j[0] + (knees - j[0]) * 0.85;
            tube(j[0], to, &hips, 0.03, 0.08, (&mut vertices, &mut triangles));
        }
        Garment::Hood => {
            let front = posed.transforms[15].transform_vector3(Vec3::Z).normalize_or(Vec3::Z);
            let up = posed.transforms[15].transform_vector3(Vec3::Y).normalize_or(Vec3::Y);
            hood(j[15] + up * 0.02, front, up, 0.16, (&mut vertices, &mut triangles));
        }
    }
    (vertices, triangles)
}

/// `count` dressed bodies, seeded: variant, shape and heading drawn per case, the garment by
/// case index.
pub fn dressed_set(body: &dyn Body, count: usize, seed: u64) -> Result<Vec<DressedCase>, FitError> {
    let err = |e: crate::body::BodyError| FitError::Input(e.to_string());
    let lib = crate::pose::PoseLibrary::designed().map_err(|e| FitError::Input(e.to_string()))?;
    let variants = crate::synth::variants(&lib);
    let regions = body_regions(body).map_err(err)?.region;
    let shapes = body.shape_count().min(8);
    let mut out = Vec::with_capacity(count);
    // a skirt hangs from a standing person's hips; on a sitting or lying body it would drape,
    // which this set does not model
    let upright: Vec<&crate::synth::Variant> = variants
        .iter()
        .filter(|v| matches!(v.family.as_str(), "standing" | "walking" | "reaching"))
        .collect();
    for i in 0..count {
        let mut rng = Rng::new(seed, i as u64, 0x5ca9);
        let garment = Garment::ALL[i % Garment::ALL.len()];
        let v = if garment == Garment::Skirt {
            upright[rng.index(upright.len())]
        } else {
            &variants[rng.index(variants.len())]
        };
        let mut truth = v.draw(&mut rng, shapes);
        let yaw = Quat::from_rotation_y(rng.range(0.0, std::f32::consts::TAU));
        truth.global_orient =
            crate::synth::axis_angle(yaw * Quat::from_scaled_axis(truth.global_orient));
        truth.transl = Vec3::new(rng.range(-1.0, 1.0), rng.range(0.0, 1.0), rng.range(-1.0, 1.0));
        let posed = body.pose(&truth).map_err(err)?;
        let (vertices, triangles) = dress(body, &posed, &regions, garment, &mut rng);
        out.push(DressedCase {
            variant: v.name.clone(),
            family: v.family.clone(),
            garment,
            truth,
            vertices,
            triangles,
        });
    }
    Ok(out)
}

/// One fitted case's errors.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ScanCaseResult {
    /// The variant the truth was varied from.
    pub variant: String,
    /// Its family.
    pub family: String,
    /// The loose part.
    pub garment: Garment,
    /// The pose the fit started from.
    pub start: String,
    /// Pelvis error (millimetres).
    pub pelvis_mm: f32,
    /// Mean error over the 22 body joints (MPJPE, millimetres).
    pub mpjpe_mm: f32,
    /// The same after aligning the pelvis (millimetres).
    pub aligned_mpjpe_mm: f32,
    /// The fit's mean distance from scan to body (millimetres).
    pub scan_to_body_mm: f32,
    /// The share of body points outside the scan.
    pub outside_share: f32,
    /// Seconds the fit took.
    pub seconds: f32,
}

/// Fits one case and scores it against its truth.
pub fn score_case(
    fitter: &ScanFitter,
    body: &dyn Body,
    case: &DressedCase,
    settings: &ScanFitSettings,
) -> Result<(ScanFit, ScanCaseResult), FitError> {
    let name = format!("synthetic {} ({})", case.variant, case.garment.name());
    let fit =
        fitter.fit_any(Path::new(&name), &case.vertices, &case.triangles, settings, &mut |_| {})?;
    let err = |e: crate::body::BodyError| FitError::Input(e.to_string());
    let a = body.pose(&case.truth).map_err(err)?.body_joints;
    let b = body.pose(&fit.params).map_err(err)?.body_joints;
    let n = a.len().min(b.len()).min(22);
    let mpjpe = (0..n).map(|k| a[k].distance(b[k])).sum::<f32>() / n as f32;
    let (pa, pb) = (a[0], b[0]);
    let aligned = (0..n).map(|k| (a[k] - pa).distance(b[k] - pb)).sum::<f32>() / n as f32;
    let result = ScanCaseResult {
        variant: case.variant.clone(),
        family: case.family.clone(),
        garment: case.garment,
        start: fit.start.clone(),
        pelvis_mm: pa.distance(pb) * 1000.0,
        mpjpe_mm: mpjpe * 1000.0,
        aligned_mpjpe_mm: aligned * 1000.0,
        scan_to_body_mm: fit.error.mean_scan_to_body * 1000.0,
        outside_share: fit.error.outside_share,
        seconds: fit.seconds,
    };
    Ok((fit, result))
}
