//! Generic MDPs in compressed sparse rows ([`SparseMdp`]): read from MDP folders, built
//! by generators, and the highway exported to that form; the Bellman sweep fused and
//! parallel over fixed blocks of states.

use rayon::prelude::*;

use hwirl_core::highway::{ACTIONS, STATES, State, TrafficModel};
use hwirl_core::start::StartModel;

use super::layout::{
    Deltas, Direct, Indexed, Indices, Lookup, Probabilities, Successors, TABLE_SIZE, Targets,
    expect_fixed, expect_row, with_layout, with_lookup,
};
use super::shape::{SUM_TOLERANCE, SparseMdpError, check_shape};
use super::{Mdp, Reward};

/// States per block of [`SparseMdp`]'s parallel sweeps. The blocks are fixed by this
/// constant alone (never by the number of threads), so a sweep's result does not depend
/// on how rayon schedules them.
const SWEEP_BLOCK: usize = 512;

/// Below this many stored transitions a sweep runs on the calling thread: rayon's fork
/// and join (a few microseconds) would cost more than the second core saves.
const PARALLEL_ENTRIES: usize = 1 << 15;

/// The arguments of a block of a sweep: its first state, the values, the rewards (one
/// per pair of the MDP), the discount and the block's outputs.
type Block<'a> = (usize, &'a [f64], &'a [f64], f64, &'a mut [f64]);

/// `best.max(x)` for a `best` that is not NaN (a maximum folded from `-inf`): `x` when it
/// is larger, else `best` (so a NaN `x` is skipped, and of `0.0` and `-0.0` the first
/// stays), which is what `f64::max` computes on x86-64 (`maxsd` and a NaN test of `best`).
/// Written out, the NaN test of `best`, always false here, is not made: one instruction.
#[inline(always)]
fn larger(best: f64, x: f64) -> f64 {
    if x > best { x } else { best }
}

/// The longest rows a block of uniform rows is swept for by its own code (the highway's
/// rows have 8 entries, a gridworld's 4).
const UNIFORM_ROWS: u32 = 8;

/// For each block of [`SWEEP_BLOCK`] states, the length all its rows share when they share
/// one from 1 to [`UNIFORM_ROWS`], else 0: such a block is swept without reading its row
/// offsets (the same sums).
fn uniform_rows(row_start: &[u32], actions: usize) -> Vec<u8> {
    let pairs = row_start.len() - 1;
    let block = SWEEP_BLOCK * actions;
    (0..pairs.div_ceil(block))
        .map(|b| {
            let offsets = &row_start[b * block..=((b + 1) * block).min(pairs)];
            let n = offsets[1] - offsets[0];
            let same = offsets.windows(2).all(|w| w[1] - w[0] == n);
            // At most UNIFORM_ROWS = 8, so the length fits a byte.
            if same && (1..=UNIFORM_ROWS).contains(&n) {
                n as u8
            } else {
                0
            }
        })
        .collect()
}

/// A finite MDP with transitions in compressed sparse rows: row `i` (a pair) lists its
/// successor states and probabilities.
///
/// Row offsets are `u32`, so at most `u32::MAX` transitions. A transition takes 12 bytes
/// (`u32` successor, `f64` probability), plus 4 per pair, less in the compact forms the
/// constructors choose by themselves: a successor within `i16` of its state as that
/// difference (2 bytes), and at most `TABLE_SIZE` distinct probabilities as a byte
/// indexing a table of them (1 byte); a gridworld's transitions take 3 bytes. Every sweep
/// gives the same bits in any form.
#[derive(Debug, Clone, PartialEq)]
pub struct SparseMdp {
    states: usize,
    actions: usize,
    row_start: Vec<u32>,
    next: Successors,
    prob: Probabilities,
    start: Vec<f64>,
    /// [`uniform_rows`] of `row_start`.
    block_rows: Vec<u8>,
}

impl SparseMdp {
    /// Build from CSR arrays, checking every row is a distribution over valid states.
    pub fn new(
        states: usize,
        actions: usize,
        row_start: Vec<usize>,
        next: Vec<u32>,
        prob: Vec<f64>,
        start: Vec<f64>,
    ) -> Result<SparseMdp, SparseMdpError> {
        let pairs = check_shape(states, actions)?;
        let entries = next.len();
        let rows_ok = row_start.len() == pairs + 1
            && row_start.first() == Some(&0)
            && row_start.last() == Some(&entries)
            && prob.len() == entries
            && row_start.windows(2).all(|w| w[0] <= w[1]);
        if !rows_ok {
            return Err(SparseMdpError::Rows { pairs, entries });
        }
        if u32::try_from(entries).is_err() {
            return Err(SparseMdpError::TooLarge { entries });
        }
        for pair in 0..pairs {
            let range = row_start[pair]..row_start[pair + 1];
            let mut sum = 0.0;
            for (&n, &p) in next[range.clone()].iter().zip(&prob[range]) {
                if n as usize >= states {
                    return Err(SparseMdpError::Successor {
                        pair,
                        next: n,
                        states,
                    });
                }
                if p.is_nan() || p < 0.0 {
                    return Err(SparseMdpError::NotDistribution { pair, sum: p });
                }
                sum += p;
            }
            if (sum - 1.0).abs() > SUM_TOLERANCE {
                return Err(SparseMdpError::NotDistribution { pair, sum });
            }
        }
        if start.len() != states {
            return Err(SparseMdpError::StartLength {
                entries: start.len(),
                states,
            });
        }
        if let Some(state) = start.iter().position(|&p| p.is_nan() || p < 0.0) {
            return Err(SparseMdpError::StartEntry {
                state,
                p: start[state],
            });
        }
        let total: f64 = start.iter().sum();
        if (total - 1.0).abs() > SUM_TOLERANCE {
            return Err(SparseMdpError::StartSum { sum: total });
        }
        // Every offset is at most `entries`, checked above to fit.
        let row_start: Vec<u32> = row_start.iter().map(|&x| x as u32).collect();
        Ok(SparseMdp {
            states,
            actions,
            next: Successors::new(next, &row_start, actions),
            block_rows: uniform_rows(&row_start, actions),
            row_start,
            prob: Probabilities::new(prob),
            start,
        })
    }

    /// The highway MDP as explicit sparse transitions (for checking the factored solver
    /// and for export), with the default start ([`StartModel::DEFAULT`]).
    pub fn from_highway(traffic: &TrafficModel) -> SparseMdp {
        SparseMdp::from_highway_with_start(traffic, &StartModel::DEFAULT)
    }

    /// The highway MDP as explicit sparse transitions, starting as `start` says (the start
    /// vector of [`crate::HighwayMdp::with_start`]).
    pub fn from_highway_with_start(traffic: &TrafficModel, start: &StartModel) -> SparseMdp {
        let mut row_start = Vec::with_capacity(STATES * ACTIONS + 1);
        let mut next = Vec::new();
        let mut prob = Vec::new();
        row_start.push(0);
        for s in State::all() {
            for a in hwirl_core::highway::Action::ALL {
                for (n, p) in traffic.transitions(s, a) {
                    next.push(u32::from(n.index()));
                    prob.push(p);
                }
                row_start.push(next.len() as u32);
            }
        }
        SparseMdp {
            states: STATES,
            actions: ACTIONS,
            next: Successors::new(next, &row_start, ACTIONS),
            block_rows: uniform_rows(&row_start, ACTIONS),
            row_start,
            prob: Probabilities::new(prob),
            start: State::all()
                .map(|s| start.probability(traffic, s))
                .collect(),
        }
    }

    /// The successors of pair `i` with their probabilities.
    pub fn successors(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let s = i / self.actions;
        self.row(i)
            .map(move |k| (self.next.get(k, s), self.prob.get(k)))
    }

    /// Number of stored transition entries.
    pub fn num_entries(&self) -> usize {
        self.next.len()
    }

    /// The same MDP stored in the plain layout, `u32` successors and `f64` probabilities,
    /// even where differences and a table would do: kept to measure what the compact
    /// layout saves (`cargo bench -p hwirl --bench sweep -- sweep_scale`). Sweeps give
    /// the same bits in either.
    pub fn with_plain_layout(self) -> SparseMdp {
        let prob = (0..self.num_entries()).map(|k| self.prob.get(k)).collect();
        let next = (0..self.num_pairs())
            .flat_map(|i| self.row(i).map(move |k| (k, i / self.actions)))
            .map(|(k, s)| self.next.get(k, s) as u32)
            .collect();
        SparseMdp {
            prob: Probabilities::Values(prob),
            next: Successors::Index(next),
            ..self
        }
    }

    /// Bytes the transitions take: row offsets, successors and probabilities (or their
    /// byte indices and the table).
    pub fn transition_bytes(&self) -> usize {
        let table = match self.prob {
            Probabilities::Values(_) => 0,
            Probabilities::Table { .. } => TABLE_SIZE * 8,
        };
        let per_entry = self.next.bytes_per_entry() + self.prob.bytes_per_entry();
        self.row_start.len() * 4 + self.next.len() * per_entry + table
    }

    /// The entries of pair `i`.
    fn row(&self, i: usize) -> std::ops::Range<usize> {
        self.row_start[i] as usize..self.row_start[i + 1] as usize
    }

    /// Whether a sweep is worth spreading over rayon's threads.
    pub(crate) fn parallel(&self) -> bool {
        self.next.len() >= PARALLEL_ENTRIES
    }

    /// [`Mdp::backup_max`] for the block of states `first..first + out.len()` (`first` a
    /// multiple of [`SWEEP_BLOCK`], at most that many states): for each state, each action's
    /// row summed in stored order, `r + gamma * e`, and the maximum folded from `-inf` in
    /// action order, exactly as `q_values` and a fold over its rows would.
    fn backup_block<T: Targets, L: Lookup>(
        &self,
        layout: (T, L),
        first: usize,
        v: &[f64],
        r: &[f64],
        gamma: f64,
        out: &mut [f64],
    ) {
        let args = (first, v, r, gamma, out);
        match self.block_rows[first / SWEEP_BLOCK] {
            1 => self.backup_uniform::<1, T, L>(layout, args),
            2 => self.backup_uniform::<2, T, L>(layout, args),
            3 => self.backup_uniform::<3, T, L>(layout, args),
            4 => self.backup_uniform::<4, T, L>(layout, args),
            5 => self.backup_uniform::<5, T, L>(layout, args),
            6 => self.backup_uniform::<6, T, L>(layout, args),
            7 => self.backup_uniform::<7, T, L>(layout, args),
            8 => self.backup_uniform::<8, T, L>(layout, args),
            _ => self.backup_rows(layout, args),
        }
    }

    /// [`SparseMdp::backup_block`] for a block whose rows all have `N` entries: the rows
    /// are consecutive runs of `N` from the block's first entry, so no offset is read; the
    /// same sums in the same order.
    fn backup_uniform<const N: usize, T: Targets, L: Lookup>(
        &self,
        (targets, probs): (T, L),
        (first, v, r, gamma, out): Block<'_>,
    ) {
        let na = self.actions;
        let p0 = first * na;
        let pairs = out.len() * na;
        let e0 = self.row_start[p0] as usize;
        let entries = e0..e0 + pairs * N;
        let (next, _) = targets.elems()[entries.clone()].as_chunks::<N>();
        let (prob, _) = probs.elems()[entries].as_chunks::<N>();
        let r = &r[p0..p0 + pairs];
        for (s, (((o, ns), ps), rs)) in (first..).zip(
            out.iter_mut()
                .zip(next.chunks_exact(na))
                .zip(prob.chunks_exact(na))
                .zip(r.chunks_exact(na)),
        ) {
            let mut best = f64::NEG_INFINITY;
            for ((n, p), &ra) in ns.iter().zip(ps).zip(rs) {
                let e = expect_fixed(targets, probs, n, p, s, v);
                best = larger(best, ra + gamma * e);
            }
            *o = best;
        }
    }

    /// [`SparseMdp::backup_block`] for rows of any lengths, read from the row offsets.
    fn backup_rows<T: Targets, L: Lookup>(
        &self,
        (targets, probs): (T, L),
        (first, v, r, gamma, out): Block<'_>,
    ) {
        let na = self.actions;
        let p0 = first * na;
        let pairs = out.len() * na;
        let offsets = &self.row_start[p0 + 1..=p0 + pairs];
        let r = &r[p0..p0 + pairs];
        let mut lo = self.row_start[p0] as usize;
        for (s, ((o, his), rs)) in (first..).zip(
            out.iter_mut()
                .zip(offsets.chunks_exact(na))
                .zip(r.chunks_exact(na)),
        ) {
            let mut best = f64::NEG_INFINITY;
            for (&hi, &ra) in his.iter().zip(rs) {
                let hi = hi as usize;
                let e = expect_row(targets, probs, lo..hi, s, v);
                lo = hi;
                best = larger(best, ra + gamma * e);
            }
            *o = best;
        }
    }

    /// [`Mdp::q_values`] for the pairs `first..first + q.len()`, rows summed in stored order.
    fn q_block<T: Targets, L: Lookup>(
        &self,
        (targets, probs): (T, L),
        first: usize,
        v: &[f64],
        r: &[f64],
        gamma: f64,
        q: &mut [f64],
    ) {
        let offsets = &self.row_start[first + 1..=first + q.len()];
        let mut lo = self.row_start[first] as usize;
        for (i, ((qi, &ri), &hi)) in (first..).zip(q.iter_mut().zip(&r[first..]).zip(offsets)) {
            let hi = hi as usize;
            let e = expect_row(targets, probs, lo..hi, i / self.actions, v);
            lo = hi;
            *qi = ri + gamma * e;
        }
    }

    /// [`Mdp::expect_policy`] for the states `first..first + out.len()`: only each state's
    /// chosen row is read.
    fn policy_block<T: Targets, L: Lookup>(
        &self,
        (targets, probs): (T, L),
        first: usize,
        y: &[f64],
        policy: &[u8],
        gamma: f64,
        out: &mut [f64],
    ) {
        for (s, (o, &a)) in (first..).zip(out.iter_mut().zip(&policy[first..])) {
            let range = self.row(s * self.actions + usize::from(a));
            let e = expect_row(targets, probs, range, s, y);
            *o = 0.0 + gamma * e;
        }
    }

    fn check_lengths(&self, v: &[f64], r: &[f64], out: usize, per: usize) {
        assert_eq!(v.len(), self.states, "one value per state");
        assert_eq!(r.len(), self.states * self.actions, "one reward per pair");
        assert_eq!(
            out * per,
            self.states * self.actions,
            "one output per state or pair"
        );
    }
}

impl Mdp for SparseMdp {
    fn num_states(&self) -> usize {
        self.states
    }

    fn num_actions(&self) -> usize {
        self.actions
    }

    fn start(&self) -> &[f64] {
        &self.start
    }

    fn q_values(&self, v: &[f64], r: &[f64], gamma: f64, q: &mut [f64]) {
        self.check_lengths(v, r, q.len(), 1);
        with_layout!(self, targets, probs => {
            let layout = (targets, probs);
            if !self.parallel() {
                return self.q_block(layout, 0, v, r, gamma, q);
            }
            let block = SWEEP_BLOCK * self.actions;
            q.par_chunks_mut(block)
                .enumerate()
                .for_each(|(b, q)| self.q_block(layout, b * block, v, r, gamma, q));
        })
    }

    fn backup_max(&self, v: &[f64], r: &Reward, gamma: f64, v_out: &mut [f64]) {
        let r = r.values();
        self.check_lengths(v, r, v_out.len(), self.actions);
        with_layout!(self, targets, probs => {
            let layout = (targets, probs);
            let block = |(b, out): (usize, &mut [f64])| {
                self.backup_block(layout, b * SWEEP_BLOCK, v, r, gamma, out)
            };
            if !self.parallel() {
                return v_out.chunks_mut(SWEEP_BLOCK).enumerate().for_each(block);
            }
            v_out.par_chunks_mut(SWEEP_BLOCK).enumerate().for_each(block);
        })
    }

    fn sparse(&self) -> Option<&SparseMdp> {
        Some(self)
    }

    fn expect_policy(&self, y: &[f64], policy: &[u8], gamma: f64, out: &mut [f64]) {
        assert_eq!(y.len(), self.states, "one value per state");
        assert_eq!(policy.len(), self.states, "one action per state");
        assert_eq!(out.len(), self.states, "one output per state");
        with_layout!(self, targets, probs => {
            let layout = (targets, probs);
            // A policy reads one row in `actions`: parallel from that many more entries.
            if self.next.len() < PARALLEL_ENTRIES * self.actions {
                return self.policy_block(layout, 0, y, policy, gamma, out);
            }
            out.par_chunks_mut(SWEEP_BLOCK).enumerate().for_each(|(b, out)| {
                self.policy_block(layout, b * SWEEP_BLOCK, y, policy, gamma, out)
            });
        })
    }

    fn push_policy(&self, p: &[f64], policy: &[u8], out: &mut [f64]) {
        out.fill(0.0);
        for (s, (&ps, &a)) in p.iter().zip(policy).enumerate() {
            if ps == 0.0 {
                continue;
            }
            for k in self.row(s * self.actions + usize::from(a)) {
                out[self.next.get(k, s)] += ps * self.prob.get(k);
            }
        }
    }

    fn push_pairs(&self, x: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        for (i, &xi) in x.iter().enumerate() {
            if xi == 0.0 {
                continue;
            }
            let s = i / self.actions;
            for k in self.row(i) {
                out[self.next.get(k, s)] += xi * self.prob.get(k);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::ground_truth::slippery_gridworld;

    fn bits(x: &[f64]) -> Vec<u64> {
        x.iter().map(|v| v.to_bits()).collect()
    }

    fn wave(n: usize, phase: f64) -> Vec<f64> {
        (0..n).map(|i| (i as f64 * 0.37 + phase).sin()).collect()
    }

    fn as_values(mdp: &SparseMdp) -> SparseMdp {
        let plain = mdp.clone().with_plain_layout();
        assert!(matches!(plain.prob, Probabilities::Values(_)));
        assert!(matches!(plain.next, Successors::Index(_)));
        plain
    }

    /// `mdp` in all four layouts: successors as indices or differences, probabilities as
    /// `f64`s or a table.
    fn layouts(mdp: &SparseMdp) -> Vec<SparseMdp> {
        let plain = as_values(mdp);
        let Successors::Index(index) = plain.next.clone() else {
            unreachable!()
        };
        let Probabilities::Values(values) = plain.prob.clone() else {
            unreachable!()
        };
        let deltas = Successors::new(index.clone(), &plain.row_start, plain.actions);
        let table = Probabilities::new(values.clone());
        assert!(matches!(deltas, Successors::Delta(_)));
        assert!(matches!(table, Probabilities::Table { .. }));
        [
            (Successors::Index(index.clone()), table.clone()),
            (deltas.clone(), Probabilities::Values(values)),
            (deltas, table),
        ]
        .into_iter()
        .map(|(next, prob)| SparseMdp {
            next,
            prob,
            ..plain.clone()
        })
        .chain([plain.clone()])
        .collect()
    }

    #[test]
    fn few_distinct_probabilities_are_stored_as_a_table_of_the_exact_values() {
        let probs = vec![0.7, 0.1, 0.1, 0.1, 1.0, 0.0, -0.0, 0.25, 0.75];
        let table = Probabilities::new(probs.clone());
        assert!(matches!(table, Probabilities::Table { .. }));
        let back: Vec<f64> = (0..probs.len()).map(|k| table.get(k)).collect();
        assert_eq!(bits(&back), bits(&probs));
        let many: Vec<f64> = (0..=TABLE_SIZE).map(|i| i as f64 / 1e3).collect();
        assert!(matches!(
            Probabilities::new(many.clone()),
            Probabilities::Values(p) if p == many
        ));
        let grid = slippery_gridworld(64, 0.3, 1).unwrap().mdp;
        assert!(matches!(grid.prob, Probabilities::Table { .. }));
        assert!(matches!(grid.next, Successors::Delta(_)));
        assert!(grid.transition_bytes() < as_values(&grid).transition_bytes() / 2);
        // A successor 40,000 states away does not fit a difference: indices are kept.
        let far = SparseMdp::new(
            40_001,
            1,
            (0..=40_001).collect(),
            (0..40_001)
                .map(|s| if s == 0 { 40_000 } else { s })
                .collect(),
            vec![1.0; 40_001],
            vec![1.0 / 40_001.0; 40_001],
        )
        .unwrap();
        assert!(matches!(far.next, Successors::Index(_)));
        assert_eq!(far.successors(0).collect::<Vec<_>>(), [(40_000, 1.0)]);
    }

    /// `mdp` with every block swept through its row offsets, as blocks of rows of
    /// different lengths are.
    fn by_offsets(mdp: &SparseMdp) -> SparseMdp {
        SparseMdp {
            block_rows: vec![0; mdp.block_rows.len()],
            ..mdp.clone()
        }
    }

    #[test]
    fn blocks_of_rows_of_one_length_are_found() {
        let highway = SparseMdp::from_highway(&TrafficModel::DEFAULT);
        assert_eq!(highway.block_rows, vec![8; STATES.div_ceil(SWEEP_BLOCK)]);
        // The 128 x 128 gridworld: rows of 4 but for the corners' (3), in the first and
        // the last block.
        let grid = slippery_gridworld(128, 0.3, 2).unwrap().mdp;
        let mut rows = vec![4; 128 * 128 / SWEEP_BLOCK];
        (rows[0], rows[31]) = (0, 0);
        assert_eq!(grid.block_rows, rows);
        let long = SparseMdp::new(
            2,
            1,
            vec![0, 9, 18],
            vec![0; 18],
            vec![1.0 / 9.0; 18],
            vec![0.5; 2],
        );
        assert_eq!(long.unwrap().block_rows, [0]);
    }

    #[test]
    fn every_layout_sweeps_to_the_same_bits() {
        // 128 x 128: parallel sweeps; the highway: its own few probabilities. Each layout
        // with its blocks of rows of one length swept as such and through the offsets.
        for mdp in [
            slippery_gridworld(128, 0.3, 2).unwrap().mdp,
            SparseMdp::from_highway(&TrafficModel::DEFAULT),
        ] {
            let (ns, np) = (mdp.num_states(), mdp.num_pairs());
            let v = wave(ns, 0.5);
            let r = Reward::new(wave(np, 1.5), mdp.num_actions()).unwrap();
            let policy: Vec<u8> = (0..ns).map(|s| (s % mdp.num_actions()) as u8).collect();
            let sweep = |m: &SparseMdp| {
                let (mut out, mut q, mut e) = (vec![0.0; ns], vec![0.0; np], vec![0.0; ns]);
                m.backup_max(&v, &r, 0.99, &mut out);
                m.q_values(&v, r.values(), 0.99, &mut q);
                m.expect_policy(&v, &policy, 0.99, &mut e);
                let (mut pushed, mut pairs) = (vec![0.0; ns], vec![0.0; ns]);
                m.push_policy(&v, &policy, &mut pushed);
                m.push_pairs(r.values(), &mut pairs);
                [out, q, e, pushed, pairs].map(|x| bits(&x))
            };
            let expected = sweep(&by_offsets(&as_values(&mdp)));
            for other in layouts(&mdp) {
                assert_eq!(sweep(&other), expected);
                assert_eq!(sweep(&by_offsets(&other)), expected);
            }
        }
    }

    #[test]
    fn the_policy_expectation_is_the_zero_reward_q_value_of_each_action_taken() {
        let small = slippery_gridworld(40, 0.2, 4).unwrap().mdp;
        for mdp in [slippery_gridworld(200, 0.3, 3).unwrap().mdp]
            .into_iter()
            .chain(layouts(&small))
        {
            let (ns, na) = (mdp.num_states(), mdp.num_actions());
            let y = wave(ns, 2.5);
            let policy: Vec<u8> = (0..ns).map(|s| ((s * 7) % na) as u8).collect();
            let mut q = vec![0.0; mdp.num_pairs()];
            mdp.q_values(&y, &vec![0.0; mdp.num_pairs()], 0.95, &mut q);
            let picked: Vec<f64> = (0..ns)
                .map(|s| q[s * na + usize::from(policy[s])])
                .collect();
            let run = || {
                let mut e = vec![0.0; ns];
                mdp.expect_policy(&y, &policy, 0.95, &mut e);
                bits(&e)
            };
            assert_eq!(run(), bits(&picked));
            let one = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap();
            assert_eq!(one.install(run), run(), "any thread count");
        }
    }
}
