"""benchmarks/clearance_coverage.py: the coverage check runs and reports every link."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "clearance_coverage.py"
_SPEC = importlib.util.spec_from_file_location("clearance_coverage", _PATH)
cov = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(cov)


def test_every_link_is_reported_and_measured_reaches_add_up(tmp_path) -> None:
    res = cov.measure(poses=15, seed=1)
    assert set(res["links"]) == set(cov.LINKS)
    measured = [w for w in res["links"].values() if w["reach_below_m"] is not None]
    assert measured  # the wrists come near the soil in some of 15 digging poses
    for w in measured:
        assert math.isfinite(w["reach_below_m"]) and len(w["q"]) == 3
        assert w["reach_below_m"] == pytest.approx(w["spheres_lowest_z"] - w["link_lowest_z"])
    assert cov.main(["--poses", "3", "--out", str(tmp_path / "c.json")]) == 0
    assert (tmp_path / "c.json").is_file()


def test_bad_pose_count_is_refused() -> None:
    with pytest.raises(SystemExit):
        cov.main(["--poses", "0"])
