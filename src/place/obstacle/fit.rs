//! The capsule fit ([`CapsuleFit`]): which vertices make which capsule, decided once on the
//! T-pose, and the capsules fitted to them for any pose (the module documentation of
//! [`super`] describes the steps).

use super::*;

/// The index of the segment nearest to `p`, and the unclamped parameter of `p` along it.
fn nearest_segment(p: Vec3, segs: &[(Vec3, Vec3)]) -> (usize, f32) {
    let mut best = (0, f32::INFINITY, 0.0);
    for (i, &(a, b)) in segs.iter().enumerate() {
        let d = (p - closest_on_segment(p, a, b)).length();
        if d < best.1 {
            let l2 = (b - a).length_squared();
            let t = if l2 > 0.0 { (p - a).dot(b - a) / l2 } else { 0.0 };
            best = (i, d, t);
        }
    }
    (best.0, best.2)
}

/// The segment of an extension: from the leaf joint towards the mean of its vertices, as long
/// as their extent along that direction less the radius they need across it.
fn extension(origin: Vec3, pts: &[Vec3], settings: &FitSettings) -> Option<(Vec3, Vec3)> {
    if pts.is_empty() {
        return None;
    }
    let mean = pts.iter().copied().sum::<Vec3>() / pts.len() as f32;
    let dir = (mean - origin).try_normalize()?;
    let mut along: Vec<f32> = pts.iter().map(|&p| (p - origin).dot(dir)).collect();
    let mut across: Vec<f32> =
        pts.iter().map(|&p| (p - origin).reject_from_normalized(dir).length()).collect();
    let end = quantile(&mut along, settings.end_quantile)?;
    let r = quantile(&mut across, settings.radius_quantile)?;
    Some((origin, origin + dir * (end - r).max(0.0)))
}

/// The main direction of `offsets` (the leading eigenvector of their covariance, by power
/// iteration), made perpendicular to `axis` (a unit vector, or zero).
fn main_direction(offsets: &[Vec3], axis: Vec3) -> Vec3 {
    let n = offsets.len().max(1) as f32;
    let mean = offsets.iter().copied().sum::<Vec3>() / n;
    let (mut cx, mut cy, mut cz) = (Vec3::ZERO, Vec3::ZERO, Vec3::ZERO);
    for e in offsets {
        let e = *e - mean;
        cx += e * e.x;
        cy += e * e.y;
        cz += e * e.z;
    }
    let m = glam::Mat3::from_cols(cx, cy, cz);
    // start from the column of largest norm, which is not orthogonal to the leading vector
    // unless the covariance is zero
    let mut v = [cx, cy, cz]
        .into_iter()
        .max_by(|a, b| a.length_squared().total_cmp(&b.length_squared()))
        .unwrap_or(Vec3::X);
    for _ in 0..32 {
        match (m * v).try_normalize() {
            Some(next) => v = next,
            None => break,
        }
    }
    let v = v - axis * v.dot(axis);
    v.try_normalize()
        .unwrap_or_else(|| if axis == Vec3::ZERO { Vec3::X } else { axis.any_orthonormal_vector() })
}

/// The middle of the `q`-quantile range of `values` (reorders them): `(lo + hi) / 2` for the
/// `1 - q` and `q` quantiles.
fn mid_range(values: &mut [f32], q: f32) -> f32 {
    let lo = quantile(values, 1.0 - q).unwrap_or(0.0);
    let hi = quantile(values, q).unwrap_or(0.0);
    0.5 * (lo + hi)
}

/// A capsule fitted to `pts` around the segment `a`-`b`: the core is the segment moved across
/// its axis to the middle of the points' cross-section (a bone lies off the middle of its
/// flesh: the spine runs near the back), widened along their main direction across the axis;
/// of [`WIDTH_STEPS`] + 1 half-widths from 0 to the points' lateral extent, the one whose radius
/// (the `q` quantile of the distances to the core) gives the smallest cross-section
/// `π r² + 4 w r`. Returns the moved segment, lateral, half-width and radius.
fn fit_capsule(a: Vec3, b: Vec3, pts: &[Vec3], q: f32) -> Option<(Vec3, Vec3, Vec3, f32, f32)> {
    if pts.is_empty() {
        return None;
    }
    // a zero-length segment has no axis: its core is a point (or a line along the lateral)
    let axis = (b - a).try_normalize().unwrap_or(Vec3::ZERO);
    let across: Vec<Vec3> = pts.iter().map(|&p| (p - a) - axis * (p - a).dot(axis)).collect();
    let lateral = main_direction(&across, axis);
    let normal = if axis == Vec3::ZERO {
        lateral.any_orthonormal_vector()
    } else {
        axis.cross(lateral).try_normalize().unwrap_or_else(|| lateral.any_orthonormal_vector())
    };
    let mut coord: Vec<f32> = across.iter().map(|e| e.dot(lateral)).collect();
    let mid_l = mid_range(&mut coord, q);
    coord.clear();
    coord.extend(across.iter().map(|e| e.dot(normal)));
    let mid_n = mid_range(&mut coord, q);
    let shift = lateral * mid_l + normal * mid_n;
    let (a, b) = (a + shift, b + shift);
    // per point: |offset|^2 less its lateral part, and the size of its lateral coordinate
    let (rest2, side): (Vec<f32>, Vec<f32>) = pts
        .iter()
        .map(|&p| {
            let e = p - closest_on_segment(p, a, b);
            let u = e.dot(lateral);
            ((e.length_squared() - u * u).max(0.0), u.abs())
        })
        .unzip();
    let mut extent_buf = side.clone();
    let extent = quantile(&mut extent_buf, q)?;
    let mut dist = vec![0.0f32; pts.len()];
    let mut best: Option<(f32, f32, f32)> = None;
    for k in 0..=WIDTH_STEPS {
        let w = extent * k as f32 / WIDTH_STEPS as f32;
        for ((d, r2), s) in dist.iter_mut().zip(&rest2).zip(&side) {
            let out = (s - w).max(0.0);
            *d = (r2 + out * out).sqrt();
        }
        let r = quantile(&mut dist, q)?;
        let area = std::f32::consts::PI * r * r + 4.0 * w * r;
        if best.is_none_or(|(_, _, best_area)| area < best_area) {
            best = Some((w, r, area));
        }
    }
    best.map(|(w, r, _)| (a, b, lateral, w, r))
}

/// What a segment of the fit runs along.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Axis {
    /// Piece `k` of `n` equal pieces of the bone from the parent of SMPL-X body joint `j` to `j`.
    Bone(usize, usize, usize),
    /// The extension beyond leaf joint `j`, towards its vertices.
    Extension(usize),
}

fn check_posed(posed: &PosedBody) -> Result<(), ObstacleError> {
    let joints = &posed.body_joints;
    if joints.len() != SMPLX_BODY_JOINTS.len() {
        return Err(ObstacleError::Joints { found: joints.len() });
    }
    if let Some(index) = joints.iter().position(|j| !j.is_finite()) {
        return Err(ObstacleError::NonFinite { what: "joint", index });
    }
    if posed.vertices.is_empty() {
        return Err(ObstacleError::NoVertices);
    }
    if let Some(index) = posed.vertices.iter().position(|v| !v.is_finite()) {
        return Err(ObstacleError::NonFinite { what: "vertex", index });
    }
    Ok(())
}

fn bone(joints: &[Vec3], j: usize, k: usize, n: usize) -> (Vec3, Vec3) {
    let (a, b) = (joints[SMPLX_BODY_PARENTS[j] as usize], joints[j]);
    (a.lerp(b, k as f32 / n as f32), a.lerp(b, (k + 1) as f32 / n as f32))
}

/// Which vertices make which capsule, decided once per body and shape on its T-pose (where the
/// limbs stand apart, so that every vertex goes to its own limb) and applied to any pose of
/// it: [`CapsuleFit::obstacle`] fits each capsule to its members as posed.
#[derive(Debug, Clone)]
pub struct CapsuleFit {
    axes: Vec<Axis>,
    /// The vertices of each axis.
    members: Vec<Vec<u32>>,
    vertex_count: usize,
    settings: FitSettings,
}

impl CapsuleFit {
    /// Decides the capsules of `body` with shape `betas` by posing it in the T-pose (zero
    /// pose) once (see the module documentation).
    pub fn new(
        body: &dyn Body,
        betas: &[f32],
        settings: &FitSettings,
    ) -> Result<Self, ObstacleError> {
        let rest = body.pose(&BodyParams { betas: betas.to_vec(), ..BodyParams::default() })?;
        Self::from_rest(&rest, settings)
    }

    /// Decides the capsules on `rest`, a posed body whose limbs should stand apart (a vertex
    /// of one limb touching another may be given to the other limb's capsule).
    pub fn from_rest(rest: &PosedBody, settings: &FitSettings) -> Result<Self, ObstacleError> {
        for (name, q) in
            [("radius_quantile", settings.radius_quantile), ("end_quantile", settings.end_quantile)]
        {
            if !(0.0..=1.0).contains(&q) {
                return Err(ObstacleError::Settings(format!("{name} {q} is not in 0..=1")));
            }
        }
        if !(1..=2).contains(&settings.bone_pieces) {
            return Err(ObstacleError::Settings(format!(
                "bone_pieces {} is not 1 or 2",
                settings.bone_pieces
            )));
        }
        check_posed(rest)?;
        let (joints, verts) = (&rest.body_joints, &rest.vertices);

        // the bones; bone i ends at joint i + 1
        let bones: Vec<(Vec3, Vec3)> = (1..joints.len()).map(|j| bone(joints, j, 0, 1)).collect();
        // the leaves' extensions, from the vertices nearest to a leaf bone beyond its joint
        let mut beyond: Vec<Vec<Vec3>> = vec![Vec::new(); LEAVES.len()];
        for &v in verts {
            let (i, t) = nearest_segment(v, &bones);
            if t > 1.0
                && let Some(l) = LEAVES.iter().position(|&j| j == i + 1)
            {
                beyond[l].push(v);
            }
        }
        let n = settings.bone_pieces;
        let mut axes: Vec<Axis> = Vec::new();
        let mut segs: Vec<(Vec3, Vec3)> = Vec::new();
        for j in 1..joints.len() {
            for k in 0..n {
                axes.push(Axis::Bone(j, k, n));
                segs.push(bone(joints, j, k, n));
            }
        }
        for (l, &j) in LEAVES.iter().enumerate() {
            if let Some(seg) = extension(joints[j], &beyond[l], settings) {
                axes.push(Axis::Extension(j));
                segs.push(seg);
            }
        }
        let mut members: Vec<Vec<u32>> = vec![Vec::new(); segs.len()];
        for (k, &v) in verts.iter().enumerate() {
            members[nearest_segment(v, &segs).0].push(k as u32);
        }
        Ok(Self { axes, members, vertex_count: verts.len(), settings: *settings })
    }

    /// Fits each capsule to its members as posed, skipping those it cannot fit.
    fn capsules(&self, posed: &PosedBody) -> Vec<Capsule> {
        let (joints, verts) = (&posed.body_joints, &posed.vertices);
        let mut capsules = Vec::with_capacity(self.axes.len());
        let mut pts: Vec<Vec3> = Vec::new();
        for (axis, members) in self.axes.iter().zip(&self.members) {
            pts.clear();
            pts.extend(members.iter().map(|&k| verts[k as usize]));
            let (seg, joint, extension) = match *axis {
                Axis::Bone(j, k, n) => (Some(bone(joints, j, k, n)), j, false),
                Axis::Extension(j) => (self::extension(joints[j], &pts, &self.settings), j, true),
            };
            let Some((a, b)) = seg else { continue };
            let Some((a, b, lateral, half_width, radius)) =
                fit_capsule(a, b, &pts, self.settings.radius_quantile)
            else {
                continue;
            };
            capsules.push(Capsule { a, b, lateral, half_width, radius, joint, extension });
        }
        capsules
    }

    /// The obstacle of a pose of the body this fit was made for.
    pub fn obstacle(&self, posed: &PosedBody) -> Result<BodyObstacle, ObstacleError> {
        check_posed(posed)?;
        if posed.vertices.len() != self.vertex_count {
            return Err(ObstacleError::Vertices {
                found: posed.vertices.len(),
                expected: self.vertex_count,
            });
        }
        Ok(BodyObstacle::from_capsules(self.capsules(posed)))
    }
}
