"""numpy/scipy's whole value iteration against `hwirl solve`, end to end, in one run.

The peer side of host/bench-peer/solve_vs_numpy.sh (BENCHMARKS.md, issue 23). For the MDP
folder DIR (the exported highway with its `reward.csv`; written by the shell script):

* numpy/scipy: `P` the CSR matrix of `transitions.csv` (int32 sorted indices, the rows
  hwirl stores), `r` from `reward.csv`, and value iteration as hwirl's: sweeps
  `v <- (r + gamma * (P @ v)).reshape(S, A).max(axis=1)` from zero, stopped by MacQueen's
  bounds (half-width `gamma (M - m) / (2 (1 - gamma))` at most the tolerance, `m, M` the
  min and max of `v_new - v`), the midpoint returned, then the q-values of the result and
  their greedy policy. The tolerance rule is `hwirl solve`'s default: `1e-9` of the value
  scale `max|r| / (1 - gamma)`. Timed in-process from the loaded matrix to the policy
  (reading the CSV files is not timed for numpy);
* `hwirl solve --mdp DIR` (generic CSR path) and `hwirl solve --highway` (factored), the
  same reward, gamma and tolerance: `solve_seconds` of their report.json (the solver
  alone) and the wall time of the whole command (process start, reading the folder,
  writing policy.csv, values.csv and report.json).

The rounds run back to back (numpy, generic, factored in each); every round checks that
hwirl's sweeps equal numpy's, that the values agree within twice the tolerance and counts
the states whose greedy actions differ (ties broken differently). Prints one line per
round and the medians with the ratios numpy / hwirl.

Usage: python numpy_solve.py HWIRL_BINARY[,HWIRL_BINARY...] DIR [ROUNDS]

With several binaries (say, before and after a change), each runs in every round, in the
order given, and each gets its own ratios.
"""

import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import scipy

# The folder's CSR matrix and reward, read as the sweep benchmark reads them (one reader).
from scipy_sweep import load

GAMMA = 0.999
RELATIVE_TOLERANCE = 1e-9  # hwirl::SOLVE_TOLERANCE, `hwirl solve`'s default


def value_iteration(P, r, gamma, tolerance, states, actions):
    """hwirl's value iteration in numpy/scipy: MacQueen stop, midpoint, greedy policy."""
    v = np.zeros(states)
    scale = gamma / (1 - gamma)
    sweeps = 0
    while True:
        new = (r + gamma * (P @ v)).reshape(states, actions).max(axis=1)
        sweeps += 1
        d = new - v
        v = new
        lo, hi = d.min(), d.max()
        if scale * (hi - lo) / 2 <= tolerance:
            v = v + scale * (hi + lo) / 2
            break
    q = (r + gamma * (P @ v)).reshape(states, actions)
    return q.argmax(axis=1), v, sweeps


def read_column(path):
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)[:, 1]


def run_hwirl(binary, args, out):
    if os.path.exists(out):
        shutil.rmtree(out)
    t0 = time.perf_counter()
    subprocess.run([binary, "solve", *args, "--out", out], check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    report = json.load(open(os.path.join(out, "report.json")))
    values = read_column(os.path.join(out, "values.csv"))
    policy = read_column(os.path.join(out, "policy.csv")).astype(np.int64)
    return wall, report, values, policy


def main():
    binaries, folder = sys.argv[1].split(","), sys.argv[2]
    rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 3
    print(f"# numpy {np.__version__}, scipy {scipy.__version__}, python {sys.version.split()[0]}")
    t0 = time.perf_counter()
    P, r, states, actions = load(folder)
    t_load = time.perf_counter() - t0
    assert P.indices.dtype == np.int32 and P.has_sorted_indices
    tolerance = max(RELATIVE_TOLERANCE * np.abs(r).max() / (1 - GAMMA), np.finfo(float).tiny)
    print(f"# {folder}: states={states} actions={actions} nnz={P.nnz} gamma={GAMMA} "
          f"tolerance={tolerance:.3g} (1e-9 of the value scale); numpy reads the folder in {t_load * 1e3:.0f} ms")
    reward = os.path.join(folder, "reward.csv")
    common = ["--reward", reward, "--gamma", str(GAMMA)]
    tmp = tempfile.mkdtemp(prefix="solve-vs-numpy-")
    runs = [(f"{name}#{i + 1}" if len(binaries) > 1 else name, binary, args)
            for i, binary in enumerate(binaries)
            for name, args in [("generic", ["--mdp", folder]), ("factored", ["--highway"])]]
    rows = {"numpy": []}
    for name, _, _ in runs:
        rows[f"{name}_solve"], rows[f"{name}_wall"] = [], []
    ratios = {name: [] for name, _, _ in runs}
    try:
        for k in range(rounds):
            t0 = time.perf_counter()
            pol_n, v_n, sweeps_n = value_iteration(P, r, GAMMA, tolerance, states, actions)
            t_n = time.perf_counter() - t0
            rows["numpy"].append(t_n)
            line = f"round {k + 1}: numpy {t_n * 1e3:8.2f} ms ({sweeps_n} sweeps, {t_n / sweeps_n * 1e6:6.1f} us/sweep)"
            for name, binary, args in runs:
                wall, rep, v_h, pol_h = run_hwirl(binary, args + common, os.path.join(tmp, name))
                assert rep["sweeps"] == sweeps_n, f"{name}: {rep['sweeps']} sweeps, numpy {sweeps_n}"
                assert abs(rep["tolerance"] - tolerance) <= 1e-12 * tolerance, (rep["tolerance"], tolerance)
                diff = np.abs(v_h - v_n).max()
                assert diff <= 2 * tolerance, f"{name}: values differ by {diff}"
                ties = int((pol_h != pol_n).sum())
                solve = rep["solve_seconds"]
                rows[f"{name}_solve"].append(solve)
                rows[f"{name}_wall"].append(wall)
                ratios[name].append(t_n / solve)
                line += (f" | {name}: solve {solve * 1e3:7.2f} ms ({solve / rep['sweeps'] * 1e6:6.1f} us/sweep, {t_n / solve:5.2f}x),"
                         f" wall {wall * 1e3:7.1f} ms, max|dv| {diff:.1e}, {ties} policy ties")
            print(line, flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    med = {k: statistics.median(v) for k, v in rows.items()}
    print(f"median of {rounds} rounds: numpy {med['numpy'] * 1e3:.2f} ms value iteration "
          f"({(med['numpy'] + t_load) * 1e3:.0f} ms with reading the folder)")
    for name, binary, _ in runs:
        s, w = med[f"{name}_solve"], med[f"{name}_wall"]
        print(f"  hwirl solve {name:11}: solve_seconds {s * 1e3:7.2f} ms, numpy / hwirl per round "
              f"{' '.join(f'{x:.2f}' for x in ratios[name])}, median {statistics.median(ratios[name]):5.2f}x;"
              f" command wall {w * 1e3:6.1f} ms, numpy (reading + VI) / wall {(med['numpy'] + t_load) / w:5.2f}x"
              f"  [{binary}]")


if __name__ == "__main__":
    main()
