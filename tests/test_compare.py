"""agents.compare: the variants it trains and the seed summary (cost relative to the planner)."""

from __future__ import annotations

import math

import pytest

from agents.compare import KINDS, SMOKE, _same_demos, summary, variants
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


def test_variants_share_the_penalty_runs_demonstrations_only_when_identical() -> None:
    v = variants(TrainConfig(seed=1), 0.05, 3)
    assert _same_demos(v["lagrangian"], v["penalty"]) and _same_demos(v["dagger"], v["penalty"])
    flat_slope = variants(TrainConfig(train_terrains=("flat", "slope")), 0.05, 3)
    assert not _same_demos(flat_slope["dagger"], flat_slope["penalty"])  # dagger draws wide
    assert not _same_demos(v["penalty"], None)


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


def _ep(terrain, seed, cost, success=True):
    e = {"seed": seed, "terrain": terrain, "success": success, "reason": "success",
         "excavated_cm3": 10.0, "target_cm3": 10.0, "kbf": 1.0, "target": [0.8, 1.2],
         "kbf_in_band": True, "cycle_time_s": 5.0, "joint_path_rad": 1.0, "cost": cost,
         "steps": 50, "latency_ms": 2.0, "latency_max_ms": 9.0}
    return {**e, **{f"cost_rule{k}": cost / 8 for k in range(1, 9)}}


def test_planner_episodes_are_reused_from_an_earlier_evaluation(tmp_path) -> None:
    import json

    from agents.eval_tables import agent_rows
    from agents.planner_episodes import planner_episodes_from

    eps = [_ep(k, 100 + i, 0.01 * i) for k in ("flat", "mound", "steep") for i in range(3)]
    path = tmp_path / "results.json"
    path.write_text(json.dumps({"episodes": {"planner": eps, "policy": []}}))
    got = planner_episodes_from(path, ("mound", "flat"), 2, 100)
    assert [(e["terrain"], e["seed"]) for e in got] == [("mound", 100), ("mound", 101),
                                                         ("flat", 100), ("flat", 101)]
    rows = {r["terrain"]: r for r in agent_rows("planner", got, ("mound", "flat"), ("flat",))}
    assert set(rows) == {"mound", "flat", "held-out shapes", "all"}
    assert rows["mound"]["episodes"] == 2 and rows["mound"]["mean_cost"] == pytest.approx(0.005)
    assert rows["held-out shapes"]["episodes"] == 2 and rows["all"]["episodes"] == 4
    with pytest.raises(ValueError, match="no planner episode for terrain 'steep' task seed 103"):
        planner_episodes_from(path, ("steep",), 4, 100)
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ValueError, match="no planner episodes"):
        planner_episodes_from(tmp_path / "bad.json", ("flat",), 1, 100)


def test_a_later_planner_file_replaces_its_tasks_and_a_changed_draw_is_refused(tmp_path) -> None:
    import json

    from agents.planner_episodes import check_same_tasks, planner_episodes_from, task_seeds

    old = [{**_ep("steep", 100 + i, 1.0), "q0": [0.0, -1.0, 2.0, 3.0]} for i in range(3)]
    new = [{**_ep("steep", 101, 0.5), "q0": [0.0, -1.2, 2.1, 3.1]}]
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps({"episodes": {"planner": old}}))
    b.write_text(json.dumps({"episodes": {"planner": new}}))
    got = planner_episodes_from(f"{a},{b}", ("steep",), 3, 100)
    assert [e["cost"] for e in got] == [1.0, 0.5, 1.0]
    assert planner_episodes_from([b, a], ("steep",), 3, 100)[1]["cost"] == 1.0  # order counts
    run = {"policy": [{**_ep("steep", 100 + i, 0.1), "q0": e["q0"]} for i, e in enumerate(got)]}
    assert check_same_tasks(got, run) == 0
    with pytest.raises(ValueError, match="task seed 101 started at"):
        check_same_tasks(old, run)  # the old file's task 101 was another draw
    bare = [{k: v for k, v in e.items() if k != "q0"} for e in got]
    assert check_same_tasks(bare, run) == 3  # nothing to compare: counted, not passed over
    assert task_seeds("7, 9") == [7, 9]
    for bad in ("", "x", "-1"):
        with pytest.raises(ValueError, match="--task-seeds"):
            task_seeds(bad)


def test_planner_alone_on_chosen_task_seeds(tmp_path) -> None:
    import json

    from agents.evaluate import main

    args = ["--planner", "--terrains", "flat", "--task-seeds", "100001", "--out", str(tmp_path)]
    assert main(args) == 0
    eps = json.loads((tmp_path / "results.json").read_text())["episodes"]["planner"]
    assert [(e["terrain"], e["seed"]) for e in eps] == [("flat", 100001)]
    assert len(eps[0]["q0"]) == 4 and eps[0]["success"]
    assert main(args) == 0  # the second call takes the logged episode
    assert json.loads((tmp_path / "results.json").read_text())["episodes"]["planner"] == eps
    assert main(["--planner", "--terrains", "flat"]) == 2  # no --out: a one-line error


def test_pool_results_summarises_per_seed_files_and_refuses_other_planner_rows(tmp_path) -> None:
    import json

    from agents.compare import main, pool_results

    def write(name, agent_cost, planner_cost=0.1):
        rows = [_row("planner", "flat", planner_cost), _row("penalty RL", "flat", agent_cost)]
        p = tmp_path / name
        p.write_text(json.dumps({"meta": {}, "rows": rows, "episodes": {}}))
        return p

    a, b = write("a.json", 0.2), write("b.json", 0.4)
    rows, plan = pool_results([a, b])
    got = {r["agent"]: r for r in rows}
    assert got["penalty RL"]["seeds"] == 2 and got["penalty RL"]["episodes"] == 4
    assert got["penalty RL"]["mean_cost"] == pytest.approx(0.3)
    assert got["penalty RL"]["cost_vs_planner"] == pytest.approx(3.0)
    assert got["planner"]["seeds"] == 1 and plan[0]["mean_cost"] == 0.1
    other = write("c.json", 0.2, planner_cost=0.5)
    with pytest.raises(ValueError, match="planner rows differ"):
        pool_results([a, other])
    assert main(["--out", str(tmp_path / "o"), "--pool", f"{a},{b}"]) == 0
    assert (tmp_path / "o" / "comparison.md").is_file()
    assert main(["--out", str(tmp_path / "o"), "--pool", str(tmp_path / "nope.json")]) == 2


def test_planner_solved_rows_keep_only_the_held_out_tasks_the_planner_solved() -> None:
    from agents.eval_tables import PLANNER_SOLVED, planner_solved_rows

    eps = {"policy": [_ep("steep", 1, 1.0, False), _ep("steep", 2, 0.2), _ep("flat", 1, 0.0),
                      _ep("trench", 1, 0.4, False)],
           "planner": [_ep("steep", 1, 0.0, False), _ep("steep", 2, 0.1), _ep("flat", 1, 0.0),
                       _ep("trench", 1, 0.1)]}
    rows = {r["agent"]: r for r in planner_solved_rows(eps)}
    assert [r["agent"] for r in planner_solved_rows(eps)] == ["planner", "policy"]
    assert all(r["terrain"] == PLANNER_SOLVED and r["episodes"] == 2 for r in rows.values())
    # steep 1 (the planner failed) and flat (a training kind) are left out
    assert rows["policy"]["success_rate"] == 0.5
    assert rows["policy"]["mean_cost"] == pytest.approx(0.3)
    assert rows["planner"]["success_rate"] == 1.0
    assert planner_solved_rows({"policy": eps["policy"]}) == []


def test_pool_results_adds_the_planner_solved_rows_to_older_files(tmp_path) -> None:
    import json

    from agents.compare import pool_results
    from agents.eval_tables import PLANNER_SOLVED

    eps = {"policy": [_ep("steep", 1, 1.0, False), _ep("steep", 2, 0.2)],
           "planner": [_ep("steep", 1, 0.0, False), _ep("steep", 2, 0.1)]}
    rows = [_row("planner", "steep", 0.05), _row("policy", "steep", 0.6)]
    p = tmp_path / "old.json"
    p.write_text(json.dumps({"meta": {}, "rows": rows, "episodes": eps}))
    got = {(r["agent"], r["terrain"]): r for r in pool_results([p])[0]}
    assert got[("policy", PLANNER_SOLVED)]["mean_cost"] == pytest.approx(0.2)
    assert got[("policy", PLANNER_SOLVED)]["cost_vs_planner"] == pytest.approx(2.0)
