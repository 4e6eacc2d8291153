"""A strong two-stage method: the one-stage minimum-LENGTH path, then its time-optimal timing.

Stage 1 is the one-stage planner with the length objective
(:func:`planners.one_stage.attempt`, or IPOPT with ``--solver ipopt``) from the same
initial trajectory as the two-stage baseline (every interval ``dt_init``, 2 s by default);
stage 2 is the two-stage baseline's TOPP-RA retiming
(:func:`planners.baselines.two_stage.stage2`) of exactly that path under the same joint
velocity and acceleration limits. The result is judged by the same dense check (same
K_bf band) as every method. Where the plain ``two-stage`` path stage has no objective (as
in the paper), this one asks how much of the one-stage method's gain comes from a short
path rather than from optimising path and timing together.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from planners.baselines.two_stage import (
    StageResult,
    geometric_ok,
    multi_start,
    stage2,
)
from planners.one_stage import Attempt, attempt, attempt_ipopt
from planners.problem import Layout, Setting, make_setting
from planners.problem.solve import optimise
from planners.request import PlanRequest
from planners.result import PlanResult

METHOD = "two-stage-length"
PATH_OBJECTIVE = "length"


def length_request(req: PlanRequest) -> PlanRequest:
    """The stage-1 request: ``req`` with the length objective and a free duration."""
    return dataclasses.replace(req, objective=PATH_OBJECTIVE, finish_time=None)


def _path(req_len: PlanRequest, setting_len: Setting, x0: np.ndarray) -> Attempt:
    if req_len.solver == "ipopt":
        return attempt_ipopt(req_len, setting_len, x0)
    return attempt(req_len, setting_len, x0)


def two_stage_length(req: PlanRequest, setting: Setting, req_len: PlanRequest,
                     setting_len: Setting, x0: np.ndarray) -> StageResult:
    """Minimum-length path from ``x0`` (stage 1), then TOPP-RA on it (stage 2).

    A retimed trajectory that fails the dense check on a path constraint (its samples
    sit elsewhere on the path) has its path re-optimised once on twice the samples.
    """
    a = _path(req_len, setting_len, x0)
    x, it, chk1 = a.x, a.iterations, a.check
    if not geometric_ok(chk1):
        name, v = max(((k, v) for k, v in chk1.violations.items()), key=lambda kv: kv[1])
        return StageResult(x, it, chk1, None, None,
                           f"stage 1 found no feasible minimum-length path: {name!r} violated by {v:.3g}")
    out: StageResult | None = None
    for refine in (False, True):
        res = stage2(req, setting, x)
        if isinstance(res, str):
            return StageResult(x, it, chk1, None, None, res)
        rt, chk = res
        name, v = chk.worst()
        msg = "ok" if chk.ok else f"retimed path fails the dense check: {name!r} violated by {v:.3g}"
        out = StageResult(x, it, chk1, rt, chk, msg)
        if chk.ok or geometric_ok(chk) or refine:
            break
        layout = Layout(req.n_segments)
        x2, it2, _, _ = optimise(req_len, setting_len, layout, x, 2 * req.per_segment)
        it += it2
        x = x2
    return out


def plan(req: PlanRequest) -> PlanResult:
    """Plan with ``two-stage-length`` (multi-start over the stage-1 initial trajectories)."""
    if req.finish_time is not None:
        raise ValueError(f"method {METHOD!r} is time-optimal: finish_time is not supported")
    t0 = time.perf_counter()
    setting = make_setting(req)
    req_len = length_request(req)
    setting_len = make_setting(req_len)
    return multi_start(
        req, setting, METHOD, lambda x0: two_stage_length(req, setting, req_len, setting_len, x0),
        t0, {"path_objective": PATH_OBJECTIVE, "solver": req.solver, "fallback": False})
