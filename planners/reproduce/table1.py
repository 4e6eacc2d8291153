"""Table I, fair: the three-phase baseline searched until its optimum is inside the grid,
refined continuously, against the one-stage minimum length, in both metrics.

:func:`search_grid` runs the baseline's exhaustive grid search
(:func:`planners.baselines.three_phase.plan`) from the default grid and, while the best
point sits on an end of the ``l_p``, ``alpha_p`` or ``r`` axis, adds two values beyond that
end (lengths x 1.5 per step, angles 5 deg per step, within (0.005, 1) m and (1, 89) deg)
and searches again. The drag length ``l_d`` is not a grid axis: the grid places it where
the fill factor falls in the band, and ``l_d = 0`` is a physical bound (no drag), reported
as ``l_d_zero``. :func:`refine` then runs Nelder-Mead over ``(l_p, alpha_p, l_d, r)`` from
the best grid point on the same dense check (an infeasible point scores ``+inf``), so the
reported three-phase length is a local optimum of the continuous parameterisation.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from planners.baselines import three_phase as tp
from planners.compare.conditions import Condition
from planners.problem import dense_times, make_setting
from planners.reproduce.common import active_q, arc_length, guarded, request, squared_length

AXES = ("l_p", "alpha_p_deg", "r")
LENGTH_RANGE = (0.005, 1.0)
ANGLE_RANGE = (1.0, 89.0)
MAX_ROUNDS = 8


def _extend(values: tuple[float, ...], side: int, angle: bool) -> tuple[float, ...]:
    v = sorted(values)
    lo, hi = ANGLE_RANGE if angle else LENGTH_RANGE
    new = []
    for k in (1, 2):
        if angle:
            x = v[-1] + 5.0 * k if side > 0 else v[0] - 5.0 * k
        else:
            x = v[-1] * 1.5**k if side > 0 else v[0] / 1.5**k
        if lo <= x <= hi:
            new.append(round(x, 6))
    return tuple(sorted(set(v) | set(new)))


def _on_ends(grid: tp.ThreePhaseGrid, params: dict[str, float]) -> dict[str, int]:
    """Axis -> -1 (at its low end), +1 (high end) for the axes where the best point sits
    on an end that could still be extended."""
    out = {}
    for ax in AXES:
        vals = sorted(getattr(grid, ax))
        x = params[ax]
        angle = ax == "alpha_p_deg"
        lo, hi = ANGLE_RANGE if angle else LENGTH_RANGE
        tol = 1e-6 * max(1.0, abs(x))
        if abs(x - vals[-1]) <= tol and _extend(tuple(vals), +1, angle) != tuple(vals):
            out[ax] = +1
        elif abs(x - vals[0]) <= tol and len(vals) > 1 and _extend(tuple(vals), -1, angle) != tuple(vals):
            out[ax] = -1
        elif len(vals) == 1:
            out[ax] = +1
        del lo, hi
    return out


def search_grid(req, grid: tp.ThreePhaseGrid | None = None, max_rounds: int = MAX_ROUNDS):
    """Grid search, widening the axes the optimum sits on; ``(result, grid, rounds)``."""
    grid = grid or tp.ThreePhaseGrid()
    history = []
    res = None
    for rnd in range(max_rounds):
        res = tp.plan(req, grid=grid)
        p = (res.extra or {}).get("params")
        ends = _on_ends(grid, p) if res.success and p else {}
        history.append({"round": rnd, "status": res.status, "joint_length": float(res.joint_length),
                        "grid": {ax: list(getattr(grid, ax)) for ax in AXES},
                        "on_ends": ends})
        if not res.success or not ends:
            break
        kw = {ax: _extend(getattr(grid, ax), side, ax == "alpha_p_deg")
              for ax, side in ends.items()}
        grid = replace(grid, **kw)
    return res, grid, history


def refine(req, params: dict[str, float], grid: tp.ThreePhaseGrid, maxfev: int = 400):
    """Nelder-Mead over ``(l_p, alpha_p, l_d, r)`` from ``params`` on the dense check;
    ``(candidate, evaluations)`` (the candidate passes the dense check)."""
    from scipy.optimize import minimize

    setting = make_setting(req)
    x0 = np.array([params["l_p"], params["alpha_p"], params["l_d"], params["r"]], dtype=float)
    scale = np.array([0.05, 0.2, 0.05, 0.05])
    best: dict[str, Any] = {"f": math.inf, "cand": None}
    count = [0]

    def f(u):
        x = x0 + u * scale
        l_p, a, l_d, r = x
        if l_p < LENGTH_RANGE[0] or r < LENGTH_RANGE[0] or l_d < 0.0 or not 0.0 < a < 0.5 * math.pi:
            return 1e6
        count[0] += 1
        try:
            cand = tp.evaluate(req, setting, tp.ThreePhaseParams(l_p, a, l_d, r), grid)
        except ValueError:
            cand = None
        if cand is None or not cand.check.ok:
            return 1e6
        val = cand.check.joint_length
        if val < best["f"]:
            best.update(f=val, cand=cand)
        return val

    f(np.zeros(4))
    simplex = np.vstack([np.zeros(4), 0.1 * np.eye(4)])
    minimize(f, np.zeros(4), method="Nelder-Mead",
             options={"maxfev": maxfev, "xatol": 1e-4, "fatol": 1e-7, "initial_simplex": simplex})
    return best["cand"], count[0]


def _candidate_metrics(req, cand) -> dict[str, float]:
    setting = make_setting(req)
    sampler = tp._sampler(setting, req.robot, cand.path)
    q = sampler(dense_times(cand.path.duration))[0][:, 1:4]
    return {"joint_length": squared_length(q), "arc_length": arc_length(q),
            "duration": float(cand.path.duration), "kbf": float(cand.check.kbf)}


def _params_out(p: dict[str, float], grid: tp.ThreePhaseGrid, ends: dict[str, int]) -> dict[str, Any]:
    out = {k: float(p[k]) for k in ("l_p", "alpha_p", "l_d", "r")}
    out["alpha_p_deg"] = math.degrees(out["alpha_p"])
    out["on_bound"] = bool(ends)
    out["on_bound_axes"] = sorted(ends)
    out["l_d_zero"] = bool(out["l_d"] <= 1e-6)
    out["grid_ranges"] = {ax: [min(getattr(grid, ax)), max(getattr(grid, ax))] for ax in AXES}
    return out


def run_condition(cond: dict[str, Any], kbf_width: float = 0.25, starts: int = 4, seed: int = 0,
                  cone_deg: float | None = None, refine_fev: int = 400) -> dict[str, Any]:
    """Three-phase (search + refinement) and one-stage (best of ``starts``) on ``cond``."""
    c = Condition(**cond)
    t0 = time.perf_counter()
    req = request(c, "length", kbf_width, cone_deg)
    methods: dict[str, Any] = {}
    # three-phase: widened grid, then continuous refinement
    t = time.perf_counter()
    (out, err) = guarded(lambda: search_grid(req))
    tp_row: dict[str, Any] = {"status": "failed", "message": err}
    if out is not None:
        res, grid, history = out
        tp_row = {"status": res.status, "message": res.message, "grid_rounds": len(history),
                  "grid_history": history}
        if res.success:
            p = res.extra["params"]
            ends = _on_ends(grid, p)
            tp_row["grid_best"] = {"joint_length": float(res.joint_length),
                                   "arc_length": arc_length(active_q(res)),
                                   "params": _params_out(p, grid, ends)}
            cand, nfev = refine(req, p, grid, refine_fev)
            m = _candidate_metrics(req, cand)
            rp = {"l_p": cand.params.l_p, "alpha_p": cand.params.alpha_p,
                  "l_d": cand.params.l_d, "r": cand.params.r}
            tp_row.update(m, params=_params_out(rp, grid, _on_ends(grid, {**rp, "alpha_p_deg": math.degrees(rp["alpha_p"])})),
                          refine_evaluations=nfev,
                          refine_gain=1.0 - m["joint_length"] / float(res.joint_length))
            # the refined point is continuous: "on_bound" is the grid verdict of its start
            tp_row["params"]["on_bound"] = bool(ends)
            tp_row["params"]["on_bound_axes"] = sorted(ends)
    tp_row["solve_time_s"] = time.perf_counter() - t
    tp_row["successes"] = int(tp_row["status"] == "success")
    methods["three-phase"] = tp_row
    # one-stage, length objective, best of the starts
    from planners.one_stage import plan

    t = time.perf_counter()
    req1 = request(c, "length", kbf_width, cone_deg, n_starts=starts, min_feasible=starts, seed=seed)
    res, err = guarded(lambda: plan(req1))
    row: dict[str, Any] = {"status": "failed", "message": err}
    if res is not None:
        ex = res.extra or {}
        row = {"status": res.status, "message": res.message, "kbf": float(res.kbf),
               "duration": float(res.duration),
               "successes": int(ex.get("feasible_starts", 0)) - int(ex.get("fallback_starts", 0)),
               "fallbacks": int(ex.get("fallback_starts", 0)), "starts": int(ex.get("starts", starts))}
        if res.success:
            q = active_q(res)
            row.update(joint_length=float(res.joint_length), arc_length=arc_length(q))
    row["solve_time_s"] = time.perf_counter() - t
    methods["one-stage"] = row
    return {"name": c.name, "condition": cond, "kbf_band": [c.kbf, c.kbf + kbf_width],
            "cone_deg": cone_deg, "methods": methods, "wall_time_s": time.perf_counter() - t0}
