"""The two-stage time-optimal baseline: a feasible path first, then its time-optimal timing.

Stage 1 finds a path that meets every task constraint with no objective: the one-stage
solver (:func:`planners.problem.solve.optimise`) with the intervals frozen at their
initial values (``dt_init``, 2 s in the paper's experiment) and ``objective="none"``.

Stage 2 computes the time-optimal parameterisation of exactly that geometric path under
the same joint velocity and acceleration limits. The paper used Kunz & Stilman's
algorithm (RSS 2012); we use TOPP-RA (Pham & Pham 2018, the ``toppra`` package), which
solves the same problem -- the minimum-time rest-to-rest timing ``s(t)`` of a fixed path
``q(s)`` under box limits on ``q'(s) s_dot`` and ``q''(s) s_dot^2 + q'(s) s_ddot`` --
and, used as here, keeps the path: toppra receives our mixed spline itself
(:class:`SplinePath`, an ``AbstractGeometricPath`` with the spline's exact derivatives
with respect to the path parameter ``s`` = time of the stage-1 spline), not a refit,
and the output keeps ``q(s(t))`` on that spline (piecewise constant ``s_ddot`` between
toppra's gridpoints, as ``toppra.parametrizer.ParametrizeConstAccel``). Toppra enforces
the limits at its gridpoints; we give it ``STAGE2_MARGIN`` of the limits and a dense
grid, and the result is judged by the same dense check as every method.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint
from toppra.interpolator import AbstractGeometricPath

from planners.initial import initial_guess
from planners.problem import (
    DenseCheck,
    Layout,
    Setting,
    check_setting,
    dense_check,
    make_setting,
    no_trajectory,
    result_from,
)
from planners.problem.refine import REFINE_ROUNDS, violating_fractions
from planners.problem.solve import optimise
from planners.request import PlanRequest
from planners.result import PlanResult
from planners.spline import MixedSpline
from planners.trajectory import full_joint_sampler, spline_sampler

METHOD = "two-stage"
STAGE1_DT = 2.0
"""Stage-1 intervals (s) when the request gives no ``dt_init`` (the paper's value)."""
STAGE2_MARGIN = 0.995
"""Fraction of the velocity / acceleration limits given to toppra (its gridpoints only)."""
STAGE2_GRID = 600
"""Toppra gridpoints over the path (uniform in ``s``)."""
STAGE2_VERIFY = 10001
"""Dense time samples on which :func:`retime` enforces the limits after toppra."""
STAGE2_TRIES = ((STAGE2_GRID, STAGE2_MARGIN), (400, STAGE2_MARGIN), (900, 0.99), (250, 0.98))
"""``(gridpoints, margin)`` tried in turn until the retimed path passes the dense check
(toppra can report a rest-to-rest instance uncontrollable from rounding at the rest
points, where the spline's first and second derivatives vanish)."""

logging.getLogger("toppra").setLevel(logging.ERROR)


class SplinePath(AbstractGeometricPath):
    """Our :class:`~planners.spline.MixedSpline` as a toppra geometric path.

    The path parameter ``s`` is the stage-1 spline's own time, so ``path(s, k)`` is the
    spline's ``k``-th time derivative: exact, no refit.
    """

    def __init__(self, spline: MixedSpline) -> None:
        self.spline = spline

    def __call__(self, path_positions, order: int = 0) -> np.ndarray:
        s = np.asarray(path_positions, dtype=float)
        if order not in (0, 1, 2):
            raise ValueError(f"order={order} is not supported; allowed 0, 1, 2")
        out = self.spline(np.atleast_1d(s))[order]
        return out[0] if s.ndim == 0 else out

    @property
    def dof(self) -> int:
        return int(self.spline.q.shape[1])

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([0.0, self.spline.duration])

    @property
    def waypoints(self):
        return self.spline.knots, self.spline.q


@dataclass(frozen=True)
class Retimed:
    """A time-optimal timing ``s(t)`` of a spline path: piecewise constant ``s_ddot``.

    ``grid`` (path positions), ``sd`` (path velocities at them), ``ts`` (times at them)
    and ``u`` (constant path accelerations per interval), as toppra's
    ``ParametrizeConstAccel`` builds them.
    """

    spline: MixedSpline
    grid: np.ndarray
    sd: np.ndarray
    ts: np.ndarray
    u: np.ndarray

    @classmethod
    def from_profile(cls, spline: MixedSpline, grid: np.ndarray, sd: np.ndarray) -> Retimed:
        grid = np.asarray(grid, dtype=float)
        sd = np.maximum(np.asarray(sd, dtype=float), 0.0)
        ds = np.diff(grid)
        u = 0.5 * (sd[1:] ** 2 - sd[:-1] ** 2) / ds
        ts = np.concatenate([[0.0], np.cumsum(2.0 * ds / (sd[:-1] + sd[1:]))])
        return cls(spline, grid, sd, ts, u)

    @property
    def duration(self) -> float:
        return float(self.ts[-1])

    def path_state(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``s, s_dot, s_ddot`` at times ``t`` (s, clipped to the duration)."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        i = np.clip(np.searchsorted(self.ts, t, side="right") - 1, 0, len(self.u) - 1)
        dt = t - self.ts[i]
        u = self.u[i]
        s = np.minimum(self.grid[i] + self.sd[i] * dt + 0.5 * u * dt**2, self.grid[-1])
        return s, self.sd[i] + u * dt, u

    def time_of(self, s: np.ndarray) -> np.ndarray:
        """Times at which the trajectory passes path positions ``s``."""
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), self.grid[0], self.grid[-1])
        i = np.clip(np.searchsorted(self.grid, s, side="right") - 1, 0, len(self.u) - 1)
        ds = s - self.grid[i]
        v0, u = self.sd[i], self.u[i]
        disc = np.sqrt(np.maximum(v0**2 + 2.0 * u * ds, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            dt = np.where(np.abs(u) > 1e-12, (disc - v0) / u, ds / np.maximum(v0, 1e-300))
        return np.where(ds <= 0.0, self.ts[i], self.ts[i] + dt)

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joints ``(q, qd, qdd)`` ``[k, d]``: ``q(s)``, ``q'(s) s_dot``, ``q'' s_dot^2 + q' s_ddot``."""
        s, sd, sdd = self.path_state(t)
        q, d1, d2 = self.spline(s)
        return q, d1 * sd[:, None], d2 * (sd**2)[:, None] + d1 * sdd[:, None]


def retime(
    spline: MixedSpline,
    vmax: float,
    amax: float,
    n_grid: int = STAGE2_GRID,
    margin: float = STAGE2_MARGIN,
    verify: int = STAGE2_VERIFY,
) -> Retimed:
    """Time-optimal rest-to-rest timing of ``spline`` (toppra); ``ValueError`` if it fails.

    ``verify``: number of uniform time samples on which the limits are then enforced
    exactly by a uniform slow-down (0: toppra's output as it is).
    """
    path = SplinePath(spline)
    dof = path.dof
    vel = toppra.constraint.JointVelocityConstraint(np.tile([-margin * vmax, margin * vmax], (dof, 1)))
    acc = toppra.constraint.JointAccelerationConstraint(
        np.tile([-margin * amax, margin * amax], (dof, 1))
    )
    grid = np.linspace(0.0, spline.duration, n_grid)
    algo = toppra.algorithm.TOPPRA([vel, acc], path, gridpoints=grid, solver_wrapper="seidel",
                                   parametrizer="ParametrizeConstAccel")
    traj = algo.compute_trajectory(0, 0)
    data = algo.problem_data
    if traj is None or data.sd_vec is None:
        raise ValueError(f"toppra found no parameterisation: {data.return_code}")
    rt = Retimed.from_profile(spline, data.gridpoints, data.sd_vec)
    if verify:
        # toppra holds the limits at its gridpoints; between them (mostly in the last
        # interval, where the path comes to rest) they can be exceeded by ~1%. Slow the
        # whole timing down uniformly (s_dot / c keeps the path) until dense samples comply.
        _, qd, qdd = rt(np.linspace(0.0, rt.duration, verify))
        c = max(np.abs(qd).max() / vmax, np.sqrt(np.abs(qdd).max() / amax))
        if c > 1.0:
            rt = Retimed.from_profile(spline, rt.grid, rt.sd / (c * (1.0 + 1e-9)))
    return rt


def retimed_sampler(setting: Setting, robot, retimed: Retimed):
    """``t -> (q6, qd6, qdd6)`` of the retimed path (swing and wrists fixed)."""
    return full_joint_sampler(setting.swing, robot, retimed)


GEOMETRIC = ("velocity", "acceleration")


def geometric_ok(chk: DenseCheck) -> bool:
    """Every constraint but the (stage-1) velocity and acceleration limits holds."""
    return all(v <= 1e-6 for k, v in chk.violations.items() if k not in GEOMETRIC)


@dataclass
class StageResult:
    x: np.ndarray
    iterations: int
    stage1: DenseCheck
    retimed: Retimed | None
    check: DenseCheck | None
    message: str

    @property
    def ok(self) -> bool:
        return self.check is not None and self.check.ok


def _stage1_check(req: PlanRequest, setting: Setting, x: np.ndarray) -> DenseCheck:
    layout = Layout(req.n_segments)
    q, dt = layout.split(x)
    spline, sampler = spline_sampler(setting.swing, req.robot, q, dt)
    return dense_check(check_setting(setting, req), sampler, spline.duration)[0]


def stage2(req: PlanRequest, setting: Setting, x: np.ndarray) -> tuple[Retimed, DenseCheck] | str:
    """Time-optimal timing of the stage-1 path ``x`` and its dense check (or the error)."""
    q, dt = Layout(req.n_segments).split(x)
    spline = MixedSpline(q, dt)
    checker = check_setting(setting, req)
    best: tuple[Retimed, DenseCheck] | None = None
    error = "no try"
    for n_grid, margin in STAGE2_TRIES:
        try:
            rt = retime(spline, setting.vmax, setting.amax, n_grid, margin)
        except ValueError as err:  # toppra's numerics at the rest points: try another grid
            error = str(err)
            continue
        chk, _ = dense_check(checker, retimed_sampler(setting, req.robot, rt), rt.duration)
        if best is None or chk.ok or chk.max_violation < best[1].max_violation:
            best = (rt, chk)
        if chk.ok:
            break
    return best if best is not None else f"stage 2: {error}"


def two_stage(req: PlanRequest, setting: Setting, x0: np.ndarray) -> StageResult:
    """Stage 1 (feasibility, fixed intervals) from ``x0``, then stage 2 (toppra).

    As the one-stage method does (:func:`planners.one_stage.refine`, up to
    :data:`~planners.problem.refine.REFINE_ROUNDS` rounds), a stage-1 path whose dense check
    fails is re-optimised with samples added where it fails; one whose retimed trajectory
    fails the dense check on a path constraint (the retimed samples sit elsewhere on the
    path, and can see a flicker of the translation that the stage-1 samples did not), or
    whose failure has no place on the path, once with twice the samples.
    """
    layout = Layout(req.n_segments)
    per_segment = req.per_segment
    x, it, conv, _ = optimise(req, setting, layout, x0, per_segment, fixed_dt=True,
                              objective="none")
    chk1 = _stage1_check(req, setting, x)
    out: StageResult | None = None
    seg, tau = np.zeros(0, dtype=int), np.zeros(0)
    doubled = False
    for attempt in range(1 + REFINE_ROUNDS):
        if not geometric_ok(chk1):
            out = StageResult(x, it, chk1, None, None, "stage 1 found no feasible path: "
                              + _worst_geometric(chk1))
        else:
            res = stage2(req, setting, x)
            if isinstance(res, str):
                return StageResult(x, it, chk1, None, None, res)
            rt, chk = res
            msg = "ok" if chk.ok else "retimed path fails the dense check: " + _worst(chk)
            out = StageResult(x, it, chk1, rt, chk, msg)
            if chk.ok or not _path_violation(chk):
                return out
        if attempt == REFINE_ROUNDS or not conv:
            break
        # refine the stage-1 sampling and retry: as the one-stage method does, with samples
        # where the stage-1 path fails its dense check; a retimed path's failure (its
        # samples sit elsewhere on the path) or one with no place on it: twice the samples
        s_new = t_new = np.zeros(0)
        if not geometric_ok(chk1):
            q, dt = layout.split(x)
            _, sampler = spline_sampler(setting.swing, req.robot, q, dt)
            s_new, t_new = violating_fractions(check_setting(setting, req), sampler, dt,
                                               skip=GEOMETRIC)
        if s_new.size:
            seg, tau = np.concatenate([seg, s_new]), np.concatenate([tau, t_new])
        elif doubled:
            break
        else:
            per_segment, doubled = 2 * per_segment, True
        x2, it2, conv, _ = optimise(req, setting, layout, x, per_segment, fixed_dt=True,
                                    objective="none", extra=(seg, tau) if seg.size else None)
        it += it2
        chk2 = _stage1_check(req, setting, x2)
        if not (geometric_ok(chk2) or chk2.max_violation < chk1.max_violation):
            break
        x, chk1 = x2, chk2
    return out


def _worst(chk: DenseCheck) -> str:
    name, v = chk.worst()
    return f"{name!r} violated by {v:.3g}"


def _worst_geometric(chk: DenseCheck) -> str:
    name, v = max(((k, v) for k, v in chk.violations.items() if k not in GEOMETRIC),
                  key=lambda kv: kv[1])
    return f"{name!r} violated by {v:.3g}"


def _path_violation(chk: DenseCheck) -> bool:
    return not geometric_ok(chk)


def plan(req: PlanRequest) -> PlanResult:
    """Plan with the two-stage method (multi-start over stage-1 initial trajectories)."""
    t0 = time.perf_counter()
    setting = make_setting(req)
    return multi_start(req, setting, METHOD, lambda x0: two_stage(req, setting, x0), t0)


def multi_start(req: PlanRequest, setting: Setting, method: str,
                attempt: Callable[[np.ndarray], StageResult], t0: float,
                extra: dict | None = None) -> PlanResult:
    """Run ``attempt`` (path stage + TOPP-RA) from seeded stage-1 initial trajectories
    (intervals ``req.dt_init`` or ``STAGE1_DT``) until ``req.min_feasible`` pass the dense
    check; return the best (shortest, or shortest path for ``length``) as ``method``'s
    result. ``t0``: the request's start (``time.perf_counter()``); ``extra``: more JSON."""
    layout = Layout(req.n_segments)
    rng = np.random.default_rng(req.seed)
    dt_init = req.dt_init if req.dt_init is not None else STAGE1_DT
    results: list[StageResult] = []
    errors: list[str] = []
    for _ in range(req.n_starts):
        try:
            x0 = initial_guess(setting, layout, rng, dt_init)
        except ValueError as err:
            errors.append(str(err))
            continue
        results.append(attempt(x0))
        if sum(r.ok for r in results) >= req.min_feasible:
            break
    elapsed = time.perf_counter() - t0
    feasible = [r for r in results if r.ok]
    extra = {"starts": len(results), "feasible_starts": len(feasible), "stage1_dt": dt_init,
             **(extra or {})}

    def key(r: StageResult) -> float:
        return r.retimed.duration if req.objective == "time" else r.check.joint_length

    if feasible:
        best = min(feasible, key=key)
        status, msg = "success", f"feasible plan found ({len(feasible)}/{len(results)} starts)"
    else:
        timed = [r for r in results if r.check is not None]
        best = min(timed, key=lambda r: r.check.max_violation) if timed else None
        status = "infeasible"
        if not results:
            msg = f"no initial trajectory: {errors[-1] if errors else 'unknown'}"
        else:
            msg = f"no feasible plan in {len(results)} starts: {results[-1].message}"
    iterations = sum(r.iterations for r in results)
    if best is None or best.retimed is None:
        return no_trajectory(req, method, status, msg, elapsed, extra, iterations=iterations)
    rt = best.retimed
    extra.update({"stage1_duration": rt.spline.duration, "toppra_gridpoints": int(len(rt.grid))})
    knots_t = rt.time_of(rt.spline.knots)
    return result_from(req, setting, method, status, msg, retimed_sampler(setting, req.robot, rt),
                       rt.duration, knots_t, rt.spline.q, elapsed, iterations, extra)
