"""Warm-start modes: how the planner's knowledge enters an SB3 learner before training.

:data:`WARM_STARTS` maps a mode name to a :class:`WarmStart`:

``none``      train from scratch.
``bc``        behaviour-clone the actor on the demonstrations (:mod:`agents.bc`).
``demos``     pre-load the demonstrations into the SAC/TD3 replay buffer, actions scaled
              as SB3 stores them (``policy.scale_action``), then a few critic-only
              updates on them (the actor's optimizer step is disabled meanwhile).
``bc+demos``  both (the default of ``train.py``): the actor starts at the expert, the
              critic learns the expert's values before the actor follows its gradient.
``residual``  the agent acts in :class:`~agents.residual.ResidualExpert`: its action is
              a bounded correction added to the expert's. The policy's output layer
              starts at zero (:func:`zero_output`), so learning starts exactly at the
              expert (a random initial correction would first have to be unlearned).

A mode's ``apply(model, demos, cfg)`` returns a dict of what it did (for the run log).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from agents.algos import ALGOS, OFF_POLICY
from agents.demos import DemoSet


@dataclass(frozen=True)
class WarmStart:
    name: str
    help: str
    needs_demos: bool
    algos: tuple[str, ...]
    residual: bool
    apply: Callable[..., dict]


def load_replay(model, demos: DemoSet) -> int:
    """Add the demonstrations to ``model.replay_buffer``; returns the transitions added.

    Actions go in as SB3 stores its own (``policy.scale_action``); time-limit ends are
    marked as timeouts (no bootstrapping cut). With ``n_envs`` parallel slots the
    transitions are added ``n_envs`` at a time (a remainder smaller than that is dropped).
    """
    buf = model.replay_buffer
    k = buf.n_envs
    scaled = model.policy.scale_action(demos.actions.astype(np.float32))
    n = (len(demos) // k) * k
    for i in range(0, n, k):
        j = slice(i, i + k)
        infos = [{"TimeLimit.truncated": bool(d and not t)}
                 for d, t in zip(demos.dones[j], demos.terminals[j], strict=True)]
        buf.add(
            demos.obs[j], demos.next_obs[j], scaled[j],
            demos.rewards[j].astype(np.float32), demos.dones[j].astype(np.float32), infos,
        )
    return n


def pretrain_critic(model, steps: int, batch_size: int) -> None:
    """``steps`` SB3 gradient steps on the replay buffer with the actor's optimizer step
    disabled (critic, target networks and SAC's entropy coefficient still update)."""
    if steps <= 0:
        return
    if not hasattr(model, "_logger"):  # train() logs; a model that never learned has none
        from stable_baselines3.common.logger import Logger

        # a logger with no output (configure(None, ...) would make a /tmp/SB3-<date> folder)
        model.set_logger(Logger(folder=None, output_formats=[]))
    opt = model.actor.optimizer
    opt.step = lambda *args, **kwargs: None  # instance attribute shadows the method
    try:
        model.train(gradient_steps=int(steps), batch_size=int(batch_size))
    finally:
        del opt.step


def zero_output(model, sac_log_std: float = -2.0) -> list[str]:
    """Zero the deterministic action head of an SB3 SAC/TD3/PPO policy (weights and
    bias of its last ``Linear``), so the deterministic action is 0 in scaled units for
    every observation; SAC's log-std head gets bias ``sac_log_std`` (gentle exploration).
    Returns the names of the zeroed layers."""
    import torch

    from agents.algos import algo_kind

    kind = algo_kind(model)
    if kind == "td3":
        heads = {"actor.mu": model.actor.mu, "actor_target.mu": model.actor_target.mu}
    elif kind == "sac":
        heads = {"actor.mu": model.actor.mu}
    else:
        heads = {"policy.action_net": model.policy.action_net}
    names = []
    with torch.no_grad():
        for name, mod in heads.items():
            lin = [m for m in mod.modules() if isinstance(m, torch.nn.Linear)][-1]
            lin.weight.zero_()
            lin.bias.zero_()
            names.append(name)
        if kind == "sac":
            model.actor.log_std.weight.zero_()
            model.actor.log_std.bias.fill_(float(sac_log_std))
    return names


def _none(model, demos, cfg) -> dict:
    return {}


def _residual(model, demos, cfg) -> dict:
    return {"zeroed": zero_output(model)}


def _bc(model, demos, cfg) -> dict:
    from agents.bc import clone

    b = cfg.bc
    res = clone(model, demos, epochs=b.epochs, batch_size=b.batch_size, lr=b.lr,
                seed=cfg.seed, ppo_log_std=b.ppo_log_std, sac_log_std=b.sac_log_std,
                progress=True)
    return {"bc": res.to_dict()}


def _demos(model, demos, cfg) -> dict:
    n = load_replay(model, demos)
    pretrain_critic(model, cfg.bc.critic_steps, cfg.bc.batch_size)
    return {"replay_demos": n, "critic_steps": cfg.bc.critic_steps}


def _bc_demos(model, demos, cfg) -> dict:
    return {**_bc(model, demos, cfg), **_demos(model, demos, cfg)}


WARM_STARTS: dict[str, WarmStart] = {
    w.name: w
    for w in (
        WarmStart("none", "train from scratch", False, ALGOS, False, _none),
        WarmStart("bc", "behaviour-clone the actor on expert demonstrations", True,
                  ALGOS, False, _bc),
        WarmStart("demos", "pre-load expert demonstrations into the replay buffer", True,
                  OFF_POLICY, False, _demos),
        WarmStart("bc+demos", "behaviour cloning and a demo-filled replay buffer", True,
                  OFF_POLICY, False, _bc_demos),
        WarmStart("residual", "learn a bounded correction to the planner expert's action",
                  False, ALGOS, True, _residual),
    )
}


def get(name: str, algo: str) -> WarmStart:
    """The mode ``name`` for ``algo``; ``ValueError`` naming what is allowed otherwise."""
    if name not in WARM_STARTS:
        raise ValueError(
            f"unknown warm-start mode {name!r}; allowed: {', '.join(WARM_STARTS)}"
        )
    w = WARM_STARTS[name]
    if algo not in w.algos:
        raise ValueError(
            f"warm-start mode {name!r} needs an off-policy algorithm ({', '.join(w.algos)}), "
            f"not {algo!r}"
        )
    return w
