"""benchmarks/noise_cost.py: a run's policy with and without action noise on the same
seeded tasks, written as JSON; bad input is refused."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "noise_cost.py"
_SPEC = importlib.util.spec_from_file_location("noise_cost", _PATH)
bench = importlib.util.module_from_spec(_SPEC)
sys.modules[_SPEC.name] = bench
_SPEC.loader.exec_module(bench)


def test_noise_levels_on_the_same_task_are_written(tmp_path, run_dir) -> None:
    out = tmp_path / "n.json"
    assert bench.main(["--run", str(run_dir), "--terrains", "flat", "--episodes", "1",
                       "--noise", "0,0.5", "--out", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [r["noise"] for r in rows] == [0.0, 0.5]
    assert all(r["episodes"] == 1 and r["cost"] >= r["cost_rule4"] >= 0.0 for r in rows)
    again = bench.run(run_dir, ["flat"], [0.5], 1, 200000)
    assert again[0]["cost"] == rows[1]["cost"]  # seeded noise: the same episode again


@pytest.mark.parametrize("args", [["--noise", "-0.1"], ["--noise", "loud"],
                                  ["--episodes", "0"]])
def test_bad_input_is_a_clear_error(args, run_dir, capsys) -> None:
    with pytest.raises(SystemExit):
        bench.main(["--run", str(run_dir), *args])
    assert args[1] in capsys.readouterr().err
