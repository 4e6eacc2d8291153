"""Turning a trajectory of the three optimised joints into all six UR5 joints."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from excav_gym.config import RobotConfig
from planners.result import Sampler
from planners.spline import MixedSpline

ActiveTrajectory = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
"""``t [k] -> (q, qd, qdd)`` of boom, stick and bucket, each ``[k, 3]``."""


def full_joint_sampler(swing: float, robot: RobotConfig, active: ActiveTrajectory) -> Sampler:
    """``t -> (q6, qd6, qdd6)``: swing held at ``swing`` (rad), wrists at their fixed values."""

    def sample(t: np.ndarray):
        q, qd, qdd = active(np.asarray(t, dtype=float))
        full = robot.full_q(np.concatenate([np.full((len(q), 1), swing), q], axis=1))
        z = np.zeros((len(q), 1))
        return full, np.concatenate([z, qd, z, z], 1), np.concatenate([z, qdd, z, z], 1)

    return sample


def spline_sampler(
    swing: float, robot: RobotConfig, q: np.ndarray, dt: np.ndarray
) -> tuple[MixedSpline, Sampler]:
    """The mixed spline through waypoints ``q [n+1, 3]`` (rad) with intervals ``dt [n]`` (s)
    and its six-joint sampler ``t -> (q6, qd6, qdd6)`` (``t`` clipped to the duration)."""
    spline = MixedSpline(q, dt)
    return spline, full_joint_sampler(
        swing, robot, lambda t: spline(np.clip(t, 0.0, spline.duration))
    )
