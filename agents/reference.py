"""Joint reference trajectories the planner expert tracks (pure numpy, no env, no planner).

A :class:`Reference` answers ``at(t) -> (q, qd)`` for the four active joints over
``[0, duration]`` (held at the end point afterwards). Two kinds:

* :class:`JointMove` - a smooth point-to-point move in joint space (cubic "smoothstep"
  profile: zero velocity at both ends), timed so that no joint exceeds ``frac * vmax``.
* :class:`RetimedPlan` - a planner trajectory (``PlanResult.sample``) played back
  uniformly faster or slower, so that its fastest joint runs at ``frac * vmax``. Uniform
  retiming leaves the tip path, and so every rule and ``K_bf``, unchanged.

:func:`track_action` turns a reference sample and the measured joints into a normalised
environment action: feed-forward velocity plus a proportional correction, divided by
``vmax`` and clipped into ``[-1, 1]``. :func:`lift_action` is the resolved-rate
controller that raises the tip while holding the heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

TWO_PI = 2.0 * math.pi


class Reference(Protocol):
    duration: float

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]: ...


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


@dataclass(frozen=True)
class JointMove:
    """Smoothstep move ``q0 -> q1`` (rad) lasting ``duration`` s."""

    q0: np.ndarray
    q1: np.ndarray
    duration: float

    @classmethod
    def timed(cls, q0, q1, vmax, frac: float = 0.6, min_duration: float = 0.3) -> JointMove:
        """The move with the peak joint speed (1.5x the mean of a smoothstep) at
        ``frac * vmax``."""
        q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
        span = np.max(np.abs(q1 - q0) / (frac * np.asarray(vmax, dtype=float)))
        return cls(q0, q1, max(1.5 * float(span), min_duration))

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        T = self.duration
        s = min(max(t / T, 0.0), 1.0)
        d = self.q1 - self.q0
        return self.q0 + d * (3 * s * s - 2 * s**3), d * (6 * s - 6 * s * s) / T


@dataclass(frozen=True)
class RetimedPlan:
    """A planner trajectory played ``speedup`` times faster (``t_plan = speedup * t``).

    ``sample(t_plan) -> (q6, qd6, qdd6)`` is ``PlanResult.sample``; ``shift`` (4,) is
    added to the active joints (multiples of 2 pi, to match the robot's wrapping).
    """

    sample: object
    plan_duration: float
    speedup: float
    shift: np.ndarray
    end: float | None = None

    @classmethod
    def timed(cls, result, vmax, frac: float = 0.7, shift=None, n: int = 400) -> RetimedPlan:
        t = np.linspace(0.0, result.duration, n)
        _, qd, _ = result.sample(t)
        peak = float(np.max(np.abs(qd[:, :4]) / np.asarray(vmax, dtype=float)))
        speedup = frac / max(peak, 1e-6)
        shift = np.zeros(4) if shift is None else np.asarray(shift, dtype=float)
        return cls(result.sample, float(result.duration), speedup, shift)

    def cut(self, end: float) -> RetimedPlan:
        """The same playback ending at plan time ``end`` (s) instead of the plan's end."""
        return RetimedPlan(self.sample, self.plan_duration, self.speedup, self.shift, end)

    @property
    def duration(self) -> float:
        end = self.plan_duration if self.end is None else self.end
        return end / self.speedup

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        tp = min(max(t * self.speedup, 0.0), self.plan_duration)
        q, qd, _ = self.sample(np.array([tp]))
        v = qd[0, :4] * self.speedup if tp < self.plan_duration else np.zeros(4)
        return q[0, :4] + self.shift, v

    def samples(self, n: int = 200) -> np.ndarray:
        """Active joints ``[n, 4]`` along the whole plan (shift applied)."""
        q, _, _ = self.sample(np.linspace(0.0, self.plan_duration, n))
        return q[:, :4] + self.shift


def track_action(q_ref, qd_ref, q, vmax, kp: float) -> np.ndarray:
    """``clip((qd_ref + kp * (q_ref - q)) / vmax, -1, 1)`` as float32 (4,)."""
    v = np.asarray(qd_ref, dtype=float) + kp * (np.asarray(q_ref, dtype=float) - q)
    return np.clip(v / np.asarray(vmax, dtype=float), -1.0, 1.0).astype(np.float32)


def lift_action(arm, q, vmax, direction=(0.0, 1.0), heading_rate: float = 0.0,
                frac: float = 0.6) -> np.ndarray:
    """Joint velocities that move the tip along the in-plane ``direction`` (unit, r/z)
    with the heading angle changing at ``heading_rate`` (rad/s, relative to the tip
    speed scale), scaled so the fastest joint runs at ``frac * vmax``; normalised by
    ``vmax``. The swing is held."""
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
