"""The one rollout loop: an agent acts in an environment for one seeded episode.

Every episode the agents run goes through :func:`rollout`: expert demonstrations
(:func:`agents.expert.run_episode`), the evaluation (:func:`agents.evaluate.run_episode`),
DAgger (:func:`agents.dagger.rollout_labels`) and the learning curve
(:class:`agents.callbacks.CurveEvaluator`). The agent is a function
``act(obs, new_episode) -> action``; what a caller measures besides the episode itself
(labels, timing, joint path) it measures in ``act``, ``on_reset`` and ``on_step``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

Act = Callable[[np.ndarray, bool], Any]
"""``act(obs, new_episode) -> action``: ``new_episode`` is True on an episode's first step."""


@dataclass(frozen=True)
class Transition:
    """One step: ``action`` chosen on ``obs``, then ``reward``, ``next_obs``, the flags and
    ``info`` that ``env.step`` returned."""

    obs: np.ndarray
    action: Any
    reward: float
    next_obs: np.ndarray
    terminated: bool
    truncated: bool
    info: dict


@dataclass
class EpisodeResult:
    """One episode. ``obs`` [n]: the observations the ``actions`` [n] (as passed to
    ``env.step``) were chosen on; ``rewards`` [n]; ``infos`` [n] when kept, else empty;
    ``reset_info``, ``final_info`` (the last step's), ``last_obs`` and how it ended."""

    obs: list[np.ndarray] = field(default_factory=list)
    actions: list[Any] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    infos: list[dict] = field(default_factory=list)
    reset_info: dict = field(default_factory=dict)
    final_info: dict = field(default_factory=dict)
    last_obs: np.ndarray | None = None
    terminated: bool = False
    truncated: bool = False

    @property
    def steps(self) -> int:
        return len(self.actions)

    def info_sum(self, key: str) -> float:
        """``info[key]`` summed over the kept step infos, in step order (from 0.0)."""
        if len(self.infos) != self.steps:
            raise ValueError(f"info_sum({key!r}) needs the step infos: rollout(keep_infos=True)")
        total = 0.0
        for info in self.infos:
            total += info[key]
        return total


def rollout(
    env: Any,
    act: Act,
    seed: int | None = None,
    options: dict | None = None,
    on_reset: Callable[[np.ndarray, dict], None] | None = None,
    on_step: Callable[[Transition], None] | None = None,
    keep_infos: bool = False,
) -> EpisodeResult:
    """Reset ``env`` (``seed``, ``options``) and step it with ``act`` until the episode
    terminates or is truncated. ``on_reset(obs, info)`` runs after the reset,
    ``on_step(transition)`` after every step; ``keep_infos`` keeps every step's info."""
    obs, info = env.reset(seed=seed) if options is None else env.reset(seed=seed, options=options)
    res = EpisodeResult(reset_info=info)
    if on_reset is not None:
        on_reset(obs, info)
    done, first = False, True
    while not done:
        a = act(obs, first)
        first = False
        nxt, r, term, trunc, info = env.step(a)
        res.obs.append(obs)
        res.actions.append(a)
        res.rewards.append(float(r))
        if keep_infos:
            res.infos.append(info)
        if on_step is not None:
            on_step(Transition(obs, a, float(r), nxt, bool(term), bool(trunc), info))
        obs = nxt
        done = term or trunc
    res.final_info, res.last_obs = info, obs
    res.terminated, res.truncated = bool(term), bool(trunc)
    return res


__all__ = ["Act", "EpisodeResult", "Transition", "rollout"]
