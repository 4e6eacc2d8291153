"""The CasADi/IPOPT backend: its symbolic mirrors equal the numpy owners, and it plans."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from excav_gym.config import RobotConfig, RuleConfig
from excav_gym.kinematics import load_arm
from excav_gym.rules import evaluate_rules, path_samples
from planners import casadi_nlp as cn
from planners.request import PlanRequest
from planners.spline import spline_weights_at_fractions


def test_rule_mirror_equals_rules_registry() -> None:
    rng = np.random.default_rng(0)
    m, cfg = 12, RuleConfig()
    P, H = ca.MX.sym("p", m, 2), ca.MX.sym("h", m, 2)
    Z, S = ca.MX.sym("z", m), ca.MX.sym("s", m)
    g = cn.rule_margins(P, cn.path_translations(P), H, Z, S, cfg)
    f = ca.Function("f", [P, H, Z, S], [g[k] for k in sorted(g)])
    for _ in range(5):
        p = rng.normal(size=(m, 2)) * 0.05
        ang = rng.uniform(-3, 3, m)
        h = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        z, s = rng.normal(size=m) * 0.02, rng.normal(size=m) * 0.2
        ref = evaluate_rules(path_samples(p, h, z, s), cfg)
        for k, out in zip(sorted(g), f(p, h, z, s), strict=True):
            np.testing.assert_allclose(np.asarray(out).ravel(), ref[k].g, atol=1e-12, err_msg=k)


def test_spline_mirror_equals_numpy_spline() -> None:
    rng = np.random.default_rng(1)
    n = 6
    q, dt = rng.normal(size=(n + 1, 3)), rng.uniform(0.3, 2.0, n)
    seg, tau = cn.sample_fractions(n, 5)
    Q, D = ca.MX.sym("q", n + 1, 3), ca.MX.sym("dt", n)
    f = ca.Function("s", [Q, D], list(cn.spline_samples(Q, D, seg, tau)))
    w = spline_weights_at_fractions(dt, seg, tau, derivatives=False)
    for out, ref in zip(f(q, dt), (w.pos, w.vel, w.acc, w.jerk), strict=True):
        np.testing.assert_allclose(np.asarray(out), ref @ q, atol=1e-9, rtol=1e-9)


def test_tip_rates_are_the_tip_velocity() -> None:
    arm = load_arm(RobotConfig())
    rng = np.random.default_rng(2)
    q, qd = rng.uniform(-1, 1, (4, 3)), rng.normal(size=(4, 3))
    Q, V = ca.MX.sym("q", 4, 3), ca.MX.sym("v", 4, 3)
    f = ca.Function("r", [Q, V], [cn.tip_rates(arm, Q, V), cn.arm_points(arm, Q, (arm.tip,))[0]])
    rate, tip = (np.asarray(a) for a in f(q, qd))
    q4 = np.concatenate([np.zeros((4, 1)), q], axis=1)
    p, jac = arm.point_rz_jacobian(q4, arm.tip)
    np.testing.assert_allclose(tip, p, atol=1e-12)
    np.testing.assert_allclose(rate, np.einsum("kab,kb->ka", jac[:, :, 1:], qd), atol=1e-12)


def _check_plan_contract(req: PlanRequest, res) -> None:
    """A plan's status is the dense check's verdict: success iff it passes, K_bf in band."""
    assert res.extra["solver"] == "ipopt"
    if res.status == "success":
        assert res.max_violation <= 1e-3
        lo, hi = req.kbf
        assert lo <= res.kbf <= hi
    else:
        assert res.status == "infeasible" and "could not be met" in res.message


def test_ipopt_length_plan_passes_the_dense_check() -> None:
    from planners.one_stage import plan

    req = PlanRequest.from_spec("flat:0", start_x=0.65, kbf=(1.5, 2.0), objective="length",
                                vmax=0.3, solver="ipopt", n_starts=2)
    res = plan(req)
    _check_plan_contract(req, res)
    assert res.status == "success", res.message


def test_ipopt_time_plans_keep_the_contract_and_one_succeeds() -> None:
    """The IPOPT time objective is experimental (8/12 on the paper's conditions,
    docs/results/planner_bench_time_ipopt.md) and which condition it solves moves with the
    CPU's floating point (one that succeeded on an Intel host failed on an AMD one). So:
    every result keeps the contract, and at least one of three conditions succeeds."""
    from planners.one_stage import plan

    results = []
    # the first succeeded on the Intel host, the other two on the AMD one
    for x, kbf in ((0.65, (1.5, 2.0)), (0.7, (2.0, 2.5)), (0.6, (1.0, 1.5))):
        req = PlanRequest.from_spec("flat:0", start_x=x, kbf=kbf, objective="time",
                                    vmax=0.3, solver="ipopt", n_starts=2)
        res = plan(req)
        _check_plan_contract(req, res)
        results.append(res)
    assert any(r.status == "success" for r in results), [r.message for r in results]


def test_unknown_solver_is_one_line_error() -> None:
    with pytest.raises(ValueError, match="solver='cplex' is unknown; allowed: slsqp, ipopt"):
        PlanRequest.from_spec("flat:0", start_x=0.65, kbf=(1.5, 2.0), solver="cplex")


def test_clearance_mirror_reads_the_terrain_under_each_points_own_plane() -> None:
    """The CasADi clearance rows equal the numpy samples' (each arm point over the terrain of
    its own link's plane), on a terrain that varies sideways."""
    from planners.casadi_nlp import nlp_for, sample_fractions
    from planners.initial import initial_guess
    from planners.problem import Layout, make_setting
    from planners.problem.samples import DenseSamples
    from planners.spline import spline_weights_at_fractions

    req = PlanRequest.from_spec("random:5", start_x=0.7, kbf=(1.5, 2.0), objective="length")
    setting, layout = make_setting(req), Layout(req.n_segments)
    x = initial_guess(setting, layout, np.random.default_rng(1), None)
    nlp = nlp_for(setting, layout.n, req.per_segment, "length", False)
    groups = nlp.constraint_groups(setting, x)
    n_pts = len(setting.arm.points)
    clear = np.stack(groups[12:12 + n_pts])  # after 8 rules, K_bf, entry, velocity, acceleration
    q, dt = layout.split(x)
    w = spline_weights_at_fractions(dt, *sample_fractions(layout.n, req.per_segment), False)
    p, z, _, _ = DenseSamples(setting, w.pos @ q, w.vel @ q, w.acc @ q).arm_points
    radius = np.array([pt.radius for pt in setting.arm.points])[:, None]
    np.testing.assert_allclose(clear, 10.0 * (p[..., 1] - z - radius), atol=1e-9)
