//! The signed distances of a field, laid out for trilinear queries.
//!
//! A query reads the eight corners of one cell. In a flat x-fastest grid those lie in four cache
//! lines (two rows in each of two z slabs), and scattered queries over a room-sized grid are bound
//! by how many lines one core can have in flight (about 30 M cells per second here,
//! BENCHMARKS.md). Here the grid is cut into columns of 4 x 4 points in (x, y) that overlap by one
//! point, each z slab of a column one aligned 64-byte line: every cell's corners lie in two
//! adjacent lines, its slab and the next. The values are the same f32 numbers, so a query gives
//! the flat grid's results bit for bit; the grid takes (4/3)^2 = 1.8 times the flat one's memory.

use bytemuck::{Pod, Zeroable};
use glam::UVec3;
use rayon::prelude::*;

/// Points along each side of a column.
const SIDE: usize = 4;
/// Cells along each side of a column (neighbouring columns share a row of points).
const STEP: usize = SIDE - 1;
/// Values per slab (one cache line).
const SLAB: usize = SIDE * SIDE;

/// One z slab of a column: 4 x 4 values, x fastest, one cache line.
#[repr(C, align(64))]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Slab([f32; SLAB]);

/// A grid of values in overlapping 4 x 4 columns (see the module's comment). Outside the grid's
/// points (a column's overhang at the far borders, and a second slab, row or point along an axis
/// with a single one) it holds the value of the nearest point, so that a cell at a border reads
/// what the clamped flat grid reads.
#[derive(Clone)]
pub struct TiledGrid {
    dims: UVec3,
    /// Columns along x and y.
    columns: [u32; 2],
    /// Slabs per column: the points along z, at least two.
    depth: u32,
    slabs: Vec<Slab>,
}

impl std::fmt::Debug for TiledGrid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TiledGrid")
            .field("dims", &self.dims)
            .field("columns", &self.columns)
            .field("bytes", &(self.slabs.len() * std::mem::size_of::<Slab>()))
            .finish()
    }
}

impl TiledGrid {
    /// Lays out `values` (x fastest, then y, then z) of a grid of `dims` points, in parallel.
    /// `None` when the lengths disagree, or when the layout would hold 2^32 values or more
    /// (16 GB: ten times the largest field [`crate::sdf::Sdf::build`] makes).
    pub fn from_flat(dims: UVec3, values: &[f32]) -> Option<Self> {
        let [nx, ny, nz] = dims.to_array().map(|d| d as usize);
        if nx.checked_mul(ny)?.checked_mul(nz)? != values.len() {
            return None;
        }
        if values.is_empty() {
            return Some(Self { dims, columns: [0, 0], depth: 0, slabs: Vec::new() });
        }
        let columns = [
            nx.saturating_sub(1).div_ceil(STEP).max(1),
            ny.saturating_sub(1).div_ceil(STEP).max(1),
        ];
        let depth = nz.max(2);
        let count = columns[0].checked_mul(columns[1])?.checked_mul(depth)?.checked_mul(SLAB)?;
        if count > u32::MAX as usize {
            return None;
        }
        let mut slabs = huge_page_vec::<Slab>(columns[0] * columns[1] * depth);
        // written in parallel straight into the fresh allocation: its pages are first touched
        // (and the kernel's huge pages found) on both threads, and nothing is written twice
        slabs.spare_capacity_mut().par_chunks_mut(depth).enumerate().for_each(|(column, slabs)| {
            let (tx, ty) = (column % columns[0], column / columns[0]);
            for (z, slab) in slabs.iter_mut().enumerate() {
                let z = z.min(nz - 1);
                let mut s = [0.0; SLAB];
                for ly in 0..SIDE {
                    let y = (ty * STEP + ly).min(ny - 1);
                    for lx in 0..SIDE {
                        let x = (tx * STEP + lx).min(nx - 1);
                        s[ly * SIDE + lx] = values[x + nx * (y + ny * z)];
                    }
                }
                slab.write(Slab(s));
            }
        });
        // SAFETY: the capacity is the length (`huge_page_vec`), and every slab of it was
        // written just above (the columns' chunks of `depth` slabs cover it)
        unsafe { slabs.set_len(slabs.capacity()) };
        // every index fits u32 (checked above), so the queries' arithmetic can be u32
        let (columns, depth) = (columns.map(|c| c as u32), depth as u32);
        Some(Self { dims, columns, depth, slabs })
    }

    /// The grid's points along x, y, z.
    pub fn dims(&self) -> UVec3 {
        self.dims
    }

    /// The number of grid points.
    pub fn len(&self) -> usize {
        self.dims.to_array().iter().map(|&d| d as usize).product()
    }

    /// Whether the grid has no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The value at grid point `(x, y, z)`; `None` outside the grid.
    pub fn get(&self, x: u32, y: u32, z: u32) -> Option<f32> {
        (x < self.dims.x && y < self.dims.y && z < self.dims.z).then(|| {
            let (tx, lx) = self.split(x as usize, 0);
            let (ty, ly) = self.split(y as usize, 1);
            let column = ty * self.columns[0] as usize + tx;
            self.slabs[column * self.depth as usize + z as usize].0[ly * SIDE + lx]
        })
    }

    /// The values, x fastest, then y, then z (the flat layout).
    pub fn to_flat(&self) -> Vec<f32> {
        let [nx, ny, _] = self.dims.to_array();
        let mut flat = vec![0.0; self.len()];
        flat.par_chunks_mut((nx as usize).max(1)).enumerate().for_each(|(row, out)| {
            let (y, z) = (row as u32 % ny, row as u32 / ny);
            for (x, v) in out.iter_mut().enumerate() {
                *v = self.get(x as u32, y, z).expect("a point of the grid");
            }
        });
        flat
    }

    /// The number of grid points whose value satisfies `keep`.
    pub fn count(&self, keep: impl Fn(f32) -> bool + Sync) -> usize {
        let [nx, ny, nz] = self.dims.to_array();
        (0..ny as usize * nz as usize)
            .into_par_iter()
            .map(|row| {
                let (y, z) = (row as u32 % ny, row as u32 / ny);
                (0..nx).filter(|&x| self.get(x, y, z).is_some_and(&keep)).count()
            })
            .sum()
    }

    /// All slabs' values in one slice: what [`TiledGrid::corner_index`] indexes.
    #[inline(always)]
    pub(crate) fn values(&self) -> &[f32] {
        bytemuck::cast_slice(&self.slabs)
    }

    /// The index in [`TiledGrid::values`] of the lower corner of the cell whose lower corner is
    /// grid point `c`, which must be at most the last cell along each axis (one below the last
    /// point, or 0 along an axis with a single point). The cell's other corners are at
    /// [`TiledGrid::STRIDES`] from it.
    #[inline(always)]
    pub(crate) fn corner_index(&self, c: [u32; 3]) -> u32 {
        // u32 arithmetic (8 lanes to a vector, not 4): every index fits, `from_flat` made sure
        let (step, side, slab) = (STEP as u32, SIDE as u32, SLAB as u32);
        let (tx, lx) = (c[0] / step, c[0] % step);
        let (ty, ly) = (c[1] / step, c[1] % step);
        ((ty * self.columns[0] + tx) * self.depth + c[2]) * slab + ly * side + lx
    }

    /// The offsets from a cell's lower corner to its far corners along x, y and z. Always
    /// non-zero: along an axis with one point the grid holds a copy.
    pub(crate) const STRIDES: [usize; 3] = [1, SIDE, SLAB];

    /// The column along axis `a` holding point `i`, and the point's place in it.
    fn split(&self, i: usize, a: usize) -> (usize, usize) {
        let t = (i / STEP).min(self.columns[a] as usize - 1);
        (t, i - t * STEP)
    }
}

/// An empty vector with room for exactly `n` values, in memory that the kernel is asked to back
/// with 2 MB pages (Linux's transparent huge pages in `madvise` mode) when it is first touched.
/// Far-apart queries then miss the TLB once per 2 MB, not once per 4 kB: scattered queries
/// over the demo room's grid ran 1.2-1.5x faster (BENCHMARKS.md). Elsewhere, or if the kernel
/// says no, it is an ordinary vector.
fn huge_page_vec<T>(n: usize) -> Vec<T> {
    let mut v: Vec<T> = Vec::with_capacity(n);
    // `with_capacity` may round up; the caller fills exactly the capacity
    v.shrink_to(n);
    #[cfg(target_os = "linux")]
    {
        const HUGE: usize = 2 << 20;
        let bytes = v.capacity() * std::mem::size_of::<T>();
        // the 2 MB-aligned interior of the fresh, untouched allocation
        let start = v.as_mut_ptr() as usize;
        let first = start.next_multiple_of(HUGE);
        let end = (start + bytes) / HUGE * HUGE;
        if bytes >= 2 * HUGE && end > first {
            // SAFETY: the range lies inside `v`'s allocation; advice changes no contents
            unsafe {
                libc::madvise(first as *mut libc::c_void, end - first, libc::MADV_HUGEPAGE);
            }
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(dims: UVec3) -> Vec<f32> {
        (0..dims.x * dims.y * dims.z).map(|i| (i as f32 * 0.37).sin()).collect()
    }

    #[test]
    fn every_point_reads_its_flat_value_and_the_round_trip_is_exact() {
        for dims in [
            UVec3::new(1, 1, 1),
            UVec3::new(2, 2, 2),
            UVec3::new(1, 5, 3),
            UVec3::new(4, 4, 1),
            UVec3::new(5, 7, 9),
            UVec3::new(10, 3, 2),
            UVec3::new(0, 3, 2),
        ] {
            let v = flat(dims);
            let g = TiledGrid::from_flat(dims, &v).expect("lengths agree");
            for z in 0..dims.z {
                for y in 0..dims.y {
                    for x in 0..dims.x {
                        let i = (x + dims.x * (y + dims.y * z)) as usize;
                        assert_eq!(g.get(x, y, z).map(f32::to_bits), Some(v[i].to_bits()));
                    }
                }
            }
            assert_eq!(g.get(dims.x, 0, 0), None);
            let back = g.to_flat();
            assert!(back.iter().zip(&v).all(|(a, b)| a.to_bits() == b.to_bits()));
            assert_eq!(back.len(), v.len());
            assert_eq!(g.count(|x| x < 0.0), v.iter().filter(|x| **x < 0.0).count());
        }
        assert!(TiledGrid::from_flat(UVec3::new(2, 2, 2), &[0.0; 7]).is_none());
    }

    #[test]
    fn every_cell_finds_its_eight_corners_at_the_strides() {
        for dims in
            [UVec3::new(1, 1, 1), UVec3::new(2, 1, 3), UVec3::new(7, 5, 4), UVec3::new(11, 10, 2)]
        {
            let v = flat(dims);
            let g = TiledGrid::from_flat(dims, &v).expect("lengths agree");
            let last = (dims.max(UVec3::splat(2)) - UVec3::splat(2)).to_array();
            let [sx, sy, sz] = TiledGrid::STRIDES;
            for cz in 0..=last[2] {
                for cy in 0..=last[1] {
                    for cx in 0..=last[0] {
                        let base = g.corner_index([cx, cy, cz]) as usize;
                        // the slab and the next: two cache lines
                        assert_eq!(base / SLAB + 1, (base + sx + sy + sz) / SLAB);
                        for k in 0..8u32 {
                            let o = [k & 1, (k >> 1) & 1, (k >> 2) & 1];
                            let p = [cx + o[0], cy + o[1], cz + o[2]];
                            let clamped = [0, 1, 2].map(|a| p[a].min(dims[a] - 1));
                            let want = g.get(clamped[0], clamped[1], clamped[2]).expect("in grid");
                            let at =
                                base + o[0] as usize * sx + o[1] as usize * sy + o[2] as usize * sz;
                            assert_eq!(g.values()[at].to_bits(), want.to_bits(), "{dims} {p:?}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn slabs_are_cache_line_aligned() {
        let dims = UVec3::new(30, 30, 300);
        let g = TiledGrid::from_flat(dims, &flat(dims)).expect("lengths agree");
        assert_eq!(g.values().as_ptr() as usize % 64, 0);
    }
}
