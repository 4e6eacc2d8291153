"""Registry of planning methods: ``--method`` name -> ``plan(request) -> PlanResult``.

:data:`METHODS` is the one table of methods. A method's module is imported only when it
is first used (the command line's ``--help`` imports no planner), and a missing optional
dependency is one clear :class:`MethodUnavailable` error naming the method and the package.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from planners.request import PlanRequest
    from planners.result import PlanResult

Planner = Callable[..., "PlanResult"]
"""``plan(request, **options) -> PlanResult``."""


class MethodUnavailable(ImportError):
    """A method whose optional dependency is not installed."""


@dataclass(frozen=True)
class Method:
    """A planning method: its name, the module and function that plan, what it needs."""

    name: str
    module: str
    summary: str
    requires: tuple[str, ...] = ()
    """Optional packages the module imports (named in the error when one is missing)."""
    function: str = "plan"
    """The module's ``plan(request) -> PlanResult`` function."""

    def load(self) -> Planner:
        """The method's plan function (imports its module on first use)."""
        try:
            module = importlib.import_module(self.module)
        except ModuleNotFoundError as err:
            missing = (err.name or "").split(".")[0]
            if missing in self.requires:
                raise MethodUnavailable(
                    f"method {self.name!r} needs the optional package {missing!r}, which is "
                    f"not installed (pip install {missing})"
                ) from None
            raise
        return getattr(module, self.function)

    def __call__(self, req: PlanRequest, **options: Any) -> PlanResult:
        return self.load()(req, **options)


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("one-stage", "planners.one_stage",
               "waypoints and time intervals optimised together (the paper's method)"),
        Method("one-stage-warm", "planners.one_stage",
               "one-stage, time objective warm-started by minimum length and a time rescaling "
               "(SLSQP; a returned warm start is flagged extra.fallback)",
               function="plan_warm"),
        Method("two-stage", "planners.baselines.two_stage",
               "a feasible path first, then its time-optimal timing (toppra)",
               requires=("toppra",)),
        Method("two-stage-length", "planners.two_stage_length",
               "the one-stage minimum-length path, then its time-optimal timing (toppra)",
               requires=("toppra",)),
        Method("three-phase", "planners.baselines.three_phase",
               "penetrate, drag and curl: grid search for the best classical scoop"),
    )
}
"""Method name -> :class:`Method`; the command line's ``--method`` choices."""


def get_method(name: str) -> Planner:
    """The ``plan`` function of method ``name`` (``ValueError`` if unknown,
    :class:`MethodUnavailable` if its optional dependency is missing)."""
    if name not in METHODS:
        raise ValueError(f"method={name!r} is unknown; allowed: {', '.join(sorted(METHODS))}")
    return METHODS[name].load()
