"""Section V-A's findings from the trial weights (pure numpy/SciPy; no env, no agents).

``levels``: ``{condition name: [{"kbf", "trials": [{"weight_n", "valid", "seed", ...}]}]}``
with the condition names ``flat-slow``, ``slope-slow``, ``flat-fast``, ``slope-fast``.

* (a) ``K_bf = 1`` under-fills: in every condition the mean fill fraction (held volume /
  bucket volume) at the lowest level is below 1 and a one-sided one-sample t-test of
  ``fill < 1`` gives ``p < 0.05``;
* (b) weight rises with ``K_bf``: Spearman's rho between level and weight over all valid
  trials of a condition, ``rho > 0`` and one-sided ``p < 0.05`` in every condition;
* (c) fast (5 s) digs more than slow (10 s): the same terrain, level and seed paired
  (the env draws the same soil and start for the same seed), a one-sided Wilcoxon
  signed-rank test of ``fast - slow > 0``, ``p < 0.05`` and a mean difference above
  :data:`MIN_RELATIVE_EFFECT` of the slow mean, on both terrains;
* (d) slope digs more than flat: paired the same way (same finish time, level, seed),
  ``slope - flat > 0``, ``p < 0.05`` and the same minimum effect, for both finish times.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

ALPHA = 0.05
MIN_RELATIVE_EFFECT = 0.02
"""(c) and (d) also need the mean paired difference to exceed this share of the lower
condition's mean weight: a significant but negligible difference (the paths differ
slightly, the soil draw is the same) is not the paper's effect."""


def _valid(level: dict[str, Any]) -> list[dict[str, Any]]:
    return [t for t in level["trials"] if t.get("valid")]


def _f(x: Any) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


def finding_a(levels: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    from scipy.stats import ttest_1samp

    per = {}
    for name, lv in levels.items():
        low = min(lv, key=lambda v: v["kbf"])
        fill = np.array([t["fill"] for t in _valid(low)], dtype=float)
        if len(fill) >= 2 and np.ptp(fill) > 0:
            p = float(ttest_1samp(fill, 1.0, alternative="less").pvalue)
        else:
            p = 0.0 if len(fill) and fill.max() < 1.0 else None
        per[name] = {"kbf": low["kbf"], "n": int(len(fill)),
                     "mean_fill": _f(fill.mean()) if len(fill) else None,
                     "max_fill": _f(fill.max()) if len(fill) else None, "p_less_than_full": p}
    ok = bool(per) and all(v["mean_fill"] is not None and v["mean_fill"] < 1.0
                           and v["p_less_than_full"] is not None and v["p_less_than_full"] < ALPHA
                           for v in per.values())
    return {"claim": "K_bf = 1 does not fill the bucket", "reproduced": ok,
            "statistic": {"test": "one-sided one-sample t-test, fill fraction < 1 at the lowest K_bf",
                          "per_condition": per}}


def finding_b(levels: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    from scipy.stats import spearmanr

    per = {}
    for name, lv in levels.items():
        k = [v["kbf"] for v in lv for _ in _valid(v)]
        w = [t["weight_n"] for v in lv for t in _valid(v)]
        if len(set(k)) >= 2 and len(set(w)) >= 2:
            r = spearmanr(k, w, alternative="greater")
            rho, p = float(r.statistic), float(r.pvalue)
        else:
            rho, p = None, None
        means = [(v["kbf"], _f(np.mean([t["weight_n"] for t in _valid(v)])) if _valid(v) else None)
                 for v in lv]
        per[name] = {"rho": rho, "p": p, "n": len(w), "mean_by_kbf": means}
    ok = bool(per) and all(v["rho"] is not None and v["rho"] > 0 and v["p"] < ALPHA
                           for v in per.values())
    return {"claim": "the excavated weight rises with K_bf", "reproduced": ok,
            "statistic": {"test": "Spearman rho (K_bf level vs weight), one-sided p",
                          "per_condition": per}}


def _paired(a: list[dict[str, Any]], b: list[dict[str, Any]]) -> list[tuple[float, float]]:
    """Weights of ``(a, b)`` for the same (level, seed), both valid."""
    idx = {(v["kbf"], t["seed"]): t["weight_n"] for v in b for t in _valid(v)}
    return [(t["weight_n"], idx[(v["kbf"], t["seed"])]) for v in a for t in _valid(v)
            if (v["kbf"], t["seed"]) in idx]


def _wilcoxon_greater(pairs: list[tuple[float, float]]) -> dict[str, Any]:
    from scipy.stats import wilcoxon

    d = np.array([x - y for x, y in pairs], dtype=float)
    base = float(np.mean([y for _, y in pairs])) if pairs else 0.0
    out: dict[str, Any] = {"n_pairs": int(len(d)),
                           "mean_difference_n": _f(d.mean()) if len(d) else None,
                           "relative_difference": _f(d.mean() / base) if len(d) and base else None,
                           "median_difference_n": _f(np.median(d)) if len(d) else None,
                           "share_greater": _f((d > 0).mean()) if len(d) else None}
    nz = d[np.abs(d) > 1e-12]
    if len(nz) >= 2:
        r = wilcoxon(nz, alternative="greater")
        out.update(W=float(r.statistic), p=float(r.pvalue))
    else:
        out.update(W=None, p=None)
    return out


def _pairwise(levels, pairs, claim, test) -> dict[str, Any]:
    per = {}
    for label, hi, lo in pairs:
        if hi in levels and lo in levels:
            per[label] = _wilcoxon_greater(_paired(levels[hi], levels[lo]))
    ok = bool(per) and all(v["p"] is not None and v["p"] < ALPHA
                           and (v["relative_difference"] or 0.0) > MIN_RELATIVE_EFFECT
                           for v in per.values())
    return {"claim": claim, "reproduced": ok, "statistic": {"test": test, "per_pair": per}}


def finding_c(levels: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    return _pairwise(levels, (("flat", "flat-fast", "flat-slow"), ("slope", "slope-fast", "slope-slow")),
                     "fast (5 s) trajectories dig more than slow (10 s) ones",
                     "one-sided Wilcoxon signed-rank, fast - slow > 0, paired by (K_bf, seed)")


def finding_d(levels: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    return _pairwise(levels, (("slow", "slope-slow", "flat-slow"), ("fast", "slope-fast", "flat-fast")),
                     "the slope yields more soil than the flat terrain at the same K_bf",
                     "one-sided Wilcoxon signed-rank, slope - flat > 0, paired by (K_bf, seed)")


def findings(levels: dict[str, list[dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """Findings a-d (each with ``reproduced`` and its ``statistic``)."""
    return {"a": finding_a(levels), "b": finding_b(levels), "c": finding_c(levels),
            "d": finding_d(levels)}
