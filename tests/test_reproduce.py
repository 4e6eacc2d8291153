"""``python -m planners reproduce``: aggregation, findings and the JSON schema (fast, from
synthetic task results), the grid widening of Table I, and ``--quick`` end to end (slow)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planners.compare.conditions import CONDITIONS
from planners.reproduce import aggregate, kbf_stats
from planners.reproduce.config import ReproduceConfig
from planners.reproduce.run import tasks

ROOT = Path(__file__).resolve().parents[1]


def _t1(cond, tp_len, one_len, on_bound=False):
    p = {"l_p": 0.15, "alpha_p": 0.4, "l_d": 0.0, "r": 0.4, "alpha_p_deg": 22.9,
         "on_bound": on_bound, "on_bound_axes": [], "l_d_zero": True}
    return {"name": cond.name, "condition": {"x": cond.x, "z": cond.z, "kbf": cond.kbf},
            "kbf_band": [cond.kbf, cond.kbf + 0.25], "wall_time_s": 1.0,
            "methods": {"three-phase": {"status": "success", "joint_length": tp_len,
                                        "arc_length": 2.0, "params": p, "grid_rounds": 3,
                                        "grid_best": {"joint_length": tp_len * 1.1}},
                        "one-stage": {"status": "success", "joint_length": one_len,
                                      "arc_length": 1.0}}}


def _t2(cond, durations):
    methods = {}
    for name, ds in durations.items():
        ok = [d for d in ds if d is not None]
        a = np.asarray(ok) if ok else None
        methods[name] = {"durations": ds, "successes": len(ok), "fallbacks": ds.count(None) // 2,
                         "starts": len(ds), "solve_time_s": 1.5, "kbf_mean": 2.1,
                         "min": float(a.min()) if ok else None,
                         "mean": float(a.mean()) if ok else None,
                         "std": float(a.std()) if ok else None, "runs": []}
    return {"name": cond.name, "condition": {"x": cond.x, "z": cond.z, "kbf": cond.kbf},
            "methods": methods, "wall_time_s": 2.0}


def _levels(slope=0.0, fast=0.0, rise=0.3, seeds=5):
    """Synthetic V-A levels: weight = 2 + rise * K + terrain/speed offsets + noise."""
    rng = np.random.default_rng(0)
    out = {}
    for name in ("flat-slow", "slope-slow", "flat-fast", "slope-fast"):
        off = (slope if "slope" in name else 0.0) + (fast if "fast" in name else 0.0)
        lv = []
        for k in (1.0, 1.5, 2.0, 2.5):
            trials = []
            for s in range(seeds):
                w = 2.0 + rise * k + off + 0.01 * rng.standard_normal() + 0.001 * s
                trials.append({"seed": s, "valid": True, "weight_n": w, "fill": w / 4.0,
                               "density": 1000.0})
            lv.append({"kbf": k, "trials": trials, "wall_time_s": 1.0})
        out[name] = lv
    return out


def test_table1_summary_ratios_in_both_metrics():
    conds = [_t1(c, 0.02, 0.005) for c in CONDITIONS[:3]]
    s = aggregate.table1_summary(conds)
    assert s["mean_joint_length_ratio"] == pytest.approx(0.25)
    assert s["mean_arc_length_ratio"] == pytest.approx(0.5)
    assert s["on_bound_count"] == 0 and s["l_d_zero_count"] == 3
    assert s["mean_paper_joint_length_ratio"] is not None


def test_table2_summary_counts_fallbacks_apart():
    d = {"two-stage": [6.0, 7.0, None], "two-stage-length": [4.0, 4.0, 4.0],
         "one-stage": [3.0, None, None], "one-stage-warm": [3.5, 3.5, 3.5]}
    s = aggregate.table2_summary([_t2(c, d) for c in CONDITIONS[:2]])
    assert s["methods"]["one-stage"]["successes"] == 2 and s["methods"]["one-stage"]["fallbacks"] == 2
    assert s["methods"]["two-stage-length"]["identical_std0"] == 2
    r = s["ratios"]["one-stage/two-stage"]
    assert r["mean_ratio"] == pytest.approx(3.0 / 6.5)
    assert s["ratios"]["one-stage/two-stage-length"]["min_ratio"] == pytest.approx(0.75)
    assert set(s["paper_ratios"]) == {"min_ratio", "mean_ratio", "std_ratio"}


def test_findings_detect_the_papers_effects_and_their_absence():
    yes = kbf_stats.findings(_levels(slope=0.2, fast=0.2, rise=0.3))
    assert yes["a"]["reproduced"] and yes["b"]["reproduced"]
    assert yes["c"]["reproduced"] and yes["d"]["reproduced"]
    no = kbf_stats.findings(_levels(slope=-0.2, fast=-0.2, rise=-0.3))
    assert not no["b"]["reproduced"] and not no["c"]["reproduced"] and not no["d"]["reproduced"]
    for f in no.values():
        assert isinstance(f["reproduced"], bool) and "statistic" in f


def test_write_all_schema(tmp_path):
    from planners.reproduce.report import write_all

    cfg = ReproduceConfig.quick_config()
    ts = tasks(cfg)
    results = {}
    lv = _levels()
    for t in ts:
        cond = next((c for c in CONDITIONS if t.kwargs.get("cond") == {"x": c.x, "z": c.z, "kbf": c.kbf}), None)
        if t.kind == "t1":
            results[t.key] = _t1(cond, 0.02, 0.006)
        elif t.kind == "t2":
            results[t.key] = _t2(cond, {m: [5.0] for m in t.kwargs["methods"]})
        else:
            name = t.group.removeprefix("kbf_")
            src = next(v for v in lv[name] if v["kbf"] == t.kwargs["kbf"])
            results[t.key] = {**src, "terrain": t.kwargs["terrain"],
                              "finish_time": t.kwargs["finish_time"],
                              "weights_n": [x["weight_n"] for x in src["trials"]]}
    write_all(cfg, ts, results, tmp_path, 1.0, 1)
    t1 = json.loads((tmp_path / "table1.json").read_text())
    for c in t1["conditions"]:
        tp = c["methods"]["three-phase"]
        assert {"joint_length", "arc_length"} <= set(tp) and isinstance(tp["params"]["on_bound"], bool)
        assert {"joint_length", "arc_length"} <= set(c["methods"]["one-stage"])
    t2 = json.loads((tmp_path / "table2.json").read_text())
    for block in (t2, t2["narrow"]):
        for c in block["conditions"]:
            for m in c["methods"].values():
                assert {"durations", "successes", "fallbacks", "solve_time_s"} <= set(m)
    k = json.loads((tmp_path / "kbf_soil.json").read_text())
    assert set(k["findings"]) == {"a", "b", "c", "d"}
    assert all(isinstance(f["reproduced"], bool) and f["statistic"] for f in k["findings"].values())
    for c in k["conditions"]:
        assert c["levels"] and all(isinstance(t["weight_n"], float) for lvl in c["levels"] for t in lvl["trials"])
    assert k["full_bucket"]["density_matching_paper_kg_m3"] == pytest.approx(1.6 / (4e-4 * 9.81))
    for name in ("table1.md", "table2.md", "sensitivity.md", "kbf_soil.md", "kbf_soil.png", "README.md"):
        assert (tmp_path / name).stat().st_size > 0


def test_grid_widening_moves_the_optimum_inside():
    from planners.baselines.three_phase import ThreePhaseGrid
    from planners.reproduce.table1 import _extend, _on_ends, search_grid
    from planners.request import PlanRequest

    assert _extend((0.02, 0.1), +1, False) == (0.02, 0.1, 0.15, 0.225)
    assert _extend((20.0, 30.0), -1, True) == (10.0, 15.0, 20.0, 30.0)
    g = ThreePhaseGrid(l_p=(0.05, 0.1), alpha_p_deg=(20.0, 30.0), r=(0.05, 0.1), n_drag=2)
    assert _on_ends(g, {"l_p": 0.1, "alpha_p_deg": 25.0, "r": 0.05}) == {"l_p": 1, "r": -1}
    req = PlanRequest.from_spec("flat:0", start_x=0.8, kbf=(2.0, 2.25))
    res, grid, hist = search_grid(req, g)
    assert res.success and len(hist) >= 2
    assert not hist[-1]["on_ends"]  # the last search's optimum is inside every axis


def test_config_rejects_unknown_parts_and_conditions():
    with pytest.raises(ValueError, match="part"):
        ReproduceConfig(parts=("table3",))
    with pytest.raises(ValueError, match="condition"):
        ReproduceConfig(conditions=("x9_z0_k1",))


def test_help_lists_reproduce():
    p = subprocess.run([sys.executable, "-m", "planners", "reproduce", "--help"], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "--quick" in p.stdout


@pytest.mark.slow
def test_reproduce_quick_end_to_end(tmp_path):
    p = subprocess.run([sys.executable, "-m", "planners", "reproduce", "--quick", "--out",
                        str(tmp_path), "--no-progress"], cwd=ROOT, capture_output=True,
                       text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-2000:]
    k = json.loads((tmp_path / "kbf_soil.json").read_text())
    assert all(lvl["trials"] for c in k["conditions"] for lvl in c["levels"])
    t1 = json.loads((tmp_path / "table1.json").read_text())
    assert all(not c["methods"]["three-phase"]["params"]["on_bound"] for c in t1["conditions"])
