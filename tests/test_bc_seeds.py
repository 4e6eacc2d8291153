"""The BC seed-robustness benchmark: a tiny real run and its bad inputs."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "bc_seeds.py"
_spec = importlib.util.spec_from_file_location("bc_seeds", _PATH)
bs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bs)


def test_bc_seeds_tiny_run_writes_rows(tmp_path):
    from agents import demos

    d = demos.collect(1, seed=0, kinds=("flat",), workers=1, progress=False)
    f = demos.save(d, tmp_path / "d.npz")
    cfg = tmp_path / "c.yaml"
    cfg.write_text("bc: {epochs: 2}\n")
    out = tmp_path / "r.json"
    assert bs.main(["--demos", str(f), "--seeds", "0,1", "--episodes", "1", "--config",
                    str(cfg), "--out", str(out)]) == 0
    res = json.loads(out.read_text())
    assert [r["seed"] for r in res["rows"]] == [0, 1]
    for r in res["rows"]:
        assert r["episodes"] == 3 and 0.0 <= r["success_rate"] <= 1.0
        assert set(r["per_kind"]) == {"flat", "slope", "random"}
        assert r["mean_cost"] >= 0 and r["cost_rule4"] >= 0
    assert res["demo_env_steps"] >= res["demo_transitions"] == len(d)
    assert "| seed |" in out.with_suffix(".md").read_text()


def test_bc_seeds_bad_inputs_exit_2(tmp_path, capsys):
    assert bs.main(["--demos", str(tmp_path / "none.npz")]) == 2
    assert "none.npz does not exist" in capsys.readouterr().err
    assert bs.main(["--demos", str(tmp_path / "none.npz"), "--episodes", "0"]) == 2
    assert "--episodes 0 is invalid" in capsys.readouterr().err
