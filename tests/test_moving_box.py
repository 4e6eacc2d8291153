"""The moving-box SLSQP (planners.problem.moving_box) and the one-stage repairs that go
with it: retiming to the dense joint-rate limits, the K_bf bias of the refinement."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from scipy.optimize import minimize

from planners.initial import initial_guess
from planners.one_stage import (
    _check_x,
    attempt,
    only_rates_fail,
    plan,
    refine,
    retime_to_limits,
)
from planners.problem import Layout, Problem, make_setting
from planners.problem.moving_box import MovingBox, kernel_segment, moving_box
from planners.problem.setting import check_setting
from planners.request import PlanRequest

# a small smooth problem: min c.x + |x|^2/2 s.t. b - A x - (W x)^2/2 >= 0 (as the reference)
_RNG = np.random.default_rng(3)
_N, _M = 6, 20
_A = _RNG.normal(size=(_M, _N))
_B = _RNG.uniform(1, 2, _M)
_C = _RNG.normal(size=_N) * 3
_W = _RNG.normal(size=(_M, _N)) * 0.1


def _fun(x):
    return float(_C @ x + 0.5 * x @ x), _C + x


def _rows(x):
    return _B - _A @ x - 0.5 * (_W @ x) ** 2, -_A - (_W @ x)[:, None] * _W


def test_kernel_with_a_wide_box_is_scipys_slsqp() -> None:
    """With a box that never binds, one segment is SciPy's SLSQP: same optimum and count of
    iterations as ``minimize(method="SLSQP")`` (the reverse-communication contract)."""
    bounds = np.array([[-50.0, 50.0]] * _N)
    opts = MovingBox(radius=1e3, radius_max=1e3, stall_line=99)
    seg = kernel_segment(_fun, _rows, 0, np.zeros(_N), bounds, _N, 100, opts)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = minimize(lambda x: _fun(x)[0], np.zeros(_N), jac=lambda x: _fun(x)[1],
                       method="SLSQP", bounds=[tuple(b) for b in bounds],
                       constraints=[{"type": "ineq", "fun": lambda x: _rows(x)[0],
                                     "jac": lambda x: _rows(x)[1]}],
                       options={"maxiter": 100, "ftol": opts.acc})
    assert ref.success and seg.mode == 0
    np.testing.assert_allclose(seg.x, ref.x, atol=1e-9)
    assert seg.iterations == ref.nit


def test_moving_box_reaches_the_optimum_in_small_steps() -> None:
    """A box far smaller than the distance to the optimum: the iterates walk there (the box
    grows after full steps) and the result is the constrained optimum."""
    bounds = np.array([[-50.0, 50.0]] * _N)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = minimize(lambda x: _fun(x)[0], np.zeros(_N), jac=lambda x: _fun(x)[1],
                       method="SLSQP", constraints=[{"type": "ineq", "fun": lambda x: _rows(x)[0],
                                                     "jac": lambda x: _rows(x)[1]}])
    assert np.max(np.abs(ref.x)) > 0.5  # the optimum is many first boxes away
    x, it, ok, msg = moving_box(_fun, _rows, 0, np.zeros(_N), bounds, _N, 200,
                                MovingBox(radius=0.05, radius_max=0.2))
    assert ok, msg
    assert _fun(x)[0] == pytest.approx(ref.fun, rel=1e-3, abs=1e-4)
    assert np.min(_rows(x)[0]) >= -1e-6


def test_moving_box_restores_feasibility_from_an_infeasible_start() -> None:
    """Started outside the feasible set, the result is a feasible iterate."""
    x0 = np.full(_N, 4.0)
    assert np.min(_rows(x0)[0]) < -1.0
    bounds = np.array([[-50.0, 50.0]] * _N)
    x, _, ok, msg = moving_box(_fun, _rows, 0, x0, bounds, _N, 200, MovingBox())
    assert ok, msg
    assert np.min(_rows(x)[0]) >= -1e-6


def test_multiplicative_box_keeps_intervals_positive_and_fixed_ones_fixed() -> None:
    """Variables after ``n_add`` move by factors (like the intervals): with one of them
    fixed by equal bounds, it never moves, and the others stay positive."""
    def fun(x):
        return float(np.sum(x[1:])), np.r_[0.0, np.ones(2)]

    def rows(x):  # x1 * x2 >= 1 (a "duration" product), x0 free
        return np.array([x[1] * x[2] - 1.0]), np.array([[0.0, x[2], x[1]]])

    bounds = np.array([[-1.0, 1.0], [0.1, 10.0], [2.0, 2.0]])
    x, _, ok, _ = moving_box(fun, rows, 0, np.array([0.0, 5.0, 2.0]), bounds, 1, 100)
    assert ok
    assert x[2] == 2.0
    assert x[1] == pytest.approx(0.5, rel=1e-4)


def _time_case():
    req = PlanRequest.from_spec("flat:0", start_x=0.6, kbf=(1.0, 1.25), objective="time",
                                seed=0, vmax=0.3)
    setting = make_setting(req)
    layout = Layout(req.n_segments)
    return req, setting, layout


def test_retime_repairs_only_joint_rates_and_keeps_the_path() -> None:
    """A solved plan made too fast (every interval halved) fails the dense check on joint
    rates alone; retiming stretches every interval by one factor so it passes, with the
    same path (same K_bf) and a factor of about 2."""
    req, setting, layout = _time_case()
    x0 = initial_guess(setting, layout, np.random.default_rng(0), 2.0)
    a = attempt(req, setting, x0)
    assert a.check.ok
    checker = check_setting(setting, req)
    q, dt = layout.split(a.x)
    fast = layout.join(q, dt * 0.5)
    chk = _check_x(checker, req, layout, fast)
    assert not chk.ok and only_rates_fail(chk)
    _, chk2, s = retime_to_limits(checker, req, layout, fast)
    assert chk2.ok
    assert 1.6 < s < 2.05
    assert chk2.kbf == pytest.approx(chk.kbf, rel=1e-9)


def test_refine_shifts_the_fill_factor_band_by_the_dense_difference(monkeypatch) -> None:
    """Where only the dense check's K_bf fails, the next round's optimizer setting carries
    the difference between the dense and the optimizer's K_bf (``kbf_bias``)."""
    import planners.one_stage as one_stage

    req, setting, layout = _time_case()
    x = initial_guess(setting, layout, np.random.default_rng(0), 2.0)
    checker = check_setting(setting, req)
    chk = _check_x(checker, req, layout, x)
    # pretend the dense check measured a K_bf 0.01 above the band (and nothing else failed)
    viol = dict.fromkeys(chk.violations, 0.0)
    viol["kbf"] = 0.01
    fake = dataclasses.replace(chk, violations=viol, kbf=req.kbf[1] + 0.01)
    seen = []

    def fake_optimise(req_, setting_, layout_, x_, per_segment, **kw):
        seen.append(setting_.kbf_bias)
        return x_, 1, True, "ok"

    monkeypatch.setattr(one_stage, "optimise", fake_optimise)
    monkeypatch.setattr(one_stage, "violating_fractions",
                        lambda *a, **k: (np.zeros(0, dtype=int), np.zeros(0)))
    refine(req, setting, layout, x, fake, "", )
    k_opt = Problem(layout, setting, req.per_segment).evaluate(x).fill_factor[0]
    assert seen and seen[0] == pytest.approx(fake.kbf - k_opt)
    assert check_setting(dataclasses.replace(setting, kbf_bias=0.3), req).kbf_bias == 0.0


def test_time_plan_records_its_retiming() -> None:
    """A time plan says whether (and by how much) it was retimed; never silently."""
    req, _, _ = _time_case()
    res = plan(req)
    assert "retimed" in res.extra and "retimed_starts" in res.extra
    if res.extra["retimed"] is not None:
        assert res.extra["retimed"] > 1.0
        assert "stretched" in res.message


def test_a_failed_moving_box_solve_is_solved_again_with_restart_boxes(monkeypatch) -> None:
    """When the moving box's plan fails the dense check after every repair, the same start
    is solved again with a fresh SLSQP call per box, and the plan says so."""
    import planners.problem.solve as solve

    def broken(fun, prob, cons, x0, bounds, layout, max_iter):
        x = np.array(x0, dtype=float)
        x[: layout.n_q] = np.tile(x[:3], layout.n + 1)  # no motion: fails K_bf
        return x, 1, True, "broken on purpose"

    monkeypatch.setitem(solve.BOXES, "moving", broken)
    req, _, _ = _time_case()
    res = plan(req)
    assert res.status == "success", res.message
    assert res.extra["second_box"] == "restart" and res.extra["second_box_starts"] == 1
    assert "restart-box trust region" in res.message


def test_box_names_are_checked() -> None:
    from planners.problem.solve import BOXES, optimise

    req, setting, layout = _time_case()
    x0 = initial_guess(setting, layout, np.random.default_rng(0), 2.0)
    assert set(BOXES) == {"restart", "moving"}
    with pytest.raises(ValueError, match="box='round'"):
        optimise(req, setting, layout, x0, req.per_segment, box="round")


def test_request_box_is_validated_and_recorded() -> None:
    """``PlanRequest.box`` picks the trust region (its names are the solver registry's), a
    bad name is a one-line error, and the plan records which one it used."""
    from planners.problem.solve import BOXES
    from planners.request import BOXES as NAMES

    assert set(NAMES) == set(BOXES)
    with pytest.raises(ValueError, match="box='round' is unknown"):
        PlanRequest.from_spec("flat:0", start_x=0.6, kbf=(1.0, 1.25), box="round")
    req = PlanRequest.from_spec("flat:0", start_x=0.6, kbf=(1.0, 1.25), objective="time",
                                seed=0, vmax=0.3, n_starts=1, box="restart")
    res = plan(req)
    assert res.status == "success" and res.extra["box"] == "restart"
    assert res.extra["second_box_starts"] == 0
    req2 = dataclasses.replace(req, box=None)
    assert plan(req2).extra["box"] == "moving"


def test_expert_plans_with_restart_boxes_by_default() -> None:
    """The planner expert keeps the restart-box trust region (measured: its time plans on the
    moving box execute with several times the rule cost), and rejects unknown names."""
    from agents.config import ExpertConfig

    assert ExpertConfig().box == "restart"
    with pytest.raises(ValueError, match="expert.box='round'"):
        ExpertConfig(box="round")
