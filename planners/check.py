"""Dense re-check of a trajectory against every constraint, independent of the optimizer.

Works on plain samples ``t, q, qd, qdd`` (3 active joints: boom, stick, bucket), so the
one-stage, two-stage and three-phase methods are all judged by exactly the same test.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from excav_gym.rules import evaluate_rules, path_samples, rule_summary
from excav_gym.swept_volume import swept_volume
from planners.problem import Setting

DENSE_SAMPLES = 241
RULE_TOL = 1e-6
LIMIT_RTOL = 1e-3


@dataclass(frozen=True)
class DenseCheck:
    """Violations (>= 0, natural units) per constraint group and the dense metrics."""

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
        v = self.violations
        return all(
            v[k] <= (LIMIT_RTOL if k in ("velocity", "acceleration") else RULE_TOL) for k in v
        )

    def worst(self) -> tuple[str, float]:
        """Name and size of the largest violation."""
        k = max(self.violations, key=self.violations.get)
        return k, self.violations[k]


def check_samples(
    setting: Setting, t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
) -> DenseCheck:
    """Check dense samples (``t`` uniform from 0 to the duration) against every constraint."""
    arm = setting.arm
    q4 = np.concatenate([np.full((len(q), 1), setting.swing), q], axis=1)
    p = arm.tip_rz(q4)
    h = arm.heading(q4)
    z, slope = setting.terrain.profile(setting.plane, p[:, 0])
    rules = rule_summary(evaluate_rules(path_samples(p, h, z, slope), setting.rules))
    tips = setting.plane.to_world(p)
    vol = swept_volume(tips, setting.plane.normal, setting.terrain, setting.bucket_width,
                       setting.n_slices).volume
    kbf = vol / setting.bucket_volume
    lo, hi = setting.kbf
    clear = 0.0
    for pt in arm.points:
        pp = arm.point_rz(q4, pt)
        zz, _ = setting.terrain.profile(setting.plane, pp[:, 0])
        clear = max(clear, float(np.max(zz + pt.radius - pp[:, 1])))
    violations = {
        **rules,
        "kbf": float(max(0.0, lo - kbf, kbf - hi)),
        "start": float(max(0.0, abs(p[0, 0] - setting.r_start) - setting.start_tol)),
        "velocity": float(max(0.0, np.max(np.abs(qd)) / setting.vmax - 1.0)),
        "acceleration": float(max(0.0, np.max(np.abs(qdd)) / setting.amax - 1.0)),
        "positions": float(
            max(0.0, np.max(setting.q_lower - q), np.max(q - setting.q_upper))
        ),
        "clearance": float(max(0.0, clear)),
    }
    return DenseCheck(
        violations=violations,
        kbf=float(kbf),
        joint_length=float(np.sum(np.diff(q, axis=0) ** 2)),
        duration=float(t[-1] - t[0]),
        tip=tips,
        heading=setting.plane.vec_to_world(h),
    )
