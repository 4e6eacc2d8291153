"""Unit tests of the environment's pieces: fast pose and surface, costs, rewards, obs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from excav_gym.config import RobotConfig, RuleConfig
from excav_gym.envs.config import EnvConfig, RewardWeights, TaskConfig
from excav_gym.envs.costs import DigCosts, Sample
from excav_gym.envs.observation import BOUND, LAYOUT, ObservationBuilder
from excav_gym.envs.pose import Poser
from excav_gym.envs.rewards import INFO_KEYS, reward_terms
from excav_gym.envs.surface import Surface
from excav_gym.kinematics import load_arm
from excav_gym.terrain import slope, smooth_random

ARM = load_arm(RobotConfig())


def test_poser_matches_planar_arm():
    rng = np.random.default_rng(0)
    poser = Poser(ARM)
    for _ in range(50):
        q = rng.uniform([-1, -2.5, 0.3, -4], [1, -0.3, 2.5, 0])
        qd = rng.uniform(-0.3, 0.3, 4)
        p = poser.pose(q, qd)
        np.testing.assert_allclose(p.tip, ARM.tip_rz(q), atol=1e-12)
        np.testing.assert_allclose(p.tip_world, ARM.tip_world(q), atol=1e-12)
        np.testing.assert_allclose(p.heel_world, ARM.heel_world(q), atol=1e-12)
        np.testing.assert_allclose(p.heading, ARM.heading(q), atol=1e-12)
        assert p.heading_angle == pytest.approx(float(ARM.heading_angle(q)), abs=1e-12)
        for w, point in zip(p.points_world, ARM.points, strict=True):
            np.testing.assert_allclose(w, ARM.point_world(q, point), atol=1e-12)
        _, jac = ARM.tip_world_jacobian(q)
        np.testing.assert_allclose(p.tip_velocity_world, jac @ qd, atol=1e-12)
        _, jrz = ARM.point_rz_jacobian(q, ARM.tip)
        np.testing.assert_allclose(p.tip_velocity, jrz @ qd, atol=1e-12)
        np.testing.assert_allclose(p.normal[:2], ARM.plane(q[0]).normal, atol=1e-12)


def test_surface_matches_heightmap():
    hm = smooth_random(4, max_tilt_deg=5.0)
    s = Surface(hm.heights, hm.origin, hm.resolution)
    rng = np.random.default_rng(1)
    x = rng.uniform(-0.1, 1.3, 200)
    y = rng.uniform(-0.6, 0.6, 200)
    x[:3] = (hm.x_max, hm.origin[0], 0.5)  # edges
    y[:3] = (hm.y_max, 0.0, hm.origin[1])
    np.testing.assert_allclose(s.heights_at(x, y), hm.height(x, y), atol=1e-15)
    d = np.array([math.cos(0.3), math.sin(0.3)])
    gx, gy = hm.gradient(x, y)
    for k in range(len(x)):
        z, sl = s.height_slope(x[k], y[k], d[0], d[1])
        assert z == pytest.approx(float(hm.height(x[k], y[k])), abs=1e-15)
        assert s.height(x[k], y[k]) == pytest.approx(z, abs=1e-15)
        assert sl == pytest.approx(gx[k] * d[0] + gy[k] * d[1], abs=1e-12)


def test_surface_follows_live_array():
    hm = slope(0.0, 10.0)
    h = np.array(hm.heights)
    s = Surface(h, hm.origin, hm.resolution)
    before = s.height(0.5, 0.0)
    h += 0.1
    assert s.height(0.5, 0.0) == pytest.approx(before + 0.1)
    assert s.heights_at(np.array([0.5]), np.array([0.0]))[0] == pytest.approx(before + 0.1)


def _sample(r, z, v, h_deg, surface=0.0):
    a = math.radians(h_deg)
    return Sample((r, z), v, (math.cos(a), math.sin(a)), surface, 0.0)


def _flat(lam):
    return 0.0, 0.0


def test_costs_valid_dig_is_free():
    """Enter down-and-back, turn clockwise with the heading ahead, leave heading up."""
    c = DigCosts(RuleConfig())
    c.reset(_sample(0.70, 0.01, (-0.01, -0.02), -110))
    seq = [
        _sample(0.69, -0.01, (-0.01, -0.02), -110),  # entry
        _sample(0.67, -0.02, (-0.02, -0.005), -160),
        _sample(0.65, -0.02, (-0.02, 0.0), -170),
        _sample(0.64, -0.01, (0.0, 0.02), -230),
        _sample(0.64, 0.01, (0.0, 0.02), -240),  # exit, heading 120 deg (up)
    ]
    events = [c.step(s, _flat) for s in seq]
    assert events[0].entered and not events[0].exited
    assert events[-1].exited and not events[-1].in_soil
    for e in events:
        assert e.total == pytest.approx(0.0, abs=1e-12), e.costs


def test_costs_push_and_turn_violations():
    c = DigCosts(RuleConfig())
    c.reset(_sample(0.70, -0.01, (0.0, -0.02), -180))
    # plate flat, moving straight down below the surface: the underside presses (rule 5)
    e = c.step(_sample(0.70, -0.03, (0.0, -0.02), -180), _flat)
    assert e.costs[4] == pytest.approx(1.0)
    # heading turning counter-clockwise (rule 8)
    e = c.step(_sample(0.70, -0.04, (0.0, -0.02), -170), _flat)
    assert e.costs[7] > 0.1
    # translation turning counter-clockwise (rule 4): from down to down-and-away
    e = c.step(_sample(0.71, -0.05, (0.02, -0.02), -170), _flat)
    assert e.costs[3] > 0.5


def test_costs_entry_and_exit_rules():
    c = DigCosts(RuleConfig())
    # entering with the heading pointing up (rule 6) and moving sideways-down
    c.reset(_sample(0.70, 0.001, (-0.02, -0.001), 90))
    e = c.step(_sample(0.68, -0.001, (-0.02, -0.001), 90), _flat)
    assert e.entered and e.costs[5] > 0.5 and e.costs[1] > 0.1
    assert e.costs[0] == pytest.approx(0.0, abs=1e-9)  # interpolated crossing on the surface
    # the episode ends with the tip still 3 cm deep: rule 1 violated by the depth
    e = c.step(_sample(0.66, -0.03, (-0.02, -0.02), -170), _flat, final=True)
    assert e.costs[0] == pytest.approx(0.03 - RuleConfig().surface_tol)
    assert e.costs[6] > 0  # heading not up at the end (rule 7)


def test_costs_slow_samples_skip_direction_rules():
    c = DigCosts(RuleConfig(), min_speed=1e-3)
    c.reset(_sample(0.70, -0.02, (-0.01, 0.0), -170))
    c.step(_sample(0.69, -0.02, (-0.01, 0.0), -170), _flat)
    # almost at rest with a jittering velocity: no rule 4/5 verdict
    e = c.step(_sample(0.69, -0.02, (1e-6, -1e-6), -170), _flat)
    assert e.costs[3] == 0.0 and e.costs[4] == 0.0


def test_reward_terms_telescope_and_modes():
    w = RewardWeights()
    kb = [0.0, 0.5, 1.2, 2.1, 2.6, 2.4]
    total = sum(
        reward_terms(w, a, b, 2.0, 0.0, 0.0, False, False)["reward_progress"]
        + reward_terms(w, a, b, 2.0, 0.0, 0.0, False, False)["reward_overfill"]
        for a, b in zip(kb[:-1], kb[1:], strict=True)
    )
    assert total == pytest.approx(w.progress * 2.0 - w.overfill * 0.4)
    t = reward_terms(RewardWeights.for_mode("sparse"), 0.0, 1.0, 2.0, 3.0, 1.0, False, True)
    assert set(t) == set(INFO_KEYS) and all(v == 0.0 for v in t.values())
    t = reward_terms(
        RewardWeights.for_mode("sparse", cost=0.5), 0.0, 1.0, 2.0, 3.0, 1.0, True, False
    )
    assert t["reward_success"] == 10.0 and t["reward_cost"] == -0.5
    with pytest.raises(ValueError, match="reward_mode"):
        RewardWeights.for_mode("shaped")


def test_observation_layout_and_bounds():
    b = ObservationBuilder(RobotConfig())
    assert b.size == sum(n for _, n in LAYOUT) == b.space.shape[0]
    obs = b.build(
        np.array([0.0, -1.0, 1.7, -3.0]),
        np.zeros(4),
        (0.7, 0.0),
        (-0.7, -0.7),
        (0.0, 0.0),
        np.full(16, 100.0),
        1.0,
        (1.0, 1.5),
        2e-4,
        0.5,
        True,
        0.02,
    )
    assert obs.dtype == np.float32 and b.space.contains(obs)
    assert np.all(obs[b.slices["profile"]] == BOUND)  # clipped into the bounds
    assert obs[b.slices["in_soil"]][0] == 1.0
    assert obs[b.slices["held"]][0] == pytest.approx(0.5)


@pytest.mark.parametrize(
    ("cls", "kwargs", "match"),
    [
        (TaskConfig, {"start_x": (0.9, 0.5)}, "start_x"),
        (TaskConfig, {"terrain_weights": (0.0, 0.0, 0.0)}, "terrain_weights"),
        (TaskConfig, {"min_fill": 2.0}, "min_fill"),
        (EnvConfig, {"substeps": 0}, "substeps"),
        (RewardWeights, {"success": -1.0}, "success"),
    ],
)
def test_configs_reject_bad_values(cls, kwargs, match):
    with pytest.raises(ValueError, match=match):
        cls(**kwargs)


def test_height_query_gives_the_same_swept_volume():
    from excav_gym.envs.surface import HeightQuery
    from excav_gym.swept_volume import swept_volume

    hm = smooth_random(5)
    q = HeightQuery(Surface(hm.heights, hm.origin, hm.resolution))
    t = np.linspace(0, 1, 30)
    tips = np.stack([0.75 - 0.2 * t, np.full(30, 0.1), -0.05 - 0.06 * np.sin(np.pi * t)], axis=1)
    lat = np.array([0.0, 1.0])
    a = swept_volume(tips, lat, hm, 0.08, 5).volume
    b = swept_volume(tips, lat, q, 0.08, 5).volume
    assert a > 0 and b == pytest.approx(a, rel=1e-12)


def test_surface_along_a_line():
    hm = smooth_random(6)
    s = Surface(hm.heights, hm.origin, hm.resolution)
    t = np.linspace(-0.3, 0.2, 16)
    for x0, y0, ang in ((0.6, 0.1, 0.3), (1.05, 0.35, -0.2), (0.15, -0.38, 2.0)):
        d = (math.cos(ang), math.sin(ang))
        got = s.along(x0, y0, d[0], d[1], t)
        np.testing.assert_allclose(got, hm.height(x0 + t * d[0], y0 + t * d[1]), atol=1e-15)


# --------------------------------------------------------------------- task outcome
def _task_and_state(**kw):
    from dataclasses import replace

    from excav_gym.envs.task import DigTask, StepState
    from excav_gym.terrain import GridSpec as Grid

    cfg = EnvConfig()
    task = DigTask(cfg.task, cfg.robot, ARM, Grid(cfg.grid_x, cfg.grid_y, cfg.grid_resolution),
                   rules=cfg.rules)
    lo, hi = np.asarray(cfg.robot.position_lower), np.asarray(cfg.robot.position_upper)
    running = StepState(q=0.5 * (lo + hi)[:4], clearance=0.1, in_soil=True, was_in_soil=True,
                        heel_depth=0.01, held_volume=2e-4, heading=(0.0, 1.0), kbf=1.2,
                        target=(1.0, 1.5), steps=10, horizon=150)
    return task, replace(running, **kw), (lo, hi)


def _no_contact_query():
    raise AssertionError("arm contacts must not be queried after an earlier failure")


def test_task_outcome_decides_termination_and_success():
    from excav_gym.envs.task import TERMINATION_REASONS

    task, st, (lo, hi) = _task_and_state()
    seen = []
    out = task.outcome(st, lambda: ())
    assert (out.terminated, out.truncated, out.reason, out.is_success) == (False, False, "", False)
    seen.append(out.reason)
    # failures, in order: joint limit, clearance (neither queries contacts), arm contact
    q = st.q.copy()
    q[2] = hi[2] - 1e-4
    for kw, query, reason in [({"q": q}, _no_contact_query, "joint_limit"),
                              ({"clearance": -1e-3}, _no_contact_query, "clearance"),
                              ({}, lambda: ("wrist_3_link",), "arm_contact")]:
        _, s, _ = _task_and_state(**kw)
        out = task.outcome(s, query)
        assert out.terminated and not out.truncated and not out.is_success and out.reason == reason
        seen.append(out.reason)
    assert task.outcome(st, lambda: ("wrist_3_link",)).contacts == ("wrist_3_link",)
    # leaving the soil: success needs fill > min_fill, heading up, K_bf in the band
    left = {"in_soil": False, "heel_depth": 0.0}
    _, s, _ = _task_and_state(**left)
    out = task.outcome(s, lambda: ())
    assert out.terminated and out.is_success and out.reason == "success"
    seen.append(out.reason)
    for bad in ({"kbf": 1.6}, {"held_volume": 0.0}, {"heading": (1.0, 0.0)}):
        _, s, _ = _task_and_state(**left, **bad)
        out = task.outcome(s, lambda: ())
        assert out.terminated and not out.is_success and out.reason == "left_terrain", bad
    seen.append(out.reason)
    # not yet left: heel still in, or never in the soil
    for kw in ({"in_soil": False, "heel_depth": 1e-3}, {"in_soil": False, "was_in_soil": False,
                                                          "heel_depth": -0.05}):
        _, s, _ = _task_and_state(**kw)
        assert task.outcome(s, lambda: ()).reason == ""
    # the time limit truncates (a termination on the last step wins)
    _, s, _ = _task_and_state(steps=150)
    out = task.outcome(s, lambda: ())
    assert out.truncated and not out.terminated and out.reason == "time_limit"
    seen.append(out.reason)
    _, s, _ = _task_and_state(steps=150, clearance=-1.0)
    assert task.outcome(s, _no_contact_query).terminated
    assert sorted(seen) == sorted(TERMINATION_REASONS)  # one owner of the reason names


def test_observation_decode_inverts_build():
    robot = RobotConfig()
    b = ObservationBuilder(robot, 16, (0.25, 0.1), 4e-4)
    rng = np.random.default_rng(0)
    lo, hi = np.asarray(robot.position_lower)[:4], np.asarray(robot.position_upper)[:4]
    for _ in range(20):
        q = rng.uniform(lo, hi)
        qd = rng.uniform(-1, 1, 4) * np.asarray(robot.vmax)
        tip = (float(rng.uniform(0.4, 1.0)), float(rng.uniform(-0.2, 0.3)))
        a = rng.uniform(-np.pi, np.pi)
        heading = (math.cos(a), math.sin(a))
        v = (float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-0.3, 0.3)))
        profile = tip[1] + rng.uniform(-0.3, 0.3, 16)
        kbf, target = float(rng.uniform(0, 3)), (1.0, 1.5)
        held, left, in_soil, depth = float(rng.uniform(0, 4e-4)), 0.25, bool(rng.random() < 0.5), 0.03
        o = b.decode(b.build(q, qd, tip, heading, v, profile, kbf, target, held, left, in_soil,
                             depth))
        tol = {"rtol": 1e-6, "atol": 2e-6}
        np.testing.assert_allclose(o.q, q, **tol)
        np.testing.assert_allclose(o.qd, qd, **tol)
        np.testing.assert_allclose(o.tip, tip, **tol)
        np.testing.assert_allclose(o.heading, heading, **tol)
        np.testing.assert_allclose(o.tip_velocity, v, **tol)
        np.testing.assert_allclose(o.profile, profile, **tol)
        np.testing.assert_allclose([o.kbf, *o.target, o.time_left, o.depth],
                                   [kbf, *target, left, depth], **tol)
        assert o.held == pytest.approx(held, rel=1e-6, abs=1e-12) and o.in_soil is in_soil
    with pytest.raises(ValueError, match="does not match the layout's 37"):
        b.decode(np.zeros(41))
