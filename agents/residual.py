"""Residual warm start: the policy adds a bounded correction to the planner expert.

:class:`ResidualExpert` wraps the digging environment. At every step the
:class:`~agents.expert.PlannerExpert` (planning on each reset) proposes ``a_e``; the
agent's action ``a`` in ``[-1, 1]^4`` becomes ``clip(a_e + scale * a, -1, 1)``. The
observation is the environment's with ``a_e`` appended (so the policy sees what it
corrects); ``info["expert_action"]`` holds ``a_e`` and ``info["residual"]`` the applied
correction. With ``a = 0`` the wrapper reproduces the expert, so learning starts at the
expert's success rate; a residual policy's decision latency includes the planner's.
"""

from __future__ import annotations

import math
import time

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from agents.expert import ExpertConfig, PlannerExpert


class ResidualExpert(gym.Wrapper):
    def __init__(self, env: gym.Env, scale: float = 0.3, expert: ExpertConfig | None = None):
        if not (isinstance(scale, int | float) and math.isfinite(scale) and 0 < scale <= 2):
            raise ValueError(f"residual scale={scale!r} is invalid: allowed (0, 2]")
        super().__init__(env)
        self.scale = float(scale)
        self.expert = PlannerExpert(env, expert)
        base = env.observation_space
        self.observation_space = spaces.Box(
            np.concatenate([base.low, -np.ones(4, dtype=np.float32)]),
            np.concatenate([base.high, np.ones(4, dtype=np.float32)]),
            dtype=np.float32,
        )
        self._a_e = np.zeros(4, dtype=np.float32)
        self.expert_time_s = 0.0  # wall time spent in the expert (planning included)

    def _augment(self, obs, new_episode: bool) -> np.ndarray:
        t0 = time.perf_counter()
        self._a_e = self.expert.act(obs, new_episode=new_episode)
        self.expert_time_s += time.perf_counter() - t0
        return np.concatenate([np.asarray(obs, dtype=np.float32), self._a_e])

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return self._augment(obs, True), info

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0)
        applied = np.clip(self._a_e + self.scale * a, -1.0, 1.0)
        obs, reward, terminated, truncated, info = self.env.step(applied)
        info = {**info, "expert_action": self._a_e.copy(), "residual": applied - self._a_e}
        done = terminated or truncated
        out = self._augment(obs, False) if not done else np.concatenate(
            [np.asarray(obs, dtype=np.float32), self._a_e])
        return out, reward, terminated, truncated, info
