"""benchmarks/planner_bench.py: timings as ratios to a reference, fallbacks apart, JSON."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_SPEC = importlib.util.spec_from_file_location("planner_bench", ROOT / "benchmarks" / "planner_bench.py")
bench = importlib.util.module_from_spec(_SPEC)
sys.modules["planner_bench"] = bench
_SPEC.loader.exec_module(bench)


def _rec(name, status="success", fallback=False, solve=0.5, duration=3.0):
    return {"group": "paper", "name": name, "terrain": "flat:0", "start_x": 0.6, "kbf": [1, 1.25],
            "status": status, "fallback": fallback, "solve_time_s": solve, "iterations": 10,
            "starts": 1, "duration": duration, "max_violation": 0.0, "message": "m",
            "kbf_achieved": 1.1}


def test_summary_counts_fallbacks_apart_and_gives_ratios():
    recs = [_rec("a", solve=0.1), _rec("b", fallback=True, solve=0.3),
            _rec("c", status="infeasible", solve=0.5, duration=None)]
    s = bench.summarize(recs, ref=0.05)
    assert (s["n"], s["success"], s["fallbacks"]) == (3, 1, 1)
    assert s["median_s"] == pytest.approx(0.3) and s["median_x_ref"] == pytest.approx(6.0)
    assert s["max_x_ref"] == pytest.approx(10.0) and s["mean_duration"] == pytest.approx(3.0)
    met = bench.targets_met(s, "time")
    assert met["median_x_ref"]["met"] is True and met["success_rate"]["met"] is False
    assert bench.summarize(recs, ref=None)["median_x_ref"] is None


def test_paper_conditions_are_the_compare_conditions():
    from planners.compare.conditions import CONDITIONS

    specs = bench.paper_conditions()
    assert [s["name"] for s in specs] == [c.name for c in CONDITIONS] and len(specs) == 12
    sweep = bench.sweep_requests(20, 0)
    assert all(0.55 <= s["start_x"] <= 0.85 and 1.0 <= s["kbf"][0] <= 3.0 for s in sweep)
    assert sweep == bench.sweep_requests(20, 0)


def test_main_writes_json_with_reference_ratios(tmp_path, capsys):
    ref = tmp_path / "ref.py"
    ref.write_text("print(0.05)\n")
    out = tmp_path / "bench.json"
    rc = bench.main(["--limit", "1", "--cli", "0", "--ref", str(ref), "--out", str(out),
                     "--no-progress"])
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["complete"] and d["reference_s"] == pytest.approx(0.05)
    (r,) = d["results"]
    assert r["name"] == "x0.6_z0_k1" and r["status"] == "success"
    assert r["x_ref"] == pytest.approx(r["solve_time_s"] / 0.05)
    assert set(d["durations"]) == {"x0.6_z0_k1"} and d["durations"]["x0.6_z0_k1"] == r["duration"]
    assert d["summary"]["paper"]["fallbacks"] == 0
    assert "x ref" in capsys.readouterr().out and out.with_suffix(".md").exists()
    assert bench.main(["--method", "nope", "--out", str(out)]) == 2
