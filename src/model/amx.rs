//! Matrix products on Intel AMX tiles: bf16 inputs, f32 sums.
//!
//! The decoder's products (`[rows, k] x [k, n]`, k up to 576, n at most 64) are most of a
//! sampled map's time. burn's CPU matmul (the `gemm` crate, 0.19) has no AMX kernels and
//! reaches about 55 GFLOP/s on this machine's two cores; one core's tiles do about 2 TFLOP/s
//! on bf16. So this module is written by hand, in inline assembly (Rust's AMX intrinsics are
//! not stable): a 32 x 32 block of the product is four accumulator tiles, fed by two tiles of
//! the left matrix and two of the right one per 32-wide step of k.
//!
//! The left matrix comes a block of 32 rows at a time from a caller's closure, so a spiral
//! convolution gathers its rows straight into a small buffer that stays in L1, never into a
//! `[rows, 9 c]` matrix in memory.
//!
//! Rounding: both factors are rounded to bf16 (8 bits of mantissa, round to nearest even);
//! products and sums are f32. [`available`] says whether the CPU and the OS allow the tiles.

use rayon::prelude::*;
use std::sync::OnceLock;

/// Rows of the left matrix per block (two tiles of 16).
pub const BLOCK_ROWS: usize = 32;
/// The k of one tile step: 32 bf16 values, 64 bytes.
pub const K_STEP: usize = 32;
/// Columns of one tile: 16 f32 sums.
const TILE_COLS: usize = 16;

/// Whether AMX-BF16 can run in this process: the CPU has it and Linux granted the tile data
/// state (asked once, on the first call).
pub fn available() -> bool {
    static AVAILABLE: OnceLock<bool> = OnceLock::new();
    *AVAILABLE.get_or_init(detect)
}

#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
fn detect() -> bool {
    use std::arch::x86_64::{__cpuid, __cpuid_count};
    // CPUID.(7,0):EDX bit 22 AMX-BF16, bit 24 AMX-TILE; OSXSAVE (CPUID.1:ECX bit 27) before
    // reading XCR0
    if __cpuid(0).eax < 0xd {
        return false;
    }
    let leaf7 = __cpuid_count(7, 0);
    let osxsave = __cpuid(1).ecx & (1 << 27) != 0;
    if leaf7.edx & (1 << 22) == 0 || leaf7.edx & (1 << 24) == 0 || !osxsave {
        return false;
    }
    // ARCH_REQ_XCOMP_PERM (0x1023) for XFEATURE_XTILEDATA (18): Linux leaves the tile data
    // disabled until a process asks; the permission holds for all its threads
    // SAFETY: a plain syscall with integer arguments.
    let granted = unsafe { libc::syscall(libc::SYS_arch_prctl, 0x1023, 18) } == 0;
    if !granted {
        return false;
    }
    // SAFETY: OSXSAVE is set, so XGETBV is allowed.
    let xcr0 = unsafe { xgetbv0() };
    xcr0 & (0b11 << 17) == 0b11 << 17
}

#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[target_feature(enable = "xsave")]
unsafe fn xgetbv0() -> u64 {
    // SAFETY: the caller checked OSXSAVE.
    unsafe { std::arch::x86_64::_xgetbv(0) }
}

#[cfg(not(all(target_arch = "x86_64", target_os = "linux")))]
fn detect() -> bool {
    false
}

/// f32 to bf16, rounding to nearest even (NaN stays NaN).
#[inline]
pub fn bf16(x: f32) -> u16 {
    let bits = x.to_bits();
    if x.is_nan() {
        return ((bits >> 16) | 0x40) as u16;
    }
    ((bits + 0x7fff + ((bits >> 16) & 1)) >> 16) as u16
}

/// bf16 back to f32 (exact).
#[inline]
pub fn f32_of(b: u16) -> f32 {
    f32::from_bits(u32::from(b) << 16)
}

/// Rounds a slice to bf16 into `out` (the same length).
pub fn to_bf16(x: &[f32], out: &mut [u16]) {
    for (o, &v) in out.iter_mut().zip(x) {
        *o = bf16(v);
    }
}

/// The right matrix `[k, n]` in the tiles' pair layout: for each 32-wide step of k and each
/// 16 columns, a 16 x 64-byte tile whose row `p` holds, per column, rows `2p` and `2p + 1`.
/// k and n are padded with zeros to whole tiles (n to a multiple of 32, two tiles a pass).
#[derive(Debug, Clone)]
pub struct PackedB {
    tiles: Vec<u16>,
    k: usize,
    k_pad: usize,
    n: usize,
    n_pad: usize,
}

impl PackedB {
    /// Packs the row-major `w` (`[k, n]`).
    pub fn new(w: &[f32], k: usize, n: usize) -> Self {
        assert_eq!(w.len(), k * n, "the weight is [k, n]");
        let k_pad = k.div_ceil(K_STEP) * K_STEP;
        let n_pad = n.div_ceil(2 * TILE_COLS) * 2 * TILE_COLS;
        let col_tiles = n_pad / TILE_COLS;
        let tile = K_STEP * TILE_COLS; // 512 bf16 = 1 KB
        let mut tiles = vec![0u16; k_pad / K_STEP * col_tiles * tile];
        for step in 0..k_pad / K_STEP {
            for ct in 0..col_tiles {
                let t = &mut tiles[(step * col_tiles + ct) * tile..][..tile];
                for p in 0..K_STEP / 2 {
                    for q in 0..TILE_COLS {
                        let col = ct * TILE_COLS + q;
                        for half in 0..2 {
                            let row = step * K_STEP + 2 * p + half;
                            if row < k && col < n {
                                t[p * 2 * TILE_COLS + 2 * q + half] = bf16(w[row * n + col]);
                            }
                        }
                    }
                }
            }
        }
        Self { tiles, k, k_pad, n, n_pad }
    }

    /// The k of the product (the left matrix's row length before padding).
    pub fn k(&self) -> usize {
        self.k
    }

    /// The left matrix's row length the kernel reads: k padded to whole tile steps. A block's
    /// rows must be this long, zeros past `k`.
    pub fn k_padded(&self) -> usize {
        self.k_pad
    }

    /// The product's column count.
    pub fn n(&self) -> usize {
        self.n
    }
}

/// The tile configuration: palette 1, eight tiles of 16 rows x 64 bytes.
#[repr(C, align(64))]
struct TileConfig {
    palette: u8,
    start_row: u8,
    reserved: [u8; 14],
    colsb: [u16; 16],
    rows: [u8; 16],
}

impl TileConfig {
    fn eight_full() -> Self {
        let mut c =
            Self { palette: 1, start_row: 0, reserved: [0; 14], colsb: [0; 16], rows: [0; 16] };
        c.colsb[..8].fill(64);
        c.rows[..8].fill(16);
        c
    }
}

/// `out [rows, n] = A [rows, k] x b (+ bias)`, where `fill(first_row, block)` writes rows
/// `first_row..min(first_row + 32, rows)` of A into `block` (bf16, row `r` at
/// `r * b.k_padded()`, its first `k` values: the padding past `k` and the rows past `rows` stay
/// zero). Blocks run in parallel on rayon's current pool.
///
/// # Panics
/// If [`available`] is false, `out` is not `rows * b.n()` long or `bias` not `b.n()`.
pub fn matmul<F>(rows: usize, b: &PackedB, bias: Option<&[f32]>, out: &mut [f32], fill: F)
where
    F: Fn(usize, &mut [u16]) + Sync,
{
    assert!(available(), "AMX-BF16 is not available");
    assert_eq!(out.len(), rows * b.n, "out is [rows, n]");
    assert!(bias.is_none_or(|b_| b_.len() == b.n), "the bias is [n]");
    let blocks = rows.div_ceil(BLOCK_ROWS);
    if blocks == 0 {
        return;
    }
    // a few blocks per task, so both cores get work at batch 1 and the tile setup is amortised
    let per_task = blocks.div_ceil(4 * rayon::current_num_threads()).clamp(1, 64);
    out.par_chunks_mut(per_task * BLOCK_ROWS * b.n).enumerate().for_each(|(task, dst)| {
        let mut a = vec![0u16; BLOCK_ROWS * b.k_pad];
        let mut c = vec![0f32; BLOCK_ROWS * b.n_pad];
        let config = TileConfig::eight_full();
        // SAFETY: `available` granted the tile state; the config is 64-byte aligned.
        unsafe { load_config(&config) };
        for (j, dst) in dst.chunks_mut(BLOCK_ROWS * b.n).enumerate() {
            let first = (task * per_task + j) * BLOCK_ROWS;
            let valid = BLOCK_ROWS.min(rows - first);
            if valid < BLOCK_ROWS {
                a[valid * b.k_pad..].fill(0); // only the last block is short
            }
            fill(first, &mut a);
            // SAFETY: `a` is 32 rows of k_pad bf16, `c` 32 rows of n_pad f32, the tiles of b
            // cover k_pad x n_pad, and the tiles are configured.
            unsafe { block(&a, b, &mut c) };
            for (r, row) in dst.chunks_exact_mut(b.n).enumerate() {
                let sums = &c[r * b.n_pad..r * b.n_pad + b.n];
                match bias {
                    Some(bias) => {
                        for ((o, &s), &b) in row.iter_mut().zip(sums).zip(bias) {
                            *o = s + b;
                        }
                    }
                    None => row.copy_from_slice(sums),
                }
            }
        }
        // SAFETY: tiles were configured above.
        unsafe { release() };
    });
}

#[cfg(target_arch = "x86_64")]
unsafe fn load_config(config: &TileConfig) {
    // SAFETY: the caller checked AMX; `config` is a valid 64-byte palette-1 configuration.
    unsafe { std::arch::asm!("ldtilecfg [{0}]", in(reg) config, options(nostack)) };
}

#[cfg(target_arch = "x86_64")]
unsafe fn release() {
    // SAFETY: AMX is available (the caller configured the tiles).
    unsafe { std::arch::asm!("tilerelease", options(nostack, nomem)) };
}

/// One 32-row block: `c [32, n_pad] = a [32, k_pad] x b`, in passes of 32 columns.
#[cfg(target_arch = "x86_64")]
unsafe fn block(a: &[u16], b: &PackedB, c: &mut [f32]) {
    use std::arch::asm;
    let a_stride = b.k_pad * 2; // bytes a row of A
    let c_stride = b.n_pad * 4; // bytes a row of C
    let col_tiles = b.n_pad / TILE_COLS;
    let tile = K_STEP * TILE_COLS;
    let a0 = a.as_ptr();
    // SAFETY (all blocks below): every address stays inside `a`, `b.tiles` or `c` by the
    // shapes above; tmm0-3 accumulate, tmm4-5 hold A's two row tiles, tmm6-7 B's two column
    // tiles, all 16 x 64 bytes as configured.
    unsafe {
        let a1 = a0.add(16 * b.k_pad);
        for pass in 0..col_tiles / 2 {
            asm!(
                "tilezero tmm0",
                "tilezero tmm1",
                "tilezero tmm2",
                "tilezero tmm3",
                options(nostack, nomem)
            );
            for step in 0..b.k_pad / K_STEP {
                let b0 = b.tiles.as_ptr().add((step * col_tiles + 2 * pass) * tile);
                let b1 = b0.add(tile);
                asm!(
                    "tileloadd tmm4, [{a0} + {sa}*1]",
                    "tileloadd tmm5, [{a1} + {sa}*1]",
                    "tileloadd tmm6, [{b0} + {sb}*1]",
                    "tileloadd tmm7, [{b1} + {sb}*1]",
                    "tdpbf16ps tmm0, tmm4, tmm6",
                    "tdpbf16ps tmm1, tmm4, tmm7",
                    "tdpbf16ps tmm2, tmm5, tmm6",
                    "tdpbf16ps tmm3, tmm5, tmm7",
                    a0 = in(reg) a0.add(step * K_STEP),
                    a1 = in(reg) a1.add(step * K_STEP),
                    b0 = in(reg) b0,
                    b1 = in(reg) b1,
                    sa = in(reg) a_stride,
                    sb = in(reg) 64usize,
                    options(nostack, readonly)
                );
            }
            let c0 = c.as_mut_ptr().add(pass * 2 * TILE_COLS);
            let c2 = c0.add(16 * b.n_pad);
            asm!(
                "tilestored [{c0} + {s}*1], tmm0",
                "tilestored [{c1} + {s}*1], tmm1",
                "tilestored [{c2} + {s}*1], tmm2",
                "tilestored [{c3} + {s}*1], tmm3",
                c0 = in(reg) c0,
                c1 = in(reg) c0.add(TILE_COLS),
                c2 = in(reg) c2,
                c3 = in(reg) c2.add(TILE_COLS),
                s = in(reg) c_stride,
                options(nostack)
            );
        }
    }
}

#[cfg(not(target_arch = "x86_64"))]
unsafe fn load_config(_: &TileConfig) {}
#[cfg(not(target_arch = "x86_64"))]
unsafe fn release() {}
#[cfg(not(target_arch = "x86_64"))]
unsafe fn block(_: &[u16], _: &PackedB, _: &mut [f32]) {
    unreachable!("AMX is x86-64 only")
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn bf16_rounds_to_nearest_even() {
        assert_eq!(f32_of(bf16(1.0)), 1.0);
        // 1 + 2^-8 is halfway between 1 and 1 + 2^-7: even (1) wins
        assert_eq!(f32_of(bf16(1.0 + 1.0 / 256.0)), 1.0);
        assert_eq!(f32_of(bf16(1.0 + 3.0 / 256.0)), 1.0 + 4.0 / 256.0);
        assert_eq!(f32_of(bf16(-2.5)), -2.5);
        assert!(f32_of(bf16(f32::NAN)).is_nan());
    }

    /// The product of the bf16-rounded factors in f64, the reference of the tiles' sums.
    fn reference(a: &[f32], w: &[f32], rows: usize, k: usize, n: usize) -> Vec<f64> {
        let mut out = vec![0.0f64; rows * n];
        for r in 0..rows {
            for j in 0..k {
                let x = f64::from(f32_of(bf16(a[r * k + j])));
                for c in 0..n {
                    out[r * n + c] += x * f64::from(f32_of(bf16(w[j * n + c])));
                }
            }
        }
        out
    }

    #[test]
    fn the_tiles_multiply_like_the_rounded_factors() {
        if !available() {
            eprintln!("no AMX-BF16 on this machine: the tile product is not exercised");
            return;
        }
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        // odd shapes: a partial last block, k and n off the tile sizes (n 43 like the head)
        for (rows, k, n) in [(1, 3, 1), (45, 70, 43), (100, 576, 64), (858, 128, 64)] {
            let a: Vec<f32> = (0..rows * k).map(|_| rng.random_range(-2.0..2.0)).collect();
            let w: Vec<f32> = (0..k * n).map(|_| rng.random_range(-0.5..0.5)).collect();
            let b = PackedB::new(&w, k, n);
            let kp = b.k_padded();
            let mut out = vec![f32::NAN; rows * n];
            let bias: Vec<f32> = (0..n).map(|i| i as f32 * 0.25).collect();
            matmul(rows, &b, Some(&bias), &mut out, |first, block| {
                for r in 0..BLOCK_ROWS.min(rows.saturating_sub(first)) {
                    to_bf16(&a[(first + r) * k..(first + r + 1) * k], &mut block[r * kp..][..k]);
                }
            });
            let mut want = reference(&a, &w, rows, k, n);
            for (i, w) in want.iter_mut().enumerate() {
                *w += f64::from(bias[i % n]);
            }
            for (i, (&got, &want)) in out.iter().zip(&want).enumerate() {
                // f32 sums of k products of magnitude <= 1: a few ulps of k
                let tol = 1e-6 * k as f64 + 1e-6 * want.abs();
                assert!(
                    (f64::from(got) - want).abs() <= tol,
                    "{rows}x{k}x{n} [{}, {}]: {got} vs {want}",
                    i / n,
                    i % n
                );
            }
        }
    }
}
