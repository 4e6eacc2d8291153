"""Shared pieces of ``python -m planners reproduce``: requests, rule cones, metrics."""

from __future__ import annotations

import math
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from excav_gym.config import RuleConfig
from planners.compare.conditions import Condition
from planners.request import PlanRequest


def rules_for(cone_deg: float | None) -> RuleConfig:
    """The default rules, or every rule cone (rules 2, 3, 6, 7) set to ``cone_deg``."""
    if cone_deg is None:
        return RuleConfig()
    c = math.radians(float(cone_deg))
    return RuleConfig(entry_translation_cone=c, exit_translation_cone=c,
                      entry_heading_cone=c, exit_heading_cone=c)


def request(cond: Condition, objective: str, kbf_width: float, cone_deg: float | None = None,
            **kw: Any) -> PlanRequest:
    """The paper's request for ``cond``: flat terrain at ``z``, band ``(K, K + width)``."""
    return PlanRequest.from_spec(cond.terrain, start_x=cond.x,
                                 kbf=(cond.kbf, cond.kbf + kbf_width), objective=objective,
                                 rules=rules_for(cone_deg), **kw)


def arc_length(q: np.ndarray) -> float:
    """Joint arc length ``sum_i ||q_{i+1} - q_i||`` (rad) of dense samples ``q [m, 3]``."""
    q = np.asarray(q, dtype=float)
    return float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum()) if len(q) > 1 else 0.0


def squared_length(q: np.ndarray) -> float:
    """The paper's joint length ``sum_i ||q_{i+1} - q_i||^2`` (rad^2)."""
    q = np.asarray(q, dtype=float)
    return float(np.sum(np.diff(q, axis=0) ** 2)) if len(q) > 1 else 0.0


def active_q(res) -> np.ndarray:
    """Boom, stick and bucket of a plan's dense samples ``[m, 3]``."""
    return np.asarray(res.samples["q"], dtype=float)[:, 1:4]


def guarded(fn: Callable[[], Any]) -> tuple[Any, str | None]:
    """``fn()`` or ``(None, "crashed: ...")``: a crashing method is a failed run."""
    try:
        return fn(), None
    except Exception as err:  # noqa: BLE001
        frame = traceback.extract_tb(err.__traceback__)[-1]
        return None, (f"crashed: {type(err).__name__}: {err} "
                      f"(at {Path(frame.filename).name}:{frame.lineno})")


def jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
