"""Plan results: status, knots, dense samples and metrics; the docs/design.md section 4 JSON."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from excav_gym import fileio
from excav_gym.config import JOINT_NAMES

STATUSES = ("success", "infeasible", "failed")

Sampler = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
"""``t [k] -> (q, qd, qdd)`` each ``[k, 6]`` (all six joints, URDF order)."""


@dataclass(frozen=True)
class PlanResult:
    """Outcome of one planning request (any method)."""

    status: str
    message: str
    method: str
    objective: str
    request: dict[str, Any]
    bucket: dict[str, float]
    urdf: str
    knots_t: np.ndarray = field(repr=False)
    knots_q: np.ndarray = field(repr=False)
    sampler: Sampler | None = field(default=None, repr=False)
    samples: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    kbf: float = 0.0
    duration: float = 0.0
    joint_length: float = 0.0
    solve_time_s: float = 0.0
    iterations: int = 0
    max_violation: float = float("inf")
    violations: dict[str, float] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status={self.status!r} is invalid; allowed: {', '.join(STATUSES)}")

    @property
    def success(self) -> bool:
        return self.status == "success"

    def sample(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions, velocities, accelerations ``[k, 6]`` at times ``t`` (s)."""
        if self.sampler is None:
            raise ValueError(f"plan has no trajectory (status {self.status!r}: {self.message})")
        return self.sampler(np.atleast_1d(np.asarray(t, dtype=float)))

    def to_dict(self) -> dict[str, Any]:
        s = self.samples
        return {
            "status": self.status,
            "message": self.message,
            "method": self.method,
            "objective": self.objective,
            "request": self.request,
            "bucket": self.bucket,
            "urdf": self.urdf,
            "joint_names": list(JOINT_NAMES),
            "knots": {"t": _list(self.knots_t), "q": _list(self.knots_q)},
            "samples": {k: _list(s.get(k, np.zeros(0))) for k in ("t", "q", "tip", "heading")},
            "kbf": float(self.kbf),
            "duration": float(self.duration),
            "joint_length": float(self.joint_length),
            "solve_time_s": float(self.solve_time_s),
            "iterations": int(self.iterations),
            "max_violation": _finite(self.max_violation),
            "violations": {k: _finite(v) for k, v in self.violations.items()},
            **({"extra": self.extra} if self.extra else {}),
        }

    def write_json(self, path: str | os.PathLike[str]) -> Path:
        """Write the docs/design.md section 4 JSON atomically."""
        return write_json_atomic(self.to_dict(), path)


def _finite(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def _list(a: np.ndarray) -> list:
    return np.asarray(a, dtype=float).round(10).tolist()


def write_json_atomic(data: Any, path: str | os.PathLike[str]) -> Path:
    """Write ``data`` as JSON to ``path`` atomically (:func:`excav_gym.fileio.write_json_atomic`)."""
    return fileio.write_json_atomic(path, data)
