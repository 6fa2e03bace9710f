//! The solvers' error bounds against exact answers, through the public API and the binary
//! (issue 24 §1): a reported `error_bound` bounds the values returned, capped or not, for
//! value iteration, policy iteration and its multilevel form; policy iteration converges
//! where value iteration does; a reward whose value scale overflows is refused up front.

use hwirl::eval::slippery_gridworld;
use hwirl::learn::{SoftViConfig, soft_value_iteration};
use hwirl::mdp::{Mdp, Reward, SparseMdp};
use hwirl::solve::{
    MAX_VALUE_SCALE, PiConfig, SolveError, SolveMethod, ViConfig, ViReport, policy_iteration,
    solve_mdp, value_iteration,
};
use nalgebra::{DMatrix, DVector};

mod common;

use common::hwirl_in;

/// The optimal values, exactly: the greedy policy of a tight value iteration evaluated by
/// a dense LU solve of `(I - gamma P_pi) v = r_pi`, and how far they can be from `v*`
/// (`v* - v_pi <= max(T v_pi - v_pi) / (1 - gamma)`, checked to be tiny).
fn exact_values(mdp: &SparseMdp, r: &Reward, gamma: f64) -> (Vec<f64>, f64) {
    let (ns, na) = (mdp.num_states(), mdp.num_actions());
    let tight = ViConfig::new(gamma, 1e-10, 10_000_000);
    let policy = value_iteration(mdp, r, &tight, None).unwrap().policy;
    let mut a = DMatrix::<f64>::identity(ns, ns);
    let mut b = DVector::<f64>::zeros(ns);
    for (s, &act) in policy.iter().enumerate() {
        let pair = s * na + usize::from(act);
        b[s] = r.values()[pair];
        for (t, p) in mdp.successors(pair) {
            a[(s, t)] -= gamma * p;
        }
    }
    let v: Vec<f64> = a.lu().solve(&b).unwrap().iter().copied().collect();
    let mut q = vec![0.0; ns * na];
    mdp.q_values(&v, r.values(), gamma, &mut q);
    let residual = q
        .chunks_exact(na)
        .zip(&v)
        .map(|(row, &vs)| row.iter().copied().fold(f64::NEG_INFINITY, f64::max) - vs)
        .fold(0.0, f64::max);
    let slack = residual / (1.0 - gamma);
    assert!(slack < 1e-8, "the exact policy is not optimal: {slack}");
    (v, slack)
}

/// `|a - b|_inf`.
fn sup_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// `|values - v*|_inf <= error_bound`, up to the exact solve's slack and rounding.
fn assert_within_bound(what: &str, sol: &ViReport, exact: &[f64], slack: f64) {
    let error = sup_distance(&sol.values, exact);
    assert!(
        error <= sol.error_bound + slack + 1e-9,
        "{what}: true error {error:e} above the reported bound {:e} (converged {}, {} sweeps)",
        sol.error_bound,
        sol.converged,
        sol.sweeps
    );
}

/// Regression: a solve stopped at its sweep cap returned the values before MacQueen's
/// shift with the bound of the shifted ones (value iteration at 100 sweeps: bound 3.6e-5,
/// true error 32; policy iteration: a constant offset). Every method, capped and not.
#[test]
fn a_capped_solve_returns_the_values_its_bound_is_about() {
    let gamma = 0.99;
    let grid = slippery_gridworld(24, 0.2, 1).unwrap();
    let (mdp, r) = (&grid.mdp, &grid.reward);
    let (exact, slack) = exact_values(mdp, r, gamma);
    for max_sweeps in [3, 10, 100, 10_000_000] {
        let vi_config = ViConfig::new(gamma, 1e-8, max_sweeps);
        let vi = value_iteration(mdp, r, &vi_config, None).unwrap();
        assert_eq!(vi.converged, max_sweeps == 10_000_000, "{max_sweeps}");
        assert_within_bound(&format!("vi, cap {max_sweeps}"), &vi, &exact, slack);
        let mut pi_config = PiConfig::new(&vi_config);
        let pi = policy_iteration(mdp, r, &pi_config, None).unwrap().solution;
        assert_within_bound(&format!("pi, cap {max_sweeps}"), &pi, &exact, slack);
        // The multilevel method, forced on this small grid (two or more levels).
        pi_config.multilevel_states = 0;
        let levels = policy_iteration(mdp, r, &pi_config, None).unwrap();
        assert!(levels.stats.levels >= 1, "{:?}", levels.stats);
        assert_within_bound(
            &format!("multilevel pi, cap {max_sweeps}"),
            &levels.solution,
            &exact,
            slack,
        );
    }
}

/// Regression: soft value iteration (maximum entropy IRL's solver) stopped at its cap
/// returned its values before MacQueen's shift too. Against a tight solve: within the sum
/// of both bounds.
#[test]
fn a_capped_soft_value_iteration_returns_the_values_its_bound_is_about() {
    let grid = slippery_gridworld(16, 0.2, 2).unwrap();
    let (mdp, r) = (&grid.mdp, grid.reward.values());
    let solve = |tolerance: f64, max_sweeps: usize| {
        let config = SoftViConfig::new(0.99, tolerance, max_sweeps);
        soft_value_iteration(mdp, r, &config, None).unwrap()
    };
    let tight = solve(1e-10, 10_000_000);
    assert!(tight.converged);
    for max_sweeps in [2, 20, 200] {
        let capped = solve(1e-10, max_sweeps);
        assert!(!capped.converged, "{max_sweeps}");
        let error = sup_distance(&capped.values, &tight.values);
        assert!(
            error <= capped.error_bound + tight.error_bound + 1e-9,
            "cap {max_sweeps}: {error:e} above the bound {:e}",
            capped.error_bound
        );
    }
}

/// Regression: on an 80 x 80 gridworld with a step cost of 0.04 and a goal in a corner,
/// at gamma 0.99 and an absolute tolerance of 1e-9, policy iteration's policy flipped
/// between tied actions at every step with its bound stuck at 1.6e-9, until the cap of
/// 10 million sweeps (value iteration: 278 sweeps). It hands over to value iteration now.
#[test]
fn policy_iteration_converges_where_value_iteration_does_on_tied_actions() {
    let gamma = 0.99;
    let grid = slippery_gridworld(80, 0.2, 1).unwrap();
    let mdp = &grid.mdp;
    let mut r = vec![-0.04; mdp.num_pairs()];
    let na = mdp.num_actions();
    let goal = mdp.num_states() - 1;
    r[goal * na..(goal + 1) * na].fill(1.0);
    let r = Reward::new(r, na).unwrap();
    let config = ViConfig::new(gamma, 1e-9, 100_000);
    let vi = value_iteration(mdp, &r, &config, None).unwrap();
    assert!(vi.converged);
    let pi = policy_iteration(mdp, &r, &PiConfig::new(&config), None).unwrap();
    let sol = &pi.solution;
    assert!(
        sol.converged && sol.error_bound <= 1e-9,
        "bound {:e} after {} sweeps ({:?})",
        sol.error_bound,
        sol.sweeps,
        pi.stats
    );
    assert!(
        sol.sweeps <= 10 * vi.sweeps,
        "{} sweeps, vi {}",
        sol.sweeps,
        vi.sweeps
    );
    let worst = sup_distance(&sol.values, &vi.values);
    assert!(worst <= 2e-9, "pi and vi differ by {worst:e}");
}

/// Regression: a finite reward of 1e308 overflowed to infinite and NaN values reported as
/// converged with a zero bound. A reward whose value scale `max|r| / (1 - gamma)` is above
/// [`MAX_VALUE_SCALE`] (or that is not finite) is refused by every method before work.
#[test]
fn a_reward_whose_value_scale_overflows_is_refused() {
    let grid = slippery_gridworld(4, 0.2, 1).unwrap();
    let mdp = &grid.mdp;
    let config = ViConfig::new(0.99, 1e-9, 1000);
    let pairs = mdp.num_pairs();
    for big in [1e308, f64::MAX, -1e300, MAX_VALUE_SCALE * 0.0101] {
        let mut r = vec![0.5; pairs];
        r[3] = big;
        let r = Reward::new(r, mdp.num_actions()).unwrap();
        for method in SolveMethod::ALL {
            let err = solve_mdp(mdp, &r, method, &config, None).unwrap_err();
            assert!(
                matches!(err, SolveError::ValueScale { .. }),
                "{method} {big}: {err}"
            );
            assert!(err.to_string().contains("value scale"), "{err}");
        }
    }
    // Just at the limit (1e98 / (1 - 0.99)): solved, with finite values.
    let mut r = vec![0.0; pairs];
    r[0] = MAX_VALUE_SCALE * 0.0099;
    let r = Reward::new(r, mdp.num_actions()).unwrap();
    for method in SolveMethod::ALL {
        let sol = solve_mdp(mdp, &r, method, &config, None).unwrap();
        assert!(sol.values.iter().all(|v| v.is_finite()), "{method}");
    }
    for bad in [f64::NAN, f64::INFINITY] {
        let mut r = vec![0.0; pairs];
        r[5] = bad;
        let r = Reward::new(r, mdp.num_actions()).unwrap();
        let err = solve_mdp(mdp, &r, SolveMethod::Vi, &config, None).unwrap_err();
        assert!(
            matches!(err, SolveError::RewardNotFinite { pair: 5, .. }),
            "{err}"
        );
    }
}

/// The same refusal through `hwirl solve`: one line, a failing exit, no values.csv.
#[test]
fn solve_refuses_a_reward_whose_value_scale_overflows() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    std::fs::create_dir(d.join("m")).unwrap();
    std::fs::write(
        d.join("m/transitions.csv"),
        "state,action,next_state,probability\n0,0,0,1\n0,1,1,1\n1,0,1,1\n1,1,0,1\n",
    )
    .unwrap();
    std::fs::write(d.join("m/start.csv"), "state,probability\n0,1\n").unwrap();
    std::fs::write(d.join("r.csv"), "state,action,reward\n0,1,1e308\n1,0,-2\n").unwrap();
    for method in ["vi", "pi"] {
        for tolerance in [&[][..], &["--absolute-tolerance", "1e-9"][..]] {
            let mut args = vec![
                "solve", "--mdp", "m", "--reward", "r.csv", "--method", method,
            ];
            args.extend_from_slice(tolerance);
            args.extend_from_slice(&["--out", "o"]);
            let (success, out, err) = hwirl_in(d, &args);
            assert!(!success, "{args:?} succeeded: {out}");
            assert_eq!(err.trim_end().lines().count(), 1, "{err}");
            assert!(err.contains("value scale"), "{args:?}: {err}");
            assert!(!d.join("o/values.csv").exists(), "{args:?} wrote values");
        }
    }
}
