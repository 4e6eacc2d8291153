"""Reproduce the paper's Tables I and II: the one-stage method against its baselines.

``python -m planners compare --table 1|2 [--starts N] [--workers W] [--out DIR]
[--figure CONDITION]`` runs the paper's 12 conditions -- entry points ``(x, z)`` =
(0.6, 0), (0.8, 0), (0.6, -0.1), (0.8, -0.1) m on flat terrain at height ``z``, times
``K_bf`` = 1, 2, 3 (requested as the range ``(K, K + kbf_width)``):

* Table I: the minimal joint-trajectory length of the three-phase grid search against
  the one-stage method with the length objective (best of ``starts`` initial
  trajectories);
* Table II: min, mean and standard deviation of the total time over ``starts`` initial
  trajectories (all initial intervals 2 s, seeds ``seed .. seed + starts - 1``, the same
  initial trajectory for both methods), two-stage against one-stage, time objective;

and the success rate of every method. Every plan is judged by the same dense check
(:mod:`planners.problem.check`); a plan that is not the method's own result (a returned
warm start, ``extra.fallback``) is counted under ``fallbacks``, never as a success. Outputs under ``DIR`` (all written atomically)::

    tableN/<condition>.json          one per condition, written as soon as it finishes
    tableN/plans/<condition>/<method>.json   the best plan of each method (DESIGN JSON)
    tableN.json, tableN.md           all conditions, the paper's values beside ours
    tableN_<condition>.png           joint trajectories and bucket paths, both methods

A rerun with ``--resume`` reuses the condition files of an identical configuration.
Aggregates follow the paper: the mean over conditions of the per-condition ratio
(one-stage / baseline); standard deviations are population values (``ddof=0``) over
the successful starts.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS: dict[str, str] = {
    **dict.fromkeys(
        ("BASELINE", "CONDITIONS", "KBFS", "METRIC", "OBJECTIVE", "POSITIONS", "TARGETS",
         "CompareConfig", "Condition", "load_paper_tables", "paper_values", "parse_condition"),
        "conditions",
    ),
    **dict.fromkeys(("compare", "run_condition"), "run"),
    "summarise": "aggregate",
    **dict.fromkeys(("markdown", "write_markdown_atomic"), "markdown"),
    "draw_figure": "figures",
    **dict.fromkeys(("add_arguments", "run_from_args"), "cli"),
}
"""Public name -> the submodule defining it (imported on first access)."""

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
