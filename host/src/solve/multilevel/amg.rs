//! An aggregation multigrid preconditioner for `(I - gamma P_pi)`.
//!
//! Unsmoothed aggregation AMG (Notay, 2010, *ETNA* 37; for Markov chains, Horton and
//! Leutenegger's multilevel aggregation, 1994): each level's operator is the Galerkin
//! product `R A Pr` with `Pr` the piecewise-constant prolongation of an [`Aggregation`]
//! and `R` its averaging restriction. For `A = I - gamma P` with `P` row-stochastic that
//! product is `I - gamma P_c` with `P_c(X, X') = mean over s in X of P(X' | s)`, again
//! row-stochastic: every level is the same kind of system, and its smallest eigenvalues,
//! `1 - gamma` on the indicator of each closed class of the chain (the modes a Krylov
//! method finds last), are nearly constant over aggregates and are taken care of by the
//! coarse levels.
//!
//! One application is a V-cycle: a forward Gauss-Seidel sweep, the residual restricted to
//! the next level, recursively down to the coarsest, which is solved exactly (an LU
//! factorization of a matrix of at most [`COARSEST_MAX`] states, by nalgebra), then the
//! correction prolonged and a backward Gauss-Seidel sweep. The cycle is a fixed linear
//! operator, as BiCGSTAB's preconditioner must be, and sequential, so its result does not
//! depend on the thread count.

use nalgebra::{DMatrix, DVector, Dyn, LU};
use rayon::prelude::*;

use super::aggregate::Aggregation;
use crate::mdp::{Mdp, SparseMdp};

/// The most states the coarsest level may have: its dense LU costs `n^3 / 3` flops
/// (6 Mflop at 256) each time the policy changes.
pub(crate) const COARSEST_MAX: usize = 256;

/// Gauss-Seidel sweeps before and after each coarse correction. At 512 x 512, gamma
/// 0.999: one takes 4.4 s, two 3.1 s, three 2.8 s, four 3.1 s (fewer Krylov iterations,
/// each dearer).
const SMOOTHING: usize = 3;

/// States per block of the parallel kernels (fixed, so results do not depend on threads).
const BLOCK_ROWS: usize = 16_384;

/// Sums of sparse rows by column, in first-seen column order, with a dense slot per column.
#[derive(Debug, Clone)]
pub(crate) struct RowSum {
    slot: Vec<u32>,
    cols: Vec<u32>,
    vals: Vec<f64>,
}

impl RowSum {
    const FREE: u32 = u32::MAX;

    /// An empty sum over `columns` columns.
    pub fn new(columns: usize) -> RowSum {
        RowSum {
            slot: vec![Self::FREE; columns],
            cols: Vec::new(),
            vals: Vec::new(),
        }
    }

    /// Add `p` to column `col`.
    pub fn add(&mut self, col: u32, p: f64) {
        let slot = &mut self.slot[col as usize];
        if *slot == Self::FREE {
            *slot = self.cols.len() as u32;
            self.cols.push(col);
            self.vals.push(p);
        } else {
            self.vals[*slot as usize] += p;
        }
    }

    /// The summed entries `(column, sum)` in first-seen order; empties the sum.
    pub fn drain(&mut self) -> impl Iterator<Item = (u32, f64)> + '_ {
        for &c in &self.cols {
            self.slot[c as usize] = Self::FREE;
        }
        self.cols.drain(..).zip(self.vals.drain(..))
    }
}

/// A row-stochastic `P` split into its diagonal and its off-diagonal rows, each row's
/// columns ascending and split at the diagonal (the Gauss-Seidel sweeps add the entries a
/// row depends on within its sweep last, so the other products overlap with the wait).
#[derive(Debug, Clone, Default)]
pub(crate) struct Operator {
    start: Vec<u32>,
    /// Where row `s`'s columns above `s` begin.
    split: Vec<u32>,
    col: Vec<u32>,
    val: Vec<f64>,
    /// `gamma P(t | s) / (1 - gamma P(s | s))`, set by [`Operator::set_gamma`].
    scaled: Vec<f64>,
    /// `P(s | s)`.
    diag: Vec<f64>,
    /// `1 / (1 - gamma P(s | s))`, set by [`Operator::set_gamma`].
    inverse: Vec<f64>,
    /// The open row's off-diagonal entries.
    row: Vec<(u32, f64)>,
}

impl Operator {
    fn clear(&mut self) {
        self.start.clear();
        self.start.push(0);
        self.split.clear();
        self.col.clear();
        self.val.clear();
        self.diag.clear();
        self.row.clear();
    }

    fn push(&mut self, s: usize, col: u32, p: f64) {
        if col as usize == s {
            *self.diag.last_mut().expect("a row is open") += p;
        } else {
            self.row.push((col, p));
        }
    }

    /// Close row `s`: its entries sorted by column.
    fn end_row(&mut self, s: usize) {
        self.row.sort_unstable_by_key(|&(c, _)| c);
        let below = self.row.partition_point(|&(c, _)| (c as usize) < s);
        self.split.push((self.col.len() + below) as u32);
        for (c, p) in self.row.drain(..) {
            self.col.push(c);
            self.val.push(p);
        }
        self.start.push(self.col.len() as u32);
    }

    fn set_gamma(&mut self, gamma: f64) {
        self.inverse.clear();
        self.inverse
            .extend(self.diag.iter().map(|&d| 1.0 / (1.0 - gamma * d)));
        self.scaled.clear();
        for s in 0..self.len() {
            let range = self.start[s] as usize..self.start[s + 1] as usize;
            let factor = gamma * self.inverse[s];
            self.scaled
                .extend(self.val[range].iter().map(|&p| factor * p));
        }
    }

    /// Number of states.
    pub fn len(&self) -> usize {
        self.diag.len()
    }

    /// Rows `0..n`, row `s` pushed by `row(scratch, s, part)`, built in parallel blocks of
    /// [`BLOCK_ROWS`] rows (each with its own `scratch` from `init`) and joined in order,
    /// so the result does not depend on the thread count.
    fn fill<T>(
        &mut self,
        n: usize,
        init: impl Fn() -> T + Sync + Send,
        row: impl Fn(&mut T, usize, &mut Operator) + Sync + Send,
    ) {
        let parts: Vec<Operator> = (0..n.div_ceil(BLOCK_ROWS))
            .into_par_iter()
            .map_init(init, |scratch, block| {
                let mut part = Operator::default();
                part.clear();
                for s in block * BLOCK_ROWS..((block + 1) * BLOCK_ROWS).min(n) {
                    part.diag.push(0.0);
                    row(scratch, s, &mut part);
                    part.end_row(s);
                }
                part
            })
            .collect();
        self.clear();
        for part in parts {
            let base = self.col.len() as u32;
            self.start.extend(part.start[1..].iter().map(|&k| base + k));
            self.split.extend(part.split.iter().map(|&k| base + k));
            self.col.extend_from_slice(&part.col);
            self.val.extend_from_slice(&part.val);
            self.diag.extend_from_slice(&part.diag);
        }
    }

    /// `P_pi` of `mdp`: each state's row of its action.
    pub fn fill_policy(&mut self, mdp: &SparseMdp, policy: &[u8]) {
        let na = mdp.num_actions();
        self.fill(
            policy.len(),
            || (),
            |(), s, part| {
                for (t, p) in mdp.successors(s * na + usize::from(policy[s])) {
                    part.push(s, t as u32, p);
                }
            },
        );
    }

    /// The Galerkin coarse operator of `self` on `agg` (see the module docs) into `out`.
    pub fn fill_galerkin(&self, agg: &Aggregation, out: &mut Operator) {
        out.fill(
            agg.coarse(),
            || RowSum::new(agg.coarse()),
            |sum, x, part| {
                let members = agg.members(x);
                let w = 1.0 / members.len() as f64;
                for &s in members {
                    let s = s as usize;
                    sum.add(agg.of[s], self.diag[s]);
                    for k in self.start[s] as usize..self.start[s + 1] as usize {
                        sum.add(agg.of[self.col[k] as usize], self.val[k]);
                    }
                }
                for (c, p) in sum.drain() {
                    part.push(x, c, p * w);
                }
            },
        );
    }

    /// `sum_(t != s) P(t | s) y[t]`.
    #[inline]
    fn off_diagonal(&self, s: usize, y: &[f64]) -> f64 {
        let range = self.start[s] as usize..self.start[s + 1] as usize;
        self.col[range.clone()]
            .iter()
            .zip(&self.val[range])
            .map(|(&c, &p)| p * y[c as usize])
            .sum()
    }

    /// `out = (I - gamma P) y`.
    pub fn apply(&self, gamma: f64, y: &[f64], out: &mut [f64]) {
        out.par_chunks_mut(BLOCK_ROWS)
            .enumerate()
            .for_each(|(block, out)| {
                let first = block * BLOCK_ROWS;
                for (i, o) in out.iter_mut().enumerate() {
                    let s = first + i;
                    *o = (1.0 - gamma * self.diag[s]) * y[s] - gamma * self.off_diagonal(s, y);
                }
            });
    }

    /// `out = b - (I - gamma P) x`.
    fn residual(&self, gamma: f64, x: &[f64], b: &[f64], out: &mut [f64]) {
        self.apply(gamma, x, out);
        out.par_iter_mut()
            .zip(b)
            .with_min_len(BLOCK_ROWS)
            .for_each(|(o, &bs)| *o = bs - *o);
    }

    /// One Gauss-Seidel sweep on `(I - gamma P) x = b` from `old` into `new`, in ascending
    /// or descending order, by blocks of [`BLOCK_ROWS`] states in parallel: within a block
    /// each state sees the block's new values, across blocks the values before the sweep.
    /// The blocks depend only on the size, so the result does not depend on the thread
    /// count.
    fn gauss_seidel(&self, b: &[f64], old: &[f64], new: &mut [f64], descending: bool) {
        new.par_chunks_mut(BLOCK_ROWS)
            .enumerate()
            .for_each(|(block, new)| {
                let (first, len) = (block * BLOCK_ROWS, new.len());
                let end = first + len;
                for i in 0..len {
                    let i = if descending { len - 1 - i } else { i };
                    let s = first + i;
                    let (lo, mid, hi) = (
                        self.start[s] as usize,
                        self.split[s] as usize,
                        self.start[s + 1] as usize,
                    );
                    // The columns not yet swept first, then those this sweep has set
                    // (nearest last); within a block those are the new values.
                    let mut acc = b[s] * self.inverse[s];
                    if descending {
                        for k in lo..mid {
                            acc += self.scaled[k] * old[self.col[k] as usize];
                        }
                        for k in (mid..hi).rev() {
                            let c = self.col[k] as usize;
                            let y = if c < end { new[c - first] } else { old[c] };
                            acc += self.scaled[k] * y;
                        }
                    } else {
                        for k in (mid..hi).rev() {
                            acc += self.scaled[k] * old[self.col[k] as usize];
                        }
                        for k in lo..mid {
                            let c = self.col[k] as usize;
                            let y = if c >= first { new[c - first] } else { old[c] };
                            acc += self.scaled[k] * y;
                        }
                    }
                    new[i] = acc;
                }
            });
    }

    /// `I - gamma P` as a dense matrix.
    fn dense(&self, gamma: f64) -> DMatrix<f64> {
        let n = self.len();
        let mut m = DMatrix::identity(n, n);
        for s in 0..n {
            m[(s, s)] -= gamma * self.diag[s];
            for k in self.start[s] as usize..self.start[s + 1] as usize {
                m[(s, self.col[k] as usize)] -= gamma * self.val[k];
            }
        }
        m
    }
}

/// One level's vectors: right-hand side, iterate, residual.
#[derive(Debug, Clone)]
struct Buffers {
    f: Vec<f64>,
    x: Vec<f64>,
    res: Vec<f64>,
}

/// The V-cycle of one policy on a hierarchy of aggregations (see the module docs).
pub(crate) struct Amg<'h> {
    mdp: &'h SparseMdp,
    gamma: f64,
    aggregations: &'h [Aggregation],
    /// The policy's operator on each level, finest first.
    ops: Vec<Operator>,
    bufs: Vec<Buffers>,
    coarsest: Option<LU<f64, Dyn, Dyn>>,
}

impl<'h> Amg<'h> {
    /// A preconditioner for the policies of `mdp` on `aggregations` (finest first, each
    /// level's coarse states the next one's fine states, the last with at most
    /// [`COARSEST_MAX`]).
    pub fn new(mdp: &'h SparseMdp, aggregations: &'h [Aggregation], gamma: f64) -> Amg<'h> {
        let sizes: Vec<usize> = std::iter::once(mdp.num_states())
            .chain(aggregations.iter().map(Aggregation::coarse))
            .collect();
        let bufs = sizes
            .iter()
            .map(|&n| Buffers {
                f: vec![0.0; n],
                x: vec![0.0; n],
                res: vec![0.0; n],
            })
            .collect();
        Amg {
            mdp,
            gamma,
            aggregations,
            ops: vec![Operator::default(); sizes.len()],
            bufs,
            coarsest: None,
        }
    }

    /// Set up the levels of `policy`.
    pub fn set_policy(&mut self, policy: &[u8]) {
        self.ops[0].fill_policy(self.mdp, policy);
        for (k, agg) in self.aggregations.iter().enumerate() {
            let (fine, coarse) = self.ops.split_at_mut(k + 1);
            fine[k].fill_galerkin(agg, &mut coarse[0]);
        }
        for op in &mut self.ops {
            op.set_gamma(self.gamma);
        }
        let last = self.ops.last().expect("at least one level");
        self.coarsest = Some(last.dense(self.gamma).lu());
    }

    /// `out = (I - gamma P_pi) y` on the finest level.
    pub fn apply(&self, y: &[f64], out: &mut [f64]) {
        self.ops[0].apply(self.gamma, y, out);
    }

    /// `out = M^-1 y`: one V-cycle from zero.
    pub fn precondition(&mut self, y: &[f64], out: &mut [f64]) {
        let gamma = self.gamma;
        let levels = self.aggregations.len();
        let Amg {
            aggregations,
            ops,
            bufs,
            coarsest,
            ..
        } = self;
        bufs[0].f.copy_from_slice(y);
        for k in 0..levels {
            let (fine, coarse) = bufs.split_at_mut(k + 1);
            let b = &mut fine[k];
            b.x.fill(0.0);
            for _ in 0..SMOOTHING {
                ops[k].gauss_seidel(&b.f, &b.x, &mut b.res, false);
                std::mem::swap(&mut b.x, &mut b.res);
            }
            ops[k].residual(gamma, &b.x, &b.f, &mut b.res);
            aggregations[k].restrict(&b.res, &mut coarse[0].f);
        }
        let bottom = &mut bufs[levels];
        let lu = coarsest.as_ref().expect("set_policy comes first");
        let solved = lu
            .solve(&DVector::from_column_slice(&bottom.f))
            .expect("I - gamma P is strictly diagonally dominant, so not singular");
        bottom.x.copy_from_slice(solved.as_slice());
        for k in (0..levels).rev() {
            let (fine, coarse) = bufs.split_at_mut(k + 1);
            let b = &mut fine[k];
            aggregations[k].add_prolonged(&coarse[0].x, &mut b.x);
            for _ in 0..SMOOTHING {
                ops[k].gauss_seidel(&b.f, &b.x, &mut b.res, true);
                std::mem::swap(&mut b.x, &mut b.res);
            }
        }
        out.copy_from_slice(&bufs[0].x);
    }
}

#[cfg(test)]
mod tests {
    use super::super::aggregate::aggregate;
    use super::*;
    use crate::eval::ground_truth::{SlipperyReward, slippery_gridworld_with};

    fn policy(n: usize) -> Vec<u8> {
        (0..n).map(|s| ((s * 7 + s / 5) % 4) as u8).collect()
    }

    /// `R (I - gamma P_pi) Pr`, with `R` averaging and `Pr` copying, equals the coarse
    /// operator `I - gamma P_c`, and `P_c`'s rows are distributions.
    #[test]
    fn the_coarse_operator_is_the_galerkin_product() {
        let grid = slippery_gridworld_with(9, 0.3, SlipperyReward::Macrocell, 1).unwrap();
        let agg = aggregate(&grid.mdp);
        let (n, nc, gamma) = (grid.mdp.num_states(), agg.coarse(), 0.9);
        let mut fine = Operator::default();
        fine.fill_policy(&grid.mdp, &policy(n));
        let mut coarse = Operator::default();
        fine.fill_galerkin(&agg, &mut coarse);
        let a = fine.dense(gamma);
        let mut pr = DMatrix::zeros(n, nc);
        let mut r = DMatrix::zeros(nc, n);
        for (s, &x) in agg.of.iter().enumerate() {
            pr[(s, x as usize)] = 1.0;
            r[(x as usize, s)] = 1.0 / agg.members(x as usize).len() as f64;
        }
        let galerkin = &r * &a * &pr;
        let got = coarse.dense(gamma);
        assert!((galerkin - &got).abs().max() < 1e-12);
        for x in 0..nc {
            let row: f64 = (0..nc).map(|y| got[(x, y)]).sum();
            assert!((row - (1.0 - gamma)).abs() < 1e-12, "{row}");
        }
    }

    /// Within one block a sweep is Gauss-Seidel exactly: ascending, each state sees the new
    /// values of the states before it and the old ones of those after it (and the reverse
    /// descending), checked against `I - gamma P` as a dense matrix.
    #[test]
    fn a_sweep_within_one_block_is_gauss_seidel() {
        let grid = slippery_gridworld_with(30, 0.3, SlipperyReward::Dense, 3).unwrap();
        let (n, gamma) = (grid.mdp.num_states(), 0.99);
        assert!(n < BLOCK_ROWS);
        let mut op = Operator::default();
        op.fill_policy(&grid.mdp, &policy(n));
        op.set_gamma(gamma);
        let a = op.dense(gamma);
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.29).sin()).collect();
        let old: Vec<f64> = (0..n).map(|i| (i as f64 * 0.13).cos()).collect();
        for descending in [false, true] {
            let mut expected = old.clone();
            let order: Vec<usize> = if descending {
                (0..n).rev().collect()
            } else {
                (0..n).collect()
            };
            for &s in &order {
                let off: f64 = (0..n)
                    .filter(|&t| t != s)
                    .map(|t| a[(s, t)] * expected[t])
                    .sum();
                expected[s] = (b[s] - off) / a[(s, s)];
            }
            let mut got = vec![0.0; n];
            op.gauss_seidel(&b, &old, &mut got, descending);
            for s in 0..n {
                assert!((got[s] - expected[s]).abs() <= 1e-12, "{s} {descending}");
            }
        }
    }

    /// BiCGSTAB needs a fixed linear preconditioner: `M^-1 (c y + z) = c M^-1 y + M^-1 z`.
    #[test]
    fn the_v_cycle_is_a_linear_operator() {
        let grid = slippery_gridworld_with(40, 0.3, SlipperyReward::Dense, 2).unwrap();
        let mut levels = vec![aggregate(&grid.mdp)];
        let mut coarse_mdp = None;
        // Aggregations of the averaged MDPs, as the hierarchy builds them.
        while levels.last().unwrap().coarse() > COARSEST_MAX {
            let fine = coarse_mdp.as_ref().unwrap_or(&grid.mdp);
            let r = crate::mdp::Reward::new(vec![0.0; fine.num_pairs()], 4).unwrap();
            let (m, _) = super::super::average(fine, &r, levels.last().unwrap()).unwrap();
            levels.push(aggregate(&m));
            coarse_mdp = Some(m);
        }
        let n = grid.mdp.num_states();
        let mut amg = Amg::new(&grid.mdp, &levels, 0.999);
        amg.set_policy(&policy(n));
        let y: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let z: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos()).collect();
        let both: Vec<f64> = y.iter().zip(&z).map(|(a, b)| 2.5 * a + b).collect();
        let (mut my, mut mz, mut mboth) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        amg.precondition(&y, &mut my);
        amg.precondition(&z, &mut mz);
        amg.precondition(&both, &mut mboth);
        let scale = mboth.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for i in 0..n {
            let expected = 2.5 * my[i] + mz[i];
            assert!((mboth[i] - expected).abs() <= 1e-9 * scale, "{i}");
        }
    }
}
