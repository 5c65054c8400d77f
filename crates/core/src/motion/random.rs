//! Counter-based random draws: every draw is keyed by (seed, step, robot), so a run
//! gives the same numbers however its robots are split among threads.

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;

/// The generator of robot `i` at `step` of a run with `seed`.
pub(crate) fn step_rng(seed: u64, step: usize, i: usize) -> Pcg64Mcg {
    let key = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add((step as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F))
        .wrapping_add(i as u64);
    // The 128-bit state straight from two mixes of the key: far cheaper than
    // `seed_from_u64`, which runs a second generator to fill the seed.
    let hi = splitmix64(key);
    let lo = splitmix64(key ^ 0x2545_F491_4F6C_DD1D);
    Pcg64Mcg::new((u128::from(hi) << 64) | u128::from(lo))
}

/// One round of SplitMix64: a bijective 64-bit mix.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The generator of draws made once per robot and run (not per step).
pub(crate) fn robot_rng(seed: u64, i: usize) -> Pcg64Mcg {
    let key = (seed ^ 0xD6E8_FEB8_6659_FD93)
        .wrapping_mul(0xA076_1D64_78BD_642F)
        .wrapping_add((i as u64).wrapping_mul(0xE703_7ED1_A0B4_28DB));
    Pcg64Mcg::seed_from_u64(key)
}

/// Two independent standard normal numbers from `rng` (ziggurat method).
pub(crate) fn normal_pair(rng: &mut Pcg64Mcg) -> (f64, f64) {
    use rand::Rng as _;
    use rand_distr::StandardNormal;
    (rng.sample(StandardNormal), rng.sample(StandardNormal))
}

/// Seed of trial `t` of a Monte Carlo series started with `seed`.
pub fn trial_seed(seed: u64, t: usize) -> u64 {
    // Neighbouring trials get unrelated streams.
    splitmix64(
        seed.wrapping_add(0x9E37_79B9_7F4A_7C15_u64.wrapping_mul(t as u64 + 1))
            .wrapping_add(0x5851_F42D_4C95_7F2D),
    )
}
