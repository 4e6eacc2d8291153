"""Statistics over seeds (Agarwal et al., 2021, "Deep RL at the edge of the statistical
precipice"; the method of the ``rliable`` package, written here with numpy/scipy).

* :func:`iqm`: the interquartile mean, the mean of the middle 50 % of the scores (25 %
  trimmed from each end, ``scipy.stats.trim_mean``): robust to an outlier seed, less
  noisy than the median.
* :func:`stratified_bootstrap_ci`: a percentile bootstrap confidence interval of a
  statistic of a ``[runs, tasks]`` score matrix, the runs resampled with replacement
  within each task (stratified: every task keeps its number of runs), as
  ``rliable.library.get_interval_estimates`` computes it.
* :func:`summary`: ``n``, mean, IQM and (for at least :data:`MIN_SEEDS` seeds) the 95 %
  bootstrap CI of the IQM; what evaluation and benchmark tables report for several seeds.

``python -m agents.stats RUN RUN RUN ...`` aggregates the ``evaluation/results.json`` of
several run folders (one per seed) into ``IQM [95 % CI]`` per agent and terrain.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from scipy import stats as sps

MIN_SEEDS = 3
"""Fewer seeds than this: no confidence interval (a bootstrap of 1-2 runs says nothing)."""
REPS = 2000
"""Bootstrap resamples by default (rliable's default is 50 000; 2000 resolves a 95 % CI's
endpoints to ~0.01 of the scores' spread and costs milliseconds)."""


def iqm(scores, axis=None) -> float | np.ndarray:
    """Interquartile mean of ``scores`` (all of them, or along ``axis``): the mean after
    trimming 25 % from each end."""
    x = np.asarray(scores, dtype=np.float64)
    if x.size == 0:
        raise ValueError("iqm of no scores")
    return sps.trim_mean(x, 0.25, axis=axis)


def _as_matrix(scores) -> np.ndarray:
    x = np.asarray(scores, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]  # one task
    if x.ndim != 2 or x.shape[0] < 1 or x.shape[1] < 1:
        raise ValueError(f"scores must be [runs] or [runs, tasks], not shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("scores hold NaN or inf")
    return x


def stratified_bootstrap(scores, statistic: Callable[[np.ndarray], float] = iqm,
                         reps: int = REPS, seed: int = 0) -> np.ndarray:
    """``reps`` bootstrap replicates of ``statistic`` of the ``[runs, tasks]`` matrix
    ``scores`` (a 1-d array: one task), each task's runs resampled with replacement."""
    x = _as_matrix(scores)
    n, m = x.shape
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(reps, n, m))  # per task: its own resample of the runs
    cols = np.arange(m)[None, None, :]
    samples = x[idx, cols]  # [reps, runs, tasks]
    return np.array([statistic(s) for s in samples])


def stratified_bootstrap_ci(scores, statistic: Callable[[np.ndarray], float] = iqm,
                            confidence: float = 0.95, reps: int = REPS,
                            seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap ``confidence`` interval of ``statistic`` (default :func:`iqm`)
    over the runs of ``scores`` (``[runs]`` or ``[runs, tasks]``, stratified by task)."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence={confidence!r} is invalid: allowed (0, 1)")
    reps_ = stratified_bootstrap(scores, statistic, reps, seed)
    tail = 100.0 * (1.0 - confidence) / 2.0
    lo, hi = np.percentile(reps_, [tail, 100.0 - tail])
    return float(lo), float(hi)


def summary(values: Sequence[float], confidence: float = 0.95, reps: int = REPS,
            seed: int = 0) -> dict:
    """``{"n", "mean", "iqm", "ci_lo", "ci_hi"}`` of one score per seed; the CI (of the
    IQM, stratified bootstrap) only for ``n >= MIN_SEEDS`` (``None`` otherwise)."""
    x = np.asarray(values, dtype=np.float64).ravel()
    if x.size == 0:
        raise ValueError("summary of no values")
    out = {"n": int(x.size), "mean": float(np.mean(x)), "iqm": float(iqm(x)),
           "ci_lo": None, "ci_hi": None, "confidence": confidence}
    if x.size >= MIN_SEEDS:
        out["ci_lo"], out["ci_hi"] = stratified_bootstrap_ci(x, iqm, confidence, reps, seed)
    return out


def fmt(s: dict, percent: bool = False) -> str:
    """``"IQM [lo, hi] (n seeds)"`` (the CI when there is one)."""
    def f(v):
        return f"{100 * v:.0f}%" if percent else f"{v:.3g}"

    if s["ci_lo"] is None:
        return f"{f(s['iqm'])} (n={s['n']})"
    return f"{f(s['iqm'])} [{f(s['ci_lo'])}, {f(s['ci_hi'])}] (n={s['n']})"


# --------------------------------------------------------------------- run folders
METRICS = (("success_rate", True), ("mean_cost", False), ("kbf", False),
           ("excavated_vs_target", False))
"""Columns of :func:`aggregate_runs` (key, shown as a percentage)."""


def aggregate_runs(results: list[dict]) -> list[dict]:
    """Rows ``agent x terrain`` of several evaluations (``results.json`` of runs with
    different seeds, the same agents): per metric of :data:`METRICS` a :func:`summary`
    over the runs."""
    if not results:
        raise ValueError("no evaluation results to aggregate")
    keys = []
    for r in results[0]["rows"]:
        if (r["agent"], r["terrain"]) not in keys:
            keys.append((r["agent"], r["terrain"]))
    rows = []
    for agent, terrain in keys:
        found = [row for res in results for row in res["rows"]
                 if row["agent"] == agent and row["terrain"] == terrain]
        if len(found) != len(results):
            continue  # not in every run
        rows.append({"agent": agent, "terrain": terrain, "seeds": len(found),
                     **{k: summary([row[k] for row in found]) for k, _ in METRICS}})
    return rows


def markdown(rows: list[dict]) -> str:
    head = "| agent | terrain | seeds | " + " | ".join(
        f"{k} IQM [95% CI]" for k, _ in METRICS) + " |"
    out = [head, "|" + "---|" * (3 + len(METRICS))]
    for r in rows:
        cells = [fmt(r[k], pct) for k, pct in METRICS]
        out.append(f"| {r['agent']} | {r['terrain']} | {r['seeds']} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m agents.stats",
        description="IQM and stratified-bootstrap 95 % CI over the evaluations of several "
                    "run folders (one per seed).")
    p.add_argument("runs", nargs="+", type=Path, help="run folders (evaluation/results.json)")
    p.add_argument("--out", type=Path, default=None, help="write the table (JSON + .md)")
    a = p.parse_args(argv)
    results = []
    for run in a.runs:
        f = run / "evaluation" / "results.json" if run.is_dir() else run
        if not f.is_file():
            print(f"python -m agents.stats: error: {f} does not exist", file=sys.stderr)
            return 2
        results.append(json.loads(f.read_text()))
    rows = aggregate_runs(results)
    md = markdown(rows)
    if len(results) < MIN_SEEDS:
        md += f"\n\n(fewer than {MIN_SEEDS} runs: no confidence intervals)"
    if a.out is not None:
        from excav_gym.fileio import write_json_atomic, write_text_atomic

        write_json_atomic(a.out, {"runs": [str(r) for r in a.runs], "rows": rows})
        write_text_atomic(a.out.with_suffix(".md"), md + "\n")
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
