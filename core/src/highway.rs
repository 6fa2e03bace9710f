//! The highway MDP: lanes, states, actions and the exact traffic dynamics.
//!
//! A car drives on a highway at a fixed speed, faster than all other cars. There are
//! five lanes: 0 (left off-road), 1, 2, 3 (the road) and 4 (right off-road). A [`State`]
//! is the ego lane and, for each road lane, the grid distance `0..=9` to the closest car
//! ahead (0: level with the ego, 9: no car within sight). An [`Action`] names the lane the
//! ego is in at the next step.
//!
//! # Index layout (public contract)
//!
//! Every table, exported MDP and image uses these dense indices:
//!
//! * state index = `lane * 1000 + d1 * 100 + d2 * 10 + d3`, in `0..5000` (the strides are
//!   [`LANE_STRIDE`], [`D1_STRIDE`], [`D2_STRIDE`], [`D3_STRIDE`], derived from [`GRIDS`]);
//! * action index = target lane, in `0..5`;
//! * pair index = `state * 5 + action`, in `0..25000`.
//!
//! ```
//! use hwirl_core::highway::{Action, Lane, State};
//!
//! let s = State::new(Lane::Middle, [3, 0, 9]).unwrap();
//! assert_eq!(s.index(), 2309);
//! assert_eq!(State::from_index(2309), Some(s));
//! assert_eq!(State::from_index(5000), None);
//! assert!(s.is_collision()); // a car level with the ego in its own lane
//! let a = Action::steer_to(Lane::Left);
//! assert_eq!(hwirl_core::highway::pair_index(s, a), 2309 * 5 + 1);
//! ```
//!
//! # Traffic
//!
//! Independently per road lane `k`, with arrival probability `p_k` and closing
//! probability `v_k` (see [`TrafficModel`]):
//!
//! * `d = 9`: next 8 with probability `p_k` (a car comes into sight), else 9;
//! * `1 <= d <= 8`: next `d - 1` with probability `v_k` (the ego closes in), else `d`;
//! * `d = 0`: the car falls behind; next 8 with probability `p_k`, else 9.
//!
//! So a (state, action) pair has at most 8 successors and the model factors over lanes.

use core::fmt;

use serde::{Deserialize, Serialize};

/// Number of lanes, off-road lanes included.
pub const LANES: usize = 5;
/// Number of road lanes (1, 2, 3) that carry traffic.
pub const ROAD_LANES: usize = 3;
/// Number of distance grids per road lane (`0..=9`).
pub const GRIDS: usize = 10;
/// Dense-index stride of the distance in road lane 3 (the last digit): 1.
pub const D3_STRIDE: usize = 1;
/// Dense-index stride of the distance in road lane 2: [`GRIDS`].
pub const D2_STRIDE: usize = GRIDS * D3_STRIDE;
/// Dense-index stride of the distance in road lane 1: [`GRIDS`] squared.
pub const D1_STRIDE: usize = GRIDS * D2_STRIDE;
/// Dense-index stride of the ego lane: the traffic configurations, `GRIDS ^ ROAD_LANES`.
pub const LANE_STRIDE: usize = GRIDS * D1_STRIDE;
/// Number of states: 5 lanes x 10 x 10 x 10 distances.
pub const STATES: usize = LANES * LANE_STRIDE;
/// Number of actions: steer to lane 0..=4.
pub const ACTIONS: usize = LANES;
/// Number of state-action pairs.
pub const PAIRS: usize = STATES * ACTIONS;
/// Largest number of successors of one (state, action): two outcomes per road lane.
pub const MAX_SUCCESSORS: usize = 8;
/// Distance value meaning "no car within sight".
pub const NO_CAR: u8 = 9;
/// Distance at which a newly arriving car comes into sight.
pub const ARRIVAL: u8 = 8;
/// Largest distance value.
pub const MAX_DISTANCE: u8 = 9;

/// One value per lane, off-road lanes included, indexed by [`Lane::index`] (e.g. the
/// fraction of steps a drive spent in each lane).
pub type PerLane<T> = [T; LANES];
/// One value per road lane 1, 2, 3, indexed by [`RoadLane::position`] (e.g. the distances
/// of a [`State`], or each lane's traffic).
pub type PerRoadLane<T> = [T; ROAD_LANES];
/// One value per distance grid `0..=9` (e.g. a lane's stationary distribution).
pub type PerGrid<T> = [T; GRIDS];

// One digit per road lane below the lane digit; every state index fits a `u16`.
const _: () = {
    assert!(LANE_STRIDE == GRIDS * GRIDS * GRIDS);
    assert!(ROAD_LANES == 3);
    assert!(STATES <= u16::MAX as usize);
    assert!(MAX_DISTANCE as usize == GRIDS - 1);
};

// The strides and the digit modulus as `u16`s for the `u16` state index (no truncation:
// `STATES <= u16::MAX`, checked above).
const LANE_STRIDE_U16: u16 = LANE_STRIDE as u16;
const D1_STRIDE_U16: u16 = D1_STRIDE as u16;
const D2_STRIDE_U16: u16 = D2_STRIDE as u16;
const D3_STRIDE_U16: u16 = D3_STRIDE as u16;
const GRIDS_U16: u16 = GRIDS as u16;

/// A lane of the highway, numbered left to right as in the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[repr(u8)]
pub enum Lane {
    /// Lane 0, the left off-road shoulder.
    OffRoadLeft = 0,
    /// Lane 1, the left road lane.
    Left = 1,
    /// Lane 2, the middle road lane.
    Middle = 2,
    /// Lane 3, the right road lane.
    Right = 3,
    /// Lane 4, the right off-road shoulder.
    OffRoadRight = 4,
}

impl Lane {
    /// All lanes in index order.
    pub const ALL: PerLane<Lane> = [
        Lane::OffRoadLeft,
        Lane::Left,
        Lane::Middle,
        Lane::Right,
        Lane::OffRoadRight,
    ];

    /// The lane with index `i` (`0..=4`), or `None`.
    pub const fn from_index(i: u8) -> Option<Lane> {
        match i {
            0 => Some(Lane::OffRoadLeft),
            1 => Some(Lane::Left),
            2 => Some(Lane::Middle),
            3 => Some(Lane::Right),
            4 => Some(Lane::OffRoadRight),
            _ => None,
        }
    }

    /// The lane's index, `0..=4`.
    pub const fn index(self) -> u8 {
        self as u8
    }

    /// Whether the lane is one of the two off-road shoulders (0 or 4).
    pub const fn is_off_road(self) -> bool {
        matches!(self, Lane::OffRoadLeft | Lane::OffRoadRight)
    }

    /// The road lane this lane is, or `None` for an off-road shoulder.
    pub const fn road(self) -> Option<RoadLane> {
        match self {
            Lane::Left => Some(RoadLane::Left),
            Lane::Middle => Some(RoadLane::Middle),
            Lane::Right => Some(RoadLane::Right),
            Lane::OffRoadLeft | Lane::OffRoadRight => None,
        }
    }

    /// How many lanes apart `self` and `other` are.
    pub const fn distance_to(self, other: Lane) -> u8 {
        self.index().abs_diff(other.index())
    }
}

impl fmt::Display for Lane {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.index())
    }
}

/// One of the three road lanes, the ones that carry traffic.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[repr(u8)]
pub enum RoadLane {
    /// Lane 1.
    Left = 0,
    /// Lane 2.
    Middle = 1,
    /// Lane 3.
    Right = 2,
}

impl RoadLane {
    /// The road lanes left to right.
    pub const ALL: PerRoadLane<RoadLane> = [RoadLane::Left, RoadLane::Middle, RoadLane::Right];

    /// Position among the road lanes: 0 for lane 1, 1 for lane 2, 2 for lane 3.
    pub const fn position(self) -> usize {
        self as usize
    }

    /// The lane this road lane is.
    pub const fn lane(self) -> Lane {
        match self {
            RoadLane::Left => Lane::Left,
            RoadLane::Middle => Lane::Middle,
            RoadLane::Right => Lane::Right,
        }
    }
}

/// An action: the lane the ego is in at the next step (a lane change completes within one
/// step, so every lane is reachable from every lane).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Action(Lane);

impl Action {
    /// All actions in index order.
    pub const ALL: [Action; ACTIONS] = [
        Action(Lane::OffRoadLeft),
        Action(Lane::Left),
        Action(Lane::Middle),
        Action(Lane::Right),
        Action(Lane::OffRoadRight),
    ];

    /// The action that steers to `lane`.
    pub const fn steer_to(lane: Lane) -> Action {
        Action(lane)
    }

    /// The lane the ego is in after this action.
    pub const fn target(self) -> Lane {
        self.0
    }

    /// The action with index `i` (`0..=4`, the target lane), or `None`.
    pub const fn from_index(i: u8) -> Option<Action> {
        match Lane::from_index(i) {
            Some(lane) => Some(Action(lane)),
            None => None,
        }
    }

    /// The action's index, `0..=4`.
    pub const fn index(self) -> u8 {
        self.0.index()
    }
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.index())
    }
}

/// A state of the highway MDP: the ego lane and the distance to the closest car ahead in
/// each road lane.
///
/// Every value of this type is valid (distances are `0..=9`); it can only be built through
/// checked constructors. It serializes as its dense index (a `u16`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "u16", into = "u16")]
pub struct State {
    lane: Lane,
    d: PerRoadLane<u8>,
}

impl State {
    /// The state with ego lane `lane` and distances `d` (lanes 1, 2, 3), or `None` if a
    /// distance exceeds 9.
    pub const fn new(lane: Lane, d: PerRoadLane<u8>) -> Option<State> {
        let [d1, d2, d3] = d;
        if d1 > MAX_DISTANCE || d2 > MAX_DISTANCE || d3 > MAX_DISTANCE {
            None
        } else {
            Some(State { lane, d })
        }
    }

    /// The state with ego lane `lane` and distances `d`, each clamped to at most 9.
    pub const fn clamped(lane: Lane, d: PerRoadLane<u8>) -> State {
        let [d1, d2, d3] = d;
        const fn c(x: u8) -> u8 {
            if x > MAX_DISTANCE { MAX_DISTANCE } else { x }
        }
        State {
            lane,
            d: [c(d1), c(d2), c(d3)],
        }
    }

    /// The state with dense index `i` (see the [module docs](self)), or `None` if
    /// `i >= 5000`.
    pub const fn from_index(i: u16) -> Option<State> {
        let Some(lane) = Lane::from_index((i / LANE_STRIDE_U16) as u8) else {
            return None;
        };
        let d1 = ((i / D1_STRIDE_U16) % GRIDS_U16) as u8;
        let d2 = ((i / D2_STRIDE_U16) % GRIDS_U16) as u8;
        let d3 = ((i / D3_STRIDE_U16) % GRIDS_U16) as u8;
        Some(State {
            lane,
            d: [d1, d2, d3],
        })
    }

    /// The dense index `lane * 1000 + d1 * 100 + d2 * 10 + d3`, in `0..5000`.
    pub const fn index(self) -> u16 {
        let [d1, d2, d3] = self.d;
        // Cannot overflow: lane <= 4 and every distance <= 9, so the result is < 5000.
        #[allow(clippy::arithmetic_side_effects)]
        let i = self.lane.index() as u16 * LANE_STRIDE_U16
            + d1 as u16 * D1_STRIDE_U16
            + d2 as u16 * D2_STRIDE_U16
            + d3 as u16 * D3_STRIDE_U16;
        i
    }

    /// The ego lane.
    pub const fn lane(self) -> Lane {
        self.lane
    }

    /// The distance to the closest car ahead in road lane `k` (`0..=9`).
    pub const fn distance(self, k: RoadLane) -> u8 {
        match k {
            RoadLane::Left => self.d[0],
            RoadLane::Middle => self.d[1],
            RoadLane::Right => self.d[2],
        }
    }

    /// The distances in lanes 1, 2, 3.
    pub const fn distances(self) -> PerRoadLane<u8> {
        self.d
    }

    /// The distance to the closest car ahead in `lane`, or `None` for an off-road lane.
    pub const fn distance_in(self, lane: Lane) -> Option<u8> {
        match lane.road() {
            Some(k) => Some(self.distance(k)),
            None => None,
        }
    }

    /// The same traffic with the ego in `lane`.
    pub const fn with_lane(self, lane: Lane) -> State {
        State { lane, d: self.d }
    }

    /// A collision: the ego is in a road lane whose closest car is level with it (`d = 0`).
    pub const fn is_collision(self) -> bool {
        matches!(self.distance_in(self.lane), Some(0))
    }

    /// The ego is on one of the off-road shoulders (lane 0 or 4).
    pub const fn is_off_road(self) -> bool {
        self.lane.is_off_road()
    }

    /// All 5000 states in index order.
    pub fn all() -> impl Iterator<Item = State> + Clone {
        (0..STATES as u16).filter_map(State::from_index)
    }
}

impl From<State> for u16 {
    fn from(s: State) -> u16 {
        s.index()
    }
}

/// A state index outside `0..5000`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InvalidStateIndex(pub u16);

impl fmt::Display for InvalidStateIndex {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "state index {} is not in 0..{STATES}", self.0)
    }
}

impl TryFrom<u16> for State {
    type Error = InvalidStateIndex;
    fn try_from(i: u16) -> Result<State, InvalidStateIndex> {
        State::from_index(i).ok_or(InvalidStateIndex(i))
    }
}

impl fmt::Display for State {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [d1, d2, d3] = self.d;
        write!(f, "(lane {}, d = {d1},{d2},{d3})", self.lane)
    }
}

/// The dense pair index `state * 5 + action`, in `0..25000`.
pub const fn pair_index(state: State, action: Action) -> usize {
    // Cannot overflow: state index < 5000 and action < 5.
    #[allow(clippy::arithmetic_side_effects)]
    let i = state.index() as usize * ACTIONS + action.index() as usize;
    i
}

/// The (state, action) with dense pair index `i`, or `None` if `i >= 25000`.
pub fn pair_from_index(i: usize) -> Option<(State, Action)> {
    let s = u16::try_from(i.checked_div(ACTIONS)?).ok()?;
    let a = u8::try_from(i.checked_rem(ACTIONS)?).ok()?;
    Some((State::from_index(s)?, Action::from_index(a)?))
}

/// Traffic of one road lane: how often cars appear and how fast the ego closes in on them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LaneTraffic {
    /// `p_k`: probability per step that a car comes into sight (at distance 8) when none is.
    pub arrival: f64,
    /// `v_k`: probability per step that the ego closes in one grid on the car ahead.
    pub closing: f64,
}

/// Why a [`TrafficModel`] was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum TrafficError {
    /// An arrival probability of road lane `lane` (0-based position) is not in `(0, 1]`.
    Arrival {
        /// Position of the road lane (0 for lane 1).
        lane: usize,
    },
    /// A closing probability of road lane `lane` (0-based position) is not in `(0, 1]`.
    Closing {
        /// Position of the road lane (0 for lane 1).
        lane: usize,
    },
}

impl fmt::Display for TrafficError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            TrafficError::Arrival { lane } => {
                write!(
                    f,
                    "arrival probability of lane {} must be in (0, 1]",
                    lane.saturating_add(1)
                )
            }
            TrafficError::Closing { lane } => {
                write!(
                    f,
                    "closing probability of lane {} must be in (0, 1]",
                    lane.saturating_add(1)
                )
            }
        }
    }
}

/// Up to two successor distances of one road lane with their probabilities.
pub type LaneSuccessors = heapless::Vec<(u8, f64), 2>;

/// Up to eight successor states of one (state, action) with their probabilities.
pub type Transitions = heapless::Vec<(State, f64), MAX_SUCCESSORS>;

/// The traffic parameters `p_k`, `v_k` of the three road lanes.
///
/// Every probability is in `(0, 1]`, so each lane's distance chain is irreducible and has a
/// unique stationary distribution.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrafficModel {
    lanes: PerRoadLane<LaneTraffic>,
}

impl Default for TrafficModel {
    fn default() -> Self {
        TrafficModel::DEFAULT
    }
}

impl TrafficModel {
    /// The documented defaults, the one place these numbers live:
    ///
    /// | lane | arrival `p_k` | closing `v_k` | reading |
    /// | --- | --- | --- | --- |
    /// | 1 (left) | 0.20 | 0.30 | sparse, fast cars: the ego closes in slowly |
    /// | 2 (middle) | 0.30 | 0.50 | medium |
    /// | 3 (right) | 0.40 | 0.70 | dense, slow cars: the ego closes in fast |
    ///
    /// The lanes differ in density and speed so that lane preferences are visible in the
    /// state-action frequencies, and a car always spends at least one step at distance 1
    /// before it comes level, so every collision can be avoided by looking one grid ahead.
    /// A style that never leaves lane 1, 2 or 3 collides on about 3.2%, 5.2% or 7.2% of its
    /// steps (the stationary probability of distance 0).
    pub const DEFAULT: TrafficModel = TrafficModel {
        lanes: [
            LaneTraffic {
                arrival: 0.20,
                closing: 0.30,
            },
            LaneTraffic {
                arrival: 0.30,
                closing: 0.50,
            },
            LaneTraffic {
                arrival: 0.40,
                closing: 0.70,
            },
        ],
    };

    /// A traffic model with the given lanes (1, 2, 3), checked.
    pub fn new(lanes: PerRoadLane<LaneTraffic>) -> Result<TrafficModel, TrafficError> {
        for (lane, t) in lanes.iter().enumerate() {
            if !(t.arrival > 0.0 && t.arrival <= 1.0) {
                return Err(TrafficError::Arrival { lane });
            }
            if !(t.closing > 0.0 && t.closing <= 1.0) {
                return Err(TrafficError::Closing { lane });
            }
        }
        Ok(TrafficModel { lanes })
    }

    /// The parameters of road lane `k`.
    pub const fn lane(&self, k: RoadLane) -> LaneTraffic {
        match k {
            RoadLane::Left => self.lanes[0],
            RoadLane::Middle => self.lanes[1],
            RoadLane::Right => self.lanes[2],
        }
    }

    /// The parameters of the three road lanes.
    pub const fn lanes(&self) -> PerRoadLane<LaneTraffic> {
        self.lanes
    }

    /// The successor distances of road lane `k` from distance `d`, with their
    /// probabilities; outcomes of probability zero are left out. A `d > 9` is treated as 9.
    pub fn lane_successors(&self, k: RoadLane, d: u8) -> LaneSuccessors {
        let t = self.lane(k);
        let (a, pa, b, pb) = match d {
            0 | NO_CAR.. => (ARRIVAL, t.arrival, NO_CAR, 1.0 - t.arrival),
            _ => (d.saturating_sub(1), t.closing, d, 1.0 - t.closing),
        };
        let mut out = LaneSuccessors::new();
        for (next, p) in [(a, pa), (b, pb)] {
            if p > 0.0 {
                // Capacity 2 and at most two pushes: cannot fail.
                let _ = out.push((next, p));
            }
        }
        out
    }

    /// The stationary distribution of road lane `k`'s distance chain, indexed by distance.
    ///
    /// Closed form: one cycle of the chain spends on average `1/v` steps at each of the
    /// distances 8..1, one step at 0 and `(1-p)/p` steps at 9, so with
    /// `L = 8/v + 1 + (1-p)/p` the probabilities are `1/(vL)` for 1..=8, `1/L` for 0 and
    /// `(1-p)/(pL)` for 9.
    pub fn stationary(&self, k: RoadLane) -> PerGrid<f64> {
        let t = self.lane(k);
        let at_nine = (1.0 - t.arrival) / t.arrival;
        let per_grid = 1.0 / t.closing;
        let cycle = 8.0 * per_grid + 1.0 + at_nine;
        let mut pi = [per_grid / cycle; GRIDS];
        // Distance 0 is the first grid and NO_CAR (9) the last.
        let [level, .., no_car] = &mut pi;
        *level = 1.0 / cycle;
        *no_car = at_nine / cycle;
        pi
    }

    /// The exact transition distribution of `(state, action)`: every successor state with
    /// positive probability, in increasing state-index order, probabilities summing to 1.
    pub fn transitions(&self, state: State, action: Action) -> Transitions {
        let [l1, l2, l3] = RoadLane::ALL.map(|k| self.lane_successors(k, state.distance(k)));
        let lane = action.target();
        let mut out = Transitions::new();
        for &(d1, p1) in &l1 {
            for &(d2, p2) in &l2 {
                for &(d3, p3) in &l3 {
                    if let Some(next) = State::new(lane, [d1, d2, d3]) {
                        // At most 2 x 2 x 2 = MAX_SUCCESSORS pushes: cannot fail.
                        let _ = out.push((next, p1 * p2 * p3));
                    }
                }
            }
        }
        out.sort_unstable_by_key(|&(s, _)| s.index());
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn every_index_round_trips(i in 0..STATES as u16) {
            let s = State::from_index(i).unwrap();
            prop_assert_eq!(s.index(), i);
            let [d1, d2, d3] = s.distances();
            prop_assert_eq!(State::new(s.lane(), [d1, d2, d3]), Some(s));
        }

        #[test]
        fn indices_from_5000_are_rejected(i in STATES as u16..) {
            prop_assert_eq!(State::from_index(i), None);
            prop_assert_eq!(State::try_from(i), Err(InvalidStateIndex(i)));
        }

        #[test]
        fn transitions_are_distributions_over_valid_states(i in 0..STATES as u16, a in 0..ACTIONS as u8) {
            let s = State::from_index(i).unwrap();
            let a = Action::from_index(a).unwrap();
            let t = TrafficModel::DEFAULT.transitions(s, a);
            prop_assert!(!t.is_empty() && t.len() <= MAX_SUCCESSORS);
            let total: f64 = t.iter().map(|&(_, p)| p).sum();
            prop_assert!((total - 1.0).abs() <= 1e-12, "sum {}", total);
            for &(next, p) in &t {
                prop_assert!(p >= 0.0);
                prop_assert!(State::from_index(next.index()) == Some(next));
                prop_assert_eq!(next.lane(), a.target());
            }
        }

        #[test]
        fn pair_index_round_trips(i in 0usize..PAIRS) {
            let (s, a) = pair_from_index(i).unwrap();
            prop_assert_eq!(pair_index(s, a), i);
        }

        #[test]
        fn traffic_models_with_valid_probabilities_are_accepted(
            p in proptest::array::uniform3(0.001f64..=1.0),
            v in proptest::array::uniform3(0.001f64..=1.0),
        ) {
            let lanes = [0, 1, 2].map(|k| LaneTraffic { arrival: p[k], closing: v[k] });
            let m = TrafficModel::new(lanes).unwrap();
            for k in RoadLane::ALL {
                let pi = m.stationary(k);
                prop_assert!((pi.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn pair_indices_from_25000_are_rejected() {
        assert_eq!(pair_from_index(PAIRS), None);
        assert_eq!(pair_from_index(usize::MAX), None);
    }

    #[test]
    fn lane_and_action_indices_are_checked() {
        for i in 0..5u8 {
            assert_eq!(Lane::from_index(i).unwrap().index(), i);
            assert_eq!(Action::from_index(i).unwrap().index(), i);
        }
        assert_eq!(Lane::from_index(5), None);
        assert_eq!(Action::from_index(255), None);
        assert_eq!(State::new(Lane::Left, [0, 10, 0]), None);
    }

    #[test]
    fn stationary_distribution_is_invariant_under_the_lane_chain() {
        let m = TrafficModel::DEFAULT;
        for k in RoadLane::ALL {
            let pi = m.stationary(k);
            let mut next = [0.0; GRIDS];
            for d in 0..GRIDS as u8 {
                for (d2, p) in m.lane_successors(k, d) {
                    next[d2 as usize] += pi[d as usize] * p;
                }
            }
            for d in 0..GRIDS {
                assert!((next[d] - pi[d]).abs() < 1e-15, "lane {k:?} grid {d}");
            }
        }
    }

    #[test]
    fn invalid_traffic_is_refused() {
        let ok = LaneTraffic {
            arrival: 0.5,
            closing: 0.5,
        };
        let bad_p = LaneTraffic {
            arrival: 0.0,
            closing: 0.5,
        };
        let bad_v = LaneTraffic {
            arrival: 0.5,
            closing: f64::NAN,
        };
        assert_eq!(
            TrafficModel::new([ok, bad_p, ok]),
            Err(TrafficError::Arrival { lane: 1 })
        );
        assert_eq!(
            TrafficModel::new([ok, ok, bad_v]),
            Err(TrafficError::Closing { lane: 2 })
        );
    }

    #[test]
    fn collisions_and_off_road() {
        let s = State::new(Lane::Left, [0, 5, 5]).unwrap();
        assert!(s.is_collision());
        assert!(!s.with_lane(Lane::Middle).is_collision());
        assert!(!s.with_lane(Lane::OffRoadLeft).is_collision());
        assert!(s.with_lane(Lane::OffRoadRight).is_off_road());
        assert!(!s.is_off_road());
    }
}
