"""Wrappers for constrained RL on the digging environment (no safety-gymnasium needed).

* :class:`CostPenalty` folds the rule cost into the reward: ``reward - lam * info["cost"]``
  (a Lagrangian-style penalty with a fixed multiplier); ``info["cost_penalty"]`` holds
  the subtracted amount.
* :class:`AdaptiveCostPenalty` is the same with a multiplier set from outside
  (``set_lambda``): the Lagrangian learner's (:mod:`agents.lagrangian`).
* :class:`SafetyGymnasiumAdapter` returns safety-gymnasium's 6-tuple from ``step``:
  ``obs, reward, cost, terminated, truncated, info`` with ``cost = info["cost"]``.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym


def _cost(info: dict[str, Any]) -> float:
    if "cost" not in info:
        raise KeyError(
            "the wrapped environment's info has no 'cost' key; wrap an excav-gym environment "
            "(ExcavGym/UR5Dig-v0 and its variants)"
        )
    return float(info["cost"])


class CostPenalty(gym.Wrapper):
    """Reward ``r - lam * info["cost"]``; ``lam >= 0`` (finite)."""

    def __init__(self, env: gym.Env, lam: float) -> None:
        if not (isinstance(lam, int | float) and math.isfinite(lam) and lam >= 0):
            raise ValueError(f"lam={lam!r} is invalid: a finite number >= 0 is required")
        super().__init__(env)
        self.lam = float(lam)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return obs, {**info, "cost_penalty": 0.0}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        penalty = self.lam * _cost(info)
        return (
            obs,
            float(reward) - penalty,
            terminated,
            truncated,
            {**info, "cost_penalty": penalty},
        )


class AdaptiveCostPenalty(CostPenalty):
    """:class:`CostPenalty` whose multiplier a learner adapts while training: reward
    ``r - lam * info["cost"]`` with ``lam`` set through :meth:`set_lambda` (SB3 VecEnvs:
    ``venv.env_method("set_lambda", lam)``; :class:`agents.lagrangian.LagrangeMultiplier`
    does so); ``info["cost_lambda"]`` holds the multiplier the step used."""

    def set_lambda(self, lam: float) -> float:
        if not (isinstance(lam, int | float) and math.isfinite(lam) and lam >= 0):
            raise ValueError(f"lam={lam!r} is invalid: a finite number >= 0 is required")
        self.lam = float(lam)
        return self.lam

    def get_lambda(self) -> float:
        return self.lam

    def reset(self, **kwargs):
        obs, info = super().reset(**kwargs)
        return obs, {**info, "cost_lambda": self.lam}

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        return obs, reward, terminated, truncated, {**info, "cost_lambda": self.lam}


class SafetyGymnasiumAdapter(gym.Wrapper):
    """``step`` returns ``(obs, reward, cost, terminated, truncated, info)``.

    ``reset`` is unchanged (``obs, info``), as in safety-gymnasium. Because the step
    signature differs from Gymnasium's, put this wrapper outermost.
    """

    def step(self, action):  # type: ignore[override]
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, float(reward), _cost(info), terminated, truncated, info
