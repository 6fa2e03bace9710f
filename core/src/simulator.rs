//! Sampling the highway: a small deterministic PRNG, the simulator and a drive summary.
//!
//! The simulator draws exactly the dynamics of [`TrafficModel::transitions`], with one
//! uniform number per road lane per step, lanes 1, 2, 3 in that order. Its first state is
//! drawn from a [`StartModel`] (the MDP's start distribution): the distances with one
//! uniform number per road lane of the same generator (also for fixed distances, so that the
//! traffic of a seed does not depend on the start setting), the ego lane with one of its
//! own stream, [`START_LANE_STREAM`]. The PRNG is
//! SplitMix64 (Steele, Lea and Flood, 2014): 64 bits of state, no tables, identical on every
//! target, so the same seed gives the same trajectory on the host and in the firmware.
//!
//! ```
//! use hwirl_core::highway::TrafficModel;
//! use hwirl_core::simulator::{DriveSummary, Simulator};
//! use hwirl_core::style::{Policy, Style};
//!
//! let mut sim = Simulator::new(TrafficModel::DEFAULT, 7);
//! let mut summary = DriveSummary::new();
//! for _ in 0..1200 {
//!     let action = Style::LN.action(sim.state());
//!     summary.record(sim.step(action));
//! }
//! assert_eq!(summary.steps(), 1200);
//! assert_eq!(summary.collisions(), 0); // LN never steers towards a closing car
//! ```

use crate::highway::{Action, LANES, Lane, NO_CAR, PerLane, RoadLane, State, TrafficModel};
use crate::start::StartModel;

/// The stream ([`Rng::fork`] of the simulator's seed) that draws the ego's start lane
/// ("start" in ASCII): apart from the traffic's numbers, so that a seed's traffic is the
/// same whichever lane the ego starts in.
pub const START_LANE_STREAM: u64 = 0x0073_7461_7274;

/// SplitMix64: a tiny, fast, statistically sound 64-bit generator.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rng {
    state: u64,
}

impl Rng {
    /// A generator seeded with `seed` (every seed, 0 included, is fine).
    pub const fn new(seed: u64) -> Rng {
        Rng { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform number in `[0, 1)` with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        // 2^-53: the top 53 bits are scaled exactly into [0, 1).
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// A uniform integer in `0..n` (Lemire's multiply-shift; `0` when `n == 0`).
    pub fn below(&mut self, n: u32) -> u32 {
        let wide = u64::from(self.next_u32()).wrapping_mul(u64::from(n));
        (wide >> 32) as u32
    }

    /// The next 32 random bits (the high half of [`Rng::next_u64`]).
    pub fn next_u32(&mut self) -> u32 {
        (self.next_u64() >> 32) as u32
    }

    /// An independent generator derived from this one's seed and a stream number, so
    /// that, for example, driver noise does not shift the traffic's random numbers.
    pub fn fork(seed: u64, stream: u64) -> Rng {
        let mut mix = Rng::new(seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03));
        Rng::new(mix.next_u64())
    }
}

/// Sample the next distance of road lane `k` from `d` with the uniform number `u`.
fn sample_distance(traffic: &TrafficModel, k: RoadLane, d: u8, u: f64) -> u8 {
    let t = traffic.lane(k);
    match d {
        0 | NO_CAR.. => {
            if u < t.arrival {
                crate::highway::ARRIVAL
            } else {
                NO_CAR
            }
        }
        _ => {
            if u < t.closing {
                d.saturating_sub(1)
            } else {
                d
            }
        }
    }
}

/// Draw an index from a distribution by inversion; when rounding leaves `u` above the
/// total, the last index of positive probability.
fn sample_from(p: &[f64], u: f64) -> u8 {
    let mut acc = 0.0;
    let mut last = 0;
    for (i, &pi) in (0u8..).zip(p.iter()) {
        acc += pi;
        if u < acc {
            return i;
        }
        if pi > 0.0 {
            last = i;
        }
    }
    last
}

/// The highway simulator: the current state, the traffic model and the PRNG.
#[derive(Clone, Debug)]
pub struct Simulator {
    traffic: TrafficModel,
    state: State,
    rng: Rng,
}

impl Simulator {
    /// A simulator at a start state drawn from the default start distribution
    /// ([`StartModel::DEFAULT`]: ego in lane 2, each lane's distance from its stationary
    /// distribution) with the PRNG seeded by `seed`.
    pub fn new(traffic: TrafficModel, seed: u64) -> Simulator {
        Simulator::with_start(traffic, StartModel::DEFAULT, seed)
    }

    /// A simulator at a start state drawn from `start` with the PRNG seeded by `seed`: the
    /// distances with the first three uniform numbers of the PRNG, the lane with
    /// [`START_LANE_STREAM`].
    pub fn with_start(traffic: TrafficModel, start: StartModel, seed: u64) -> Simulator {
        let mut rng = Rng::new(seed);
        let d = RoadLane::ALL
            .map(|k| sample_from(&start.distance_distribution(&traffic, k), rng.next_f64()));
        let u = Rng::fork(seed, START_LANE_STREAM).next_f64();
        let lane = Lane::from_index(sample_from(&start.lanes(), u)).unwrap_or(Lane::Middle);
        // Sampled distances are always <= 9: clamping never changes them.
        let state = State::clamped(lane, d);
        Simulator {
            traffic,
            state,
            rng,
        }
    }

    /// A simulator starting in `state` (for tests and replays).
    pub fn starting_at(traffic: TrafficModel, state: State, seed: u64) -> Simulator {
        Simulator {
            traffic,
            state,
            rng: Rng::new(seed),
        }
    }

    /// The current state.
    pub const fn state(&self) -> State {
        self.state
    }

    /// The traffic model.
    pub const fn traffic(&self) -> &TrafficModel {
        &self.traffic
    }

    /// Apply `action`: the ego moves to the action's lane and each road lane's traffic
    /// advances by one step. Returns the new state.
    pub fn step(&mut self, action: Action) -> State {
        let d = RoadLane::ALL.map(|k| {
            let u = self.rng.next_f64();
            sample_distance(&self.traffic, k, self.state.distance(k), u)
        });
        // Sampled distances are always <= 9: clamping never changes them.
        self.state = State::clamped(action.target(), d);
        self.state
    }

    /// Put the ego and the traffic in `state` without touching the PRNG (for replays and
    /// for sampling successors of a chosen state).
    pub fn set_state(&mut self, state: State) {
        self.state = state;
    }
}

/// The longest drive the host and the firmware simulator run or read back, in control
/// steps: 5,000,000 steps are 5.8 days at 10 Hz, and a trajectory CSV of that length
/// (about 17 bytes a step, 85 MB) stays under the host's CSV size limit. A drive is summarised as
/// it runs, so its length costs time, not memory.
pub const MAX_DRIVE_STEPS: u32 = 5_000_000;

/// Running summary of a drive: steps, collisions and time per lane.
///
/// Each call to [`DriveSummary::record`] takes the state the ego arrived in after an
/// action; the start state is not counted (the ego did not choose it). A collision is an
/// arrival in a state where [`State::is_collision`] holds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DriveSummary {
    steps: u32,
    collisions: u32,
    lane_steps: PerLane<u32>,
}

impl DriveSummary {
    /// An empty summary.
    pub const fn new() -> DriveSummary {
        DriveSummary {
            steps: 0,
            collisions: 0,
            lane_steps: [0; LANES],
        }
    }

    /// Count one step that arrived in `state` (saturating at `u32::MAX`).
    pub fn record(&mut self, state: State) {
        self.steps = self.steps.saturating_add(1);
        if state.is_collision() {
            self.collisions = self.collisions.saturating_add(1);
        }
        if let Some(n) = self.lane_steps.get_mut(usize::from(state.lane().index())) {
            *n = n.saturating_add(1);
        }
    }

    /// Number of steps recorded.
    pub const fn steps(&self) -> u32 {
        self.steps
    }

    /// Number of steps that arrived in a collision.
    pub const fn collisions(&self) -> u32 {
        self.collisions
    }

    /// Steps spent in each lane 0..=4.
    pub const fn lane_steps(&self) -> PerLane<u32> {
        self.lane_steps
    }

    /// Fraction of steps spent in each lane 0..=4 (all zero before the first step).
    pub fn lane_fraction(&self) -> PerLane<f64> {
        let n = f64::from(self.steps.max(1));
        self.lane_steps.map(|c| f64::from(c) / n)
    }

    /// Fraction of steps spent off-road (lanes 0 and 4).
    pub fn off_road_fraction(&self) -> f64 {
        let [l0, _, _, _, l4] = self.lane_fraction();
        l0 + l4
    }

    /// Collisions per step (zero before the first step).
    pub fn collision_rate(&self) -> f64 {
        f64::from(self.collisions) / f64::from(self.steps.max(1))
    }

    /// Add the counts of `other` to this summary (saturating at `u32::MAX`), as if its
    /// steps had been recorded here: the summary of several drives, or of one drive
    /// counted in parts.
    pub fn merge(&mut self, other: &DriveSummary) {
        self.steps = self.steps.saturating_add(other.steps);
        self.collisions = self.collisions.saturating_add(other.collisions);
        for (n, m) in self.lane_steps.iter_mut().zip(other.lane_steps) {
            *n = n.saturating_add(m);
        }
    }
}

/// The one-line text of a drive summary that `hwirl drive` and `hwirl-fw drive` both
/// print: `1200 steps, 0 collisions (0.00%), off-road 30.7%, lanes 0:30.7% 1:69.3% ...`.
///
/// ```
/// use hwirl_core::simulator::DriveSummary;
///
/// assert_eq!(
///     DriveSummary::new().to_string(),
///     "0 steps, 0 collisions (0.00%), off-road 0.0%, lanes 0:0.0% 1:0.0% 2:0.0% 3:0.0% 4:0.0%"
/// );
/// ```
impl core::fmt::Display for DriveSummary {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "{} steps, {} collisions ({:.2}%), off-road {:.1}%, lanes",
            self.steps,
            self.collisions,
            100.0 * self.collision_rate(),
            100.0 * self.off_road_fraction()
        )?;
        for (lane, share) in self.lane_fraction().iter().enumerate() {
            write!(f, " {lane}:{:.1}%", 100.0 * share)?;
        }
        Ok(())
    }
}

/// The drive-summary record that `hwirl drive --json` and `hwirl-fw drive --json` both
/// print: `steps`, `collisions`, `collision_rate`, `off_road_fraction`, `lane_fraction`,
/// in this order, each the value of the accessor of that name. Declared once, here; the
/// firmware's telemetry flattens it into its own record.
impl serde::Serialize for DriveSummary {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut s = serializer.serialize_struct("DriveSummary", 5)?;
        s.serialize_field("steps", &self.steps())?;
        s.serialize_field("collisions", &self.collisions())?;
        s.serialize_field("collision_rate", &self.collision_rate())?;
        s.serialize_field("off_road_fraction", &self.off_road_fraction())?;
        s.serialize_field("lane_fraction", &self.lane_fraction())?;
        s.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::highway::{ACTIONS, GRIDS, ROAD_LANES, STATES};

    #[test]
    fn same_seed_same_trajectory() {
        let run = |seed| {
            let mut sim = Simulator::new(TrafficModel::DEFAULT, seed);
            let mut rng = Rng::new(99);
            (0..500)
                .map(|_| {
                    let a = Action::from_index(rng.below(5) as u8).unwrap();
                    sim.step(a).index()
                })
                .collect::<std::vec::Vec<_>>()
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }

    #[test]
    fn rng_below_is_in_range_and_roughly_uniform() {
        let mut rng = Rng::new(1);
        let mut counts = [0u32; LANES];
        for _ in 0..50_000 {
            counts[rng.below(5) as usize] += 1;
        }
        for c in counts {
            assert!((9_500..10_500).contains(&c), "{counts:?}");
        }
        assert_eq!(Rng::new(3).below(0), 0);
    }

    /// Pearson's chi-square of the sampled successors against the exact distribution,
    /// for a spread of (state, action) pairs. With 7 degrees of freedom at most, a
    /// statistic above 30 has probability below 1e-4 under the null hypothesis.
    #[test]
    fn simulator_frequencies_match_exact_transitions() {
        let traffic = TrafficModel::DEFAULT;
        let n = 20_000u32;
        for i in (0..STATES as u16).step_by(97) {
            let s = State::from_index(i).unwrap();
            let a = Action::from_index((i % ACTIONS as u16) as u8).unwrap();
            let exact = traffic.transitions(s, a);
            let mut counts = [0u32; 8];
            let mut sim = Simulator::starting_at(traffic, s, u64::from(i));
            for _ in 0..n {
                sim.set_state(s);
                let got = sim.step(a);
                let slot = exact.iter().position(|&(t, _)| t == got);
                counts[slot.expect("sampled successor not in the exact list")] += 1;
            }
            let chi2: f64 = exact
                .iter()
                .zip(counts)
                .map(|(&(_, p), c)| {
                    let e = p * f64::from(n);
                    (f64::from(c) - e).powi(2) / e
                })
                .sum();
            assert!(chi2 < 30.0, "state {s} action {a}: chi2 {chi2}");
        }
    }

    #[test]
    fn start_state_follows_the_start_distribution() {
        let traffic = TrafficModel::DEFAULT;
        let n = 40_000u32;
        let mut counts = [[0u32; GRIDS]; ROAD_LANES];
        for seed in 0..u64::from(n) {
            let s = Simulator::new(traffic, seed).state();
            assert_eq!(s.lane(), Lane::Middle);
            for k in RoadLane::ALL {
                counts[k.position()][s.distance(k) as usize] += 1;
            }
        }
        for k in RoadLane::ALL {
            let pi = traffic.stationary(k);
            let chi2: f64 = (0..GRIDS)
                .map(|d| {
                    let e = pi[d] * f64::from(n);
                    (f64::from(counts[k.position()][d]) - e).powi(2) / e
                })
                .sum();
            // 9 degrees of freedom: P(chi2 > 35) < 1e-4.
            assert!(chi2 < 35.0, "lane {k:?}: chi2 {chi2}");
        }
    }

    #[test]
    fn the_start_lane_does_not_change_the_traffic() {
        let spread = StartModel::new(
            [0.2, 0.2, 0.2, 0.2, 0.2],
            crate::start::StartDistances::Stationary,
        )
        .unwrap();
        let mut lanes = [false; LANES];
        for seed in 0..200 {
            let mut a = Simulator::new(TrafficModel::DEFAULT, seed);
            let mut b = Simulator::with_start(TrafficModel::DEFAULT, spread, seed);
            lanes[usize::from(b.state().lane().index())] = true;
            assert_eq!(a.state().distances(), b.state().distances());
            for _ in 0..50 {
                let action = Action::steer_to(Lane::Middle);
                assert_eq!(a.step(action), b.step(action));
            }
        }
        assert_eq!(lanes, [true; LANES]);
    }

    #[test]
    fn summary_counts_collisions_and_lanes() {
        let mut s = DriveSummary::new();
        assert_eq!(s.lane_fraction(), [0.0; LANES]);
        s.record(State::new(Lane::Left, [0, 3, 3]).unwrap());
        s.record(State::new(Lane::OffRoadLeft, [0, 3, 3]).unwrap());
        assert_eq!(s.steps(), 2);
        assert_eq!(s.collisions(), 1);
        assert_eq!(s.lane_fraction(), [0.5, 0.5, 0.0, 0.0, 0.0]);
        assert_eq!(s.off_road_fraction(), 0.5);
    }

    fn summary_of(states: &[State]) -> DriveSummary {
        let mut s = DriveSummary::new();
        for &state in states {
            s.record(state);
        }
        s
    }

    #[test]
    fn merge_equals_recording_both_parts() {
        let crash = State::new(Lane::Middle, [9, 0, 9]).unwrap();
        let off = State::new(Lane::OffRoadRight, [9, 9, 9]).unwrap();
        let free = State::new(Lane::Left, [5, 9, 3]).unwrap();
        let first = [crash, free, free];
        let second = [off, crash];
        let mut merged = summary_of(&first);
        merged.merge(&summary_of(&second));
        assert_eq!(merged, summary_of(&[&first[..], &second[..]].concat()));
        assert_eq!(merged.steps(), 5);
        assert_eq!(merged.collisions(), 2);
        assert_eq!(merged.lane_steps(), [0, 2, 2, 0, 1]);
        // Merging an empty summary changes nothing; counts saturate.
        let before = merged;
        merged.merge(&DriveSummary::new());
        assert_eq!(merged, before);
        let mut big = merged;
        for _ in 0..32 {
            let copy = big;
            big.merge(&copy); // doubles every count
        }
        assert_eq!(big.steps(), u32::MAX);
        assert_eq!(big.collisions(), u32::MAX);
        assert!(big.lane_steps().iter().all(|&n| n == 0 || n == u32::MAX));
    }

    #[test]
    fn summary_serializes_the_shared_record() {
        let s = summary_of(&[
            State::new(Lane::Middle, [9, 0, 9]).unwrap(),
            State::new(Lane::OffRoadLeft, [9, 9, 9]).unwrap(),
            State::new(Lane::Right, [9, 9, 4]).unwrap(),
        ]);
        let json = serde_json::to_string(&s).unwrap();
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        let keys: std::vec::Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
        // serde_json's map is sorted; the text keeps the declared order.
        assert_eq!(
            keys,
            [
                "collision_rate",
                "collisions",
                "lane_fraction",
                "off_road_fraction",
                "steps"
            ]
        );
        let order: std::vec::Vec<usize> = [
            "\"steps\"",
            "\"collisions\"",
            "\"collision_rate\"",
            "\"off_road_fraction\"",
            "\"lane_fraction\"",
        ]
        .iter()
        .map(|k| json.find(k).unwrap())
        .collect();
        assert!(order.is_sorted(), "{json}");
        assert_eq!(v["steps"], 3);
        assert_eq!(v["collisions"], 1);
        assert_eq!(v["collision_rate"].as_f64(), Some(s.collision_rate()));
        assert_eq!(v["off_road_fraction"].as_f64(), Some(s.off_road_fraction()));
        let lanes: std::vec::Vec<f64> = v["lane_fraction"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(lanes, s.lane_fraction());
    }
}
