"""The decision vector of the spline planners: waypoints and time intervals.

``x = [Q (n+1 waypoints x 3 joints: boom, stick, bucket; rad), dt (n intervals; s)]``,
waypoints row-major. The swing is not a decision: it is held at the digging plane's angle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NJ = 3
"""Active (in-plane) joints: boom (shoulder_lift), stick (elbow), bucket (wrist_1)."""


@dataclass(frozen=True)
class Layout:
    """Index layout of the decision vector for ``n`` spline segments."""

    n: int

    @property
    def n_q(self) -> int:
        """Number of waypoint entries ``(n + 1) * 3``."""
        return (self.n + 1) * NJ

    @property
    def nx(self) -> int:
        """Length of the decision vector."""
        return self.n_q + self.n

    @property
    def dt_slice(self) -> slice:
        """Where the intervals (s) sit in ``x``."""
        return slice(self.n_q, self.nx)

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``x -> (Q [n+1, 3] rad, dt [n] s)`` (views)."""
        return x[: self.n_q].reshape(self.n + 1, NJ), x[self.n_q :]

    def join(self, q: np.ndarray, dt: np.ndarray) -> np.ndarray:
        """``(Q, dt) -> x``."""
        return np.concatenate([np.asarray(q, float).ravel(), np.asarray(dt, float)])
