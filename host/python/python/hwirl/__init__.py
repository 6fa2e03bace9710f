"""hwirl from Python: numpy in, numpy out.

The same Rust library as the ``hwirl`` command (value iteration, occupancies, the IRL
learners of its registry, the highway and the paper's experiment), called directly: no
CSV files, no processes. Long calls release the GIL.

Tabular MDPs are given as a transition matrix ``P`` of shape ``(S*A, S)`` whose row
``state*A + action`` is the distribution of the next state (a dense numpy array or any
``scipy.sparse`` matrix), and ``A`` is the number of actions: ``P.shape[0] // P.shape[1]``.
``P`` may also be the string ``"highway"``: the built-in highway MDP with its factored
solver (5000 states, 5 actions).

Bad shapes and values raise ``ValueError`` with the library's one-line messages.

>>> import numpy as np, hwirl
>>> P = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, 1.0]])  # 2 states, 2 actions
>>> policy, values, report = hwirl.solve(P, np.array([0.0, 1.0, 0.0, 1.0]), 0.9)
>>> policy.tolist(), report["converged"]
([1, 1], True)
"""

from __future__ import annotations

import os
import tempfile
from typing import Any, Mapping, Sequence, Union

import numpy as np

from . import _native
from . import highway, image

__all__ = [
    "solve",
    "occupancy",
    "feature_expectations",
    "learn",
    "learners",
    "reproduce",
    "highway",
    "image",
    "GapGrid",
]

#: Default sup-norm tolerance of :func:`solve`, relative to the reward's value scale
#: ``max|r| / (1 - gamma)`` (the values end within ``SOLVE_TOLERANCE * max|r| / (1 - gamma)``
#: of the optimal ones, whatever the reward's units): ``hwirl solve``'s ``--tolerance`` default.
SOLVE_TOLERANCE: float = _native.SOLVE_TOLERANCE
#: The core's quantizer of gaps in metres to the highway's grid distances ``0..=9``
#: (``hwirl_core::gap::GapGrid``; the same one ``hwirl import-log`` and the firmware use).
#: ``GapGrid(cell=10.0, range=80.0)``: a gap ``g`` (metres, ``None`` or NaN: no car) is
#: distance 0 when ``g <= 0`` (alongside), ``1 + floor(g / cell)`` (at most 8) when
#: ``0 < g < range``, else 9. ``.distance(gap)`` (a number, ``None`` or an array),
#: ``.state(lane, [g1, g2, g3])`` (a state index) and ``.states(lanes, gaps)`` (arrays).
#: Gaps are rounded to float32, the core's precision.
GapGrid = _native.GapGrid

#: Default L1 accuracy of :func:`occupancy`.
OCCUPANCY_TOLERANCE = 1e-10


def _mdp(P: Any, start: Any = None) -> _native.Mdp:
    """Check ``P`` (and ``start``) and build the native MDP."""
    if isinstance(P, _native.Mdp):
        return P
    if isinstance(P, str):
        if P != "highway":
            raise ValueError(f'P must be an array, a scipy.sparse matrix or "highway", got {P!r}')
        return _native.Mdp.highway()
    if hasattr(P, "tocsr") and hasattr(P, "nnz"):  # scipy.sparse, matrix or array
        if len(P.shape) != 2:
            raise ValueError(f"P must have shape (S*A, S), got {P.shape}")
        # The budget of an MDP, on the shape alone, before anything of its size is made.
        _native.Mdp.shape(*P.shape)
        csr = P.tocsr(copy=True)
        csr.sum_duplicates()
        csr.eliminate_zeros()
        rows, states = csr.shape
        indptr, indices = csr.indptr, csr.indices
        data = np.asarray(csr.data, dtype=np.float64)
    else:
        dense = np.asarray(P)
        if dense.ndim != 2:
            raise ValueError(f"P must have shape (S*A, S), got {dense.shape}")
        if not (np.issubdtype(dense.dtype, np.floating) or np.issubdtype(dense.dtype, np.integer)):
            raise ValueError(f"P must hold real numbers, got dtype {dense.dtype}")
        _native.Mdp.shape(*dense.shape)
        dense = dense.astype(np.float64, copy=False)
        rows, states = dense.shape
        r, c = np.nonzero(dense)  # row-major order: CSR directly
        indptr = np.zeros(rows + 1, dtype=np.int64)
        np.cumsum(np.bincount(r, minlength=rows), out=indptr[1:])
        indices, data = c, dense[r, c]
    states, actions = _native.Mdp.shape(rows, states)
    if start is None:
        start_v = np.full(states, 1.0 / states)
    else:
        start_v = _vector("start", start, states)
    return _native.Mdp.sparse(
        states,
        actions,
        np.ascontiguousarray(indptr, dtype=np.int64),
        np.ascontiguousarray(indices, dtype=np.int64),
        np.ascontiguousarray(data, dtype=np.float64),
        start_v,
    )


def _vector(name: str, x: Any, n: int | None = None) -> np.ndarray:
    """A 1-D float64 array (converted from any real dtype), of length ``n`` if given."""
    a = np.asarray(x)
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer) or a.dtype == bool):
        raise ValueError(f"{name} must hold real numbers, got dtype {a.dtype}")
    a = np.ascontiguousarray(a, dtype=np.float64)
    if a.ndim != 1 or (n is not None and a.shape[0] != n):
        want = f"({n},)" if n is not None else "1-D"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    return a


def _actions(name: str, x: Any, n: int) -> np.ndarray:
    """A 1-D int64 array of ``n`` integers (integral floats are accepted)."""
    a = np.asarray(x)
    if a.ndim != 1 or a.shape[0] != n:
        raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
    if np.issubdtype(a.dtype, np.floating):
        if not np.all(np.isfinite(a)) or not np.all(a == np.round(a)):
            raise ValueError(f"{name} must hold integers (actions), got non-integral values")
    elif not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"{name} must hold integers (actions), got dtype {a.dtype}")
    return np.ascontiguousarray(a, dtype=np.int64)


def _reward(r: Any, states: int, actions: int) -> np.ndarray:
    a = np.asarray(r)
    if a.ndim == 1 and a.shape[0] == states and a.shape[0] != states * actions:
        a = np.repeat(_vector("r", a), actions)
    elif a.ndim == 2 and a.shape == (states, actions):
        a = a.reshape(-1)
    return _vector("r", a, states * actions)


def _episodes(name: str, demos: Any) -> list[np.ndarray]:
    """Demonstrations as a list of (steps, 2) int64 arrays of (state, action)."""
    if isinstance(demos, np.ndarray) and demos.ndim == 2:
        demos = [demos]
    out = []
    for i, d in enumerate(demos):
        if isinstance(d, tuple) and len(d) == 2 and np.ndim(d[0]) == 1:
            d = np.stack([np.asarray(d[0]), np.asarray(d[1])], axis=1)
        a = np.asarray(d)
        if a.ndim != 2 or a.shape[1] != 2:
            raise ValueError(
                f"{name}[{i}] must be (states, actions) arrays or an array of shape (steps, 2), got shape {a.shape}"
            )
        if not np.issubdtype(a.dtype, np.integer):
            if np.issubdtype(a.dtype, np.floating) and np.all(a == np.round(a)):
                pass
            else:
                raise ValueError(f"{name}[{i}] must hold integers, got dtype {a.dtype}")
        out.append(np.ascontiguousarray(a, dtype=np.int64))
    return out


def solve(
    P: Any,
    r: Any,
    gamma: float,
    *,
    tolerance: float | None = None,
    method: str = "vi",
    max_sweeps: int = 10_000_000,
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Solve a tabular MDP for reward ``r`` by value or policy iteration (``method``).

    Args:
        P: transitions of shape ``(S*A, S)`` (dense or scipy.sparse), or ``"highway"``.
        r: the reward per pair, shape ``(S*A,)`` (or ``(S, A)``), or per state ``(S,)``
            (the same for every action).
        gamma: the discount, in ``[0, 1)``.
        tolerance: sup-norm bound on the values' error, in reward units. Default ``None``:
            :data:`SOLVE_TOLERANCE` times the value scale ``max|r| / (1 - gamma)``, as
            ``hwirl solve``'s default ``--tolerance``; ``report["tolerance"]`` is the bound
            used, in reward units.
        method: ``"vi"`` (value iteration, MacQueen bounds) or ``"pi"`` (policy iteration:
            BiCGSTAB policy evaluation, modified policy iteration when it stalls, value
            iteration when it stops making progress; the same error-bound report).
        max_sweeps: sweep cap; ``report["converged"]`` says whether the tolerance was met.
            A solve stopped by the cap still returns values within ``report["error_bound"]``
            of the optimal ones.

    Raises:
        ValueError: for a bad setting or input, among them a reward whose value scale
            ``max|r| / (1 - gamma)`` is above 1e100 (rescale it).

    Returns:
        ``(policy, values, report)``: the greedy policy (int64, ``S``; ties to the lowest
        action), the values (float64, ``S``), and a dict with ``sweeps``, ``error_bound``,
        ``converged``, ``tolerance``, ``solver`` and ``q`` (float64, ``S*A``).
    """
    if method not in ("vi", "pi"):
        raise ValueError(f'unknown method {method!r}: "vi" or "pi"')
    mdp = _mdp(P)
    rv = _reward(r, mdp.states, mdp.actions)
    policy, values, q, report = _native.solve(mdp, rv, gamma, tolerance, max_sweeps, method)
    report["q"] = q
    return policy, values, report


def occupancy(
    P: Any,
    policy: Any,
    start: Any,
    gamma: float,
    *,
    tolerance: float = OCCUPANCY_TOLERANCE,
) -> np.ndarray:
    """The exact normalized discounted state-action occupancy ``zeta`` of a policy.

    ``zeta(s, a) = (1 - gamma) sum_t gamma^t Pr(s_t = s, a_t = a)`` from the start
    distribution ``start`` (shape ``(S,)``; ``None`` for the highway's own).

    Args:
        policy: one action per state (int, shape ``(S,)``), or a stochastic policy
            ``pi(a | s)`` of shape ``(S, A)`` whose rows sum to 1.

    Returns:
        ``zeta``, float64 of shape ``(S*A,)``, summing to 1.
    """
    if isinstance(P, (str, _native.Mdp)) and start is not None:
        raise ValueError("the highway has its own start distribution: pass start=None")
    mdp = _mdp(P, start)
    pol = np.asarray(policy)
    if pol.ndim == 2:
        if pol.shape != (mdp.states, mdp.actions):
            raise ValueError(f"a stochastic policy must have shape ({mdp.states}, {mdp.actions}), got {pol.shape}")
        stochastic = _vector("policy", pol.reshape(-1))
        return _native.occupancy(mdp, gamma, tolerance, stochastic=stochastic)
    return _native.occupancy(mdp, gamma, tolerance, policy=_actions("policy", pol, mdp.states))


def feature_expectations(
    features: Any,
    gamma: float,
    *,
    demos: Any = None,
    P: Any = None,
    policy: Any = None,
    start: Any = None,
) -> np.ndarray:
    """Feature expectations ``mu = phi^T zeta`` (shape ``(k,)``).

    Either of demonstrations (``demos``: a list of episodes, each ``(states, actions)``
    arrays or an int array of shape ``(steps, 2)``; each visit at time ``t`` weighs
    ``gamma^t``), or of a policy on an MDP (``P``, ``policy``, ``start``, through
    :func:`occupancy`).

    Args:
        features: ``phi``, float of shape ``(S*A, k)``.
    """
    phi = np.asarray(features)
    if phi.ndim != 2:
        raise ValueError(f"features must have shape (S*A, k), got {phi.shape}")
    phi = np.ascontiguousarray(phi, dtype=np.float64)
    if (demos is None) == (policy is None):
        raise ValueError("give either demos or P and policy")
    if demos is not None:
        if P is None:
            raise ValueError("demos need P (or the number of states and actions it gives)")
        mdp = _mdp(P)
        zeta = _native.empirical(mdp.states, mdp.actions, _episodes("demos", demos), gamma)
    else:
        zeta = occupancy(P, policy, start, gamma)
    return _native.expectation(phi, zeta)


def learners() -> list[dict[str, Any]]:
    """The learner registry: ``name``, ``summary`` and ``learns_reward`` of each learner."""
    return [
        {"name": n, "summary": s, "learns_reward": r} for n, s, r in _native.learners()
    ]


def learn(
    P: Any,
    start: Any,
    features: Any,
    demos: Any,
    gamma: float,
    *,
    learner: str = "projection",
    importance: bool = False,
    basis: Any = None,
    seed: int = 0,
    variance_share: float = 0.999,
    **settings: Any,
) -> dict[str, Any]:
    """Learn a policy (and a reward, where the learner has one) from demonstrations.

    Args:
        P: transitions ``(S*A, S)``, ``"highway"`` or :func:`hwirl.highway.mdp`'s highway
            with other traffic (for both ``start`` must be ``None``).
        start: the start distribution, shape ``(S,)`` (``None``: uniform).
        features: ``phi`` of shape ``(S*A, k)``, or ``"pca"``: the paper's abstract
            features, the principal components of the zetas of the ``basis``
            demonstrations keeping ``variance_share`` of the eigenvalue sum.
        demos: the expert's episodes (each ``(states, actions)`` arrays or an int array of
            shape ``(steps, 2)``).
        learner: any name of :func:`learners` (``projection``, ``max-margin``, ``maxent``,
            ``mwal``, ``bc``).
        importance: the paper's importance rating (scale each PCA feature by
            ``sqrt(eigenvalue)``); only with ``features="pca"``.
        basis: the basis episodes for ``features="pca"`` (at least two).
        seed: seed of the learner's random choices.
        **settings: the learner's own settings, e.g. ``epsilon``, ``max_iterations``,
            ``vi_tolerance``, ``occupancy_tolerance`` (projection, max-margin, bc);
            ``gradient_tolerance``, ``l2``, ... (maxent); ``iterations``, ``beta`` (mwal).

    Returns:
        dict with ``policy`` (int64, ``S``), ``reward`` (float64 ``S*A`` or ``None``),
        ``w`` (weights or ``None``), ``mu_e``, ``features`` (the ``(S*A, k)`` matrix
        used), ``diagnostics`` (iterations, convergence, distance, sweeps), ``trace``
        (the learner's records), ``learner``, and for PCA ``d`` and ``eigenvalues``.
    """
    if isinstance(P, (str, _native.Mdp)) and start is not None:
        raise ValueError("the highway has its own start distribution: pass start=None")
    mdp = _mdp(P, start)
    eps = _episodes("demos", demos)
    kwargs: dict[str, Any] = dict(importance=bool(importance), seed=seed, settings=settings)
    if isinstance(features, str):
        if features != "pca":
            raise ValueError(f'features must be an array or "pca", got {features!r}')
        if basis is None:
            raise ValueError('features="pca" needs basis demonstrations (basis=[...])')
        kwargs["basis"] = _episodes("basis", basis)
        kwargs["variance_share"] = variance_share
    else:
        if basis is not None:
            raise ValueError('basis demonstrations are only used with features="pca"')
        phi = np.asarray(features)
        if phi.ndim != 2:
            raise ValueError(f"features must have shape (S*A, k), got {phi.shape}")
        kwargs["features"] = np.ascontiguousarray(phi, dtype=np.float64)
    return _native.learn(mdp, eps, gamma, str(learner), **kwargs)


#: Older keyword names of :func:`reproduce` and the configuration key each one sets.
_REPRODUCE_ALIASES = {
    "noise": "demo_noise",
    "variance_share": "pca.variance_share",
    "strips": "output.strips",
    "images": "output.images",
}


def _toml_value(value: Any) -> str:
    """A Python value as a TOML value (what ``--set KEY=VALUE`` takes after the ``=``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, (str, os.PathLike)):
        text = os.fspath(value)
        return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise ValueError(f"cannot write {value!r} as a setting")


def _settings(prefix: str, values: Mapping[str, Any]) -> list[str]:
    """``KEY=VALUE`` overrides of a (nested) mapping of settings, keys dotted."""
    sets = []
    for name, value in values.items():
        key = f"{prefix}{_REPRODUCE_ALIASES.get(name, name) if not prefix else name}"
        if isinstance(value, Mapping):
            sets.extend(_settings(f"{key}.", value))
        else:
            sets.append(f"{key}={_toml_value(value)}")
    return sets


def reproduce(config: Mapping[str, Any] | str | os.PathLike | None = None, **overrides: Any) -> dict[str, Any]:
    """Run the paper's experiment, as ``hwirl reproduce``, and return its report.

    The returned dict is exactly what ``report.json`` holds. ``config`` is a configuration
    file (a path to TOML, such as the ``config.toml`` every run writes) or a dict of
    settings; keyword arguments override it. Settings are the keys of ``config.toml``
    (``seed``, ``seeds``, ``gamma``, ``demo_steps``, ``demos_per_style``, ``demo_noise``,
    ``eval_steps``, ``test_styles``, ``learner``, ``traffic={"p": [...], "v": [...]}``,
    ``pca``, ``learn``, ``output``; nested dicts or dotted names such as
    ``**{"learn.irl.epsilon": 0.02}``), with the older names ``noise`` (``demo_noise``),
    ``variance_share`` (``pca.variance_share``), ``strips`` and ``images``
    (``output.*``); besides them ``out`` (a temporary folder, removed afterwards, unless
    given) and ``key`` (the signing key file). Unlike the command, strips are off unless
    asked for (this module draws no figures). Unknown keys and values out of range raise
    ``ValueError`` naming the key.
    """
    path = None
    settings: dict[str, Any] = {"strips": False}
    if isinstance(config, (str, os.PathLike)):
        # Read by the library as `--config` reads it: a regular file of at most 64 KiB.
        path = os.fspath(config)
        settings = {}
    elif config is not None:
        settings.update(config)
    settings.update(overrides)
    out = settings.pop("out", None)
    key = settings.pop("key", None)
    sets = _settings("", settings)
    key = None if key is None else os.fspath(key)
    if out is not None:
        return _native.reproduce(os.fspath(out), path, sets, key)
    with tempfile.TemporaryDirectory(prefix="hwirl-reproduce-") as tmp:
        return _native.reproduce(tmp, path, sets, key)
