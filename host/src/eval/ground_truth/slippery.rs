//! Slippery gridworlds of any size, for measuring how the solvers scale.
//!
//! The gridworld of the module above (Abbeel and Ng, 2004, Sec. 5.1) built directly into
//! compressed rows, without its feature map (which at a million states would be the
//! largest thing in memory): `side x side` cells, state `y * side + x`; four actions
//! (north, east, south, west); a move goes in a uniformly random one of the four directions
//! with probability `slip` and otherwise as chosen; a move off the grid stays put. A pair
//! therefore has at most four successors, stored in ascending order of state (the order a
//! folder read back gives). The start distribution is uniform.
//!
//! The reward is Abbeel and Ng's: the grid is cut into 8 x 8 macrocells (of `side / 8`
//! cells each way, rounded; for `side < 8`, one per cell), each macrocell's weight is 0
//! with probability 0.9 and otherwise uniform in `[0, 1]` (at least one is non-zero), and
//! every action of a cell earns its macrocell's weight. [`SlipperyReward::Dense`] gives
//! every cell its own weight, uniform in `[0, 1)`, instead: many local optima, so the
//! optimal chain has many recurrent classes and value iteration's error shrinks by only
//! `gamma` a sweep (the case policy iteration is made for).
//!
//! ```
//! let grid = hwirl::eval::slippery_gridworld(256, 0.3, 7).unwrap();
//! use hwirl::mdp::Mdp;
//! assert_eq!((grid.mdp.num_states(), grid.mdp.num_actions()), (65_536, 4));
//! ```

use hwirl_core::simulator::Rng;

use super::GenerateError;
use crate::mdp::{Reward, SparseMdp};

/// Macrocells per side of the reward.
const MACROCELLS: usize = 8;

/// Actions: north, east, south, west.
const ACTIONS: usize = 4;

/// A slippery gridworld and its reward (see the module docs).
#[derive(Debug, Clone)]
pub struct SlipperyGridworld {
    /// Cells per side.
    pub side: usize,
    /// The transitions (four actions) and the uniform start distribution.
    pub mdp: SparseMdp,
    /// Abbeel and Ng's sparse macrocell reward, one value per pair.
    pub reward: Reward,
}

/// The reward of a [`slippery_gridworld_with`] (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SlipperyReward {
    /// Abbeel and Ng's sparse reward over 8 x 8 macrocells.
    #[default]
    Macrocell,
    /// Every cell's own weight, uniform in `[0, 1)`.
    Dense,
}

impl std::str::FromStr for SlipperyReward {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "macrocell" => Ok(SlipperyReward::Macrocell),
            "dense" => Ok(SlipperyReward::Dense),
            _ => Err(format!(
                "unknown gridworld reward {s:?} (expected macrocell or dense)"
            )),
        }
    }
}

/// A `side x side` gridworld with four actions that slip with probability `slip`, and a
/// seeded macrocell reward (see the module docs). Refuses `side == 0`, a `slip` outside
/// `[0, 1]`, and grids of more than `u32::MAX` states or transitions.
pub fn slippery_gridworld(
    side: usize,
    slip: f64,
    seed: u64,
) -> Result<SlipperyGridworld, GenerateError> {
    slippery_gridworld_with(side, slip, SlipperyReward::Macrocell, seed)
}

/// [`slippery_gridworld`] with the reward `reward`.
pub fn slippery_gridworld_with(
    side: usize,
    slip: f64,
    reward: SlipperyReward,
    seed: u64,
) -> Result<SlipperyGridworld, GenerateError> {
    let states = side.saturating_mul(side);
    if side == 0 || !(0.0..=1.0).contains(&slip) || states > u32::MAX as usize / ACTIONS / 4 {
        return Err(GenerateError::Slippery {
            side,
            max_side: ((u32::MAX as usize / ACTIONS / 4) as f64).sqrt() as usize,
            slip,
        });
    }
    let step = |s: usize, m: usize| -> usize {
        let (x, y) = (s % side, s / side);
        match m {
            0 if y > 0 => s - side,
            1 if x + 1 < side => s + 1,
            2 if y + 1 < side => s + side,
            3 if x > 0 => s - 1,
            _ => s,
        }
    };
    let pairs = states * ACTIONS;
    let mut row_start = Vec::with_capacity(pairs + 1);
    let mut next = Vec::with_capacity(pairs * 4);
    let mut prob = Vec::with_capacity(pairs * 4);
    row_start.push(0);
    let each = slip / 4.0;
    for s in 0..states {
        let targets: [usize; 4] = std::array::from_fn(|m| step(s, m));
        // The distinct targets in ascending order, with how many moves lead to each.
        let mut distinct = targets;
        distinct.sort_unstable();
        for chosen in targets {
            let mut last = usize::MAX;
            for &u in &distinct {
                if u == last {
                    continue;
                }
                last = u;
                let count = targets.iter().filter(|&&t| t == u).count();
                let mut p = count as f64 * each;
                if u == chosen {
                    p += 1.0 - slip;
                }
                if p > 0.0 {
                    next.push(u as u32);
                    prob.push(p);
                }
            }
            row_start.push(next.len());
        }
    }
    let start = vec![1.0 / states as f64; states];
    let mdp = SparseMdp::new(states, ACTIONS, row_start, next, prob, start)
        .expect("grid rows are distributions over the grid");
    Ok(SlipperyGridworld {
        side,
        mdp,
        reward: match reward {
            SlipperyReward::Macrocell => macrocell_reward(side, seed),
            SlipperyReward::Dense => dense_reward(side, seed),
        },
    })
}

/// Every cell's own weight, uniform in `[0, 1)`, repeated for every action.
fn dense_reward(side: usize, seed: u64) -> Reward {
    let mut rng = Rng::new(seed);
    let values = (0..side * side)
        .flat_map(|_| [rng.next_f64(); ACTIONS])
        .collect();
    Reward::new(values, ACTIONS).expect("whole rows of ACTIONS values")
}

/// Abbeel and Ng's sparse reward over 8 x 8 macrocells, repeated for every action.
fn macrocell_reward(side: usize, seed: u64) -> Reward {
    let cells = MACROCELLS.min(side);
    let k = cells * cells;
    // The same weights as the gridworld's at its default sparsity (Abbeel and Ng's 0.9).
    let w = super::macrocell_weights(k, super::GridworldConfig::default().sparsity, seed);
    let mut values = Vec::with_capacity(side * side * ACTIONS);
    for y in 0..side {
        for x in 0..side {
            let cell = (y * cells / side) * cells + x * cells / side;
            values.extend([w[cell]; ACTIONS]);
        }
    }
    Reward::new(values, ACTIONS).expect("whole rows of ACTIONS values")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mdp::Mdp;

    #[test]
    fn a_slippery_gridworld_moves_as_documented() {
        let g = slippery_gridworld(3, 0.2, 1).unwrap();
        assert_eq!((g.mdp.num_states(), g.mdp.num_actions()), (9, 4));
        // The centre (1, 1) = 4 going east: 0.8 + 0.05 to 5, 0.05 to each neighbour.
        let east: Vec<(usize, f64)> = g.mdp.successors(4 * 4 + 1).collect();
        let want = [(1, 0.05), (3, 0.05), (5, 0.85), (7, 0.05)];
        assert_eq!(east.len(), 4);
        for ((n, p), (wn, wp)) in east.iter().zip(want) {
            assert_eq!(*n, wn);
            assert!((p - wp).abs() < 1e-15, "{p} vs {wp}");
        }
        // The corner 0 going north stays put (0.8), and slips into the walls twice.
        let north: Vec<(usize, f64)> = g.mdp.successors(0).collect();
        assert_eq!(north.len(), 3);
        assert_eq!(north[0].0, 0);
        assert!((north[0].1 - 0.9).abs() < 1e-15);
        assert!(slippery_gridworld(0, 0.2, 1).is_err());
        let e = slippery_gridworld(4, 1.5, 1).unwrap_err();
        assert!(
            matches!(e, GenerateError::Slippery { side: 4, slip: 1.5, max_side } if max_side > 4),
            "{e:?}"
        );
        assert!(
            e.to_string()
                .starts_with("invalid generator parameters: side 4 must be positive and at most "),
            "{e}"
        );
        assert!(e.to_string().ends_with(", slip 1.5 in [0, 1]"), "{e}");
    }

    #[test]
    fn slippery_gridworld_reward_is_sparse_per_macrocell_and_seeded() {
        let g = slippery_gridworld(64, 0.3, 5).unwrap();
        let r = g.reward.values();
        assert_eq!(r.len(), 64 * 64 * 4);
        // Constant over a macrocell of 8 x 8 cells and over the actions of a cell.
        let at = |x: usize, y: usize, a: usize| r[(y * 64 + x) * 4 + a];
        assert_eq!(at(0, 0, 0), at(7, 7, 3));
        assert!(r.iter().any(|&x| x > 0.0));
        assert_eq!(g.reward, slippery_gridworld(64, 0.3, 5).unwrap().reward);
        assert_eq!(slippery_gridworld(2, 0.0, 3).unwrap().mdp.num_entries(), 16);
    }

    #[test]
    fn the_dense_reward_gives_every_cell_its_own_weight() {
        let g = slippery_gridworld_with(16, 0.3, SlipperyReward::Dense, 5).unwrap();
        let r = g.reward.values();
        let cells: Vec<f64> = r.chunks_exact(4).map(|c| c[0]).collect();
        assert!(r.chunks_exact(4).all(|c| c.iter().all(|&x| x == c[0])));
        assert!(cells.iter().all(|x| (0.0..1.0).contains(x)));
        let mut distinct = cells.clone();
        distinct.sort_by(f64::total_cmp);
        distinct.dedup();
        assert_eq!(distinct.len(), 256, "one weight per cell");
        let again = slippery_gridworld_with(16, 0.3, SlipperyReward::Dense, 5).unwrap();
        assert_eq!(g.reward, again.reward);
        assert_eq!(g.mdp, slippery_gridworld(16, 0.3, 5).unwrap().mdp);
        assert_eq!("dense".parse(), Ok(SlipperyReward::Dense));
        assert!("goal".parse::<SlipperyReward>().is_err());
    }
}
