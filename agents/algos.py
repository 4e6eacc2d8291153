"""The SB3 algorithms: the class registry (:func:`algo_name`, :func:`algo_kind`,
:func:`algo_class`: the one place an algorithm is detected) and CPU-light defaults, built
from a :class:`TrainConfig`. SAC, TD3 and PPO come with SB3; TQC and CrossQ with
sb3-contrib (optional extra ``[contrib]``; without it they are a one-line error naming
the package). TQC and CrossQ have SAC's actor (:data:`FAMILY`): they are warm-started,
cloned and deployed as SAC is.

Defaults are chosen for a 2-core CPU and the digging task (episodes of ~100 steps,
rewards up to ~15): small networks, one gradient step per env step, SAC's entropy
coefficient starting at 0.05 (SB3's 1.0 would drown a cloned policy in noise), TD3 with
Gaussian exploration noise 0.1, PPO with short rollouts. ``TrainConfig.algo_kwargs``
overrides any constructor argument (checked against the constructor's signature).
"""

from __future__ import annotations

import functools
import inspect
from typing import Any

import numpy as np

ALGOS = ("sac", "td3", "ppo", "tqc", "crossq")
CONTRIB = ("tqc", "crossq")
"""Algorithms of sb3-contrib (the optional extra ``[contrib]``)."""
OFF_POLICY = ("sac", "td3", "tqc", "crossq")
FAMILY = {"sac": "sac", "td3": "td3", "ppo": "ppo", "tqc": "sac", "crossq": "sac"}
"""Algorithm -> the actor family its networks belong to: TQC's and CrossQ's actors are
SAC's squashed Gaussian (CrossQ's with BatchRenorm layers), so behaviour cloning,
warm starts and inference treat them as ``"sac"``."""
CONTRIB_MISSING = ("--algo {name} needs the package sb3-contrib: pip install sb3-contrib "
                   "(or pip install -e '.[contrib]')")

DEFAULTS: dict[str, dict[str, Any]] = {
    "sac": {
        "learning_rate": 3e-4,
        "buffer_size": 200_000,
        "batch_size": 256,
        "learning_starts": 1000,
        "gamma": 0.99,
        "ent_coef": "auto_0.05",
        "policy_kwargs": {"net_arch": [256, 256]},
    },
    "td3": {
        "learning_rate": 3e-4,
        "buffer_size": 200_000,
        "batch_size": 256,
        "learning_starts": 1000,
        "gamma": 0.99,
        "policy_kwargs": {"net_arch": [256, 256]},
    },
    "tqc": {
        "learning_rate": 3e-4,
        "buffer_size": 200_000,
        "batch_size": 256,
        "learning_starts": 1000,
        "gamma": 0.99,
        "ent_coef": "auto_0.05",
        "top_quantiles_to_drop_per_net": 2,
        "policy_kwargs": {"net_arch": [256, 256], "n_quantiles": 25, "n_critics": 2},
    },
    "crossq": {
        "learning_rate": 1e-3,
        "buffer_size": 200_000,
        "batch_size": 256,
        "learning_starts": 1000,
        "gamma": 0.99,
        "ent_coef": "auto_0.05",
        "policy_kwargs": {"net_arch": {"pi": [256, 256], "qf": [512, 512]}},
    },
    "ppo": {
        "learning_rate": 3e-4,
        "n_steps": 1024,
        "batch_size": 128,
        "n_epochs": 10,
        "gamma": 0.99,
        "policy_kwargs": {"net_arch": [128, 128]},
    },
}


@functools.cache
def registry() -> dict[type, str]:
    """The one owner of algorithm detection: SB3 class -> name (one of :data:`ALGOS`;
    sb3-contrib's only when it is installed)."""
    from stable_baselines3 import PPO, SAC, TD3

    reg: dict[type, str] = {SAC: "sac", TD3: "td3", PPO: "ppo"}
    try:
        from sb3_contrib import TQC, CrossQ
    except ImportError:
        return reg
    return {**reg, TQC: "tqc", CrossQ: "crossq"}


def algo_class(name: str) -> type:
    """The SB3 class of the algorithm ``name`` (one of :data:`ALGOS`); a ``ValueError``
    naming sb3-contrib when a contrib algorithm is asked for without it."""
    if name not in ALGOS:
        raise ValueError(f"unknown algorithm {name!r}; allowed: {', '.join(ALGOS)}")
    classes = {kind: cls for cls, kind in registry().items()}
    if name not in classes:
        raise ValueError(CONTRIB_MISSING.format(name=name))
    return classes[name]


def algo_name(model: Any) -> str:
    """The algorithm (one of :data:`ALGOS`) of an SB3 model (or subclass instance); a
    ``ValueError`` naming the class otherwise."""
    reg = registry()
    for cls in type(model).__mro__:
        if cls in reg:
            return reg[cls]
    raise ValueError(f"agents.algos supports SB3 SAC, TD3 and PPO models, not "
                     f"{type(model).__name__} (and sb3-contrib's TQC and CrossQ)")


def algo_kind(model: Any) -> str:
    """The actor family (:data:`FAMILY`: "sac", "td3" or "ppo") of an SB3 model: what
    behaviour cloning, warm starts and inference need to know of its networks."""
    return FAMILY[algo_name(model)]


def check_kwargs(name: str, kwargs: dict) -> None:
    """``ValueError`` naming the first key that ``name``'s constructor does not take."""
    params = inspect.signature(algo_class(name).__init__).parameters
    for key in kwargs:
        if key not in params or key in ("self", "policy", "env"):
            raise ValueError(f"unknown key 'algo_kwargs.{key}' for {name.upper()}")


def make_model(name: str, env, seed: int, warm: bool, overrides: dict | None = None,
               tensorboard_log: str | None = None, noise: float = 0.1,
               noise_steps: float = 1.0):
    """A fresh model. ``warm``: the learner starts from demonstrations or an expert, so
    off-policy learners skip the uniform-random warm-up (``learning_starts=0``);
    ``noise``: TD3's Gaussian exploration noise (std, in scaled action units);
    ``noise_steps``: its correlation time in control steps (1: white, SB3's
    ``NormalActionNoise``; more: :class:`~agents.action_noise.CorrelatedActionNoise`)."""
    cls = algo_class(name)
    kw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in DEFAULTS[name].items()}
    if warm and name in OFF_POLICY:
        kw["learning_starts"] = 0
    if name == "td3":
        from stable_baselines3.common.noise import NormalActionNoise

        n = env.action_space.shape[0]
        if noise_steps > 1.0:
            from agents.action_noise import CorrelatedActionNoise

            kw["action_noise"] = CorrelatedActionNoise(noise * np.ones(n), noise_steps, seed)
        else:
            kw["action_noise"] = NormalActionNoise(np.zeros(n), noise * np.ones(n))
    kw.update(overrides or {})
    check_kwargs(name, kw)
    return cls("MlpPolicy", env, seed=seed, device="cpu", verbose=0,
               tensorboard_log=tensorboard_log, **kw)


def load_model(name: str, path, env=None):
    return algo_class(name).load(path, env=env, device="cpu")
