"""Objective registry: each objective is one function of an evaluated trajectory.

``fn(ev) -> (value, gradient [nx])`` where ``ev`` is a
:class:`planners.problem.Evaluation`. Add torque or energy objectives by registering one
more function here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # numpy is imported where it is used: the command line's --help needs none
    import numpy as np


def joint_length(ev) -> tuple[float, np.ndarray]:
    """The paper's length ``sum_i ||s(t_{i+1}) - s(t_i)||^2`` over the samples (rad^2)."""
    import numpy as np

    d = np.diff(ev.q, axis=0)  # [m-1, 3]
    dx = ev.q_x[1:] - ev.q_x[:-1]  # [m-1, 3, nx]
    return float(np.sum(d * d)), 2.0 * (d.ravel() @ dx.reshape(-1, dx.shape[-1]))


def total_time(ev) -> tuple[float, np.ndarray]:
    """Total duration ``sum(dt)`` (s)."""
    import numpy as np

    g = np.zeros(ev.layout.nx)
    g[ev.layout.dt_slice] = 1.0
    return float(np.sum(ev.dt)), g


@dataclass(frozen=True)
class Objective:
    """An objective and how the solver should treat it.

    ``scale`` makes the value O(1) for SLSQP; ``trust_region``: plain SLSQP diverges on
    it (the linear time objective collapses every interval at once), so it runs inside
    the box trust region; ``aggregate_limits``: joint velocity/acceleration limits enter
    as one smooth (KS) constraint per joint and sign over ``"all"`` samples, per
    ``"segment"``, or one row per sample (``"none"``): fewer rows make SLSQP faster, but
    one KS over the whole path is too blunt when those limits are active (minimum time).
    ``warm_start``: the warm start of method ``one-stage-warm`` only (the default
    ``one-stage`` never uses it): solve this (fast) objective first and start from its
    result; ``rescale_time``: then scale all intervals uniformly until the fastest sample
    meets its limit (the path, and so every path constraint, is unchanged by that).
    ``end_taus``: fractions of the first and last segment with an extra optimizer sample
    next to both ends (:func:`planners.problem.samples.optimizer_fractions`);
    ``weighted_rules``: the optimizer linearises the norm-weighted forms of rules 4 and 5
    first (:data:`excav_gym.rules.WEIGHTED_RULES`), and re-solves with the rules' own rows
    where the dense check still fails (:func:`planners.one_stage.attempt`);
    ``box``: its trust region, a name in :data:`planners.problem.solve.BOXES` (``"moving"``:
    one quasi-Newton matrix across boxes; ``"restart"``: a fresh SLSQP call per box).
    """

    fn: Callable
    scale: float = 1.0
    trust_region: bool = False
    aggregate_limits: str = "all"
    warm_start: str | None = None
    rescale_time: bool = False
    end_taus: tuple[float, ...] = (0.02,)
    weighted_rules: bool = False
    box: str = "restart"

    def __call__(self, ev) -> tuple[float, np.ndarray]:
        return self.fn(ev)


OBJECTIVES: dict[str, Objective] = {
    "length": Objective(joint_length, scale=1.0),
    "time": Objective(
        total_time, scale=0.05, trust_region=True, aggregate_limits="none",
        warm_start="length", rescale_time=True, end_taus=(0.02, 0.05, 0.1),
        weighted_rules=True, box="moving",
    ),
}
"""Objective name -> :class:`Objective`; the command line's ``--objective`` choices.

The time objective has two more end samples: a time-optimal motion brakes hard into rest,
and its direction turned counter-clockwise between the samples there (rule 4 failed on the
dense check; 2026-12-21, the 12 conditions from two perturbed starts: 24/24 with them
against 20/24). The length objective keeps one: with three, its minimum-length paths ended
so that TOPP-RA reported them uncontrollable (two-stage-length 2/12 against 12/12). The
time objective's weighted rows converge 2-4x faster on the 12 conditions but pass the
dense check less often on random terrain (25/33 alone, 31/33 with the re-solve on the
rules' own rows, 33/33 with those rows only); see docs/results/planner_weighted_rules."""
