"""The environment's public interface: what agents may use, and that it answers them.

dm_control style: the planner expert and the evaluation run on a view of the env that
exposes only :data:`PUBLIC` (plus the Gymnasium API), so reaching into an internal
(``sim``, ``poser``, ``obs_builder``, ``cfg``) fails here; and the interface's answers
agree with each other and with the observation they decode.
"""

from __future__ import annotations

import numpy as np
import pytest

from excav_gym.config import RobotConfig, RuleConfig
from excav_gym.envs import UR5DigEnv
from excav_gym.envs.observation import Observation
from excav_gym.planar_arm import PlanarArm
from excav_gym.terrain import Heightmap

PUBLIC = (
    "arm", "robot", "rules", "dt", "reference_terrain", "clearance_names", "clearance_radii",
    "joint_positions", "pose_at", "decode_observation", "episode_record", "terrain_check",
)
"""UR5DigEnv's public interface for agents."""

GYM = ("reset", "step", "close", "observation_space", "action_space", "np_random", "spec")


class PublicView:
    """An env seen only through its public interface and the Gymnasium API."""

    def __init__(self, env: UR5DigEnv) -> None:
        self._env = env

    def __getattr__(self, name: str):
        if name in PUBLIC or name in GYM:
            return getattr(self._env, name)
        raise AttributeError(f"{name!r} is not part of UR5DigEnv's public interface")

    @property
    def unwrapped(self) -> PublicView:
        return self


@pytest.fixture(scope="module")
def env():
    e = UR5DigEnv(terrain="flat")
    yield e
    e.close()


def test_view_hides_internals(env):
    view = PublicView(env)
    for name in ("sim", "poser", "obs_builder", "cfg", "soil", "task"):
        with pytest.raises(AttributeError, match="public interface"):
            getattr(view, name)


def test_interface_answers_what_the_expert_needs(env):
    obs, info = env.reset(seed=0)
    assert isinstance(env.arm, PlanarArm) and isinstance(env.robot, RobotConfig)
    assert isinstance(env.rules, RuleConfig) and env.dt == pytest.approx(0.1)
    assert isinstance(env.reference_terrain, Heightmap)
    q = env.joint_positions()
    assert q.shape == (4,) and q.dtype == np.float64 and np.all(np.isfinite(q))
    q[0] += 1.0  # a copy: the env's state does not change
    assert env.joint_positions()[0] != q[0]
    q = env.joint_positions()
    pose = env.pose_at(q)
    names, radii = env.clearance_names, env.clearance_radii
    assert len(names) == len(radii) == len(pose.points_world) >= 4 and min(radii) > 0
    np.testing.assert_allclose(pose.tip, env.arm.tip_rz(q), atol=1e-12)
    x, y, z = pose.tip_world
    ground = float(env.reference_terrain.height(x, y))
    assert 0.0 < z - ground < 0.1  # the start holds the tip a few cm above the soil
    # the decoded observation agrees with the interface (float32 rounding)
    o = env.decode_observation(obs)
    assert isinstance(o, Observation)
    np.testing.assert_allclose(o.q, q, atol=1e-5)
    np.testing.assert_allclose(o.tip, pose.tip, atol=1e-6)
    assert o.depth == pytest.approx(ground - z, abs=1e-6)
    assert o.target == pytest.approx((info["target_lo"], info["target_hi"]), rel=1e-6)
    assert (o.time_left, o.kbf, o.held, o.in_soil) == (1.0, 0.0, 0.0, False)
    obs, *_ , info = env.step(np.zeros(4, np.float32))
    o = env.decode_observation(obs[None])  # (1, n) too
    assert o.time_left == pytest.approx(1 - 1 / 150, abs=1e-6)
    assert o.kbf == pytest.approx(info["kbf"], abs=1e-6)
    np.testing.assert_allclose(o.q, env.joint_positions(), atol=1e-5)


def test_expert_and_evaluation_use_only_the_interface(env):
    from agents.evaluate import run_episode as evaluate_episode
    from agents.expert import PlannerExpert, run_episode

    view = PublicView(env)
    out = run_episode(view, PlannerExpert(view), seed=0)
    assert out["final_info"]["is_success"], out["final_info"]["terminated_reason"]
    ep = evaluate_episode(PlannerExpert(view), view, seed=0, record=True)
    assert ep["success"] and ep["steps"] == len(out["actions"]) and ep["joint_path_rad"] > 0
    assert ep["record"].outcome == "success"
