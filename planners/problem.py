"""The one-stage trajectory optimization problem: decision vector, samples, constraints.

Decision vector ``x = [Q (n+1 waypoints x 3 joints: boom, stick, bucket), dt (n)]``;
the swing is held at the digging plane's angle through the entry point (the paper's
digs are planar). Samples sit at fixed fractions of each segment, so every sampled
quantity is smooth in ``x`` and all Jacobians are exact (chain rule through the spline
weights, the closed-form planar arm, the shared rule and swept-volume functions).
Constraints are returned in SciPy's ``c(x) >= 0`` convention, scaled to O(1).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from excav_gym.config import RuleConfig
from excav_gym.planar_arm import PlanarArm
from excav_gym.plane import DigPlane
from excav_gym.rules import (
    DigSamples,
    evaluate_rules,
    path_translation_matrix,
    path_translations,
)
from excav_gym.swept_volume import swept_volume
from excav_gym.terrain import Heightmap
from planners.spline import fractions_uniform, spline_weights_at_fractions

NJ = 3  # boom, stick, bucket


@dataclass(frozen=True)
class Layout:
    """Index layout of the decision vector for ``n`` segments."""

    n: int

    @property
    def n_q(self) -> int:
        return (self.n + 1) * NJ

    @property
    def nx(self) -> int:
        return self.n_q + self.n

    @property
    def dt_slice(self) -> slice:
        return slice(self.n_q, self.nx)

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return x[: self.n_q].reshape(self.n + 1, NJ), x[self.n_q :]

    def join(self, q: np.ndarray, dt: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(q, float).ravel(), np.asarray(dt, float)])


@dataclass(frozen=True)
class Setting:
    """Everything fixed during one solve (terrain, plane, limits, margins)."""

    arm: PlanarArm
    terrain: Heightmap
    plane: DigPlane
    r_start: float
    kbf: tuple[float, float]
    bucket_width: float
    bucket_volume: float
    vmax: float
    amax: float
    rules: RuleConfig
    q_lower: np.ndarray
    q_upper: np.ndarray
    n_slices: int = 5
    start_tol: float = 0.005
    kbf_margin: float = 0.02
    limit_margin: float = 0.97
    aggregate_limits: str = "all"  # "all" | "segment" | "none" (one row per sample)

    @property
    def swing(self) -> float:
        return self.plane.swing


def _linear_jac(w: np.ndarray, dw: np.ndarray, q: np.ndarray, layout: Layout) -> np.ndarray:
    """d(W @ Q)/dx ``[k, 3, nx]`` for weights ``w [k, n+1]`` and ``dw [n, k, n+1]``."""
    k = w.shape[0]
    out = np.zeros((k, NJ, layout.nx))
    for c in range(NJ):
        out[:, c, c : layout.n_q : NJ] = w
    out[:, :, layout.dt_slice] = np.einsum("lkj,jc->kcl", dw, q)
    return out


END_TAU = 0.02
"""Fraction of the first/last segment of the extra samples next to both ends."""

KS_RHO = 60.0
"""Sharpness of the Kreisselmeier-Steinhauser aggregation of long constraint groups."""


def ks_min(c: np.ndarray, jac: np.ndarray, rho: float = KS_RHO) -> tuple[np.ndarray, np.ndarray]:
    """Smooth lower bound of ``min(c)`` (KS function) and its gradient: ``[1]``, ``[1, nx]``.

    ``ks <= min(c)``, so ``ks >= 0`` implies every ``c_i >= 0``.
    """
    cmin = float(np.min(c))
    e = np.exp(-rho * (c - cmin))
    s = float(e.sum())
    val = cmin - np.log(s) / rho
    w = e / s
    return np.array([val]), (w @ jac)[None, :]


class Evaluation:
    """All sampled quantities at one decision vector, with exact derivatives (lazy)."""

    def __init__(self, x: np.ndarray, layout: Layout, setting: Setting, seg, tau) -> None:
        self.x = np.asarray(x, dtype=float)
        self.layout = layout
        self.s = setting
        self.Q, self.dt = layout.split(self.x)
        self.w = spline_weights_at_fractions(self.dt, seg, tau, derivatives=True)
        self.q = self.w.pos @ self.Q  # [m, 3]
        self.q_x = _linear_jac(self.w.pos, self.w.dpos, self.Q, layout)
        self.q4 = np.concatenate([np.full((len(self.q), 1), setting.swing), self.q], axis=1)

    @property
    def m(self) -> int:
        return len(self.q)

    # ----------------------------------------------------------------- kinematics
    @cached_property
    def tip(self) -> tuple[np.ndarray, np.ndarray]:
        """Tip ``(r, z) [m, 2]`` and its derivative ``[m, 2, nx]``."""
        p, j = self.s.arm.point_rz_jacobian(self.q4, self.s.arm.tip)
        return p, np.einsum("mab,mbx->max", j[:, :, 1:], self.q_x)

    @cached_property
    def heading(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit heading ``[m, 2]`` and its derivative ``[m, 2, nx]``."""
        ang = self.s.arm.heading_angle(self.q4)
        h = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
        ang_x = -self.q_x.sum(axis=1)  # [m, nx]
        perp = np.stack([-h[:, 1], h[:, 0]], axis=-1)
        return h, perp[:, :, None] * ang_x[:, None, :]

    @cached_property
    def surface(self) -> tuple[np.ndarray, np.ndarray]:
        r = self.tip[0][:, 0]
        return self.s.terrain.profile(self.s.plane, r)

    @cached_property
    def samples(self) -> DigSamples:
        p = self.tip[0]
        z, slope = self.surface
        return DigSamples(p, path_translations(p), self.heading[0], z, slope)

    # ----------------------------------------------------------------- constraints
    def rule_constraints(self) -> tuple[np.ndarray, np.ndarray]:
        """All eight rules' margins as ``c = -g >= 0`` and their Jacobian."""
        p_x = self.tip[1]
        t_x = np.einsum("ij,jcx->icx", path_translation_matrix(self.m), p_x)
        h_x = self.heading[1]
        res = evaluate_rules(self.samples, self.s.rules, jac=True)
        nx = self.layout.nx
        px, tx, hx = p_x.reshape(-1, nx), t_x.reshape(-1, nx), h_x.reshape(-1, nx)
        cs, js = [], []
        for r in res.values():
            c = -r.g
            k = len(c)
            j = -(r.dp.reshape(k, -1) @ px + r.dt.reshape(k, -1) @ tx + r.dh.reshape(k, -1) @ hx)
            cs.append(c)
            js.append(j)
        return np.concatenate(cs), np.concatenate(js)

    def kbf(self) -> tuple[float, np.ndarray]:
        """Fill factor on the samples and its gradient ``[nx]``."""
        p, p_x = self.tip
        tips = self.s.plane.to_world(p)
        sv = swept_volume(
            tips, self.s.plane.normal, self.s.terrain, self.s.bucket_width, self.s.n_slices, True
        )
        d = self.s.plane.direction
        g_rz = np.stack([sv.grad[:, 0] * d[0] + sv.grad[:, 1] * d[1], sv.grad[:, 2]], axis=-1)
        k = sv.volume / self.s.bucket_volume
        return k, np.einsum("mc,mcx->x", g_rz, p_x) / self.s.bucket_volume

    def kbf_constraints(self) -> tuple[np.ndarray, np.ndarray]:
        k, kx = self.kbf()
        lo, hi = self.s.kbf
        mlo = lo + self.s.kbf_margin * max(hi - lo, 0.05 * lo)
        mhi = hi - self.s.kbf_margin * max(hi - lo, 0.05 * lo)
        if mhi < mlo:
            mlo = mhi = 0.5 * (lo + hi)
        return np.array([k - mlo, mhi - k]), np.stack([kx, -kx])

    def start_constraints(self) -> tuple[np.ndarray, np.ndarray]:
        """First tip abscissa within ``start_tol`` of the requested entry point (scaled /cm)."""
        p, p_x = self.tip
        e = (p[0, 0] - self.s.r_start) / 0.01
        tol = self.s.start_tol / 0.01
        return np.array([tol - e, tol + e]), np.stack([-p_x[0, 0] / 0.01, p_x[0, 0] / 0.01])

    def limit_constraints(self) -> tuple[np.ndarray, np.ndarray]:
        """Sampled joint velocity and acceleration within the (margined) caps, scaled to 1."""
        w, layout = self.w, self.layout
        v = w.vel @ self.Q
        v_x = _linear_jac(w.vel, w.dvel, self.Q, layout)
        a = w.acc @ self.Q
        a_x = _linear_jac(w.acc, w.dacc, self.Q, layout)
        vm = self.s.vmax * self.s.limit_margin
        am = self.s.amax * self.s.limit_margin
        cs, js = [], []
        for val, der, cap in ((v, v_x, vm), (a, a_x, am)):
            for sign in (1.0, -1.0):
                c = (1 - sign * val / cap).T  # [3, m]
                j = (-sign * der / cap).transpose(1, 0, 2)  # [3, m, nx]
                for jn in range(NJ):
                    for rows in self._limit_groups():
                        ck, jk = ks_min(c[jn, rows], j[jn, rows])
                        cs.append(ck)
                        js.append(jk)
        return np.concatenate(cs), np.concatenate(js)

    def _limit_groups(self) -> list[np.ndarray]:
        """Sample groups whose limit margins are aggregated into one KS constraint."""
        mode = self.s.aggregate_limits
        if mode == "all":
            return [np.arange(self.m)]
        if mode == "segment":
            seg = self.w.seg
            return [np.flatnonzero(seg == i) for i in range(self.layout.n)]
        return [np.array([i]) for i in range(self.m)]

    def clearance_constraints(self) -> tuple[np.ndarray, np.ndarray]:
        """Arm points above the terrain by their radius (scaled: 10 per m)."""
        pts = self.s.arm.points
        p, jac = self.s.arm.points_rz_jacobian(self.q4, pts)  # [P, m, 2], [P, m, 2, 4]
        z, slope = self.s.terrain.profile(self.s.plane, p[..., 0])
        radius = np.array([pt.radius for pt in pts])[:, None]
        gap = 10.0 * (p[..., 1] - z - radius)  # [P, m]
        # d gap / dq (active boom/stick/bucket), then through the spline weights
        dgap_dq = 10.0 * (jac[..., 1, 1:] - slope[..., None] * jac[..., 0, 1:])  # [P, m, 3]
        dgap_dx = np.einsum("pmc,mcx->pmx", dgap_dq, self.q_x)
        cs, js = [], []
        for i in range(len(pts)):
            c, j = ks_min(gap[i], dgap_dx[i])
            cs.append(c)
            js.append(j)
        return np.concatenate(cs), np.concatenate(js)

    GROUPS = ("rules", "kbf", "start", "limits", "clearance")

    def constraints(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return {
            "rules": self.rule_constraints(),
            "kbf": self.kbf_constraints(),
            "start": self.start_constraints(),
            "limits": self.limit_constraints(),
            "clearance": self.clearance_constraints(),
        }


class Problem:
    """Caches one :class:`Evaluation` per decision vector for SciPy's callbacks."""

    def __init__(self, layout: Layout, setting: Setting, per_segment: int) -> None:
        self.layout = layout
        self.setting = setting
        seg, tau = fractions_uniform(layout.n, per_segment)
        # two extra samples right after the start and before the end, so the entry and
        # exit translations (rules 2, 3) are the near-limit directions a dense check sees
        n = layout.n
        self.seg = np.concatenate([seg[:1], [0], seg[1:-1], [n - 1], seg[-1:]])
        self.tau = np.concatenate([tau[:1], [END_TAU], tau[1:-1], [1.0 - END_TAU], tau[-1:]])
        self._ev: Evaluation | None = None
        self._cons: tuple[np.ndarray, np.ndarray] | None = None
        self.n_evals = 0

    def evaluate(self, x: np.ndarray) -> Evaluation:
        x = np.asarray(x, dtype=float)
        if self._ev is None or not np.array_equal(self._ev.x, x):
            self._ev = Evaluation(x.copy(), self.layout, self.setting, self.seg, self.tau)
            self._cons = None
            self.n_evals += 1
        return self._ev

    def inequalities(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ev = self.evaluate(x)
        if self._cons is None:
            parts = ev.constraints()
            self._cons = (
                np.concatenate([c for c, _ in parts.values()]),
                np.concatenate([j for _, j in parts.values()]),
            )
        return self._cons
