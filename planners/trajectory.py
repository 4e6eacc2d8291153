"""Turning a trajectory of the three optimised joints into all six UR5 joints."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from excav_gym.config import RobotConfig

ActiveTrajectory = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
"""``t [k] -> (q, qd, qdd)`` of boom, stick and bucket, each ``[k, 3]``."""


def full_joint_sampler(swing: float, robot: RobotConfig, active: ActiveTrajectory):
    """``t -> (q6, qd6, qdd6)``: swing held at ``swing``, wrists at their fixed values."""

    def sample(t: np.ndarray):
        q, qd, qdd = active(np.asarray(t, dtype=float))
        full = robot.full_q(np.concatenate([np.full((len(q), 1), swing), q], axis=1))
        z = np.zeros((len(q), 1))
        return full, np.concatenate([z, qd, z, z], 1), np.concatenate([z, qdd, z, z], 1)

    return sample
