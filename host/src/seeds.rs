//! The named seed streams: every random number of an experiment derives from its master
//! seed through one of these, so runs are reproducible and streams never overlap.
//!
//! For master seed `s` and style `i` (its position in Table 1, 0-based), each stream is
//! `Rng::fork(s, stream).next_u64()`:
//!
//! | stream | number | what it seeds |
//! | --- | --- | --- |
//! | [`demonstration`] | `i` | the traffic of style `i`'s demonstration |
//! | [`initial_policy`] | `1000 + i` | the learner's random draws for style `i` (the projection method's initial policy) |
//! | [`evaluation_drive`] | `2000 + i` | the traffic of the long evaluation drive of style `i` and of its learned policies |
//! | [`driver_noise`] | `0x6e6f697365` ("noise") | a drive's random actions, apart from its traffic |
//!
//! A style with several demonstrations drives the first with [`demonstration`]'s seed `t`
//! and the `k`-th further one with [`further_demonstration`]`(t, k)`: stream `k` of `t`.
//!
//! The known-reward benchmark (`hwirl bench-irl`) generates problem instance `s` from seed
//! `s` itself and samples its expert demonstrations with [`bench_demonstrations`].
//!
//! ```
//! use hwirl::core::simulator::Rng;
//! use hwirl::seeds;
//! // Each stream is the table's number forked from the master seed ...
//! assert_eq!(seeds::demonstration(1, 3), Rng::fork(1, 3).next_u64());
//! assert_eq!(seeds::initial_policy(1, 3), Rng::fork(1, 1003).next_u64());
//! assert_eq!(seeds::evaluation_drive(1, 3), Rng::fork(1, 2003).next_u64());
//! // ... so the streams of one seed differ, and another master seed moves them all.
//! assert_ne!(seeds::demonstration(1, 0), seeds::initial_policy(1, 0));
//! assert_ne!(seeds::evaluation_drive(1, 3), seeds::evaluation_drive(2, 3));
//! ```

use hwirl_core::simulator::Rng;

/// First stream number of the learners' random draws.
const INITIAL_POLICY_BASE: u64 = 1000;
/// First stream number of the evaluation drives.
const EVALUATION_DRIVE_BASE: u64 = 2000;
/// Stream of a drive's random actions ("noise" in ASCII).
const DRIVER_NOISE: u64 = 0x006e_6f69_7365;
/// Mixed into a benchmark instance's seed for its demonstrations.
const BENCH_DEMONSTRATIONS: u64 = 0xde70;

/// The derived seed of stream `stream` of master seed `seed`.
pub fn derived(seed: u64, stream: u64) -> u64 {
    Rng::fork(seed, stream).next_u64()
}

/// The traffic seed of style `style`'s demonstration.
pub fn demonstration(seed: u64, style: usize) -> u64 {
    derived(seed, style as u64)
}

/// The traffic seed of the `k`-th further demonstration (`k >= 1`) of a style whose first
/// demonstration has traffic seed `first`.
pub fn further_demonstration(first: u64, k: u64) -> u64 {
    derived(first, k)
}

/// The seed of a learner's random draws for style `style`.
pub fn initial_policy(seed: u64, style: usize) -> u64 {
    derived(seed, INITIAL_POLICY_BASE + style as u64)
}

/// The traffic seed of style `style`'s evaluation drives.
pub fn evaluation_drive(seed: u64, style: usize) -> u64 {
    derived(seed, EVALUATION_DRIVE_BASE + style as u64)
}

/// The seed of the random actions of a drive with traffic seed `traffic_seed`.
pub fn driver_noise(traffic_seed: u64) -> u64 {
    derived(traffic_seed, DRIVER_NOISE)
}

/// The seed of the expert demonstrations of benchmark instance `seed`.
pub fn bench_demonstrations(seed: u64) -> u64 {
    seed ^ BENCH_DEMONSTRATIONS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_of_one_seed_differ() {
        let mut all: Vec<u64> = (0..19)
            .flat_map(|i| {
                [
                    demonstration(1, i),
                    initial_policy(1, i),
                    evaluation_drive(1, i),
                ]
            })
            .collect();
        all.push(driver_noise(1));
        let n = all.len();
        all.sort_unstable();
        all.dedup();
        assert_eq!(all.len(), n);
    }
}
