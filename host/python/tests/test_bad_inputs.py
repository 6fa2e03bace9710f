"""The bad-inputs matrix of the Python API, as host/tests/bad_inputs.rs is the CLI's.

Every public function x the input classes NaN, inf, negative, overflow, wrong type,
wrong shape, huge and empty: each case raises one ``ValueError`` or ``TypeError`` with a
one-line message, within 2 s, and never aborts the interpreter. The cases run in a child
interpreter under a 1 GiB address-space limit (``RLIMIT_AS``), so that a case that tried
to allocate gigabytes fails as an abort of the child instead of taking the machine's
memory, and the rest of the suite runs without the limit.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

#: The address-space limit of the child that runs the cases.
LIMIT = 1 << 30
#: The longest a case may take before it raises, seconds.
SECONDS = 2.0

# The cases, as Python source run in the child: `name: expression`. Setup names: P (2
# states x 2 actions), r, start, phi, demos, policy (highway), path helpers.
CASES = {
    # hwirl.solve
    "solve/nan/r": "hwirl.solve(P, [nan, 0, 0, 0], 0.9)",
    "solve/inf/r": "hwirl.solve(P, [inf, 0, 0, 0], 0.9)",
    "solve/nan/P": "hwirl.solve(np.array([[nan, 1], [0, 1], [1, 0], [0, 1]]), r, 0.9)",
    "solve/nan/gamma": "hwirl.solve(P, r, nan)",
    "solve/inf/gamma": "hwirl.solve(P, r, inf)",
    "solve/nan/tolerance": "hwirl.solve(P, r, 0.9, tolerance=nan)",
    "solve/inf/tolerance": "hwirl.solve(P, r, 0.9, tolerance=inf)",
    "solve/negative/gamma": "hwirl.solve(P, r, -0.1)",
    "solve/negative/tolerance": "hwirl.solve(P, r, 0.9, tolerance=-1e-9)",
    "solve/negative/max_sweeps": "hwirl.solve(P, r, 0.9, max_sweeps=-1)",
    "solve/negative/P": "hwirl.solve(np.array([[1.5, -0.5], [0, 1], [1, 0], [0, 1]]), r, 0.9)",
    "solve/overflow/max_sweeps": "hwirl.solve(P, r, 0.9, max_sweeps=10**30)",
    "solve/overflow/gamma": "hwirl.solve(P, r, 10**400)",
    "solve/type/gamma": "hwirl.solve(P, r, '0.9')",
    "solve/type/max_sweeps": "hwirl.solve(P, r, 0.9, max_sweeps=2.5)",
    "solve/type/bool_max_sweeps": "hwirl.solve(P, r, 0.9, max_sweeps=True)",
    "solve/type/P": "hwirl.solve(np.array([['a', 'b']]), r, 0.9)",
    "solve/type/r": "hwirl.solve(P, ['a', 'b', 'c', 'd'], 0.9)",
    "solve/shape/r": "hwirl.solve(P, [0, 0, 0], 0.9)",
    "solve/shape/P": "hwirl.solve(np.zeros((3, 2)), [0, 0, 0], 0.9)",
    "solve/shape/P3": "hwirl.solve(np.zeros((2, 2, 2)), r, 0.9)",
    "solve/huge/sparse": "hwirl.solve(sp.coo_matrix((10**8, 10**8)), r, 0.9)",
    "solve/huge/sparse_1e9": "hwirl.solve(sp.coo_matrix((10**9, 10**9)), r, 0.9)",
    "solve/huge/actions": "hwirl.solve(sp.coo_matrix((300 * 2, 2)), r, 0.9)",
    "solve/empty/P": "hwirl.solve(np.zeros((0, 0)), [], 0.9)",
    "solve/empty/r": "hwirl.solve(P, [], 0.9)",
    # hwirl.occupancy
    "occupancy/nan/gamma": "hwirl.occupancy(P, [0, 1], start, nan)",
    "occupancy/nan/policy": "hwirl.occupancy(P, [nan, 1], start, 0.9)",
    "occupancy/nan/start": "hwirl.occupancy(P, [0, 1], [nan, 0.5], 0.9)",
    "occupancy/nan/tolerance": "hwirl.occupancy(P, [0, 1], start, 0.9, tolerance=nan)",
    "occupancy/nan/stochastic": "hwirl.occupancy(P, [[nan, 1], [0.5, 0.5]], start, 0.9)",
    "occupancy/inf/gamma": "hwirl.occupancy(P, [0, 1], start, inf)",
    "occupancy/inf/start": "hwirl.occupancy(P, [0, 1], [inf, 0.5], 0.9)",
    "occupancy/negative/policy": "hwirl.occupancy(P, [-1, 1], start, 0.9)",
    "occupancy/negative/start": "hwirl.occupancy(P, [0, 1], [1.5, -0.5], 0.9)",
    "occupancy/negative/stochastic": "hwirl.occupancy(P, [[1.5, -0.5], [0.5, 0.5]], start, 0.9)",
    "occupancy/overflow/policy": "hwirl.occupancy(P, [2**70, 1], start, 0.9)",
    "occupancy/overflow/tolerance": "hwirl.occupancy(P, [0, 1], start, 0.9, tolerance=10**400)",
    "occupancy/type/policy": "hwirl.occupancy(P, ['a', 'b'], start, 0.9)",
    "occupancy/type/gamma": "hwirl.occupancy(P, [0, 1], start, '0.9')",
    "occupancy/shape/policy": "hwirl.occupancy(P, [0, 1, 1], start, 0.9)",
    "occupancy/shape/start": "hwirl.occupancy(P, [0, 1], [1.0], 0.9)",
    "occupancy/huge/policy": "hwirl.occupancy(P, [0, 10**6], start, 0.9)",
    "occupancy/empty/policy": "hwirl.occupancy(P, [], start, 0.9)",
    # hwirl.feature_expectations
    "features/nan/gamma": "hwirl.feature_expectations(phi, nan, demos=demos, P=P)",
    "features/inf/gamma": "hwirl.feature_expectations(phi, inf, demos=demos, P=P)",
    "features/negative/demos": "hwirl.feature_expectations(phi, 0.9, demos=[np.array([[-1, 0]])], P=P)",
    "features/overflow/demos": "hwirl.feature_expectations(phi, 0.9, demos=[np.array([[2**70, 0]])], P=P)",
    "features/type/features": "hwirl.feature_expectations('phi', 0.9, demos=demos, P=P)",
    "features/type/gamma": "hwirl.feature_expectations(phi, '0.9', demos=demos, P=P)",
    "features/shape/features": "hwirl.feature_expectations(np.zeros((3, 2)), 0.9, demos=demos, P=P)",
    "features/shape/demos": "hwirl.feature_expectations(phi, 0.9, demos=[np.zeros((3, 3), int)], P=P)",
    "features/huge/demos": "hwirl.feature_expectations(phi, 0.9, demos=[np.array([[10**6, 0]])], P=P)",
    "features/empty/demos": "hwirl.feature_expectations(phi, 0.9, P=P)",
    # hwirl.learn
    "learn/nan/gamma": "hwirl.learn(P, start, phi, demos, nan)",
    "learn/nan/occupancy_tolerance": "hwirl.learn(P, start, phi, demos, 0.9, occupancy_tolerance=nan)",
    "learn/nan/soft_vi_tolerance": "hwirl.learn(P, start, phi, demos, 0.9, learner='maxent', soft_vi_tolerance=nan)",
    "learn/nan/variance_share": "hwirl.learn(P, start, 'pca', demos, 0.9, basis=demos * 3, variance_share=nan)",
    "learn/inf/l2": "hwirl.learn(P, start, phi, demos, 0.9, learner='maxent', l2=inf)",
    "learn/inf/epsilon": "hwirl.learn(P, start, phi, demos, 0.9, epsilon=inf)",
    "learn/negative/seed": "hwirl.learn(P, start, phi, demos, 0.9, seed=-1)",
    "learn/negative/vi_tolerance": "hwirl.learn(P, start, phi, demos, 0.9, vi_tolerance=-1.0)",
    "learn/negative/max_iterations": "hwirl.learn(P, start, phi, demos, 0.9, max_iterations=-1)",
    "learn/zero/max_iterations": "hwirl.learn(P, start, phi, demos, 0.9, max_iterations=0)",
    "learn/zero/gradient_tolerance": "hwirl.learn(P, start, phi, demos, 0.9, learner='maxent', gradient_tolerance=0.0)",
    "learn/zero/mwal_iterations": "hwirl.learn(P, start, phi, demos, 0.9, learner='mwal', iterations=0)",
    "learn/overflow/seed": "hwirl.learn(P, start, phi, demos, 0.9, seed=2**70)",
    "learn/overflow/max_iterations": "hwirl.learn(P, start, phi, demos, 0.9, max_iterations=10**30)",
    "learn/type/max_iterations": "hwirl.learn(P, start, phi, demos, 0.9, max_iterations=2.5)",
    "learn/type/epsilon": "hwirl.learn(P, start, phi, demos, 0.9, epsilon='0.1')",
    "learn/type/seed": "hwirl.learn(P, start, phi, demos, 0.9, seed=1.5)",
    "learn/type/setting": "hwirl.learn(P, start, phi, demos, 0.9, epsilonn=0.1)",
    "learn/type/learner": "hwirl.learn(P, start, phi, demos, 0.9, learner='qlearning')",
    "learn/shape/features": "hwirl.learn(P, start, np.zeros((3, 2)), demos, 0.9)",
    "learn/shape/demos": "hwirl.learn(P, start, phi, [np.zeros((2, 3), int)], 0.9)",
    "learn/huge/demos": "hwirl.learn(P, start, phi, [np.array([[0, 10**6]])], 0.9)",
    "learn/empty/demos": "hwirl.learn(P, start, phi, [], 0.9)",
    "learn/empty/basis": "hwirl.learn(P, start, 'pca', demos, 0.9, basis=[])",
    # hwirl.reproduce
    "reproduce/nan/gamma": "hwirl.reproduce(gamma=nan)",
    "reproduce/inf/demo_noise": "hwirl.reproduce(demo_noise=inf)",
    "reproduce/negative/demo_steps": "hwirl.reproduce(demo_steps=-1)",
    "reproduce/overflow/seeds": "hwirl.reproduce(seeds=10**30)",
    "reproduce/overflow/seed": "hwirl.reproduce(seed=2**70)",
    "reproduce/type/gamma": "hwirl.reproduce(gamma='0.9')",
    "reproduce/type/demo_steps": "hwirl.reproduce(demo_steps=4e9)",
    "reproduce/type/key": "hwirl.reproduce(gamma=object())",
    "reproduce/shape/traffic": "hwirl.reproduce(traffic={'p': [0.1, 0.2, 0.3, 0.4]})",
    "reproduce/huge/demo_steps": "hwirl.reproduce(demo_steps=4_000_000_000)",
    "reproduce/huge/demos_per_style": "hwirl.reproduce(demos_per_style=10**6)",
    "reproduce/huge/seeds": "hwirl.reproduce(seeds=1001)",
    "reproduce/huge/file": "hwirl.reproduce(big_file())",
    "reproduce/huge/dev_zero": "hwirl.reproduce('/dev/zero')",
    "reproduce/huge/fifo": "hwirl.reproduce(fifo())",
    "reproduce/empty/file": "hwirl.reproduce(empty_file())",
    "reproduce/empty/folder": "hwirl.reproduce(tmp)",
    # hwirl.highway
    "transitions/nan/traffic": "hwirl.highway.transitions(([nan] * 3, [0.5] * 3))",
    "transitions/inf/traffic": "hwirl.highway.transitions(([inf] * 3, [0.5] * 3))",
    "transitions/negative/traffic": "hwirl.highway.transitions(([-0.1] * 3, [0.5] * 3))",
    "transitions/overflow/traffic": "hwirl.highway.transitions(([10**400] * 3, [0.5] * 3))",
    "transitions/type/traffic": "hwirl.highway.transitions((['0.1'] * 3, [0.5] * 3))",
    "transitions/type/str": "hwirl.highway.transitions(('abc', 'def'))",
    "transitions/shape/traffic": "hwirl.highway.transitions(([0.1], [0.5]))",
    "transitions/huge/traffic": "hwirl.highway.transitions(([0.1] * 15000, [0.5] * 15000))",
    "transitions/empty/traffic": "hwirl.highway.transitions(([], []))",
    "rule_policy/empty/name": "hwirl.highway.rule_policy('')",
    "rule_policy/type/name": "hwirl.highway.rule_policy(None)",
    "state_components/negative": "hwirl.highway.state_components(-1)",
    "state_components/overflow": "hwirl.highway.state_components(2**70)",
    "state_components/huge": "hwirl.highway.state_components(5000)",
    "state_components/nan": "hwirl.highway.state_components(nan)",
    "state_components/type": "hwirl.highway.state_components('1')",
    "drive/nan/noise": "hwirl.highway.drive('MN', 10, 1, noise=nan)",
    "drive/inf/noise": "hwirl.highway.drive('MN', 10, 1, noise=inf)",
    "drive/nan/steps": "hwirl.highway.drive('MN', nan)",
    "drive/negative/steps": "hwirl.highway.drive('MN', -1)",
    "drive/negative/seed": "hwirl.highway.drive('MN', 10, -1)",
    "drive/negative/noise": "hwirl.highway.drive('MN', 10, 1, noise=-0.1)",
    "drive/overflow/seed": "hwirl.highway.drive('MN', 10, 2**70)",
    "drive/overflow/steps": "hwirl.highway.drive('MN', 10**30)",
    "drive/type/steps": "hwirl.highway.drive('MN', 2.5)",
    "drive/type/noise": "hwirl.highway.drive('MN', 10, 1, noise='0.1')",
    "drive/type/policy": "hwirl.highway.drive(policy.astype(str), 10)",
    "drive/shape/policy": "hwirl.highway.drive(policy[:10], 10)",
    "drive/huge/steps": "hwirl.highway.drive('MN', 4_000_000_000)",
    "drive/huge/steps_float": "hwirl.highway.drive('MN', 4e9)",
    "drive/huge/action": "hwirl.highway.drive(policy + 7, 10)",
    "drive/empty/policy": "hwirl.highway.drive([], 10)",
    "drive/empty/steps": "hwirl.highway.drive('MN', 0)",
    "demonstration/huge/steps": "hwirl.highway.demonstration('MN', 4e9)",
    "demonstration/huge/steps_int": "hwirl.highway.demonstration('MN', 4 * 10**9)",
    "demonstration/negative/seed": "hwirl.highway.demonstration('MN', 10, -5)",
    # hwirl.image
    "export/nan/reward": "hwirl.image.export(policy, key, reward=[nan] * 25000)",
    "export/inf/reward": "hwirl.image.export(policy, key, reward=[inf] * 25000)",
    "export/negative/sequence": "hwirl.image.export(policy, key, sequence=-1)",
    "export/overflow/sequence": "hwirl.image.export(policy, key, sequence=2**32)",
    "export/type/sequence": "hwirl.image.export(policy, key, sequence=1.5)",
    "export/type/key": "hwirl.image.export(policy, 5)",
    "export/shape/reward": "hwirl.image.export(policy, key, reward=[0.0] * 3)",
    "export/huge/style": "hwirl.image.export(policy, key, style='x' * 100)",
    "export/empty/style": "hwirl.image.export(policy, key, style='')",
    "export/empty/key": "hwirl.image.export(policy, empty_file())",
    "inspect/type/data": "hwirl.image.inspect('not bytes')",
    "inspect/empty/key": "hwirl.image.inspect(b'', empty_file())",
    # hwirl.gym.HighwayEnv
    "env/nan/reward": "hwirl.gym.HighwayEnv([nan] * 25000)",
    "env/inf/reward": "hwirl.gym.HighwayEnv([inf] * 5000)",
    "env/negative/max_episode_steps": "hwirl.gym.HighwayEnv(max_episode_steps=-1)",
    "env/shape/reward": "hwirl.gym.HighwayEnv([0.0] * 7)",
    "env/type/traffic": "hwirl.gym.HighwayEnv(traffic=(['a'] * 3, [0.5] * 3)).reset(seed=1)",
    "env/empty/reward": "hwirl.gym.HighwayEnv([])",
    "reset/overflow/seed": "hwirl.gym.HighwayEnv().reset(seed=2**64)",
    "reset/negative/seed": "hwirl.gym.HighwayEnv().reset(seed=-1)",
    "reset/type/seed": "hwirl.gym.HighwayEnv().reset(seed=2.5)",
    "step/type/float": "started().step(2.7)",
    "step/type/bool": "started().step(True)",
    "step/type/str": "started().step('1')",
    "step/nan/action": "started().step(nan)",
    "step/negative/action": "started().step(-1)",
    "step/huge/action": "started().step(5)",
    "step/overflow/action": "started().step(2**70)",
}

CHILD = textwrap.dedent(
    """
    import json, os, resource, sys, tempfile, time
    resource.setrlimit(resource.RLIMIT_AS, ({limit}, {limit}))
    import numpy as np
    import scipy.sparse as sp
    import hwirl, hwirl.gym, hwirl.highway, hwirl.image
    nan, inf = float("nan"), float("inf")
    P = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0], [1.0, 0.0]])
    r = np.zeros(4)
    start = np.array([0.5, 0.5])
    phi = np.eye(4)
    demos = [np.array([[0, 1], [1, 0], [0, 1]])]
    policy = hwirl.highway.rule_policy("MN")
    tmp = tempfile.mkdtemp()
    key = os.path.join(tmp, "missing.pem")
    def big_file():
        path = os.path.join(tmp, "big.toml")
        with open(path, "w") as f:
            f.write("# padding\\n" * 1_000_000 + "gamma = 0.9\\n")
        return path
    def empty_file():
        path = os.path.join(tmp, "empty")
        open(path, "w").close()
        return path
    def fifo():
        path = os.path.join(tmp, "fifo")
        if not os.path.exists(path):
            os.mkfifo(path)
        return path
    def started():
        env = hwirl.gym.HighwayEnv()
        env.reset(seed=1)
        return env
    cases = json.loads(sys.stdin.read())
    for name, source in cases.items():
        print(json.dumps({{"start": name}}), flush=True)
        t = time.monotonic()
        try:
            eval(source)
            result = {{"name": name, "raised": None}}
        except Exception as e:
            result = {{"name": name, "raised": type(e).__name__, "message": str(e)}}
        result["seconds"] = time.monotonic() - t
        print(json.dumps(result), flush=True)
    """
).format(limit=LIMIT)


@pytest.fixture(scope="module")
def results():
    """Run every case in one child under the address-space limit; its results by name
    (a case the child died in, or never reached, is missing)."""
    done = subprocess.run(
        [sys.executable, "-c", CHILD],
        input=json.dumps(CASES),
        capture_output=True,
        text=True,
        timeout=60 + SECONDS * len(CASES),
    )
    out, last = {}, None
    for line in done.stdout.splitlines():
        record = json.loads(line)
        if "start" in record:
            last = record["start"]
        else:
            out[record["name"]] = record
    return out, last, done.returncode, done.stderr[-2000:]


@pytest.mark.parametrize("name", list(CASES))
def test_a_bad_input_raises_one_value_or_type_error_line(results, name):
    out, last, code, stderr = results
    assert name in out, (
        f"the child died (exit {code}) in case {last!r} before {name!r} finished: {stderr}"
    )
    case = out[name]
    assert case["raised"] in ("ValueError", "TypeError"), (
        f"{CASES[name]} raised {case['raised']}: {case.get('message')}"
    )
    message = case["message"]
    assert message and "\n" not in message, f"not one line: {message!r}"
    assert case["seconds"] < SECONDS, f"{CASES[name]} took {case['seconds']:.1f} s"


def test_the_readme_counts_the_cases_of_the_matrix():
    """README's Reliability section gives the number of cases: it is this matrix's."""
    readme = os.path.join(os.path.dirname(__file__), "..", "..", "..", "README.md")
    if not os.path.exists(readme):  # pragma: no cover - an installed copy of the tests
        pytest.skip("no README beside the tests")
    with open(readme, encoding="utf-8") as f:
        text = " ".join(f.read().split())
    assert f"huge and empty, {len(CASES)} cases run in a child" in text
    classes = {name.split("/")[1] for name in CASES}
    for c in ("nan", "inf", "negative", "overflow", "type", "shape", "huge", "empty"):
        assert c in classes, c
