"""The nonlinear program SLSQP sees: cached evaluations and the stacked constraint rows.

Decision vector: :class:`~planners.problem.layout.Layout`. Samples sit at fixed fractions
of each segment (:func:`~planners.problem.samples.optimizer_fractions`), so every sampled
quantity is smooth in ``x`` and all Jacobians are exact. Inequalities are SciPy's
``c(x) >= 0``, scaled to O(1): the rows of every optimizer constraint of
:data:`~planners.problem.constraints.CONSTRAINTS`, in its order.
"""

from __future__ import annotations

import numpy as np

from planners.problem.constraints import CONSTRAINTS, Constraint
from planners.problem.layout import Layout
from planners.problem.samples import Evaluation, optimizer_fractions
from planners.problem.setting import Setting
from planners.spline import FractionSampler


class Problem:
    """Caches one :class:`Evaluation` (and its rows) per decision vector for SciPy's callbacks."""

    def __init__(
        self,
        layout: Layout,
        setting: Setting,
        per_segment: int,
        constraints: tuple[Constraint, ...] = CONSTRAINTS,
        extra: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        self.layout = layout
        self.setting = setting
        self.constraints = tuple(c for c in constraints if c.in_optimizer)
        self.seg, self.tau = optimizer_fractions(layout.n, per_segment, extra, setting.end_taus)
        self.sampler = FractionSampler(layout.n, self.seg, self.tau)
        self._ev: Evaluation | None = None
        self._cons: tuple[np.ndarray, np.ndarray] | None = None
        self.n_evals = 0

    def evaluate(self, x: np.ndarray) -> Evaluation:
        """The samples of ``x`` (recomputed only when ``x`` changes)."""
        x = np.asarray(x, dtype=float)
        if self._ev is None or not np.array_equal(self._ev.x, x):
            self._ev = Evaluation(x.copy(), self.layout, self.setting, self.sampler)
            self._cons = None
            self.n_evals += 1
        return self._ev

    def rows(self, x: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Each optimizer constraint's rows ``(c, dc/dx)`` at ``x``, by name."""
        ev = self.evaluate(x)
        return {c.name: c.rows(ev, self.setting) for c in self.constraints}

    def inequalities(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """All rows ``c [r]`` and ``dc/dx [r, nx]`` at ``x`` (cached)."""
        ev = self.evaluate(x)
        if self._cons is None:
            parts = [c.rows(ev, self.setting) for c in self.constraints]
            self._cons = (
                np.concatenate([c for c, _ in parts]),
                np.concatenate([j for _, j in parts]),
            )
        return self._cons
