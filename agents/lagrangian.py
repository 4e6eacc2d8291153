"""Constrained RL: a Lagrange multiplier adapted so that the episode rule cost stays under a
budget (PPO-Lagrangian / SAC-Lagrangian style dual ascent).

The training envs are wrapped in :class:`~excav_gym.wrappers.AdaptiveCostPenalty` (reward
``r - lambda * cost``). :class:`LagrangeMultiplier` (an SB3 callback) sums ``info["cost"]``
per episode in every env and, each time ``update_episodes`` episodes have finished,
takes one dual step::

    lambda <- clip(lambda + lr * (mean episode cost - budget), 0, lambda_max)

and sets it in every env (``env_method("set_lambda", lambda)``: works with Dummy and
Subproc VecEnvs). It logs ``lagrangian/lambda``, ``lagrangian/episode_cost`` and
``lagrangian/budget`` (SB3 logger: CSV, TensorBoard) and, with ``path``, appends every
update to a JSON history (a resumed run starts from its last multiplier).

Off-policy learners (SAC, TD3) keep transitions in their replay buffer with the
penalised reward of the multiplier at collection time (the penalty is not re-weighted
on replay: no separate cost critic); on-policy PPO sees the current multiplier.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from excav_gym.fileio import write_json_atomic

CONSTRAINTS = ("penalty", "lagrangian")
"""``TrainConfig.constraint``: a fixed multiplier (``cost_penalty``) or the adapted one."""


def dual_step(lam: float, mean_cost: float, budget: float, lr: float,
              lam_max: float = math.inf) -> float:
    """One projected dual-ascent step of the multiplier."""
    return float(min(max(lam + lr * (mean_cost - budget), 0.0), lam_max))


class LagrangeMultiplier(BaseCallback):
    """Adapt the envs' cost multiplier (see the module docstring)."""

    def __init__(self, lam0: float, budget: float, lr: float, update_episodes: int = 4,
                 lam_max: float = 100.0, path: Path | None = None):
        super().__init__()
        if not (math.isfinite(lam0) and lam0 >= 0 and math.isfinite(budget) and budget >= 0
                and math.isfinite(lr) and lr > 0 and update_episodes >= 1 and lam_max >= lam0):
            raise ValueError(f"invalid Lagrangian settings: lam0={lam0!r}, budget={budget!r}, "
                             f"lr={lr!r}, update_episodes={update_episodes!r}, "
                             f"lam_max={lam_max!r}")
        self.lam, self.budget, self.lr = float(lam0), float(budget), float(lr)
        self.update_episodes, self.lam_max = int(update_episodes), float(lam_max)
        self.path = Path(path) if path is not None else None
        self.history: list[dict] = []
        if self.path is not None and self.path.is_file():
            try:
                self.history = list(json.loads(self.path.read_text()))
                self.lam = float(self.history[-1]["lambda"]) if self.history else self.lam
            except (OSError, ValueError, KeyError, TypeError):
                self.history = []
        self.running: list[float] = []
        self.finished: list[float] = []

    def _on_training_start(self) -> None:
        self.running = [0.0] * self.training_env.num_envs
        self.training_env.env_method("set_lambda", self.lam)

    def _on_step(self) -> bool:
        infos, dones = self.locals.get("infos", ()), self.locals.get("dones", ())
        for i, (info, done) in enumerate(zip(infos, dones, strict=False)):
            self.running[i] += float(info.get("cost", 0.0))
            if done:
                self.finished.append(self.running[i])
                self.running[i] = 0.0
        if len(self.finished) >= self.update_episodes:
            self.update(float(np.mean(self.finished)))
            self.finished = []
        return True

    def update(self, mean_cost: float) -> float:
        """One dual step on ``mean_cost``; sets the envs' multiplier and logs it."""
        self.lam = dual_step(self.lam, mean_cost, self.budget, self.lr, self.lam_max)
        self.training_env.env_method("set_lambda", self.lam)
        self.logger.record("lagrangian/lambda", self.lam)
        self.logger.record("lagrangian/episode_cost", mean_cost)
        self.logger.record("lagrangian/budget", self.budget)
        self.history.append({"steps": int(self.num_timesteps), "episode_cost": mean_cost,
                             "lambda": self.lam})
        if self.path is not None:
            write_json_atomic(self.path, self.history)
        return self.lam


__all__ = ["CONSTRAINTS", "LagrangeMultiplier", "dual_step"]
