"""Aggregating the conditions as the paper does: the mean over conditions of the
per-condition ratio one-stage / baseline, the success rates, and the brief's targets."""

from __future__ import annotations

from typing import Any

import numpy as np

from planners.compare.conditions import (
    BASELINE,
    TARGETS,
    Condition,
    load_paper_tables,
    paper_values,
)


def ratio(a: float | None, b: float | None) -> float | None:
    if a is None or b is None or not b:
        return None
    return float(a) / float(b)


def _mean(vals: list[float | None]) -> float | None:
    v = [x for x in vals if x is not None]
    return float(np.mean(v)) if v else None


def summarise(table: int, results: list[dict[str, Any]]) -> dict[str, Any]:
    """Per-condition ratios, their means (ours and the paper's), success rates, targets."""
    base = BASELINE[table]
    paper = load_paper_tables()
    rows = []
    for r in results:
        cond = Condition(**r["condition"])
        pv = paper_values(paper, table, cond)
        m = r["methods"]
        if table == 1:
            ours = ratio(m["one-stage"].get("value"), m[base].get("value"))
            rows.append({"name": r["name"], "length_ratio": ours,
                         "paper_length_ratio": ratio(pv["one-stage"], pv[base])})
        else:
            row = {"name": r["name"]}
            for k in ("min", "mean", "std"):
                row[f"{k}_ratio"] = ratio(m["one-stage"].get(k), m[base].get(k))
                row[f"paper_{k}_ratio"] = ratio(pv["one-stage"][k], pv[base][k])
            rows.append(row)
    keys = ["length_ratio"] if table == 1 else ["min_ratio", "mean_ratio", "std_ratio"]
    summary: dict[str, Any] = {"conditions": len(results), "per_condition": rows}
    for k in keys:
        summary[k] = _mean([row[k] for row in rows])
        summary[f"paper_{k}"] = _mean([row[f"paper_{k}"] for row in rows])
    rates = {}
    for name in (base, "one-stage"):
        vals = [r["methods"][name].get("success_rate", 0.0) for r in results]
        rates[name] = float(np.mean(vals)) if vals else None
    summary["success_rate"] = rates
    summary["fallbacks"] = {name: int(sum(r["methods"][name].get("fallbacks", 0) for r in results))
                            for name in (base, "one-stage")}
    checks = {}
    for k, limit in TARGETS[table].items():
        v = summary.get(k)
        checks[k] = {"target": f"<= {limit:g}" if k != "std_ratio" else "< 1",
                     "value": v, "met": None if v is None else bool(v <= limit if k != "std_ratio" else v < limit)}
    if table == 2:  # the brief's target; Table I only reports the rates
        a, b = rates.get("one-stage"), rates.get(base)
        checks["success_rate"] = {"target": f"one-stage >= {base}", "value": [a, b],
                                  "met": None if a is None or b is None else bool(a >= b)}
    summary["targets"] = checks
    return summary
