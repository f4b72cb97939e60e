//! The field's trilinear query: the value and its analytic gradient at a point, one point at a
//! time ([`Sdf::value_and_gradient`]) or many at a time ([`Sdf::values_and_gradients`]: a few
//! dozen lanes in plain arrays, cache lines prefetched ahead, compiled for AVX2 where the CPU
//! has it). Both share the steps of one query, so that they agree bit for bit.

use super::Sdf;
use super::grid::TiledGrid;
use glam::{UVec3, Vec3};

impl Sdf {
    /// Trilinear value and its analytic gradient at `p`, clamped to the grid's borders.
    /// [`Sdf::values_and_gradients`] gives the same numbers, bit for bit, for many points
    /// at a time, faster.
    #[inline]
    pub fn value_and_gradient(&self, p: Vec3) -> (f32, Vec3) {
        Query::new(self).one(p)
    }

    /// [`Sdf::value_and_gradient`] at every point of `points`, in order, into `out` (cleared
    /// first, so that a caller can keep one buffer).
    pub fn values_and_gradients_into(&self, points: &[Vec3], out: &mut Vec<(f32, Vec3)>) {
        // appended chunk by chunk: a buffer filled with zeros first would be written twice
        out.clear();
        out.reserve(points.len());
        self.batched(points, &mut |chunk| out.extend_from_slice(chunk));
    }

    /// [`Sdf::value`] at every point of `points`, in order, into `out` (as long as `points`):
    /// the batched query, for callers that keep a small buffer of their own (a candidate's
    /// score, a few dozen points at a time). Panics if `out` is shorter than `points`.
    pub fn values_into(&self, points: &[Vec3], out: &mut [f32]) {
        let mut k = 0;
        self.batched(points, &mut |chunk| {
            for &(v, _) in chunk {
                out[k] = v;
                k += 1;
            }
        });
    }

    /// The batched query, its results handed to `sink` in order, a chunk at a time.
    fn batched(&self, points: &[Vec3], sink: &mut Sink<'_>) {
        let q = Query::new(self);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above)
            unsafe { batch_avx2(&q, points, sink) };
            return;
        }
        batch(&q, points, sink);
    }

    /// [`Sdf::value_and_gradient`] at every point of `points`, in order.
    pub fn values_and_gradients(&self, points: &[Vec3]) -> Vec<(f32, Vec3)> {
        let mut out = Vec::new();
        self.values_and_gradients_into(points, &mut out);
        out
    }

    /// The trilinear value at `p` (clamped to the borders).
    pub fn value(&self, p: Vec3) -> f32 {
        self.value_and_gradient(p).0
    }
}

/// The batched query of [`Sdf::values_and_gradients_into`] compiled for AVX2: the same
/// operations in the same order (no fused multiply-adds: Rust does not contract), so the same
/// numbers, with 8-wide arithmetic where the baseline build has 4-wide.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn batch_avx2(q: &Query<'_>, points: &[Vec3], sink: &mut Sink<'_>) {
    batch(q, points, sink)
}

/// [`LANES`] points at a time, each step over all lanes in plain arrays: the compiler
/// vectorises the arithmetic, and the lanes' cell loads are independent, so their cache misses
/// overlap.
#[inline(always)]
fn batch(q: &Query<'_>, points: &[Vec3], sink: &mut Sink<'_>) {
    // Pipelined by AHEAD chunks: a chunk's cells are located and their cache lines
    // prefetched AHEAD chunks before its corners are loaded, so that far-apart points (a field
    // much larger than the cache) have several chunks' misses in flight.
    let n = points.len() / LANES;
    let chunk = |i: usize| &points[i * LANES..(i + 1) * LANES];
    // AHEAD chunks in flight and the one being finished, each in its own slot (no copies)
    let mut ring = [Lanes::EMPTY; AHEAD + 1];
    for (i, slot) in ring.iter_mut().enumerate().take(n.min(AHEAD)) {
        *slot = Lanes::locate(q, chunk(i));
        slot.prefetch(q);
    }
    for i in 0..n {
        if i + AHEAD < n {
            let slot = &mut ring[(i + AHEAD) % (AHEAD + 1)];
            *slot = Lanes::locate(q, chunk(i + AHEAD));
            slot.prefetch(q);
        }
        sink(&ring[i % (AHEAD + 1)].finish(q));
    }
    for p in &points[n * LANES..] {
        sink(&[q.one(*p)]);
    }
}

/// Points per step of the batched query. With [`AHEAD`], measured on scattered points
/// (BENCHMARKS.md, the section on the field in overlapping columns): 32 lanes 2 ahead was
/// fastest; 8 lanes 2 or 4 ahead, 16 lanes 1 or 2 ahead and 64 lanes 1 ahead were slower.
const LANES: usize = 32;

/// Chunks located and prefetched ahead of the one being finished ([`batch`]).
const AHEAD: usize = 2;

/// A bound on grid coordinates before the conversion to a cell: 2^30, far above any grid's
/// size (a field has at most [`super::MAX_POINTS`] points); the cell is clamped to the grid
/// after.
const CELL_LIMIT: f32 = (1u32 << 30) as f32;

/// A chunk of points located in the grid: grid coordinates, cells, and cells' first values.
#[derive(Clone, Copy)]
struct Lanes {
    g: [[f32; LANES]; 3],
    c: [[u32; LANES]; 3],
    base: [u32; LANES],
}

impl Lanes {
    /// A chunk before it is located.
    const EMPTY: Self = Self { g: [[0.0; LANES]; 3], c: [[0; LANES]; 3], base: [0; LANES] };

    #[inline(always)]
    fn locate(q: &Query<'_>, chunk: &[Vec3]) -> Self {
        let mut x = [[0.0f32; LANES]; 3];
        let mut g = [[0.0f32; LANES]; 3];
        let mut c = [[0u32; LANES]; 3];
        for a in 0..3 {
            for l in 0..LANES {
                x[a][l] = chunk[l][a];
            }
        }
        for a in 0..3 {
            for l in 0..LANES {
                g[a][l] = q.grid(x[a][l], a);
            }
        }
        for a in 0..3 {
            for l in 0..LANES {
                c[a][l] = q.cell(g[a][l], a);
            }
        }
        let mut base = [0u32; LANES];
        for l in 0..LANES {
            base[l] = q.base([c[0][l], c[1][l], c[2][l]]);
        }
        Self { g, c, base }
    }

    /// Asks for the cache lines of every lane's cell: two per cell, its z slab and the next
    /// ([`crate::sdf::grid`]), into the second-level cache (the T1 hint measured a little
    /// faster than T0 for scattered points).
    #[inline(always)]
    fn prefetch(&self, q: &Query<'_>) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_MM_HINT_T1, _mm_prefetch};
            let [_, _, sz] = TiledGrid::STRIDES;
            let p = q.values.as_ptr();
            for b in self.base.map(|b| b as usize) {
                for o in [0, sz] {
                    // SAFETY: a prefetch never faults and reads nothing into the program;
                    // the address is computed without dereferencing (wrapping_add)
                    unsafe { _mm_prefetch::<_MM_HINT_T1>(p.wrapping_add(b + o).cast()) };
                }
            }
        }
    }

    /// Loads the corners and gives each lane's value and gradient.
    #[inline(always)]
    fn finish(&self, q: &Query<'_>) -> [(f32, Vec3); LANES] {
        let mut out = [(0.0, Vec3::ZERO); LANES];
        let mut k = [[0.0f32; 8]; LANES];
        for (k, &base) in k.iter_mut().zip(&self.base) {
            *k = q.corners(base as usize);
        }
        for l in 0..LANES {
            let f = [
                self.g[0][l] - self.c[0][l] as f32,
                self.g[1][l] - self.c[1][l] as f32,
                self.g[2][l] - self.c[2][l] as f32,
            ];
            let (v, d) = q.interpolate(k[l], f);
            out[l] = (v, Vec3::from(d));
        }
        out
    }
}

/// Where the batched query hands its results, in order, a chunk at a time: each point's value
/// and gradient.
type Sink<'a> = dyn FnMut(&[(f32, Vec3)]) + 'a;

/// What a trilinear query needs from a field, computed once per call (or per batch). The
/// one-point and the batched query share these steps, so that they agree bit for bit.
struct Query<'a> {
    grid: &'a TiledGrid,
    values: &'a [f32],
    origin: [f32; 3],
    voxel: f32,
    /// The largest grid coordinate along each axis.
    max: [f32; 3],
    /// The largest cell's lower corner along each axis (one below the last point, so that the
    /// cell is inside; 0 along an axis with a single point).
    last_cell: [u32; 3],
}

impl<'a> Query<'a> {
    #[inline(always)]
    fn new(sdf: &'a Sdf) -> Self {
        let d = sdf.dims;
        Self {
            grid: &sdf.grid,
            values: sdf.grid.values(),
            origin: sdf.origin.to_array(),
            voxel: sdf.voxel,
            max: (d.max(UVec3::ONE) - UVec3::ONE).as_vec3().to_array(),
            last_cell: (d.max(UVec3::splat(2)) - UVec3::splat(2)).to_array(),
        }
    }

    /// The value and gradient at one point.
    #[inline(always)]
    fn one(&self, p: Vec3) -> (f32, Vec3) {
        let g = [self.grid(p.x, 0), self.grid(p.y, 1), self.grid(p.z, 2)];
        let c = [self.cell(g[0], 0), self.cell(g[1], 1), self.cell(g[2], 2)];
        let k = self.corners(self.base(c) as usize);
        let f = [g[0] - c[0] as f32, g[1] - c[1] as f32, g[2] - c[2] as f32];
        let (v, d) = self.interpolate(k, f);
        (v, Vec3::from(d))
    }

    /// The grid coordinate of world coordinate `x` along axis `a`, clamped to the grid.
    /// (A division, not a product with the reciprocal: the field's numbers stay those it
    /// always gave, which fits and placements downstream are sensitive to.)
    #[inline(always)]
    fn grid(&self, x: f32, a: usize) -> f32 {
        ((x - self.origin[a]) / self.voxel).clamp(0.0, self.max[a])
    }

    /// The lower corner of the cell holding grid coordinate `g` (from [`Query::grid`]: in
    /// `[0, max]`, or NaN, whose cell is 0). Truncation is the floor for `g >= 0`; it
    /// vectorises where `floor` is a library call on baseline x86-64.
    #[inline(always)]
    fn cell(&self, g: f32, a: usize) -> u32 {
        // `as i32` would saturate and map NaN to 0 with scalar compares per lane; with the
        // range made explicit the conversion is one vector instruction
        let g = if g >= 0.0 { g.min(CELL_LIMIT) } else { 0.0 };
        // SAFETY: `g` is finite and in [0, 2^30], which i32 holds
        let c = unsafe { g.to_int_unchecked::<i32>() } as u32;
        c.min(self.last_cell[a])
    }

    /// The index of a cell's lower corner.
    #[inline(always)]
    fn base(&self, c: [u32; 3]) -> u32 {
        self.grid.corner_index(c)
    }

    /// The cell's eight values, x fastest: 000, 100, 010, 110, 001, 101, 011, 111.
    #[inline(always)]
    fn corners(&self, base: usize) -> [f32; 8] {
        // along an axis with a single point the grid holds a copy, so the strides are never 0
        let [sx, sy, sz] = TiledGrid::STRIDES;
        let far = base + sx + sy + sz;
        // `cell` clamps every coordinate to the last cell, so the far corner is in the grid;
        // the check stays (one compare per cell) and the eight loads need none
        assert!(far < self.values.len(), "a cell outside the grid");
        // SAFETY: every offset below is at most `far`, checked just above
        unsafe {
            let at = |o: usize| *self.values.get_unchecked(base + o);
            [at(0), at(sx), at(sy), at(sx + sy), at(sz), at(sx + sz), at(sy + sz), at(far - base)]
        }
    }

    /// The trilinear value at fractions `f` in a cell and its analytic gradient in metres.
    #[inline(always)]
    fn interpolate(&self, k: [f32; 8], f: [f32; 3]) -> (f32, [f32; 3]) {
        let [c000, c100, c010, c110, c001, c101, c011, c111] = k;
        let c00 = c000 + (c100 - c000) * f[0];
        let c10 = c010 + (c110 - c010) * f[0];
        let c01 = c001 + (c101 - c001) * f[0];
        let c11 = c011 + (c111 - c011) * f[0];
        let c0 = c00 + (c10 - c00) * f[1];
        let c1 = c01 + (c11 - c01) * f[1];
        let v = c0 + (c1 - c0) * f[2];
        let a = (c100 - c000) + ((c110 - c010) - (c100 - c000)) * f[1];
        let b = (c101 - c001) + ((c111 - c011) - (c101 - c001)) * f[1];
        let dx = a + (b - a) * f[2];
        let dy = (c10 - c00) + ((c11 - c01) - (c10 - c00)) * f[2];
        let dz = c1 - c0;
        let s = self.voxel;
        (v, [dx / s, dy / s, dz / s])
    }
}
