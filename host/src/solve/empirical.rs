//! What the demonstrations themselves give the learners: the expert's discounted
//! occupancy `zeta_E` and the distribution of their first states.

use super::SolveError;

/// The distribution of the non-empty `trajectories`' first states over the `states`
/// states of an MDP with `actions` actions, each trajectory weighing the same (all zero
/// when every trajectory is empty): the demonstrations' own start distribution, for
/// comparing a policy with them from the states they began in ([`super::occupancy_from`]).
///
/// # Errors
/// [`SolveError::Visit`] when a first pair is outside the MDP.
pub fn empirical_start(
    trajectories: &[Vec<(usize, usize)>],
    states: usize,
    actions: usize,
) -> Result<Vec<f64>, SolveError> {
    let firsts: Vec<(usize, usize)> = trajectories
        .iter()
        .filter_map(|t| t.first().copied())
        .collect();
    let mut start = vec![0.0; states];
    for &(state, action) in &firsts {
        match start.get_mut(state) {
            Some(p) if action < actions => *p += 1.0 / firsts.len() as f64,
            _ => {
                return Err(SolveError::Visit {
                    state,
                    action,
                    actions,
                    pairs: states.saturating_mul(actions),
                });
            }
        }
    }
    Ok(start)
}

/// The expert's zeta from trajectories of `(state index, action)` pairs: each visit at time
/// `t` weighs `gamma^t`, normalized so the result sums to 1 (the finite-length counterpart
/// of [`super::occupancy`]'s normalization). Trajectories of equal length weigh equally.
///
/// # Errors
/// [`SolveError::Visit`] when a pair is outside the MDP: an action not below `actions`,
/// or a pair index `state * actions + action` not below `pairs`.
pub fn empirical_zeta<I, T>(
    trajectories: I,
    actions: usize,
    pairs: usize,
    gamma: f64,
) -> Result<Vec<f64>, SolveError>
where
    I: IntoIterator<Item = T>,
    T: IntoIterator<Item = (usize, usize)>,
{
    let mut zeta = vec![0.0; pairs];
    let mut total = 0.0;
    for trajectory in trajectories {
        let mut w = 1.0;
        for (state, action) in trajectory {
            let pair = state
                .checked_mul(actions)
                .and_then(|p| p.checked_add(action))
                .filter(|&p| action < actions && p < pairs);
            let Some(pair) = pair else {
                return Err(SolveError::Visit {
                    state,
                    action,
                    actions,
                    pairs,
                });
            };
            zeta[pair] += w;
            total += w;
            w *= gamma;
        }
    }
    if total > 0.0 {
        zeta.iter_mut().for_each(|z| *z /= total);
    }
    Ok(zeta)
}
