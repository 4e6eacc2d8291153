"""Behaviour fixed before the architecture change (issue 11): same plans, same episodes.

The cases and the recorder live in ``tests/golden/record.py``; ``golden.json`` was recorded
before the reorganisation. A difference here is a change of behaviour, not of layout.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

_SPEC = importlib.util.spec_from_file_location(
    "golden_record", Path(__file__).with_name("golden") / "record.py"
)
golden = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(golden)
DATA = json.loads(golden.GOLDEN.read_text())

ATOL = 1e-7  # float reordering in a refactor may move the last bits, never an episode
# A plan is an optimizer's stopping point: on another CPU (an AMD host against the Intel one
# that recorded golden.json) SLSQP's iterates differ in the last bits and it stops elsewhere
# within its tolerance. Measured: K_bf 7e-6 relative, joints 1e-3 rad, knot times 0.25 %
# (a length plan's duration is nearly free). A real change of behaviour moves far more.
PLAN_TOL = {"rtol": 5e-3, "atol": 2e-3}
# The timing of a minimum-*length* plan is nearly free (the joint path length barely depends
# on the intervals): where SLSQP stops along that valley moves with the last bits of its
# inputs. Measured: summing a Jacobian by matmul instead of einsum (1.5e-14 relative) moved
# the golden slope plan's interior knot times by up to 2.3 % and its duration by 0.3 %, with
# K_bf, path length and the joint samples inside PLAN_TOL. So a length plan's timing is
# checked at 5 %; everything else, and every time-objective plan, at PLAN_TOL.
LENGTH_TIMING = ("knots_t", "duration")
LENGTH_TIMING_TOL = {"rtol": 5e-2, "atol": 2e-3}
TIGHT = {"rtol": 1e-6, "atol": ATOL}


def _close(a, b, path: str, tol: dict[str, float] = TIGHT) -> None:
    if isinstance(a, dict):
        assert set(a) == set(b), f"{path}: keys differ: {sorted(set(a) ^ set(b))}"
        for k in a:
            _close(a[k], b[k], f"{path}.{k}", tol)
    elif isinstance(a, list):
        assert len(a) == len(b), f"{path}: length {len(a)} != {len(b)}"
        if a and all(isinstance(x, int | float) for x in a):
            np.testing.assert_allclose(a, b, err_msg=path, **tol)
        else:
            for i, (x, y) in enumerate(zip(a, b, strict=True)):
                _close(x, y, f"{path}[{i}]", tol)
    elif isinstance(a, bool) or isinstance(a, str) or a is None:
        assert a == b, f"{path}: {a!r} != {b!r}"
    else:
        np.testing.assert_allclose(a, b, err_msg=path, **tol)


@pytest.mark.parametrize("i", range(len(DATA["plans"])))
def test_plan_unchanged(i: int) -> None:
    entry = DATA["plans"][i]
    _close_plan(entry["case"], entry["result"], golden.plan_case(entry["case"]), f"plan{i}")


def _close_plan(case: dict, want: dict, got: dict, path: str) -> None:
    loose = LENGTH_TIMING if case["objective"] == "length" else ()
    assert set(want) == set(got), f"{path}: keys differ: {sorted(set(want) ^ set(got))}"
    for k in want:
        _close(want[k], got[k], f"{path}.{k}", LENGTH_TIMING_TOL if k in loose else PLAN_TOL)


@pytest.mark.parametrize("i", range(len(DATA["episodes"])))
def test_episode_unchanged(i: int) -> None:
    entry = DATA["episodes"][i]
    _close(entry["result"], golden.episode_case(entry["case"]), f"episode{i}")


def test_golden_comparison_can_fail() -> None:
    entry = DATA["episodes"][0]["result"]
    bumped = json.loads(json.dumps(entry))
    bumped["rewards"][3] += 1e-4
    with pytest.raises(AssertionError):
        _close(entry, bumped, "episode0")


def test_golden_plan_comparison_can_fail() -> None:
    case, entry = DATA["plans"][0]["case"], DATA["plans"][0]["result"]
    bumped = json.loads(json.dumps(entry))
    bumped["kbf"] *= 1.01
    with pytest.raises(AssertionError):
        _close_plan(case, entry, bumped, "plan0")
    slower = json.loads(json.dumps(entry))
    slower["duration"] *= 1.1
    with pytest.raises(AssertionError):
        _close_plan(case, entry, slower, "plan0")
