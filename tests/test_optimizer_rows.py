"""The optimizer's rows of rules 4 and 5: the rules' own unit-direction margins, or with
``Setting.weighted_rules`` (the time objective's first solve) the norm-weighted forms;
both with exact Jacobians and the same feasible set."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planners.initial import initial_guess
from planners.problem import Layout, Problem, make_setting
from planners.request import PlanRequest


def _case(objective: str = "time"):
    req = PlanRequest.from_spec("slope:-0.05:8", start_x=0.7, kbf=(1.0, 1.25),
                                objective=objective, seed=0, vmax=0.3)
    setting = make_setting(req)
    layout = Layout(req.n_segments)
    x = initial_guess(setting, layout, np.random.default_rng(0), 2.0)
    return setting, layout, x


def test_time_and_fixed_finish_time_start_on_weighted_rows_free_length_does_not() -> None:
    assert _case("time")[0].weighted_rules
    assert not _case("length")[0].weighted_rules
    req = PlanRequest.from_spec("flat:0", start_x=0.7, kbf=(1.0, 1.25), objective="length",
                                finish_time=5.0)
    assert make_setting(req).weighted_rules


@pytest.mark.parametrize("name", ["rule4", "rule5"])
def test_weighted_rows_keep_the_sign_and_have_exact_jacobians(name: str) -> None:
    setting, layout, x = _case()
    unit = Problem(layout, dataclasses.replace(setting, weighted_rules=False), 5).rows(x)[name][0]
    prob = Problem(layout, setting, 5)
    c, jac = prob.rows(x)[name]
    assert not np.allclose(c, unit)  # the switch changes the rows ...
    np.testing.assert_array_equal(np.sign(c), np.sign(unit))  # ... not the feasible set
    h = 1e-7
    fd = np.empty_like(jac)
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        fd[:, i] = (Problem(layout, setting, 5).rows(x + e)[name][0]
                    - Problem(layout, setting, 5).rows(x - e)[name][0]) / (2 * h)
    np.testing.assert_allclose(jac, fd, atol=1e-5 * np.abs(jac).max())
