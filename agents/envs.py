"""Environment construction for training and evaluation (one place, picklable factories).

Training and evaluation environments differ only in the terrain kinds they draw: the
training set (``TrainConfig.train_terrains``) versus each evaluation kind on its own, so
that held-out kinds can be reported separately. Everything else is the registered
``ExcavGym/UR5Dig-v0`` with the run's :class:`~excav_gym.envs.config.EnvConfig`
(``TrainConfig.env``; ``None``: the registered defaults, the same environment).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import gymnasium as gym

import excav_gym  # noqa: F401  (registers the ids)
from agents.config import ExpertConfig
from excav_gym.envs.config import TERRAIN_KINDS, EnvConfig
from excav_gym.terrain_shapes import FAMILIES, WIDE

ENV_ID = "ExcavGym/UR5Dig-v0"


def is_held_out(kind: str, train_kinds) -> bool:
    """Whether evaluation kind ``kind`` is outside what ``train_kinds`` draws (a kind of the
    ``wide`` family counts as trained on when training drew ``wide``)."""
    train = tuple(train_kinds)
    return kind not in train and not ("wide" in train and kind in WIDE)


def terrain_kwargs(kinds, env: EnvConfig | None = None) -> dict:
    """``gymnasium.make`` keyword arguments drawing only the terrain ``kinds``, in the
    environment ``env`` (its ``horizon`` the episode length) or the registered one."""
    kinds = tuple(kinds)
    bad = [k for k in kinds if k not in TERRAIN_KINDS]
    if len(kinds) == 1 and kinds[0] in FAMILIES:  # a family or held-out shape, on its own
        bad = []
    if bad or not kinds:
        raise ValueError(
            f"terrain kinds {list(kinds)!r} are invalid; allowed: a non-empty subset of "
            f"{', '.join(TERRAIN_KINDS)}, or one of {', '.join(FAMILIES)} on its own"
        )
    weights = tuple(1.0 if k in kinds else 0.0 for k in TERRAIN_KINDS)
    if env is None:
        if len(kinds) == 1:
            return {"terrain": kinds[0]}
        return {"config": {"task": {"terrain_weights": list(weights)}}}
    out: dict = {"max_episode_steps": env.horizon}
    if len(kinds) == 1:
        return {**out, "terrain": kinds[0], "config": env}
    task = dataclasses.replace(env.task, terrain_weights=weights)
    return {**out, "config": dataclasses.replace(env, task=task)}


@dataclass(frozen=True)
class EnvFactory:
    """A picklable ``() -> env`` for the terrain ``kinds``: the reward optionally minus
    ``cost_penalty`` x the rule cost (:class:`~excav_gym.wrappers.CostPenalty`, what a
    learner is trained on), optionally residual-wrapped."""

    kinds: tuple[str, ...]
    residual_scale: float | None = None
    expert: ExpertConfig | None = None
    cost_penalty: float = 0.0
    env: EnvConfig | None = None
    adaptive: bool = False  # the multiplier is set from outside (agents.lagrangian)

    def __call__(self) -> gym.Env:
        env = gym.make(ENV_ID, **terrain_kwargs(self.kinds, self.env))
        if self.adaptive:
            from excav_gym.wrappers import AdaptiveCostPenalty

            env = AdaptiveCostPenalty(env, self.cost_penalty)
        elif self.cost_penalty > 0:
            from excav_gym.wrappers import CostPenalty

            env = CostPenalty(env, self.cost_penalty)
        if self.residual_scale is not None:
            from agents.residual import ResidualExpert

            env = ResidualExpert(env, self.residual_scale, self.expert or ExpertConfig())
        return env


def make_env(kinds, residual_scale: float | None = None, expert: ExpertConfig | None = None,
             env: EnvConfig | None = None) -> gym.Env:
    """The environment of :class:`EnvFactory` (no cost penalty), built now."""
    return EnvFactory(tuple(kinds), residual_scale, expert, env=env)()
