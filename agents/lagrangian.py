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

Where the cost of a dual step comes from (``TrainConfig.lagrange_cost_source``,
:data:`COST_SOURCES`):
``training``, the finished training episodes themselves (exploration noise included:
TD3's white noise alone costs 1.7-2.5 per episode on flat/slope, so that multiplier
measures the noise more than the policy, ``benchmarks/noise_cost.py``); ``deterministic``,
a :class:`CostProbe`: each time ``update_episodes`` training episodes have finished,
``probe_episodes`` noise-free episodes of the current policy on the training terrains
(fresh task seeds each time), whose env steps are counted apart (``probe_steps`` in the
history, ``lagrangian/probe_steps`` in the log), never as training steps.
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
COST_SOURCES = ("training", "deterministic")
"""``TrainConfig.lagrange_cost_source``: the episodes a dual step reads its cost from."""


class CostProbe:
    """Noise-free episodes of the current policy: ``probe(model) -> (mean episode cost,
    env steps)``. ``make_env()`` builds the probe's env once (training terrains, no
    penalty); task seeds run ``seed, seed + 1, ...`` across calls (never the same task
    twice)."""

    def __init__(self, make_env, episodes: int, seed: int):
        if episodes < 1:
            raise ValueError(f"probe episodes={episodes!r} is invalid: at least 1")
        self.make_env, self.episodes, self.next_seed = make_env, int(episodes), int(seed)
        self.env = None

    def __call__(self, model) -> tuple[float, int]:
        from agents.rollout import rollout

        if self.env is None:
            self.env = self.make_env()
        costs, steps = [], 0
        for _ in range(self.episodes):
            ep = rollout(self.env, lambda o, _: model.predict(o, deterministic=True)[0],
                         seed=self.next_seed, keep_infos=True)
            self.next_seed += 1
            costs.append(ep.info_sum("cost"))
            steps += ep.steps
        return float(np.mean(costs)), steps


def dual_step(lam: float, mean_cost: float, budget: float, lr: float,
              lam_max: float = math.inf) -> float:
    """One projected dual-ascent step of the multiplier."""
    return float(min(max(lam + lr * (mean_cost - budget), 0.0), lam_max))


class LagrangeMultiplier(BaseCallback):
    """Adapt the envs' cost multiplier (see the module docstring)."""

    def __init__(self, lam0: float, budget: float, lr: float, update_episodes: int = 4,
                 lam_max: float = 100.0, path: Path | None = None,
                 probe: CostProbe | None = None):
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
        self.probe = probe
        self.probe_steps = int(self.history[-1].get("probe_steps", 0)) if self.history else 0
        if probe is not None:  # a resumed run goes on with new probe tasks
            probe.next_seed += probe.episodes * sum("probe_steps" in h for h in self.history)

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
            training_cost = float(np.mean(self.finished))
            self.finished = []
            if self.probe is None:
                self.update(training_cost)
            else:
                cost, steps = self.probe(self.model)
                self.probe_steps += steps
                self.logger.record("lagrangian/training_episode_cost", training_cost)
                self.update(cost, training_cost=training_cost)
        return True

    def update(self, mean_cost: float, training_cost: float | None = None) -> float:
        """One dual step on ``mean_cost``; sets the envs' multiplier and logs it
        (``training_cost``: the training episodes' mean, kept beside a probe's cost)."""
        self.lam = dual_step(self.lam, mean_cost, self.budget, self.lr, self.lam_max)
        self.training_env.env_method("set_lambda", self.lam)
        self.logger.record("lagrangian/lambda", self.lam)
        self.logger.record("lagrangian/episode_cost", mean_cost)
        self.logger.record("lagrangian/budget", self.budget)
        entry = {"steps": int(self.num_timesteps), "episode_cost": mean_cost, "lambda": self.lam}
        if self.probe is not None:
            self.logger.record("lagrangian/probe_steps", self.probe_steps)
            entry.update(training_episode_cost=training_cost, probe_steps=self.probe_steps)
        self.history.append(entry)
        if self.path is not None:
            write_json_atomic(self.path, self.history)
        return self.lam


__all__ = ["CONSTRAINTS", "COST_SOURCES", "CostProbe", "LagrangeMultiplier", "dual_step"]
