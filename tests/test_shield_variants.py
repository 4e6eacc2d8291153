"""benchmarks/shield_variants.py: shield variants of one run's policy on the same seeded
tasks, written as JSON; bad input is refused."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

import excav_gym  # noqa: F401

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "shield_variants.py"
_SPEC = importlib.util.spec_from_file_location("shield_variants", _PATH)
bench = importlib.util.module_from_spec(_SPEC)
sys.modules[_SPEC.name] = bench  # its dataclasses look their module up there
_SPEC.loader.exec_module(bench)


def test_two_variants_on_the_same_task_are_written(tmp_path, run_dir) -> None:
    out = tmp_path / "v.json"
    assert bench.main(["--run", str(run_dir), "--terrains", "flat", "--episodes", "1",
                       "--variants", "none,default", "--margin", "rule5=0.01",
                       "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["margins"] == {"rule5": 0.01}
    assert doc["variants"]["none"]["rows"] == []
    assert "out" in doc["variants"]["default"]["rows"]
    a, b = (doc["variants"][v]["kinds"]["flat"]["episodes_detail"][0] for v in ("none", "default"))
    assert a["q0"] == b["q0"]  # the same task for both
    for v in ("none", "default"):
        row = doc["variants"][v]["all"]
        assert row["episodes"] == 1 and sum(row["reasons"].values()) == 1


@pytest.mark.parametrize("args", [["--variants", "sideways"], ["--episodes", "0"],
                                  ["--margin", "rule5=big"]])
def test_bad_input_is_a_clear_error(args, run_dir, capsys) -> None:
    with pytest.raises(SystemExit):
        bench.main(["--run", str(run_dir), *args])
    err = capsys.readouterr().err
    assert args[1].split("=")[-1] in err
