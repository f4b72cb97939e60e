//! A small seeded generator for the synthetic data: xoshiro256** seeded through SplitMix64, so
//! that every sample is a pure function of `(seed, index, attempt)` whatever the thread count.
//! (The crate has no `rand` dependency and needs none for this.)

/// xoshiro256** with a cached second Gaussian.
pub(crate) struct Rng {
    s: [u64; 4],
}

use crate::seed::splitmix_next as splitmix;

impl Rng {
    /// The stream of sample `index`, try `attempt`, under `seed`.
    pub fn new(seed: u64, index: u64, attempt: u64) -> Self {
        let mut x = seed;
        let a = splitmix(&mut x);
        let mut y = a ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03);
        let b = splitmix(&mut y);
        let mut z = b ^ attempt.wrapping_mul(0xAEF1_7502_108E_F2D9);
        let s = [splitmix(&mut z), splitmix(&mut z), splitmix(&mut z), splitmix(&mut z)];
        Self { s }
    }

    /// The next 64 random bits.
    pub fn u64(&mut self) -> u64 {
        let r = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        r
    }

    /// Uniform in [0, 1).
    pub fn f32(&mut self) -> f32 {
        (self.u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f32()
    }

    /// Uniform index in 0..n (n > 0).
    pub fn index(&mut self, n: usize) -> usize {
        ((self.u64() >> 11) as f64 / (1u64 << 53) as f64 * n as f64) as usize % n.max(1)
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f32) -> bool {
        self.f32() < p
    }

    /// +1 or -1 with equal odds.
    pub fn sign(&mut self) -> f32 {
        if self.chance(0.5) { 1.0 } else { -1.0 }
    }

    /// A standard normal (Box-Muller).
    pub fn normal(&mut self) -> f32 {
        let u1 = ((self.u64() >> 11) as f64 + 1.0) / ((1u64 << 53) as f64 + 1.0);
        let u2 = (self.u64() >> 11) as f64 / (1u64 << 53) as f64;
        ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
    }

    /// `N(0, sigma)` clamped to `±limit`.
    pub fn gauss(&mut self, sigma: f32, limit: f32) -> f32 {
        (self.normal() * sigma).clamp(-limit, limit)
    }

    /// An index drawn with probability proportional to `weights` (all finite and >= 0, some > 0).
    pub fn weighted(&mut self, weights: &[f32]) -> usize {
        let total: f32 = weights.iter().sum();
        let mut r = self.f32() * total;
        for (i, w) in weights.iter().enumerate() {
            if r < *w {
                return i;
            }
            r -= w;
        }
        weights.iter().rposition(|w| *w > 0.0).unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u64> = (0..4).map(|_| Rng::new(7, 3, 0).u64()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        assert_ne!(Rng::new(7, 3, 0).u64(), Rng::new(7, 4, 0).u64());
        assert_ne!(Rng::new(7, 3, 0).u64(), Rng::new(7, 3, 1).u64());
        assert_ne!(Rng::new(7, 3, 0).u64(), Rng::new(8, 3, 0).u64());
        let mut r = Rng::new(1, 2, 3);
        let n: Vec<f32> = (0..20000).map(|_| r.normal()).collect();
        let mean = n.iter().sum::<f32>() / n.len() as f32;
        let var = n.iter().map(|x| (x - mean) * (x - mean)).sum::<f32>() / n.len() as f32;
        assert!(mean.abs() < 0.03 && (var - 1.0).abs() < 0.05, "{mean} {var}");
        assert!((0..1000).all(|_| (0.0..1.0).contains(&r.f32())));
        let picks: Vec<usize> = (0..3000).map(|_| r.weighted(&[1.0, 0.0, 2.0])).collect();
        assert!(!picks.contains(&1));
        let twos = picks.iter().filter(|p| **p == 2).count();
        assert!((1800..2200).contains(&twos), "{twos}");
    }
}
