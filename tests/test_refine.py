"""Where the dense check fails, as optimizer samples (planners.problem.refine), and the
pieces it stands on: per-sample margins, extra sample fractions, fractions of times."""

from __future__ import annotations

import numpy as np
import pytest

from planners.initial import initial_guess
from planners.problem import CONSTRAINTS, Layout, Problem, make_setting, optimizer_fractions
from planners.problem.refine import violating_fractions, violating_samples
from planners.problem.samples import DenseSamples, dense_times
from planners.problem.setting import check_setting
from planners.request import PlanRequest
from planners.spline import fractions_at_times, spline_weights_at_fractions
from planners.trajectory import spline_sampler


def _case(seed: int = 0, objective: str = "time"):
    req = PlanRequest.from_spec("slope:-0.05:8", start_x=0.7, kbf=(1.0, 1.25),
                                objective=objective, seed=seed, vmax=0.3)
    setting = make_setting(req)
    layout = Layout(req.n_segments)
    x = initial_guess(setting, layout, np.random.default_rng(seed), 2.0)
    return req, setting, layout, x


def _dense(req, setting, layout, x):
    q, dt = layout.split(x)
    _, sampler = spline_sampler(setting.swing, req.robot, q, dt)
    t = dense_times(float(dt.sum()))
    qq, qd, qdd = sampler(t)
    return t, sampler, DenseSamples(setting, qq[:, 1:4], qd[:, 1:4], qdd[:, 1:4])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sample_margins_hold_each_located_constraints_worst_margin(seed: int) -> None:
    """A constraint's per-sample margins: one per dense sample, and their minimum is the
    constraint's own worst margin (so they say where its violation is)."""
    req, setting, layout, x = _case(seed)
    chk = check_setting(setting, req)
    t, _, s = _dense(req, chk, layout, x)
    located = 0
    for c in CONSTRAINTS:
        m = c.sample_margins(s, chk)
        if m is None:
            continue
        located += 1
        assert m.shape == t.shape, c.name
        assert c.violation(s, chk) == pytest.approx(max(0.0, -float(np.min(m))), abs=1e-15)
    assert located == 7  # rules 4, 5, 8, velocity, acceleration, clearance, in_soil


def test_violating_samples_are_where_the_dense_check_fails() -> None:
    """An initial trajectory breaks located constraints somewhere: every time returned is a
    failing dense sample, and each run of failing samples is represented."""
    req, setting, layout, x = _case(0)
    chk = check_setting(setting, req)
    t, sampler, s = _dense(req, chk, layout, x)
    bad = np.zeros(t.size, dtype=bool)
    for c in CONSTRAINTS:
        m = c.sample_margins(s, chk)
        if m is not None:
            bad |= m < -c.tol
    assert bad.any()  # the case exercises the search
    times = violating_samples(chk, sampler, float(t[-1]))
    idx = np.searchsorted(t, times)
    np.testing.assert_allclose(t[idx], times)
    assert bad[idx].all()
    runs = np.split(np.flatnonzero(bad), np.flatnonzero(np.diff(np.flatnonzero(bad)) > 1) + 1)
    for r in runs:
        assert np.isin(r, idx).any()
    seg, tau = violating_fractions(chk, sampler, layout.split(x)[1], max_new=4)
    assert seg.size <= 4 and np.all((tau >= 0) & (tau <= 1))


def test_a_feasible_plan_has_no_violating_samples() -> None:
    from planners.one_stage import plan

    req = PlanRequest.from_spec("flat:0.0", start_x=0.7, kbf=(1.0, 1.25), objective="length")
    res = plan(req)
    assert res.status == "success"
    layout = Layout(req.n_segments)
    setting = check_setting(make_setting(req), req)
    x = layout.join(np.asarray(res.knots_q)[:, 1:4], np.diff(res.knots_t))
    q, dt = layout.split(x)
    _, sampler = spline_sampler(setting.swing, req.robot, q, dt)
    assert violating_samples(setting, sampler, float(dt.sum())).size == 0


def test_fractions_at_times_round_trip() -> None:
    dt = np.array([0.5, 1.0, 0.25, 2.0])
    seg, tau = optimizer_fractions(4, 3, end_taus=(0.02, 0.05))
    t = spline_weights_at_fractions(dt, seg, tau, False).t
    s2, tau2 = fractions_at_times(dt, t)
    t2 = spline_weights_at_fractions(dt, s2, tau2, False).t
    np.testing.assert_allclose(t2, t, atol=1e-12)
    assert (s2[-1], tau2[-1]) == (3, 1.0)
    np.testing.assert_array_equal(fractions_at_times(dt, np.array([-1.0, 99.0]))[0], [0, 3])


def test_optimizer_fractions_with_extra_and_end_samples() -> None:
    seg, tau = optimizer_fractions(4, 5)
    seg3, tau3 = optimizer_fractions(4, 5, end_taus=(0.02, 0.05, 0.1))
    assert seg3.size == seg.size + 4
    np.testing.assert_allclose(tau3[:5], [0.0, 0.02, 0.05, 0.1, 0.2])
    np.testing.assert_allclose(tau3[-5:], [0.8, 0.9, 0.95, 0.98, 1.0])
    extra = (np.array([2, 2, 1]), np.array([0.5, 0.4 + 1e-4, 0.3]))  # 0.4 + 1e-4: a duplicate
    s_e, t_e = optimizer_fractions(4, 5, extra)
    assert s_e.size == seg.size + 2
    key = s_e + t_e
    assert np.all(np.diff(key) > 0)  # time order, nothing duplicated
    assert np.isclose(key, 2.5).any() and np.isclose(key, 1.3).any()


def test_problem_with_extra_samples_has_more_rows_and_the_same_objective_inputs() -> None:
    req, setting, layout, x = _case(0)
    base = Problem(layout, setting, 5)
    more = Problem(layout, setting, 5, extra=(np.array([2, 3]), np.array([0.5, 0.1])))
    assert more.tau.size == base.tau.size + 2
    assert more.inequalities(x)[0].size > base.inequalities(x)[0].size
    assert more.inequalities(x)[1].shape[1] == layout.nx


def test_time_objective_samples_more_near_both_ends() -> None:
    _, s_time, layout, _ = _case(0, "time")
    _, s_len, _, _ = _case(0, "length")
    assert s_time.end_taus == (0.02, 0.05, 0.1) and s_len.end_taus == (0.02,)
    n_time = Problem(layout, s_time, 5).tau.size
    assert n_time == Problem(layout, s_len, 5).tau.size + 4


def test_skip_leaves_out_the_named_constraints() -> None:
    """The two-stage path stage skips the joint rates (stage 2 retimes them): with every
    located constraint skipped, nothing is found."""
    req, setting, layout, x = _case(0)
    chk = check_setting(setting, req)
    q, dt = layout.split(x)
    _, sampler = spline_sampler(setting.swing, req.robot, q, dt)
    everything = tuple(c.name for c in CONSTRAINTS)
    assert violating_samples(chk, sampler, float(dt.sum())).size > 0
    assert violating_samples(chk, sampler, float(dt.sum()), skip=everything).size == 0


def test_refinement_stops_when_a_round_returns_its_own_start(monkeypatch) -> None:
    """A round that gives back its start would be repeated unchanged (the same failing
    samples added to the same point): the refinement ends there, with that start."""
    import planners.one_stage as one_stage
    from planners.one_stage import _check_x, refine

    req, setting, layout, x = _case(0)
    chk = _check_x(check_setting(setting, req), req, layout, x)
    assert not chk.ok  # an initial trajectory: the dense check fails somewhere located
    calls = []

    def stuck(req_, setting_, layout_, x0, per_segment, **kw):
        calls.append(kw.get("extra"))
        return np.array(x0), 7, True, "converged"

    monkeypatch.setattr(one_stage, "optimise", stuck)
    x2, it, ok, chk2, _ = refine(req, setting, layout, x, chk, "start")
    assert len(calls) == 1 and it == 7 and ok
    np.testing.assert_array_equal(x2, x)
    assert chk2.max_violation == pytest.approx(chk.max_violation)
