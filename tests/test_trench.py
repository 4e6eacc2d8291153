"""Multi-cycle excavation (issue 14): ``ExcavGym/UR5Trench-v0``, its cycles, the paper's
procedure and ``python -m agents.productivity``.

Fast by default: the env steps use the planner's ``length`` objective (about a second a
cycle); the env checkers and a whole procedure episode are ``slow``.
"""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import excav_gym  # noqa: F401
from agents.trench_policy import PaperProcedure
from excav_gym.envs.trench_cycle import (
    HELDOUT_KINDS,
    TRAIN_KINDS,
    Region,
    TrenchConfig,
    move_time,
    parse_trench_terrain,
    trench_terrain,
)
from excav_gym.envs.trench_env import PROFILE_SCALE, TRENCH_INFO_KEYS, UR5TrenchEnv
from excav_gym.terrain import flat

FAST = {"objective": "length"}


@pytest.fixture(scope="module")
def env():
    e = gym.make("ExcavGym/UR5Trench-v0", terrain="flat:-0.1", config=FAST)
    yield e
    e.close()


# --------------------------------------------------------------------- pieces
def test_region_success_criterion_is_every_node_within_tolerance():
    cfg = TrenchConfig()
    hm = flat(-0.1)
    reg = Region(cfg, hm, 0.10915)
    assert reg.xs[0] == pytest.approx(0.4) and reg.xs[-1] == pytest.approx(0.8)
    assert np.allclose(hm.ys[reg.iy], [0.09, 0.10, 0.11, 0.12])
    h = np.full(hm.heights.shape, -0.12 + 0.005)
    assert reg.done(h)
    i, j = reg.ix[7], reg.iy[2]
    h[i, j] += 1e-6
    assert not reg.done(h)
    h[i, j] = 0.5
    h[i, reg.iy[-1] + 1] = 0.5  # a node just outside the region does not count
    h[i, j] = -0.2
    assert reg.done(h)
    above = reg.above(np.full(hm.heights.shape, -0.1))
    assert above == pytest.approx(41 * 4 * 0.02 * 1e-4)


def test_profile_bins_take_the_highest_node():
    cfg = TrenchConfig()
    hm = flat(-0.1)
    reg = Region(cfg, hm, 0.10915)
    h = hm.heights.copy()
    h[reg.ix[0], reg.iy[1]] = -0.05
    p = reg.profile(h)
    assert p.shape == (cfg.profile_points,)
    assert p[0] == pytest.approx(0.07) and np.allclose(p[1:], 0.02)


def test_move_time_is_trapezoidal_on_the_slowest_joint():
    v = np.full(4, 0.3)
    assert move_time(np.zeros(4), np.array([0.0, 0.6, 0.0, 0.0]), v, 1.0) == pytest.approx(2.3)
    d = 0.04  # short move: triangular profile
    assert move_time(np.zeros(4), np.array([d, 0, 0, 0]), v, 1.0) == pytest.approx(2 * math.sqrt(d))


def test_terrain_kinds_and_specs():
    rng = np.random.default_rng(0)
    for kind in TRAIN_KINDS + HELDOUT_KINDS:
        hm = trench_terrain(kind, rng)
        assert np.all(np.isfinite(hm.heights))
        assert -0.16 < float(hm.height(0.6, 0.11)) < -0.06
    assert parse_trench_terrain(None) == (TRAIN_KINDS, None)
    assert parse_trench_terrain("heldout") == (HELDOUT_KINDS, None)
    kinds, hm = parse_trench_terrain("flat:-0.1")
    assert kinds == () and float(hm.heights.max()) == pytest.approx(-0.1)
    with pytest.raises(ValueError, match="terrain"):
        parse_trench_terrain(3)
    with pytest.raises(ValueError, match="unknown"):
        trench_terrain("cliff", rng)


def test_config_validation():
    with pytest.raises(ValueError, match="objective"):
        TrenchConfig(objective="fast")
    with pytest.raises(ValueError, match="max_cycles"):
        TrenchConfig(max_cycles=0)


# --------------------------------------------------------------------- the env
def test_make_without_arguments_and_reset(env):
    e = gym.make("ExcavGym/UR5Trench-v0")
    try:
        u = e.unwrapped
        assert isinstance(u, UR5TrenchEnv)
        assert u.cfg.region == (0.4, 0.8) and u.cfg.target_height == -0.12
        obs, info = e.reset(seed=1)
        assert e.observation_space.contains(obs)
        assert set(TRENCH_INFO_KEYS) <= set(info)
        assert info["terrain_kind"] in TRAIN_KINDS
    finally:
        e.close()
    obs, info = env.reset(seed=0)
    n = env.unwrapped.cfg.profile_points
    assert np.allclose(obs[:n] * PROFILE_SCALE, 0.02, atol=1e-6)
    assert not info["is_success"] and info["cycles"] == 0


def test_kwargs_override_config():
    e = UR5TrenchEnv(terrain="flat:-0.1", region=(0.5, 0.7), target_height=-0.11,
                     max_cycles=3, config=FAST)
    try:
        assert e.cfg.region == (0.5, 0.7) and e.cfg.max_cycles == 3
        assert e.cfg.target_height == -0.11 and e.cfg.objective == "length"
    finally:
        e.close()


def test_bad_actions(env):
    env.reset(seed=0)
    u = env.unwrapped
    for bad in ([np.nan, 0.0], [0.0, np.inf]):
        with pytest.raises(ValueError, match="NaN or inf"):
            env.step(np.array(bad, dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    assert u.decode_action([5.0, -5.0]) == pytest.approx((0.85, 1.0))
    x, k = u.decode_action(u.action_for(0.6, 3.0))
    assert x == pytest.approx(0.6, abs=1e-6) and k == pytest.approx(3.0, abs=1e-6)


def test_one_cycle_digs_dumps_and_conserves_volume(env):
    obs, info0 = env.reset(seed=0)
    u = env.unwrapped
    obs, r, term, trunc, info = env.step(u.action_for(0.84, 3.0))
    assert set(TRENCH_INFO_KEYS) <= set(info)
    assert info["feasible"] and info["cycles"] == 1
    assert info["collected_volume"] > 0.5 * u.runner.robot.bucket.volume
    assert info["dumped_volume"] > 0.0 and info["held_volume"] == 0.0
    assert info["spoil_volume"] == pytest.approx(info["dumped_volume"], rel=0.05)
    assert info["removed_volume"] > 0.0
    assert info["volume_error"] <= 1e-9
    assert info["cycle_time"] == pytest.approx(info["dig_time"] + info["move_time"])
    assert info["cost"] == pytest.approx(sum(info[f"cost_rule{i}"] for i in range(1, 9)))
    c = u.cfg
    expect = (c.w_removed * info["removed_volume"] / u.runner.robot.bucket.volume
              - c.w_time * info["cycle_time"])
    assert r == pytest.approx(expect)
    assert env.observation_space.contains(obs) and not trunc


def test_w_cost_charges_the_cycle_rule_cost_in_the_reward(env):
    act = env.unwrapped.action_for(0.62, 2.0)
    env.reset(seed=3)
    _, r0, *_, i0 = env.step(act)
    e = UR5TrenchEnv(terrain="flat:-0.1", config={**FAST, "w_cost": 2.0})
    try:
        e.reset(seed=3)
        _, r1, *_, i1 = e.step(act)
    finally:
        e.close()
    assert i1["cost"] == i0["cost"] and i0["feasible"]
    assert r1 == pytest.approx(r0 - 2.0 * i0["cost"])
    with pytest.raises(ValueError, match="w_cost"):
        TrenchConfig(w_cost=-1.0)


def test_determinism_per_seed(env):
    out = []
    for _ in range(2):
        obs0, _ = env.reset(seed=5)
        obs, r, *_, info = env.step(np.array([0.9, 0.3], dtype=np.float32))
        out.append((obs0, obs, r, info))
    (a0, a1, ra, ia), (b0, b1, rb, ib) = out
    assert np.array_equal(a0, b0) and np.array_equal(a1, b1) and ra == rb
    for k in TRENCH_INFO_KEYS:
        assert ia[k] == ib[k], k


def test_infeasible_request_costs_time_and_penalty_without_crash():
    e = UR5TrenchEnv(terrain="flat:-0.1", config={**FAST, "start_clearance": 0.8,
                                                    "max_cycles": 2})
    try:
        e.reset(seed=0)
        obs, r, term, trunc, info = e.step(np.zeros(2, dtype=np.float32))
        c = e.cfg
        assert not info["feasible"] and info["dig_reason"] == "no_start"
        assert info["cycle_time"] == c.infeasible_time
        assert r == pytest.approx(-c.w_time * c.infeasible_time - c.infeasible_penalty)
        _, _, term, trunc, info = e.step(np.zeros(2, dtype=np.float32))
        assert trunc and not term and info["cycles"] == 2
    finally:
        e.close()


def test_obs_history_shows_the_last_request_and_the_no_dig_count():
    """Opt-in: 3 more observation values - the last action and the consecutive requests
    that ran no dig / max_cycles; a dug request resets the count."""
    e = UR5TrenchEnv(terrain="flat:-0.1", config={**FAST, "start_clearance": 0.8,
                                                    "max_cycles": 4, "obs_history": True})
    try:
        n = e.cfg.profile_points
        assert e.observation_space.shape == (n + 6,)
        obs, _ = e.reset(seed=0)
        assert obs.shape == (n + 6,) and np.all(obs[-3:] == 0.0)
        a = np.array([0.3, -0.5], dtype=np.float32)
        for k in (1, 2):
            obs, *_ , info = e.step(a)
            assert info["dig_reason"] == "no_start"
            assert obs[-3:-1] == pytest.approx(a) and obs[-1] == pytest.approx(k / 4)
            assert e.observation_space.contains(obs)
        obs, _ = e.reset(seed=1)
        assert np.all(obs[-3:] == 0.0)
    finally:
        e.close()
    e = UR5TrenchEnv(terrain="flat:-0.1", config={**FAST, "obs_history": True})
    try:
        e.reset(seed=0)
        e._no_dig = 3  # as after three failed requests
        obs, *_, info = e.step(e.action_for(0.84, 3.0))
        assert info["feasible"] and obs[-1] == 0.0
    finally:
        e.close()


def test_paper_procedure_retries_the_same_with_history_observations():
    """The procedure reads the collected volume at index n + 2, not the last value: with
    ``obs_history`` its retries are the same."""
    e = UR5TrenchEnv(terrain="flat:-0.1", config={**FAST, "obs_history": True})
    try:
        n = e.cfg.profile_points
        pol = PaperProcedure(e)
        obs = np.zeros(n + 6, dtype=np.float32)
        obs[:n] = 0.02 / PROFILE_SCALE
        obs[-1] = 0.5  # a no-dig count: must not read as collected volume
        first = e.decode_action(pol.act(obs))
        obs[n + 1] = 0.1
        again = e.decode_action(pol.act(obs))
        assert first[1] == pytest.approx(3.0, abs=1e-6)
        assert again[1] == pytest.approx(pol.fallback_kbf[0], abs=1e-6)
    finally:
        e.close()


def test_paper_procedure_entry_rule(env):
    env.reset(seed=0)
    u = env.unwrapped
    pol = PaperProcedure(env)
    n = u.cfg.profile_points
    obs = np.zeros(n + 3, dtype=np.float32)
    prof = np.full(n, -0.01)
    prof[3:6] = 0.02  # stretch 0.46-0.50 m
    prof[12:15] = 0.03  # stretch 0.64-0.68 m, holds the highest sample
    obs[:n] = prof / PROFILE_SCALE
    assert pol.entry(obs) == pytest.approx(0.68 + 0.01 + pol.lead)
    a = pol.act(obs)
    assert u.decode_action(a)[1] == pytest.approx(3.0, abs=1e-6)
    # the same observation again after cycles that dug nothing: lower K_bf, then shift
    obs[n + 1] = 0.1
    for kbf in pol.fallback_kbf:
        x, k = u.decode_action(pol.act(obs))
        assert k == pytest.approx(kbf, abs=1e-6) and x == pytest.approx(0.69 + pol.lead)
    x, k = u.decode_action(pol.act(obs))
    assert k == pytest.approx(3.0, abs=1e-6)
    assert x == pytest.approx(0.69 + pol.lead + pol.retry_offsets[0], abs=1e-6)


def test_paper_procedure_runway_keeps_the_exit_beyond_the_region(env):
    """A near-end stretch is entered no nearer than region[0] + runway (the pushed soil
    then lands beyond the region's near end); runway=0 is the plain far-end rule."""
    env.reset(seed=0)
    u = env.unwrapped
    n = u.cfg.profile_points
    obs = np.zeros(n + 3, dtype=np.float32)
    prof = np.full(n, -0.01)
    prof[0:3] = 0.05  # a pile at 0.40-0.44 m
    obs[:n] = prof / PROFILE_SCALE
    assert PaperProcedure(env).entry(obs) == pytest.approx(u.cfg.region[0] + 0.2)
    assert PaperProcedure(env, runway=0.0).entry(obs) == pytest.approx(0.44 + 0.01 + 0.03)


# --------------------------------------------------------------------- slow
@pytest.mark.slow
def test_productivity_setup_finishes_with_the_length_objective():
    """The paper's setup (flat -0.1 m, target -0.12 m, K_bf = 3): the procedure finishes
    within 5 digs (the paper's count) with the length objective."""
    e = UR5TrenchEnv(terrain="flat:-0.1", config=FAST)
    try:
        pol = PaperProcedure(e)
        obs, info = e.reset(seed=0)
        for _ in range(5):
            obs, _, term, trunc, info = e.step(pol.predict(obs)[0])
            if term or trunc:
                break
        assert info["is_success"] and info["volume_error"] <= 1e-9
    finally:
        e.close()


@pytest.mark.slow
def test_gymnasium_and_sb3_env_checkers():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    e = UR5TrenchEnv(terrain="flat:-0.1", config={**FAST, "max_cycles": 3})
    try:
        check_env(e, skip_render_check=True)
        sb3_check_env(e, warn=True)
    finally:
        e.close()


@pytest.mark.slow
def test_productivity_cli(tmp_path):
    from agents.productivity import main

    out = tmp_path / "prod"
    assert main(["--policy", "heuristic", "--terrain", "flat:-0.1", "--episodes", "1",
                 "--objective", "length", "--max-cycles", "3", "--out", str(out),
                 "--figure"]) == 0
    doc = json.loads((out / "results.json").read_text())
    ep = doc["episodes"][0]
    assert {"seed", "cycles", "total_time", "removed_volume", "cost", "success"} <= set(ep)
    assert {"success_rate", "mean_cycles", "mean_total_time", "mean_cost"} <= set(doc["summary"])
    assert ep["volume_error"] <= 1e-9
    assert (out / "results.md").is_file() and (out / "profiles.png").is_file()


def test_productivity_cli_bad_seeds_and_fallback(tmp_path, capsys):
    from agents.productivity import main

    for argv, word in ((["--seeds", "1,x"], "--seeds"), (["--fallback-kbf", "a"], "--fallback-kbf"),
                       (["--fallback-kbf", "nan"], "--fallback-kbf"), (["--lead", "-1"], "--lead"),
                       (["--lead", "0.05", "--policy", str(tmp_path)], "--lead")):
        with pytest.raises(SystemExit) as err:
            main([*argv, "--out", str(tmp_path / "o")])
        assert err.value.code == 2 and word in capsys.readouterr().err
    assert main(["--fallback-kbf", "5,2", "--objective", "length",
                 "--out", str(tmp_path / "o")]) == 2
    assert "outside the env's K_bf range" in capsys.readouterr().err


def test_productivity_cli_bad_policy(tmp_path, capsys):
    from agents.productivity import main

    assert main(["--policy", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "heuristic" in capsys.readouterr().err


def test_render_rgb_array_and_record_video(tmp_path):
    """``render_mode="rgb_array"``: a uint8 camera frame per cycle, RecordVideo writes a
    video; an unknown render mode is a ValueError; no render mode renders None."""
    with pytest.raises(ValueError, match="render_mode"):
        UR5TrenchEnv(render_mode="human", terrain="flat:-0.1")
    e = gym.make("ExcavGym/UR5Trench-v0", render_mode="rgb_array", terrain="flat:-0.1",
                 max_cycles=1, config=FAST, render_width=64, render_height=48)
    try:
        e.reset(seed=0)
        frame = e.render()
        assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0
    finally:
        e.close()
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    v = RecordVideo(gym.make("ExcavGym/UR5Trench-v0", render_mode="rgb_array",
                             terrain="flat:-0.1", max_cycles=1, config=FAST,
                             render_width=64, render_height=48),
                    str(tmp_path), episode_trigger=lambda i: True, disable_logger=True)
    try:
        v.reset(seed=0)
        _, _, term, trunc, _ = v.step(v.unwrapped.action_for(0.6, 3.0))
        assert term or trunc
    finally:
        v.close()
    assert list(tmp_path.glob("*.mp4"))
