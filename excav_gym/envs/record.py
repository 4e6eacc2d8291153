"""A light record of one episode, for plots: the tip path, headings and terrain profiles.

The environment appends one sample per step (plain floats, no copies of the grid) and
builds an :class:`EpisodeRecord` snapshot on request (``UR5DigEnv.episode_record()``),
with the terrain profile along the episode's starting digging plane before (reference)
and now (the soil's current heights).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from excav_gym.plane import DigPlane


@dataclass
class EpisodeRecord:
    """One episode in the digging plane of its start (``swing``, ``offset``).

    ``r`` [n] abscissae (m) of the profiles ``before`` and ``after`` (m); ``tips`` [m, 2]
    tip ``(r, z)``; ``headings`` [m, 2] unit headings; ``kbf``/``cost``/``held`` [m]
    per-sample values; ``target`` the K_bf band; ``outcome`` the termination reason.
    """

    swing: float
    offset: float
    r: np.ndarray
    before: np.ndarray
    after: np.ndarray
    tips: np.ndarray
    headings: np.ndarray
    kbf: np.ndarray
    cost: np.ndarray
    held: np.ndarray
    target: tuple[float, float]
    outcome: str = ""
    bucket_volume: float = 4.0e-4


@dataclass
class RecordBuffer:
    """Per-step samples appended by the environment."""

    tips: list = field(default_factory=list)
    headings: list = field(default_factory=list)
    kbf: list = field(default_factory=list)
    cost: list = field(default_factory=list)
    held: list = field(default_factory=list)

    def clear(self) -> None:
        for v in (self.tips, self.headings, self.kbf, self.cost, self.held):
            v.clear()

    def append(self, tip, heading, kbf: float, cost: float, held: float) -> None:
        self.tips.append(tip)
        self.headings.append(heading)
        self.kbf.append(kbf)
        self.cost.append(cost)
        self.held.append(held)

    def snapshot(
        self,
        swing: float,
        offset: float,
        before: Callable[[np.ndarray, np.ndarray], np.ndarray],
        after: Callable[[np.ndarray, np.ndarray], np.ndarray],
        target: tuple[float, float],
        outcome: str,
        bucket_volume: float,
    ) -> EpisodeRecord:
        """The record so far in the plane of ``swing``/``offset`` (rad, m), the profiles
        sampled at ``r`` in ``[0.2, 1.05]`` m by ``before``/``after`` (world ``(x, y)`` ->
        heights, m)."""
        r = np.linspace(0.2, 1.05, 341)
        x, y = DigPlane.xy_cs(math.cos(swing), math.sin(swing), r, offset)
        return EpisodeRecord(
            swing=swing,
            offset=offset,
            r=r,
            before=before(x, y),
            after=after(x, y),
            target=target,
            outcome=outcome,
            bucket_volume=bucket_volume,
            **self.arrays(),
        )

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "tips": np.asarray(self.tips, dtype=float).reshape(-1, 2),
            "headings": np.asarray(self.headings, dtype=float).reshape(-1, 2),
            "kbf": np.asarray(self.kbf, dtype=float),
            "cost": np.asarray(self.cost, dtype=float),
            "held": np.asarray(self.held, dtype=float),
        }
