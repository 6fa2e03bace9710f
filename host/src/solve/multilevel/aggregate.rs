//! Aggregation of an MDP's states into the states of a coarser one.
//!
//! The greedy aggregation of Vanek, Mandel and Brezina (1996, *Computing* 56) on the graph
//! whose edges are every transition of every action (a state's *neighbours* are its
//! successors under any action, itself excluded), in three passes over the states in
//! index order:
//!
//! 1. a state whose neighbours are all still free becomes an aggregate with them;
//! 2. each state still free joins the first-pass aggregate of its first neighbour that has
//!    one;
//! 3. each state still free is an aggregate of its own.
//!
//! On a gridworld this cuts the grid into "plus" shapes of five cells, so each level has
//! about a fifth of the states of the one below. The result depends only on the MDP, not
//! on the thread count.

use rayon::prelude::*;

use crate::mdp::{Mdp, SparseMdp};

/// The least elements per rayon task of the element-wise maps.
const MIN_LEN: usize = 16_384;

/// A map from the states of one level onto the states (aggregates) of the next.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Aggregation {
    /// The aggregate of each fine state.
    pub of: Vec<u32>,
    /// Aggregate `x`'s fine states are `members[offsets[x]..offsets[x + 1]]`, ascending.
    pub offsets: Vec<u32>,
    /// The fine states, grouped by aggregate.
    pub members: Vec<u32>,
}

impl Aggregation {
    /// Build from the aggregate of each state (`of`, every value below `coarse`).
    fn from_map(of: Vec<u32>, coarse: usize) -> Aggregation {
        let mut offsets = vec![0u32; coarse + 1];
        for &x in &of {
            offsets[x as usize + 1] += 1;
        }
        for x in 0..coarse {
            offsets[x + 1] += offsets[x];
        }
        let mut fill: Vec<u32> = offsets[..coarse].to_vec();
        let mut members = vec![0u32; of.len()];
        for (s, &x) in of.iter().enumerate() {
            members[fill[x as usize] as usize] = s as u32;
            fill[x as usize] += 1;
        }
        Aggregation {
            of,
            offsets,
            members,
        }
    }

    /// Number of aggregates (states of the coarse level).
    pub fn coarse(&self) -> usize {
        self.offsets.len() - 1
    }

    /// The fine states of aggregate `x`.
    pub fn members(&self, x: usize) -> &[u32] {
        &self.members[self.offsets[x] as usize..self.offsets[x + 1] as usize]
    }

    /// `fine[s] = coarse[of[s]]`: piecewise-constant prolongation.
    pub fn prolong(&self, coarse: &[f64], fine: &mut [f64]) {
        for (f, &x) in fine.iter_mut().zip(&self.of) {
            *f = coarse[x as usize];
        }
    }

    /// `fine[s] += coarse[of[s]]`.
    pub fn add_prolonged(&self, coarse: &[f64], fine: &mut [f64]) {
        fine.par_iter_mut()
            .zip(&self.of)
            .with_min_len(MIN_LEN)
            .for_each(|(f, &x)| *f += coarse[x as usize]);
    }

    /// `coarse[x]` = the mean of `fine` over aggregate `x`.
    pub fn restrict(&self, fine: &[f64], coarse: &mut [f64]) {
        coarse
            .par_iter_mut()
            .enumerate()
            .with_min_len(MIN_LEN)
            .for_each(|(x, c)| {
                let m = self.members(x);
                let sum: f64 = m.iter().map(|&s| fine[s as usize]).sum();
                *c = sum / m.len() as f64;
            });
    }
}

/// Aggregate the states of `mdp` (see the module docs).
pub(crate) fn aggregate(mdp: &SparseMdp) -> Aggregation {
    const FREE: u32 = u32::MAX;
    let (ns, na) = (mdp.num_states(), mdp.num_actions());
    let mut of = vec![FREE; ns];
    let mut neighbours: Vec<usize> = Vec::new();
    // `seen[t] == s + 1` while the neighbours of `s` are listed.
    let mut seen = vec![0usize; ns];
    let mut fill = |s: usize, out: &mut Vec<usize>| {
        out.clear();
        for a in 0..na {
            for (t, p) in mdp.successors(s * na + a) {
                if t != s && p > 0.0 && seen[t] != s + 1 {
                    seen[t] = s + 1;
                    out.push(t);
                }
            }
        }
    };
    let mut coarse = 0u32;
    for s in 0..ns {
        if of[s] != FREE {
            continue;
        }
        fill(s, &mut neighbours);
        if neighbours.iter().all(|&t| of[t] == FREE) {
            of[s] = coarse;
            for &t in &neighbours {
                of[t] = coarse;
            }
            coarse += 1;
        }
    }
    let first = of.clone();
    for (s, x) in of.iter_mut().enumerate() {
        if *x != FREE {
            continue;
        }
        fill(s, &mut neighbours);
        if let Some(&t) = neighbours.iter().find(|&&t| first[t] != FREE) {
            *x = first[t];
        }
    }
    for x in of.iter_mut().filter(|x| **x == FREE) {
        *x = coarse;
        coarse += 1;
    }
    Aggregation::from_map(of, coarse as usize)
}
