"""Dense re-check of a trajectory against every constraint, independent of the optimizer.

Works on plain samples ``t, q, qd, qdd`` (3 active joints: boom, stick, bucket), so the
one-stage, two-stage and three-phase methods are all judged by exactly the same test:
every constraint of :data:`~planners.problem.constraints.CONSTRAINTS` in natural units,
on the margin-free :func:`~planners.problem.setting.check_setting`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from planners.problem.constraints import CONSTRAINTS, RULE_TOL, TOLERANCES
from planners.problem.samples import DenseSamples, dense_times
from planners.problem.setting import Setting
from planners.result import Sampler


@dataclass(frozen=True)
class DenseCheck:
    """Violations (>= 0, natural units) per constraint and the dense metrics.

    ``kbf``: fill factor; ``joint_length`` (rad^2): the paper's
    ``sum_i ||q_{i+1} - q_i||^2`` over the samples; ``duration`` (s); ``tip [m, 3]`` (m)
    and ``heading [m, 3]``: world tip positions and headings.
    """

    violations: dict[str, float]
    kbf: float
    joint_length: float
    duration: float
    tip: np.ndarray = field(repr=False)
    heading: np.ndarray = field(repr=False)

    @property
    def max_violation(self) -> float:
        return float(max(self.violations.values()))

    @property
    def ok(self) -> bool:
        """Every violation within its constraint's tolerance."""
        return all(v <= TOLERANCES.get(k, RULE_TOL) for k, v in self.violations.items())

    def worst(self) -> tuple[str, float]:
        """Name and size of the largest violation."""
        k = max(self.violations, key=self.violations.get)
        return k, self.violations[k]


def check_samples(
    setting: Setting, t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
) -> DenseCheck:
    """Check dense samples (``t`` uniform from 0 to the duration, s) against every constraint."""
    s = DenseSamples(setting, q, qd, qdd)
    return DenseCheck(
        violations={c.name: c.violation(s, setting) for c in CONSTRAINTS},
        kbf=float(s.fill_factor[0]),
        joint_length=float(np.sum(np.diff(q, axis=0) ** 2)),
        duration=float(t[-1] - t[0]),
        tip=s.tips_world,
        heading=setting.plane.vec_to_world(s.dig.h),
    )


def dense_check(setting: Setting, sampler: Sampler, duration: float) -> tuple[DenseCheck, np.ndarray]:
    """The dense check of a six-joint trajectory over ``[0, duration]`` s, and its times."""
    t = dense_times(duration)
    q, qd, qdd = sampler(t)
    return check_samples(setting, t, q[:, 1:4], qd[:, 1:4], qdd[:, 1:4]), t
