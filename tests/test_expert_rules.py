"""benchmarks/expert_rules.py: the executed rule costs add up and bad input is refused."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "expert_rules.py"
_SPEC = importlib.util.spec_from_file_location("expert_rules", _PATH)
bench = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(bench)


def test_one_episode_per_box_is_measured_and_written(tmp_path) -> None:
    out = tmp_path / "e.json"
    assert bench.main(["--objective", "length", "--box", "restart", "--episodes", "1",
                       "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    (run,) = doc["runs"]
    (ep,) = run["episodes"]
    assert run["box"] == "restart" and ep["seed"] == 1000
    assert ep["cost"] == pytest.approx(sum(ep["rules"].values()))
    assert run["mean_cost"] == pytest.approx(ep["cost"])
    assert ep["plan_duration_s"] > 0


@pytest.mark.parametrize("args", [["--box", "sideways"], ["--objective", "fast"],
                                  ["--episodes", "0"]])
def test_bad_input_is_refused(args, capsys) -> None:
    with pytest.raises(SystemExit):
        bench.main(args)
    assert "is invalid" in capsys.readouterr().err
