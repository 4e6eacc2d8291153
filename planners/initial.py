"""Stochastic initial trajectories built with inverse kinematics.

A guess is a circular scoop in the digging plane, tilted with the local terrain: the tip
enters at the requested point with its translation ``alpha`` below the surface tangent
(heading ``delta`` counter-clockwise of it, as rule 5 wants), turns clockwise along a
circle whose segment area gives the requested fill factor, and leaves mirrored. Waypoints
are placed on that arc and mapped to joints by the closed-form IK.
"""

from __future__ import annotations

import numpy as np

from excav_gym.swept_volume import fill_volume
from planners.problem.layout import Layout
from planners.problem.setting import Setting


def _arc_waypoints(
    setting: Setting, n: int, alpha: float, delta: float, kbf: float
) -> tuple[np.ndarray, np.ndarray]:
    """In-plane tip positions ``[n+1, 2]`` and heading angles ``[n+1]`` of a scoop."""
    r0 = setting.r_start
    z0, slope0 = setting.terrain.profile(setting.plane, np.array([r0]))
    tilt = float(np.arctan(slope0[0]))  # surface tangent angle (rad), toward +r
    area = fill_volume(kbf, setting.bucket_volume) / setting.bucket_width
    phi = 2.0 * alpha  # central angle of the circular segment
    radius = np.sqrt(2.0 * area / (phi - np.sin(phi)))
    # translation angle runs from (-pi + alpha) to (-pi - alpha), plus the surface tilt
    s = np.linspace(0.0, 1.0, n + 1)
    theta_t = tilt + (-np.pi + alpha) - 2.0 * alpha * s
    # circle centre: tip moves along theta_t; centre is to the left of the motion (ccw normal)
    start = np.array([r0, z0[0]])
    n0 = np.array([-np.sin(theta_t[0]), np.cos(theta_t[0])])
    centre = start - radius * n0  # clockwise turning: centre on the right of the motion
    normals = np.stack([-np.sin(theta_t), np.cos(theta_t)], axis=-1)
    pts = centre + radius * normals
    return pts, theta_t + delta


def initial_guess(
    setting: Setting,
    layout: Layout,
    rng: np.random.Generator,
    dt_init: float | None,
    tries: int = 25,
) -> np.ndarray:
    """A random feasible-looking decision vector; raises ``ValueError`` if none is reachable."""
    arm, n = setting.arm, layout.n
    lo, hi = setting.kbf
    last_err = "no attempt"
    for _ in range(tries):
        alpha = rng.uniform(np.radians(35.0), np.radians(62.0))
        delta = rng.uniform(np.radians(4.0), np.radians(14.0))
        kbf = rng.uniform(lo + 0.25 * (hi - lo), hi - 0.25 * (hi - lo)) if hi > lo else lo
        pts, head = _arc_waypoints(setting, n, alpha, delta, kbf)
        pts[1:-1] += rng.normal(0.0, 0.003, pts[1:-1].shape)
        q = np.empty((n + 1, 4))
        near = None
        try:
            for k in range(n + 1):
                q[k] = arm.ik(pts[k, 0], pts[k, 1], head[k], setting.swing, True, near)
                near = q[k]
        except ValueError as err:
            last_err = str(err)
            continue
        Q = q[:, 1:]
        if dt_init is None:
            step = np.abs(np.diff(Q, axis=0)).max(axis=1)
            dt = np.clip(2.2 * step / setting.vmax + 0.3, 0.3, 4.0)
            dt[[0, -1]] *= 1.6
        else:
            dt = np.full(n, float(dt_init))
        return layout.join(Q, dt)
    raise ValueError(f"no reachable initial scoop from r={setting.r_start:.3f} m: {last_err}")
