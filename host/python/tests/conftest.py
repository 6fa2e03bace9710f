import os
import pathlib
import subprocess

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]


def run_cli(*args):
    """Run the hwirl CLI: $HWIRL_CLI if set (CI builds it once), else `cargo run --release`."""
    binary = os.environ.get("HWIRL_CLI")
    if binary:
        subprocess.run([binary, *args], check=True, stdout=subprocess.DEVNULL)
    else:
        subprocess.run(
            ["cargo", "run", "--release", "-q", "-p", "hwirl", "--", *args],
            cwd=ROOT, check=True, stdout=subprocess.DEVNULL,
        )


def random_mdp(states, actions, seed, successors=3):
    """A dense random MDP: each pair moves to `successors` random states."""
    rng = np.random.default_rng(seed)
    P = np.zeros((states * actions, states))
    for row in range(states * actions):
        targets = rng.choice(states, size=min(successors, states), replace=False)
        w = rng.random(len(targets)) + 0.1
        P[row, targets] = w / w.sum()
    return P


def numpy_value_iteration(P, r, gamma, tolerance=1e-12, max_sweeps=100_000):
    """Plain value iteration on dense arrays: V <- max_a r + gamma P V."""
    states = P.shape[1]
    actions = P.shape[0] // states
    v = np.zeros(states)
    for _ in range(max_sweeps):
        q = r + gamma * (P @ v)
        new = q.reshape(states, actions).max(axis=1)
        done = np.max(np.abs(new - v)) < tolerance * (1 - gamma) / (2 * gamma)
        v = new
        if done:
            break
    q = (r + gamma * (P @ v)).reshape(states, actions)
    return q.argmax(axis=1), v, q


@pytest.fixture
def mdp():
    return random_mdp(20, 3, seed=7)


def cli_path():
    """The hwirl binary for code that runs it itself: $HWIRL_CLI if set, else a release
    build (as run_cli's `cargo run --release`)."""
    binary = os.environ.get("HWIRL_CLI")
    if binary:
        return binary
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "hwirl"], cwd=ROOT, check=True)
    return str(ROOT / "target" / "release" / "hwirl")
