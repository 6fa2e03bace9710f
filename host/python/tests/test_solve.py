import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import hwirl
from conftest import numpy_value_iteration, random_mdp


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("sparse", [False, True])
@pytest.mark.parametrize("method", ["vi", "pi"])
def test_solve_equals_numpy_value_iteration(seed, sparse, method):
    rng = np.random.default_rng(100 + seed)
    states, actions = int(rng.integers(2, 40)), int(rng.integers(1, 6))
    P = random_mdp(states, actions, seed)
    r = rng.normal(size=states * actions)
    gamma = 0.95
    want_policy, want_v, want_q = numpy_value_iteration(P, r, gamma)
    policy, values, report = hwirl.solve(
        sp.csr_matrix(P) if sparse else P, r, gamma, tolerance=1e-10, method=method
    )
    assert report["converged"] and report["error_bound"] <= 1e-10
    np.testing.assert_allclose(values, want_v, atol=1e-8)
    np.testing.assert_allclose(report["q"].reshape(states, actions), want_q, atol=1e-8)
    # The greedy actions agree wherever the best action is not a near tie.
    q = want_q
    top2 = np.sort(q, axis=1)[:, -2:] if actions > 1 else None
    clear = np.ones(states, bool) if top2 is None else (top2[:, 1] - top2[:, 0] > 1e-6)
    np.testing.assert_array_equal(policy[clear], want_policy[clear])
    assert policy.dtype == np.int64 and values.dtype == np.float64


def test_state_reward_is_the_same_for_every_action(mdp):
    r_state = np.arange(20, dtype=np.float64)
    a = hwirl.solve(mdp, r_state, 0.9)
    b = hwirl.solve(mdp, np.repeat(r_state, 3), 0.9)
    np.testing.assert_array_equal(a[1], b[1])


def test_integer_and_float32_inputs_are_converted(mdp):
    r = np.ones(60, dtype=np.int32)
    P_int = np.repeat(np.eye(20, dtype=np.int8), 3, axis=0)  # every action stays put
    _, v, _ = hwirl.solve(P_int, r, 0.5)
    np.testing.assert_allclose(v, 2.0, atol=1e-8)
    # float32 rows that do not sum to 1 within 1e-9 are refused, not silently accepted.
    with pytest.raises(ValueError, match="probabilities sum to"):
        hwirl.solve(mdp.astype(np.float32), r, 0.5)
    # Non-contiguous views are fine too.
    r2 = np.ones(120)[::2]
    _, v2, _ = hwirl.solve(mdp, r2, 0.5)
    np.testing.assert_allclose(v2, 2.0, atol=1e-8)


def test_highway_factored_equals_its_sparse_matrix():
    P, start = hwirl.highway.transitions()
    assert P.shape == (25000, 5000) and start.shape == (5000,)
    assert abs(start.sum() - 1) < 1e-12
    r = np.zeros(25000)
    r[np.arange(5000) * 5 + 2] = 1.0  # reward for steering to lane 2
    a_pol, a_v, a_rep = hwirl.solve("highway", r, 0.99, tolerance=1e-8)
    b_pol, b_v, b_rep = hwirl.solve(P, r, 0.99, tolerance=1e-8)
    assert a_rep["solver"] == "factored highway" and b_rep["solver"] == "generic sparse"
    np.testing.assert_allclose(a_v, b_v, atol=1e-6)
    np.testing.assert_array_equal(a_pol, b_pol)


def test_occupancy_sums_to_one_and_matches_numpy(mdp):
    states, actions = 20, 3
    policy = np.arange(states) % actions
    start = np.zeros(states)
    start[0] = 1.0
    zeta = hwirl.occupancy(mdp, policy, start, 0.9)
    assert zeta.shape == (60,) and abs(zeta.sum() - 1) < 1e-9
    # (1 - gamma) * start (I - gamma P_pi)^-1, split over the policy's actions.
    P_pi = mdp.reshape(states, actions, states)[np.arange(states), policy]
    sigma = (1 - 0.9) * np.linalg.solve((np.eye(states) - 0.9 * P_pi).T, start)
    want = np.zeros((states, actions))
    want[np.arange(states), policy] = sigma
    np.testing.assert_allclose(zeta, want.ravel(), atol=1e-9)
    # The same policy as a stochastic one.
    pi = np.zeros((states, actions))
    pi[np.arange(states), policy] = 1.0
    np.testing.assert_allclose(hwirl.occupancy(mdp, pi, start, 0.9), zeta, atol=1e-12)


def test_feature_expectations_of_demos_and_of_policies(mdp):
    phi = np.random.default_rng(1).random((60, 4))
    demo = np.array([[0, 1], [5, 2], [3, 0]])
    mu = hwirl.feature_expectations(phi, 0.5, demos=[demo], P=mdp)
    w = np.array([1, 0.5, 0.25]) / 1.75
    np.testing.assert_allclose(mu, w @ phi[[1, 17, 9]], atol=1e-12)
    start = np.full(20, 1 / 20)
    policy = np.zeros(20, dtype=np.int64)
    mu_pi = hwirl.feature_expectations(phi, 0.9, P=mdp, policy=policy, start=start)
    np.testing.assert_allclose(mu_pi, phi.T @ hwirl.occupancy(mdp, policy, start, 0.9), atol=1e-12)


def slip_gridworld(side, slip):
    """A side x side gridworld, four moves (up, right, down, left) that slip to a uniformly
    random move with probability ``slip``; a wall keeps the agent in place. ``(S*A, S)`` CSR."""
    states = side * side
    s = np.arange(states)
    x, y = s % side, s // side
    targets = np.stack(
        [
            np.where(y > 0, s - side, s),
            np.where(x + 1 < side, s + 1, s),
            np.where(y + 1 < side, s + side, s),
            np.where(x > 0, s - 1, s),
        ],
        axis=1,
    )
    rows, cols, vals = [], [], []
    for a in range(4):
        for m in range(4):
            rows.append(s * 4 + a)
            cols.append(targets[:, m])
            vals.append(np.full(states, slip / 4 + (1 - slip) * (m == a)))
    P = sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(states * 4, states),
    )
    P.sum_duplicates()
    return P


def exact_values(P, r, gamma):
    """``v*`` exactly: a tight solve's policy evaluated by ``spsolve``, with the largest
    amount ``v*`` can exceed it (``max(T v - v) / (1 - gamma)``, checked to be tiny)."""
    states = P.shape[1]
    policy, _, _ = hwirl.solve(P, r, gamma, tolerance=1e-11)
    rows = np.arange(states) * 4 + policy
    A = sp.identity(states, format="csc") - gamma * P[rows].tocsc()
    v = spla.spsolve(A, r[rows])
    slack = ((r + gamma * (P @ v)).reshape(states, 4).max(axis=1) - v).max() / (1 - gamma)
    assert slack < 1e-8
    return v, slack


def macrocell_reward(side, seed):
    """A sparse reward: one weight per 4 x 4 macrocell, a fifth of them non-zero."""
    rng = np.random.default_rng(seed)
    cells = side // 4
    w = np.where(rng.random(cells * cells) < 0.2, rng.random(cells * cells), 0.0)
    s = np.arange(side * side)
    return np.repeat(w[(s // side // 4) * cells + (s % side) // 4], 4)


# Regression (issue 24): a solve stopped at its sweep cap returned the values before
# MacQueen's shift with the bound of the shifted ones: on a 20% slip gridworld, vi capped
# at 100 sweeps reported a bound of 3.55e-5 with a true error of 32.3.
@pytest.mark.parametrize("method", ["vi", "pi"])
@pytest.mark.parametrize("max_sweeps", [5, 100, 1000, 10_000_000])
def test_the_error_bound_bounds_the_returned_values(method, max_sweeps):
    gamma = 0.99
    P = slip_gridworld(24, 0.2)
    r = macrocell_reward(24, 3)
    want, slack = exact_values(P, r, gamma)
    _, values, report = hwirl.solve(P, r, gamma, tolerance=1e-8, method=method, max_sweeps=max_sweeps)
    error = np.abs(values - want).max()
    assert error <= report["error_bound"] + slack + 1e-9, (error, report["error_bound"], report["converged"])
    if max_sweeps == 10_000_000:
        assert report["converged"] and error <= 1e-8 + slack + 1e-9
    if max_sweeps == 5:
        assert not report["converged"]


# Regression (issue 24): policy iteration at an absolute tolerance of 1e-9 on an 80 x 80
# gridworld at gamma 0.99 ran to its cap of 10 million sweeps (its policy flipped between
# tied actions, the bound stuck at 1.6e-9); value iteration converges in a few hundred.
def test_policy_iteration_converges_where_value_iteration_does():
    gamma = 0.99
    P = slip_gridworld(80, 0.2)
    r = np.full(P.shape[0], -0.04)
    r[-4:] = 1.0  # the goal, the last cell
    _, v_vi, vi = hwirl.solve(P, r, gamma, tolerance=1e-9, method="vi", max_sweeps=100_000)
    _, v_pi, pi = hwirl.solve(P, r, gamma, tolerance=1e-9, method="pi", max_sweeps=100_000)
    assert vi["converged"] and pi["converged"], (vi, pi["error_bound"], pi["sweeps"])
    assert pi["error_bound"] <= 1e-9 and pi["sweeps"] <= 10 * vi["sweeps"]
    np.testing.assert_allclose(v_pi, v_vi, atol=2e-9, rtol=0)


def test_the_default_tolerance_is_relative_to_the_value_scale():
    gamma = 0.99
    P = slip_gridworld(8, 0.2)
    r = macrocell_reward(8, 1) - 0.3
    _, v, report = hwirl.solve(P, r, gamma)
    scale = np.abs(r).max() / (1 - gamma)
    assert report["tolerance"] == pytest.approx(hwirl.SOLVE_TOLERANCE * scale, rel=1e-12)
    assert hwirl.SOLVE_TOLERANCE == 1e-9
    # The same reward in other units takes the same sweeps, values in those units.
    _, v_tiny, tiny = hwirl.solve(P, r * 1e-9, gamma)
    assert tiny["sweeps"] == report["sweeps"] and tiny["converged"]
    np.testing.assert_allclose(v_tiny, v * 1e-9, rtol=1e-6, atol=0)
    # An explicit tolerance is in reward units.
    assert hwirl.solve(P, r, gamma, tolerance=1e-3)[2]["tolerance"] == 1e-3


# Regression (issue 24): a finite reward of 1e308 overflowed to inf/NaN values reported as
# converged with a zero bound.
@pytest.mark.parametrize("method", ["vi", "pi"])
@pytest.mark.parametrize("tolerance", [None, 1e-9])
@pytest.mark.parametrize("big", [1e308, -1e300, 1e99])
def test_a_reward_whose_value_scale_overflows_is_refused(method, tolerance, big):
    P = slip_gridworld(4, 0.2)
    r = np.zeros(P.shape[0])
    r[5] = big
    with pytest.raises(ValueError, match=r"value scale max\|r\|/\(1 - gamma\)") as e:
        hwirl.solve(P, r, 0.99, tolerance=tolerance, method=method)
    assert "\n" not in str(e.value)
    # 1e97 / (1 - 0.99) = 1e99 is within the limit (solved to the default, relative
    # tolerance: an absolute 1e-9 is far below the rounding of values of 1e99).
    r[5] = np.sign(big) * 1e97
    _, values, report = hwirl.solve(P, r, 0.99, method=method)
    assert np.isfinite(values).all() and report["converged"]


def test_the_solve_docstring_names_both_methods():
    doc = hwirl.solve.__doc__
    assert "value or policy iteration" in doc and '"pi"' in doc
    assert "SOLVE_TOLERANCE" in doc and "max|r| / (1 - gamma)" in doc
