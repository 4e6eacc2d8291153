"""Temporally correlated exploration noise for TD3 (an SB3 ``ActionNoise``).

TD3's white Gaussian noise turns the tip's translation at about every other in-soil step,
and rule 4 (the translation turns only clockwise) charges each such turn: std 0.02 alone
costs 1.7-2.5 per episode on flat and slope, 3-100x the deployed policy's cost
(``benchmarks/noise_cost.py``, docs/results/issue16/ingredients_in_soil/). First-order
autoregressive noise of the same stationary std (the discrete Ornstein-Uhlenbeck process)
drifts instead of jittering: with a correlation time of 50 control steps the same policy's
noisy episodes cost 0.10 / 0.47 instead of 2.1 / 2.1. In the default job
(``td3_noise_steps: 50``, 3 seeds) it changed the deployed policy within the seeds' spread
(held-out 93.3 % / 4.47x shielded against 92.8 % / 3.75x), so the default stays white.
"""

from __future__ import annotations

import math

import numpy as np
from stable_baselines3.common.noise import ActionNoise


class CorrelatedActionNoise(ActionNoise):
    """``n <- e n + sqrt(1 - e^2) sigma eps``, ``e = exp(-1 / steps)``: stationary std
    ``sigma`` (per action dimension, scaled action units), correlation time ``steps``
    control steps (1 is nearly white: ``e`` = 0.37). :meth:`reset` (SB3 calls it at each
    episode's end) draws a fresh state from the stationary distribution."""

    def __init__(self, sigma: np.ndarray, steps: float, seed: int | None = None) -> None:
        super().__init__()
        sigma = np.asarray(sigma, dtype=float)
        if not (math.isfinite(steps) and steps > 0) or np.any(~np.isfinite(sigma)) or np.any(
                sigma < 0):
            raise ValueError(f"correlated noise: steps={steps!r} must be > 0 and sigma "
                             f"{sigma.tolist()} finite and >= 0")
        self.sigma, self.steps = sigma, float(steps)
        self.keep = math.exp(-1.0 / self.steps)
        self._rng = np.random.default_rng(seed)
        self.state = self.sigma * self._rng.standard_normal(self.sigma.shape)

    def __call__(self) -> np.ndarray:
        eps = self._rng.standard_normal(self.sigma.shape)
        self.state = self.keep * self.state + math.sqrt(1.0 - self.keep**2) * self.sigma * eps
        return self.state.astype(np.float32)

    def reset(self) -> None:
        self.state = self.sigma * self._rng.standard_normal(self.sigma.shape)

    def __repr__(self) -> str:
        return f"CorrelatedActionNoise(sigma={self.sigma.tolist()}, steps={self.steps})"


__all__ = ["CorrelatedActionNoise"]
