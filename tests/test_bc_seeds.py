"""The BC seed-robustness benchmark: a tiny real run and its bad inputs."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "bc_seeds.py"
_spec = importlib.util.spec_from_file_location("bc_seeds", _PATH)
bs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bs)

ROW_KEYS = {"seed", "episodes", "success_rate", "mean_cost", "median_cost", "max_cost",
            "per_kind", "failures", "action_mse", "fit_s"}


def test_bc_seeds_rows_record_what_was_run_and_repeat_per_seed(tmp_path):
    from agents import demos
    from agents.config import load, to_dict
    from excav_gym.rules import RULES

    d = demos.collect(1, seed=0, kinds=("flat",), workers=1, progress=False)
    f = demos.save(d, tmp_path / "d.npz")
    cfg = tmp_path / "c.yaml"
    cfg.write_text("bc: {epochs: 2}\neval: {terrains: [flat, random], seed: 7}\n")
    out = tmp_path / "r.json"
    assert bs.main(["--demos", str(f), "--seeds", "0,1,0", "--episodes", "2", "--config",
                    str(cfg), "--out", str(out)]) == 0
    res = json.loads(out.read_text())
    # the header records what was run: the config's BC settings, kinds and task seed
    assert res["algo"] == "td3" and res["episodes"] == 2 and res["eval_seed"] == 7
    assert res["kinds"] == ["flat", "random"] and res["train_terrains"] == ["wide"]
    assert res["bc"] == to_dict(load(cfg).bc) and res["bc"]["epochs"] == 2
    assert (res["demo_episodes"], res["demo_transitions"], res["demo_env_steps"]) == (
        d.n_episodes, len(d), d.steps_used)
    rows = res["rows"]
    assert [r["seed"] for r in rows] == [0, 1, 0]
    for r in rows:
        assert set(r) == ROW_KEYS | {f"cost_{rule}" for rule in RULES}
        assert r["episodes"] == 4 and set(r["per_kind"]) == {"flat", "random"}
        kinds = r["per_kind"].values()
        # two tasks per kind: the totals are the kinds' means, success a multiple of 1/4
        assert r["success_rate"] == pytest.approx(sum(k["success_rate"] for k in kinds) / 2)
        assert r["mean_cost"] == pytest.approx(sum(k["mean_cost"] for k in kinds) / 2)
        assert 4 * r["success_rate"] == pytest.approx(round(4 * r["success_rate"]))
        assert sum(r[f"cost_{rule}"] for rule in RULES) == pytest.approx(r["mean_cost"])
        assert 0.0 <= r["median_cost"] <= r["max_cost"] and r["action_mse"] > 0
    # a seed is a fixed run; another seed is another one
    same = [{k: v for k, v in r.items() if k != "fit_s"} for r in (rows[0], rows[2])]
    assert same[0] == same[1]
    assert rows[0]["action_mse"] != rows[1]["action_mse"]
    # three seeds: IQM and the bootstrap CI over them (agents.stats), in the JSON and table
    from agents.stats import iqm

    agg = res["aggregate"]
    assert agg["success_rate"]["n"] == 3
    assert agg["mean_cost"]["iqm"] == pytest.approx(iqm([r["mean_cost"] for r in rows]))
    assert agg["mean_cost"]["ci_lo"] <= agg["mean_cost"]["iqm"] <= agg["mean_cost"]["ci_hi"]
    assert bs.aggregate(rows[:2]) is None
    assert "Over 3 seeds, IQM [95% stratified-bootstrap CI]" in out.with_suffix(".md").read_text()
    table = out.with_suffix(".md").read_text().splitlines()
    assert [ln.split("|")[1].strip() for ln in table if ln.startswith("| ")][1:] == ["0", "1", "0"]


def test_bc_seeds_bad_inputs_exit_2(tmp_path, capsys):
    assert bs.main(["--demos", str(tmp_path / "none.npz")]) == 2
    assert "none.npz does not exist" in capsys.readouterr().err
    assert bs.main(["--demos", str(tmp_path / "none.npz"), "--episodes", "0"]) == 2
    assert "--episodes 0 is invalid" in capsys.readouterr().err
    assert bs.main(["--demos", str(tmp_path / "none.npz"), "--seeds", ","]) == 2
    assert "--seeds ',' is invalid" in capsys.readouterr().err
