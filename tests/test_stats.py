"""agents.stats: interquartile mean and stratified-bootstrap CIs against known values."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from agents import stats


def test_iqm_known_values():
    assert stats.iqm(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert stats.iqm([0, 0, 0, 0, 100]) == pytest.approx(0.0)  # the outlier is trimmed
    assert stats.iqm([2.0, 2.0, 2.0]) == 2.0
    m = np.array([[1, 10], [2, 20], [3, 30], [4, 40]], float)
    assert stats.iqm(m) == pytest.approx(np.mean([3, 4, 10, 20]))  # over all scores
    with pytest.raises(ValueError, match="no scores"):
        stats.iqm([])


def _exact_quantile(values, q):
    """q-quantile of the exact bootstrap distribution of the mean of ``values``."""
    n = len(values)
    means = np.array([np.mean(c) for c in itertools.product(values, repeat=n)])
    means.sort()
    return means[int(np.ceil(q * len(means))) - 1]


def test_bootstrap_ci_matches_the_exact_bootstrap_distribution():
    vals = [0.0, 1.0, 2.0, 7.0]  # 4^4 = 256 equally likely resamples
    lo, hi = stats.stratified_bootstrap_ci(vals, np.mean, reps=40_000, seed=1)
    assert lo == pytest.approx(_exact_quantile(vals, 0.025), abs=1e-9)
    assert hi == pytest.approx(_exact_quantile(vals, 0.975), abs=1e-9)
    # a constant sample has a zero-width interval at its value
    assert stats.stratified_bootstrap_ci([3.0] * 5) == (3.0, 3.0)


def test_bootstrap_is_stratified_by_task():
    scores = np.column_stack([np.zeros(6), np.ones(6)])  # task 0 all 0, task 1 all 1
    reps = stats.stratified_bootstrap(scores, np.mean, reps=500)
    np.testing.assert_allclose(reps, 0.5)  # every replicate keeps 6 runs of each task
    flat = stats.stratified_bootstrap(scores.ravel(), np.mean, reps=500)
    assert flat.std() > 0.05  # unstratified, the mix of tasks varies


def test_ci_covers_the_true_mean_about_95_percent():
    rng = np.random.default_rng(0)
    hits = 0
    trials = 200
    for t in range(trials):
        x = rng.normal(1.0, 2.0, 20)
        lo, hi = stats.stratified_bootstrap_ci(x, np.mean, reps=1000, seed=t)
        hits += lo <= 1.0 <= hi
    assert 0.88 <= hits / trials <= 0.99, hits


def test_agrees_with_rliable():
    pytest.importorskip("rliable")
    scores = np.random.default_rng(3).uniform(0, 1, (10, 3))
    try:  # rliable 1.2 needs arch < 8, which fails to import beside pandas 3
        from rliable import library, metrics

        _, cis = library.get_interval_estimates(
            {"a": scores}, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=20_000)
    except (ImportError, TypeError) as err:
        pytest.skip(f"rliable is installed but does not run here: {err}")
    lo, hi = stats.stratified_bootstrap_ci(scores, stats.iqm, reps=20_000)
    assert lo == pytest.approx(cis["a"][0, 0], abs=0.01)
    assert hi == pytest.approx(cis["a"][1, 0], abs=0.01)
    assert stats.iqm(scores) == pytest.approx(metrics.aggregate_iqm(scores))


def test_summary_reports_a_ci_from_three_seeds():
    two = stats.summary([0.5, 0.7])
    assert two["n"] == 2 and two["ci_lo"] is None and "n=2" in stats.fmt(two)
    three = stats.summary([0.5, 0.7, 0.9, 0.6])
    assert three["ci_lo"] <= three["iqm"] <= three["ci_hi"]
    assert three["iqm"] == pytest.approx(0.65)
    assert stats.fmt(three, percent=True).startswith("65% [")


def test_aggregate_runs_and_the_command(tmp_path, capsys):
    runs = []
    for seed, succ in enumerate([0.5, 0.75, 1.0]):
        run = tmp_path / f"run{seed}"
        (run / "evaluation").mkdir(parents=True)
        rows = [{"agent": "td3", "terrain": "all", "success_rate": succ, "mean_cost": 0.1 * seed,
                 "kbf": 1.5, "excavated_vs_target": 1.0},
                {"agent": "planner", "terrain": "all", "success_rate": 1.0, "mean_cost": 0.0,
                 "kbf": 1.6, "excavated_vs_target": 1.1}]
        (run / "evaluation" / "results.json").write_text(json.dumps({"rows": rows}))
        runs.append(run)
    assert stats.main([*map(str, runs), "--out", str(tmp_path / "agg.json")]) == 0
    data = json.loads((tmp_path / "agg.json").read_text())
    td3 = next(r for r in data["rows"] if r["agent"] == "td3")
    assert td3["seeds"] == 3 and td3["success_rate"]["iqm"] == pytest.approx(0.75)
    assert td3["success_rate"]["ci_lo"] >= 0.5 and td3["success_rate"]["ci_hi"] <= 1.0
    planner = next(r for r in data["rows"] if r["agent"] == "planner")
    assert planner["success_rate"]["ci_lo"] == planner["success_rate"]["ci_hi"] == 1.0
    assert "| td3 | all | 3 | 75% [" in capsys.readouterr().out
    assert stats.main([str(tmp_path / "nowhere")]) == 2
