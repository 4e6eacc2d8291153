"""Environment construction for training and evaluation (one place, picklable factories).

Training and evaluation environments differ only in the terrain kinds they draw: the
training set (``TrainConfig.train_terrains``) versus each evaluation kind on its own, so
that held-out kinds can be reported separately. Everything else is the registered
``ExcavGym/UR5Dig-v0`` with its defaults.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym

import excav_gym  # noqa: F401  (registers the ids)
from excav_gym.envs.config import TERRAIN_KINDS

ENV_ID = "ExcavGym/UR5Dig-v0"


def terrain_kwargs(kinds) -> dict:
    """``gymnasium.make`` keyword arguments drawing only the terrain ``kinds``."""
    kinds = tuple(kinds)
    bad = [k for k in kinds if k not in TERRAIN_KINDS]
    if bad or not kinds:
        raise ValueError(
            f"terrain kinds {list(kinds)!r} are invalid; allowed: a non-empty subset of "
            f"{', '.join(TERRAIN_KINDS)}"
        )
    if len(kinds) == 1:
        return {"terrain": kinds[0]}
    weights = [1.0 if k in kinds else 0.0 for k in TERRAIN_KINDS]
    return {"config": {"task": {"terrain_weights": weights}}}


@dataclass(frozen=True)
class EnvFactory:
    """A picklable ``() -> env`` for the terrain ``kinds``: the reward optionally minus
    ``cost_penalty`` x the rule cost (:class:`~excav_gym.wrappers.CostPenalty`, what a
    learner is trained on), optionally residual-wrapped."""

    kinds: tuple[str, ...]
    residual_scale: float | None = None
    expert: dict | None = None
    cost_penalty: float = 0.0

    def __call__(self) -> gym.Env:
        env = gym.make(ENV_ID, **terrain_kwargs(self.kinds))
        if self.cost_penalty > 0:
            from excav_gym.wrappers import CostPenalty

            env = CostPenalty(env, self.cost_penalty)
        if self.residual_scale is not None:
            from agents.expert import ExpertConfig
            from agents.residual import ResidualExpert

            env = ResidualExpert(env, self.residual_scale, ExpertConfig(**(self.expert or {})))
        return env


def make_env(kinds, residual_scale: float | None = None, expert: dict | None = None) -> gym.Env:
    return EnvFactory(tuple(kinds), residual_scale, expert)()
