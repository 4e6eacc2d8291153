"""SB3 callbacks of a training run: progress bar, checkpoints, learning curve, BC
regularisation. Each does one thing; :mod:`agents.train` strings them together."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from agents.checkpoints import save_checkpoint, write_json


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
    appended to ``points`` and written to ``path`` (JSON), and logged."""

    def __init__(self, evaluate, every: int, path: Path, points: list | None = None):
        super().__init__()
        self.evaluate, self.every, self.path = evaluate, int(every), Path(path)
        self.points = list(points or [])
        self.t0 = time.perf_counter()

    def record(self, steps: int) -> dict:
        p = {"steps": int(steps), **self.evaluate(self.model),
             "wall_s": round(time.perf_counter() - self.t0, 2)}
        self.points.append(p)
        write_json(self.path, self.points)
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


class BCRegulariser(BaseCallback):
    """One behaviour-cloning step on the demonstrations per env step while RL trains,
    weighted by ``weight`` decaying linearly to 0 over ``steps`` env steps: it keeps the
    actor near the expert while the critic is still inaccurate (SAC/TD3 only)."""

    def __init__(self, demos, weight: float, steps: int, batch_size: int = 256, seed: int = 0):
        super().__init__()
        self.demos, self.weight, self.steps = demos, float(weight), int(steps)
        self.batch_size = int(batch_size)
        self.rng = np.random.default_rng(seed)

    def _on_training_start(self) -> None:
        pol = self.model.policy
        self.obs = torch.as_tensor(self.demos.obs, dtype=torch.float32)
        self.target = torch.as_tensor(
            np.clip(pol.scale_action(self.demos.actions.astype(np.float32)), -1, 1),
            dtype=torch.float32)
        self.kind = type(self.model).__name__.lower()[:3]

    def _on_step(self) -> bool:
        w = self.weight * max(0.0, 1.0 - self.model.num_timesteps / max(self.steps, 1))
        if w <= 0 or self.kind not in ("sac", "td3"):
            return True
        idx = torch.as_tensor(self.rng.integers(len(self.obs), size=self.batch_size))
        actor = self.model.actor
        if self.kind == "sac":
            pred = actor(self.obs[idx], deterministic=True)
        else:
            pred = actor(self.obs[idx])
        loss = w * torch.nn.functional.mse_loss(pred, self.target[idx])
        actor.optimizer.zero_grad()
        loss.backward()
        actor.optimizer.step()
        return True
