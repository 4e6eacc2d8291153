"""The optimizer's rows of rules 4 and 5: unit-direction margins by default, the
norm-weighted forms (``planners.problem.constraints.WEIGHTED``) as an experiment switch,
both with exact Jacobians and the same feasible set."""

from __future__ import annotations

import numpy as np
import pytest

import planners.problem.constraints as C
from planners.initial import initial_guess
from planners.problem import Layout, Problem, make_setting
from planners.request import PlanRequest


def _rows(weighted: bool, monkeypatch, x=None):
    monkeypatch.setattr(C, "WEIGHTED", weighted)
    req = PlanRequest.from_spec("slope:-0.05:8", start_x=0.7, kbf=(1.0, 1.25),
                                objective="time", seed=0, vmax=0.3)
    setting = make_setting(req)
    layout = Layout(req.n_segments)
    if x is None:
        x = initial_guess(setting, layout, np.random.default_rng(0), 2.0)
    return Problem(layout, setting, 5), x


@pytest.mark.parametrize("name", ["rule4", "rule5"])
def test_weighted_rows_keep_the_sign_and_have_exact_jacobians(name: str, monkeypatch) -> None:
    prob_u, x = _rows(False, monkeypatch)
    unit = prob_u.rows(x)[name][0]
    prob_w, _ = _rows(True, monkeypatch, x)
    c, jac = prob_w.rows(x)[name]
    assert not np.allclose(c, unit)  # the switch changes the rows ...
    np.testing.assert_array_equal(np.sign(c), np.sign(unit))  # ... not the feasible set
    h = 1e-7
    fd = np.empty_like(jac)
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        fd[:, i] = (Problem(prob_w.layout, prob_w.setting, 5).rows(x + e)[name][0]
                    - Problem(prob_w.layout, prob_w.setting, 5).rows(x - e)[name][0]) / (2 * h)
    np.testing.assert_allclose(jac, fd, atol=1e-5 * np.abs(jac).max())
