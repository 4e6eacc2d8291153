"""The paper's one-stage planner: waypoints and time intervals optimised together (SLSQP).

``plan(request)`` builds the fixed :class:`~planners.problem.Setting`, draws seeded
stochastic initial trajectories with IK, runs SciPy's SLSQP with the exact Jacobians of
:mod:`planners.problem` on each, re-checks every result on a dense uniform resampling
(:mod:`planners.check`) and returns the best feasible plan.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings

import numpy as np
from scipy.optimize import minimize

from excav_gym.kinematics import load_arm
from excav_gym.plane import DigPlane
from excav_gym.robot_model import urdf_path
from planners.check import DENSE_SAMPLES, DenseCheck, check_samples
from planners.initial import initial_guess
from planners.objectives import OBJECTIVES
from planners.problem import Layout, Problem, Setting
from planners.request import PlanRequest
from planners.result import PlanResult
from planners.spline import MixedSpline
from planners.trajectory import full_joint_sampler

OPT_CONE_SHRINK = math.radians(3.0)
"""The optimizer sees the rule cones narrowed by this much (a margin for the dense check)."""
STALL_RTOL = 1e-3
"""The trust-region loop stops once a feasible step improves the objective by less."""
OPT_TURN_MARGIN = 1e-3
"""Rules 4/8 on the optimizer's samples demand a clockwise turn of at least this cross."""
OPT_PUSH_MARGIN = 0.02
"""Rule 5 on the optimizer's samples demands ``t . n_int(h) >= 0.02`` below the surface."""


def make_setting(req: PlanRequest) -> Setting:
    """Fixed data of a solve; raises ``ValueError`` when the entry point is out of reach."""
    if req.objective not in OBJECTIVES:
        raise ValueError(
            f"objective={req.objective!r} is unknown; allowed: {', '.join(OBJECTIVES)}"
        )
    arm = load_arm(req.robot)
    plane, r0 = DigPlane.through(req.start_x, req.start_y, arm.offset)
    z0 = float(req.terrain.profile(plane, np.array([r0]))[0][0])
    reachable = False
    for head in np.radians(np.arange(-165.0, -110.0, 5.0)):
        try:
            arm.ik(r0, z0, head, plane.swing, True)
            reachable = True
            break
        except ValueError:
            continue
    if not reachable:
        raise ValueError(
            f"start_x={req.start_x} m (terrain z={z0:.3f} m) is out of reach of the bucket "
            "with an entry heading in [-165, -110] deg"
        )
    r = req.rules
    opt_rules = dataclasses.replace(
        r,
        entry_translation_cone=r.entry_translation_cone - OPT_CONE_SHRINK,
        exit_translation_cone=r.exit_translation_cone - OPT_CONE_SHRINK,
        entry_heading_cone=r.entry_heading_cone - OPT_CONE_SHRINK,
        exit_heading_cone=r.exit_heading_cone - OPT_CONE_SHRINK,
        surface_tol=0.5 * r.surface_tol,
        turn_tol=r.turn_tol - 2 * OPT_TURN_MARGIN,
        heading_turn_tol=r.heading_turn_tol - OPT_TURN_MARGIN,
        push_tol=r.push_tol - OPT_PUSH_MARGIN,
    )
    b = req.robot.bucket
    return Setting(
        arm=arm,
        terrain=req.terrain,
        plane=plane,
        r_start=r0,
        kbf=req.kbf,
        bucket_width=b.width,
        bucket_volume=b.volume,
        vmax=min(req.velocity_cap, *req.robot.velocity_limit),
        amax=req.acceleration_cap,
        rules=opt_rules,
        q_lower=np.asarray(req.robot.position_lower[1:]),
        q_upper=np.asarray(req.robot.position_upper[1:]),
        n_slices=req.n_slices,
        aggregate_limits=OBJECTIVES[req.objective].aggregate_limits,
    )


def check_setting(setting: Setting, req: PlanRequest) -> Setting:
    """The same setting with the request's own (un-narrowed) rules: for the dense check."""
    return dataclasses.replace(setting, rules=req.rules)


def spline_sampler(setting: Setting, robot, q: np.ndarray, dt: np.ndarray):
    """``t -> (q6, qd6, qdd6)`` of the mixed spline through waypoints ``q [n+1, 3]``."""
    spline = MixedSpline(q, dt)
    return spline, full_joint_sampler(
        setting.swing, robot, lambda t: spline(np.clip(t, 0.0, spline.duration))
    )


def dense_check(setting: Setting, sampler, duration: float) -> tuple[DenseCheck, np.ndarray]:
    t = np.linspace(0.0, duration, DENSE_SAMPLES)
    q, qd, qdd = sampler(t)
    return check_samples(setting, t, q[:, 1:4], qd[:, 1:4], qdd[:, 1:4]), t


@dataclasses.dataclass
class Attempt:
    x: np.ndarray
    objective: float
    iterations: int
    optimizer_ok: bool
    check: DenseCheck
    message: str


def _bounds(setting: Setting, layout: Layout, req: PlanRequest) -> list[tuple[float, float]]:
    qb = list(zip(setting.q_lower, setting.q_upper, strict=True)) * (layout.n + 1)
    return qb + [tuple(req.dt_bounds)] * layout.n


def optimise(
    req: PlanRequest,
    setting: Setting,
    layout: Layout,
    x0: np.ndarray,
    per_segment: int,
    fixed_dt: bool = False,
    objective: str | None = None,
    trust: bool = True,
) -> tuple[np.ndarray, int, bool, str]:
    """Run SLSQP from ``x0``; returns ``(x, iterations, converged, message)``.

    ``objective=None`` uses the request's objective; ``"none"`` is a pure feasibility
    problem (stage 1 of the two-stage baseline). ``fixed_dt`` freezes the intervals.
    ``trust`` runs SLSQP inside a box trust region (robust; default).
    """
    prob = Problem(layout, setting, per_segment)
    name = req.objective if objective is None else objective
    scale = OBJECTIVES[name].scale if name in OBJECTIVES else 1.0

    def fun(x):
        if name == "none":
            return 0.0, np.zeros_like(x)
        f, g = OBJECTIVES[name](prob.evaluate(x))
        return scale * f, scale * g

    cons = [
        {
            "type": "ineq",
            "fun": lambda x: prob.inequalities(x)[0],
            "jac": lambda x: prob.inequalities(x)[1],
        }
    ]
    if req.finish_time is not None and not fixed_dt:
        g = np.zeros(layout.nx)
        g[layout.dt_slice] = 1.0
        cons.append(
            {"type": "eq", "fun": lambda x: np.array([np.sum(x[layout.dt_slice]) - req.finish_time]),
             "jac": lambda x: g[None, :]}
        )
    bounds = np.array(_bounds(setting, layout, req), dtype=float)
    if fixed_dt:
        dt0 = x0[layout.dt_slice]
        bounds[layout.n_q :] = np.stack([dt0, dt0], axis=1)
    if not trust:
        if fixed_dt:
            res = _slsqp(fun, x0, bounds, cons, req.max_iter)
            return np.asarray(res.x, dtype=float), int(res.nit), bool(res.success), str(res.message)
        return _slsqp_log_dt(fun, cons, x0, bounds, layout, req.max_iter)
    return _trust_region(fun, prob, cons, x0, bounds, layout, req.max_iter)


def _slsqp_log_dt(fun, cons, x0, bounds, layout: Layout, maxiter: int):
    """SLSQP over ``y = (Q, log dt)``: intervals change multiplicatively, which keeps the
    quasi-Newton steps of the time objective from collapsing every interval at once."""
    sl = layout.dt_slice

    def to_x(y):
        x = np.array(y, dtype=float)
        x[sl] = np.exp(y[sl])
        return x

    def col(y):
        d = np.ones(layout.nx)
        d[sl] = np.exp(y[sl])
        return d

    def fun_y(y):
        f, g = fun(to_x(y))
        return f, g * col(y)

    cons_y = [
        {"type": c["type"], "fun": (lambda y, c=c: c["fun"](to_x(y))),
         "jac": (lambda y, c=c: c["jac"](to_x(y)) * col(y)[None, :])}
        for c in cons
    ]
    yb = bounds.copy()
    yb[sl] = np.log(bounds[sl])
    y0 = np.array(x0, dtype=float)
    y0[sl] = np.log(np.clip(x0[sl], bounds[sl, 0], bounds[sl, 1]))
    res = _slsqp(fun_y, y0, yb, cons_y, maxiter)
    return to_x(res.x), int(res.nit), bool(res.success), str(res.message)


def _slsqp(fun, x0, bounds, cons, maxiter, callback=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return minimize(
            fun, x0, jac=True, method="SLSQP", bounds=[tuple(b) for b in bounds],
            constraints=cons, options={"maxiter": maxiter, "ftol": 1e-7}, callback=callback,
        )


def _violation(prob: Problem, cons, x: np.ndarray) -> float:
    v = max(0.0, -float(np.min(prob.inequalities(x)[0])))
    for c in cons[1:]:
        v = max(v, float(np.max(np.abs(c["fun"](x)))))
    return v


def _trust_region(fun, prob, cons, x0, bounds, layout, max_iter):
    """SLSQP inside a box trust region (waypoints +-radius rad, intervals x/÷ (1+radius)).

    SLSQP's first quasi-Newton steps can jump far outside the region where the
    linearised direction constraints mean anything (the time objective shrinks every
    interval at once); a box keeps each step local. A step is accepted when it lowers the
    objective without leaving the feasible set (or lowers the violation while infeasible).
    """
    x = np.asarray(x0, dtype=float)
    fx, vx = fun(x)[0], _violation(prob, cons, x)
    radius, iters, converged, msg = 0.15, 0, False, "trust region shrank"
    while iters < max_iter and radius > 2e-3:
        box = bounds.copy()
        box[: layout.n_q, 0] = np.maximum(bounds[: layout.n_q, 0], x[: layout.n_q] - radius)
        box[: layout.n_q, 1] = np.minimum(bounds[: layout.n_q, 1], x[: layout.n_q] + radius)
        d = x[layout.dt_slice]
        dl, du = bounds[layout.n_q :, 0], bounds[layout.n_q :, 1]
        fixed = dl == du
        box[layout.n_q :, 0] = np.where(fixed, dl, np.maximum(dl, d / (1 + radius)))
        box[layout.n_q :, 1] = np.where(fixed, du, np.minimum(du, d * (1 + radius)))
        best: list = [None, np.inf]  # the best feasible iterate SLSQP passes through

        def track(xk, best=best):
            if _violation(prob, cons, xk) <= 1e-6:
                fk = fun(xk)[0]
                if fk < best[1]:
                    best[0], best[1] = np.array(xk, dtype=float), fk

        res = _slsqp(fun, x, box, cons, 30, callback=track)
        iters += max(int(res.nit), 1)
        xn = np.asarray(res.x, dtype=float)
        fn, vn = fun(xn)[0], _violation(prob, cons, xn)
        if vn > 1e-6 and best[0] is not None:
            xn, fn, vn = best[0], best[1], 0.0
        feasible_step = vn <= 1e-6 and (vx > 1e-6 or fn < fx - 1e-9)
        if feasible_step or (vx > 1e-6 and vn < vx):
            dq = np.max(np.abs(xn - x)[: layout.n_q])
            ddt = np.max(np.abs(np.log(xn[layout.dt_slice] / x[layout.dt_slice])))
            interior = max(dq, ddt) < 0.5 * radius  # the box did not limit this step
            small = abs(fx - fn) <= STALL_RTOL * max(1e-3, abs(fx))
            x, fx, vx = xn, fn, vn
            if vx <= 1e-6 and interior and (small or res.success):
                converged, msg = True, "converged inside the trust region"
                break
            radius = min(0.3, radius * 1.5)
        else:
            radius *= 0.4
    if vx <= 1e-6 and not converged:
        converged, msg = True, msg + " at a feasible point"
    return x, iters, converged and vx <= 1e-6, msg


def attempt(req: PlanRequest, setting: Setting, x0: np.ndarray, **kw) -> Attempt:
    """One optimisation from ``x0`` followed by the dense check (refining once if needed)."""
    layout = Layout(req.n_segments)
    checker = check_setting(setting, req)
    # feasibility first (a few iterations), then the objective from that feasible point
    xf, it0, _, _ = optimise(req, setting, layout, x0, req.per_segment, objective="none", **kw)
    name = req.objective if kw.get("objective") is None else kw["objective"]
    spec = OBJECTIVES[name]
    free_time = req.finish_time is None and not kw.get("fixed_dt")
    if spec.warm_start is not None:
        wkw = {**kw, "objective": spec.warm_start}
        xw, itw, okw, _ = optimise(req, setting, layout, xf, req.per_segment, trust=False, **wkw)
        it0 += itw
        if okw and _violation_of(setting, layout, req, xw) <= 1e-6:
            xf = xw
    if spec.rescale_time and free_time:
        xf = rescale_time(setting, layout, xf, req)
    # plain SLSQP is fast when it converges; if it leaves the feasible set, redo the
    # objective phase inside the trust region from the same feasible point
    plain = not spec.trust_region
    x, it, ok, msg = optimise(req, setting, layout, xf, req.per_segment, trust=not plain, **kw)
    it += it0
    chk = _check_x(checker, req, layout, x)
    if plain and not (ok and chk.ok):
        x2, it2, ok2, msg2 = optimise(req, setting, layout, xf, req.per_segment, **kw)
        it += it2
        chk2 = _check_x(checker, req, layout, x2)
        if chk2.ok or not chk.ok:
            x, ok, msg, chk = x2, ok2, msg2, chk2
    if not chk.ok and ok:
        # the optimizer's samples passed but the dense check did not: refine the sampling
        x2, it2, ok2, msg = optimise(req, setting, layout, x, 2 * req.per_segment, **kw)
        it += it2
        chk2 = _check_x(checker, req, layout, x2)
        if chk2.ok or chk2.max_violation < chk.max_violation:
            x, ok, chk = x2, ok2, chk2
    if not chk.ok and spec.warm_start is not None:
        # fall back on the warm start (already feasible, time-rescaled): a valid plan
        # that is less optimised beats none
        chk_w = _check_x(checker, req, layout, xf)
        if chk_w.ok:
            x, chk, msg = xf, chk_w, f"{msg}; returned the {spec.warm_start}-objective warm start"
    f = OBJECTIVES[req.objective](Problem(layout, setting, req.per_segment).evaluate(x))[0]
    return Attempt(x, f, it, ok, chk, msg)


def _violation_of(setting: Setting, layout: Layout, req: PlanRequest, x: np.ndarray) -> float:
    """Largest violation of the optimizer's own inequality constraints at ``x``."""
    return max(0.0, -float(np.min(Problem(layout, setting, req.per_segment).inequalities(x)[0])))


def rescale_time(setting: Setting, layout: Layout, x: np.ndarray, req: PlanRequest) -> np.ndarray:
    """Scale every interval by the same factor so the fastest sample just meets its limit.

    Scaling time leaves the path (and so every rule, K_bf and clearance) unchanged;
    velocities scale by 1/s and accelerations by 1/s^2. A warm start for minimum time.
    """
    prob = Problem(layout, setting, req.per_segment)
    ev = prob.evaluate(x)
    v = np.abs(ev.w.vel @ ev.Q).max() / (setting.vmax * setting.limit_margin)
    a = np.abs(ev.w.acc @ ev.Q).max() / (setting.amax * setting.limit_margin)
    scale = max(v, np.sqrt(a), 1e-6) * 1.02
    q, dt = layout.split(x)
    lo, hi = req.dt_bounds
    return layout.join(q, np.clip(dt * scale, lo, hi))


def _check_x(setting: Setting, req: PlanRequest, layout: Layout, x: np.ndarray) -> DenseCheck:
    q, dt = layout.split(x)
    spline, sampler = spline_sampler(setting, req.robot, q, dt)
    return dense_check(setting, sampler, spline.duration)[0]


def request_summary(req: PlanRequest) -> dict:
    return {
        "terrain": req.terrain_spec,
        "start_x": req.start_x,
        "kbf": list(req.kbf),
        "vmax": req.vmax,
        "finish_time": req.finish_time,
        "seed": req.seed,
        "n_segments": req.n_segments,
    }


def result_from(
    req: PlanRequest,
    setting: Setting,
    method: str,
    status: str,
    message: str,
    sampler,
    duration: float,
    knots_t: np.ndarray,
    knots_q3: np.ndarray,
    solve_time: float,
    iterations: int,
    extra: dict | None = None,
) -> PlanResult:
    """Assemble a :class:`PlanResult` with dense samples and metrics from a sampler."""
    checker = check_setting(setting, req)
    chk, t = dense_check(checker, sampler, duration)
    q6 = sampler(t)[0]
    knots_q = req.robot.full_q(
        np.concatenate([np.full((len(knots_q3), 1), setting.swing), knots_q3], axis=1)
    )
    if status == "success" and not chk.ok:
        name, v = chk.worst()
        status, message = "failed", f"dense check failed: {name} violated by {v:.3g}"
    return PlanResult(
        status=status,
        message=message,
        method=method,
        objective=req.objective,
        request=request_summary(req),
        bucket={"width": req.robot.bucket.width, "volume": req.robot.bucket.volume},
        urdf=urdf_path(req.robot.bucket),
        knots_t=knots_t,
        knots_q=knots_q,
        sampler=sampler,
        samples={"t": t, "q": q6, "tip": chk.tip, "heading": chk.heading},
        kbf=chk.kbf,
        duration=duration,
        joint_length=chk.joint_length,
        solve_time_s=solve_time,
        iterations=iterations,
        max_violation=chk.max_violation,
        violations=chk.violations,
        extra=extra or {},
    )


def infeasible_message(attempts: list[Attempt], errors: list[str], kbf=None) -> str:
    """Name the constraint that could not be met (from the closest attempt)."""
    if not attempts:
        return (
            f"constraint 'kbf' could not be met: no initial scoop reaches K_bf={kbf} "
            f"within the joint limits ({errors[-1] if errors else 'unknown'})"
        )
    best = min(attempts, key=lambda a: a.check.max_violation)
    name, v = best.check.worst()
    return (
        f"no feasible plan in {len(attempts)} starts: constraint {name!r} could not be met "
        f"(closest attempt violates it by {v:.3g})"
    )


def plan(req: PlanRequest) -> PlanResult:
    """Plan with the one-stage method (multi-start; best feasible result wins)."""
    t0 = time.perf_counter()
    setting = make_setting(req)
    layout = Layout(req.n_segments)
    rng = np.random.default_rng(req.seed)
    attempts: list[Attempt] = []
    errors: list[str] = []
    for _ in range(req.n_starts):
        try:
            x0 = initial_guess(setting, layout, rng, req.dt_init)
        except ValueError as err:
            errors.append(str(err))
            continue
        attempts.append(attempt(req, setting, x0))
        if sum(a.check.ok for a in attempts) >= req.min_feasible:
            break
    total_it = sum(a.iterations for a in attempts)
    feasible = [a for a in attempts if a.check.ok]
    elapsed = time.perf_counter() - t0
    extra = {"starts": len(attempts), "feasible_starts": len(feasible)}
    if feasible:
        best = min(feasible, key=lambda a: a.objective)
        status, msg = "success", f"feasible plan found ({len(feasible)}/{len(attempts)} starts)"
    else:
        best = min(attempts, key=lambda a: a.check.max_violation) if attempts else None
        status, msg = "infeasible", infeasible_message(attempts, errors, req.kbf)
    if best is None:
        return PlanResult(
            status=status, message=msg, method="one-stage", objective=req.objective,
            request=request_summary(req),
            bucket={"width": req.robot.bucket.width, "volume": req.robot.bucket.volume},
            urdf=urdf_path(req.robot.bucket), knots_t=np.zeros(0), knots_q=np.zeros((0, 6)),
            solve_time_s=elapsed, extra=extra,
        )
    q, dt = layout.split(best.x)
    spline, sampler = spline_sampler(setting, req.robot, q, dt)
    return result_from(req, setting, "one-stage", status, msg, sampler, spline.duration,
                       spline.knots, q, elapsed, total_it, extra)
