//! Problems with a known reward, to score IRL by the value it recovers (`hwirl bench-irl`).
//!
//! Two standard tabular generators, both seeded, both built as a [`SparseMdp`] with a
//! [`FeatureMap`] and the true reward:
//!
//! * **Gridworld** (Abbeel and Ng, 2004, Sec. 5.1): an `N x N` grid, four actions (north,
//!   east, south, west); a move goes in a uniformly random one of the four directions with
//!   probability `noise` (30%) and otherwise as chosen; a move off the grid stays put. The
//!   grid is cut into `M x M` macrocells; feature `i` is the indicator of macrocell `i`.
//!   The true weights are sparse: each is 0 with probability 0.9, else uniform in `[0, 1]`
//!   (at least one is non-zero). Start: uniform over all cells.
//! * **Objectworld** (Levine, Popovic and Koltun, 2011): an `N x N` grid with five actions
//!   (the four moves and stay), the same noise, and `objects` objects on distinct random
//!   cells, each with an outer and an inner colour drawn uniformly from `colours`. The true
//!   reward is +1 in cells within Euclidean distance 3 of an object of outer colour 0 and
//!   within 2 of one of outer colour 1, -1 within 3 of outer colour 0 only, and 0
//!   elsewhere. The features are Levine's discrete ones: for each colour, outer and inner,
//!   and each `d = 1..=max_distance`, whether an object of that colour is within distance
//!   `d`. The true reward is not linear in them, which is the point of the problem.
//!
//! Expert demonstrations follow the optimal policy for the true reward from the start
//! distribution, through the same noisy dynamics. A learned policy is scored by its
//! **expected value difference** (EVD): `rho . V*` minus the true value of the learned
//! (deterministic) policy from the start distribution, both computed exactly; the
//! normalized EVD divides it by `rho . V*` minus the value of the uniformly random policy,
//! so 0 is optimal and 1 is no better than chance.

use hwirl_core::simulator::Rng;
use serde::Serialize;

use crate::features::map::FeatureMap;
use crate::mdp::{Mdp, Reward, SparseMdp};
use crate::solve::{OccupancyConfig, PolicyRef, SolveError, ViConfig, occupancy, value_iteration};

mod bench;
mod slippery;

pub use bench::{
    BenchConfig, BenchError, BenchReport, BenchRun, BenchStats, Generator, bench, bench_problem,
};
pub use slippery::{
    SlipperyGridworld, SlipperyReward, slippery_gridworld, slippery_gridworld_with,
};

/// Parameters of the gridworld generator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[non_exhaustive]
pub struct GridworldConfig {
    /// Cells per side, `N`.
    pub size: usize,
    /// Cells per macrocell side, `M` (dividing `N`).
    pub macrocell: usize,
    /// Probability that a move goes in a uniformly random direction.
    pub noise: f64,
    /// Probability that a macrocell's true weight is 0.
    pub sparsity: f64,
    /// Discount factor.
    pub gamma: f64,
}

impl Default for GridworldConfig {
    /// 32 x 32 cells in 64 macrocells of 4 x 4 (Abbeel and Ng used 128 x 128 in 64 of 16 x
    /// 16; the smaller grid keeps the benchmark quick), 30% noise, 90% zero weights,
    /// gamma 0.99.
    fn default() -> Self {
        GridworldConfig {
            size: 32,
            macrocell: 4,
            noise: 0.3,
            sparsity: 0.9,
            gamma: 0.99,
        }
    }
}

/// Parameters of the objectworld generator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[non_exhaustive]
pub struct ObjectworldConfig {
    /// Cells per side.
    pub size: usize,
    /// Number of objects.
    pub objects: usize,
    /// Number of colours (at least 2: the reward uses colours 0 and 1).
    pub colours: usize,
    /// Largest distance of the indicator features.
    pub max_distance: usize,
    /// Probability that a move goes in a uniformly random direction.
    pub noise: f64,
    /// Discount factor.
    pub gamma: f64,
}

impl Default for ObjectworldConfig {
    /// 16 x 16 cells, 12 objects, 2 colours, distances 1..=8 (32 features), 30% noise,
    /// gamma 0.95.
    fn default() -> Self {
        ObjectworldConfig {
            size: 16,
            objects: 12,
            colours: 2,
            max_distance: 8,
            noise: 0.3,
            gamma: 0.95,
        }
    }
}

impl ObjectworldConfig {
    /// Levine's objectworld scaled to `size x size` cells at the default's density of
    /// objects (12 on 16 x 16: 48 on 32 x 32, 192 on 64 x 64, at least 2), everything
    /// else as the default: the same problem, larger, for measuring how the learners'
    /// cost grows with the MDP.
    pub fn scaled(size: usize) -> ObjectworldConfig {
        let base = ObjectworldConfig::default();
        let area = |n: usize| n.saturating_mul(n);
        let objects = (area(size) as f64 * base.objects as f64 / area(base.size) as f64).round();
        ObjectworldConfig {
            size,
            objects: (objects as usize).max(2),
            ..base
        }
    }
}

/// A tabular problem with a known reward.
#[derive(Debug, Clone)]
pub struct BenchProblem {
    /// The generator's name.
    pub name: &'static str,
    /// The MDP.
    pub mdp: SparseMdp,
    /// The features the learners see.
    pub features: FeatureMap,
    /// The true reward, one value per pair.
    pub reward: Vec<f64>,
    /// The discount factor.
    pub gamma: f64,
    /// Grid side, for the cells' coordinates (`state = y * size + x`).
    pub size: usize,
}

/// Why a problem could not be generated: parameters out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GenerateError {
    /// A gridworld whose size is not a positive multiple of its macrocell, or whose noise
    /// is outside `[0, 1]`.
    #[error(
        "invalid generator parameters: size {size} must be a positive multiple of macrocell {macrocell}, noise in [0, 1]"
    )]
    GridworldSize {
        /// The grid side.
        size: usize,
        /// The macrocell side.
        macrocell: usize,
    },
    /// A gridworld's discount outside `[0, 1)` or sparsity outside `[0, 1]`.
    #[error("invalid generator parameters: gamma in [0, 1), sparsity in [0, 1]")]
    GridworldRange,
    /// An objectworld with fewer than 2 objects or more than its grid has cells, fewer than
    /// 2 colours or a distance of 0.
    #[error(
        "invalid generator parameters: at least 2 objects that fit the grid, at least 2 colours and distance 1"
    )]
    ObjectworldSize,
    /// An objectworld's noise outside `[0, 1]` or discount outside `[0, 1)`.
    #[error("invalid generator parameters: noise in [0, 1], gamma in [0, 1)")]
    ObjectworldRange,
    /// A slippery gridworld's side of 0 or above `max_side`, or slip outside `[0, 1]`.
    #[error(
        "invalid generator parameters: side {side} must be positive and at most {max_side}, slip {slip} in [0, 1]"
    )]
    Slippery {
        /// The side.
        side: usize,
        /// The largest side whose transitions `u32` offsets address.
        max_side: usize,
        /// The slip probability.
        slip: f64,
    },
}

const MOVES: [(i64, i64); 5] = [(0, -1), (1, 0), (0, 1), (-1, 0), (0, 0)];

/// Grid transitions: `actions` of the moves above (4 or 5); with probability `noise` the
/// move is uniformly one of the four compass moves.
fn grid_mdp(size: usize, actions: usize, noise: f64) -> SparseMdp {
    let states = size * size;
    let step = |s: usize, m: (i64, i64)| -> usize {
        let (x, y) = ((s % size) as i64, (s / size) as i64);
        let (nx, ny) = (x + m.0, y + m.1);
        if nx < 0 || ny < 0 || nx >= size as i64 || ny >= size as i64 {
            s
        } else {
            ny as usize * size + nx as usize
        }
    };
    let mut row_start = vec![0];
    let mut next = Vec::new();
    let mut prob = Vec::new();
    for s in 0..states {
        for &chosen in &MOVES[..actions] {
            let mut out: Vec<(usize, f64)> = Vec::new();
            let mut add = |n: usize, p: f64| match out.iter_mut().find(|(m, _)| *m == n) {
                Some(e) => e.1 += p,
                None => out.push((n, p)),
            };
            add(step(s, chosen), 1.0 - noise);
            for m in &MOVES[..4] {
                add(step(s, *m), noise / 4.0);
            }
            for (n, p) in out.into_iter().filter(|&(_, p)| p > 0.0) {
                next.push(n as u32);
                prob.push(p);
            }
            row_start.push(next.len());
        }
    }
    let start = vec![1.0 / states as f64; states];
    SparseMdp::new(states, actions, row_start, next, prob, start)
        .expect("grid rows are distributions")
}

/// State features repeated for every action, as a pair feature map.
fn pair_features(state_phi: &[Vec<f64>], actions: usize) -> FeatureMap {
    let k = state_phi[0].len();
    let mut phi = Vec::with_capacity(state_phi.len() * actions * k);
    for row in state_phi {
        for _ in 0..actions {
            phi.extend_from_slice(row);
        }
    }
    FeatureMap::dense(state_phi.len() * actions, k, phi).expect("finite features of one shape")
}

/// Abbeel and Ng's gridworld (see the module docs), seeded.
pub fn gridworld(params: &GridworldConfig, seed: u64) -> Result<BenchProblem, GenerateError> {
    let (n, m) = (params.size, params.macrocell);
    if n == 0 || m == 0 || n % m != 0 || !(0.0..=1.0).contains(&params.noise) {
        return Err(GenerateError::GridworldSize {
            size: n,
            macrocell: m,
        });
    }
    if !(0.0..1.0).contains(&params.gamma) || !(0.0..=1.0).contains(&params.sparsity) {
        return Err(GenerateError::GridworldRange);
    }
    let cells = n / m;
    let k = cells * cells;
    let w = macrocell_weights(k, params.sparsity, seed);
    let state_phi: Vec<Vec<f64>> = (0..n * n)
        .map(|s| {
            let (x, y) = (s % n, s / n);
            let mut f = vec![0.0; k];
            f[(y / m) * cells + x / m] = 1.0;
            f
        })
        .collect();
    let actions = 4;
    let features = pair_features(&state_phi, actions);
    let reward = features.reward(&w);
    Ok(BenchProblem {
        name: "gridworld",
        mdp: grid_mdp(n, actions, params.noise),
        features,
        reward,
        gamma: params.gamma,
        size: n,
    })
}

/// Levine et al.'s objectworld (see the module docs), seeded.
pub fn objectworld(params: &ObjectworldConfig, seed: u64) -> Result<BenchProblem, GenerateError> {
    let n = params.size;
    if n == 0
        || params.objects < 2
        || params.objects > n * n
        || params.colours < 2
        || params.max_distance == 0
    {
        return Err(GenerateError::ObjectworldSize);
    }
    if !(0.0..=1.0).contains(&params.noise) || !(0.0..1.0).contains(&params.gamma) {
        return Err(GenerateError::ObjectworldRange);
    }
    let mut rng = Rng::new(seed);
    // Distinct cells by a partial Fisher-Yates shuffle.
    let mut cells: Vec<usize> = (0..n * n).collect();
    for i in 0..params.objects {
        let j = i + rng.below((n * n - i) as u32) as usize;
        cells.swap(i, j);
    }
    let c = params.colours as u32;
    let mut objects: Vec<(usize, usize, usize)> = cells[..params.objects]
        .iter()
        .map(|&cell| (cell, rng.below(c) as usize, rng.below(c) as usize))
        .collect();
    // Both outer colours of the reward appear: without colour 0 the true reward is 0
    // everywhere (every policy optimal, the normalized EVD 0 / 0; seed 219 of the default
    // drew that), without colour 1 it loses its AND. A draw without colour 0 gives its first
    // object outer colour 0; then a draw without colour 1 gives it to its first object of
    // another colour than 0 and 1, else (all are colour 0) to its last. Every other draw is
    // kept as it is.
    if !objects.iter().any(|o| o.1 == 0) {
        objects[0].1 = 0;
    }
    if !objects.iter().any(|o| o.1 == 1) {
        let i = objects
            .iter()
            .position(|o| o.1 > 1)
            .unwrap_or(objects.len() - 1);
        objects[i].1 = 1;
    }
    let dist = |a: usize, b: usize| -> f64 {
        let (ax, ay) = ((a % n) as f64, (a / n) as f64);
        let (bx, by) = ((b % n) as f64, (b / n) as f64);
        ((ax - bx).powi(2) + (ay - by).powi(2)).sqrt()
    };
    // nearest[s][layer][colour]: distance to the nearest object with that outer (layer 0)
    // or inner (layer 1) colour.
    let nearest = |s: usize, layer: usize, colour: usize| -> f64 {
        objects
            .iter()
            .filter(|o| {
                if layer == 0 {
                    o.1 == colour
                } else {
                    o.2 == colour
                }
            })
            .map(|o| dist(s, o.0))
            .fold(f64::INFINITY, f64::min)
    };
    let d_max = params.max_distance;
    let state_phi: Vec<Vec<f64>> = (0..n * n)
        .map(|s| {
            let mut f = Vec::with_capacity(2 * params.colours * d_max);
            for layer in 0..2 {
                for colour in 0..params.colours {
                    let near = nearest(s, layer, colour);
                    f.extend((1..=d_max).map(|d| f64::from(u8::from(near <= d as f64))));
                }
            }
            f
        })
        .collect();
    let actions = 5;
    let state_reward: Vec<f64> = (0..n * n)
        .map(|s| {
            let near0 = nearest(s, 0, 0) <= 3.0;
            let near1 = nearest(s, 0, 1) <= 2.0;
            match (near0, near1) {
                (true, true) => 1.0,
                (true, false) => -1.0,
                _ => 0.0,
            }
        })
        .collect();
    let reward = state_reward
        .iter()
        .flat_map(|&r| std::iter::repeat_n(r, actions))
        .collect();
    Ok(BenchProblem {
        name: "objectworld",
        mdp: grid_mdp(n, actions, params.noise),
        features: pair_features(&state_phi, actions),
        reward,
        gamma: params.gamma,
        size: n,
    })
}

impl BenchProblem {
    fn vi(&self, reward: &[f64]) -> Result<crate::solve::ViReport, SolveError> {
        let r = Reward::new(reward.to_vec(), self.mdp.num_actions())?;
        let scale = r.max_abs().max(f64::MIN_POSITIVE) / (1.0 - self.gamma);
        let config = ViConfig {
            gamma: self.gamma,
            tolerance: 1e-10 * scale,
            max_sweeps: 1_000_000,
        };
        value_iteration(&self.mdp, &r, &config, None)
    }

    /// The optimal policy for the true reward and its value from the start distribution.
    ///
    /// # Errors
    /// [`SolveError`] when the reward does not fit the MDP (the fields are public).
    pub fn optimal(&self) -> Result<(Vec<u8>, f64), SolveError> {
        let sol = self.vi(&self.reward)?;
        let value = dot(self.mdp.start(), &sol.values);
        Ok((sol.policy, value))
    }

    /// The exact true value of a policy from the start distribution.
    pub fn value(&self, policy: PolicyRef<'_>) -> f64 {
        let occ = occupancy(
            &self.mdp,
            policy,
            &OccupancyConfig {
                gamma: self.gamma,
                tolerance: 1e-12,
                max_steps: 10_000_000,
            },
        );
        dot(&occ.zeta, &self.reward) / (1.0 - self.gamma)
    }

    /// `episodes` demonstrations of `steps` steps of the deterministic `policy`, each
    /// from a start state drawn from the start distribution, seeded.
    pub fn demonstrate(
        &self,
        policy: &[u8],
        episodes: usize,
        steps: usize,
        seed: u64,
    ) -> Vec<Vec<(usize, usize)>> {
        let na = self.mdp.num_actions();
        let mut rng = Rng::new(seed);
        let draw = |rng: &mut Rng, dist: &mut dyn Iterator<Item = (usize, f64)>| -> usize {
            let u = rng.next_f64();
            let mut acc = 0.0;
            let mut last = 0;
            for (s, p) in dist {
                acc += p;
                last = s;
                if u < acc {
                    return s;
                }
            }
            last
        };
        (0..episodes)
            .map(|_| {
                let mut s = draw(&mut rng, &mut self.mdp.start().iter().copied().enumerate());
                (0..steps)
                    .map(|_| {
                        let a = usize::from(policy[s]);
                        let here = (s, a);
                        s = draw(&mut rng, &mut self.mdp.successors(s * na + a));
                        here
                    })
                    .collect()
            })
            .collect()
    }

    /// Manhattan distance between two cells, for behaviour cloning.
    pub fn cell_distance(&self, a: usize, b: usize) -> u32 {
        let n = self.size;
        ((a % n).abs_diff(b % n) + (a / n).abs_diff(b / n)) as u32
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Abbeel and Ng's macrocell weights: `k` weights, each 0 with probability `sparsity`,
/// else uniform in `[0, 1)`, and at least one non-zero (a reward of all zeros would make
/// every policy optimal). The one generator of the gridworld and the slippery gridworld.
pub(crate) fn macrocell_weights(k: usize, sparsity: f64, seed: u64) -> Vec<f64> {
    let mut rng = Rng::new(seed);
    let mut w: Vec<f64> = (0..k)
        .map(|_| {
            let zero = rng.next_f64() < sparsity;
            let value = rng.next_f64();
            if zero { 0.0 } else { value }
        })
        .collect();
    if w.iter().all(|&x| x == 0.0) {
        let i = rng.below(k as u32) as usize;
        w[i] = rng.next_f64().max(f64::MIN_POSITIVE);
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression: seed 219 of the default objectworld drew no object of outer colour 0, so
    /// its true reward was 0 everywhere and its normalized EVD 0 / 0 (NaN, which made the
    /// mean over 30 seeds NaN). Every objectworld now has both outer colours of the reward:
    /// with 2 objects of 4 colours, most draws lack one.
    #[test]
    fn every_objectworld_has_both_outer_colours_of_its_reward() {
        let o = ObjectworldConfig::default();
        assert!(
            objectworld(&o, 219)
                .unwrap()
                .reward
                .iter()
                .any(|&r| r != 0.0)
        );
        let few = ObjectworldConfig {
            objects: 2,
            colours: 4,
            ..o
        };
        for seed in 1..=100 {
            let x = objectworld(&few, seed).unwrap();
            assert!(x.reward.iter().any(|&r| r != 0.0), "seed {seed}");
            // Outer colour 1 within distance 1 (feature 8) of some cell: its object's own.
            let k = x.features.k();
            assert_eq!(k, 2 * 4 * 8);
            assert!(
                (0..x.mdp.num_states()).any(|s| x.features.phi(s * 5)[8] == 1.0),
                "seed {seed}"
            );
        }
    }

    #[test]
    fn generators_are_seeded_and_well_formed() {
        let p = GridworldConfig {
            size: 8,
            ..GridworldConfig::default()
        };
        let a = gridworld(&p, 5).unwrap();
        let b = gridworld(&p, 5).unwrap();
        assert_eq!(a.reward, b.reward);
        assert_eq!(a.features.k(), 4);
        assert!(a.reward.iter().any(|&r| r > 0.0));
        // Noise 0.3: the chosen move gets 0.7 + 0.3 / 4, unless it runs into the wall.
        let (s, east) = (8 * 3 + 3, 1);
        let p_east: f64 = a
            .mdp
            .successors(s * 4 + east)
            .filter(|&(n, _)| n == s + 1)
            .map(|(_, p)| p)
            .sum();
        assert!((p_east - 0.775).abs() < 1e-12);
        let o = ObjectworldConfig::default();
        let x = objectworld(&o, 9).unwrap();
        assert_eq!(x.features.k(), 2 * 2 * 8);
        assert_eq!(x.reward, objectworld(&o, 9).unwrap().reward);
        assert!(x.reward.iter().all(|r| [-1.0, 0.0, 1.0].contains(r)));
        let e = gridworld(&GridworldConfig { macrocell: 3, ..p }, 1).unwrap_err();
        assert!(
            matches!(e, GenerateError::GridworldSize { macrocell: 3, .. }),
            "{e:?}"
        );
        assert!(
            e.to_string()
                .ends_with("must be a positive multiple of macrocell 3, noise in [0, 1]"),
            "{e}"
        );
        let e = gridworld(&GridworldConfig { gamma: 1.0, ..p }, 1).unwrap_err();
        assert_eq!(e, GenerateError::GridworldRange);
        assert_eq!(
            e.to_string(),
            "invalid generator parameters: gamma in [0, 1), sparsity in [0, 1]"
        );
        let e = objectworld(&ObjectworldConfig { colours: 1, ..o }, 9).unwrap_err();
        assert_eq!(e, GenerateError::ObjectworldSize);
        assert_eq!(
            e.to_string(),
            "invalid generator parameters: at least 2 objects that fit the grid, at least 2 \
             colours and distance 1"
        );
        let e = objectworld(&ObjectworldConfig { objects: 1, ..o }, 9).unwrap_err();
        assert_eq!(e, GenerateError::ObjectworldSize);
        let e = objectworld(&ObjectworldConfig { noise: 2.0, ..o }, 9).unwrap_err();
        assert_eq!(e, GenerateError::ObjectworldRange);
        assert_eq!(
            e.to_string(),
            "invalid generator parameters: noise in [0, 1], gamma in [0, 1)"
        );
        // The optimal policy is at least as good as the uniform one, by the exact values.
        let (policy, best) = x.optimal().unwrap();
        let uniform = vec![0.2; x.mdp.num_pairs()];
        assert!(best >= x.value(PolicyRef::Stochastic(&uniform)));
        assert!((x.value(PolicyRef::Deterministic(&policy)) - best).abs() < 1e-6);
    }
}
