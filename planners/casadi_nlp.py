"""The one-stage problem built symbolically in CasADi and solved by IPOPT (the only
module importing ``casadi``).

The decision vector is the SLSQP backend's ``x = [Q (n+1 x 3 joints, rad), dt (n, s)]``
(:class:`planners.problem.Layout`) and the samples are the same fixed fractions of each
segment, so both backends solve the same problem. Here every sampled quantity is a CasADi
expression: the spline's coefficients solve the (dt-dependent) interpolation system, the
planar forward kinematics, the eight rule margins (a mirror of :mod:`excav_gym.rules`,
tested against it to 1e-12), the swept volume over a bilinear CasADi interpolant of the
terrain, the joint limits per sample, the clearance of the arm's points and the tip's
depth between the ends (:class:`planners.problem.constraints.InSoil`). IPOPT gets
exact first derivatives from algorithmic differentiation; the Hessian of the Lagrangian
is either exact (AD) or a limited-memory approximation.

Everything that changes between requests of the same shape (terrain heights, plane,
entry point, K_bf band, joint caps, fixed finish time) is an NLP *parameter*, so one
built solver serves every request with the same segment count, sampling, objective,
rules and terrain grid (cached per process): an expert that replans pays the build once.

Where this formulation differs from the SLSQP backend's (both are judged by the same
dense check): the tip translations of the rules are the tip velocity at each sample (the
tip jerk at both ends, where the spline starts and stops at rest: the limit direction of
a dense forward difference), not differences of neighbouring samples, which are tiny and
ill-conditioned next to the ends; rule 5's "below the surface" selection is a smooth gate
(:func:`_gate`) instead of a discontinuous mask; the swept volume's ``max(depth, 0)`` is
smoothed over ``SMOOTH_DEPTH``; joint limits are one row per sample (no KS aggregation).

Status (measured, see docs/design.md and the issue notes): IPOPT reaches the paper's
minimum-time region quickly but, with rule 5 in the problem, rarely meets its own
convergence test; ``solve`` then returns the best iterate that satisfied every
constraint of this NLP (tracked by an iteration callback), reported as not converged.
Without rule 5 the same NLP converges in 40-80 iterations. Experimental: ``--solver
ipopt``; SLSQP stays the default.

Tried on the paper's 12 time-objective conditions (2026-12-17, single start, seed 0; none
met IPOPT's own test on more than 1 of 12, so none was kept): the exact Hessian (reaches
T ~ 3.4 s by iteration ~25, then the multipliers and the regularisation blow up); rule 5 as
``margin <= relax(height above the surface)`` instead of the gate (9/12 dense-check
successes, all at the iteration cap); smooth continuous-time forms of rules 4, 5, 8
(turn rate ``cross(v, a) / |v|^2 <= 0``, heading rate ``sum(qdot) >= 0``): 4/12; one
duration with uniform intervals (``|d1| <= vmax h``, ``|d2| <= amax h^2``): 10/12 pairwise,
6/12 continuous; ``SMOOTH_DEPTH`` 10x wider, ``mu_strategy`` monotone, no NLP scaling:
6-10/12, all at the cap. Even with every rule removed (K_bf band, limits, clearance only)
the uniform-interval NLP needs 46-134 iterations with steps of norm up to 1e5, so the
swept-volume / limit part is itself badly conditioned for IPOPT, not only rule 5. A
length regulariser on the time objective (``+ w * sum |dq|^2``, w = 0.01 / 0.1) did not
help either (7-9/12, at the cap).

Where the trouble is (length objective, exact Hessian, 6 of the 12 conditions, constraint
groups switched off one at a time): only start + limits: 18-26 iterations; + K_bf: 15-19;
+ K_bf + clearance: 26-87; every group but rules 4 and 8: 24-39 and 5/6 pass the dense
check (rules 4 and 8 included); every group: at the 150 cap. With L-BFGS every case is 2-5x
slower. Rules 4 and 8 are the optimizer's pairwise rows ``cross(u_i, u_i+1) <= tol`` with a
strictly clockwise margin (``tol < 0``): on the straight stretches a short path wants, all
30 rows of each are active at once, more than the 27 variables, so the multipliers are not
unique (LICQ fails). A non-strict tolerance (``tol = 0`` or ``5e-4`` for both) brings every
group to 6/6 dense-check passes, still at 31-150 iterations: rule 5 and the clearance rows
are near-active on long stretches too. An aggregation of those rows (one smooth max per
segment) is the next thing to try. Tried: rules 4 and 8 as one log-sum-exp row per
segment (sharpness 20 on margins / 0.01) with ``tol = 0``: length 6/6 at 21-48 iterations,
but still 1-5 s per solve here (MX evaluation, ~30-60 ms per iteration on a loaded machine,
against SLSQP's 0.26 s); rule 5 aggregated the same way: 150 (cap); the time objective
with rules 4/8 aggregated: 1/6 at the cap. It reaches T = 3.36 s (inf_pr 0) by
iteration ~50 and then stalls on dual infeasibility. A time-optimal plan saturates the
joint velocity/acceleration rows at many samples at once (93 + 93 rows, 27 variables), the
same LICQ failure. The velocity and acceleration rows folded the same way, one
log-sum-exp row per segment (sharpness 100): 4/6 pass, all at the cap, with T of 3.4-11.8 s
(the best feasible iterate is an early one). CasADi
``expand`` (SX) needs the spline's linear solve in SX: 10x slower per iteration here.
Compiled evaluation (``jit`` with gcc ``-O1``, 2026-12-17, 3 time conditions, machine
loaded by two training jobs): the two NLPs of a request (the optimizer's sampling and
twice it) took 373 s to generate and compile, and a solve then took 1.7-2.1 s against
2.8-3.2 s interpreted, the same 150 iterations (the cap) and the same iterates: function
evaluation is not what makes IPOPT slow here, its iteration count is.

Planar conventions as in :mod:`excav_gym.rules`: ``(r, z)`` in the digging plane,
``cross(a, b) = a_r b_z - a_z b_r``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from excav_gym.config import RuleConfig
from excav_gym.planar_arm import PlanarArm
from planners.problem import NJ, Layout, Setting, optimizer_fractions
from planners.spline import _FALL, _J, _template, fractions_uniform

HESSIANS = ("limited-memory", "exact")
"""IPOPT Hessian options: L-BFGS approximation or the exact Hessian of the Lagrangian."""

_EPS = 1e-12


# --------------------------------------------------------------------------- pieces
def sample_fractions(n: int, per_segment: int, end_samples: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The optimizer's sample fractions: uniform per segment, and with ``end_samples``
    the extra ones next to both ends (as :class:`planners.problem.Problem`)."""
    if end_samples:
        seg, tau = optimizer_fractions(n, per_segment)
        return seg.astype(int), tau
    seg, tau = fractions_uniform(n, per_segment)
    return seg.astype(int), tau


def spline_samples(q: ca.MX, dt: ca.MX, seg: np.ndarray, tau: np.ndarray):
    """Position, velocity, acceleration, jerk ``[k, 3]`` of the mixed spline (planners.spline)
    at fractions ``tau`` of segments ``seg``; ``q [n+1, 3]`` waypoints, ``dt [n]``."""
    n = int(dt.numel())
    tpl = _template(n)
    ratio = dt[tpl.var_left.tolist()] / dt[tpl.var_right.tolist()]
    a = ca.MX(ca.DM(tpl.a0))
    for k in range(tpl.var_row.size):
        o = int(tpl.var_order[k])
        a[int(tpl.var_row[k]), int(tpl.var_col[k])] = -_FALL[o, o] * ratio[k] ** o
    coef = ca.solve(a, ca.mtimes(ca.DM(tpl.rhs), q))  # [size, 3] normalised coefficients
    k = seg.size
    rows = []
    for m in range(4):
        e = np.zeros((k, tpl.size + 1))
        powers = tau[:, None] ** np.maximum(_J[None, :] - m, 0)
        e[np.arange(k)[:, None], tpl.pad_col[seg]] = powers * _FALL[m][None, :]
        rows.append(ca.DM(e[:, : tpl.size]))
    inv_dt = 1.0 / dt[seg.tolist()]
    pos = ca.mtimes(rows[0], coef)
    vel = ca.mtimes(rows[1], coef) * ca.repmat(inv_dt, 1, NJ)
    acc = ca.mtimes(rows[2], coef) * ca.repmat(inv_dt**2, 1, NJ)
    jerk = ca.mtimes(rows[3], coef) * ca.repmat(inv_dt**3, 1, NJ)
    return pos, vel, acc, jerk


def _rot_xz(v: np.ndarray, theta):
    """Rotate the constant ``(x, z)`` pair ``v`` about ``+y`` by ``theta [k]``."""
    c, s = ca.cos(theta), ca.sin(theta)
    return ca.horzcat(c * v[0] + s * v[1], -s * v[0] + c * v[1])


def arm_points(arm: PlanarArm, q: ca.MX, points) -> list[ca.MX]:
    """In-plane ``(r, z) [k, 2]`` of ``points`` for boom/stick/bucket ``q [k, 3]``."""
    xz = lambda v: np.array([v[0], v[2]])  # noqa: E731
    k = q.shape[0]
    ang = (q[:, 0], q[:, 0] + q[:, 1], q[:, 0] + q[:, 1] + q[:, 2])
    j2 = ca.repmat(ca.DM(xz(arm.j2)).T, k, 1)
    j3 = j2 + _rot_xz(xz(arm.a2), ang[0])
    j4 = j3 + _rot_xz(xz(arm.a3), ang[1])
    joints = (j2, j3, j4)
    return [joints[p.link - 1] + _rot_xz(xz(p.c), ang[p.link - 1]) for p in points]


SMOOTH_DEPTH = 2e-4
"""Width (m) of the smooth ``max(d, 0)`` on depths (swept volume, rule-5 gate)."""


def _smooth_max0(d, eps: float):
    """``max(d, 0)`` smoothed over ``|d| < eps``: ``(d + sqrt(d^2 + eps^2)) / 2``."""
    return 0.5 * (d + ca.sqrt(d * d + eps * eps))


def tip_rates(arm: PlanarArm, q, qdot):
    """In-plane tip rates ``[k, 2]``: ``d tip / dq @ qdot`` for boom/stick/bucket ``q`` and
    joint rates ``qdot`` (``[k, 3]``; velocities, or jerks where the arm is at rest)."""
    xz = lambda v: np.array([v[0], v[2]])  # noqa: E731
    perp = lambda w: ca.horzcat(w[:, 1], -w[:, 0])  # noqa: E731
    ang = (q[:, 0], q[:, 0] + q[:, 1], q[:, 0] + q[:, 1] + q[:, 2])
    rate = (qdot[:, 0], qdot[:, 0] + qdot[:, 1], qdot[:, 0] + qdot[:, 1] + qdot[:, 2])
    out = 0
    for v, a, w in zip((arm.a2, arm.a3, arm.tip.c), ang, rate, strict=True):
        out = out + perp(_rot_xz(xz(v), a)) * ca.repmat(w, 1, 2)
    return out


def _gate(d):
    """Smooth 'below the surface' weight of rule 5 for depths ``d`` (m) past the rule's
    epsilon: 0 above, ``max(d, 0) / 1 cm`` below (smoothed over ``SMOOTH_DEPTH``)."""
    return _smooth_max0(d, SMOOTH_DEPTH) / 0.01


def _unit(v):
    n = ca.sqrt(ca.sum2(v * v))
    return v / ca.repmat(ca.fmax(n, _EPS), 1, 2)


def _cross(a, b):
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]


def rule_margins(p, t, h, z, slope, cfg: RuleConfig, smooth: bool = False) -> dict[str, ca.MX]:
    """The eight rules' margins ``g`` (<= 0 satisfied) as CasADi expressions; a mirror of
    :data:`excav_gym.rules.RULES` on tips ``p``, translations ``t``, headings ``h``
    (``[m, 2]``), surface height ``z`` and slope ``slope`` (``[m]``). ``smooth``: rule 5's
    mask becomes the smooth gate :func:`_gate` times the margin (the optimizer's form)."""
    m = p.shape[0]
    nrm = ca.horzcat(-slope, ca.MX.ones(m, 1)) / ca.repmat(ca.sqrt(1.0 + slope * slope), 1, 2)
    e0, e1 = p[0, 1] - z[0], p[m - 1, 1] - z[m - 1]
    u = _unit(t)
    below = (z - p[:, 1]) > cfg.below_surface_eps
    return {
        "rule1": ca.vertcat(e0, -e0, e1, -e1) - cfg.surface_tol,
        "rule2": math.cos(cfg.entry_translation_cone) + ca.dot(u[0, :], nrm[0, :]),
        "rule3": math.cos(cfg.exit_translation_cone) - ca.dot(u[m - 1, :], nrm[m - 1, :]),
        "rule4": _cross(u[:-1, :], u[1:, :]) - cfg.turn_tol,
        "rule5": ca.if_else(below, -_cross(u, h) - cfg.push_tol, -1.0)
        if not smooth else _gate(z - p[:, 1] - cfg.below_surface_eps)
        * (-_cross(u, h) - cfg.push_tol),
        "rule6": math.cos(cfg.entry_heading_cone) + ca.dot(h[0, :], nrm[0, :]),
        "rule7": math.cos(cfg.exit_heading_cone) - h[m - 1, 1],
        "rule8": _cross(h[:-1, :], h[1:, :]) - cfg.heading_turn_tol,
    }


def path_translations(p):
    """One-sided differences at the ends, central inside (excav_gym.rules)."""
    return ca.vertcat(p[1, :] - p[0, :], 0.5 * (p[2:, :] - p[:-2, :]), p[-1, :] - p[-2, :])


@dataclass(frozen=True)
class _Params:
    """Layout of the NLP parameter vector (everything a request may change)."""

    n_terrain: int

    names = ("swing", "offset", "r_start", "kbf_lo", "kbf_hi", "vmax", "amax", "finish")

    @property
    def size(self) -> int:
        return len(self.names) + self.n_terrain


# --------------------------------------------------------------------------- the solver

@dataclass(frozen=True)
class Key:
    """What fixes the structure of one compiled NLP (the cache key)."""

    n: int
    per_segment: int
    objective: str
    fixed_time: bool
    rules: RuleConfig
    arm: PlanarArm
    grid: tuple[int, int, float, float, float]
    bucket_width: float
    bucket_volume: float
    n_slices: int
    start_tol: float
    limit_margin: float
    soil_margin: float
    hessian: str
    max_iter: int
    options: tuple[tuple[str, object], ...] = ()


class _BestFeasible(ca.Callback):
    """IPOPT iteration callback: keeps the best iterate whose constraint violation
    (natural bounds of this NLP) is below ``tol``; IPOPT's own last iterate may be worse."""

    def __init__(self, nx: int, ng: int, tol: float = 1e-7) -> None:
        ca.Callback.__init__(self)
        self.nx, self.ng, self.tol = nx, ng, tol
        self.lbg = self.ubg = None
        self.reset()
        self.construct("best_feasible", {})

    def reset(self) -> None:
        self.x, self.f, self.count = None, np.inf, 0

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = ca.nlpsol_out(i)
        if n in ("f",):
            return ca.Sparsity.scalar()
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        self.count += 1
        g = np.asarray(arg[ca.nlpsol_out().index("g")]).ravel()
        v = max(float(np.max(self.lbg - g, initial=0.0)), float(np.max(g - self.ubg, initial=0.0)))
        f = float(arg[ca.nlpsol_out().index("f")])
        if v <= self.tol and f < self.f:
            self.x, self.f = np.asarray(arg[0]).ravel().copy(), f
        return [0]


def _ipopt_options(key: Key) -> dict:
    """IPOPT's options for a problem shape."""
    return {
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": key.max_iter,
        "ipopt.tol": 1e-6,
        "ipopt.constr_viol_tol": 1e-7,
        "ipopt.acceptable_tol": 1e-4,
        "ipopt.acceptable_iter": 5,
        "ipopt.hessian_approximation": key.hessian,
        "ipopt.mu_strategy": "adaptive",
        "ipopt.linear_solver": "mumps",
    }


class CasadiNLP:
    """One compiled IPOPT solver for a problem shape; ``solve`` takes a request's values."""

    def __init__(self, key: Key) -> None:
        self.key = key
        layout = Layout(key.n)
        nx, nq = layout.nx, layout.n_q
        nxg, nyg, x0g, y0g, res = key.grid
        xs = x0g + res * np.arange(nxg)
        ys = y0g + res * np.arange(nyg)
        lut = ca.interpolant("H", "linear", [xs, ys], 1, {})
        x = ca.MX.sym("x", nx)
        par = ca.MX.sym("p", len(_Params.names) + nxg * nyg)
        swing, offset, r_start, klo, khi, vmax, amax, finish = (par[i] for i in range(8))
        heights = par[8:]
        q = ca.reshape(x[:nq], NJ, key.n + 1).T  # rows: waypoints
        dt = x[nq:]
        seg, tau = sample_fractions(key.n, key.per_segment)
        pos, vel, acc, jerk = spline_samples(q, dt, seg, tau)
        m = seg.size
        d = ca.vertcat(ca.cos(swing), ca.sin(swing))
        nrm = ca.vertcat(-ca.sin(swing), ca.cos(swing))

        def height(r, lat):
            """Terrain height at in-plane ``r [k]`` shifted ``lat`` (m) along the normal."""
            xw = offset * nrm[0] + r * d[0] + lat * nrm[0]
            yw = offset * nrm[1] + r * d[1] + lat * nrm[1]
            return lut(ca.horzcat(xw, yw).T, heights).T

        def profile(r):
            rs = ca.MX.sym("r")
            zs = height(rs, 0.0)
            f = ca.Function("profile", [rs, par], [zs, ca.jacobian(zs, rs)])
            z, s = f.map(r.numel())(r.T, par)
            return z.T, s.T

        arm = key.arm
        tip, *pts = arm_points(arm, pos, (arm.tip, *arm.points))
        ang = arm.heading_offset - (pos[:, 0] + pos[:, 1] + pos[:, 2])
        h = ca.horzcat(ca.cos(ang), ca.sin(ang))
        z = height(tip[:, 0], 0.0)
        ze, slope_e = profile(ca.vertcat(tip[0, 0], tip[m - 1, 0]))
        slope = ca.vertcat(slope_e[0], ca.MX.zeros(m - 2, 1), slope_e[1])
        # tip translations: the direction of motion (tip velocity) inside, the jerk at the
        # two ends where the spline starts and stops at rest (the limit direction of a
        # dense forward difference); well scaled, unlike differences of close samples
        rate = ca.vertcat(jerk[0, :], vel[1 : m - 1, :], jerk[m - 1, :])
        trans = tip_rates(arm, pos, rate)
        rules = rule_margins(tip, trans, h, z, slope, key.rules, smooth=True)

        # swept volume / K_bf (excav_gym.swept_volume on the same samples)
        width, ns = key.bucket_width, key.n_slices
        offs = (-0.5 + (np.arange(ns) + 0.5) / ns) * width
        dy = width / ns
        dr = ca.fabs(tip[1:, 0] - tip[:-1, 0])
        vol = 0
        for o in offs:
            hh = _smooth_max0(height(tip[:, 0], float(o)) - tip[:, 1], SMOOTH_DEPTH)
            vol += ca.sum1(0.5 * (hh[:-1] + hh[1:]) * dy * dr)
        kbf = vol / key.bucket_volume

        # groups: (expression, lower, upper) in the optimizer's scaling
        g, lbg, ubg = [], [], []

        def add(expr, lo, hi):
            g.append(expr)
            k = expr.numel()
            lbg.append(np.broadcast_to(lo, (k,)) if np.ndim(lo) == 0 else lo)
            ubg.append(np.broadcast_to(hi, (k,)) if np.ndim(hi) == 0 else hi)

        for name in sorted(rules):
            add(rules[name], -np.inf, 0.0)
        add(kbf, 0.0, 0.0)  # placeholder bounds: K_bf band set per request via lbg/ubg
        self._kbf_row = sum(e.numel() for e in g) - 1
        add((tip[0, 0] - r_start) / 0.01, -key.start_tol / 0.01, key.start_tol / 0.01)
        vm, am = key.limit_margin * vmax, key.limit_margin * amax
        add(ca.vec(vel) / vm, -1.0, 1.0)
        add(ca.vec(acc) / am, -1.0, 1.0)
        for pt, pp in zip(arm.points, pts, strict=True):  # each point on its own link's plane
            zz = height(pp[:, 0], arm.point_offset(pt) - offset)
            add(10.0 * (pp[:, 1] - zz - pt.radius), 0.0, np.inf)
        # the tip below the surface between the ends (constraints.InSoil), in cm
        add(100.0 * (z[1 : m - 1] - tip[1 : m - 1, 1] - key.soil_margin), 0.0, np.inf)
        if key.fixed_time:
            add(ca.sum1(dt) - finish, 0.0, 0.0)
        if key.objective == "length":
            dq = pos[1:, :] - pos[:-1, :]
            f = ca.sum1(ca.sum2(dq * dq))
        elif key.objective == "time":
            f = 0.05 * ca.sum1(dt)
        else:
            raise ValueError(f"objective={key.objective!r} is unknown; allowed: length, time")
        self.m = m
        self.lbg = np.concatenate(lbg).astype(float)
        self.ubg = np.concatenate(ubg).astype(float)
        self._group_sizes = [e.numel() for e in g]
        ng = int(sum(self._group_sizes))
        self._best = _BestFeasible(nx, ng)
        opts = {**_ipopt_options(key), "iteration_callback": self._best, "print_time": 0}
        opts.update(dict(key.options))
        self.solver = ca.nlpsol("one_stage", "ipopt", {"x": x, "p": par, "f": f,
                                                           "g": ca.vertcat(*g)}, opts)
        self.kbf_fn = ca.Function("kbf", [x, par], [kbf])
        self.g_fn = ca.Function("g", [x, par], [ca.vertcat(*g)])

    def parameters(self, setting: Setting, finish_time: float | None) -> np.ndarray:
        """The parameter vector of one request."""
        s = setting
        head = [s.plane.swing, s.plane.offset, s.r_start, s.kbf[0], s.kbf[1], s.vmax, s.amax,
                float(finish_time or 0.0)]
        return np.concatenate([head, np.asarray(s.terrain.heights, float).ravel(order="F")])

    def constraint_groups(self, setting: Setting, x: np.ndarray,
                          finish_time: float | None = None) -> list[np.ndarray]:
        """The constraint values at ``x``, one array per group in build order: the rules
        (sorted by name), K_bf, entry, velocity, acceleration, one clearance group per arm
        point, the tip depth between the ends (optimizer units), then the finish time if
        fixed."""
        g = np.asarray(self.g_fn(x, self.parameters(setting, finish_time)), float).ravel()
        return np.split(g, np.cumsum(self._group_sizes)[:-1])

    def kbf_bounds(self, setting: Setting) -> tuple[float, float]:
        """The band with the planner's inner margin (as the SLSQP backend)."""
        lo, hi = setting.kbf
        mlo = lo + setting.kbf_margin * max(hi - lo, 0.05 * lo)
        mhi = hi - setting.kbf_margin * max(hi - lo, 0.05 * lo)
        if mhi < mlo:
            mlo = mhi = 0.5 * (lo + hi)
        return mlo, mhi

    def solve(
        self, setting: Setting, x0: np.ndarray, bounds: np.ndarray, finish_time: float | None
    ) -> tuple[np.ndarray, int, bool, str]:
        """Run IPOPT from ``x0`` within ``bounds [nx, 2]``; ``(x, iterations, ok, message)``."""
        lbg, ubg = self.lbg.copy(), self.ubg.copy()
        lbg[self._kbf_row], ubg[self._kbf_row] = self.kbf_bounds(setting)
        self._best.lbg, self._best.ubg = lbg, ubg
        self._best.reset()
        sol = self.solver(
            x0=np.clip(x0, bounds[:, 0], bounds[:, 1]), p=self.parameters(setting, finish_time),
            lbx=bounds[:, 0], ubx=bounds[:, 1], lbg=lbg, ubg=ubg,
        )
        st = self.solver.stats()
        ok = bool(st["success"]) or st["return_status"] == "Solved_To_Acceptable_Level"
        x = np.asarray(sol["x"], dtype=float).ravel()
        msg = f"IPOPT: {st['return_status']}"
        if not ok and self._best.x is not None:
            x, msg = self._best.x, msg + "; best feasible iterate"
        return x, int(st.get("iter_count", 0)), ok, msg


@functools.lru_cache(maxsize=32)
def _compiled(key: Key) -> CasadiNLP:
    return CasadiNLP(key)


def nlp_for(
    setting: Setting,
    n: int,
    per_segment: int,
    objective: str,
    fixed_time: bool,
    hessian: str = "limited-memory",
    max_iter: int = 200,
    options: dict | None = None,
) -> CasadiNLP:
    """The cached compiled NLP for a setting's shape (built on first use)."""
    if hessian not in HESSIANS:
        raise ValueError(f"hessian={hessian!r} is unknown; allowed: {', '.join(HESSIANS)}")
    t = setting.terrain
    key = Key(
        n=n, per_segment=per_segment, objective=objective, fixed_time=fixed_time,
        rules=setting.rules, arm=setting.arm,
        grid=(t.nx, t.ny, t.origin[0], t.origin[1], t.resolution),
        bucket_width=setting.bucket_width, bucket_volume=setting.bucket_volume,
        n_slices=setting.n_slices, start_tol=setting.start_tol,
        limit_margin=setting.limit_margin, soil_margin=setting.soil_margin, hessian=hessian,
        max_iter=max_iter,
        options=tuple(sorted((options or {}).items())),
    )
    return _compiled(key)
