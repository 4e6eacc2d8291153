"""A method's outcome as a :class:`~planners.result.PlanResult` (shared by every method).

:func:`result_from` judges a trajectory by the dense check (a ``"success"`` that fails
it becomes ``"failed"``) and fills in its samples and metrics; :func:`no_trajectory`
reports an outcome without one.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from excav_gym.robot_model import urdf_path
from planners.problem.check import dense_check
from planners.problem.setting import Setting, check_setting
from planners.request import PlanRequest
from planners.result import PlanResult, Sampler


def request_summary(req: PlanRequest) -> dict[str, Any]:
    """The request's fields echoed in the plan JSON."""
    return {
        "terrain": req.terrain_spec,
        "start_x": req.start_x,
        "kbf": list(req.kbf),
        "vmax": req.vmax,
        "finish_time": req.finish_time,
        "seed": req.seed,
        "n_segments": req.n_segments,
    }


def _bucket(req: PlanRequest) -> dict[str, float]:
    return {"width": req.robot.bucket.width, "volume": req.robot.bucket.volume}


def result_from(
    req: PlanRequest,
    setting: Setting,
    method: str,
    status: str,
    message: str,
    sampler: Sampler,
    duration: float,
    knots_t: np.ndarray,
    knots_q3: np.ndarray,
    solve_time: float,
    iterations: int,
    extra: dict[str, Any] | None = None,
) -> PlanResult:
    """A :class:`PlanResult` with dense samples and metrics of the six-joint ``sampler``
    over ``duration`` (s); knots at times ``knots_t [k]`` (s), boom/stick/bucket
    ``knots_q3 [k, 3]`` (rad)."""
    chk, t = dense_check(check_setting(setting, req), sampler, duration)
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
        bucket=_bucket(req),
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


def no_trajectory(
    req: PlanRequest,
    method: str,
    status: str,
    message: str,
    solve_time: float,
    extra: dict[str, Any],
    iterations: int = 0,
) -> PlanResult:
    """A :class:`PlanResult` without a trajectory (no start, or no candidate at all)."""
    return PlanResult(
        status=status, message=message, method=method, objective=req.objective,
        request=request_summary(req), bucket=_bucket(req), urdf=urdf_path(req.robot.bucket),
        knots_t=np.zeros(0), knots_q=np.zeros((0, 6)), solve_time_s=solve_time,
        iterations=iterations, extra=extra,
    )
