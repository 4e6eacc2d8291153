"""The trench job's configuration (issue 14): :class:`TrenchTrainConfig` (frozen), its
YAML round trip and the ``UR5Trench-v0`` env a configuration describes.

``configs/trench.yaml`` writes the defaults out; :mod:`agents.trench_train` runs a job.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agents.config import BCConfig
from excav_gym.config_loader import load_yaml, to_dict
from excav_gym.envs.trench_cycle import TRENCH_KINDS, TrenchConfig
from excav_gym.validate import int_min, one_of

ENV_ID = "ExcavGym/UR5Trench-v0"
TRENCH_ALGOS = ("sac", "td3", "ppo")
TRENCH_WARM_STARTS = ("none", "bc", "bc+demos")
TERRAINS = ("train", *TRENCH_KINDS)
DEPLOY = ("best", "final")
DEMO_TEACHERS = ("procedure", "rollout")
"""Who demonstrates: :func:`agents.trench_demos.collect_demos` (the paper's procedure) or
:func:`agents.trench_rollout.collect_rollout_demos` (its rollout improvement at the first
dig); :data:`agents.trench_train.TEACHERS` maps the names to them."""

ALGO_DEFAULTS: dict[str, dict[str, Any]] = {
    # one gradient step per cycle costs ~10 ms against ~0.5-3 s of simulation per cycle
    "sac": {"buffer_size": 50_000, "batch_size": 128, "gradient_steps": 2},
    "td3": {"buffer_size": 50_000, "batch_size": 128, "gradient_steps": 2},
    # episodes are 1-12 cycles: short rollouts, so a few thousand cycles give updates
    "ppo": {"n_steps": 128, "batch_size": 64, "n_epochs": 10},
}
"""The trench job's overrides of :data:`agents.algos.DEFAULTS` (``algo_kwargs`` wins)."""


def _bc_defaults() -> BCConfig:
    # anchor: a trust region to the cloned actor on replay states; without it (0) SAC drifted
    # off the clone within 300 cycles (training-episode success 60-90 % -> 20-50 %)
    return BCConfig(epochs=300, batch_size=64, critic_steps=300, reg_alpha=0.0,
                    freeze_steps=100, actor_lr_scale=0.3, anchor=10.0)


TRAIN_W_COST = 0.5
"""The trench job's ``TrenchConfig.w_cost`` (reward per unit of a cycle's rule cost): a
cycle of cost 2 (a bad dig) is as bad as an infeasible request; the env's default is 0."""


def _env_defaults() -> TrenchConfig:
    return TrenchConfig(objective="length", w_cost=TRAIN_W_COST)


@dataclass(frozen=True)
class TrenchTrainConfig:
    """One trench-scheduler run (``timesteps``, ``checkpoint_every``, ``eval_every``:
    dig cycles). ``terrain``: what training draws (``train``: flat, slope, bumps; or one
    kind); ``runway``: the procedure's (demonstrations); ``demos_file``: a ``demos.npz``
    of an earlier trench run instead of collecting (``--demos``); ``demo_teacher``: who
    demonstrates (:data:`DEMO_TEACHERS`: ``procedure``, the paper's procedure; ``rollout``,
    the best of the procedure's episodes started with each first request of ``rollout_kbf``
    x the procedure's entry + ``rollout_entry_offsets`` m, :mod:`agents.trench_rollout`, in
    ``demo_workers`` processes); ``timesteps`` 0: the clone only (``model.zip`` = the warm
    start); ``algo_kwargs``: SB3 constructor overrides; ``env``: the UR5Trench-v0
    configuration."""

    algo: str = "sac"
    warmstart: str = "bc+demos"
    timesteps: int = 800
    seed: int = 0
    terrain: str = "train"
    checkpoint_every: int = 250
    demo_episodes: int = 20
    demo_seed: int = 5000
    demos_file: str | None = None
    demo_teacher: str = "procedure"
    rollout_kbf: tuple[float, ...] = (3.0, 3.5)
    rollout_entry_offsets: tuple[float, ...] = (0.0, 0.01)
    demo_workers: int = 2
    runway: float = 0.2
    eval_every: int = 200
    curve_episodes: int = 12
    curve_seed: int = 7000
    deploy: str = "best"
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    bc: BCConfig = field(default_factory=_bc_defaults)
    env: TrenchConfig = field(default_factory=_env_defaults)

    def __post_init__(self) -> None:
        from agents.algos import check_kwargs

        one_of("algo", self.algo, TRENCH_ALGOS)
        one_of("warmstart", self.warmstart, TRENCH_WARM_STARTS)
        if self.warmstart == "bc+demos" and self.algo == "ppo":
            raise ValueError("warmstart='bc+demos' needs an off-policy algorithm (sac, td3), "
                             "not 'ppo': use 'bc'")
        if self.warmstart == "none":
            int_min("timesteps", self.timesteps, 1, "a positive number of dig cycles")
        else:
            int_min("timesteps", self.timesteps, 0, "dig cycles of RL (0: the clone only)")
        one_of("demo_teacher", self.demo_teacher, DEMO_TEACHERS)
        int_min("demo_workers", self.demo_workers, 1)
        for name in ("rollout_kbf", "rollout_entry_offsets"):
            vals = getattr(self, name)
            if not vals or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals):
                raise ValueError(f"{name} {vals!r} is invalid: a non-empty list of finite numbers")
        lo, hi = self.env.kbf_range if isinstance(self.env, TrenchConfig) else (0.0, math.inf)
        bad = [k for k in self.rollout_kbf if not lo <= k <= hi]
        if bad:
            raise ValueError(f"rollout_kbf {bad[0]} is outside the env's K_bf range [{lo}, {hi}]")
        int_min("seed", self.seed, 0)
        one_of("terrain", self.terrain, TERRAINS)
        int_min("checkpoint_every", self.checkpoint_every, 1)
        int_min("demo_episodes", self.demo_episodes, 1)
        int_min("demo_seed", self.demo_seed, 0)
        if self.demos_file is not None and self.needs_demos and not Path(self.demos_file).is_file():
            raise ValueError(f"demonstration file {self.demos_file} does not exist")
        int_min("eval_every", self.eval_every, 0)
        int_min("curve_episodes", self.curve_episodes, 1)
        int_min("curve_seed", self.curve_seed, 0)
        one_of("deploy", self.deploy, DEPLOY)
        if not isinstance(self.algo_kwargs, dict):
            raise ValueError("algo_kwargs must be a mapping of SB3 constructor arguments")
        check_kwargs(self.algo, self.algo_kwargs)
        for name, cls in (("bc", BCConfig), ("env", TrenchConfig)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} must be a {cls.__name__}")

    @property
    def needs_demos(self) -> bool:
        return self.warmstart != "none"


def load_config(path: str | Path | None) -> TrenchTrainConfig:
    """``path`` (YAML) over the defaults; ``ValueError`` naming a bad file or key."""
    return load_yaml(TrenchTrainConfig, path)


def dump(cfg: TrenchTrainConfig) -> str:
    import yaml

    class _Dumper(yaml.SafeDumper):
        pass

    _Dumper.add_representer(
        list, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True))
    return yaml.dump(to_dict(cfg), Dumper=_Dumper, sort_keys=False, width=100)



def make_env(cfg: TrenchTrainConfig, terrain: str | None = None):
    import gymnasium as gym

    import excav_gym  # noqa: F401

    return gym.make(ENV_ID, terrain=terrain or cfg.terrain, config=cfg.env)



__all__ = ["ALGO_DEFAULTS", "DEPLOY", "ENV_ID", "TERRAINS", "TRAIN_W_COST", "TRENCH_ALGOS",
           "TRENCH_WARM_STARTS", "TrenchTrainConfig", "dump", "load_config", "make_env"]
