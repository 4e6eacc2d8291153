"""Tests of the one-stage planner: exact Jacobians, paper conditions, objectives, results.

Fast by default (a handful of solves); the paper's full 12 conditions are ``slow``.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from excav_gym.config import JOINT_NAMES, RobotConfig
from excav_gym.kinematics import load_kinematics
from excav_gym.rules import RULES, evaluate_rules, path_samples, rule_summary
from planners.initial import initial_guess
from planners.objectives import OBJECTIVES
from planners.one_stage import plan
from planners.problem import (
    CONSTRAINTS,
    LIMIT_RTOL,
    RULE_TOL,
    DenseSamples,
    Layout,
    Problem,
    check_setting,
    make_setting,
)
from planners.request import PlanRequest
from planners.result import STATUSES, PlanResult

PAPER = [(x, z, k) for x in (0.6, 0.8) for z in (0.0, -0.1) for k in (1.0, 2.0, 3.0)]
"""The paper's 12 conditions: start x (m), flat terrain height (m), K_bf lower bound."""

FAST = [(0.6, 0.0, 2.0), (0.8, -0.1, 1.0), (0.6, -0.1, 3.0)]
"""The conditions solved in the fast tests."""

CONSTRAINT_NAMES = (*RULES, "kbf", "start", "velocity", "acceleration", "positions",
                    "clearance", "joint", "limit", "reach")
"""Words an infeasibility message may use to name the constraint it could not meet."""


def paper_request(x: float, z: float, k: float, **kw) -> PlanRequest:
    kw.setdefault("objective", "length")
    kw.setdefault("n_starts", 2)
    return PlanRequest.from_spec(f"flat:{z:g}", start_x=x, kbf=(k, k + 0.25), **kw)


@pytest.fixture(scope="module")
def solved() -> dict[tuple, tuple[PlanRequest, PlanResult]]:
    """Plans of the fast conditions, each solved once per module."""
    out = {}
    for cond in FAST:
        req = paper_request(*cond)
        out[cond] = (req, plan(req))
    return out


@pytest.fixture(scope="module")
def time_plan() -> tuple[PlanRequest, PlanResult]:
    """The first fast condition planned with the time objective."""
    req = paper_request(*FAST[0], objective="time")
    return req, plan(req)


# ------------------------------------------------------------------ Jacobians
def _fd_jacobian(fun, x: np.ndarray, h: float = 1e-6) -> np.ndarray:
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        cols.append((np.asarray(fun(x + e)) - np.asarray(fun(x - e))) / (2.0 * h))
    return np.stack(cols, axis=-1)


def _row_rel_err(a: np.ndarray, b: np.ndarray, floor: float = 1e-8) -> np.ndarray:
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    den = np.maximum(np.maximum(np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)), floor)
    return np.linalg.norm(a - b, axis=1) / den


def _setup(spec: str, start_x: float, seed: int):
    req = PlanRequest.from_spec(spec, start_x=start_x, kbf=(2.0, 2.25))
    setting = make_setting(req)
    layout = Layout(6)
    x = initial_guess(setting, layout, np.random.default_rng(seed), None)
    return req, setting, layout, x


# The rule Jacobians hold the terrain normal constant (excav_gym.rules), which is exact on
# planar terrain only: the exact-Jacobian tests use flat and sloped (planar) terrain.
JAC_CASES = [("flat:0", 0.6, 1), ("flat:-0.1", 0.8, 2), ("slope:-0.05:8", 0.7, 3),
             ("slope:-0.02:-6", 0.65, 4)]


@pytest.mark.parametrize("spec,start_x,seed", JAC_CASES)
def test_inequality_jacobian_matches_finite_differences(spec, start_x, seed):
    _, setting, layout, x = _setup(spec, start_x, seed)

    def c_of(xx):
        return Problem(layout, setting, 6).inequalities(xx)[0].copy()

    prob = Problem(layout, setting, 6)
    c, jac = prob.inequalities(x)
    assert jac.shape == (c.size, layout.nx)
    assert np.all(np.isfinite(c)) and np.all(np.isfinite(jac))
    fd = _fd_jacobian(c_of, x)
    rel = _row_rel_err(jac, fd)
    # rows whose finite difference straddles a kink (tip crossing the surface in the
    # swept volume, near-parallel translations next to the end samples) may differ a bit
    assert np.median(rel) < 1e-6, np.median(rel)
    assert np.mean(rel < 1e-4) >= 0.95, np.sort(rel)[-10:]
    assert np.max(rel) < 1e-2, (int(np.argmax(rel)), float(np.max(rel)))

    # constraint by constraint: the smooth ones (KS aggregates, start) match everywhere
    parts = prob.rows(x)
    off = 0
    for name, (cg, _) in parts.items():
        rows = rel[off : off + len(cg)]
        off += len(cg)
        if name in ("start", "velocity", "acceleration", "clearance"):
            assert np.all(rows < 1e-4), (name, rows)
    assert off == c.size


@pytest.mark.parametrize("objective", sorted(OBJECTIVES))
@pytest.mark.parametrize("spec,start_x,seed", JAC_CASES[:2])
def test_objective_gradient_matches_finite_differences(objective, spec, start_x, seed):
    _, setting, layout, x = _setup(spec, start_x, seed)
    fn = OBJECTIVES[objective]

    def f_of(xx):
        return fn(Problem(layout, setting, 6).evaluate(xx))[0]

    f, g = fn(Problem(layout, setting, 6).evaluate(x))
    assert np.isfinite(f) and g.shape == (layout.nx,)
    fd = _fd_jacobian(f_of, x)
    np.testing.assert_allclose(g, fd, rtol=1e-4, atol=1e-7 * max(1.0, np.abs(fd).max()))


# ------------------------------------------------------------------ constraint objects
def test_constraints_are_the_dense_checks_keys_in_order():
    names = [c.name for c in CONSTRAINTS]
    assert names == [*RULES, "kbf", "start", "velocity", "acceleration", "positions", "clearance",
                     "in_soil"]
    assert [c.name for c in CONSTRAINTS if not c.in_optimizer] == ["positions"]  # variable bounds
    assert {c.name: c.tol for c in CONSTRAINTS if c.tol != RULE_TOL} == {
        "velocity": LIMIT_RTOL, "acceleration": LIMIT_RTOL}


def test_in_soil_fails_a_path_that_leaves_the_soil_between_its_ends():
    """A dig that comes out early and flies back to an end on the surface passes every
    rule's place (rules 5-7 only look below the surface and at the ends), but not
    ``in_soil``; the ends themselves may sit on either side of the surface (rule 1)."""
    from types import SimpleNamespace

    from planners.problem.constraints import InSoil

    req, setting, _, _ = _setup("flat:0", 0.6, 0)
    chk = check_setting(setting, req)
    r = np.linspace(0.6, 0.4, 21)
    z = -0.03 * np.sin(np.linspace(0.0, np.pi, 21))  # a concave dig, ends on z = 0
    z[0], z[-1] = 0.001, 0.001  # both ends 1 mm above the surface: rule 1 allows it
    c = InSoil()

    def samples(zz):
        p = np.stack([r, zz], axis=1)
        dig = path_samples(p, np.tile([0.0, -1.0], (21, 1)), np.zeros(21), np.zeros(21))
        return SimpleNamespace(dig=dig, tip=(p, None), jac=False)

    assert c.violation(samples(z), chk) == 0.0
    assert c.violation(samples(z), setting) == 0.0  # the optimizer's margin holds too
    out = z.copy()
    out[14:19] = 0.004  # out of the soil 4 mm, back down to the end
    assert c.violation(samples(out), chk) == pytest.approx(0.004)
    m = c.sample_margins(samples(out), chk)
    assert m.shape == (21,) and np.isinf(m[[0, -1]]).all()
    np.testing.assert_array_equal(np.flatnonzero(m < 0), np.arange(14, 19))


def test_check_setting_removes_every_optimizer_margin():
    req, setting, _, _ = _setup("flat:0", 0.6, 0)
    assert setting.rules != req.rules and setting.kbf_margin > 0 and setting.limit_margin < 1
    chk = check_setting(setting, req)
    assert chk.rules == req.rules and chk.kbf_margin == 0.0 and chk.limit_margin == 1.0


@pytest.mark.parametrize("groups", ["none", "segment", "all"])
def test_joint_rate_rows_are_one_ks_minimum_per_sample_group(groups):
    """One optimizer row per joint, sign and sample group (``aggregate_limits``): the KS
    minimum of the group's margins; a one-sample group is that margin itself."""
    import dataclasses

    from planners.problem.constraints import KS_RHO, JointRate

    def ks_min(c, jac):  # the KS formula, written out here as the oracle
        e = np.exp(-KS_RHO * (c - c.min()))
        return np.array([c.min() - np.log(e.sum()) / KS_RHO]), ((e / e.sum()) @ jac)[None]

    _, setting, layout, x = _setup("flat:0", 0.6, 1)
    setting = dataclasses.replace(setting, aggregate_limits=groups)
    ev = Problem(layout, setting, 5).evaluate(x)
    for con in (JointRate("velocity", 1), JointRate("acceleration", 2)):
        c, j = con.rows(ev, setting)
        m = con.margins(ev, setting, scaled=True)
        cm = m.value.reshape(2, 3, -1)
        jm = m.jac.reshape(2, 3, cm.shape[-1], -1)
        want = [ks_min(cm[s, k, g], jm[s, k, g]) for s in range(2) for k in range(3)
                for g in ev.limit_groups()]
        assert c.shape == (len(want),) and j.shape == (len(want), layout.nx)
        np.testing.assert_allclose(c, np.concatenate([w[0] for w in want]), rtol=0, atol=1e-13)
        np.testing.assert_allclose(j, np.concatenate([w[1] for w in want]), rtol=0, atol=1e-13)
    assert (groups == "none") == all(g.size == 1 for g in ev.limit_groups())


@pytest.mark.parametrize("spec,start_x,seed", JAC_CASES[:3])
def test_one_margin_function_serves_optimizer_and_dense_check(spec, start_x, seed):
    """On the same samples, the optimizer's view (with d/dx) and the dense check's view
    give each constraint the same natural margins; the optimizer's are those, scaled."""
    req, setting, layout, x = _setup(spec, start_x, seed)
    checker = check_setting(setting, req)
    ev = Problem(layout, checker, 5).evaluate(x)
    dense = DenseSamples(checker, ev.q, ev.joints(1)[0], ev.joints(2)[0])
    scale = {"start": 100.0, "clearance": 10.0, "in_soil": 100.0}
    for c in CONSTRAINTS:
        a, b = c.margins(ev, checker), c.margins(dense, checker)
        np.testing.assert_allclose(a.value, b.value, rtol=1e-9, atol=1e-12, err_msg=c.name)
        assert b.jac is None and a.jac.shape == (a.value.size, layout.nx), c.name
        sc = c.margins(ev, checker, scaled=True)
        f = scale.get(c.name, 1.0)
        np.testing.assert_allclose(sc.value, f * a.value, rtol=1e-12, atol=1e-12, err_msg=c.name)
        np.testing.assert_allclose(sc.jac, f * a.jac, rtol=1e-12, atol=1e-12, err_msg=c.name)
        v = c.violation(dense, checker)
        assert v == max(0.0, -float(np.min(b.value))) and v >= 0.0


def test_initial_guess_is_seeded():
    _, setting, layout, _ = _setup("flat:0", 0.6, 0)
    a = initial_guess(setting, layout, np.random.default_rng(5), None)
    b = initial_guess(setting, layout, np.random.default_rng(5), None)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (layout.nx,)
    assert np.all(a[layout.dt_slice] > 0)


# ------------------------------------------------------------------ plans
def _independent_rule_check(res: PlanResult, req: PlanRequest) -> dict[str, float]:
    """Re-evaluate the eight rules from the result's world samples (not its own check)."""
    plane = make_setting(req).plane
    p = plane.to_plane(res.samples["tip"])
    h = plane.vec_to_plane(res.samples["heading"])
    h = h / np.linalg.norm(h, axis=1, keepdims=True)
    z, slope = req.terrain.profile(plane, p[:, 0])
    return rule_summary(evaluate_rules(path_samples(p, h, z, slope), req.rules))


def assert_valid_plan(req: PlanRequest, res: PlanResult) -> None:
    assert res.status == "success", res.message
    # every dense-check violation within its tolerance
    for name, v in res.violations.items():
        tol = LIMIT_RTOL if name in ("velocity", "acceleration") else RULE_TOL
        assert v <= tol, (name, v)
    assert set(RULES) <= set(res.violations)
    assert res.max_violation <= LIMIT_RTOL
    # the rules again, from the world samples alone
    for name, v in _independent_rule_check(res, req).items():
        assert v <= 1e-6, (name, v)
    lo, hi = req.kbf
    assert lo <= res.kbf <= hi
    tip = res.samples["tip"]
    assert abs(tip[0, 0] - req.start_x) <= 0.005
    assert abs(tip[0, 1] - req.start_y) <= 0.005
    for k in (0, -1):
        ground = float(req.terrain.height(tip[k, 0], tip[k, 1]))
        assert abs(tip[k, 2] - ground) <= req.rules.surface_tol + 1e-9, (k, tip[k, 2], ground)
    # the tip goes below the surface in between (it digs)
    depth = req.terrain.height(tip[:, 0], tip[:, 1]) - tip[:, 2]
    assert depth.max() > 0.01
    # and stays below it from one end to the other (one dig, no early exit)
    assert depth[1:-1].min() >= -1e-6, depth[1:-1].min()
    # joint velocity cap on dense samples of the trajectory itself
    t = np.linspace(0.0, res.duration, 1001)
    q, qd, _ = res.sample(t)
    cap = min(req.velocity_cap, *req.robot.velocity_limit)
    assert np.abs(qd).max() <= cap * (1 + LIMIT_RTOL)
    lower, upper = np.asarray(req.robot.position_lower), np.asarray(req.robot.position_upper)
    assert np.all(q[:, : lower.size] >= lower - 1e-9)
    assert np.all(q[:, : upper.size] <= upper + 1e-9)


@pytest.mark.parametrize("cond", FAST, ids=[f"x{x}-z{z}-K{k}" for x, z, k in FAST])
def test_plan_paper_condition(solved, cond):
    req, res = solved[cond]
    assert_valid_plan(req, res)
    assert res.iterations > 0
    assert res.solve_time_s > 0


@pytest.mark.slow
@pytest.mark.parametrize("cond", PAPER, ids=[f"x{x}-z{z}-K{k}" for x, z, k in PAPER])
@pytest.mark.parametrize("objective", ["length", "time"])
def test_plan_all_paper_conditions(cond, objective):
    req = paper_request(*cond, objective=objective, n_starts=8)
    assert_valid_plan(req, plan(req))


def test_plan_is_reproducible_for_a_seed(solved):
    req, res = solved[FAST[0]]
    again = plan(req)
    assert again.status == res.status
    np.testing.assert_allclose(again.knots_q, res.knots_q, atol=1e-12)
    np.testing.assert_allclose(again.knots_t, res.knots_t, atol=1e-12)


def test_time_objective_is_faster_than_length(solved, time_plan):
    _, res_len = solved[FAST[0]]
    req_time, res_time = time_plan
    assert_valid_plan(req_time, res_time)
    assert res_time.duration < res_len.duration


def test_length_objective_gives_the_shorter_joint_path(solved, time_plan):
    _, res_len = solved[FAST[0]]
    _, res_time = time_plan
    assert res_len.joint_length <= res_time.joint_length * (1 + 1e-3)


def test_time_objective_starts_from_the_papers_trajectories_without_warm_start(time_plan):
    from planners.one_stage import PAPER_DT_INIT

    _, res = time_plan
    ex = res.extra
    assert res.method == "one-stage"
    assert ex["warm_start"] is None and ex["dt_init"] == PAPER_DT_INIT
    assert ex["fallback"] is False and ex["fallback_starts"] == 0
    assert "fallback" not in res.message


def test_warm_method_records_its_warm_start_and_flags_a_fallback(monkeypatch):
    import planners.one_stage as one_stage
    from planners.methods import get_method

    real = one_stage.optimise

    def failing_time_phase(req, setting, layout, x0, per_segment, objective=None, **kw):
        if objective is None and req.objective == "time":  # the time objective's own solve
            x = np.array(x0, dtype=float)
            x[: layout.n_q] = np.tile(x[:3], layout.n + 1)  # no motion: fails K_bf
            return x, 1, False, "forced failure"
        return real(req, setting, layout, x0, per_segment, objective=objective, **kw)

    monkeypatch.setattr(one_stage, "optimise", failing_time_phase)
    req = paper_request(*FAST[0], objective="time", n_starts=1)
    res = get_method("one-stage-warm")(req)
    assert res.method == "one-stage-warm" and res.status == "success", res.message
    ex = res.extra
    assert ex["warm_start"] == "length" and ex["fallback"] is True and ex["fallback_starts"] == 1
    assert "fallback" in res.message and "length-objective warm start" in res.message
    assert res.to_dict()["extra"]["fallback"] is True
    assert res.max_violation <= LIMIT_RTOL  # a valid plan, just not the time optimum


def test_warm_method_has_no_ipopt_backend():
    from planners.one_stage import plan_warm

    with pytest.raises(ValueError, match="no ipopt backend"):
        plan_warm(paper_request(*FAST[0], objective="time", solver="ipopt"))


def test_finish_time_is_met():
    req = paper_request(*FAST[0], finish_time=8.0)
    res = plan(req)
    assert_valid_plan(req, res)
    assert res.duration == pytest.approx(8.0, abs=1e-6)
    assert res.samples["t"][-1] == pytest.approx(8.0, abs=1e-6)
    assert float(np.sum(np.diff(res.knots_t))) == pytest.approx(8.0, abs=1e-6)


def test_finish_time_outside_the_interval_bounds_is_a_bad_request():
    with pytest.raises(ValueError, match="finish_time"):
        paper_request(*FAST[0], finish_time=1000.0)


def test_unreachable_kbf_is_infeasible():
    req = paper_request(0.6, 0.0, 40.0)
    res = plan(req)
    assert res.status == "infeasible"
    assert not res.success
    assert res.message
    assert "\n" not in res.message
    assert any(n in res.message for n in CONSTRAINT_NAMES), res.message
    d = res.to_dict()
    json.dumps(d)  # serialisable even without a trajectory
    assert d["status"] == "infeasible"


def test_unreachable_entry_point_is_a_bad_request():
    with pytest.raises(ValueError, match="start_x"):
        plan(PlanRequest.from_spec("flat:0", start_x=2.5, kbf=(1.0, 1.25)))


# ------------------------------------------------------------------ results and JSON
def test_sample_matches_samples_and_knots(solved):
    _, res = solved[FAST[0]]
    s = res.samples
    q, qd, qdd = res.sample(s["t"])
    np.testing.assert_allclose(q, s["q"], atol=1e-9)
    assert qd.shape == qdd.shape == q.shape
    kq = res.sample(res.knots_t)[0]
    np.testing.assert_allclose(kq, res.knots_q, atol=1e-9)
    # scalar time, and times past the end clamp to the end
    q0 = res.sample(0.0)[0]
    assert q0.shape == (1, 6)
    np.testing.assert_allclose(q0[0], s["q"][0], atol=1e-9)
    np.testing.assert_allclose(res.sample(res.duration + 1.0)[0], res.sample(res.duration)[0])
    # velocities are the derivative of positions
    t = np.linspace(0.2, res.duration - 0.2, 50)
    h = 1e-5
    fd = (res.sample(t + h)[0] - res.sample(t - h)[0]) / (2 * h)
    np.testing.assert_allclose(res.sample(t)[1], fd, atol=1e-6)


def test_samples_match_the_urdf_kinematics(solved):
    """Tips and headings in the result are Pinocchio's bucket_tip / heel->tip of q."""
    _, res = solved[FAST[1]]
    kin = load_kinematics(RobotConfig())
    idx = np.linspace(0, len(res.samples["t"]) - 1, 12).round().astype(int)
    q = res.samples["q"][idx]
    tip, _ = kin.tip_heel(q)
    np.testing.assert_allclose(res.samples["tip"][idx], tip, atol=1e-6)
    np.testing.assert_allclose(res.samples["heading"][idx], kin.heading(q), atol=1e-6)


def test_json_has_every_design_key(solved, tmp_path):
    req, res = solved[FAST[0]]
    path = res.write_json(tmp_path / "plan.json")
    d = json.loads(path.read_text())

    for key in ("status", "message", "method", "objective", "request", "bucket", "urdf",
                "joint_names", "knots", "samples", "kbf", "duration", "joint_length",
                "solve_time_s", "iterations", "max_violation"):
        assert key in d, key
    assert d["status"] in STATUSES and d["status"] == "success"
    assert isinstance(d["message"], str) and d["message"]
    assert d["method"] == "one-stage"
    assert d["objective"] == "length"

    r = d["request"]
    for key in ("terrain", "start_x", "kbf", "vmax"):
        assert key in r, key
    assert r["terrain"] == "flat:0"
    assert r["start_x"] == pytest.approx(0.6)
    assert r["kbf"] == [2.0, 2.25]
    assert r["vmax"] is None

    assert d["bucket"]["width"] == pytest.approx(0.08)
    assert d["bucket"]["volume"] == pytest.approx(4.0e-4)
    urdf = d["urdf"]
    assert isinstance(urdf, str)
    text = open(urdf).read()
    assert "bucket_tip" in text and "bucket_heel" in text

    assert d["joint_names"] == list(JOINT_NAMES)
    assert d["joint_names"] == ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                                "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]

    for key in ("kbf", "duration", "joint_length", "solve_time_s", "max_violation"):
        assert isinstance(d[key], float), key
    assert isinstance(d["iterations"], int) and not isinstance(d["iterations"], bool)
    assert d["duration"] > 0 and d["solve_time_s"] > 0 and d["joint_length"] > 0

    kt = np.asarray(d["knots"]["t"])
    kq = np.asarray(d["knots"]["q"])
    assert kt.ndim == 1 and kq.shape == (kt.size, 6)
    assert kt.size == req.n_segments + 1
    assert kt[0] == 0.0 and np.all(np.diff(kt) > 0)
    assert kt[-1] == pytest.approx(d["duration"], abs=1e-9)
    robot = RobotConfig()
    np.testing.assert_allclose(kq[:, 4], robot.wrist_2, atol=1e-12)
    np.testing.assert_allclose(kq[:, 5], robot.wrist_3, atol=1e-12)
    assert np.ptp(kq[:, 0]) < 1e-12  # the swing stays in the digging plane

    s = {k: np.asarray(v) for k, v in d["samples"].items()}
    assert set(s) >= {"t", "q", "tip", "heading"}
    k = s["t"].size
    assert k >= 200
    assert s["t"][0] == 0.0
    assert s["t"][-1] == pytest.approx(d["duration"], abs=1e-9)
    np.testing.assert_allclose(np.diff(s["t"]), d["duration"] / (k - 1), rtol=1e-6)
    assert s["q"].shape == (k, 6)
    assert s["tip"].shape == (k, 3)
    assert s["heading"].shape == (k, 3)
    np.testing.assert_allclose(np.linalg.norm(s["heading"], axis=1), 1.0, atol=1e-8)
    np.testing.assert_allclose(s["q"][:, 4], robot.wrist_2, atol=1e-12)
    np.testing.assert_allclose(s["q"][:, 5], robot.wrist_3, atol=1e-12)

    # joint_length is the paper's sum of squared sample differences over these samples
    jl = float(np.sum(np.diff(s["q"], axis=0) ** 2))
    assert d["joint_length"] == pytest.approx(jl, rel=1e-6)
    assert d["kbf"] == pytest.approx(res.kbf)
    assert math.isfinite(d["max_violation"])


def test_result_rejects_unknown_status():
    with pytest.raises(ValueError, match="status"):
        PlanResult(status="ok", message="", method="m", objective="length", request={},
                   bucket={}, urdf="", knots_t=np.zeros(0), knots_q=np.zeros((0, 6)))


def test_result_without_trajectory_cannot_be_sampled():
    res = PlanResult(status="infeasible", message="none", method="m", objective="length",
                     request={}, bucket={}, urdf="", knots_t=np.zeros(0),
                     knots_q=np.zeros((0, 6)))
    with pytest.raises(ValueError, match="no trajectory"):
        res.sample(0.0)
    assert res.to_dict()["max_violation"] is None


# ------------------------------------------------------------------ plotting
def test_plot_plan_writes_png(solved, tmp_path):
    from planners.plotting import plot_plan

    req, res = solved[FAST[0]]
    out = plot_plan(res, req, tmp_path / "sub" / "plan.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in out.parent.iterdir()] == ["plan.png"]  # no temporary left over


def test_plot_plan_without_trajectory(tmp_path):
    from planners.plotting import plot_plan

    req = paper_request(0.6, 0.0, 40.0)
    res = PlanResult(status="infeasible", message="no initial trajectory", method="one-stage",
                     objective="length", request={}, bucket={}, urdf="",
                     knots_t=np.zeros(0), knots_q=np.zeros((0, 6)))
    out = plot_plan(res, req, tmp_path / "none.png")
    assert out.stat().st_size > 0


def test_arm_points_clear_the_terrain_under_their_own_plane():
    """Each clearance point moves in the plane of its own link's lateral offset: the planner
    reads the terrain at the point's world (x, y) (Pinocchio), in both sample views."""
    from excav_gym.kinematics import CLEARANCE_FRAMES, Kinematics
    from planners.problem.samples import DenseSamples

    req, setting, layout, x = _setup("random:5", 0.7, 2)
    ev = Problem(layout, setting, 5).evaluate(x)
    p, z, _, _ = ev.arm_points
    frames = tuple(CLEARANCE_FRAMES[pt.name][0] for pt in setting.arm.points)
    world = Kinematics(req.robot).frame_positions(ev.q4, frames)  # [m, P, 3]
    want = setting.terrain.height(world[..., 0], world[..., 1]).T  # [P, m]
    np.testing.assert_allclose(z, want, atol=1e-9)
    np.testing.assert_allclose(p[..., 1], world[..., 2].T, atol=1e-9)
    dense = DenseSamples(setting, ev.q, *(ev.joints(k)[0] for k in (1, 2))).arm_points
    np.testing.assert_allclose(dense[1], want, atol=1e-9)
    assert np.ptp(want - setting.terrain.profile(setting.plane, p[..., 0])[0]) > 1e-4
