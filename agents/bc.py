"""Behaviour cloning of SB3 policies on demonstrations (in place, on the policy itself).

* SAC / TD3: the actor's deterministic action (SAC: ``tanh`` of the Gaussian mean; TD3:
  the actor network) is fitted by mean-squared error to the demonstrations' expert labels scaled
  as SB3 stores them (``policy.scale_action``, into ``[-1, 1]``). SAC's state-dependent
  log-std is pulled (weight 0.1) towards ``sac_log_std`` (default -1.5: std 0.22 before
  the tanh) - a moderate exploration level, neither the untrained ~1 that would turn
  the cloned policy's first rollouts into noise nor a collapse (``None``: leave it).
  TD3's target actor is synchronised afterwards.
* PPO: the Gaussian log-likelihood of the demonstrated actions under the policy,
  with the state-independent ``log_std`` *frozen* (at ``ppo_log_std``): maximising the
  likelihood with a free ``log_std`` shrinks it towards the tiny demo residuals and
  leaves PPO nothing to explore with (the published failure this project avoids). With
  ``log_std`` fixed the loss is a per-joint weighted MSE on the mean. The value head is
  fitted to the demonstrations' discounted returns-to-go, so the first PPO updates do
  not start from a random baseline.

:func:`clone` returns a :class:`BCResult` with the per-epoch losses (they should fall).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from agents.algos import algo_kind
from agents.demos import DemoSet


@dataclass
class BCResult:
    losses: list[float] = field(default_factory=list)
    value_losses: list[float] = field(default_factory=list)
    action_mse: float = float("nan")

    def to_dict(self) -> dict:
        return {"losses": self.losses, "value_losses": self.value_losses,
                "action_mse": self.action_mse}


def returns_to_go(demos: DemoSet, gamma: float) -> np.ndarray:
    """Discounted return from each transition to the end of its episode."""
    out = np.zeros(len(demos), dtype=np.float64)
    g = 0.0
    for i in range(len(demos) - 1, -1, -1):
        if demos.dones[i]:
            g = 0.0
        g = float(demos.rewards[i]) + gamma * g
        out[i] = g
    return out


def _deterministic(model, kind: str, obs: torch.Tensor) -> torch.Tensor:
    if kind == "sac":
        return model.actor(obs, deterministic=True)
    if kind == "td3":
        return model.actor(obs)
    dist = model.policy.get_distribution(obs)
    return dist.distribution.mean


def predict_scaled(model, obs: np.ndarray) -> np.ndarray:
    """The policy's deterministic actions in SB3's scaled space for ``obs [N, d]``."""
    kind = algo_kind(model)
    with torch.no_grad():
        t = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=model.device)
        return _deterministic(model, kind, t).cpu().numpy()


def clone(
    model,
    demos: DemoSet,
    epochs: int = 30,
    batch_size: int = 256,
    lr: float = 1e-3,
    seed: int = 0,
    ppo_log_std: float = -1.0,
    sac_log_std: float | None = -1.5,
    value_epochs: int | None = None,
    progress: bool = False,
) -> BCResult:
    """Fit ``model``'s actor (and PPO's value head) to ``demos`` in place."""
    from tqdm import tqdm

    kind = algo_kind(model)
    policy = model.policy
    device = model.device
    gen = torch.Generator().manual_seed(int(seed))
    obs = torch.as_tensor(demos.obs, dtype=torch.float32, device=device)
    target = torch.as_tensor(
        np.clip(policy.scale_action(demos.labels.astype(np.float32)), -1.0, 1.0),
        dtype=torch.float32, device=device,
    )
    n = len(obs)
    result = BCResult()
    if kind == "ppo":
        with torch.no_grad():
            policy.log_std.fill_(float(ppo_log_std))
        policy.log_std.requires_grad_(False)
        params = [p for p in policy.parameters() if p.requires_grad]
    else:
        params = list(model.actor.parameters())
    opt = torch.optim.Adam(params, lr=lr)
    policy.set_training_mode(True)
    for _ in tqdm(range(epochs), desc="behaviour cloning", disable=not progress):
        perm = torch.randperm(n, generator=gen)
        total = 0.0
        for i in range(0, n, batch_size):
            idx = perm[i : i + batch_size]
            if kind == "ppo":
                _, logp, _ = policy.evaluate_actions(obs[idx], target[idx])
                loss = -logp.mean()
            elif kind == "sac" and sac_log_std is not None:
                mean, log_std, _ = model.actor.get_action_dist_params(obs[idx])
                loss = nn.functional.mse_loss(torch.tanh(mean), target[idx])
                loss = loss + 0.1 * torch.mean((log_std - float(sac_log_std)) ** 2)
            else:
                loss = nn.functional.mse_loss(_deterministic(model, kind, obs[idx]), target[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        result.losses.append(total / n)
    if kind == "ppo":
        result.value_losses = _fit_value(model, demos, obs, value_epochs or epochs,
                                         batch_size, lr, gen)
        policy.log_std.requires_grad_(True)
    if kind == "td3":
        model.actor_target.load_state_dict(model.actor.state_dict())
    policy.set_training_mode(False)
    pred = predict_scaled(model, demos.obs)
    result.action_mse = float(np.mean((pred - target.cpu().numpy()) ** 2))
    return result


def _fit_value(model, demos, obs, epochs, batch_size, lr, gen) -> list[float]:
    policy = model.policy
    ret = torch.as_tensor(returns_to_go(demos, model.gamma), dtype=torch.float32)
    params = list(policy.mlp_extractor.value_net.parameters()) + list(policy.value_net.parameters())
    opt = torch.optim.Adam(params, lr=lr)
    losses = []
    n = len(obs)
    for _ in range(epochs):
        perm = torch.randperm(n, generator=gen)
        total = 0.0
        for i in range(0, n, batch_size):
            idx = perm[i : i + batch_size]
            v = policy.predict_values(obs[idx]).flatten()
            loss = nn.functional.mse_loss(v, ret[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        losses.append(total / n)
    return losses
