"""Joint paths and the controllers the planner expert uses (pure numpy: no env, no planner).

* :func:`task_line`: joint points along a straight tip line (closed-form IK);
* :class:`PathFollower`: state-feedback following of a joint path at a cruise speed
  (path tangent + P pull onto the nearest point), normalised by ``vmax`` and clipped to
  ``[-1, 1]``. Following a planned path at its own pace keeps its geometry, and so
  every rule (they are geometric: translation *direction*, heading) and ``K_bf``;
* :func:`lift_action`: resolved-rate control that raises the tip along a direction
  while turning (or holding) the heading;
* :func:`wrap_near`: joint angles shifted by 2 pi to match the robot's wrapping.
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap_near(q: np.ndarray, ref: np.ndarray, lower, upper) -> np.ndarray:
    """``q`` (4 active joints) with each angle shifted by a multiple of 2 pi to lie closest
    to ``ref`` while staying inside ``[lower, upper]`` (unchanged where no shift fits)."""
    q = np.asarray(q, dtype=float).copy()
    for i in range(len(q)):
        best = q[i]
        for k in (-2, -1, 0, 1, 2):
            c = q[i] + k * TWO_PI
            if lower[i] <= c <= upper[i] and abs(c - ref[i]) < abs(best - ref[i]):
                best = c
        q[i] = best
    return q


def task_line(arm, q0, q1, n: int = 24) -> np.ndarray:
    """Joint points ``[n, 4]`` from ``q0`` to ``q1`` with the tip on the straight line and
    the heading angle interpolated linearly (closed-form IK; joint interpolation where the
    IK fails or would jump branch)."""
    q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
    p0, p1 = arm.tip_rz(q0), arm.tip_rz(q1)
    h0, h1 = float(arm.heading_angle(q0)), float(arm.heading_angle(q1))
    qs, near = [q0], q0
    for f in np.linspace(0.0, 1.0, n)[1:-1]:
        p = p0 + f * (p1 - p0)
        try:
            qk = arm.ik(p[0], p[1], h0 + f * (h1 - h0), q0[0] + f * (q1[0] - q0[0]),
                        True, near=near)
        except ValueError:
            qk = q0 + f * (q1 - q0)
        if np.max(np.abs(qk - near)) > 0.5:
            qk = q0 + f * (q1 - q0)
        qs.append(qk)
        near = qk
    qs.append(q1)
    return np.array(qs)


class PathFollower:
    """State-feedback path following: the action depends on the joints (and the progress
    index), not on a clock, so that a learner can imitate it and it can label any state.

    Each call finds the path point nearest to ``q`` in a forward window from the last one
    (progress is monotone), and commands ``speed(s) * dq/ds + kp * (q_path - q)``: the
    path tangent at a cruise speed ``frac`` (fastest joint at ``frac * vmax``), slowed
    to ``floor`` near the start and near the ``slow`` arc positions (by ``ramp`` s of
    arc), plus a proportional pull back onto the path.
    """

    def __init__(self, qs, vmax, frac: float = 0.75, kp: float = 4.0, ramp: float = 0.3,
                 floor: float = 0.2, slow: tuple[float, ...] = (), window: float = 0.6,
                 spacing: float = 0.004):
        qs = np.asarray(qs, dtype=float)
        self.vmax = np.asarray(vmax, dtype=float)
        step = np.max(np.abs(np.diff(qs, axis=0)) / self.vmax, axis=1)
        s = np.concatenate([[0.0], np.cumsum(step)])
        # resample uniformly in arc so the nearest point is always within spacing / 2
        n = max(int(np.ceil(s[-1] / spacing)) + 1, 2)
        self.s = np.linspace(0.0, float(s[-1]), n)
        self.qs = np.stack([np.interp(self.s, s, qs[:, j]) for j in range(qs.shape[1])], axis=1)
        self.length = float(self.s[-1])
        self.frac, self.kp, self.ramp, self.floor = float(frac), float(kp), float(ramp), float(floor)
        self.slow = (0.0, *(float(v) for v in slow))
        self.window = float(window)
        self.i = 0

    def locate(self, q, full: bool = False) -> int:
        """Move the progress index to the point nearest ``q`` (forward window, or the
        whole path when ``full``)."""
        q = np.asarray(q, dtype=float)
        if full:
            lo, hi = 0, len(self.qs)
        else:
            lo = self.i
            hi = int(np.searchsorted(self.s, self.s[lo] + self.window, side="right")) + 1
            hi = min(max(hi, lo + 2), len(self.qs))
        d = np.sum(((self.qs[lo:hi] - q) / self.vmax) ** 2, axis=1)
        self.i = lo + int(np.argmin(d))
        return self.i

    @property
    def done(self) -> bool:
        return self.i >= len(self.qs) - 1

    @property
    def progress(self) -> float:
        """Arc position of the progress index (s at full speed)."""
        return float(self.s[self.i])

    def speed(self, sv: float) -> float:
        f = min(abs(sv - c) for c in self.slow) / self.ramp if self.ramp > 0 else 1.0
        return self.frac * min(1.0, self.floor + f)

    def action(self, q) -> np.ndarray:
        """The normalised action at joints ``q`` (advances the progress index)."""
        q = np.asarray(q, dtype=float)
        i = min(self.locate(q), len(self.qs) - 2)
        ds = self.s[i + 1] - self.s[i]
        tangent = (self.qs[i + 1] - self.qs[i]) / ds if ds > 0 else np.zeros(4)
        v = self.speed(self.s[i]) * tangent + self.kp * (self.qs[i] - q)
        return np.clip(v / self.vmax, -1.0, 1.0).astype(np.float32)


def lift_action(arm, q, vmax, direction=(0.0, 1.0), heading_rate: float = 0.0,
                frac: float = 0.6) -> np.ndarray:
    """Joint velocities that move the tip along the in-plane unit ``direction`` (r, z)
    while the heading angle changes by ``heading_rate`` rad per metre of tip travel,
    scaled so the fastest joint runs at ``frac * vmax``; normalised by ``vmax``. The
    swing is held."""
    q = np.asarray(q, dtype=float)
    _, jac = arm.point_rz_jacobian(q, arm.tip)  # [2, 4]; heading angle = off - (q2+q3+q4)
    a = np.vstack([jac[:, 1:], -np.ones((1, 3))])
    rhs = np.array([direction[0], direction[1], heading_rate])
    try:
        w = np.linalg.solve(a, rhs)
    except np.linalg.LinAlgError:
        w = np.linalg.lstsq(a, rhs, rcond=None)[0]
    vm = np.asarray(vmax, dtype=float)
    qd = np.concatenate([[0.0], w])
    peak = float(np.max(np.abs(qd) / vm))
    if peak > 0:
        qd *= frac / peak
    return np.clip(qd / vm, -1.0, 1.0).astype(np.float32)
