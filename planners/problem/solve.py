"""SLSQP on the planning problem: plain, over log-intervals, or inside a box trust region
(restarted per box, or moving with one quasi-Newton matrix: :mod:`.moving_box`).

:func:`optimise` is the solver of the spline methods: the one-stage planner (every phase
of :mod:`planners.one_stage`) and stage 1 of the two-stage baseline (feasibility with
frozen intervals). It works on :class:`~planners.problem.nlp.Problem` rows (exact
Jacobians) within the variable bounds: joint limits on the waypoints (rad) and
``req.dt_bounds`` on the intervals (s).
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.optimize import minimize

from planners.objectives import OBJECTIVES
from planners.problem.layout import Layout
from planners.problem.moving_box import moving_box
from planners.problem.nlp import Problem
from planners.problem.setting import Setting
from planners.request import PlanRequest

STALL_RTOL = 1e-3
"""The trust-region loop stops once a feasible step improves the objective by less."""
TRUST_RADIUS = (0.15, 0.3, 2e-3)
"""Box trust region: initial, largest and smallest radius (rad on waypoints; intervals
change by the factor ``1 + radius``)."""
TRUST_INNER_ITER = 30
"""SLSQP iterations per trust-region box."""


def variable_bounds(setting: Setting, layout: Layout, req: PlanRequest) -> np.ndarray:
    """Bounds ``[nx, 2]`` of the decision vector (every NLP backend uses these)."""
    return np.array(_bounds(setting, layout, req), dtype=float)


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
    extra: tuple[np.ndarray, np.ndarray] | None = None,
    box: str | None = None,
) -> tuple[np.ndarray, int, bool, str]:
    """Run SLSQP from ``x0``; returns ``(x, iterations, converged, message)``.

    ``objective=None`` uses the request's objective; ``"none"`` is a pure feasibility
    problem (stage 1 of the two-stage baseline). ``fixed_dt`` freezes the intervals.
    ``trust`` runs SLSQP inside a box trust region (robust; default): ``box`` names it in
    :data:`BOXES` (default: the objective's :attr:`~planners.objectives.Objective.box`;
    ``"restart"`` for feasibility problems). ``extra``: samples
    ``(seg, tau)`` added to the ``per_segment`` ones (:mod:`planners.problem.refine`).
    """
    prob = Problem(layout, setting, per_segment, extra=extra)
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
    box = box or (OBJECTIVES[name].box if name in OBJECTIVES else "restart")
    if box not in BOXES:
        raise ValueError(f"box={box!r} is not a trust region; choose one of {sorted(BOXES)}")
    return BOXES[box](fun, prob, cons, x0, bounds, layout, req.max_iter)


def _moving_box(fun, prob, cons, x0, bounds, layout, max_iter):
    """:func:`~planners.problem.moving_box.moving_box` on the stacked rows (equality rows
    first, as the kernel wants them)."""
    def rows(x):
        c, j = prob.inequalities(x)
        if len(cons) == 1:
            return c, j
        return (np.concatenate([*(con["fun"](x) for con in cons[1:]), c]),
                np.concatenate([*(con["jac"](x) for con in cons[1:]), j]))
    return moving_box(fun, rows, len(cons) - 1, x0, bounds, layout.n_q, max_iter)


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
    r0, r_max, r_min = TRUST_RADIUS
    radius, iters, converged, msg = r0, 0, False, "trust region shrank"
    while iters < max_iter and radius > r_min:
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

        res = _slsqp(fun, x, box, cons, TRUST_INNER_ITER, callback=track)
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
            radius = min(r_max, radius * 1.5)
        else:
            radius *= 0.4
    if vx <= 1e-6 and not converged:
        converged, msg = True, msg + " at a feasible point"
    return x, iters, converged and vx <= 1e-6, msg


BOXES = {"restart": _trust_region, "moving": _moving_box}
"""Trust-region name -> solver ``(fun, prob, cons, x0, bounds, layout, max_iter) -> (x,
iterations, converged, message)``: a fresh SLSQP call per box, or SLSQP's kernel in a box
that moves between iterations (:mod:`~planners.problem.moving_box`)."""
