//! Which side of a surface is its back: the side of a seat where a backrest rises, the end of
//! a bed where the pillows lie or the headboard stands. Found with horizontal rays and the
//! column hits, so that names are not needed.

use super::columns::Columns;
use super::regions::Region;
use crate::bvh::TriangleBvh;
use crate::scene::Scene;
use crate::scene::labels::class_id;
use glam::{Vec2, Vec3};

/// Heights above a seat where a backrest is looked for (metres). A backrest rises through all
/// of them (a sofa's back is about 0.4 m above its cushions); an armrest (0.1-0.3 m) or the edge
/// of a table pushed up to a chair meets one or two.
pub const BACKREST_PROBES: [f32; 3] = [0.2, 0.3, 0.4];

/// Lateral offsets of the probe rays, in shares of the side's half length: five, so that a
/// back of slats or spindles still stops most of them.
const ACROSS: [f32; 5] = [-0.6, -0.3, 0.0, 0.3, 0.6];

/// The share of probe rays that must meet something for a side to count as a backrest.
pub const BACKREST_SHARE: f32 = 0.6;

/// How far past a seat's edge a backrest may stand (metres): it is part of the seat's frame.
pub const BACKREST_GAP: f32 = 0.12;

/// What a ray may meet to count: anything but the room's shell (a stool against a wall has no
/// backrest of its own; its sitter may face any way).
struct Probe<'a> {
    bvh: &'a TriangleBvh,
    scene: &'a Scene,
    shell: Vec<u8>,
}

impl<'a> Probe<'a> {
    fn new(bvh: &'a TriangleBvh, scene: &'a Scene) -> Self {
        let shell = ["wall", "floor", "ceiling", "window", "door", "curtain", "blinds"]
            .iter()
            .filter_map(|c| class_id(c))
            .collect();
        Probe { bvh, scene, shell }
    }
}

#[allow(clippy::too_many_arguments, reason = "the probe's geometry, named at each call")]
fn rays_hitting(
    probe: &Probe,
    region: &Region,
    dir: Vec2,
    across: Vec2,
    reach: f32,
    spread: f32,
    heights: &[f32],
    from: f32,
    gap: f32,
) -> usize {
    let mut hits = 0;
    for &h in heights {
        for s in ACROSS {
            let o = region.centre + across * (s * spread);
            let origin = Vec3::new(o.x, region.height + h, o.y);
            let hit = probe.bvh.ray_cast(origin, Vec3::new(dir.x, 0.0, dir.y), reach + gap);
            if let Some(hit) = hit
                && hit.t >= from
                && !probe.shell.contains(&probe.scene.triangle_label(hit.triangle as usize))
            {
                hits += 1;
            }
        }
    }
    hits
}

/// The four sides of a surface: (outward direction, half extent along it, the axis across it,
/// half extent across).
fn sides(region: &Region) -> [(Vec2, f32, Vec2, f32); 4] {
    let [a, b] = region.axes;
    let [ha, hb] = region.half;
    [(a, ha, b, hb), (-a, ha, b, hb), (b, hb, a, ha), (-b, hb, a, ha)]
}

/// The direction (unit, x-z) from a seat's centre towards its backrest, if one rises behind it.
/// The room's shell (walls, windows, doors) is no backrest.
pub fn backrest(bvh: &TriangleBvh, scene: &Scene, seat: &Region) -> Option<Vec2> {
    let probe = Probe::new(bvh, scene);
    let probes = BACKREST_PROBES.len() * ACROSS.len();
    let mut best: Option<(f32, Vec2)> = None;
    for (dir, reach, across, spread) in sides(seat) {
        let n = rays_hitting(
            &probe,
            seat,
            dir,
            across,
            reach,
            spread,
            &BACKREST_PROBES,
            0.3 * reach,
            BACKREST_GAP,
        );
        let share = n as f32 / probes as f32;
        // among equal shares the longer side wins: a sofa's back, not its arms
        let score = share + 0.01 * spread;
        if share >= BACKREST_SHARE && best.is_none_or(|(s, _)| score > s) {
            best = Some((score, dir));
        }
    }
    best.map(|(_, d)| d)
}

/// The side of a bed (or a sofa used as one) where the head goes, as a unit direction from its
/// centre along one of its axes: the side with most of the pillows on it, else the side with the
/// taller board; `None` when neither tells (a sofa with two equal arms). All four sides are
/// looked at, since a double bed can be as wide as it is long. `top` is the height of the
/// mattress (the region's own samples may include the pillows').
pub fn head_end(
    columns: &Columns,
    bvh: &TriangleBvh,
    scene: &Scene,
    bed: &Region,
    top: f32,
) -> Option<Vec2> {
    // pillows: surfaces a little above the bed's top inside its outline, by side
    let sides = sides(bed);
    let mut pillow = [0.0f32; 4];
    for (c, hits) in columns.hits.iter().enumerate() {
        let p = Vec2::from(columns.centre(c)) - bed.centre;
        let (u, v) = (p.dot(bed.axes[0]), p.dot(bed.axes[1]));
        if u.abs() > bed.half[0] || v.abs() > bed.half[1] {
            continue;
        }
        if hits.iter().any(|h| (0.04..=0.35).contains(&(h.y - top))) {
            for (k, (dir, reach, ..)) in sides.iter().enumerate() {
                if p.dot(*dir) >= 0.4 * reach {
                    pillow[k] += columns.step * columns.step;
                }
            }
        }
    }
    let total: f32 = pillow.iter().sum();
    let (best, &most) = pillow.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
    let second =
        pillow.iter().enumerate().filter(|(k, _)| *k != best).map(|(_, &x)| x).fold(0.0, f32::max);
    if total >= 0.04 && most >= 2.0 * second {
        return Some(sides[best].0);
    }
    // boards: what rises at each end of the long axis above the top (walls count: a bed's
    // head is often against one)
    let probe = Probe { bvh, scene, shell: Vec::new() };
    let heights = [0.15f32, 0.3, 0.5];
    let board = |k: usize| {
        let (dir, reach, across, spread) = sides[k];
        rays_hitting(&probe, bed, dir, across, reach, spread, &heights, 0.6 * reach, 0.25)
    };
    let (plus, minus) = (board(0), board(1));
    if plus >= minus + 3 {
        Some(sides[0].0)
    } else if minus >= plus + 3 {
        Some(sides[1].0)
    } else {
        None
    }
}
