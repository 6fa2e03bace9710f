import numpy as np
import pytest

import hwirl


def test_an_unknown_method_is_refused(mdp):
    with pytest.raises(ValueError, match="unknown method"):
        hwirl.solve(mdp, np.zeros(60), 0.9, method="newton")


@pytest.mark.parametrize(
    "P, r, gamma, message",
    [
        (np.zeros((6, 4)), np.zeros(6), 0.9, r"shape \(S\*A, S\)"),
        (np.ones((4, 2)), np.zeros(4), 0.9, "probabilities sum to 2"),
        (np.full((4, 2), 0.5), np.zeros(5), 0.9, "must have shape"),
        (np.full((4, 2), 0.5), np.zeros(4), 1.0, r"gamma must be in \[0, 1\)"),
        (np.full((4, 2), 0.5), np.array([0, np.nan, 0, 0]), 0.9, "not finite"),
        (np.array([[1.5, -0.5], [0.5, 0.5]]), np.zeros(2), 0.9, "negative"),
        (np.full((4, 2), 0.5), np.array(["a", "b", "c", "d"]), 0.9, "real numbers"),
        (np.zeros(3), np.zeros(3), 0.9, "shape"),
        ("gridworld", np.zeros(3), 0.9, "highway"),
    ],
)
def test_bad_inputs_raise_value_error(P, r, gamma, message):
    with pytest.raises(ValueError, match=message):
        hwirl.solve(P, r, gamma)


def test_bad_policies_and_demos_are_refused(mdp):
    start = np.full(20, 0.05)
    with pytest.raises(ValueError, match="not an action"):
        hwirl.occupancy(mdp, np.full(20, 3), start, 0.9)
    with pytest.raises(ValueError, match="not an action"):
        hwirl.occupancy(mdp, np.full(20, -1), start, 0.9)
    with pytest.raises(ValueError, match="shape"):
        hwirl.occupancy(mdp, np.zeros(19, dtype=int), start, 0.9)
    with pytest.raises(ValueError, match="start distribution"):
        hwirl.occupancy(mdp, np.zeros(20, dtype=int), np.full(20, 0.1), 0.9)
    with pytest.raises(ValueError, match="integers"):
        hwirl.occupancy(mdp, np.full(20, 0.5), start, 0.9)
    phi = np.ones((60, 2))
    with pytest.raises(ValueError, match="is not a state in 0..20"):
        hwirl.learn(mdp, None, phi, [np.array([[20, 0]])], 0.9)
    with pytest.raises(ValueError, match="is not a state"):
        hwirl.learn(mdp, None, phi, [np.array([[0, 3]])], 0.9)
    with pytest.raises(ValueError, match="unknown learner `nope`"):
        hwirl.learn(mdp, None, phi, [np.array([[0, 0]])], 0.9, learner="nope")
    with pytest.raises(ValueError, match="unknown setting `bogus`"):
        hwirl.learn(mdp, None, phi, [np.array([[0, 0]])], 0.9, bogus=1)
    with pytest.raises(ValueError, match="features must have shape"):
        hwirl.learn(mdp, None, np.ones((59, 2)), [np.array([[0, 0]])], 0.9)
    with pytest.raises(ValueError, match="basis"):
        hwirl.learn(mdp, None, "pca", [np.array([[0, 0]])], 0.9)
    with pytest.raises(ValueError, match="at least 2 samples"):
        hwirl.learn(mdp, None, "pca", [np.array([[0, 0]])], 0.9, basis=[np.array([[1, 1]])])


def test_highway_errors():
    with pytest.raises(ValueError, match="unknown style `XX`"):
        hwirl.highway.rule_policy("XX")
    with pytest.raises(ValueError, match="shape"):
        hwirl.highway.drive(np.zeros(10, dtype=int), 10, 1)
    with pytest.raises(ValueError, match="traffic"):
        hwirl.highway.transitions(traffic=([0.1], [0.2]))
    with pytest.raises(ValueError):
        hwirl.highway.transitions(traffic=([1.5, 0.1, 0.1], [0.2, 0.2, 0.2]))
    with pytest.raises(ValueError, match="seeds: must be in 1..=1000, got 0"):
        hwirl.reproduce(seeds=0)
    with pytest.raises(ValueError, match="colour: unknown field"):
        hwirl.reproduce(colour="red")
    with pytest.raises(ValueError, match=r"gamma: must be in \[0, 1\)"):
        hwirl.reproduce(gamma=1.0)
