"""Registry of planning methods: ``--method`` name -> ``plan(request) -> PlanResult``."""

from __future__ import annotations

from collections.abc import Callable

from planners import one_stage
from planners.request import PlanRequest
from planners.result import PlanResult

METHODS: dict[str, Callable[[PlanRequest], PlanResult]] = {"one-stage": one_stage.plan}
"""Method name -> planner function. Baselines register themselves in :func:`_register`."""


def _register() -> None:
    try:
        from planners import baselines  # noqa: F401  (registers three-phase / two-stage)
    except ImportError:  # pragma: no cover - baselines optional while being built
        pass


_register()


def get_method(name: str) -> Callable[[PlanRequest], PlanResult]:
    if name not in METHODS:
        raise ValueError(f"method={name!r} is unknown; allowed: {', '.join(sorted(METHODS))}")
    return METHODS[name]
