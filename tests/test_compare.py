"""agents.compare: the variants it trains and the seed summary (cost relative to the planner)."""

from __future__ import annotations

import math

import pytest

from agents.compare import KINDS, SMOKE, summary, variants
from agents.config import TrainConfig, from_mapping, merge, to_dict


def _row(agent, terrain, cost, succ=1.0, eps=2):
    r = {"agent": agent, "terrain": terrain, "episodes": eps, "success_rate": succ,
         "mean_cost": cost, "latency_ms": 0.1, "latency_max_ms": 0.5}
    return {**r, **{f"cost_rule{k}": cost / 4 for k in range(1, 9)}}


def test_variants_differ_only_where_named() -> None:
    base = TrainConfig(seed=2)
    v = variants(base, 0.07, 2)
    assert v["penalty"] == base
    assert v["lagrangian"].constraint == "lagrangian" and v["lagrangian"].cost_budget == 0.07
    assert v["lagrangian"].train_terrains == base.train_terrains
    assert v["dagger"].train_terrains == ("wide",) and v["dagger"].bc.dagger_rounds == 2
    assert v["dagger"].seed == 2 and v["dagger"].constraint == "penalty"
    smoke = from_mapping(TrainConfig, merge(to_dict(base), SMOKE))
    assert smoke.timesteps < base.timesteps and smoke.demos.episodes < base.demos.episodes
    assert set(KINDS) >= {"flat", "slope", "random", "mound", "trench", "step", "bumps", "tilt",
                          "steep"}


def test_summary_means_over_seeds_and_cost_ratio() -> None:
    planner = [_row("planner", "mound", 0.02), _row("planner", "flat", 0.0)]
    s0 = [_row("clone", "mound", 0.10, 1.0), _row("clone", "flat", 0.0)]
    s1 = [_row("clone", "mound", 0.30, 0.5), _row("clone", "flat", 0.1)]
    rows = {(r["agent"], r["terrain"]): r for r in summary([planner, s0, s1], planner)}
    m = rows[("clone", "mound")]
    assert m["seeds"] == 2 and m["episodes"] == 4
    assert m["mean_cost"] == pytest.approx(0.2) and m["success_rate"] == pytest.approx(0.75)
    assert m["cost_vs_planner"] == pytest.approx(10.0)
    assert rows[("planner", "mound")]["cost_vs_planner"] == pytest.approx(1.0)
    assert math.isinf(rows[("clone", "flat")]["cost_vs_planner"])  # planner 0, agent > 0
    assert rows[("planner", "flat")]["cost_vs_planner"] == 0.0
