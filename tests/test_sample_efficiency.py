"""The sample-efficiency benchmark's accounting (no training: synthetic curves)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import SimpleNamespace

import pytest

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "sample_efficiency.py"
_spec = importlib.util.spec_from_file_location("sample_efficiency", _PATH)
se = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(se)


def _run(mode, curve, demo_steps=0, timesteps=100_000, seed=0):
    rl = se.steps_to(curve)
    return {"mode": mode, "seed": seed, "timesteps": timesteps, "curve": curve,
            "rl_steps_to_80": rl, "demo_steps": demo_steps,
            "steps_to_80": None if rl is None else rl + demo_steps, "wall_s": 1.0}


def _curve(*pairs):
    return [{"steps": s, "success_rate": r} for s, r in pairs]


def test_steps_to_threshold():
    assert se.steps_to(_curve((0, 0.1), (5000, 0.79), (10000, 0.8))) == 10000
    assert se.steps_to(_curve((0, 0.0), (5000, 0.5))) is None


def test_speedup_counts_demo_steps_and_bounds_scratch():
    runs = [_run("none", _curve((0, 0.0), (50_000, 0.2), (100_000, 0.3))),
            _run("bc", _curve((0, 0.9), (5000, 0.9)), demo_steps=10_000, timesteps=20_000)]
    rows = {r["mode"]: r for r in se.summarise(runs, 20_000)}
    # scratch never got there: its own 100k steps are the lower bound, not the 20k of bc
    assert rows["bc"]["median_steps_to_80"] == 10_000
    assert rows["bc"]["speedup_vs_scratch"] == pytest.approx(10.0)
    assert rows["bc"]["speedup_kind"] == "lower bound"
    runs[0] = _run("none", _curve((0, 0.0), (40_000, 0.85)))
    rows = {r["mode"]: r for r in se.summarise(runs, 20_000)}
    assert rows["bc"]["speedup_vs_scratch"] == pytest.approx(4.0)
    assert rows["bc"]["speedup_kind"] == "exact"


def test_include_checks_the_settings(tmp_path):
    old = {"algo": "td3", "timesteps": 100_000, "every": 5000, "curve_episodes": 10,
           "runs": [_run("none", _curve((0, 0.0)))]}
    f = tmp_path / "scratch.json"
    f.write_text(json.dumps(old))
    a = SimpleNamespace(include=[f], algo="td3", every=5000, curve_episodes=10)
    runs = se.included_runs(a)
    assert runs[0]["timesteps"] == 100_000 and runs[0]["included_from"] == str(f)
    with pytest.raises(ValueError, match="its every=5000 differs from this run's 2000"):
        se.included_runs(SimpleNamespace(include=[f], algo="td3", every=2000, curve_episodes=10))
    with pytest.raises(ValueError, match="cannot read it"):
        se.included_runs(SimpleNamespace(include=[tmp_path / "no.json"], algo="td3", every=5000,
                                         curve_episodes=10))


def test_run_entry_reads_a_run_folder(tmp_path):
    from agents.config import TrainConfig, dump
    from excav_gym.fileio import write_json_atomic, write_text_atomic

    d = tmp_path / "run"
    d.mkdir()
    write_text_atomic(d / "config.yaml", dump(TrainConfig(warmstart="none", timesteps=200_000, seed=3)))
    write_json_atomic(d / "learning_curve.json", _curve((0, 0.0), (150_000, 0.9)))
    write_json_atomic(d / "status.json", {"state": "complete", "wall_s": 12.5})
    e = se.run_entry(d)
    assert (e["mode"], e["seed"], e["timesteps"]) == ("none", 3, 200_000)
    assert e["steps_to_80"] == 150_000 and e["demo_steps"] == 0 and e["wall_s"] == 12.5
    # a run stopped early counts the steps it reached, not its budget (the scratch bound)
    write_json_atomic(d / "status.json", {"state": "interrupted", "steps": 131_072, "wall_s": 9.0})
    e = se.run_entry(d)
    assert e["timesteps"] == 150_000 and e["planned_timesteps"] == 200_000 and not e["complete"]
    write_json_atomic(d / "learning_curve.json", _curve((0, 0.0), (130_000, 0.1)))
    e = se.run_entry(d)
    assert e["timesteps"] == 131_072 and e["steps_to_80"] is None
    (row,) = se.summarise([e], 200_000)
    (d / "status.json").unlink()
    with pytest.raises(ValueError, match="is not a run folder"):
        se.run_entry(d)


def test_final_success_iqm_and_ci_from_three_seeds():
    runs = [_run("bc", _curve((0, 0.5), (5000, v)), seed=i) for i, v in enumerate((0.6, 0.8, 1.0))]
    (row,) = se.summarise(runs, 5000)
    st = row["final_success_stats"]
    assert st["n"] == 3 and st["iqm"] == pytest.approx(0.8)
    assert 0.6 <= st["ci_lo"] <= 0.8 <= st["ci_hi"] <= 1.0
    assert "80% [" in se.markdown([row])
    (one,) = se.summarise(runs[:1], 5000)
    assert one["final_success_stats"]["ci_lo"] is None and "(n=1)" in se.markdown([one])
