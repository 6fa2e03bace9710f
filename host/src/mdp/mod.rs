//! Tabular MDPs: the two linear maps every solver needs, for the highway and for any MDP.
//!
//! A solver only ever needs the transition model `P` in two directions:
//!
//! * backwards, [`Mdp::q_values`]: `q(s,a) = r(s,a) + gamma * sum_s' P(s'|s,a) v(s')`
//!   (value iteration, policy evaluation, soft value iteration);
//! * forwards, [`Mdp::push_pairs`]: `p'(s') = sum_(s,a) x(s,a) P(s'|s,a)` for a mass `x` on
//!   state-action pairs (state-visit distributions, occupancies).
//!
//! Pairs are indexed `s * num_actions + a` throughout.
//!
//! [`HighwayMdp`] computes both through the factored traffic model: the action only sets
//! the next lane and the three road lanes' traffic moves independently, so the expected
//! next value `W(a, d) = E[v(a, d')]` is three small contractions (one per road lane,
//! each a 10 x 10 kernel with two non-zeros per row) for each of the 5 lanes, and then
//! `q(s, a) = r(s, a) + gamma * W(a, d(s))`: about 55 thousand multiply-adds per sweep.
//! [`SparseMdp`] stores `P` as compressed sparse rows, for MDPs read from files (and the
//! highway exported to that format, to check one against the other).
//!
//! # The generic sweep
//!
//! [`SparseMdp`]'s [`Mdp::backup_max`] fuses the expectation, the reward and the maximum
//! over actions into one pass over the rows, with no q vector and no allocation, and runs
//! over fixed blocks of `SWEEP_BLOCK` (512) states on rayon's pool. Every value is computed by
//! the same serial code whichever thread runs its block, summing its row in stored order,
//! so the result is bit-for-bit the same for any number of threads (and the same as the
//! straightforward q-then-max sweep; the tests check both).
//!
//! ```
//! use hwirl::core::highway::{ACTIONS, STATES, TrafficModel};
//! use hwirl::mdp::{HighwayMdp, Mdp, SparseMdp};
//!
//! // The factored highway and its generic sparse form are the same MDP.
//! let highway = HighwayMdp::new(TrafficModel::DEFAULT);
//! let sparse = SparseMdp::from_highway(&TrafficModel::DEFAULT);
//! assert_eq!((highway.num_states(), highway.num_actions()), (STATES, ACTIONS));
//! assert_eq!((sparse.num_states(), sparse.num_actions()), (STATES, ACTIONS));
//! ```

use hwirl_core::highway::{
    ACTIONS, D1_STRIDE, D2_STRIDE, D3_STRIDE, GRIDS, LANE_STRIDE, LANES, PerRoadLane, RoadLane,
    STATES, State, TrafficModel,
};
use hwirl_core::start::StartModel;

mod layout;
mod shape;
mod sparse;

pub use shape::{SUM_TOLERANCE, SparseMdpError, check_shape};
pub use sparse::SparseMdp;

/// States per ego lane: one block of `GRIDS^ROAD_LANES` (10 x 10 x 10) traffic configurations.
const BLOCK: usize = LANE_STRIDE;

/// A finite MDP with a start distribution, seen through its two transition maps.
pub trait Mdp: Sync {
    /// Number of states.
    fn num_states(&self) -> usize;
    /// Number of actions (every state has every action).
    fn num_actions(&self) -> usize;
    /// The start distribution over states.
    fn start(&self) -> &[f64];
    /// For every pair: `q[i] = r[i] + gamma * E[v(s') | pair i]`. Slices: `v` has one entry
    /// per state, `r` and `q` one per pair.
    fn q_values(&self, v: &[f64], r: &[f64], gamma: f64, q: &mut [f64]);
    /// Push a mass `x` on pairs one step forward: `out[s'] = sum_i x[i] P(s' | pair i)`.
    fn push_pairs(&self, x: &[f64], out: &mut [f64]);

    /// Push a state distribution `p` one step forward under a deterministic `policy`
    /// (one action per state): `out[s'] = sum_s p[s] P(s' | s, policy[s])`. The default
    /// goes through [`Mdp::push_pairs`].
    fn push_policy(&self, p: &[f64], policy: &[u8], out: &mut [f64]) {
        let na = self.num_actions();
        let mut x = vec![0.0; self.num_pairs()];
        for ((row, &ps), &a) in x.chunks_exact_mut(na).zip(p).zip(policy) {
            row[usize::from(a)] = ps;
        }
        self.push_pairs(&x, out);
    }

    /// The fixed-policy expectation: `out[s] = 0 + gamma * E[y(s') | s, policy[s]]`,
    /// bit for bit `q_values(y, 0, gamma)` at each state's action (the `0 +` turns a
    /// `-0.0` into `0.0` as that sum does). The default goes through [`Mdp::q_values`];
    /// an MDP may read only the chosen rows.
    fn expect_policy(&self, y: &[f64], policy: &[u8], gamma: f64, out: &mut [f64]) {
        let na = self.num_actions();
        let zeros = vec![0.0; self.num_pairs()];
        let mut q = vec![0.0; self.num_pairs()];
        self.q_values(y, &zeros, gamma, &mut q);
        for ((o, row), &a) in out.iter_mut().zip(q.chunks_exact(na)).zip(policy) {
            *o = row[usize::from(a)];
        }
    }

    /// One Bellman optimality sweep: `v_out[s] = max_a r(s,a) + gamma E[v(s') | s, a]`.
    /// The default goes through [`Mdp::q_values`]; an MDP may use `r`'s sparsity.
    fn backup_max(&self, v: &[f64], r: &Reward, gamma: f64, v_out: &mut [f64]) {
        let na = self.num_actions();
        let mut q = vec![0.0; self.num_pairs()];
        self.q_values(v, r.values(), gamma, &mut q);
        for (o, row) in v_out.iter_mut().zip(q.chunks_exact(na)) {
            *o = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        }
    }

    /// Number of state-action pairs.
    fn num_pairs(&self) -> usize {
        self.num_states() * self.num_actions()
    }

    /// The MDP as explicit sparse rows, if it is stored that way: solvers that need the
    /// rows themselves (policy iteration's multilevel method) use it. Default `None`.
    fn sparse(&self) -> Option<&SparseMdp> {
        None
    }
}

/// The most actions an MDP may have: policies store one action per state as a `u8`
/// (`Vec<u8>`, [`crate::policy::TabularPolicy`], the learners' policies), so every constructor
/// and reader of an MDP refuses more.
pub const MAX_ACTIONS: usize = 1 << u8::BITS;

/// A state-action reward, one value per pair, with the states whose row is not all zero
/// (rewards built from features are zero on pairs no demonstration visited).
#[derive(Debug, Clone, PartialEq)]
pub struct Reward {
    values: Vec<f64>,
    actions: usize,
    active: Vec<u32>,
}

/// Why a [`Reward`] could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum RewardError {
    /// No actions: a reward needs at least one value per state.
    #[error("a reward needs at least 1 action per state, got 0")]
    NoActions,
    /// The values do not split into whole states of `actions` values.
    #[error("{values} reward values do not split into states of {actions} actions")]
    Shape {
        /// Values given.
        values: usize,
        /// Actions per state.
        actions: usize,
    },
    /// More states than `u32` indices (the active states are `u32`).
    #[error(
        "{states} states is more than {} (states are indexed by u32)",
        u32::MAX
    )]
    TooManyStates {
        /// States the values make.
        states: usize,
    },
}

impl Reward {
    /// The reward `values` (one per pair, `actions` per state).
    ///
    /// # Errors
    /// [`RewardError`] when `actions` is 0 or `values` is not a whole number of states.
    pub fn new(values: Vec<f64>, actions: usize) -> Result<Reward, RewardError> {
        if actions == 0 {
            return Err(RewardError::NoActions);
        }
        if !values.len().is_multiple_of(actions) {
            return Err(RewardError::Shape {
                values: values.len(),
                actions,
            });
        }
        let states = values.len() / actions;
        if u32::try_from(states).is_err() {
            return Err(RewardError::TooManyStates { states });
        }
        let active = values
            .chunks_exact(actions)
            .enumerate()
            .filter(|(_, row)| row.iter().any(|&x| x != 0.0))
            .map(|(s, _)| s as u32)
            .collect();
        Ok(Reward {
            values,
            actions,
            active,
        })
    }

    /// The values, the actions per state and the active states, for a prepared form of
    /// the reward (the soft backup's) that keeps what this one checked and found.
    pub(crate) fn into_parts(self) -> (Vec<f64>, usize, Vec<u32>) {
        (self.values, self.actions, self.active)
    }

    /// Actions per state, as the reward was built.
    pub fn actions(&self) -> usize {
        self.actions
    }

    /// One value per pair.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The states with a non-zero reward for some action, ascending.
    pub fn active_states(&self) -> &[u32] {
        &self.active
    }

    /// The largest reward magnitude.
    pub fn max_abs(&self) -> f64 {
        self.values.iter().fold(0.0f64, |m, x| m.max(x.abs()))
    }
}

/// One road lane's traffic parameters `(p, v)` as the contractions use them.
#[derive(Debug, Clone, Copy)]
struct LaneKernel {
    arrival: f64,
    closing: f64,
}

/// Ten rows of `S` values: row `d` holds the values whose distance on the contracted
/// axis is `d`.
fn rows<const S: usize>(block: &[f64]) -> [&[f64; S]; GRIDS] {
    std::array::from_fn(|d| {
        block[d * S..(d + 1) * S]
            .try_into()
            .expect("a block holds GRIDS rows of S")
    })
}

impl LaneKernel {
    /// Backwards along an axis of stride `S`: `out[d] = E[in(d') | d]`, with
    /// `d = 0, 9 -> 8 (p) | 9 (1 - p)` and `1 <= d <= 8 -> d - 1 (v) | d (1 - v)`
    /// (the dynamics of [`TrafficModel::lane_successors`]; a test checks the two agree).
    fn expect<const S: usize>(self, input: &[f64], out: &mut [f64], scale: f64) {
        let (p, v) = (self.arrival * scale, self.closing * scale);
        let (q, u) = ((1.0 - self.arrival) * scale, (1.0 - self.closing) * scale);
        for (ib, ob) in input
            .chunks_exact(GRIDS * S)
            .zip(out.chunks_exact_mut(GRIDS * S))
        {
            let r = rows::<S>(ib);
            for (d, o) in ob.chunks_exact_mut(S).enumerate() {
                let (a, wa, b, wb) = match d {
                    0 | 9 => (r[8], p, r[9], q),
                    _ => (r[d - 1], v, r[d], u),
                };
                for ((y, &x0), &x1) in o.iter_mut().zip(a).zip(b) {
                    *y = wa * x0 + wb * x1;
                }
            }
        }
    }

    /// [`LaneKernel::expect`] along the contiguous axis (stride 1), written out so that
    /// each line of ten is a handful of vector operations.
    fn expect_contiguous(self, input: &[f64], out: &mut [f64]) {
        let (p, v) = (self.arrival, self.closing);
        for (ib, ob) in input.chunks_exact(GRIDS).zip(out.chunks_exact_mut(GRIDS)) {
            let x: &[f64; GRIDS] = ib.try_into().expect("a line of ten");
            let y: &mut [f64; GRIDS] = ob.try_into().expect("a line of ten");
            let ends = p * x[8] + (1.0 - p) * x[9];
            y[0] = ends;
            for d in 1..9 {
                y[d] = v * x[d - 1] + (1.0 - v) * x[d];
            }
            y[9] = ends;
        }
    }

    /// Forwards along an axis of stride `S`, the transpose of [`LaneKernel::expect`]:
    /// `out[d'] = sum_d P(d' | d) in[d]`.
    fn push<const S: usize>(self, input: &[f64], out: &mut [f64]) {
        let (p, v) = (self.arrival, self.closing);
        for (ib, ob) in input
            .chunks_exact(GRIDS * S)
            .zip(out.chunks_exact_mut(GRIDS * S))
        {
            let r = rows::<S>(ib);
            for (d, o) in ob.chunks_exact_mut(S).enumerate() {
                match d {
                    0 => o.iter_mut().zip(r[1]).for_each(|(y, &x)| *y = v * x),
                    1..=7 => {
                        for ((y, &x0), &x1) in o.iter_mut().zip(r[d]).zip(r[d + 1]) {
                            *y = (1.0 - v) * x0 + v * x1;
                        }
                    }
                    8 => {
                        for (((y, &x8), &x0), &x9) in o.iter_mut().zip(r[8]).zip(r[0]).zip(r[9]) {
                            *y = (1.0 - v) * x8 + p * (x0 + x9);
                        }
                    }
                    _ => {
                        for ((y, &x0), &x9) in o.iter_mut().zip(r[0]).zip(r[9]) {
                            *y = (1.0 - p) * (x0 + x9);
                        }
                    }
                }
            }
        }
    }
}

/// The highway MDP of `hwirl-core`, solved through its factored traffic model, with the
/// start vector of a [`StartModel`].
#[derive(Debug, Clone)]
pub struct HighwayMdp {
    traffic: TrafficModel,
    start_model: StartModel,
    kernels: PerRoadLane<LaneKernel>,
    start: Vec<f64>,
}

impl HighwayMdp {
    /// The highway with traffic model `traffic` and the default start
    /// ([`StartModel::DEFAULT`]).
    pub fn new(traffic: TrafficModel) -> HighwayMdp {
        HighwayMdp::with_start(traffic, StartModel::DEFAULT)
    }

    /// The highway with traffic model `traffic`, starting as `start` says.
    pub fn with_start(traffic: TrafficModel, start: StartModel) -> HighwayMdp {
        HighwayMdp {
            traffic,
            start_model: start,
            kernels: RoadLane::ALL.map(|k| {
                let t = traffic.lane(k);
                LaneKernel {
                    arrival: t.arrival,
                    closing: t.closing,
                }
            }),
            start: State::all()
                .map(|s| start.probability(&traffic, s))
                .collect(),
        }
    }

    /// The traffic model.
    pub fn traffic(&self) -> &TrafficModel {
        &self.traffic
    }

    /// The start distribution ([`Mdp::start`] is its vector).
    pub fn start_model(&self) -> &StartModel {
        &self.start_model
    }

    /// `gw[a][d] = gamma W(a, d)`, `W(a, d) = E[v(a, d') | d]`: the expected discounted
    /// next value of steering to lane `a` in traffic `d`.
    pub(crate) fn discounted_next(&self, v: &[f64], gamma: f64) -> [[f64; BLOCK]; LANES] {
        let mut gw = [[0.0; BLOCK]; LANES];
        let mut scratch = [0.0; BLOCK];
        for (v_lane, g) in v.chunks_exact(BLOCK).zip(gw.iter_mut()) {
            self.expected_block(v_lane, g, &mut scratch, gamma);
        }
        gw
    }

    /// `scale * W(d)`, `W(d) = E[v(d') | d]`, for one 1000-block of values `v` (one ego
    /// lane).
    fn expected_block(&self, v: &[f64], w: &mut [f64], scratch: &mut [f64], scale: f64) {
        // Block index d1 * D1_STRIDE + d2 * D2_STRIDE + d3: lane 3 is contiguous, lanes 2
        // and 1 have the strides D2_STRIDE and D1_STRIDE; the scale rides on the last pass.
        self.kernels[2].expect_contiguous(v, w);
        self.kernels[1].expect::<D2_STRIDE>(w, scratch, 1.0);
        self.kernels[0].expect::<D1_STRIDE>(scratch, w, scale);
    }
}

impl Default for HighwayMdp {
    fn default() -> Self {
        HighwayMdp::new(TrafficModel::DEFAULT)
    }
}

/// One state's backup `max_a r(s, a) + gamma W(a, d)` from its rewards `rs` and the
/// discounted next values `gw` of every lane at its traffic `d`: the per-state rule of both
/// paths of the factored backup.
#[inline(always)]
fn best_q(rs: &[f64], gw: &[[f64; BLOCK]; LANES], d: usize) -> f64 {
    let mut best = f64::NEG_INFINITY;
    for (&ra, g) in rs.iter().zip(gw) {
        let q = ra + g[d];
        best = if q > best { q } else { best };
    }
    best
}

impl Mdp for HighwayMdp {
    fn num_states(&self) -> usize {
        STATES
    }

    fn num_actions(&self) -> usize {
        ACTIONS
    }

    fn start(&self) -> &[f64] {
        &self.start
    }

    fn q_values(&self, v: &[f64], r: &[f64], gamma: f64, q: &mut [f64]) {
        let gw = self.discounted_next(v, gamma);
        // q(s, a) = r(s, a) + gamma W(a, d(s)): the current lane only enters through r.
        for (q_lane, r_lane) in q
            .chunks_exact_mut(BLOCK * ACTIONS)
            .zip(r.chunks_exact(BLOCK * ACTIONS))
        {
            for (d, (qs, rs)) in q_lane
                .chunks_exact_mut(ACTIONS)
                .zip(r_lane.chunks_exact(ACTIONS))
                .enumerate()
            {
                for ((qa, &ra), g) in qs.iter_mut().zip(rs).zip(&gw) {
                    *qa = ra + g[d];
                }
            }
        }
    }

    fn backup_max(&self, v: &[f64], r: &Reward, gamma: f64, v_out: &mut [f64]) {
        let gw = self.discounted_next(v, gamma);
        let values = r.values();
        if r.active_states().len() == STATES {
            // Every state has a reward: the loop below for each state in turn, lane block by
            // lane block, without the plain maximum it would overwrite everywhere.
            for (out, r_lane) in v_out
                .chunks_exact_mut(BLOCK)
                .zip(values.chunks_exact(BLOCK * ACTIONS))
            {
                for (d, (o, rs)) in out.iter_mut().zip(r_lane.chunks_exact(ACTIONS)).enumerate() {
                    *o = best_q(rs, &gw, d);
                }
            }
            return;
        }
        // Where r(s, .) = 0 the backup depends on the traffic d alone: max_a gamma W(a, d),
        // an element-wise maximum of the five lanes' blocks.
        let mut plain = gw[0];
        for g in &gw[1..] {
            for (m, &x) in plain.iter_mut().zip(g) {
                *m = if x > *m { x } else { *m };
            }
        }
        for lane in v_out.chunks_exact_mut(BLOCK) {
            lane.copy_from_slice(&plain);
        }
        for &s in r.active_states() {
            let s = s as usize;
            let d = s % BLOCK;
            v_out[s] = best_q(&values[s * ACTIONS..(s + 1) * ACTIONS], &gw, d);
        }
    }

    /// `out[s] = 0 + gamma W(policy[s], d(s))`: the factored contraction once, then one
    /// lookup per state, no allocation (the default would fill two vectors of one entry
    /// per pair); bit for bit the default's `q_values(y, 0, gamma)` at each state's action.
    fn expect_policy(&self, y: &[f64], policy: &[u8], gamma: f64, out: &mut [f64]) {
        assert_eq!(y.len(), STATES, "one value per state");
        assert_eq!(policy.len(), STATES, "one action per state");
        assert_eq!(out.len(), STATES, "one output per state");
        let gw = self.discounted_next(y, gamma);
        for (o_lane, pi_lane) in out.chunks_exact_mut(BLOCK).zip(policy.chunks_exact(BLOCK)) {
            for (d, (o, &a)) in o_lane.iter_mut().zip(pi_lane).enumerate() {
                *o = 0.0 + gw[usize::from(a)][d];
            }
        }
    }

    fn push_pairs(&self, x: &[f64], out: &mut [f64]) {
        // Mass arriving in lane a with the current traffic d, before the traffic moves.
        let mut m = [[0.0; BLOCK]; LANES];
        for x_lane in x.chunks_exact(BLOCK * ACTIONS) {
            for (d, xs) in x_lane.chunks_exact(ACTIONS).enumerate() {
                for (a, &xa) in xs.iter().enumerate() {
                    m[a][d] += xa;
                }
            }
        }
        self.push_arrivals(&m, out);
    }

    fn push_policy(&self, p: &[f64], policy: &[u8], out: &mut [f64]) {
        let mut m = [[0.0; BLOCK]; LANES];
        for (p_lane, pi_lane) in p.chunks_exact(BLOCK).zip(policy.chunks_exact(BLOCK)) {
            for (d, (&ps, &a)) in p_lane.iter().zip(pi_lane).enumerate() {
                m[usize::from(a) % LANES][d] += ps;
            }
        }
        self.push_arrivals(&m, out);
    }
}

impl HighwayMdp {
    /// Move the traffic of the mass `m[lane][d]` (arrived in `lane`, traffic `d`) one step.
    fn push_arrivals(&self, m: &[[f64; BLOCK]; LANES], out: &mut [f64]) {
        let mut scratch = [0.0; BLOCK];
        for (m_lane, dst) in m.iter().zip(out.chunks_exact_mut(BLOCK)) {
            self.kernels[0].push::<D1_STRIDE>(m_lane, dst);
            self.kernels[1].push::<D2_STRIDE>(dst, &mut scratch);
            self.kernels[2].push::<D3_STRIDE>(&scratch, dst);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hwirl_core::simulator::Rng;

    fn random_vec(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = Rng::new(seed);
        (0..n).map(|_| rng.next_f64() - 0.5).collect()
    }

    #[test]
    fn factored_and_sparse_q_values_agree() {
        let h = HighwayMdp::default();
        let s = SparseMdp::from_highway(&TrafficModel::DEFAULT);
        let v = random_vec(STATES, 1);
        let r = random_vec(STATES * ACTIONS, 2);
        let (mut qh, mut qs) = (vec![0.0; 25_000], vec![0.0; 25_000]);
        h.q_values(&v, &r, 0.9, &mut qh);
        s.q_values(&v, &r, 0.9, &mut qs);
        for (a, b) in qh.iter().zip(&qs) {
            assert!((a - b).abs() < 1e-13, "{a} vs {b}");
        }
    }

    #[test]
    fn factored_and_sparse_push_agree_and_conserve_mass() {
        let h = HighwayMdp::default();
        let s = SparseMdp::from_highway(&TrafficModel::DEFAULT);
        let x: Vec<f64> = random_vec(STATES * ACTIONS, 3)
            .iter()
            .map(|v| v + 0.5)
            .collect();
        let (mut ph, mut ps) = (vec![0.0; STATES], vec![0.0; STATES]);
        h.push_pairs(&x, &mut ph);
        s.push_pairs(&x, &mut ps);
        for (a, b) in ph.iter().zip(&ps) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
        let mass: f64 = x.iter().sum();
        assert!((ph.iter().sum::<f64>() - mass).abs() < 1e-9);
    }

    #[test]
    fn pushing_a_policy_equals_pushing_its_pairs() {
        let h = HighwayMdp::default();
        let s = SparseMdp::from_highway(&TrafficModel::DEFAULT);
        let p: Vec<f64> = random_vec(STATES, 6).iter().map(|v| v + 0.5).collect();
        let policy: Vec<u8> = (0..STATES)
            .map(|i| ((i * 7 + i / 13) % ACTIONS) as u8)
            .collect();
        let mut x = vec![0.0; STATES * ACTIONS];
        for (i, (&ps, &a)) in p.iter().zip(&policy).enumerate() {
            x[i * ACTIONS + usize::from(a)] = ps;
        }
        let mut want = vec![0.0; STATES];
        h.push_pairs(&x, &mut want);
        for mdp in [&h as &dyn Mdp, &s as &dyn Mdp] {
            let mut got = vec![0.0; STATES];
            mdp.push_policy(&p, &policy, &mut got);
            for (a, b) in got.iter().zip(&want) {
                assert!((a - b).abs() < 1e-12, "{a} vs {b}");
            }
        }
    }

    /// The trait's default `expect_policy` (through `q_values` with a zero reward).
    fn default_expect_policy(mdp: &dyn Mdp, y: &[f64], policy: &[u8], gamma: f64) -> Vec<f64> {
        let na = mdp.num_actions();
        let mut q = vec![0.0; mdp.num_pairs()];
        mdp.q_values(y, &vec![0.0; mdp.num_pairs()], gamma, &mut q);
        q.chunks_exact(na)
            .zip(policy)
            .map(|(row, &a)| row[usize::from(a)])
            .collect()
    }

    #[test]
    fn factored_expect_policy_is_the_default_bit_for_bit() {
        let h = HighwayMdp::default();
        let policy: Vec<u8> = (0..STATES)
            .map(|i| ((i * 7 + i / 13) % ACTIONS) as u8)
            .collect();
        // Random values, and values whose expectations are -0.0 (0 + -0.0 is 0.0).
        for y in [random_vec(STATES, 7), vec![-0.0; STATES]] {
            let mut got = vec![1.0; STATES];
            h.expect_policy(&y, &policy, 0.97, &mut got);
            let want = default_expect_policy(&h, &y, &policy, 0.97);
            let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want));
        }
    }

    #[test]
    fn factored_backup_of_a_reward_on_every_state_is_the_per_state_rule() {
        let h = HighwayMdp::default();
        let v = random_vec(STATES, 8);
        let dense = Reward::new(random_vec(STATES * ACTIONS, 9), ACTIONS).unwrap();
        assert_eq!(dense.active_states().len(), STATES);
        // The same reward with one state's row zeroed takes the sparse path; every other
        // state's value must come out with the same bits.
        let mut values = dense.values().to_vec();
        values[..ACTIONS].fill(0.0);
        let sparse = Reward::new(values, ACTIONS).unwrap();
        let (mut a, mut b) = (vec![0.0; STATES], vec![0.0; STATES]);
        h.backup_max(&v, &dense, 0.95, &mut a);
        h.backup_max(&v, &sparse, 0.95, &mut b);
        let bits = |x: &[f64]| x[1..].iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&b));
    }

    #[test]
    fn factored_backup_uses_reward_sparsity_correctly() {
        let h = HighwayMdp::default();
        let s = SparseMdp::from_highway(&TrafficModel::DEFAULT);
        let v = random_vec(STATES, 4);
        // A reward that is zero outside a few hundred states.
        let mut r = random_vec(STATES * ACTIONS, 5);
        r.iter_mut().enumerate().for_each(|(i, x)| {
            if !(i / ACTIONS).is_multiple_of(17) {
                *x = 0.0;
            }
        });
        let r = Reward::new(r, ACTIONS).unwrap();
        assert_eq!(r.active_states().len(), STATES.div_ceil(17));
        let (mut a, mut b) = (vec![0.0; STATES], vec![0.0; STATES]);
        h.backup_max(&v, &r, 0.95, &mut a);
        s.backup_max(&v, &r, 0.95, &mut b);
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-13, "{x} vs {y}");
        }
    }

    /// The straightforward sweep the fused, blocked one replaces: every q-value from its
    /// row in stored order, then a fold of each state's row from `-inf` (the default
    /// [`Mdp::backup_max`] before issue 17).
    fn reference_q(mdp: &SparseMdp, v: &[f64], r: &[f64], gamma: f64) -> Vec<f64> {
        (0..mdp.num_pairs())
            .map(|i| {
                let e = mdp.successors(i).fold(0.0, |e, (n, p)| e + p * v[n]);
                r[i] + gamma * e
            })
            .collect()
    }

    fn reference_backup(mdp: &SparseMdp, v: &[f64], r: &[f64], gamma: f64) -> Vec<f64> {
        reference_q(mdp, v, r, gamma)
            .chunks_exact(mdp.num_actions())
            .map(|row| row.iter().copied().fold(f64::NEG_INFINITY, f64::max))
            .collect()
    }

    /// A random MDP with rows of 1 to 12 successors, large enough for the parallel path.
    fn random_sparse(states: usize, actions: usize, seed: u64) -> SparseMdp {
        let mut rng = Rng::new(seed);
        let (mut row_start, mut next, mut prob) = (vec![0], Vec::new(), Vec::new());
        for _ in 0..states * actions {
            let k = 1 + rng.below(12) as usize;
            let w: Vec<f64> = (0..k).map(|_| rng.next_f64() + 0.01).collect();
            let total: f64 = w.iter().sum();
            next.extend((0..k).map(|_| rng.below(states as u32)));
            prob.extend(w.iter().map(|x| x / total));
            row_start.push(next.len());
        }
        let start = vec![1.0 / states as f64; states];
        SparseMdp::new(states, actions, row_start, next, prob, start).unwrap()
    }

    fn bits(x: &[f64]) -> Vec<u64> {
        x.iter().map(|v| v.to_bits()).collect()
    }

    #[test]
    fn sparse_sweeps_are_bit_identical_to_the_straightforward_sweep() {
        let highway = SparseMdp::from_highway(&TrafficModel::DEFAULT);
        let small = random_sparse(40, 3, 9);
        let large = random_sparse(3001, 3, 10);
        assert!(!small.parallel() && large.parallel() && highway.parallel());
        for (k, mdp) in [highway, small, large].iter().enumerate() {
            let v = random_vec(mdp.num_states(), 11 + k as u64);
            let r = Reward::new(
                random_vec(mdp.num_pairs(), 21 + k as u64),
                mdp.num_actions(),
            )
            .unwrap();
            let mut out = vec![0.0; mdp.num_states()];
            mdp.backup_max(&v, &r, 0.97, &mut out);
            assert_eq!(
                bits(&out),
                bits(&reference_backup(mdp, &v, r.values(), 0.97))
            );
            let mut q = vec![0.0; mdp.num_pairs()];
            mdp.q_values(&v, r.values(), 0.97, &mut q);
            assert_eq!(bits(&q), bits(&reference_q(mdp, &v, r.values(), 0.97)));
        }
    }

    #[test]
    fn sparse_sweeps_do_not_depend_on_the_thread_count() {
        let mdp = random_sparse(5003, 4, 12);
        let v = random_vec(mdp.num_states(), 13);
        let r = Reward::new(random_vec(mdp.num_pairs(), 14), 4).unwrap();
        let sweep = || {
            let (mut out, mut q) = (vec![0.0; mdp.num_states()], vec![0.0; mdp.num_pairs()]);
            mdp.backup_max(&v, &r, 0.999, &mut out);
            mdp.q_values(&out, r.values(), 0.999, &mut q);
            (bits(&out), bits(&q))
        };
        let default = sweep();
        // The whole value iteration on the highway's rows (blocks of rows of one length),
        // its loop on a thread of the pool.
        let highway = SparseMdp::from_highway(&TrafficModel::DEFAULT);
        let rh = Reward::new(random_vec(highway.num_pairs(), 15), ACTIONS).unwrap();
        let config = crate::solve::ViConfig {
            gamma: 0.99,
            tolerance: 1e-6,
            max_sweeps: 10_000,
        };
        let solve = || crate::solve::value_iteration(&highway, &rh, &config, None).unwrap();
        let solved = solve();
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            assert_eq!(pool.install(sweep), default, "{threads} threads");
            let other = pool.install(solve);
            assert_eq!(
                bits(&other.values),
                bits(&solved.values),
                "{threads} threads"
            );
            assert_eq!(bits(&other.q), bits(&solved.q), "{threads} threads");
            assert_eq!(other, solved, "{threads} threads");
        }
    }

    #[test]
    fn sparse_mdp_checks_its_rows() {
        let ok = SparseMdp::new(
            2,
            1,
            vec![0, 1, 2],
            vec![1, 0],
            vec![1.0, 1.0],
            vec![1.0, 0.0],
        );
        assert!(ok.is_ok());
        let bad = SparseMdp::new(
            2,
            1,
            vec![0, 1, 2],
            vec![1, 0],
            vec![0.5, 1.0],
            vec![1.0, 0.0],
        );
        assert!(matches!(
            bad,
            Err(SparseMdpError::NotDistribution { pair: 0, .. })
        ));
        let bad = SparseMdp::new(
            2,
            1,
            vec![0, 1, 2],
            vec![2, 0],
            vec![1.0, 1.0],
            vec![1.0, 0.0],
        );
        assert!(matches!(
            bad,
            Err(SparseMdpError::Successor { next: 2, .. })
        ));
        let bad = SparseMdp::new(2, 1, vec![0, 1], vec![1], vec![1.0], vec![1.0, 0.0]);
        assert!(matches!(bad, Err(SparseMdpError::Rows { .. })));
        let bad = SparseMdp::new(
            2,
            1,
            vec![0, 1, 2],
            vec![1, 0],
            vec![1.0, 1.0],
            vec![0.5, 0.0],
        );
        assert!(matches!(bad, Err(SparseMdpError::StartSum { sum: 0.5 })));
        assert_eq!(
            bad.unwrap_err().to_string(),
            "start distribution: sums to 0.5, not 1"
        );
        // Regression (issue 24 §3): a start of [1.5, -0.5] said "sums to 1, not 1".
        let bad = SparseMdp::new(
            2,
            1,
            vec![0, 1, 2],
            vec![1, 0],
            vec![1.0, 1.0],
            vec![1.5, -0.5],
        );
        assert_eq!(
            bad.unwrap_err().to_string(),
            "start distribution: entry 1 is -0.5, not a probability"
        );
        let bad = SparseMdp::new(2, 1, vec![0, 1, 2], vec![1, 0], vec![1.0, 1.0], vec![1.0]);
        assert_eq!(
            bad,
            Err(SparseMdpError::StartLength {
                entries: 1,
                states: 2
            })
        );
        assert_eq!(
            bad.unwrap_err().to_string(),
            "start distribution: 1 entries for 2 states"
        );
    }

    /// Regression: actions are stored as `u8`, but `SparseMdp::new` took any number of
    /// them (a 257th action became action 0 in every policy), and `states * actions` was
    /// unchecked.
    #[test]
    fn more_than_256_actions_and_oversized_shapes_are_refused_by_name() {
        let self_loops = |actions: usize| {
            SparseMdp::new(
                1,
                actions,
                (0..=actions).collect(),
                vec![0; actions],
                vec![1.0; actions],
                vec![1.0],
            )
        };
        assert_eq!(self_loops(MAX_ACTIONS).unwrap().num_actions(), 256);
        let e = self_loops(MAX_ACTIONS + 1).unwrap_err();
        assert_eq!(e, SparseMdpError::TooManyActions { actions: 257 });
        assert!(e.to_string().contains("more than the limit of 256"), "{e}");
        assert_eq!(
            self_loops(0).unwrap_err(),
            SparseMdpError::Empty {
                states: 1,
                actions: 0
            }
        );
        for (states, actions) in [(usize::MAX / 2, 3), (1 << 40, 2)] {
            assert_eq!(
                SparseMdp::new(states, actions, vec![0], vec![], vec![], vec![]).unwrap_err(),
                SparseMdpError::TooManyPairs { states, actions }
            );
        }
    }

    /// Regression: `Reward::new(_, 0)` panicked (chunks of 0) and a length that is not a
    /// whole number of states was cut short silently.
    #[test]
    fn a_reward_of_no_actions_or_part_of_a_state_is_an_error_not_a_panic() {
        assert_eq!(Reward::new(vec![1.0], 0), Err(RewardError::NoActions));
        assert_eq!(Reward::new(Vec::new(), 0), Err(RewardError::NoActions));
        assert_eq!(
            Reward::new(vec![1.0; 5], 2),
            Err(RewardError::Shape {
                values: 5,
                actions: 2
            })
        );
        let r = Reward::new(vec![0.0, 0.0, 1.0, 0.0], 2).unwrap();
        assert_eq!((r.actions(), r.active_states()), (2, &[1][..]));
    }
}
