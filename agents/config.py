"""Typed, frozen training configuration, loadable from YAML (unknown keys are errors).

:class:`TrainConfig` holds everything a run needs; :func:`load` reads a YAML file over
the defaults (a key that does not exist raises ``ValueError`` naming it, dotted for
nested sections: ``bc.epochz``); :func:`to_dict` gives the resolved form a run folder
stores. No ``eval`` of strings anywhere: values are plain YAML scalars and lists.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from excav_gym.envs.config import TERRAIN_KINDS


@dataclass(frozen=True)
class DemoConfig:
    """Expert demonstrations: ``episodes`` successful episodes on resets seeded from
    ``seed`` (on the training terrains), collected by ``workers`` processes, the executed
    actions with Gaussian ``noise`` (std, labels stay the expert's: DART); or read from
    ``file`` (a ``.npz`` from :func:`agents.demos.save`) instead."""

    episodes: int = 400
    workers: int = 2
    seed: int = 1000
    noise: float = 0.03
    file: str | None = None

    def __post_init__(self) -> None:
        _int_min("demos.episodes", self.episodes, 1)
        if not (isinstance(self.noise, int | float) and not isinstance(self.noise, bool)
                and 0.0 <= self.noise <= 1.0):
            raise ValueError(f"demos.noise={self.noise!r} is invalid: allowed [0, 1]")
        _int_min("demos.workers", self.workers, 1)
        _int_min("demos.seed", self.seed, 0)


@dataclass(frozen=True)
class BCConfig:
    """Behaviour cloning and the warm start around it.

    ``epochs``/``batch_size``/``lr``: the cloning fit; ``ppo_log_std``: PPO's frozen
    log-std while cloning; ``sac_log_std``: the log-std SAC's actor is pulled to (null:
    leave it); ``critic_steps``: critic-only updates on the demo-filled replay buffer;
    ``dagger_rounds``/``dagger_episodes``/``dagger_beta``: DAgger rounds after cloning
    (episodes per round, probability an episode is driven by the expert);
    ``reg_alpha``: while RL trains, the actor's gradient is TD3+BC's with this alpha
    (behaviour cloning on the demonstrations weighed against the normalised Q term;
    0: off), the Q term normalised by ``reg_norm`` (``"q"``: TD3+BC's ``mean |Q|``;
    ``"dq_da"``: the mean norm of the critic's action gradient, which bounds how far the
    Q term can pull the actor from the demonstrations, ~``alpha`` in scaled action units,
    whatever the critic's slope); ``freeze_steps``/``actor_lr_scale``: the actor's optimizer step is skipped
    for the first ``freeze_steps`` RL steps and then taken at ``actor_lr_scale`` x the
    learning rate (SAC/TD3 warm starts; see :class:`agents.callbacks.ActorGuard`);
    ``anchor``: weight of ``MSE(pi(s), pi_0(s))`` on *replay* states (``pi_0``: the actor
    the session starts from, frozen), a trust region that also holds the actor off the
    demonstrated states (0: off).
    """

    epochs: int = 200
    batch_size: int = 256
    lr: float = 1e-3
    ppo_log_std: float = -1.0
    sac_log_std: float | None = -1.5
    critic_steps: int = 2000
    dagger_rounds: int = 0
    dagger_episodes: int = 8
    dagger_beta: float = 0.3
    reg_alpha: float = 0.05
    reg_norm: str = "q"
    freeze_steps: int = 2000
    actor_lr_scale: float = 0.1
    anchor: float = 10.0

    def __post_init__(self) -> None:
        from agents.callbacks import REG_NORMS

        if self.reg_norm not in REG_NORMS:
            raise ValueError(f"bc.reg_norm={self.reg_norm!r} is invalid; allowed: "
                             f"{', '.join(REG_NORMS)}")
        _int_min("bc.epochs", self.epochs, 0)
        _int_min("bc.batch_size", self.batch_size, 1)
        _pos("bc.lr", self.lr)
        _finite("bc.ppo_log_std", self.ppo_log_std)
        if self.sac_log_std is not None:
            _finite("bc.sac_log_std", self.sac_log_std)
        _int_min("bc.critic_steps", self.critic_steps, 0)
        _int_min("bc.dagger_rounds", self.dagger_rounds, 0)
        _int_min("bc.dagger_episodes", self.dagger_episodes, 1)
        if not 0.0 <= self.dagger_beta <= 1.0:
            raise ValueError(f"bc.dagger_beta={self.dagger_beta!r} is invalid: allowed [0, 1]")
        if not (isinstance(self.reg_alpha, int | float) and self.reg_alpha >= 0):
            raise ValueError(f"bc.reg_alpha={self.reg_alpha!r} is invalid: a number >= 0")
        _int_min("bc.freeze_steps", self.freeze_steps, 0)
        _pos("bc.actor_lr_scale", self.actor_lr_scale)
        if not (isinstance(self.anchor, int | float) and math.isfinite(self.anchor)
                and self.anchor >= 0):
            raise ValueError(f"bc.anchor={self.anchor!r} is invalid: a finite number >= 0")


@dataclass(frozen=True)
class EvalConfig:
    """Evaluation: ``episodes`` seeded tasks (from ``seed``) per terrain kind in
    ``terrains`` (kinds outside ``TrainConfig.train_terrains`` are reported as held
    out), the policy and the planner expert on the same tasks; ``every`` env steps a
    learning-curve point on ``curve_episodes`` tasks of the training terrains (0: off);
    ``plot_paths`` tasks drawn as policy-vs-planner bucket paths."""

    episodes: int = 8
    seed: int = 100_000
    terrains: tuple[str, ...] = ("flat", "slope", "random")
    every: int = 2000
    curve_episodes: int = 10
    plot_paths: int = 3

    def __post_init__(self) -> None:
        _int_min("eval.episodes", self.episodes, 1)
        _int_min("eval.seed", self.seed, 0)
        _kinds("eval.terrains", self.terrains)
        _int_min("eval.every", self.every, 0)
        _int_min("eval.curve_episodes", self.curve_episodes, 1)
        _int_min("eval.plot_paths", self.plot_paths, 0)


@dataclass(frozen=True)
class TrainConfig:
    """One training run.

    ``algo``: sac, td3 or ppo; ``warmstart``: a mode of :data:`agents.warmstart.WARM_STARTS`;
    ``timesteps``: env steps of RL training (> 0); ``n_envs``: parallel envs
    (subprocesses when > 1); ``seed``: the run's seed (model, envs); ``train_terrains``:
    terrain kinds the agent trains on; ``checkpoint_every``: env steps between
    checkpoints; ``residual_scale``: the residual mode's correction bound;
    ``td3_noise``: TD3's Gaussian exploration noise (std in scaled action units);
    ``cost_penalty``: the training reward is the env reward minus this times the step's
    rule cost (the rules as a Lagrangian penalty with a fixed multiplier; 0: off);
    ``algo_kwargs``: SB3 constructor overrides; ``expert``: :class:`ExpertConfig` fields.
    """

    algo: str = "td3"
    warmstart: str = "bc+demos"
    timesteps: int = 10_000
    n_envs: int = 1
    seed: int = 0
    train_terrains: tuple[str, ...] = ("flat", "slope")
    checkpoint_every: int = 2000
    residual_scale: float = 0.3
    td3_noise: float = 0.02
    cost_penalty: float = 5.0
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    expert: dict[str, Any] = field(default_factory=dict)
    demos: DemoConfig = field(default_factory=DemoConfig)
    bc: BCConfig = field(default_factory=BCConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)

    def __post_init__(self) -> None:
        from agents.algos import ALGOS, check_kwargs
        from agents.expert import ExpertConfig
        from agents.warmstart import get

        if self.algo not in ALGOS:
            raise ValueError(f"unknown algorithm {self.algo!r}; allowed: {', '.join(ALGOS)}")
        get(self.warmstart, self.algo)
        _int_min("timesteps", self.timesteps, 1, "a positive number of env steps")
        _int_min("n_envs", self.n_envs, 1)
        _int_min("seed", self.seed, 0)
        _kinds("train_terrains", self.train_terrains)
        _int_min("checkpoint_every", self.checkpoint_every, 1)
        if not (isinstance(self.residual_scale, int | float) and 0 < self.residual_scale <= 2):
            raise ValueError(f"residual_scale={self.residual_scale!r} is invalid: allowed (0, 2]")
        if not (isinstance(self.td3_noise, int | float) and 0 <= self.td3_noise <= 1):
            raise ValueError(f"td3_noise={self.td3_noise!r} is invalid: allowed [0, 1]")
        if not (isinstance(self.cost_penalty, int | float) and not isinstance(self.cost_penalty, bool)
                and math.isfinite(self.cost_penalty) and self.cost_penalty >= 0):
            raise ValueError(f"cost_penalty={self.cost_penalty!r} is invalid: a finite number "
                             ">= 0 is required")
        if not isinstance(self.algo_kwargs, dict):
            raise ValueError("algo_kwargs must be a mapping of SB3 constructor arguments")
        check_kwargs(self.algo, self.algo_kwargs)
        names = {f.name for f in dataclasses.fields(ExpertConfig)}
        for key in self.expert:
            if key not in names:
                raise ValueError(f"unknown key 'expert.{key}'; allowed: {', '.join(sorted(names))}")
        ExpertConfig(**_tuples(self.expert))

    @property
    def held_out(self) -> tuple[str, ...]:
        return tuple(k for k in self.eval.terrains if k not in self.train_terrains)

    def expert_config(self):
        from agents.expert import ExpertConfig

        return ExpertConfig(**_tuples(self.expert))


# --------------------------------------------------------------------- checks
def _int_min(name: str, v: Any, lo: int, what: str | None = None) -> None:
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise ValueError(f"{name}={v!r} is invalid: {what or f'an integer >= {lo}'} is required")


def _pos(name: str, v: Any) -> None:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name}={v!r} is invalid: a finite number > 0 is required")


def _finite(name: str, v: Any) -> None:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(f"{name}={v!r} is invalid: a finite number is required")


def _kinds(name: str, kinds: Any) -> None:
    ok = isinstance(kinds, tuple | list) and len(kinds) > 0 and all(
        k in TERRAIN_KINDS for k in kinds)
    if not ok or len(set(kinds)) != len(kinds):
        raise ValueError(
            f"{name}={kinds!r} is invalid: distinct terrain kinds from {', '.join(TERRAIN_KINDS)}"
        )


def _tuples(d: dict) -> dict:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}


# --------------------------------------------------------------------- YAML
def from_mapping(cls, data: Any, prefix: str = ""):
    """Build the dataclass ``cls`` from a mapping; unknown keys raise ``ValueError``
    naming the dotted key."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ValueError(f"{prefix.rstrip('.') or 'config'} must be a mapping, not {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in data.items():
        if key not in fields:
            raise ValueError(
                f"unknown key {prefix + str(key)!r}; allowed: {', '.join(sorted(fields))}"
            )
        hint = hints[key]
        if dataclasses.is_dataclass(hint):
            kwargs[key] = from_mapping(hint, value, prefix + key + ".")
        elif _is_tuple(hint) and isinstance(value, list):
            kwargs[key] = tuple(value)
        elif hint is float and isinstance(value, int) and not isinstance(value, bool):
            kwargs[key] = float(value)
        else:
            kwargs[key] = value
    return cls(**kwargs)


def _is_tuple(hint) -> bool:
    origin = typing.get_origin(hint)
    if origin is tuple:
        return True
    if origin in (typing.Union, types.UnionType):
        return any(typing.get_origin(a) is tuple for a in typing.get_args(hint))
    return False


def load(path: str | Path | None, base: TrainConfig | None = None) -> TrainConfig:
    """The configuration in YAML file ``path`` over the defaults (``ValueError`` naming a
    missing/unreadable file or a bad key)."""
    import yaml

    if path is None:
        return base or TrainConfig()
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"config file {p} does not exist")
    try:
        data = yaml.safe_load(p.read_text())
    except (OSError, yaml.YAMLError) as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ValueError(f"config file {p} is not valid YAML: {first}") from None
    if base is not None:
        data = merge(to_dict(base), data or {})
    try:
        return from_mapping(TrainConfig, data)
    except ValueError as err:
        raise ValueError(f"config file {p}: {err}") from None


def merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def to_dict(cfg) -> dict:
    """Plain (YAML-ready) nested dict of a config dataclass (tuples become lists)."""
    out = {}
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        if dataclasses.is_dataclass(v):
            v = to_dict(v)
        elif isinstance(v, tuple):
            v = list(v)
        elif isinstance(v, dict):
            v = {k: list(x) if isinstance(x, tuple) else x for k, x in v.items()}
        out[f.name] = v
    return out


def dump(cfg: TrainConfig) -> str:
    import yaml

    return yaml.safe_dump(to_dict(cfg), sort_keys=False)
