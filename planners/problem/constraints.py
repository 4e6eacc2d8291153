"""Every constraint of the planning problem, written once as a margin function.

A :class:`Constraint` has one margin function, ``margins(samples, setting, scaled)``:
margins ``c >= 0`` (satisfied) of the samples and, when the samples carry derivatives
(:class:`~planners.problem.samples.Evaluation`), their Jacobian ``dc/dx`` -- like the
constraint objects of toppra, which expose their parameters along a path. Both users
call that function:

* the optimizer, through :meth:`Constraint.rows`: the margins scaled to O(1) for SLSQP
  (``scaled=True``), long groups aggregated by a smooth minimum (:func:`ks_min`), on the
  optimizer's samples and its :func:`~planners.problem.setting.make_setting` margins;
* the dense check, through :meth:`Constraint.violation`: ``max(0, -min(c))`` in natural
  units on the dense samples, with the margins of
  :func:`~planners.problem.setting.check_setting` (none).

The eight rules are :data:`excav_gym.rules.RULES` (margins ``g <= 0`` with Jacobians with
respect to the sampled tip, translation and heading); here ``c = -g``. :data:`CONSTRAINTS`
lists every constraint in the order of the optimizer's rows and of the dense check's
violations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from excav_gym.rules import RULE_INPUTS, RULE_LOCALITY, RULES, WEIGHTED_RULES
from planners.problem.layout import NJ
from planners.problem.samples import Samples
from planners.problem.setting import Setting

RULE_TOL = 1e-6
"""Dense-check tolerance on a violation in natural units (rules, K_bf, m, rad)."""
LIMIT_RTOL = 1e-3
"""Dense-check tolerance on a joint velocity or acceleration, relative to the limit."""

KS_RHO = 60.0
"""Sharpness of the Kreisselmeier-Steinhauser aggregation of long constraint groups."""


def ks_min(c: np.ndarray, jac: np.ndarray, rho: float = KS_RHO) -> tuple[np.ndarray, np.ndarray]:
    """Smooth lower bound of ``min(c)`` (KS function) and its gradient: ``[1]``, ``[1, nx]``.

    ``ks = min(c) - log(sum(exp(-rho (c - min(c))))) / rho <= min(c)``, so ``ks >= 0``
    implies every ``c_i >= 0``; one group of :func:`ks_min_blocks`.
    """
    c = np.asarray(c, dtype=float)
    return ks_min_blocks(c[None], np.asarray(jac, dtype=float)[None], np.array([0]), rho)


def ks_min_blocks(
    c: np.ndarray, jac: np.ndarray, starts: np.ndarray, rho: float = KS_RHO
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`ks_min` of many contiguous groups at once: ``[B * G]``, ``[B * G, nx]``.

    ``c [B, m]`` and ``jac [B, m, nx]`` hold ``B`` blocks of ``m`` margins; ``starts [G]``
    (increasing, from 0) cut each block into ``G`` contiguous groups. Rows are block-major
    (block 0's groups first), as a loop over blocks and then groups would give them.
    """
    b, m = c.shape
    flat_starts = (np.arange(b)[:, None] * m + np.asarray(starts)[None, :]).ravel()
    sizes = np.diff(np.append(flat_starts, b * m))
    cf = c.ravel()
    cmin = np.minimum.reduceat(cf, flat_starts)
    e = np.exp(-rho * (cf - np.repeat(cmin, sizes)))
    total = np.add.reduceat(e, flat_starts)
    val = cmin - np.log(total) / rho
    w = e / np.repeat(total, sizes)
    grad = np.add.reduceat(w[:, None] * jac.reshape(b * m, -1), flat_starts, axis=0)
    return val, grad


def group_starts(groups: list[np.ndarray], m: int) -> np.ndarray:
    """First index of each group, after checking that the groups cut ``0..m-1`` in order."""
    if not np.array_equal(np.concatenate(groups), np.arange(m)):
        raise ValueError("sample groups must be contiguous and cover every sample in order")
    return np.array([g[0] for g in groups])


@dataclass(frozen=True)
class Margins:
    """Margins ``value [k]`` (>= 0 satisfied) and ``jac [k, nx]`` (``None`` without derivatives)."""

    value: np.ndarray
    jac: np.ndarray | None = None


class Constraint:
    """One constraint: a margin function shared by the optimizer and the dense check.

    ``name``: its key in the dense check's violations; ``tol``: the violation the dense
    check tolerates; ``in_optimizer``: False where the optimizer enforces it otherwise
    (variable bounds).
    """

    name: str
    tol: float = RULE_TOL
    in_optimizer: bool = True

    def margins(self, s: Samples, setting: Setting, scaled: bool = False) -> Margins:
        """Margins ``c >= 0`` in natural units, or in the optimizer's units if ``scaled``."""
        raise NotImplementedError

    def rows(self, s: Samples, setting: Setting) -> tuple[np.ndarray, np.ndarray]:
        """The optimizer's rows ``c(x) >= 0`` and ``dc/dx`` (scaled margins)."""
        m = self.margins(s, setting, scaled=True)
        return m.value, m.jac

    def violation(self, s: Samples, setting: Setting) -> float:
        """The dense check's violation ``max(0, -min(c))`` (natural units; 0: satisfied)."""
        c = self.margins(s, setting).value
        return float(max(0.0, -np.min(c))) if c.size else 0.0

    def sample_margins(self, s: Samples, setting: Setting) -> np.ndarray | None:
        """The worst margin touching each sample ``[m]`` (natural units), or ``None`` where
        the constraint has no place along the path (end conditions, the fill factor)."""
        return None


def _worst_per_sample(c: np.ndarray, m: int) -> np.ndarray:
    """``c`` laid out as ``[..., m]`` (sample last) -> the minimum over the rest ``[m]``."""
    return c.reshape(-1, m).min(axis=0)


TYPICAL_PATH = 0.3
"""A dig's typical tip path (m): :func:`translation_scale` divides it among the samples."""


def translation_scale(m: int) -> float:
    """A typical translation (m) between ``m`` optimizer samples of a dig."""
    return TYPICAL_PATH / max(m - 1, 1)


class Rule(Constraint):
    """One of the eight excavation rules: ``c = -g`` of :data:`excav_gym.rules.RULES`."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.fn = RULES[name]
        self.weighted = WEIGHTED_RULES.get(name)
        self.inputs = tuple("pth".index(v) for v in RULE_INPUTS[name])

    def margins(self, s: Samples, setting: Setting, scaled: bool = False) -> Margins:
        r = self.fn(s.dig, setting.rules, s.jac)
        if not s.jac:
            return Margins(-r.g)
        return self._chain(r, s)

    def rows(self, s: Samples, setting: Setting) -> tuple[np.ndarray, np.ndarray]:
        """The optimizer's rows: with ``setting.weighted_rules``, the norm-weighted margins
        where the rule has them (:data:`excav_gym.rules.WEIGHTED_RULES`, divided by
        :func:`translation_scale` to O(1)); else the rule's own."""
        if not setting.weighted_rules or self.weighted is None or not s.jac:
            return super().rows(s, setting)
        fn, power = self.weighted
        m = self._chain(fn(s.dig, setting.rules, True), s)
        f = translation_scale(s.dig.m) ** -power
        return f * m.value, f * m.jac

    def _chain(self, r, s: Samples) -> Margins:
        wrt = s.dig_jacobians  # d p, d t, d h / dx
        parts = (r.dp, r.dt, r.dh)
        k = len(r.g)
        j = sum(parts[i].reshape(k, -1) @ wrt[i] for i in self.inputs)  # the others are zero
        return Margins(-r.g, -j)

    def sample_margins(self, s: Samples, setting: Setting) -> np.ndarray | None:
        loc = RULE_LOCALITY[self.name]
        if loc == "ends":
            return None
        c = -self.fn(s.dig, setting.rules, False).g
        if loc == "sample":
            return c
        pad = np.full(1, np.inf)  # a pair margin touches both of its samples
        return np.minimum(np.concatenate([c, pad]), np.concatenate([pad, c]))


class FillFactor(Constraint):
    """``K_bf`` of the swept volume (plus ``setting.kbf_bias``) inside the band, shrunk by
    ``setting.kbf_margin``: ``c = [K - lo, hi - K]`` (dimensionless)."""

    name = "kbf"

    def margins(self, s: Samples, setting: Setting, scaled: bool = False) -> Margins:
        k, kx = s.fill_factor
        lo, hi = setting.kbf
        mlo = lo + setting.kbf_margin * max(hi - lo, 0.05 * lo)
        mhi = hi - setting.kbf_margin * max(hi - lo, 0.05 * lo)
        if mhi < mlo:
            mlo = mhi = 0.5 * (lo + hi)
        k = k + setting.kbf_bias
        return Margins(np.array([k - mlo, mhi - k]), None if kx is None else np.stack([kx, -kx]))


class EntryPoint(Constraint):
    """The first tip abscissa within ``start_tol`` of the entry point:
    ``c = [tol - e, tol + e]`` with ``e = r_0 - r_start`` (m; scaled: cm)."""

    name = "start"
    unit = 0.01
    """Optimizer unit (m)."""

    def margins(self, s: Samples, setting: Setting, scaled: bool = False) -> Margins:
        u = self.unit if scaled else 1.0
        p, p_x = s.tip
        e = (p[0, 0] - setting.r_start) / u
        tol = setting.start_tol / u
        jac = None if p_x is None else np.stack([-p_x[0, 0] / u, p_x[0, 0] / u])
        return Margins(np.array([tol - e, tol + e]), jac)


class JointRate(Constraint):
    """Joint velocities (``order`` 1) or accelerations (2) within the caps scaled by
    ``setting.limit_margin``: ``c = 1 -+ v / cap`` (relative, per sign, joint and sample).

    The optimizer's rows: one smooth minimum (:func:`ks_min`) per sign, joint and sample
    group (``setting.aggregate_limits``).
    """

    tol = LIMIT_RTOL

    def __init__(self, name: str, order: int) -> None:
        self.name = name
        self.order = order

    def _cap(self, setting: Setting) -> float:
        return (setting.vmax if self.order == 1 else setting.amax) * setting.limit_margin

    def margins(self, s: Samples, setting: Setting, scaled: bool = False) -> Margins:
        val, der = s.joints(self.order)
        cap = self._cap(setting)
        c = np.stack([(1 - sign * val / cap).T for sign in (1.0, -1.0)])  # [2, 3, m]
        if der is None:
            return Margins(c.ravel())
        j = np.stack([(-sign * der / cap).transpose(1, 0, 2) for sign in (1.0, -1.0)])
        return Margins(c.ravel(), j.reshape(-1, der.shape[-1]))

    def sample_margins(self, s: Samples, setting: Setting) -> np.ndarray | None:
        val = s.joints(self.order)[0]
        return _worst_per_sample(self.margins(s, setting).value, len(val))

    def rows(self, s: Samples, setting: Setting) -> tuple[np.ndarray, np.ndarray]:
        m = self.margins(s, setting, scaled=True)
        c = m.value.reshape(2, NJ, -1)
        j = m.jac.reshape(2, NJ, c.shape[-1], -1)
        groups = s.limit_groups()
        nx = j.shape[-1]
        if all(g.size == 1 for g in groups):  # one row per sample: KS of one value is itself
            idx = np.concatenate(groups)
            return c[:, :, idx].reshape(-1), j[:, :, idx].reshape(-1, nx)
        m_s = c.shape[-1]
        return ks_min_blocks(c.reshape(2 * NJ, m_s), j.reshape(2 * NJ, m_s, nx),
                             group_starts(groups, m_s))


class JointPositions(Constraint):
    """Boom, stick and bucket within their limits: ``c = [q - lower, upper - q]`` (rad).

    The optimizer bounds the waypoints instead (the spline stays close to them).
    """

    name = "positions"
    in_optimizer = False

    def margins(self, s: Samples, setting: Setting, scaled: bool = False) -> Margins:
        q, q_x = s.joints(0)
        c = np.concatenate([(q - setting.q_lower).ravel(), (setting.q_upper - q).ravel()])
        jac = None if q_x is None else np.concatenate(
            [q_x.reshape(-1, q_x.shape[-1]), -q_x.reshape(-1, q_x.shape[-1])]
        )
        return Margins(c, jac)


class Clearance(Constraint):
    """Every arm point above the terrain by its radius: ``c = z - H(r) - radius``
    (m; scaled: dm). The optimizer's rows: one smooth minimum per point."""

    name = "clearance"
    scale = 10.0
    """Optimizer units per m."""

    def margins(self, s: Samples, setting: Setting, scaled: bool = False) -> Margins:
        f = self.scale if scaled else 1.0
        p, z, slope, p_q = s.arm_points  # [P, m, 2], [P, m], [P, m], [P, m, 2, 3]
        radius = np.array([pt.radius for pt in setting.arm.points])[:, None]
        gap = f * (p[..., 1] - z - radius)  # [P, m]
        if p_q is None:
            return Margins(gap.ravel())
        # d gap / dq (boom, stick, bucket), then through the spline weights
        dgap_dq = f * (p_q[..., 1, :] - slope[..., None] * p_q[..., 0, :])  # [P, m, 3]
        dgap_dx = np.matmul(dgap_dq[:, :, None, :], s.q_x[None])[:, :, 0]  # [P, m, nx]
        return Margins(gap.ravel(), dgap_dx.reshape(-1, dgap_dx.shape[-1]))

    def sample_margins(self, s: Samples, setting: Setting) -> np.ndarray | None:
        m = s.arm_points[0].shape[1]
        return _worst_per_sample(self.margins(s, setting).value, m)

    def rows(self, s: Samples, setting: Setting) -> tuple[np.ndarray, np.ndarray]:
        m = self.margins(s, setting, scaled=True)
        n_pts = len(setting.arm.points)
        gap = m.value.reshape(n_pts, -1)
        jac = m.jac.reshape(n_pts, gap.shape[1], -1)
        return ks_min_blocks(gap, jac, np.array([0]))


class InSoil(Constraint):
    """The tip below the surface between the two ends: ``c = depth - soil_margin`` for
    every sample but the first and the last (m; scaled: cm). The optimizer's
    ``soil_margin`` (:data:`~planners.problem.setting.OPT_SOIL_MARGIN`) is deeper than the
    environments' "in the soil" depth (``RuleConfig.below_surface_eps``); the dense check
    asks for ``depth >= 0`` (samples next to a rest-to-rest end lie within 0.1 mm of it).

    The paper's rules 1-4 are meant to keep the path under the surface ("roughly
    concave"), but they do not force it: a path may leave the soil early and skim or fly
    back to its end point on the surface, where rules 5-7 no longer see it. Executed, that
    is an early exit (rule 3 and 7 judged there) and a second entry (rules 2, 5, 6). The
    optimizer's row: one smooth minimum over the interior samples. A rest-to-rest spline
    creeps into its end, so the end itself lies at or below the surface (within rule 1's
    band). Tried and dropped: letting the floor rise to rule 1's band over the last 5 mm
    of path. The plans then crept the last few millimetres above the surface for ~20 %
    of their duration while the bucket turned up, and the expert's executed rule-7 cost
    came back (0.11 per episode against 0.00 on 10 flat tasks).
    """

    name = "in_soil"
    unit = 0.01
    """Optimizer unit (m)."""

    def margins(self, s: Samples, setting: Setting, scaled: bool = False) -> Margins:
        u = self.unit if scaled else 1.0
        dig = s.dig
        c = (dig.depth[1:-1] - setting.soil_margin) / u
        p_x = s.tip[1]
        if p_x is None:
            return Margins(c)
        jac = (dig.surface_slope[1:-1, None] * p_x[1:-1, 0] - p_x[1:-1, 1]) / u
        return Margins(c, jac)

    def rows(self, s: Samples, setting: Setting) -> tuple[np.ndarray, np.ndarray]:
        m = self.margins(s, setting, scaled=True)
        return ks_min(m.value, m.jac)

    def sample_margins(self, s: Samples, setting: Setting) -> np.ndarray | None:
        c = self.margins(s, setting).value
        return np.concatenate([[np.inf], c, [np.inf]])


CONSTRAINTS: tuple[Constraint, ...] = (
    *(Rule(name) for name in RULES),
    FillFactor(),
    EntryPoint(),
    JointRate("velocity", 1),
    JointRate("acceleration", 2),
    JointPositions(),
    Clearance(),
    InSoil(),
)
"""Every constraint, in the order of the optimizer's rows and the dense check's keys."""

TOLERANCES: dict[str, float] = {c.name: c.tol for c in CONSTRAINTS}
"""Dense-check tolerance per constraint name."""
