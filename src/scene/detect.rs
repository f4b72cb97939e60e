//! The file's up axis and units, detected from its geometry before any conversion, for what
//! [`ImportOptions`](super::ImportOptions) leaves open.
//!
//! **Up axis**. Floors, ceilings, seats, beds and table tops are level: the up axis is the one
//! along which most level area faces. A triangle is level along an axis when it faces within
//! about 25 degrees of it (normals' signs are not consulted: real files flip them). The level
//! area of furniture counts twice: along a horizontal axis a room's walls, and along the up
//! axis its floor and ceiling, are alike, and furniture, mostly level, tells them apart. It is
//! the level area away from both ends (the [`FLOOR_BAND`]s) in [`SLICES`] of the extent that
//! are no plane across the scene (covering [`SHELL_COVER`] of the footprint: a thick wall's
//! inner face). Z is taken for up only when the scene
//! is not flat along Z and
//! - reading it z-up gives a floor: flat triangles (within about 18 degrees) in the bottom
//!   [`FLOOR_BAND`] along Z cover at least [`FLOOR_COVER`] of the footprint in X and Y; and
//! - Z's level area is at least [`UP_RATIO`] times Y's and no less than X's, and so is Z's
//!   furniture area, which must not be nil (a closed box, a room's empty shell, a wardrobe,
//!   has faces that tell nothing, and a tall thin one must not be laid down); or, for a room
//!   open at the top (the scans of PROX and ScanNet, a room without its ceiling) that is closed
//!   at both ends along Y (walls) and open at the top along Z, Z's level area and furniture
//!   area merely more than Y's. A room open at the top along Y and closed along Z is y-up
//!   whatever its areas.
//!
//! Anything else stays y-up (glTF's own frame, and what most exporters write): a scene flat
//! along Z (a floor alone, or a wall alone: as likely either), a lone z-up chair (whose seat and
//! back face along Z and Y alike), a standing person (whose front faces along Z), neither with
//! a floor, a tall thin box, an empty closed room.
//!
//! **Units** ([`unit_scale`]), from the scene's largest extent `across` and its extent along the
//! up axis `height`, in file units. Rooms are 2-60 m across and 2-15 m tall, furniture 0.3-2.5 m.
//! - `across` < [`METRIC_ACROSS`] and `height` < [`METRIC_HEIGHT`]: metres (1.0). Every plausible
//!   metric scene lands here (a 0.45 m stool, a 2 m room, a 60 x 40 m floor), so none is
//!   rescaled.
//! - `height` under 20 (a flat scene: a floor alone, a rug): centimetres below 1000 across,
//!   millimetres up to 100 000.
//! - `height` 20-400: centimetres (furniture of 20 cm to 4 m, rooms up to 4 m tall), up to
//!   10 000 across.
//! - `height` 400-1500: centimetres when at least four times as wide as tall (a hall 4-15 m
//!   tall), else millimetres (furniture 0.4-1.5 m: chairs, tables, sofas).
//! - `height` 1500-30 000: millimetres, up to 100 000 across.
//! - Anything else: no reading is plausible; the scene keeps its units (and warns).
//!
//! Low, wide millimetre pieces (a 450 mm bench) read as centimetres: pass the scale for them.

use super::{FrameApplied, RawPart, UpAxis};
use glam::Vec3;

/// How much more area must be level along Z than along Y for a file to be read z-up.
pub const UP_RATIO: f64 = 1.5;

/// The bottom (and top) share of a scene's extent along a candidate up axis where its floor
/// (and ceiling) lies.
pub const FLOOR_BAND: f32 = 0.05;

/// The least share of the footprint a floor covers to confirm an up axis (or a ceiling, or a
/// wall at a horizontal axis' end, to close the scene there).
pub const FLOOR_COVER: f64 = 0.3;

/// How many slices the level area along an axis is summed in, to tell furniture from planes
/// across the scene: a slice whose level area covers more than [`SHELL_COVER`] of the
/// footprint holds a floor, a ceiling, a wall or a thick wall's inner face, not furniture.
pub const SLICES: usize = 50;

/// The least share of the footprint a slice's level area covers to be a plane across the scene.
pub const SHELL_COVER: f64 = 0.5;

/// The most share of the footprint flat triangles at the top cover in a scene open at the top.
pub const OPEN_COVER: f64 = 0.1;

/// A scene under this many units across (and under [`METRIC_HEIGHT`] tall) is read as metres.
pub const METRIC_ACROSS: f32 = 100.0;

/// A scene under this many units tall (and under [`METRIC_ACROSS`] across) is read as metres.
pub const METRIC_HEIGHT: f32 = 30.0;

/// What the geometry says about its frame, in the file's own axes and units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Measures {
    /// The low corner of the triangles' bounds.
    pub lo: Vec3,
    /// The high corner of the triangles' bounds.
    pub hi: Vec3,
    /// Per axis (x, y, z): the area of the triangles level along it (facing along the axis).
    pub level: [f64; 3],
    /// Per axis: the part of `level` that is furniture's: away from both ends (the
    /// [`FLOOR_BAND`]s), in [`SLICES`] that are no plane across the scene.
    pub interior: [f64; 3],
    /// Per axis: the share of the footprint across the other two axes that flat triangles in
    /// the bottom [`FLOOR_BAND`] along this axis cover.
    pub floor_cover: [f64; 3],
    /// Per axis: the same share for the top band.
    pub top_cover: [f64; 3],
}

impl Measures {
    /// Measures the parts' triangles; triangles with an index out of range or a non-finite
    /// corner are left out (the import refuses them afterwards). `None` when none is left.
    pub(crate) fn of(raw: &[RawPart]) -> Option<Self> {
        let corners = |v: &[Vec3], t: &[u32; 3]| -> Option<[Vec3; 3]> {
            let c = [*v.get(t[0] as usize)?, *v.get(t[1] as usize)?, *v.get(t[2] as usize)?];
            c.iter().all(|p| p.is_finite()).then_some(c)
        };
        let (mut lo, mut hi) = (Vec3::MAX, Vec3::MIN);
        for p in raw {
            for t in &p.triangles {
                if let Some(c) = corners(&p.vertices, t) {
                    for p in c {
                        lo = lo.min(p);
                        hi = hi.max(p);
                    }
                }
            }
        }
        if lo.x > hi.x {
            return None;
        }
        // in f64: extents of 1e30 units must not overflow into infinities
        let ext = [0, 1, 2].map(|k| f64::from(hi[k]) - f64::from(lo[k]));
        let mut level = [0.0f64; 3];
        let mut slices = [[0.0f64; SLICES]; 3];
        let mut floor = [0.0f64; 3];
        let mut top = [0.0f64; 3];
        for p in raw {
            for t in &p.triangles {
                let Some([a, b, c]) = corners(&p.vertices, t) else { continue };
                let [a, b, c] = [a, b, c].map(|p| p.as_dvec3());
                let n = (b - a).cross(c - a);
                let len = n.length();
                if !(len > 0.0 && len.is_finite()) {
                    continue;
                }
                let centre = (a + b + c) / 3.0;
                for k in 0..3 {
                    let along = n[k].abs();
                    let band = f64::from(FLOOR_BAND) * ext[k];
                    let low = centre[k] - f64::from(lo[k]) <= band;
                    let high = f64::from(hi[k]) - centre[k] <= band;
                    if along > 0.9 * len {
                        level[k] += 0.5 * len;
                        if !low && !high {
                            let at = (centre[k] - f64::from(lo[k])) / ext[k] * SLICES as f64;
                            slices[k][(at.max(0.0) as usize).min(SLICES - 1)] += 0.5 * len;
                        }
                    }
                    if along > 0.95 * len {
                        if low {
                            floor[k] += 0.5 * len;
                        } else if high {
                            top[k] += 0.5 * len;
                        }
                    }
                }
            }
        }
        let footprint = |k: usize| ext[(k + 1) % 3] * ext[(k + 2) % 3];
        let cover = |area: [f64; 3]| {
            [0, 1, 2].map(|k| if footprint(k) > 0.0 { area[k] / footprint(k) } else { 0.0 })
        };
        let interior = [0, 1, 2]
            .map(|k| slices[k].iter().filter(|a| **a < SHELL_COVER * footprint(k)).sum::<f64>());
        Some(Self { lo, hi, level, interior, floor_cover: cover(floor), top_cover: cover(top) })
    }
}

/// The up axis the measures say, with the reason when it is Z (see the module docs); `Y` when
/// nothing says otherwise.
pub(crate) fn up_axis(m: &Measures) -> (UpAxis, Option<String>) {
    let [x, y, z] = [0, 1, 2].map(|k| m.level[k] + m.interior[k]);
    let inside = m.interior;
    let closed = |k: usize| m.floor_cover[k] >= FLOOR_COVER && m.top_cover[k] >= FLOOR_COVER;
    let open_top = |k: usize| m.floor_cover[k] >= FLOOR_COVER && m.top_cover[k] <= OPEN_COVER;
    // a scene flat along Z is a floor alone or a wall alone: as likely either, it stays
    let ext = m.hi - m.lo;
    let flat = ext.z < FLOOR_BAND * ext.x.max(ext.y);
    // so is a room open at the top along Y with its walls along Z
    let z_up = if flat || (open_top(1) && closed(2)) {
        false
    } else if open_top(2) && closed(1) {
        z > y && z >= x && inside[2] > inside[1]
    } else {
        m.floor_cover[2] >= FLOOR_COVER
            && z > 0.0
            && z >= UP_RATIO * y
            && z >= x
            && inside[2] >= UP_RATIO * inside[1]
            && inside[2] > 0.0
    };
    if z_up {
        let why = format!(
            "{:.0}% of the level area faces along Z, with a floor at the bottom",
            100.0 * m.level[2] / m.level.iter().sum::<f64>()
        );
        (UpAxis::Z, Some(why))
    } else {
        (UpAxis::Y, None)
    }
}

/// The factor into metres of a scene `across` units at its widest and `height` units tall
/// (see the module docs): 1.0 for a plausible metric scene, 0.01 or 0.001, or `None` where no
/// reading is plausible.
pub fn unit_scale(across: f32, height: f32) -> Option<f32> {
    if !(across.is_finite() && height.is_finite() && across >= 0.0 && height >= 0.0) {
        return None;
    }
    let (cm, mm) = (Some(0.01), Some(0.001));
    if across < METRIC_ACROSS && height < METRIC_HEIGHT {
        Some(1.0)
    } else if height < 20.0 {
        if across < 1000.0 {
            cm
        } else if across <= 100_000.0 {
            mm
        } else {
            None
        }
    } else if height <= 400.0 {
        if across <= 10_000.0 { cm } else { None }
    } else if height <= 1500.0 {
        if across >= 4.0 * height && across <= 10_000.0 { cm } else { mm }
    } else if height <= 30_000.0 && across <= 100_000.0 {
        mm
    } else {
        None
    }
}

/// The frame to read `raw` in: `up` and `scale` where given, else detected; and a warning for
/// each thing detected that changes the file's coordinates.
pub(crate) fn frame(
    raw: &[RawPart],
    up: Option<UpAxis>,
    scale: Option<f32>,
) -> (FrameApplied, Vec<String>) {
    let mut applied = FrameApplied {
        up: up.unwrap_or(UpAxis::Y),
        scale: scale.unwrap_or(1.0),
        up_detected: up.is_none(),
        scale_detected: scale.is_none(),
    };
    let mut warnings = Vec::new();
    if up.is_some() && scale.is_some() {
        return (applied, warnings);
    }
    let Some(m) = Measures::of(raw) else { return (applied, warnings) };
    if up.is_none() {
        let (axis, why) = up_axis(&m);
        applied.up = axis;
        if let Some(why) = why {
            warnings.push(format!(
                "detected z-up ({why}): turned to y-up; pass --up y to keep the file's axes"
            ));
        }
    }
    if scale.is_none() {
        let ext = m.hi - m.lo;
        let height = match applied.up {
            UpAxis::Y => ext.y,
            UpAxis::Z => ext.z,
        };
        let across = ext.max_element();
        if let Some(s) = unit_scale(across, height) {
            applied.scale = s;
            if s != 1.0 {
                let unit = if s == 0.01 { "centimetres" } else { "millimetres" };
                warnings.push(format!(
                    "detected {unit} (the scene is {across:.0} units across and {height:.0} \
                     tall): scaled by {s}; pass --scale 1 to keep the file's units"
                ));
            }
        }
    }
    (applied, warnings)
}
