"""The baselines (three-phase, two-stage) and the Table I / II comparison driver."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from planners.baselines import three_phase, two_stage
from planners.baselines.geometry import RestToRestPath, batch_ik
from planners.initial import initial_guess
from planners.problem import LIMIT_RTOL, Layout, make_setting
from planners.problem.solve import optimise
from planners.request import PlanRequest
from planners.result import STATUSES
from planners.spline import MixedSpline


def _req(x=0.8, z=0.0, k=2.0, objective="length", **kw):
    return PlanRequest.from_spec(f"flat:{z:g}", start_x=x, kbf=(k, k + 0.25), objective=objective, **kw)


@pytest.fixture(scope="module")
def setting():
    return make_setting(_req())


# ----------------------------------------------------------------------------- geometry


def test_batch_ik_matches_the_arms_ik(setting):
    arm = setting.arm
    rng = np.random.default_rng(3)
    r = rng.uniform(0.45, 0.8, 20)
    z = rng.uniform(-0.12, 0.0, 20)
    h = rng.uniform(np.radians(-200), np.radians(-120), 20)
    q, ok = batch_ik(arm, np.stack([r, z], -1)[:, None, :], h[:, None], setting.swing)
    assert ok.all()
    for i in range(20):
        ref = arm.ik(r[i], z[i], h[i], setting.swing, True)
        assert np.allclose(q[i, 0], ref[1:], atol=1e-9)


def test_batch_ik_flags_unreachable_paths(setting):
    rz = np.array([[[0.6, -0.05], [3.0, 0.0]], [[0.6, -0.05], [0.61, -0.05]]])
    _, ok = batch_ik(setting.arm, rz, np.full((2, 2), -2.8), setting.swing)
    assert ok.tolist() == [False, True]


def test_rest_to_rest_path_respects_limits_and_rests_between_phases():
    s = np.linspace(0.0, 1.0, 200)[:, None]
    a = np.hstack([0.5 * s, -0.3 * s, s**2])
    b = a[-1] + np.hstack([np.sin(2 * s), 0.2 * s, -0.4 * s])
    path = RestToRestPath([a, b], vmax=0.3, amax=1.0)
    t = np.linspace(0.0, path.duration, 4001)
    q, qd, qdd = path(t)
    assert np.abs(qd).max() <= 0.3 * (1 + 1e-6)
    assert np.abs(qdd).max() <= 1.0 * (1 + 1e-6)
    assert np.abs(qd).max() > 0.25  # tight: the limits are nearly reached
    _, v, _ = path(path.knots_t)
    assert np.allclose(v, 0.0, atol=1e-12)
    assert np.allclose(q[0], a[0]) and np.allclose(q[-1], b[-1])
    # velocities are the derivative of the positions
    fd = np.gradient(q, t, axis=0)
    assert np.abs(fd[5:-5] - qd[5:-5]).max() < 1e-3


# ----------------------------------------------------------------------------- three-phase


def test_three_phase_small_grid_passes_the_dense_check():
    req = _req(0.8, 0.0, 2.0)
    res = three_phase.plan(req, three_phase.SMALL_GRID)
    assert res.status == "success", res.message
    assert all(v <= (LIMIT_RTOL if k in ("velocity", "acceleration") else 1e-6)
               for k, v in res.violations.items()), res.violations
    assert 2.0 <= res.kbf <= 2.25
    d = res.to_dict()
    assert d["method"] == "three-phase" and len(d["samples"]["t"]) >= 200
    assert set(d["extra"]["params"]) >= {"l_p", "alpha_p", "l_d", "r"}
    json.dumps(d)


def test_three_phase_path_matches_its_parameters(setting):
    req = _req(0.8, 0.0, 2.0)
    p = three_phase.ThreePhaseParams(l_p=0.05, alpha_p=math.radians(40.0), l_d=0.08, r=0.05)
    cand = three_phase.evaluate(req, setting, p)
    assert cand is not None
    arm, path = setting.arm, cand.path
    knots = path.knots_t
    assert len(knots) == 4  # penetration, drag, curl

    def tip(t):
        q = path(t)[0]
        return arm.tip_rz(np.concatenate([np.full((len(q), 1), setting.swing), q], 1))

    pen = tip(np.linspace(knots[0], knots[1], 50))
    d = pen[-1] - pen[0]
    assert np.hypot(*d) == pytest.approx(p.l_p, abs=1e-6)
    # flat terrain: the tangent towards the robot is (-1, 0); the tip goes alpha_p below it
    assert math.atan2(-d[1], -d[0]) == pytest.approx(p.alpha_p, abs=1e-6)
    u = d / np.hypot(*d)
    off = (pen[:, 0] - pen[0, 0]) * u[1] - (pen[:, 1] - pen[0, 1]) * u[0]
    assert np.abs(off).max() < 1e-6  # straight
    drag = tip(np.linspace(knots[1], knots[2], 50))
    assert np.ptp(drag[:, 1]) < 1e-6  # horizontal
    assert drag[0, 0] - drag[-1, 0] == pytest.approx(p.l_d, abs=1e-6)
    curl = tip(np.linspace(knots[2], knots[3], 400))
    arc = curl[curl[:, 1] < curl[-1, 1] - 1e-4]
    # algebraic circle fit x^2 + z^2 + D x + E z + F = 0
    A = np.column_stack([arc[:, 0], arc[:, 1], np.ones(len(arc))])
    sol = np.linalg.lstsq(A, -(arc**2).sum(1), rcond=None)[0]
    centre = -0.5 * sol[:2]
    radius = math.sqrt(centre @ centre - sol[2])
    assert radius == pytest.approx(p.r, abs=1e-6)
    assert np.allclose(centre, drag[-1] + [0.0, p.r], atol=1e-6)  # tangent to the drag
    assert curl[-1, 1] == pytest.approx(0.0, abs=1e-6)  # leaves on the surface
    # headings: constant while translating, then clockwise to inside the exit cone
    q4 = lambda q: np.concatenate([np.full((len(q), 1), setting.swing), q], 1)  # noqa: E731
    h = arm.heading_angle(q4(path(np.linspace(knots[0], knots[2], 80))[0]))
    assert np.ptp(h) < 1e-9
    hc = arm.heading_angle(q4(path(np.linspace(knots[2], knots[3], 80))[0]))
    assert np.all(np.diff(hc) <= 1e-9)
    assert math.sin(hc[-1]) >= math.cos(req.rules.exit_heading_cone)


def test_three_phase_grid_rejects_bad_values():
    with pytest.raises(ValueError, match="drag"):
        three_phase.ThreePhaseGrid(drag="sideways")
    with pytest.raises(ValueError, match="alpha_p"):
        three_phase.ThreePhaseGrid(alpha_p_deg=(95.0,))


# ----------------------------------------------------------------------------- two-stage


@pytest.fixture(scope="module")
def stage1():
    req = _req(0.6, 0.0, 1.0, objective="time", dt_init=2.0, n_starts=1)
    s = make_setting(req)
    layout = Layout(req.n_segments)
    x0 = initial_guess(s, layout, np.random.default_rng(1), 2.0)
    x, *_ = optimise(req, s, layout, x0, req.per_segment, fixed_dt=True, objective="none")
    q, dt = layout.split(x)
    assert np.allclose(dt, 2.0)  # stage 1 keeps the intervals
    return req, s, MixedSpline(q, dt)


def test_toppra_stage_respects_limits_and_keeps_the_path(stage1):
    from toppra.parametrizer import ParametrizeConstAccel

    req, s, spline = stage1
    rt = two_stage.retime(spline, s.vmax, s.amax)
    assert rt.duration < spline.duration
    t = np.linspace(0.0, rt.duration, 3001)
    q, qd, qdd = rt(t)
    assert np.abs(qd).max() <= s.vmax * (1 + LIMIT_RTOL)
    assert np.abs(qdd).max() <= s.amax * (1 + LIMIT_RTOL)
    # time-optimal: some limit is active
    assert max(np.abs(qd).max() / s.vmax, np.abs(qdd).max() / s.amax) > 0.95
    # the path: q(t) is the stage-1 spline at the path parameter s(t) ...
    ss = rt.path_state(t)[0]
    assert np.all(np.diff(ss) >= -1e-12)
    assert np.abs(q - spline(ss)[0]).max() < 1e-6
    # ... and s(t) is toppra's own (its constant-acceleration output on our path)
    ref = ParametrizeConstAccel(two_stage.SplinePath(spline), rt.grid, rt.sd)
    assert ref.duration == pytest.approx(rt.duration, rel=1e-9)
    tt = t[::50]
    assert np.abs(ref(tt) - rt(tt)[0]).max() < 1e-6
    assert np.abs(ref(tt, 1) - rt(tt)[1]).max() < 1e-6
    # rest to rest, and the retimed knots are where the path passes the waypoints
    assert np.allclose(rt(np.array([0.0, rt.duration]))[1], 0.0, atol=1e-9)
    assert np.abs(rt(rt.time_of(spline.knots))[0] - spline.q).max() < 1e-6


def test_spline_path_derivatives_are_the_splines():
    q = np.array([[0.0, 0.1, 0.2], [0.1, 0.0, 0.3], [0.3, -0.2, 0.1], [0.2, 0.1, 0.0], [0.0, 0.2, 0.1]])
    sp = MixedSpline(q, np.array([1.0, 2.0, 1.5, 1.0]))
    path = two_stage.SplinePath(sp)
    assert path.dof == 3 and np.allclose(path.path_interval, [0.0, 5.5])
    s = np.linspace(0.0, 5.5, 7)
    for k in range(3):
        assert np.allclose(path(s, k), sp(s)[k])
    assert path(1.0).shape == (3,)


def test_two_stage_plan_passes_the_dense_check():
    req = _req(0.6, 0.0, 1.0, objective="time", dt_init=2.0, n_starts=3, seed=0)
    res = two_stage.plan(req)
    assert res.status == "success", res.message
    assert res.max_violation <= LIMIT_RTOL
    assert res.duration < res.extra["stage1_duration"]
    assert res.method == "two-stage" and len(res.samples["t"]) >= 200


def test_two_stage_length_retimes_the_one_stage_minimum_length_path():
    import dataclasses

    from planners import two_stage_length
    from planners.methods import get_method
    from planners.one_stage import plan as one_stage_plan

    req = _req(0.6, 0.0, 1.0, objective="time", dt_init=2.0, n_starts=1, seed=0)
    res = get_method("two-stage-length")(req)
    assert res.status == "success", res.message
    assert res.method == "two-stage-length" and res.max_violation <= LIMIT_RTOL
    assert res.extra["path_objective"] == "length" and res.extra["fallback"] is False
    assert res.kbf >= req.kbf[0] - 1e-6 and res.kbf <= req.kbf[1] + 1e-6  # the same K_bf band
    # the path is the one-stage minimum-length path from the same initial trajectory ...
    path = one_stage_plan(dataclasses.replace(req, objective="length"))
    assert path.status == "success"
    np.testing.assert_allclose(res.knots_q, path.knots_q, atol=1e-9)
    assert res.extra["stage1_duration"] == pytest.approx(path.duration, rel=1e-9)
    # ... retimed time-optimally (faster than the length plan's own timing)
    assert res.duration < path.duration
    with pytest.raises(ValueError, match="finish_time"):
        two_stage_length.plan(dataclasses.replace(req, finish_time=8.0))


def _fake_result(fallback: bool, duration: float = 3.0):
    from planners.result import PlanResult

    return PlanResult(status="success", message="fake", method="fake", objective="time",
                      request={}, bucket={}, urdf="", knots_t=np.zeros(0), knots_q=np.zeros((0, 6)),
                      duration=duration, max_violation=0.0,
                      extra={"starts": 1, "feasible_starts": 1, "fallback": fallback,
                             "fallback_starts": int(fallback)})


def test_compare_counts_fallbacks_apart_never_as_successes(monkeypatch, tmp_path):
    from planners.compare import CompareConfig, parse_condition, run_condition, summarise
    from planners.compare import run as run_mod
    from planners.compare.markdown import markdown

    fake = {"two-stage": lambda req: _fake_result(False, 7.0),
            "one-stage": lambda req: _fake_result(req.seed % 2 == 0)}  # seeds 0, 2: fallbacks
    monkeypatch.setattr(run_mod, "get_method", lambda name: fake[name])
    cfg = CompareConfig(table=2, starts=3)
    cond = parse_condition("0.6,0,1")
    out = run_condition(cfg.to_dict(), {"x": cond.x, "z": cond.z, "kbf": cond.kbf}, str(tmp_path))
    one, two = out["methods"]["one-stage"], out["methods"]["two-stage"]
    assert (one["successes"], one["fallbacks"], one["n_success"]) == (1, 2, 1)
    assert one["durations"] == [None, 3.0, None] and one["success_rate"] == pytest.approx(1 / 3)
    assert [r["fallback"] for r in one["runs"]] == [True, False, True]
    assert (two["successes"], two["fallbacks"]) == (3, 0)
    summary = summarise(2, [out])
    assert summary["fallbacks"] == {"two-stage": 0, "one-stage": 2}
    text = markdown(2, cfg, [out], summary)
    assert "1/3 (+2 fallback)" in text and "Fallbacks" in text


def test_baselines_are_registered_and_run_from_the_command_line(tmp_path):
    from planners.cli import main
    from planners.methods import METHODS

    assert {"one-stage", "three-phase", "two-stage", "two-stage-length"} <= set(METHODS)
    out = tmp_path / "tp.json"
    rc = main(["plan", "--method", "three-phase", "--terrain", "flat:0", "--start-x", "0.8",
               "--kbf", "2,2.25", "--objective", "length", "--out", str(out)])
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["status"] == "success" and d["method"] == "three-phase"


# ----------------------------------------------------------------------------- comparison


def test_paper_tables_transcription():
    from planners.compare import CONDITIONS, load_paper_tables, paper_values

    p = load_paper_tables()
    t1, t2 = p["table1"], p["table2"]
    assert np.shape(t1["three-phase"]) == np.shape(t1["one-stage"]) == (3, 4)
    for m in ("two-stage", "one-stage"):
        for k in ("min", "mean", "std"):
            assert np.shape(t2[m][k]) == (3, 4)
    c = next(c for c in CONDITIONS if c.name == "x0.8_z0_k3")
    assert paper_values(p, 1, c) == {"three-phase": 0.1388, "one-stage": 0.0356}
    assert paper_values(p, 2, c)["two-stage"] == {"min": 6.91, "mean": 8.93, "std": 1.53}
    # the paper's own claims follow from its tables (mean of per-condition ratios)
    r = lambda a, b: float(np.mean(np.array(a) / np.array(b)))  # noqa: E731
    assert 1 - r(t1["one-stage"], t1["three-phase"]) == pytest.approx(0.60, abs=0.02)
    assert 1 - r(t2["one-stage"]["min"], t2["two-stage"]["min"]) == pytest.approx(0.16, abs=0.01)
    assert 1 - r(t2["one-stage"]["mean"], t2["two-stage"]["mean"]) == pytest.approx(0.18, abs=0.01)
    assert 1 - r(t2["one-stage"]["std"], t2["two-stage"]["std"]) == pytest.approx(0.42, abs=0.01)


def test_parse_condition():
    from planners.compare import CONDITIONS, parse_condition

    assert len(CONDITIONS) == 12
    assert parse_condition("x0.8_z-0.1_k2") == parse_condition("0.8,-0.1,2")
    with pytest.raises(ValueError, match="not one of"):
        parse_condition("0.7,0,1")
    with pytest.raises(ValueError, match="invalid"):
        parse_condition("somewhere")


def test_compare_end_to_end_writes_json_and_markdown(tmp_path):
    from planners.cli import main

    out = tmp_path / "cmp"
    rc = main(["compare", "--table", "1", "--starts", "1", "--workers", "1", "--out", str(out),
               "--conditions", "x0.8_z0_k2", "--three-phase-grid", "small", "--no-progress"])
    assert rc == 0
    d = json.loads((out / "table1.json").read_text())
    (cond,) = d["conditions"]
    assert cond["name"] == "x0.8_z0_k2"
    for m in ("three-phase", "one-stage"):
        assert cond["methods"][m]["status"] in STATUSES
        assert 0.0 <= cond["methods"][m]["success_rate"] <= 1.0
    assert cond["methods"]["three-phase"]["status"] == "success"
    assert cond["paper"] == {"three-phase": 0.1101, "one-stage": 0.0433}
    assert (out / "table1" / "x0.8_z0_k2.json").exists()
    assert (out / "table1" / "plans" / "x0.8_z0_k2" / "three-phase.json").exists()
    md = (out / "table1.md").read_text()
    assert "| ours 3-phase |" in md and "0.1101" in md
    assert (out / "table1_x0.8_z0_k2.png").stat().st_size > 0
    assert set(d["summary"]["targets"]) == {"length_ratio"}
    assert set(d["summary"]["success_rate"]) == {"three-phase", "one-stage"}


def test_compare_table2_and_resume(tmp_path):
    from planners.compare import CompareConfig, compare, parse_condition

    cfg = CompareConfig(table=2, starts=1, max_iter=60)
    cond = parse_condition("0.6,0,1")
    d = compare(cfg, tmp_path, [cond], workers=1, progress=False)
    m = d["conditions"][0]["methods"]
    for name in ("two-stage", "one-stage"):
        assert {"min", "mean", "std", "n_success", "success_rate", "runs", "successes",
                "fallbacks", "durations"} <= set(m[name])
        assert m[name]["runs"][0]["status"] in STATUSES
        assert m[name]["runs"][0]["seed"] == 0
    assert m["two-stage"]["n_success"] == 1
    md = (tmp_path / "table2.md").read_text()
    assert "ours 2-stage min/mean/std" in md
    f = tmp_path / "table2" / "x0.6_z0_k1.json"
    before = f.stat().st_mtime_ns
    d2 = compare(cfg, tmp_path, [cond], workers=1, progress=False, resume=True)
    assert f.stat().st_mtime_ns == before  # reused, not rerun
    assert d2["conditions"][0]["methods"]["two-stage"]["min"] == m["two-stage"]["min"]
