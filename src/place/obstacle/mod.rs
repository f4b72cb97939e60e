//! Bodies already placed as obstacles to the next one: a union of capsules along the
//! bones of the 22 SMPL-X body joints, each fitted to the body's own vertices, with a fast
//! signed distance and gradient for the placement energy, and two overlap counts for tests and
//! reports (against the capsules, [`penetrating_vertices`], and exact against the mesh,
//! [`MeshVolume`]).
//!
//! A "capsule" here is a swept sphere around a rectangle core: the points within `radius` of
//! the rectangle spanned by the segment `a`-`b` and `±half_width` along a unit `lateral` across
//! it ([`Capsule`]). With a zero half-width it is an ordinary capsule (the limbs); a torso, a
//! hand, a foot or a head, flatter than round, gets a wider core and a smaller radius, which
//! covers it without the ~5 cm of air in front and behind that a round capsule of its width has.
//!
//! ## The fit ([`CapsuleFit`])
//! 1. Each bone (parent joint to joint, [`SMPLX_BODY_PARENTS`]) cut into
//!    [`FitSettings::bone_pieces`] equal segments (2: 42 segments), so that a thigh is thicker
//!    at the hip than at the knee and the neck thinner than the jaw.
//! 2. The leaves (the feet, the wrists, the head) end inside the flesh: the vertices nearest to
//!    a leaf bone beyond its joint give an extension segment from the joint towards their mean,
//!    as long as their extent along it less the radius they need across it (toes, hands, skull).
//! 3. On the T-pose, where the limbs stand apart, every vertex goes to its nearest segment. This
//!    membership is kept for every pose of the body.
//! 4. For a pose, each capsule is fitted to its members as posed: the core moves across its
//!    bone to the middle of their cross-section, its lateral is their main direction across the
//!    axis, and its half-width and radius are the pair of smallest cross-section that holds
//!    [`FitSettings::radius_quantile`] of them, among 21 widths.
//!
//! On the default body with the default settings (`tests/obstacle.rs` prints them), 93% of the
//! vertices are inside or on the capsules, 96% of the points 1 cm under the skin inside, none
//! more than 5.3 cm outside. The capsules sit about 2 cm outside the skin on average: of the
//! points 2 cm outside the skin 40% are inside them, of those 5 cm outside 4-7%; points 10 cm
//! from the skin read 1.9 cm nearer at the median, 4.7 cm at the 95th percentile and 8 cm at
//! worst (in front of the shoulders, where bone caps meet in a concave fold).
//!
//! The union's field is exact outside the capsules (the minimum of the capsules' exact fields)
//! and a bound inside; see [`BodyObstacle::signed_distance`].

use crate::body::{Body, BodyError, BodyParams, PosedBody, SMPLX_BODY_JOINTS, SMPLX_BODY_PARENTS};
use crate::math::{closest_on_segment, quantile};
use glam::{Vec3, Vec4};

mod fit;
mod volume;

pub use fit::CapsuleFit;
pub use volume::MeshVolume;

/// The most capsules an obstacle holds (21 bones in two pieces each and 5 leaf extensions,
/// padded to 12 groups of 4, one SSE register each).
pub const MAX_CAPSULES: usize = 48;

/// The leaf joints that get an extension segment: the feet, the head, the wrists.
const LEAVES: [usize; 5] = [10, 11, 15, 20, 21];

/// A padding slot's start: far from anything, so that its distance never wins, yet its square
/// stays finite in f32.
const FAR: f32 = 1.0e15;

/// Half-widths tried per capsule, as fractions of its members' lateral extent.
const WIDTH_STEPS: usize = 20;

/// An error building an obstacle.
#[derive(Debug, thiserror::Error)]
pub enum ObstacleError {
    /// The posed body does not carry the 22 SMPL-X body joints.
    #[error("a posed body has {found} body joints, an obstacle needs the 22 SMPL-X body joints")]
    Joints {
        /// How many it has.
        found: usize,
    },
    /// The posed body has no vertices.
    #[error("the posed body has no vertices")]
    NoVertices,
    /// A joint or vertex is not finite.
    #[error("{what} {index} of the posed body is not finite")]
    NonFinite {
        /// "joint" or "vertex".
        what: &'static str,
        /// Its index.
        index: usize,
    },
    /// A posed body has another number of vertices than the body the fit was made for.
    #[error("a posed body has {found} vertices, the capsule fit was made for {expected}")]
    Vertices {
        /// How many it has.
        found: usize,
        /// How many the fit's body has.
        expected: usize,
    },
    /// The body could not be posed in its T-pose.
    #[error(transparent)]
    Body(#[from] BodyError),
    /// The fit settings are out of range.
    #[error("obstacle fit settings: {0}")]
    Settings(String),
}

/// How capsules are fitted to a body's vertices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitSettings {
    /// The quantile (0..=1) of its members' distances to its core that sets a capsule's radius.
    pub radius_quantile: f32,
    /// The quantile (0..=1) of the extent of a leaf's vertices beyond its joint that sets where
    /// the extension's cap ends (its segment ends one radius before).
    pub end_quantile: f32,
    /// Into how many equal pieces each bone is cut, each a capsule of its own (1 or 2: at most
    /// [`MAX_CAPSULES`] capsules in all).
    pub bone_pieces: usize,
}

impl Default for FitSettings {
    /// Quantile 0.9, end quantile 0.98, two pieces per bone: measured in `tests/obstacle.rs`
    /// on the default body (the module documentation has the figures; 0.85 leaves 10% of the
    /// vertices outside and up to 6 cm, 0.95 makes it fatter for little more cover).
    fn default() -> Self {
        Self { radius_quantile: 0.9, end_quantile: 0.98, bone_pieces: 2 }
    }
}

/// A capsule: the points within `radius` of its core, the rectangle `a + s (b - a) + u lateral`
/// for `s` in 0..=1 and `u` in `-half_width..=half_width` (a segment when `half_width` is 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    /// One end of the axis.
    pub a: Vec3,
    /// The other end (equal to `a` for a sphere or a core along `lateral` only).
    pub b: Vec3,
    /// The unit direction across the axis along which the core widens, perpendicular to
    /// `b - a` ([`BodyObstacle::from_capsules`] makes it so).
    pub lateral: Vec3,
    /// Half the core's width along `lateral` (metres, 0 for a plain capsule).
    pub half_width: f32,
    /// Radius around the core (metres).
    pub radius: f32,
    /// The SMPL-X body joint whose bone (from its parent) the capsule covers, or the leaf it
    /// extends.
    pub joint: usize,
    /// Whether this is a leaf extension (hand, foot, skull) rather than a bone.
    pub extension: bool,
}

impl Capsule {
    /// The point of the core nearest to `p`.
    pub fn closest_core_point(&self, p: Vec3) -> Vec3 {
        let d = self.b - self.a;
        let l2 = d.length_squared();
        let s = if l2 > 0.0 { ((p - self.a).dot(d) / l2).clamp(0.0, 1.0) } else { 0.0 };
        // a negative or NaN half-width reads as 0 (`from_capsules` drops such capsules)
        let w = self.half_width.max(0.0);
        let u = (p - self.a).dot(self.lateral).clamp(-w, w);
        self.a + d * s + self.lateral * u
    }

    /// Signed distance of `p` to the capsule (negative inside).
    pub fn signed_distance(&self, p: Vec3) -> f32 {
        (p - self.closest_core_point(p)).length() - self.radius
    }
}

/// Capsules per group: one SSE register of lanes.
const LANES: usize = 4;

/// Groups of capsules an obstacle holds.
const GROUPS: usize = MAX_CAPSULES / LANES;

/// Four capsules, structure-of-arrays, so that one query tests them in a few SIMD instructions.
#[derive(Debug, Clone, Copy)]
struct Group {
    ax: [f32; LANES],
    ay: [f32; LANES],
    az: [f32; LANES],
    dx: [f32; LANES],
    dy: [f32; LANES],
    dz: [f32; LANES],
    /// 1 / |b - a|^2, 0 for a sphere.
    inv_len2: [f32; LANES],
    lx: [f32; LANES],
    ly: [f32; LANES],
    lz: [f32; LANES],
    half_width: [f32; LANES],
    radius: [f32; LANES],
    /// The index into `capsules` of each lane (unused lanes: none, their start is [`FAR`]).
    capsule: [u8; LANES],
}

impl Group {
    const EMPTY: Group = Group {
        ax: [FAR; LANES],
        ay: [FAR; LANES],
        az: [FAR; LANES],
        dx: [0.0; LANES],
        dy: [0.0; LANES],
        dz: [0.0; LANES],
        inv_len2: [0.0; LANES],
        lx: [0.0; LANES],
        ly: [0.0; LANES],
        lz: [0.0; LANES],
        half_width: [0.0; LANES],
        radius: [0.0; LANES],
        capsule: [0; LANES],
    };

    /// The signed distance of `p` to each lane's capsule (glam's `Vec4` is one SSE register:
    /// the loop over lanes written out as scalars does not vectorise).
    #[inline(always)]
    fn distances(&self, p: Vec3) -> Vec4 {
        let v = Vec4::from_array;
        let (dx, dy, dz) = (v(self.dx), v(self.dy), v(self.dz));
        let (lx, ly, lz) = (v(self.lx), v(self.ly), v(self.lz));
        let px = Vec4::splat(p.x) - v(self.ax);
        let py = Vec4::splat(p.y) - v(self.ay);
        let pz = Vec4::splat(p.z) - v(self.az);
        let s = ((px * dx + py * dy + pz * dz) * v(self.inv_len2)).max(Vec4::ZERO).min(Vec4::ONE);
        let w = v(self.half_width);
        let u = (px * lx + py * ly + pz * lz).max(-w).min(w);
        let qx = px - s * dx - u * lx;
        let qy = py - s * dy - u * ly;
        let qz = pz - s * dz - u * lz;
        sqrt4(qx * qx + qy * qy + qz * qz) - v(self.radius)
    }
}

impl Group {
    /// Replaces `best` (capsule index, distance) by a lane of this group that is nearer.
    #[inline(always)]
    fn improve(&self, p: Vec3, best: &mut (u8, f32)) {
        let d = self.distances(p).to_array();
        for (&di, &capsule) in d.iter().zip(&self.capsule) {
            if di < best.1 {
                *best = (capsule, di);
            }
        }
    }
}

/// Lane-wise square root (LLVM makes it one `sqrtps`).
#[inline(always)]
fn sqrt4(x: Vec4) -> Vec4 {
    x.sqrt()
}

/// A placed body as an obstacle: a union of capsules along its bones. The capsules are stored
/// in groups of four neighbours, each group with a bounding sphere, so that a query tests the
/// spheres (a few SIMD instructions), then only the groups that can hold the nearest capsule
/// (about 2.6 kB of plain data; build one per placed body and share it by reference).
#[derive(Debug, Clone)]
pub struct BodyObstacle {
    capsules: Vec<Capsule>,
    groups: [Group; GROUPS],
    /// Bounding spheres of the groups (an empty group's lies at [`FAR`]).
    gx: [f32; GROUPS],
    gy: [f32; GROUPS],
    gz: [f32; GROUPS],
    gr: [f32; GROUPS],
    /// Bounding boxes of the groups (an empty group's lies at [`FAR`]).
    bx0: [f32; GROUPS],
    by0: [f32; GROUPS],
    bz0: [f32; GROUPS],
    bx1: [f32; GROUPS],
    by1: [f32; GROUPS],
    bz1: [f32; GROUPS],
    lo: Vec3,
    hi: Vec3,
}

impl BodyObstacle {
    /// The obstacle of a posed body with the default [`FitSettings`]: `posed` is
    /// `body.pose(params)` for some `params` whose shape is `betas`; the capsules are decided on
    /// the T-pose of that shape ([`CapsuleFit`]). Costs one more posing and some 10 ms; to make
    /// many obstacles of one body and shape, keep a [`CapsuleFit`].
    pub fn from_posed(
        body: &dyn Body,
        betas: &[f32],
        posed: &PosedBody,
    ) -> Result<Self, ObstacleError> {
        CapsuleFit::new(body, betas, &FitSettings::default())?.obstacle(posed)
    }

    /// The obstacle of `body.pose(params)` ([`Self::from_posed`] posing it first).
    pub fn from_body(body: &dyn Body, params: &BodyParams) -> Result<Self, ObstacleError> {
        Self::from_posed(body, &params.betas, &body.pose(params)?)
    }

    /// The obstacle of a posed body without its rig: the capsules are decided on the pose
    /// itself, so a hand resting on a thigh may take thigh vertices into its capsule (fatter
    /// than [`Self::from_posed`], which decides on the T-pose; prefer that one where the body is
    /// at hand).
    pub fn from_posed_alone(
        posed: &PosedBody,
        settings: &FitSettings,
    ) -> Result<Self, ObstacleError> {
        CapsuleFit::from_rest(posed, settings)?.obstacle(posed)
    }

    /// An obstacle made of the given capsules (at most [`MAX_CAPSULES`]; the rest are dropped,
    /// as are capsules with a non-finite number or a negative radius or half-width). Each
    /// lateral is made a unit vector perpendicular to its axis (a capsule whose lateral cannot
    /// be gets a zero half-width).
    pub fn from_capsules(capsules: Vec<Capsule>) -> Self {
        let mut capsules: Vec<Capsule> = capsules
            .into_iter()
            .filter(|c| {
                c.a.is_finite()
                    && c.b.is_finite()
                    && c.lateral.is_finite()
                    && c.radius.is_finite()
                    && c.radius >= 0.0
                    && c.half_width.is_finite()
                    && c.half_width >= 0.0
            })
            .map(|mut c| {
                // a sphere (a == b) has no axis to keep the lateral off
                let axis = (c.b - c.a).try_normalize().unwrap_or(Vec3::ZERO);
                match (c.lateral - axis * c.lateral.dot(axis)).try_normalize() {
                    Some(l) => c.lateral = l,
                    None => {
                        c.lateral = if axis == Vec3::ZERO {
                            Vec3::X
                        } else {
                            axis.any_orthonormal_vector()
                        };
                        c.half_width = 0.0;
                    }
                }
                c
            })
            .collect();
        capsules.truncate(MAX_CAPSULES);
        // neighbours together: a greedy chain from the first capsule to the nearest one left
        let centre = |c: &Capsule| 0.5 * (c.a + c.b);
        let mut order: Vec<usize> = Vec::with_capacity(capsules.len());
        let mut left: Vec<usize> = (0..capsules.len()).collect();
        while !left.is_empty() {
            let from = order.last().map(|&i| centre(&capsules[i]));
            let k = match from {
                None => 0,
                Some(f) => (0..left.len())
                    .min_by(|&x, &y| {
                        let dx = centre(&capsules[left[x]]).distance_squared(f);
                        let dy = centre(&capsules[left[y]]).distance_squared(f);
                        dx.total_cmp(&dy)
                    })
                    .unwrap_or(0),
            };
            order.push(left.remove(k));
        }
        let mut o = Self {
            capsules: Vec::new(),
            groups: [Group::EMPTY; GROUPS],
            gx: [FAR; GROUPS],
            gy: [FAR; GROUPS],
            gz: [FAR; GROUPS],
            gr: [0.0; GROUPS],
            bx0: [FAR; GROUPS],
            by0: [FAR; GROUPS],
            bz0: [FAR; GROUPS],
            bx1: [FAR; GROUPS],
            by1: [FAR; GROUPS],
            bz1: [FAR; GROUPS],
            lo: Vec3::splat(f32::INFINITY),
            hi: Vec3::splat(f32::NEG_INFINITY),
        };
        let corners = |c: &Capsule| {
            let w = c.lateral * c.half_width;
            [c.a - w, c.a + w, c.b - w, c.b + w]
        };
        for (g, chunk) in order.chunks(LANES).enumerate() {
            let group = &mut o.groups[g];
            let (mut glo, mut ghi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
            for (lane, &ci) in chunk.iter().enumerate() {
                let c = &capsules[ci];
                let d = c.b - c.a;
                let l2 = d.length_squared();
                (group.ax[lane], group.ay[lane], group.az[lane]) = (c.a.x, c.a.y, c.a.z);
                (group.dx[lane], group.dy[lane], group.dz[lane]) = (d.x, d.y, d.z);
                group.inv_len2[lane] = if l2 > 0.0 { 1.0 / l2 } else { 0.0 };
                (group.lx[lane], group.ly[lane], group.lz[lane]) =
                    (c.lateral.x, c.lateral.y, c.lateral.z);
                group.half_width[lane] = c.half_width;
                group.radius[lane] = c.radius;
                group.capsule[lane] = ci as u8;
                for k in corners(c) {
                    glo = glo.min(k - Vec3::splat(c.radius));
                    ghi = ghi.max(k + Vec3::splat(c.radius));
                }
            }
            // the sphere about the group's box centre holding every capsule: its farthest core
            // corner plus its radius (the core is the corners' convex hull)
            let mid = 0.5 * (glo + ghi);
            let reach = chunk
                .iter()
                .map(|&ci| {
                    let c = &capsules[ci];
                    corners(c).iter().map(|k| k.distance(mid)).fold(0.0f32, f32::max) + c.radius
                })
                .fold(0.0f32, f32::max);
            (o.gx[g], o.gy[g], o.gz[g], o.gr[g]) = (mid.x, mid.y, mid.z, reach);
            (o.bx0[g], o.by0[g], o.bz0[g]) = (glo.x, glo.y, glo.z);
            (o.bx1[g], o.by1[g], o.bz1[g]) = (ghi.x, ghi.y, ghi.z);
            o.lo = o.lo.min(glo);
            o.hi = o.hi.max(ghi);
        }
        o.capsules = capsules;
        o
    }

    /// The capsules: as fitted, the bones' pieces first (in SMPL-X order of their end joint, from
    /// the parent's end), then the leaf extensions.
    pub fn capsules(&self) -> &[Capsule] {
        &self.capsules
    }

    /// The bounding box of the capsules (min, max); inverted (min = +inf) when there are none.
    pub fn aabb(&self) -> (Vec3, Vec3) {
        (self.lo, self.hi)
    }

    /// The distance from `p` to the bounding box (0 inside it): a lower bound of
    /// [`Self::signed_distance`] wherever that is positive.
    pub fn box_distance(&self, p: Vec3) -> f32 {
        (self.lo - p).max(p - self.hi).max(Vec3::ZERO).length()
    }

    /// Whether the box `lo..hi` (say, the bounding box of the body being placed) grown by
    /// `margin` overlaps this obstacle's bounding box; when it does not, no point of the box is
    /// within `margin` of the obstacle and a caller can skip it.
    pub fn may_touch(&self, lo: Vec3, hi: Vec3, margin: f32) -> bool {
        (lo - Vec3::splat(margin)).cmple(self.hi).all()
            && (hi + Vec3::splat(margin)).cmpge(self.lo).all()
    }

    /// The capsule nearest to `p` (or holding it deepest; one of them where several are equally
    /// near) and its signed distance, if that is below `limit`. `p` must be finite. Groups whose
    /// bound (their box, or their sphere, whichever is tighter) is not below the best distance
    /// so far are skipped.
    #[inline]
    fn nearest_capsule_below(&self, p: Vec3, limit: f32) -> Option<(usize, f32)> {
        let mut bound = [0.0f32; GROUPS];
        let (x, y, z) = (Vec4::splat(p.x), Vec4::splat(p.y), Vec4::splat(p.z));
        for (k, out) in bound.chunks_exact_mut(LANES).enumerate() {
            let v = |a: &[f32; GROUPS]| Vec4::from_slice(&a[k * LANES..]);
            let (ex, ey, ez) = (x - v(&self.gx), y - v(&self.gy), z - v(&self.gz));
            let sphere = sqrt4(ex * ex + ey * ey + ez * ez) - v(&self.gr);
            let bx = (v(&self.bx0) - x).max(x - v(&self.bx1)).max(Vec4::ZERO);
            let by = (v(&self.by0) - y).max(y - v(&self.by1)).max(Vec4::ZERO);
            let bz = (v(&self.bz0) - z).max(z - v(&self.bz1)).max(Vec4::ZERO);
            let boxed = sqrt4(bx * bx + by * by + bz * bz);
            // the box bounds only what lies outside it; the sphere's bound holds everywhere
            let b = Vec4::select(boxed.cmpgt(Vec4::ZERO), sphere.max(boxed), sphere);
            out.copy_from_slice(&b.to_array());
        }
        let mut first = 0;
        for g in 1..GROUPS {
            if bound[g] < bound[first] {
                first = g;
            }
        }
        let mut best = (u8::MAX, limit);
        if bound[first] < best.1 {
            self.groups[first].improve(p, &mut best);
        }
        for (g, &lb) in bound.iter().enumerate() {
            if g != first && lb < best.1 {
                self.groups[g].improve(p, &mut best);
            }
        }
        (best.0 != u8::MAX).then_some((best.0 as usize, best.1))
    }

    /// The signed distance from `p` to the union of the capsules (metres, negative inside) and
    /// its gradient (unit, pointing outwards).
    ///
    /// Outside the capsules the distance is exact (the minimum of each capsule's exact
    /// distance); inside it is minus the depth in the capsule that holds `p` deepest, a bound on
    /// the exact depth in the union. The distance is continuous (1-Lipschitz); the gradient is
    /// that of the nearest capsule, so it jumps where two capsules are equally near (as the exact
    /// field's does on its medial axis). On a capsule's core the gradient is a fixed direction
    /// across it. A non-finite `p` gives `(NaN, Vec3::ZERO)`; an obstacle without capsules gives
    /// `(+inf, Vec3::ZERO)`. Allocates nothing.
    #[inline]
    pub fn signed_distance(&self, p: Vec3) -> (f32, Vec3) {
        if !p.is_finite() {
            return (f32::NAN, Vec3::ZERO);
        }
        if self.capsules.is_empty() {
            return (f32::INFINITY, Vec3::ZERO);
        }
        match self.nearest_capsule_below(p, f32::INFINITY) {
            Some((i, d)) => (d, self.gradient(i, p)),
            // every distance overflowed f32
            None => (f32::INFINITY, Vec3::ZERO),
        }
    }

    /// [`Self::signed_distance`] capped at `cap`: `(min(d, cap), gradient)`, with a zero
    /// gradient where `d >= cap`. Points farther than `cap` from the bounding box return at
    /// once, and only the capsules that may be nearer than `cap` are tested, so a
    /// small cap (a penalty that only needs `d < 0`, say: `cap = 0`) is several times cheaper
    /// than the full field. Still continuous in `p`.
    #[inline]
    pub fn signed_distance_capped(&self, p: Vec3, cap: f32) -> (f32, Vec3) {
        if !p.is_finite() {
            return (f32::NAN, Vec3::ZERO);
        }
        // strictly beyond, and never inside the box: at cap <= 0 every point of the box must
        // still be tested (outside it the distance is positive)
        if self.box_distance(p) > cap.max(0.0) {
            return (cap, Vec3::ZERO);
        }
        match self.nearest_capsule_below(p, cap) {
            Some((i, d)) => (d, self.gradient(i, p)),
            None => (cap, Vec3::ZERO),
        }
    }

    /// The outward unit gradient of capsule `i` at `p`.
    #[inline]
    fn gradient(&self, i: usize, p: Vec3) -> Vec3 {
        let c = &self.capsules[i];
        let q = p - c.closest_core_point(p);
        q.try_normalize().unwrap_or_else(|| {
            // on the core: its normal, or any direction across a segment
            let d = c.b - c.a;
            let n = if c.half_width > 0.0 { d.cross(c.lateral).try_normalize() } else { None };
            n.unwrap_or_else(|| if d == Vec3::ZERO { Vec3::Y } else { d.any_orthonormal_vector() })
        })
    }
}

/// How many of `vertices` lie deeper than `tolerance` (metres; a negative or NaN one reads as
/// 0) inside the capsules of `other`: `other.signed_distance(v) < -tolerance`. Non-finite
/// vertices do not count.
pub fn penetrating_vertices(vertices: &[Vec3], other: &BodyObstacle, tolerance: f32) -> usize {
    let depth = -tolerance.max(0.0);
    vertices.iter().filter(|&&v| other.signed_distance_capped(v, depth).0 < depth).count()
}
