"""Baselines of the paper's experiments: the three-phase and the two-stage methods.

Importing this package registers ``three-phase`` and ``two-stage`` in
:data:`planners.methods.METHODS` (``python -m planners plan --method ...``).
"""

from __future__ import annotations

from planners.baselines import three_phase, two_stage

__all__ = ["register", "three_phase", "two_stage"]


def register() -> None:
    """Add the baselines to the method registry (idempotent)."""
    # imported here: planners.methods imports this package while it is being initialised
    from planners import methods

    methods.METHODS.setdefault(three_phase.METHOD, three_phase.plan)
    methods.METHODS.setdefault(two_stage.METHOD, two_stage.plan)


register()
