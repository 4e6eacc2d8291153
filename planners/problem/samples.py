"""Where a trajectory is sampled, and the sampled quantities the constraints read.

Two views expose the same quantities (the :class:`Samples` protocol) so that every
constraint of :mod:`planners.problem.constraints` is written once:

* :class:`Evaluation`: the optimizer's samples at fixed fractions of each segment of the
  mixed spline of a decision vector ``x``, with exact derivatives ``d/dx`` (chain rule
  through the spline weights and the closed-form planar arm);
* :class:`DenseSamples`: plain joint samples ``q, qd, qdd`` of any trajectory (the dense
  check of every method), without derivatives.

Frames: in-plane ``(r, z)`` (m) of the digging plane, ``r`` away from the robot; joints in
rad, rates per s. ``m`` samples, ``P`` arm points, ``nx`` decision entries.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property
from typing import Protocol

import numpy as np

from excav_gym.pairs import stack2
from excav_gym.rules import DigSamples, path_samples, path_translation_matrix, path_translations
from excav_gym.swept_volume import fill_factor, swept_volume
from planners.problem.layout import NJ, Layout
from planners.problem.setting import Setting
from planners.spline import FractionSampler, fractions_uniform

END_TAU = 0.02
"""Fraction of the first/last segment of the optimizer sample nearest to both ends."""

DENSE_SAMPLES = 241
"""Uniform time samples of the dense check (the paper's length measure uses them too)."""


MIN_TAU_GAP = 1e-3
"""Extra optimizer samples closer than this (fraction of a segment) to another are dropped
(two samples at one time would make a zero translation)."""


def optimizer_fractions(
    n: int, per_segment: int, extra: tuple[np.ndarray, np.ndarray] | None = None,
    end_taus: tuple[float, ...] = (END_TAU,),
) -> tuple[np.ndarray, np.ndarray]:
    """Segments ``seg [m]`` and fractions ``tau [m]`` of the optimizer's samples, in time order.

    ``per_segment`` uniform samples per segment, plus samples at fractions ``end_taus`` of
    the first segment and as far before the end (``Setting.end_taus``), so the entry and
    exit translations (rules 2, 3) are the near-limit directions a dense check sees, and so
    is the turn of the direction there (rule 4); plus
    ``extra = (seg, tau)`` where given (:mod:`planners.problem.refine`: where a dense check
    failed). Fractions within :data:`MIN_TAU_GAP` of one already there are dropped.
    """
    seg, tau = fractions_uniform(n, per_segment)
    ends = np.asarray(end_taus, dtype=float)
    e_seg = np.concatenate([np.zeros(ends.size, dtype=int), np.full(ends.size, n - 1)])
    e_tau = np.concatenate([ends, 1.0 - ends])
    if extra is not None and len(extra[0]):
        e_seg = np.concatenate([e_seg, np.asarray(extra[0], dtype=int)])
        e_tau = np.concatenate([e_tau, np.asarray(extra[1], dtype=float)])
    for s_new, t_new in zip(e_seg, e_tau, strict=True):
        if not np.any((seg == s_new) & (np.abs(tau - t_new) < MIN_TAU_GAP)):
            seg, tau = np.append(seg, s_new), np.append(tau, t_new)
    order = np.lexsort((tau, seg))
    return seg[order], tau[order]


def point_shifts(setting: Setting) -> np.ndarray:
    """Lateral offset (m, along the plane's normal) of each arm point's own plane from the
    digging plane ``[P]``: a link moves in the plane of its own lateral offset
    (:meth:`~excav_gym.planar_arm.PlanarArm.point_offset`), and the terrain a point must
    clear is the terrain under it there, not under the tip's plane (it differs beside a
    trench or on a side tilt)."""
    arm = setting.arm
    return np.array([arm.point_offset(pt) - setting.plane.offset for pt in arm.points])


def dense_times(duration: float) -> np.ndarray:
    """The dense check's :data:`DENSE_SAMPLES` uniform times over ``[0, duration]`` (s)."""
    return np.linspace(0.0, duration, DENSE_SAMPLES)


class Samples(Protocol):
    """What a constraint reads; ``None`` in place of every derivative without ``jac``."""

    jac: bool
    """Whether the derivatives with respect to the decision vector are available."""

    @property
    def dig(self) -> DigSamples:
        """Tip path, translations, headings and the surface under the tip."""

    @property
    def dig_jacobians(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """``d p / dx``, ``d t / dx``, ``d h / dx`` of :attr:`dig`, each ``[m * 2, nx]``."""

    @property
    def tip(self) -> tuple[np.ndarray, np.ndarray | None]:
        """Tip ``(r, z) [m, 2]`` (m) and ``d/dx [m, 2, nx]``."""

    @property
    def fill_factor(self) -> tuple[float, np.ndarray | None]:
        """Bucket fill factor of the swept volume and ``d/dx [nx]``."""

    @property
    def arm_points(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """Arm points ``(r, z) [P, m, 2]``, surface ``z [P, m]`` and slope ``[P, m]`` under
        them, and ``d (r, z) / d q [P, m, 2, 3]`` (boom, stick, bucket)."""

    @property
    def q_x(self) -> np.ndarray | None:
        """``d q / dx [m, 3, nx]``."""

    def joints(self, order: int) -> tuple[np.ndarray, np.ndarray | None]:
        """Joint positions (0), velocities (1) or accelerations (2) ``[m, 3]`` and ``d/dx``."""

    def limit_groups(self) -> list[np.ndarray]:
        """Sample groups whose joint-limit margins make one optimizer row each."""


def linear_jac(w: np.ndarray, dw: np.ndarray, q: np.ndarray, layout: Layout) -> np.ndarray:
    """d(W @ Q)/dx ``[k, 3, nx]`` for weights ``w [k, n+1]`` and ``dw [n, k, n+1]``."""
    k = w.shape[0]
    out = np.zeros((k, NJ, layout.nx))
    for c in range(NJ):
        out[:, c, c : layout.n_q : NJ] = w
    out[:, :, layout.dt_slice] = np.matmul(dw, q).transpose(1, 2, 0)  # [k, 3, n]
    return out


class Evaluation:
    """The optimizer's samples of decision vector ``x``, with exact derivatives (lazy).

    ``sampler``: the spline at the sample fractions (:func:`optimizer_fractions`).
    ``Q [n+1, 3]``, ``dt [n]``: the split ``x``; ``w``: spline weights at the samples;
    ``q [m, 3]`` and ``q_x [m, 3, nx]``: sampled joints and their derivatives.
    """

    jac = True

    def __init__(self, x: np.ndarray, layout: Layout, setting: Setting,
                 sampler: FractionSampler) -> None:
        self.x = np.asarray(x, dtype=float)
        self.layout = layout
        self.s = setting
        self.Q, self.dt = layout.split(self.x)
        self.w = sampler.weights(self.dt, derivatives=True)
        self.q = self.w.pos @ self.Q  # [m, 3]
        self.q_x = linear_jac(self.w.pos, self.w.dpos, self.Q, layout)
        self.q4 = np.concatenate([np.full((len(self.q), 1), setting.swing), self.q], axis=1)

    @property
    def m(self) -> int:
        return len(self.q)

    @cached_property
    def tip(self) -> tuple[np.ndarray, np.ndarray]:
        p, j = self.s.arm.point_rz_jacobian(self.q4, self.s.arm.tip)
        return p, np.matmul(j[:, :, 1:], self.q_x)  # [m, 2, nx]

    @cached_property
    def heading(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit heading ``[m, 2]`` and its derivative ``[m, 2, nx]``."""
        ang = self.s.arm.heading_angle(self.q4)
        h = stack2(np.cos(ang), np.sin(ang))
        ang_x = -self.q_x.sum(axis=1)  # [m, nx]
        perp = stack2(-h[:, 1], h[:, 0])
        return h, perp[:, :, None] * ang_x[:, None, :]

    @cached_property
    def surface(self) -> tuple[np.ndarray, np.ndarray]:
        """Terrain height and slope ``dH/dr`` under the tip, each ``[m]``."""
        return self.s.terrain.profile(self.s.plane, self.tip[0][:, 0])

    @cached_property
    def dig(self) -> DigSamples:
        p = self.tip[0]
        z, slope = self.surface
        return DigSamples(p, path_translations(p), self.heading[0], z, slope)

    @cached_property
    def dig_jacobians(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p_x = self.tip[1]
        t_x = path_translation_matrix(self.m) @ p_x.reshape(self.m, -1)
        nx = self.layout.nx
        return p_x.reshape(-1, nx), t_x.reshape(-1, nx), self.heading[1].reshape(-1, nx)

    @cached_property
    def fill_factor(self) -> tuple[float, np.ndarray]:
        p, p_x = self.tip
        tips = self.s.plane.to_world(p)
        sv = swept_volume(
            tips, self.s.plane.normal, self.s.terrain, self.s.bucket_width, self.s.n_slices, True
        )
        d = self.s.plane.direction
        g_rz = stack2(sv.grad[:, 0] * d[0] + sv.grad[:, 1] * d[1], sv.grad[:, 2])
        k = fill_factor(sv.volume, self.s.bucket_volume)
        return k, (g_rz.ravel() @ p_x.reshape(-1, p_x.shape[-1])) / self.s.bucket_volume

    @cached_property
    def arm_points(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        p, jac = self.s.arm.points_rz_jacobian(self.q4, self.s.arm.points)  # [P,m,2], [P,m,2,4]
        z, slope = self.s.terrain.profile(self.s.plane, p[..., 0], point_shifts(self.s)[:, None])
        return p, z, slope, jac[..., 1:]

    def joints(self, order: int) -> tuple[np.ndarray, np.ndarray]:
        if order == 0:
            return self.q, self.q_x
        w = self.w
        val, dval = ((w.vel, w.dvel), (w.acc, w.dacc))[order - 1]
        return val @ self.Q, linear_jac(val, dval, self.Q, self.layout)

    def limit_groups(self) -> list[np.ndarray]:
        return LIMIT_GROUPS[self.s.aggregate_limits](self)


LIMIT_GROUPS: dict[str, Callable[[Evaluation], list[np.ndarray]]] = {
    "all": lambda ev: [np.arange(ev.m)],
    "segment": lambda ev: [np.flatnonzero(ev.w.seg == i) for i in range(ev.layout.n)],
    "none": lambda ev: [np.array([i]) for i in range(ev.m)],
}
"""``Setting.aggregate_limits`` -> the optimizer's sample groups (one joint-limit row each)."""


class DenseSamples:
    """Plain samples ``q, qd, qdd [m, 3]`` (boom, stick, bucket) of a trajectory, in time
    order; no derivatives (``jac = False``)."""

    jac = False
    q_x = None
    dig_jacobians = None

    def __init__(self, setting: Setting, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> None:
        self.s = setting
        self._joints = (q, qd, qdd)
        self.q4 = np.concatenate([np.full((len(q), 1), setting.swing), q], axis=1)

    @cached_property
    def tip(self) -> tuple[np.ndarray, None]:
        return self.s.arm.tip_rz(self.q4), None

    @cached_property
    def dig(self) -> DigSamples:
        p = self.tip[0]
        z, slope = self.s.terrain.profile(self.s.plane, p[:, 0])
        return path_samples(p, self.s.arm.heading(self.q4), z, slope)

    @cached_property
    def tips_world(self) -> np.ndarray:
        """World tip positions ``[m, 3]`` (m)."""
        return self.s.plane.to_world(self.tip[0])

    @cached_property
    def fill_factor(self) -> tuple[float, None]:
        s = self.s
        vol = swept_volume(self.tips_world, s.plane.normal, s.terrain, s.bucket_width,
                           s.n_slices).volume
        return fill_factor(vol, s.bucket_volume), None

    @cached_property
    def arm_points(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, None]:
        arm, p, z, slope = self.s.arm, [], [], []
        for pt, shift in zip(arm.points, point_shifts(self.s), strict=True):
            pp = arm.point_rz(self.q4, pt)
            zz, ss = self.s.terrain.profile(self.s.plane, pp[:, 0], shift)
            p.append(pp)
            z.append(zz)
            slope.append(ss)
        return np.stack(p), np.stack(z), np.stack(slope), None

    def joints(self, order: int) -> tuple[np.ndarray, None]:
        return self._joints[order], None

    def limit_groups(self) -> list[np.ndarray]:
        return [np.arange(len(self.q4))]
