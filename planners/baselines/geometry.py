"""Batched planar geometry shared by the baselines: vectorised IK and joint-path timing.

:func:`batch_ik` is the closed form of :meth:`excav_gym.planar_arm.PlanarArm.ik` (elbow-up
branch) over arrays of targets, with 2-pi wrapping that keeps each path continuous
(the batched equivalent of calling ``arm.ik(..., near=previous)`` along a path). It reads
the arm only through its public geometry (``j2``, ``a2``, ``a3``, ``tip``,
``heading_offset``, ``tip_rz``, ``heading_angle``) and verifies every solution by
forward kinematics, so a drift from the arm's own IK cannot go unnoticed.

:class:`RestToRestPath` executes a sequence of joint-space paths (phases) one after the
other, each rest-to-rest with a trapezoidal velocity profile in joint-space arc length,
scaled to the tightest duration that keeps every joint's velocity and acceleration
within the limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from excav_gym.planar_arm import PlanarArm

FK_TOL = 1e-9
"""A batched IK solution counts only if forward kinematics reproduces the target this well (m, rad)."""


def batch_ik(
    arm: PlanarArm, rz: np.ndarray, heading: np.ndarray, swing: float
) -> tuple[np.ndarray, np.ndarray]:
    """Joints ``[..., P, 3]`` (boom, stick, bucket) for paths of targets along the axis ``-2``.

    ``rz [..., P, 2]`` tip positions, ``heading [..., P]`` heading angles (rad). Returns
    ``(q3, ok [...])``: ``ok`` is False for a path with an unreachable target, a joint
    outside its limits, or a forward-kinematics mismatch. The first point of a path is
    wrapped closest to the middle of the limits (as ``arm.ik(near=None)``), the rest
    continuously (``np.unwrap``).
    """
    rz = np.asarray(rz, dtype=float)
    heading = np.asarray(heading, dtype=float)
    q, rho = arm.ik_closed_form(rz, heading, elbow_up=True)
    lo_r, hi_r = arm.wrist_reach
    reach = np.all((rho >= lo_r) & (rho <= hi_r), axis=-1)
    q = np.unwrap(q, axis=-2)
    lo = np.asarray(arm.position_lower[1:], dtype=float)
    hi = np.asarray(arm.position_upper[1:], dtype=float)
    mid = 0.5 * (lo + hi)
    q = q - 2 * np.pi * np.round((q[..., :1, :] - mid) / (2 * np.pi))
    inside = np.all((q >= lo - 1e-9) & (q <= hi + 1e-9), axis=(-2, -1))
    q4full = np.concatenate([np.full(q.shape[:-1] + (1,), swing), q], axis=-1)
    err_p = np.abs(arm.tip_rz(q4full) - rz).max(axis=(-2, -1))
    err_h = np.abs(np.angle(np.exp(1j * (arm.heading_angle(q4full) - heading)))).max(axis=-1)
    ok = reach & inside & (err_p < FK_TOL) & (err_h < FK_TOL)
    return q, ok


def trapezoid(length: float, v: float, a: float) -> tuple[float, float, float]:
    """Rest-to-rest trapezoid over ``length`` with peak ``v`` and acceleration ``a``.

    Returns ``(t_acc, t_const, v_peak)``; triangular when the length is too short.
    """
    if length <= 0.0:
        return 0.0, 0.0, 0.0
    if length >= v * v / a:
        return v / a, length / v - v / a, v
    ta = float(np.sqrt(length / a))
    return ta, 0.0, a * ta


def _trap_eval(tau: np.ndarray, length: float, ta: float, tc: float, vp: float):
    """Arc length, its rate and acceleration of the trapezoid at local times ``tau``."""
    a = vp / ta if ta > 0 else 0.0
    T = 2 * ta + tc
    tau = np.clip(tau, 0.0, T)
    s = np.where(
        tau < ta, 0.5 * a * tau**2,
        np.where(tau <= ta + tc, 0.5 * a * ta**2 + vp * (tau - ta), length - 0.5 * a * (T - tau) ** 2),
    )
    sd = np.where(tau < ta, a * tau, np.where(tau <= ta + tc, vp, a * (T - tau)))
    sdd = np.where(tau < ta, a, np.where(tau <= ta + tc, 0.0, -a))
    return s, sd, sdd


@dataclass
class _Phase:
    spline: CubicSpline  # q3(sigma), sigma = joint-space arc length
    length: float
    ta: float = 0.0
    tc: float = 0.0
    vp: float = 0.0

    @property
    def duration(self) -> float:
        return 2 * self.ta + self.tc


class RestToRestPath:
    """Phases of a joint path executed one after another, each rest-to-rest.

    ``phases``: a list of dense joint paths ``[P_k, 3]`` (consecutive phases share their
    end point). Each is interpolated by a cubic spline in its joint-space arc length
    ``sigma`` and timed by a trapezoid in ``sigma``; the trapezoid is then scaled in time
    (which keeps its shape and so the uniform-sample joint length) to the shortest
    duration whose velocity and acceleration, checked on ``check_per_phase`` samples,
    stay within ``margin * vmax`` and ``margin * amax``.
    """

    def __init__(
        self,
        phases: list[np.ndarray],
        vmax: float,
        amax: float,
        margin: float = 0.99,
        check_per_phase: int = 600,
    ) -> None:
        self.phases: list[_Phase] = []
        for pts in phases:
            pts = np.asarray(pts, dtype=float)
            step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
            keep = np.concatenate([[True], step > 1e-12])
            pts = pts[keep]
            if len(pts) < 4:
                continue
            sigma = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
            self.phases.append(_Phase(CubicSpline(sigma, pts, axis=0), float(sigma[-1])))
        if not self.phases:
            raise ValueError("joint path has no motion")
        for ph in self.phases:
            s = np.linspace(0.0, ph.length, check_per_phase)
            d1 = np.abs(ph.spline(s, 1)).max()
            v, a = vmax / d1, amax / d1
            ph.ta, ph.tc, ph.vp = trapezoid(ph.length, v, a)
            tau = np.linspace(0.0, ph.duration, check_per_phase)
            _, qd, qdd = self._phase_eval(ph, tau)
            c = max(np.abs(qd).max() / (margin * vmax), np.sqrt(np.abs(qdd).max() / (margin * amax)))
            ph.ta, ph.tc, ph.vp = ph.ta * c, ph.tc * c, ph.vp / c
        self.starts = np.concatenate([[0.0], np.cumsum([p.duration for p in self.phases])])

    @property
    def duration(self) -> float:
        return float(self.starts[-1])

    @property
    def knots_t(self) -> np.ndarray:
        return self.starts.copy()

    @staticmethod
    def _phase_eval(ph: _Phase, tau: np.ndarray):
        s, sd, sdd = _trap_eval(tau, ph.length, ph.ta, ph.tc, ph.vp)
        d0, d1, d2 = ph.spline(s), ph.spline(s, 1), ph.spline(s, 2)
        return d0, d1 * sd[:, None], d2 * (sd**2)[:, None] + d1 * sdd[:, None]

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, qd, qdd)`` each ``[k, 3]`` at times ``t`` (s, clipped to the duration)."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        k = np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, len(self.phases) - 1)
        q, qd, qdd = (np.zeros((len(t), 3)) for _ in range(3))
        for i, ph in enumerate(self.phases):
            m = k == i
            if m.any():
                q[m], qd[m], qdd[m] = self._phase_eval(ph, t[m] - self.starts[i])
        return q, qd, qdd
