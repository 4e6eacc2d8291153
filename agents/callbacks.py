"""SB3 callbacks of a training run: progress bar, checkpoints, learning curve, BC
regularisation. Each does one thing; :mod:`agents.train` strings them together."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from agents.algos import algo_kind
from agents.checkpoints import save_checkpoint
from excav_gym.fileio import write_json_atomic


class ProgressBar(BaseCallback):
    """tqdm over the run's env steps (starting where a resumed run left off)."""

    def __init__(self, total: int, start: int = 0):
        super().__init__()
        self.total, self.start = int(total), int(start)
        self.bar = None

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=self.total, initial=self.start, desc="training", unit="step",
                        dynamic_ncols=True)

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        buf = self.model.ep_info_buffer
        if buf:
            self.bar.set_postfix(ep_return=f"{np.mean([e['r'] for e in buf]):.2f}", refresh=False)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


class Checkpointer(BaseCallback):
    """A checkpoint every ``every`` env steps (atomic; see :mod:`agents.checkpoints`)."""

    def __init__(self, run_dir: Path, every: int):
        super().__init__()
        self.run_dir, self.every = Path(run_dir), int(every)
        self.last = 0

    def _on_training_start(self) -> None:
        self.last = self.model.num_timesteps

    def _on_step(self) -> bool:
        if self.model.num_timesteps - self.last >= self.every:
            save_checkpoint(self.model, self.run_dir, self.model.num_timesteps)
            self.last = self.model.num_timesteps
        return True


class LearningCurve(BaseCallback):
    """Every ``every`` env steps: ``evaluate(model) -> dict`` (success rate, cost, ...)
    appended to ``points`` and written to ``path`` (JSON), and logged. With ``best``
    (a path), the model of the best point so far (highest success, then lowest cost)
    is saved there: model selection on the curve's validation tasks, which are not the
    final evaluation's tasks."""

    def __init__(self, evaluate, every: int, path: Path, points: list | None = None,
                 best: Path | None = None):
        super().__init__()
        self.evaluate, self.every, self.path = evaluate, int(every), Path(path)
        self.points = list(points or [])
        self.best = Path(best) if best is not None else None
        self.t0 = time.perf_counter()

    @staticmethod
    def _key(p: dict) -> tuple:
        return (p["success_rate"], -p["mean_cost"])

    def record(self, steps: int, model=None) -> dict:
        model = model if model is not None else self.model
        p = {"steps": int(steps), **self.evaluate(model),
             "wall_s": round(time.perf_counter() - self.t0, 2)}
        better = not self.points or self._key(p) > max(self._key(q) for q in self.points)
        self.points.append(p)
        write_json_atomic(self.path, self.points)
        if self.best is not None and better:
            from agents.checkpoints import save_model

            save_model(model, self.best)
        return p

    def _on_step(self) -> bool:
        if self.every <= 0:
            return True
        n = self.model.num_timesteps
        done = self.points[-1]["steps"] if self.points else -1
        if n // self.every > max(done, 0) // self.every and n > done:
            p = self.record(n)
            for k in ("success_rate", "mean_cost"):
                self.logger.record(f"eval/{k}", p[k])
        return True


def _q1(critic, obs, act):
    """The first critic's Q(s, a) ``[B, 1]``: SAC/TD3's ``q1_forward``, CrossQ's first
    network, TQC's first critic's mean quantile."""
    if hasattr(critic, "q1_forward"):
        return critic.q1_forward(obs, act)
    out = critic(obs, act)
    if isinstance(out, tuple):  # CrossQ: one tensor per network
        return out[0]
    return out[:, 0, :].mean(dim=1, keepdim=True)  # TQC: [B, n_critics, n_quantiles]


def _q_scale(critic, obs, act) -> float:
    """TD3+BC's normaliser: ``mean |Q(s, a)|`` (floored at 1: a young critic's near-zero
    Q would blow the weight up)."""
    with torch.no_grad():
        return float(_q1(critic, obs, act).abs().mean().clamp_min(1.0))


def _action_gradient_scale(critic, obs, act) -> float:
    """``mean ||dQ/da||`` at ``(s, a)`` (floored at 1e-6): with it the Q term's pull on the
    actor's action is ~unit size whatever the critic's slope."""
    a = act.clone().requires_grad_(True)
    (g,) = torch.autograd.grad(_q1(critic, obs, a).sum(), a)
    return float(g.norm(dim=1).mean().clamp_min(1e-6))


REG_NORMS = {"q": _q_scale, "dq_da": _action_gradient_scale}
"""Name -> ``(critic, obs, actions) -> scale`` normalising the Q term of the actor loss."""


class ActorGuard(BaseCallback):
    """Keep a warm-started SAC/TD3/TQC/CrossQ actor near the expert while RL fine-tunes it.

    It wraps the actor optimizer's ``step`` (SB3 calls it right after back-propagating
    the actor loss ``-Q(s, pi(s))`` (+ SAC's entropy term)):

    * for the first ``freeze`` env steps the step is skipped: the critic learns the
      cloned policy's real values (failures included) before the actor follows it;
    * with ``alpha > 0`` the gradient becomes TD3+BC's (Fujimoto & Gu, 2021):
      ``lambda * grad(actor loss) + grad(MSE(pi(s_d), a_d))`` on a batch of
      demonstrations, ``lambda = alpha / max(mean |Q(s_d, pi(s_d))|, 1)`` (the floor:
      a young critic's near-zero Q would blow lambda up) or, with ``norm="dq_da"``,
      ``lambda = alpha / mean ||dQ/da||`` (:data:`REG_NORMS`), in one Adam step
      (two separate steps would not weigh the terms: Adam normalises each);
    * with ``anchor > 0`` the gradient of ``anchor * MSE(pi(s_r), pi_0(s_r))`` on a batch
      of replay states is added, ``pi_0`` the actor at the start of training (frozen): a
      trust region around the warm start everywhere the policy goes, not only on the
      demonstrated states;
    * the step uses the learning rate times ``lr_scale``.
    """

    def __init__(self, demos=None, alpha: float = 0.0, freeze: int = 0, lr_scale: float = 1.0,
                 batch_size: int = 256, seed: int = 0, norm: str = "q", anchor: float = 0.0):
        super().__init__()
        if norm not in REG_NORMS:
            raise ValueError(f"norm={norm!r} is invalid; allowed: {', '.join(REG_NORMS)}")
        self.norm = norm
        self.demos, self.alpha = demos, float(alpha)
        self.freeze, self.lr_scale = int(freeze), float(lr_scale)
        self.batch_size = int(batch_size)
        self.anchor = float(anchor)
        self.rng = np.random.default_rng(seed)

    def _on_training_start(self) -> None:
        model = self.model
        self.kind = algo_kind(model)
        if self.demos is not None and self.alpha > 0:
            pol = model.policy
            self.obs = torch.as_tensor(self.demos.obs, dtype=torch.float32)
            self.target = torch.as_tensor(
                np.clip(pol.scale_action(self.demos.labels.astype(np.float32)), -1, 1),
                dtype=torch.float32)
        if self.anchor > 0:
            import copy

            self.anchor_actor = copy.deepcopy(model.actor).requires_grad_(False)
            self.anchor_actor.train(False)  # CrossQ's BatchRenorm: running statistics
        opt = model.actor.optimizer
        orig = type(opt).step.__get__(opt)
        guard = self

        def step(*args, **kwargs):
            if guard.model.num_timesteps < guard.freeze:
                return None
            if guard.demos is not None and guard.alpha > 0:
                guard._add_bc_gradient()
            if guard.anchor > 0:
                guard._add_anchor_gradient()
            saved = [g["lr"] for g in opt.param_groups]
            for g in opt.param_groups:
                g["lr"] = g["lr"] * guard.lr_scale
            try:
                return orig(*args, **kwargs)
            finally:
                for g, lr in zip(opt.param_groups, saved, strict=True):
                    g["lr"] = lr

        opt.step = step

    def _add_bc_gradient(self) -> None:
        model = self.model
        actor = model.actor
        idx = torch.as_tensor(self.rng.integers(len(self.obs), size=self.batch_size))
        obs, target = self.obs[idx], self.target[idx]
        pred = self._act(actor, obs)
        lam = self.alpha / REG_NORMS[self.norm](model.critic, obs, pred.detach())
        for p in actor.parameters():
            if p.grad is not None:
                p.grad.mul_(lam)
        torch.nn.functional.mse_loss(pred, target).backward()

    def _act(self, actor, obs):
        return actor(obs, deterministic=True) if self.kind == "sac" else actor(obs)

    def _add_anchor_gradient(self) -> None:
        obs = self.model.replay_buffer.sample(self.batch_size).observations
        with torch.no_grad():
            ref = self._act(self.anchor_actor, obs)
        loss = self.anchor * torch.nn.functional.mse_loss(self._act(self.model.actor, obs), ref)
        loss.backward()

    def _on_training_end(self) -> None:
        opt = self.model.actor.optimizer
        if "step" in vars(opt):
            del opt.step

    def _on_step(self) -> bool:
        return True


EPISODE_SUMS = ("cost", *(f"cost_rule{k}" for k in range(1, 9)))
"""Per-step info keys summed over an episode by :class:`EnvMetrics`."""
EPISODE_FINALS = ("kbf", "excavated_volume")
"""Info keys taken from an episode's last step by :class:`EnvMetrics`."""


class EnvMetrics(BaseCallback):
    """The environment's own episode metrics in the run's logger (CSV and TensorBoard):
    at each episode end ``env/success`` (``is_success``), ``env/cost`` and
    ``env/cost_rule1`` .. ``env/cost_rule8`` (the step costs summed over the episode),
    ``env/kbf`` and ``env/excavated_volume`` (m^3, the last step's), as means over the
    episodes since the last dump (``logger.record_mean``), and ``env/episodes``. The
    logger is dumped once more at the end of training, so a run shorter than SB3's log
    interval still writes them. It only reads ``infos``: training is unchanged."""

    def __init__(self):
        super().__init__()
        self.sums: list[dict[str, float]] = []
        self.episodes = 0

    def _on_training_start(self) -> None:
        self.sums = [dict.fromkeys(EPISODE_SUMS, 0.0) for _ in range(self.training_env.num_envs)]

    def _on_step(self) -> bool:
        infos, dones = self.locals.get("infos", ()), self.locals.get("dones", ())
        for i, (info, done) in enumerate(zip(infos, dones, strict=False)):
            acc = self.sums[i]
            for k in EPISODE_SUMS:
                acc[k] += float(info.get(k, 0.0))
            if done:
                self.episodes += 1
                self.logger.record_mean("env/success", float(bool(info.get("is_success"))))
                for k in EPISODE_SUMS:
                    self.logger.record_mean(f"env/{k}", acc[k])
                for k in EPISODE_FINALS:
                    if k in info:
                        self.logger.record_mean(f"env/{k}", float(info[k]))
                self.logger.record("env/episodes", self.episodes)
                self.sums[i] = dict.fromkeys(EPISODE_SUMS, 0.0)
        return True

    def _on_training_end(self) -> None:
        if self.episodes:
            self.logger.dump(self.num_timesteps)
