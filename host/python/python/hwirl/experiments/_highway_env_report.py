"""The files of :mod:`hwirl.experiments.highway_env_drivers`: computed there, written here
(per-seed CSVs, mean and sample sd over seeds, the Markdown tables, the figure)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from .._files import atomic_open

#: The closed-loop figures summarised, with their headers.
LOOP_FIGURES = (
    ("collisions_per_100km", "collisions / 100 km"),
    ("lane_changes_per_km", "lane changes / km"),
    ("share1", "lane 1"),
    ("share2", "lane 2"),
    ("share3", "lane 3"),
    ("mean_speed", "speed m/s"),
    ("restricted_share", "off-road decisions"),
)
DRIVER_ORDER = ("own", "original", "modified", "maxent", "bc")
LEARNER_ORDER = ("keep-lane", "original", "modified", "maxent", "bc")


def mean_sd(values: Iterable[float]) -> tuple[float, float, int]:
    """Mean and sample standard deviation (``ddof = 1``; 0 for one value) of the finite
    values, and how many there were (NaN, NaN, 0 without any)."""
    x = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)
    if len(x) == 0:
        return float("nan"), float("nan"), 0
    return float(np.mean(x)), float(np.std(x, ddof=1)) if len(x) > 1 else 0.0, len(x)


def _pm(m: float, s: float, digits: int) -> str:
    return "n/a" if not math.isfinite(m) else f"{m:.{digits}f} ± {s:.{digits}f}"


def flat_loops(results: dict[str, Any]) -> list[dict[str, Any]]:
    """Every closed-loop episode as one flat row (lane shares and the restricted share
    of decisions as columns)."""
    rows = []
    for seed in results["seeds"]:
        for r in seed["closed_loop"]:
            row = {k: v for k, v in r.items() if k != "lane_share"}
            row.update({f"share{k + 1}": r["lane_share"][k] for k in range(3)})
            row["restricted_share"] = r["restricted"] / r["decisions"] if r["decisions"] else float("nan")
            rows.append(row)
    return rows


def flat_agreement(results: dict[str, Any]) -> list[dict[str, Any]]:
    """Every agreement score (seed, type, learner, way) as one row."""
    return [r for seed in results["seeds"] for r in seed["agreement"]]


def summary(results: dict[str, Any]) -> list[dict[str, Any]]:
    """Mean, sd and count over seeds of every figure, per (type, driver or learner, way)."""
    out = []
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in flat_agreement(results):
        groups.setdefault(("agreement", r["type"], r["learner"], r["way"]), []).append(r)
    for r in flat_loops(results):
        groups.setdefault(("closed_loop", r["type"], r["driver"], r["way"]), []).append(r)
    for (kind, t, who, way), rows in groups.items():
        names = ("agreement", "on_changes", "offroad_share", "train_agreement") if kind == "agreement" else tuple(n for n, _ in LOOP_FIGURES)
        for name in names:
            m, s, n = mean_sd(r[name] for r in rows)
            out.append({"score": kind, "type": t, "driver": who, "way": way, "figure": name,
                        "mean": m, "sd": s, "seeds": n})
    return out


def _write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    with atomic_open(path) as f:
        if not rows:
            return
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()), lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: json.dumps(v) if isinstance(v, list) else v for k, v in r.items()})


def _lookup(rows: list[dict[str, Any]]) -> dict[tuple, tuple[float, float]]:
    return {(r["score"], r["type"], r["driver"], r["way"], r["figure"]): (r["mean"], r["sd"]) for r in rows}


def tables(results: dict[str, Any], rows: list[dict[str, Any]]) -> str:
    """The Markdown tables: agreement, closed loop with legal lanes, closed loop as learned,
    the fitted traffic."""
    get = _lookup(rows)
    types = results["settings"]["types"]
    n = results["settings"]["seeds"]
    lines = [f"Held-out agreement with the type's own lane decisions, visit-weighted (mean ± sd over {n} seeds; "
             "as learned / legal lanes; keep-lane: the table that never changes lane):", ""]
    head = ["type", "keep-lane"] + [f"{l} ({w})" for l in LEARNER_ORDER[1:4] for w in ("as learned", "legal")] + ["bc"]
    lines += ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for t in types:
        cells = [t, _pm(*get[("agreement", t, "keep-lane", "as-learned", "agreement")], 3)]
        for l in LEARNER_ORDER[1:4]:
            for w in ("as-learned", "legal"):
                cells.append(_pm(*get[("agreement", t, l, w, "agreement")], 3))
        cells.append(_pm(*get[("agreement", t, "bc", "legal", "agreement")], 3))
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "The same (legal lanes) on the held-out steps where the type changed lanes, on the "
              "training tracks, and the share of held-out steps at which the learned table says off-road:", ""]
    head = (["type"] + [f"{l}: on changes" for l in LEARNER_ORDER[1:]]
            + [f"{l}: training" for l in LEARNER_ORDER[1:]] + [f"{l}: off-road" for l in LEARNER_ORDER[1:]])
    lines += ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for t in types:
        cells = [t] + [_pm(*get[("agreement", t, l, "legal", "on_changes")], 3) for l in LEARNER_ORDER[1:]]
        cells += [_pm(*get[("agreement", t, l, "legal", "train_agreement")], 3) for l in LEARNER_ORDER[1:]]
        cells += [_pm(*get[("agreement", t, l, "as-learned", "offroad_share")], 3) for l in LEARNER_ORDER[1:]]
        lines.append("| " + " | ".join(cells) + " |")
    for way, title in (("legal", "legal lanes (off-road decisions replaced by the learned reward's best road lane)"),
                       ("as-learned", "as learned (an off-road decision keeps the lane)")):
        lines += ["", f"Closed loop in highway-env, {title}; `own`: the type itself "
                  f"(mean ± sd over {n} seeds; off-road decisions: share of the table's decisions):", ""]
        head = ["type", "ego"] + [h for _, h in LOOP_FIGURES]
        lines += ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
        for t in types:
            for d in DRIVER_ORDER:
                key_way = "" if d == "own" else way
                if ("closed_loop", t, d, key_way, "mean_speed") not in get:
                    continue
                digits = {"collisions_per_100km": 1, "lane_changes_per_km": 2, "mean_speed": 1}
                cells = [t, d] + [_pm(*get[("closed_loop", t, d, key_way, f)], digits.get(f, 2)) for f, _ in LOOP_FIGURES]
                lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Fitted traffic (mean ± sd over seeds) against hwirl's defaults:", "",
              "| lane | arrival p (fitted) | p (default) | closing v (fitted) | v (default) |",
              "| --- | --- | --- | --- | --- |"]
    default = results["default_traffic"]
    for k in range(3):
        p = mean_sd(s["traffic"]["p"][k] for s in results["seeds"])
        v = mean_sd(s["traffic"]["v"][k] for s in results["seeds"])
        lines.append(f"| {k + 1} | {_pm(p[0], p[1], 3)} | {default['p'][k]:.2f} | {_pm(v[0], v[1], 3)} | {default['v'][k]:.2f} |")
    share = mean_sd(s["traffic"]["inexpressible_share"] for s in results["seeds"])
    lines += ["", f"Transitions of the training logs the model cannot express (left out of the fit): "
              f"{_pm(100 * share[0], 100 * share[1], 1)} %."]
    s = results["seconds"]
    lines += ["", f"Whole run: {s['wall']:.0f} s wall, {s['cpu_this_process']:.0f} s CPU of the Python process."]
    return "\n".join(lines) + "\n"


def figure(results: dict[str, Any], rows: list[dict[str, Any]], path: Path) -> None:
    """Three panels per type: held-out agreement (legal lanes, keep-lane as a line), lane
    changes per km and time share of lane 3, the type itself beside each learned table."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    matplotlib.rcParams["svg.hashsalt"] = "hwirl"  # the same bytes for the same figures
    get = _lookup(rows)
    types = results["settings"]["types"]
    x = np.arange(len(types))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    width = 0.8 / 5
    colors = dict(zip(DRIVER_ORDER, ("#444444", "#1f77b4", "#d62728", "#2ca02c", "#9467bd")))
    ax = axes[0]
    for i, l in enumerate(LEARNER_ORDER[1:]):
        m = [get[("agreement", t, l, "legal", "agreement")] for t in types]
        ax.bar(x + (i - 1.5) * width, [a for a, _ in m], width, yerr=[s for _, s in m], label=l, color=colors[l])
    keep = [get[("agreement", t, "keep-lane", "as-learned", "agreement")][0] for t in types]
    ax.scatter(x, keep, marker="_", s=900, color="black", label="keep lane", zorder=3)
    ax.set_ylim(0, 1.05)
    ax.set_title("held-out agreement (visit-weighted)")
    for ax, figure_name, title in ((axes[1], "lane_changes_per_km", "lane changes / km (closed loop)"),
                                   (axes[2], "share3", "time share of lane 3 (closed loop)")):
        for i, d in enumerate(DRIVER_ORDER):
            way = "" if d == "own" else "legal"
            m = [get[("closed_loop", t, d, way, figure_name)] for t in types]
            ax.bar(x + (i - 2) * width, [a for a, _ in m], width, yerr=[s for _, s in m], label=d, color=colors[d])
        ax.set_title(title)
    for ax in axes:
        ax.set_xticks(x, [t.replace("Vehicle", "") for t in types], rotation=20)
    axes[0].legend(fontsize=8, loc="center", bbox_to_anchor=(0.5, 0.7), ncol=3)
    axes[1].legend(fontsize=8)
    n = results["settings"]["seeds"]
    fig.suptitle(f"Learning highway-env's drivers (mean ± sd over {n} seeds; learned tables with legal lanes)")
    fig.tight_layout()
    with atomic_open(path) as f:
        fig.savefig(f, format="svg", metadata={"Date": None})
    plt.close(fig)


def write_outputs(out: Path, results: dict[str, Any]) -> None:
    """Every file of the experiment's folder but the per-seed ones, each written atomically."""
    rows = summary(results)
    with atomic_open(out / "results.json") as f:
        json.dump(results, f, indent=1, allow_nan=True)
        f.write("\n")
    _write_csv(out / "agreement.csv", flat_agreement(results))
    _write_csv(out / "closed_loop.csv", flat_loops(results))
    _write_csv(out / "summary.csv", rows)
    default = results["default_traffic"]
    _write_csv(out / "traffic.csv", [
        {"seed": s["seed"], "lane": k + 1, "p": s["traffic"]["p"][k], "v": s["traffic"]["v"][k],
         "p_default": default["p"][k], "v_default": default["v"][k]}
        for s in results["seeds"] for k in range(3)
    ])
    with atomic_open(out / "tables.md") as f:
        f.write(tables(results, rows))
    figure(results, rows, out / "figure.svg")
