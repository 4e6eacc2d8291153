"""agents.productivity_compare: paired scheduler-vs-procedure statistics."""

from __future__ import annotations

import json

import pytest

from agents import productivity_compare as pc


def _run(tmp_path, name, rows):
    d = tmp_path / name
    d.mkdir()
    eps = [{"seed": s, "cycles": c, "total_time": t, "cost": k, "success": ok}
           for s, c, t, k, ok in rows]
    (d / "results.json").write_text(json.dumps({"episodes": eps}))
    return d


def test_paired_differences_match_by_seed(tmp_path):
    a = _run(tmp_path, "a", [(1, 2, 50.0, 0.2, True), (2, 3, 80.0, 0.0, True), (9, 1, 1.0, 0.0, True)])
    b = _run(tmp_path, "b", [(2, 4, 100.0, 0.4, True), (1, 12, 170.0, 1.2, False)])
    r = pc.paired(pc.load(a), pc.load(b))
    assert r["n"] == 2 and r["success"] == [2, 1]          # seed 9 has no partner
    assert r["mean_dcycles"] == pytest.approx(((2 - 12) + (3 - 4)) / 2)
    assert r["mean_dtime"] == pytest.approx(((50 - 170) + (80 - 100)) / 2)
    assert r["fewer_cycles"] == 2 and r["more_cycles"] == 0
    assert r["only_a"] == [1] and r["only_b"] == []
    assert r["cost_per_cycle"] == pytest.approx([(0.1 + 0.0) / 2, (0.1 + 0.1) / 2])
    assert r["long"] == [0, 1]                 # seed 1: 12 cycles for b
    assert r["short_mean_cycles"] == [3.0, 4.0]  # seed 2 only: neither long there
    lo, hi = r["ci_dcycles"]
    assert lo <= r["mean_dcycles"] <= hi and lo == -10 and hi == -1


def test_pooled_keeps_pairs_apart(tmp_path):
    a1 = _run(tmp_path, "a1", [(1, 2, 50.0, 0.0, True)])
    b1 = _run(tmp_path, "b1", [(1, 4, 100.0, 0.0, True)])
    a2 = _run(tmp_path, "a2", [(1, 6, 120.0, 0.0, False)])
    r = pc.pooled([(pc.load(a1), pc.load(b1)), (pc.load(a2), pc.load(b1))])
    assert r["n"] == 2 and r["mean_dcycles"] == pytest.approx(0.0) and r["only_b"] == [[1, 1]]


def test_cli_table_and_bad_input(tmp_path, capsys):
    a = _run(tmp_path, "a", [(1, 2, 50.0, 0.0, True)])
    b = _run(tmp_path, "b", [(1, 4, 100.0, 0.0, True)])
    out = tmp_path / "cmp.json"
    assert pc.main([str(a), str(b), "--json", str(out)]) == 0
    assert "| a vs b | 1 |" in capsys.readouterr().out
    assert json.loads(out.read_text())["comparisons"][0]["mean_dtime"] == -50.0
    c = _run(tmp_path, "c", [(7, 2, 50.0, 0.0, True)])
    assert pc.main([str(a), str(c)]) == 2
    assert "share no terrain seed" in capsys.readouterr().err
    assert pc.main([str(a), str(tmp_path / "missing")]) == 2
    assert pc.main(["--pairs", str(a), str(b), str(a)]) == 2


def _cycle(reason, cost, feasible=True, decide=1.0):
    return {"dig_reason": reason, "cost": cost, "feasible": feasible, "decide_s": decide}


def test_cycle_breakdown_splits_cycles_and_cost_by_outcome():
    eps = [{"seed": 1, "per_cycle": [_cycle("success", 0.1), _cycle("arm_contact", 2.0),
                                     _cycle("no_plan", 0.0, feasible=False, decide=7.0)]},
           {"seed": 2, "per_cycle": [_cycle("success", 0.3), _cycle("left_terrain", 1.0),
                                     _cycle("arm_contact", 0.5)]}]
    r = pc.cycle_breakdown(eps)
    assert r["episodes"] == 2 and r["cycles"] == 6 and r["cost"] == pytest.approx(3.9)
    assert r["digs_done"] == 2 and r["cost_per_done_dig"] == pytest.approx(0.2)
    assert r["digs_ended"] == {"arm_contact": {"cycles": 2, "cost": 2.5},
                               "left_terrain": {"cycles": 1, "cost": 1.0}}
    assert r["no_dig"] == 1 and r["decide_s_per_cycle"] == pytest.approx(12.0 / 6)
    with pytest.raises(ValueError, match="per_cycle"):
        pc.cycle_breakdown([{"seed": 3}])


def test_cli_cycles_table_lists_each_folder_once(tmp_path, capsys):
    def run(name, reason):
        d = tmp_path / name
        d.mkdir()
        e = {"seed": 1, "cycles": 1, "total_time": 20.0, "cost": 0.5, "success": True,
             "per_cycle": [_cycle(reason, 0.5)]}
        (d / "results.json").write_text(json.dumps({"episodes": [e]}))
        return str(d)

    a, b, c = run("a", "success"), run("b", "arm_contact"), run("c", "success")
    out = tmp_path / "cmp.json"
    assert pc.main([a, b, c, "--cycles", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert text.count("| a | 1 | 1 |") == 1 and "arm_contact 1 (0.50)" in text
    assert [r["run"] for r in json.loads(out.read_text())["cycles"]] == ["a", "b", "c"]
