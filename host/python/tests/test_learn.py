import numpy as np
import pytest

import hwirl
from conftest import numpy_value_iteration


def demo(style, seed, steps=1200):
    return hwirl.highway.demonstration(style, steps, seed)


def test_styles_and_rules():
    styles = hwirl.highway.styles()
    assert len(styles) == 19 and [s["name"] for s in styles if s["test"]] == ["LM3", "RM3"]
    ln = hwirl.highway.rule_policy("LN")
    assert ln.shape == (5000,) and set(np.unique(ln)) <= set(range(5))


def test_drive_is_seeded_and_its_pairs_follow_the_rule():
    a = hwirl.highway.drive("LN", 300, 4)
    b = hwirl.highway.drive(hwirl.highway.rule_policy("LN"), 300, 4)
    np.testing.assert_array_equal(a["states"], b["states"])
    assert a["summary"]["steps"] == 300 and a["summary"]["collisions"] == 0
    rule = hwirl.highway.rule_policy("LN")
    np.testing.assert_array_equal(a["actions"], rule[a["states"]])


def corridor(states, goal):
    """A corridor of `states` cells, actions left, stay, right (walls at both ends), the
    features one-hot of the cell a pair leads to, and the expert that walks to `goal` and
    stays: the only optimal policy for a reward on reaching `goal`."""
    actions = 3
    P = np.zeros((states * actions, states))
    for s in range(states):
        for a, step in enumerate((-1, 0, 1)):
            P[s * actions + a, min(max(s + step, 0), states - 1)] = 1.0
    phi = P.copy()  # the feature of a pair is the cell it leads to
    expert = np.array([2 if s < goal else 1 if s == goal else 0 for s in range(states)])
    return P, phi, expert


def test_learn_every_learner_on_a_small_mdp():
    # A known optimum: every learner must give back the expert's policy, and a learned
    # reward must make that policy optimal.
    states, goal, gamma = 7, 3, 0.9
    P, phi, expert = corridor(states, goal)
    demos = []
    for start in range(states):
        s, steps = start, []
        for _ in range(30):
            a = int(expert[s])
            steps.append((s, a))
            s = int(np.argmax(P[s * 3 + a]))
        demos.append(np.array(steps))
    for entry in hwirl.learners():
        out = hwirl.learn(P, None, phi, demos, gamma, learner=entry["name"], seed=1)
        assert out["learner"] == entry["name"] and out["policy"].shape == (states,)
        assert (out["reward"] is not None) == entry["learns_reward"]
        assert "iterations" in out["diagnostics"]
        np.testing.assert_array_equal(out["policy"], expert, err_msg=entry["name"])
        if entry["learns_reward"]:
            greedy, _, _ = numpy_value_iteration(P, out["reward"], gamma)
            np.testing.assert_array_equal(greedy, expert, err_msg=entry["name"])


def test_deep_maxent_takes_every_setting_of_its_section():
    # The skip connection, the priors and the stopping rules as `learn.deep_maxent.*`
    # names them; a bool setting takes a bool, not an integer.
    states, goal, gamma = 7, 3, 0.9
    P, phi, expert = corridor(states, goal)
    demos = [np.array([(s, int(expert[s])) for s in range(states)])]
    base = dict(learner="deep-maxent", seed=1, epochs=5)
    out = hwirl.learn(P, None, phi, demos, gamma, **base)
    changed = hwirl.learn(
        P, None, phi, demos, gamma, **base, skip=False, output_scale=0.5, l2=0.01,
        l2_per_demonstration=False, linear_l2=0.0, gradient_tolerance=0.0,
        last_epoch=np.bool_(True),
    )
    assert out["reward"].shape == changed["reward"].shape
    assert not np.array_equal(out["reward"], changed["reward"])
    # The starts: the skip connection at maxent's solution, the occupancy from the
    # demonstrations' first states (the one demonstration starts in state 0, the corridor's
    # start distribution is not only there).
    zero = dict(base, skip=True, output_scale=0.0)
    plain = hwirl.learn(P, None, phi, demos, gamma, **zero, maxent_start=False)
    started = hwirl.learn(P, None, phi, demos, gamma, **zero, maxent_start=True)
    assert not np.array_equal(plain["reward"], started["reward"])
    from_mdp = hwirl.learn(P, None, phi, demos, gamma, **base, empirical_start=False)
    from_demos = hwirl.learn(P, None, phi, demos, gamma, **base, empirical_start=True)
    assert not np.array_equal(from_mdp["reward"], from_demos["reward"])
    with pytest.raises(TypeError, match="maxent_start"):
        hwirl.learn(P, None, phi, demos, gamma, **base, maxent_start=0)
    # maxent takes the empirical start too.
    linear = hwirl.learn(P, None, phi, demos, gamma, learner="maxent")
    linear_from_demos = hwirl.learn(P, None, phi, demos, gamma, learner="maxent", empirical_start=True)
    assert not np.array_equal(linear["reward"], linear_from_demos["reward"])
    # And the feature-matching learners: their iterations' mu from the demonstrations' start.
    for other in ("projection", "max-margin", "mwal"):
        plain_run = hwirl.learn(P, None, phi, demos, gamma, learner=other)
        start_run = hwirl.learn(P, None, phi, demos, gamma, learner=other, empirical_start=True)
        assert plain_run["trace"] != start_run["trace"], other
    with pytest.raises(TypeError, match="skip"):
        hwirl.learn(P, None, phi, demos, gamma, **base, skip=1)
    with pytest.raises(ValueError, match="output_scale"):
        hwirl.learn(P, None, phi, demos, gamma, **base, output_scale=-1.0)


def test_pca_learning_on_the_highway_recovers_a_style():
    styles = [s["name"] for s in hwirl.highway.styles() if not s["test"]]
    basis = [demo(s, 10 + i) for i, s in enumerate(styles)]
    expert = demo("LA", 99)
    for importance in (False, True):
        out = hwirl.learn("highway", None, "pca", [expert], 0.999, basis=basis, importance=importance)
        assert out["d"] >= 1 and out["features"].shape == (25000, out["d"])
        similarity = np.mean(out["policy"] == hwirl.highway.rule_policy("LA"))
        assert similarity > 0.8, similarity
