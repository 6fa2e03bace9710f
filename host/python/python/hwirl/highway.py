"""The paper's highway MDP: 5 lanes, 5000 states, 5 actions (steer to lane 0..4).

State ``(lane, d1, d2, d3)`` has index ``lane*1000 + d1*100 + d2*10 + d3``; pair index
``state*5 + action``. Traffic is given as ``(arrival, closing)``: three probabilities
each, for road lanes 1, 2, 3 (``None``: the documented defaults).
"""

from __future__ import annotations

from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native

#: Number of states, actions and state-action pairs.
STATES, ACTIONS, PAIRS = 5000, 5, 25000

Traffic = Optional[Tuple[Sequence[float], Sequence[float]]]


def _traffic(traffic: Traffic) -> Any:
    # The numbers are checked (types, then ranges) by the library.
    if traffic is None:
        return None
    try:
        arrival, closing = traffic
    except (TypeError, ValueError):
        raise ValueError("traffic must be (arrival, closing), three probabilities each") from None
    return arrival, closing


def transitions(traffic: Traffic = None) -> tuple[Any, np.ndarray]:
    """The highway's transitions and start distribution, ``(P, start)``.

    ``P`` is a ``scipy.sparse.csr_matrix`` of shape ``(25000, 5000)`` (at most 8
    successors a row), ``start`` a float64 array of 5000 entries. Needs scipy.
    """
    try:
        import scipy.sparse as sp
    except ImportError as e:  # pragma: no cover - scipy is an optional dependency
        raise ImportError("hwirl.highway.transitions needs scipy (pip install scipy)") from e
    indptr, indices, data, start = _native.highway_transitions(_traffic(traffic))
    return sp.csr_matrix((data, indices, indptr), shape=(PAIRS, STATES)), start


def mdp(traffic: Traffic = None) -> Any:
    """The highway MDP with ``traffic`` (e.g. fitted to a vehicle log by ``hwirl
    fit-traffic``), to pass as ``P`` to :func:`hwirl.solve`, :func:`hwirl.learn`,
    :func:`hwirl.occupancy` and :func:`hwirl.feature_expectations` where ``"highway"``
    (the default traffic) would go: the same factored solver and start distribution
    (so ``start`` must be ``None``).

    >>> P = mdp(([0.1, 0.2, 0.3], [0.4, 0.5, 0.6]))
    >>> policy, values, report = hwirl.solve(P, np.ones(PAIRS), 0.9)  # doctest: +SKIP
    """
    return _native.Mdp.highway(_traffic(traffic))


def styles() -> list[dict[str, Any]]:
    """The 19 driving styles of the paper's Table 1: ``name``, ``description``, ``home``
    lane and whether it is a held-out ``test`` style (LM3, RM3)."""
    return _native.styles()


def rule_policy(name: str) -> np.ndarray:
    """A style's rule as a policy table: one action (int64) per highway state."""
    return _native.rule_policy(str(name))


def state_components(state: int) -> tuple[int, int, int, int]:
    """``(lane, d1, d2, d3)`` of a state index."""
    return _native.state_components(state)


def drive(
    policy: Union[str, Any],
    steps: int = 1200,
    seed: int = 1,
    *,
    noise: float = 0.0,
    traffic: Traffic = None,
) -> dict[str, Any]:
    """Drive a policy on the seeded simulator (the same drive as ``hwirl drive``).

    Args:
        policy: a style name or one action per state (5000 integers).
        steps: the number of steps, an integer in ``1..=5_000_000`` (the limit of
            ``hwirl drive --steps``).
        seed: the traffic seed, an integer in ``0..2**64``.
        noise: probability of a random action at each step.

    Returns:
        dict with ``states`` and ``actions`` (int64, one per step: the state the ego was
        in and the action it took, so ``zip(states, actions)`` is a demonstration for
        :func:`hwirl.learn`) and ``summary`` (steps, collisions, rates, lane fractions).
    """
    if isinstance(policy, str):
        table = rule_policy(policy)
    else:
        from . import _actions

        table = _actions("policy", policy, STATES)
    return _native.drive(table, steps, seed, noise, _traffic(traffic))


def demonstration(policy: Union[str, Any], steps: int = 1200, seed: int = 1, *, noise: float = 0.0) -> np.ndarray:
    """A drive as one episode for :func:`hwirl.learn`: int64 array of shape (steps, 2)."""
    d = drive(policy, steps, seed, noise=noise)
    return np.stack([d["states"], d["actions"]], axis=1)
