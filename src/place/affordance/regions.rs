//! Level surfaces grown from the column hits: neighbouring columns whose hits lie within a few
//! centimetres of each other belong to one surface (a sofa's cushions and its seat frame
//! together, a mattress with its sheet), and each surface gets its height, area and principal
//! axes.

use super::columns::Columns;
use glam::Vec2;

/// The largest height step between neighbouring columns of one surface (metres): a cushion's
/// slope passes, the step from a seat up to an armrest does not.
pub const STEP: f32 = 0.035;

/// Columns a surface bridges where its class is the same on both sides: the seams between a
/// sofa's seat cushions (up to 10 cm) join them into one seat.
pub const SEAM: usize = 2;

/// A connected level surface.
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    /// `(column, hit index)` of every sample.
    pub samples: Vec<(usize, usize)>,
    /// Mean height (metres).
    pub height: f32,
    /// Area (m²): samples times the column cell.
    pub area: f32,
    /// Centre of the extents along the axes, in x and z.
    pub centre: Vec2,
    /// The long axis (unit, x-z) and the short one (its perpendicular).
    pub axes: [Vec2; 2],
    /// Half extents along the axes (the long one first).
    pub half: [f32; 2],
    /// Sample counts per class, the most first.
    pub labels: Vec<(u8, usize)>,
    /// Sample counts per scene part, the most first.
    pub parts: Vec<(u32, usize)>,
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        parent[i as usize] = parent[parent[i as usize] as usize];
        i = parent[i as usize];
    }
    i
}

/// Grows the regions; returns them and, per column, the region of each of its hits.
pub fn grow(columns: &Columns) -> (Vec<Region>, Vec<Vec<u32>>) {
    let mut first = Vec::with_capacity(columns.hits.len() + 1);
    let mut total = 0u32;
    for h in &columns.hits {
        first.push(total);
        total += h.len() as u32;
    }
    let mut parent: Vec<u32> = (0..total).collect();
    let (nx, nz) = (columns.nx, columns.nz);
    for iz in 0..nz {
        for ix in 0..nx {
            let c = ix + nx * iz;
            for k in 1..=SEAM + 1 {
                for (dx, dz) in [(k, 0), (0, k)] {
                    let (jx, jz) = (ix + dx, iz + dz);
                    if jx >= nx || jz >= nz {
                        continue;
                    }
                    let d = jx + nx * jz;
                    for (a, ha) in columns.hits[c].iter().enumerate() {
                        for (b, hb) in columns.hits[d].iter().enumerate() {
                            if (ha.y - hb.y).abs() <= STEP && (k == 1 || ha.label == hb.label) {
                                let ra = find(&mut parent, first[c] + a as u32);
                                let rb = find(&mut parent, first[d] + b as u32);
                                if ra != rb {
                                    parent[ra.max(rb) as usize] = ra.min(rb);
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    // number the roots in the order they are met, so the result does not depend on hashing
    let mut id_of_root = vec![u32::MAX; total as usize];
    let mut members: Vec<Vec<(usize, usize)>> = Vec::new();
    let mut of_hit: Vec<Vec<u32>> = Vec::with_capacity(columns.hits.len());
    for (c, h) in columns.hits.iter().enumerate() {
        let mut ids = Vec::with_capacity(h.len());
        for k in 0..h.len() {
            let r = find(&mut parent, first[c] + k as u32) as usize;
            if id_of_root[r] == u32::MAX {
                id_of_root[r] = members.len() as u32;
                members.push(Vec::new());
            }
            members[id_of_root[r] as usize].push((c, k));
            ids.push(id_of_root[r]);
        }
        of_hit.push(ids);
    }
    let cell = columns.step * columns.step;
    let regions = members.into_iter().map(|samples| stats(columns, samples, cell)).collect();
    (regions, of_hit)
}

fn counts<T: Copy + Ord>(items: impl Iterator<Item = T>) -> Vec<(T, usize)> {
    let mut m = std::collections::BTreeMap::new();
    for i in items {
        *m.entry(i).or_insert(0usize) += 1;
    }
    let mut v: Vec<(T, usize)> = m.into_iter().collect();
    v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    v
}

/// A region's figures from its samples (`cell`: the area one sample stands for).
pub fn stats(columns: &Columns, samples: Vec<(usize, usize)>, cell: f32) -> Region {
    let n = samples.len() as f32;
    let pts: Vec<Vec2> = samples.iter().map(|&(c, _)| Vec2::from(columns.centre(c))).collect();
    let mean = pts.iter().copied().sum::<Vec2>() / n;
    let height = samples.iter().map(|&(c, k)| columns.hits[c][k].y).sum::<f32>() / n;
    // the principal axes of the samples' spread
    let (mut sxx, mut sxz, mut szz) = (0.0f32, 0.0f32, 0.0f32);
    for p in &pts {
        let d = *p - mean;
        sxx += d.x * d.x;
        sxz += d.x * d.y;
        szz += d.y * d.y;
    }
    let angle = 0.5 * (2.0 * sxz).atan2(sxx - szz);
    let major = Vec2::new(angle.cos(), angle.sin());
    let minor = Vec2::new(-major.y, major.x);
    let (mut lo, mut hi) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
    for p in &pts {
        let q = Vec2::new((*p - mean).dot(major), (*p - mean).dot(minor));
        lo = lo.min(q);
        hi = hi.max(q);
    }
    // a sample stands for its whole cell
    let half = ((hi - lo) + Vec2::splat(columns.step)) / 2.0;
    let mid = (lo + hi) / 2.0;
    let centre = mean + major * mid.x + minor * mid.y;
    let (axes, half) = if half.x >= half.y {
        ([major, minor], [half.x, half.y])
    } else {
        ([minor, -major], [half.y, half.x])
    };
    let labels = counts(samples.iter().map(|&(c, k)| columns.hits[c][k].label));
    let parts = counts(samples.iter().map(|&(c, k)| columns.hits[c][k].part));
    Region { samples, height, area: n * cell, centre, axes, half, labels, parts }
}
