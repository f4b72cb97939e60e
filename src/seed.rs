//! Seeds of sub-streams: every random process takes a seed, and the seeds of its parts (a
//! body of a population, a case of an evaluation set, a sample of the dataset) are derived from
//! it here, with SplitMix64's increment and finaliser (Steele, Lea and Flood, 2014).

/// SplitMix64's increment, the golden ratio's fraction in 64 bits.
pub const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64's finaliser: a bijection of the 64-bit words whose every output bit depends on
/// every input bit.
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of the `index`-th stream under `seed`: SplitMix64's `index + 1`-th output.
pub fn stream(seed: u64, index: u64) -> u64 {
    mix64(seed.wrapping_add(index.wrapping_add(1).wrapping_mul(GAMMA)))
}

/// The seed of sub-stream `sub` of `seed`, combined by xor before the finaliser (the training
/// loop's batches and noise).
pub fn substream(seed: u64, sub: u64) -> u64 {
    mix64(seed ^ sub.wrapping_mul(GAMMA))
}

/// The next output of a SplitMix64 generator whose state is `state`.
pub fn splitmix_next(state: &mut u64) -> u64 {
    *state = state.wrapping_add(GAMMA);
    mix64(*state)
}

/// A cheap, non-mixing pair hash (`a * GAMMA ^ b * 0xBF58476D1CE4E5B9`): the editor's seed of
/// the `b`-th map of body `a`. Kept as it is so that saved projects sample the same maps.
pub fn pair(a: u64, b: u64) -> u64 {
    a.wrapping_mul(GAMMA) ^ b.wrapping_mul(0xBF58_476D_1CE4_E5B9)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix_matches_its_published_outputs() {
        // The reference implementation's first outputs for state 1234567.
        let mut s = 1_234_567u64;
        let got: Vec<u64> = (0..3).map(|_| splitmix_next(&mut s)).collect();
        assert_eq!(
            got,
            [6_457_827_717_110_365_317, 3_203_168_211_198_807_973, 9_817_491_932_198_370_423]
        );
        assert_eq!(stream(1_234_567, 0), got[0]);
        assert_eq!(stream(1_234_567, 2), got[2]);
    }
}
