"""A deterministic SB3 policy as an agent (``act(obs, new_episode) -> action``), with a
numpy or a torch inference backend; what :mod:`agents.evaluate` and the other comparisons
run as "the policy"."""

from __future__ import annotations

import numpy as np
import torch


class PolicyAgent:
    """A deterministic SB3 policy as an agent, run as a deployed controller would run it.

    ``backend="numpy"`` (default): the policy network copied into numpy
    (:class:`~agents.inference.NumpyPolicy`, the same action as ``model.predict(obs,
    deterministic=True)`` to float32 rounding); ``"torch"``: the SB3 network itself under
    ``torch.inference_mode`` (one observation, without SB3's per-call input checks). In a
    :class:`~agents.residual.ResidualExpert` env the expert's time counts as decision time
    too (:meth:`extra_time`)."""

    def __init__(self, model, env, name: str = "policy", backend: str = "numpy"):
        if backend not in BACKENDS:
            raise ValueError(f"unknown inference backend {backend!r}; allowed: "
                             f"{', '.join(BACKENDS)}")
        self.model, self.env, self.name, self.backend = model, env, name, backend
        self.act_fn = BACKENDS[backend](model)

    def act(self, obs, new_episode: bool = False):
        return self.act_fn(obs)

    def extra_time(self) -> float:
        """Decision time spent outside ``act`` (the residual wrapper's expert), s."""
        return float(getattr(self.env, "expert_time_s", 0.0))


def _numpy_backend(model):
    from agents.inference import NumpyPolicy

    return NumpyPolicy.from_model(model)


def _torch_backend(model):
    from agents.algos import algo_kind

    kind = algo_kind(model)
    net = _deterministic_net(model)
    space = model.action_space
    low, high = space.low, space.high

    def act(obs):
        with torch.inference_mode():
            x = torch.as_tensor(np.asarray(obs, dtype=np.float32)).unsqueeze(0)
            a = net(x)[0].numpy()
        if kind != "ppo":  # squashed to [-1, 1]: unscale like SB3
            return low + (a + 1.0) * 0.5 * (high - low)
        return np.clip(a, low, high)

    return act


BACKENDS = {"numpy": _numpy_backend, "torch": _torch_backend}
"""Inference backend name -> ``model -> (obs -> action)``."""


def _deterministic_net(model):
    from agents.algos import algo_kind

    kind = algo_kind(model)
    model.policy.set_training_mode(False)  # CrossQ's BatchRenorm: running statistics
    if kind == "sac":
        return lambda x: model.actor(x, deterministic=True)
    if kind == "td3":
        return model.actor
    return lambda x: model.policy.get_distribution(x).mode()
