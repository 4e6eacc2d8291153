"""Deployment-style inference: an SB3 policy's deterministic action in plain numpy.

:class:`NumpyPolicy` copies the weights of a trained SAC, TD3, PPO, TQC or CrossQ
``MlpPolicy`` (CrossQ's BatchRenorm folded into the next ``Linear``) into
numpy arrays and evaluates the same network (``Linear`` layers with ``ReLU``/``Tanh``/
``ELU``/``LeakyReLU``/``Identity`` between them) for one observation. Its action equals
``model.predict(obs, deterministic=True)`` to float32 rounding (tested), without the
per-call overhead of torch (tensor creation, autograd bookkeeping, dispatch), which
dominates for networks this small: what a controller on a robot would run.

The copy is a snapshot: rebuild it (:meth:`NumpyPolicy.from_model`) after more training.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from torch import nn


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0, out=x)


def _elu(x: np.ndarray) -> np.ndarray:
    return np.where(x > 0.0, x, np.expm1(np.minimum(x, 0.0)))


ACTIVATIONS: dict[type, Callable[[np.ndarray], np.ndarray]] = {
    nn.ReLU: _relu,
    nn.Tanh: np.tanh,
    nn.ELU: _elu,
    nn.Identity: lambda x: x,
}
"""torch activation module type -> numpy function (an unknown module is an error)."""


@dataclass(frozen=True)
class Layer:
    weight: np.ndarray  # [out, in]^T stored as [in, out] for x @ W
    bias: np.ndarray
    activation: Callable[[np.ndarray], np.ndarray] | None = None


def _flat(modules):
    """The modules of nested ``Sequential`` s, in order."""
    for m in modules:
        if isinstance(m, nn.Sequential):
            yield from _flat(list(m))
        else:
            yield m


def _renorm(m) -> tuple[np.ndarray, np.ndarray] | None:
    """``(s, c)`` of an evaluation-mode BatchRenorm (sb3-contrib, CrossQ's layers),
    ``x -> x * s + c``; ``None`` for any other module."""
    if not (hasattr(m, "ra_mean") and hasattr(m, "ra_var") and hasattr(m, "scale")):
        return None
    mean = m.ra_mean.detach().cpu().double().numpy()
    var = m.ra_var.detach().cpu().double().numpy()
    s = 1.0 / np.sqrt(var + float(m.eps))
    c = -mean * s
    if m.affine:
        scale = m.scale.detach().cpu().double().numpy()
        bias = m.bias.detach().cpu().double().numpy()
        s, c = s * scale, c * scale + bias
    return s, c


def _layers(modules, dtype) -> list[Layer]:
    """``Linear`` (+ following activation) layers of a flat module sequence; a BatchRenorm
    (running statistics, as in evaluation) is folded into the ``Linear`` after it."""
    out: list[Layer] = []
    pending: tuple[np.ndarray, np.ndarray] | None = None
    for m in _flat(modules):
        norm = _renorm(m)
        if norm is not None:
            if pending is not None:
                raise ValueError("NumpyPolicy cannot evaluate two BatchRenorm layers in a row")
            pending = norm
        elif isinstance(m, nn.Linear):
            w = m.weight.detach().cpu().double().numpy().T  # [in, out]
            b = (m.bias.detach().cpu().double().numpy() if m.bias is not None
                 else np.zeros(w.shape[1]))
            if pending is not None:  # (x * s + c) @ W + b
                s, c = pending
                w, b = s[:, None] * w, c @ w + b
                pending = None
            out.append(Layer(w.astype(dtype).copy(), b.astype(dtype)))
        elif pending is not None:
            raise ValueError(f"NumpyPolicy: a BatchRenorm layer must precede a Linear layer, "
                             f"not {type(m).__name__}")
        elif isinstance(m, nn.LeakyReLU):
            s = float(m.negative_slope)
            _append_activation(out, lambda x, s=s: np.where(x > 0.0, x, s * x), m)
        elif type(m) in ACTIVATIONS:
            _append_activation(out, ACTIVATIONS[type(m)], m)
        else:
            raise ValueError(
                f"NumpyPolicy cannot evaluate a {type(m).__name__} module; allowed: Linear, "
                "ReLU, Tanh, ELU, LeakyReLU, Identity, BatchRenorm"
            )
    if pending is not None:
        raise ValueError("NumpyPolicy: a BatchRenorm layer at the end of the network")
    return out


def _append_activation(layers: list[Layer], fn, module) -> None:
    if not layers or layers[-1].activation is not None:
        if isinstance(module, nn.Identity):
            return
        raise ValueError(f"activation {type(module).__name__} does not follow a Linear layer")
    last = layers[-1]
    layers[-1] = Layer(last.weight, last.bias, fn)


def _check_flatten(extractor) -> None:
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if not isinstance(extractor, FlattenExtractor):
        raise ValueError(
            f"NumpyPolicy needs SB3's FlattenExtractor (an MlpPolicy on a Box observation), "
            f"not {type(extractor).__name__}"
        )


class NumpyPolicy:
    """The deterministic action of an SB3 policy, in the environment's action units.

    ``squash``: the network output is in ``[-1, 1]`` and is unscaled to the action
    space like SB3 does for SAC/TD3; otherwise (PPO) it is clipped to the space.
    """

    def __init__(self, layers: list[Layer], low: np.ndarray, high: np.ndarray,
                 squash: bool, final_tanh: bool, obs_dim: int) -> None:
        self.layers = tuple(layers)
        self.low = np.asarray(low, dtype=np.float64)
        self.high = np.asarray(high, dtype=np.float64)
        self.squash = bool(squash)
        self.final_tanh = bool(final_tanh)
        self.obs_dim = int(obs_dim)
        self.dtype = layers[0].weight.dtype

    @classmethod
    def from_model(cls, model, dtype=np.float32) -> NumpyPolicy:
        """Snapshot ``model`` (SB3 SAC, TD3 or PPO, sb3-contrib TQC or CrossQ, with an
        ``MlpPolicy``)."""
        from agents.algos import algo_kind

        kind = algo_kind(model)
        space = model.action_space
        obs_dim = int(np.prod(model.observation_space.shape))
        if kind == "td3":
            _check_flatten(model.actor.features_extractor)
            layers = _layers([model.actor.mu], dtype)  # ends in Tanh
            return cls(layers, space.low, space.high, True, False, obs_dim)
        if kind == "sac":
            actor = model.actor
            if actor.use_sde:
                raise ValueError("NumpyPolicy does not support SAC with gSDE (use_sde=True)")
            _check_flatten(actor.features_extractor)
            layers = _layers([actor.latent_pi, actor.mu], dtype)
            return cls(layers, space.low, space.high, True, True, obs_dim)
        policy = model.policy  # PPO
        _check_flatten(policy.features_extractor if policy.share_features_extractor
                       else policy.pi_features_extractor)
        layers = _layers([policy.mlp_extractor.policy_net, policy.action_net], dtype)
        return cls(layers, space.low, space.high, False, False, obs_dim)

    def __call__(self, obs) -> np.ndarray:
        """Action for one observation ``[obs_dim]`` (or a batch ``[n, obs_dim]``)."""
        x = np.asarray(obs, dtype=self.dtype)
        if x.shape[-1] != self.obs_dim:
            raise ValueError(
                f"observation of shape {x.shape} does not match the policy's {self.obs_dim}"
            )
        for layer in self.layers:
            x = x @ layer.weight + layer.bias
            if layer.activation is not None:
                x = layer.activation(x)
        if self.final_tanh:
            x = np.tanh(x)
        if self.squash:
            return self.low + (x.astype(np.float64) + 1.0) * 0.5 * (self.high - self.low)
        return np.clip(x.astype(np.float64), self.low, self.high)
