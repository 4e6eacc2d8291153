"""Contract tests of the Gymnasium environment ``ExcavGym/UR5Dig-v0`` and its variants."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from dig_scripts import joint_knots, push_waypoints, scoop_waypoints, track
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import excav_gym  # noqa: F401  (registers the ids)
from excav_gym.envs import INFO_KEYS, TERMINATION_REASONS, UR5DigEnv
from excav_gym.envs.plotting import plot_episode
from excav_gym.wrappers import CostPenalty, SafetyGymnasiumAdapter

ENV_ID = "ExcavGym/UR5Dig-v0"
VARIANTS = (
    "ExcavGym/UR5Dig-v0",
    "ExcavGym/UR5DigFlat-v0",
    "ExcavGym/UR5DigSlope-v0",
    "ExcavGym/UR5DigRandom-v0",
    "ExcavGym/UR5DigSparse-v0",
)
DESIGN_KEYS = {
    "cost",
    *(f"cost_rule{k}" for k in range(1, 9)),
    "swept_volume",
    "kbf",
    "excavated_volume",
    "is_success",
}


def rollout(env, seed: int, n: int, action_seed: int = 0):
    """``n`` random steps with auto-reset; returns the observations, rewards and infos."""
    rng = np.random.default_rng(action_seed)
    obs, info = env.reset(seed=seed)
    out_obs, out_rew, out_info = [obs], [], [info]
    for _ in range(n):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 4))
        out_obs.append(obs)
        out_rew.append(reward)
        out_info.append(info)
        if terminated or truncated:
            obs, info = env.reset()
            out_obs.append(obs)
            out_info.append(info)
    return out_obs, out_rew, out_info


@pytest.fixture(scope="module")
def env():
    e = UR5DigEnv()
    yield e
    e.close()


# ------------------------------------------------------------------ API checkers
def test_gymnasium_check_env_no_warnings():
    import gc

    gc.collect()  # earlier tests' unclosed objects warn now, not inside the block
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        from gymnasium.utils.env_checker import check_env
        from gymnasium.utils.passive_env_checker import env_render_passive_checker

        env = gym.make(ENV_ID).unwrapped
        # the render check would open the "human" GUI; rgb_array is checked below
        check_env(env, skip_render_check=True)
        env.close()
        env = gym.make(ENV_ID, render_mode="rgb_array").unwrapped
        check_env(env, skip_render_check=True)
        env.reset(seed=0)
        env_render_passive_checker(env)
        env.close()
    assert [str(w.message) for w in rec] == []


def test_sb3_check_env_no_warnings():
    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        env = gym.make(ENV_ID).unwrapped
        check_env(env, warn=True)
        env.close()
    assert [str(w.message) for w in rec] == []


@pytest.mark.parametrize("env_id", VARIANTS)
def test_registered_variants_make_without_arguments(env_id):
    env = gym.make(env_id)
    try:
        assert env.spec.max_episode_steps == 150
        obs, info = env.reset(seed=3)
        assert env.observation_space.contains(obs)
        obs, *_ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
    finally:
        env.close()


def test_make_keyword_variants():
    env = gym.make(
        ENV_ID,
        terrain="slope:0.0:10",
        target=(1.0, 1.5),
        reward_mode="sparse",
        cost_as_penalty=0.5,
        start_x=0.6,
    )
    try:
        u = env.unwrapped
        _, info = env.reset(seed=0)
        assert (info["target_lo"], info["target_hi"]) == (1.0, 1.5)
        assert info["terrain_kind"] == "fixed"
        assert u.cfg.reward.cost == 0.5 and u.cfg.reward.time == 0.0
        assert u.reference_terrain.height(0.6, 0.0) == pytest.approx(0.0)
        assert u._episode.start[0] == pytest.approx(0.6)
    finally:
        env.close()
    with pytest.raises(ValueError, match="reward_mode"):
        UR5DigEnv(reward_mode="shaped")
    with pytest.raises(ValueError, match="terrain"):
        UR5DigEnv(terrain=42)
    with pytest.raises(ValueError, match="render_mode"):
        UR5DigEnv(render_mode="video")


# ------------------------------------------------------------------ determinism
def test_same_seed_same_episode_and_history_independent():
    a, b = UR5DigEnv(), UR5DigEnv()
    try:
        rollout(b, seed=1, n=40, action_seed=9)  # b has a different history
        oa, ra, ia = rollout(a, seed=5, n=200)
        ob, rb, ib = rollout(b, seed=5, n=200)
        assert len(oa) == len(ob)
        for x, y in zip(oa, ob, strict=True):
            np.testing.assert_array_equal(x, y)
        assert ra == rb
        assert ia == ib
    finally:
        a.close()
        b.close()


def test_different_seeds_differ(env):
    o1, _ = env.reset(seed=1)
    o2, _ = env.reset(seed=2)
    assert not np.array_equal(o1, o2)
    starts = {tuple(np.round(env.reset(seed=s)[0], 4)) for s in range(6)}
    assert len(starts) == 6


def test_initial_state_randomised_and_observation_not_constant(env):
    obs = np.array([env.reset(seed=s)[0] for s in range(12)])
    b = env.obs_builder.slices
    for name in ("q", "tip", "heading", "profile", "target"):
        assert obs[:, b[name]].std(axis=0).max() > 1e-3, name
    kinds = {env.reset(seed=s)[1]["terrain_kind"] for s in range(12)}
    assert kinds == {"flat", "slope", "random"}


# ------------------------------------------------------------------ actions, spaces
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**16),
    actions=st.lists(
        st.lists(st.floats(-3.0, 3.0, allow_nan=False), min_size=4, max_size=4),
        min_size=1,
        max_size=25,
    ),
)
def test_observations_stay_finite_and_in_space(seed, actions):
    env = _shared_env()
    obs, _ = env.reset(seed=seed)
    assert env.observation_space.contains(obs)
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(np.asarray(a))
        assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
        assert np.isfinite(reward) and info["cost"] >= 0
        if terminated or truncated:
            break


_SHARED: list[UR5DigEnv] = []


def _shared_env() -> UR5DigEnv:
    if not _SHARED:
        _SHARED.append(UR5DigEnv())
    return _SHARED[0]


def test_out_of_range_actions_are_clipped():
    a, b = UR5DigEnv(), UR5DigEnv()
    try:
        a.reset(seed=4)
        b.reset(seed=4)
        for _ in range(5):
            oa, ra, *_ = a.step(np.array([5.0, -7.0, 0.5, 1.5]))
            ob, rb, *_ = b.step(np.array([1.0, -1.0, 0.5, 1.0]))
            np.testing.assert_array_equal(oa, ob)
        qd = oa[a.obs_builder.slices["qd"]]
        assert np.all(np.abs(qd) <= 1.0 + 1e-2)
    finally:
        a.close()
        b.close()


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nan_inf_actions_raise_and_leave_env_usable(bad):
    a, b = UR5DigEnv(), UR5DigEnv()
    try:
        a.reset(seed=8)
        b.reset(seed=8)
        with pytest.raises(
            ValueError, match=r"action contains NaN or inf: \[.*\]; expected finite"
        ):
            a.step(np.array([0.1, bad, 0.0, 0.0]))
        oa, ra, *_ = a.step(np.array([0.1, 0.2, 0.0, -0.1]))
        ob, rb, *_ = b.step(np.array([0.1, 0.2, 0.0, -0.1]))
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb
    finally:
        a.close()
        b.close()


def test_close_twice_is_safe():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    env.close()
    env.close()


# ------------------------------------------------------------------ pickling, vectors
def test_env_pickles_mid_episode(env):
    env.reset(seed=11)
    for _ in range(5):
        env.step(np.array([0.2, 0.3, -0.2, 0.1]))
    clone = pickle.loads(pickle.dumps(env))
    try:
        for _ in range(3):
            oa, ra, ta, tra, ia = env.step(np.array([0.0, 0.5, 0.3, -0.2]))
            ob, rb, tb, trb, ib = clone.step(np.array([0.0, 0.5, 0.3, -0.2]))
            np.testing.assert_allclose(oa, ob, atol=1e-4)
            assert ia.keys() == ib.keys()
        obs, _ = clone.reset(seed=2)
        assert clone.observation_space.contains(obs)
    finally:
        clone.close()


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_gymnasium_make_vec(mode):
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode)
    try:
        obs, info = envs.reset(seed=0)
        assert obs.shape == (2, envs.single_observation_space.shape[0])
        for _ in range(5):
            obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
        assert np.all(np.isfinite(obs)) and rew.shape == (2,)
        assert "cost" in info and info["cost"].shape == (2,)
    finally:
        envs.close()


def test_sb3_subproc_vec_env():
    from stable_baselines3.common.vec_env import SubprocVecEnv

    # "module:id" makes the worker import excav_gym (and so register the ids) first
    vec = SubprocVecEnv([lambda: gym.make(f"excav_gym:{ENV_ID}") for _ in range(2)])
    try:
        vec.seed(0)
        obs = vec.reset()
        assert obs.shape == (2, 37)
        for _ in range(5):
            obs, rew, done, infos = vec.step(np.stack([vec.action_space.sample()] * 2))
        assert np.all(np.isfinite(obs)) and all("cost" in i for i in infos)
    finally:
        vec.close()


# ------------------------------------------------------------------ info contract
def test_info_keys_identical_on_reset_and_every_step(env):
    _, _, infos = rollout(env, seed=21, n=120)
    keys = set(INFO_KEYS)
    assert DESIGN_KEYS <= keys
    for info in infos:
        assert set(info) == keys
        assert isinstance(info["is_success"], bool)
        assert isinstance(info["cost"], float) and info["cost"] >= 0.0
        assert info["cost"] == pytest.approx(sum(info[f"cost_rule{k}"] for k in range(1, 9)))
        assert all(0.0 <= info[f"cost_rule{k}"] <= 1.0 for k in range(1, 9))
        assert info["kbf"] == pytest.approx(info["swept_volume"] / 4.0e-4)
        assert info["excavated_volume"] == info["held_volume"] >= 0.0
        assert info["terminated_reason"] in TERMINATION_REASONS


def test_reward_is_the_sum_of_its_terms(env):
    env.reset(seed=3)
    rng = np.random.default_rng(3)
    for _ in range(30):
        _, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 4))
        terms = sum(info[k] for k in info if k.startswith("reward_"))
        assert reward == pytest.approx(terms)
        if terminated or truncated:
            break


def test_time_limit_truncates_at_150(env):
    env_ = gym.make(ENV_ID, terrain="flat:-0.15")  # far below: the bucket stays in the air
    try:
        env_.reset(seed=0)
        for _ in range(150):
            _, _, terminated, truncated, info = env_.step(np.zeros(4))
            assert not terminated
        assert truncated and info["terminated_reason"] == "time_limit"
    finally:
        env_.close()


# ------------------------------------------------------------------ soil, digging
def test_soil_is_conserved_over_random_episodes(env):
    for seed in (0, 1, 2):
        env.reset(seed=seed)
        v0 = env.soil.total_volume()
        scale = float(np.abs(env.soil.heights).sum()) * env.soil.cell_area + 4e-4
        rng = np.random.default_rng(seed)
        for _ in range(80):
            # bias downwards so that the bucket digs
            a = rng.uniform(-1, 1, 4) + np.array([0.0, 0.4, 0.0, 0.0])
            _, _, terminated, truncated, info = env.step(a)
            assert abs(info["soil_total_volume"] - v0) <= 1e-9 * scale
            if terminated or truncated:
                break


@pytest.fixture(scope="module")
def scoop():
    env = UR5DigEnv(terrain="flat:0.0", target=(0.5, 3.0))
    knots = joint_knots(env.arm, scoop_waypoints(0.70, 0.0), env.cfg.robot.vmax, env.cfg.dt)
    rewards, infos = track(env, knots)
    yield env, rewards, infos
    env.close()


def test_scripted_scoop_collects_soil(scoop):
    env, rewards, infos = scoop
    last = infos[-1]
    assert last["terminated_reason"] == "success" and last["is_success"]
    assert last["excavated_volume"] > 0.1 * env.cfg.robot.bucket.volume
    assert 0.5 <= last["kbf"] <= 3.0
    assert any(i["in_soil"] for i in infos)
    assert max(i["cost"] for i in infos) < 1e-3
    assert rewards[-1] > 5.0  # the success bonus


def test_swept_volume_accumulates_like_the_whole_path(scoop):
    from excav_gym.swept_volume import swept_volume

    env, _, infos = scoop
    rec = env.episode_record()
    tips = np.stack([rec.tips[:, 0], np.full(len(rec.tips), env.arm.offset), rec.tips[:, 1]], 1)
    whole = swept_volume(tips, np.array([0.0, 1.0]), env.reference_terrain, 0.08, 5).volume
    # the record keeps in-plane tips; the swing drifts by ~1e-6 rad under velocity control
    assert infos[-1]["swept_volume"] == pytest.approx(whole, rel=1e-5)


def test_digging_lowers_terrain_and_heightfield_agrees(scoop):
    env, _, _ = scoop
    ref = env.reference_terrain.heights
    dug = env.soil.heights - ref
    assert dug.min() < -0.02  # a hole where the bucket went
    ij = np.argwhere(dug < -0.01)[:5]
    xs = env.reference_terrain.xs[ij[:, 0]]
    ys = env.reference_terrain.ys[ij[:, 1]]
    pts = np.concatenate([np.stack([xs, ys], 1), [[0.3, -0.2], [0.9, 0.3]]])
    numpy_h, bullet_h = env.terrain_check(pts)
    np.testing.assert_allclose(bullet_h, numpy_h, atol=1e-6)


def test_push_displaces_soil_and_costs_rule5():
    env = UR5DigEnv(terrain="flat:0.0", target=(0.5, 3.0))
    try:
        knots = joint_knots(env.arm, push_waypoints(0.70, 0.0), env.cfg.robot.vmax, env.cfg.dt)
        _, infos = track(env, knots)
        assert any(i["pushing"] for i in infos)
        assert sum(i["displaced_volume"] for i in infos) > 0.0
        assert max(i["cost_rule5"] for i in infos) > 0.0
        assert max(i["soil_force"] for i in infos) > 0.0
    finally:
        env.close()


def test_sparse_variant_rewards_only_success():
    env = gym.make("ExcavGym/UR5DigSparse-v0", terrain="flat:0.0", target=(0.5, 3.0)).unwrapped
    try:
        knots = joint_knots(env.arm, scoop_waypoints(0.70, 0.0), env.cfg.robot.vmax, env.cfg.dt)
        rewards, infos = track(env, knots)
        assert infos[-1]["is_success"]
        assert rewards[-1] == pytest.approx(10.0)
        assert all(r == 0.0 for r in rewards[:-1])
    finally:
        env.close()


def test_dense_variant_shapes_progress(scoop):
    _, rewards, infos = scoop
    assert sum(i["reward_progress"] for i in infos) == pytest.approx(2.0 * infos[-1]["kbf"])
    assert all(i["reward_time"] == pytest.approx(-0.01) for i in infos)


# ------------------------------------------------------------------ wrappers
def test_cost_penalty_wrapper():
    base, wrapped = UR5DigEnv(), CostPenalty(UR5DigEnv(), lam=2.0)
    try:
        base.reset(seed=6)
        _, info = wrapped.reset(seed=6)
        assert info["cost_penalty"] == 0.0
        rng = np.random.default_rng(6)
        for _ in range(40):
            a = rng.uniform(-1, 1, 4) + np.array([0.0, 0.5, 0.0, 0.0])
            _, r0, t0, tr0, i0 = base.step(a)
            _, r1, t1, tr1, i1 = wrapped.step(a)
            assert r1 == pytest.approx(r0 - 2.0 * i0["cost"])
            assert i1["cost_penalty"] == pytest.approx(2.0 * i0["cost"])
            if t0 or tr0:
                break
    finally:
        base.close()
        wrapped.close()
    with pytest.raises(ValueError, match="lam"):
        CostPenalty(UR5DigEnv(), lam=-1.0)


def test_safety_gymnasium_adapter():
    env = SafetyGymnasiumAdapter(gym.make(ENV_ID))
    try:
        obs, info = env.reset(seed=0)
        out = env.step(env.action_space.sample())
        assert len(out) == 6
        obs, reward, cost, terminated, truncated, info = out
        assert cost == info["cost"] and isinstance(cost, float)
        assert isinstance(terminated, bool) and isinstance(truncated, bool)
    finally:
        env.close()


# ------------------------------------------------------------------ rendering, plots
def test_rgb_array_frame():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    try:
        env.reset(seed=0)
        frame = env.render()
        assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
        assert frame.std() > 5.0
        small = gym.make(ENV_ID, render_mode="rgb_array", render_width=64, render_height=48)
        small.reset(seed=0)
        assert small.render().shape == (48, 64, 3)
        small.close()
    finally:
        env.close()


def test_plot_episode(scoop, tmp_path):
    env, _, infos = scoop
    rec = env.episode_record()
    assert len(rec.tips) == len(infos) + 1 and rec.outcome == "success"
    assert rec.after.min() < rec.before.min()
    path = plot_episode(rec, tmp_path / "episode.png")
    assert path.stat().st_size > 10_000


def _random_policy_reasons(entry_depth: float) -> list[str]:
    """Reasons step by step of the golden random-policy episode (random terrain, seed 2),
    whose tip grazes 0.8 mm into the soil at step 8 and comes out again."""
    env = gym.make("ExcavGym/UR5Dig-v0", terrain="random",
                   config={"task": {"entry_depth": entry_depth}})
    env.reset(seed=2)
    rng = np.random.default_rng(2)
    reasons = []
    for _ in range(40):
        *_, term, trunc, info = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        reasons.append(info["terminated_reason"])
        if term or trunc:
            break
    env.close()
    return reasons


def test_a_graze_shallower_than_entry_depth_does_not_end_the_dig() -> None:
    old = _random_policy_reasons(0.0)  # any touch begins the dig: out again -> judged
    assert len(old) == 8 and old[-1] == "left_terrain"
    new = _random_policy_reasons(0.005)  # the default: the dig begins 5 mm deep
    assert len(new) > 8 and new[7] == ""
