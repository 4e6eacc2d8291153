"""Aggregating Tables I and II (pure: dicts in, dicts out).

Ratios follow the paper: per condition ``method / baseline``, then the mean over the
conditions where both are defined.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planners.compare.conditions import Condition, load_paper_tables, paper_values

T2_PAIRS = (
    ("one-stage", "two-stage"),
    ("one-stage", "two-stage-length"),
    ("one-stage-warm", "two-stage"),
    ("one-stage-warm", "two-stage-length"),
    ("two-stage-length", "two-stage"),
)
"""Table II's reported ratios ``(numerator, denominator)``."""


STD_FLOOR = 0.01
"""Std ratios are left out where the denominator's std is below this (s): identical
durations over the starts."""


def ratio(a: Any, b: Any) -> float | None:
    if a is None or b is None or not b:
        return None
    return float(a) / float(b)


def mean(vals: list[float | None]) -> float | None:
    v = [x for x in vals if x is not None]
    return float(np.mean(v)) if v else None


def table1_summary(conditions: list[dict[str, Any]]) -> dict[str, Any]:
    """Per-condition and mean ratios one-stage / three-phase in both metrics."""
    paper = load_paper_tables()
    rows = []
    for r in conditions:
        m = r["methods"]
        tp, one = m["three-phase"], m["one-stage"]
        pv = paper_values(paper, 1, Condition(**r["condition"]))
        rows.append({
            "name": r["name"],
            "joint_length_ratio": ratio(one.get("joint_length"), tp.get("joint_length")),
            "arc_length_ratio": ratio(one.get("arc_length"), tp.get("arc_length")),
            "grid_joint_length_ratio": ratio(one.get("joint_length"),
                                             (tp.get("grid_best") or {}).get("joint_length")),
            "paper_joint_length_ratio": ratio(pv["one-stage"], pv["three-phase"]),
            "on_bound": bool((tp.get("params") or {}).get("on_bound", False)),
            "l_d_zero": bool((tp.get("params") or {}).get("l_d_zero", False)),
        })
    out: dict[str, Any] = {"conditions": len(rows), "per_condition": rows}
    for k in ("joint_length_ratio", "arc_length_ratio", "grid_joint_length_ratio",
              "paper_joint_length_ratio"):
        out[f"mean_{k}"] = mean([row[k] for row in rows])
    out["on_bound_count"] = int(sum(row["on_bound"] for row in rows))
    out["l_d_zero_count"] = int(sum(row["l_d_zero"] for row in rows))
    out["success"] = {name: int(sum(r["methods"][name].get("status") == "success" for r in conditions))
                      for name in ("three-phase", "one-stage")}
    return out


def table2_summary(conditions: list[dict[str, Any]], paper_pairs: bool = True) -> dict[str, Any]:
    """Per-method success/fallback totals and the mean ratios of min, mean and std."""
    paper = load_paper_tables() if paper_pairs else None
    methods = sorted({m for r in conditions for m in r["methods"]})
    out: dict[str, Any] = {"conditions": len(conditions), "methods": {}}
    for name in methods:
        rs = [r["methods"][name] for r in conditions if name in r["methods"]]
        starts = sum(x["starts"] for x in rs)
        out["methods"][name] = {
            "successes": int(sum(x["successes"] for x in rs)),
            "fallbacks": int(sum(x["fallbacks"] for x in rs)),
            "starts": int(starts),
            "success_rate": (sum(x["successes"] for x in rs) / starts) if starts else None,
            "mean_duration": mean([x.get("mean") for x in rs]),
            "mean_std": mean([x.get("std") for x in rs]),
            "mean_kbf": mean([x.get("kbf_mean") for x in rs]),
            "solve_time_s": float(sum(x["solve_time_s"] for x in rs)),
            "identical_std0": int(sum(1 for x in rs if x.get("std") is not None
                                      and x["successes"] > 1 and x["std"] < 1e-3)),
        }
    ratios: dict[str, Any] = {}
    for a, b in T2_PAIRS:
        if a not in methods or b not in methods:
            continue
        per = []
        for r in conditions:
            ma, mb = r["methods"][a], r["methods"][b]
            row = {k: ratio(ma.get(k), mb.get(k)) for k in ("min", "mean", "std")}
            if (mb.get("std") or 0.0) < STD_FLOOR:  # a std ratio over ~0 says nothing
                row["std"] = None
            per.append(row)
        ratios[f"{a}/{b}"] = {f"{k}_ratio": mean([p[k] for p in per]) for k in ("min", "mean", "std")}
        ratios[f"{a}/{b}"]["per_condition"] = per
        ratios[f"{a}/{b}"]["conditions_compared"] = int(sum(p["mean"] is not None for p in per))
    out["ratios"] = ratios
    if paper is not None:
        pr = []
        for r in conditions:
            pv = paper_values(paper, 2, Condition(**r["condition"]))
            pr.append({k: ratio(pv["one-stage"][k], pv["two-stage"][k]) for k in ("min", "mean", "std")})
        out["paper_ratios"] = {f"{k}_ratio": mean([p[k] for p in pr]) for k in ("min", "mean", "std")}
    return out
