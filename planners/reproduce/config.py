"""What ``python -m planners reproduce`` runs: the full configuration and ``--quick``."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from planners.compare.conditions import CONDITIONS

PARTS = ("table1", "table2", "narrow", "sensitivity", "kbf")
"""The parts of the reproduction (``--parts``)."""

KBF_CONDITIONS: tuple[tuple[str, str, float], ...] = (
    ("flat-slow", "flat:-0.03", 10.0),
    ("slope-slow", "slope:-0.03:-10", 10.0),
    ("flat-fast", "flat:-0.03", 5.0),
    ("slope-fast", "slope:-0.03:-10", 5.0),
)
"""Section V-A's four conditions: ``(name, terrain spec, finish time s)``. The slope is
``slope:-0.03:-10``: 10 deg, rising *towards* the robot (falling away from it), the same
height as the flat terrain at x = 0.6 m. The paper shows no slope angle; its explanation
of the slope's extra soil ("it is hard to push the front soils away since they are
pressed by the above soils") describes a bucket dragged up a slope, i.e. a surface that
rises in the bucket's direction of travel, which is towards the robot. 10 deg is inside
the env's own slope randomisation (+-12 deg) and keeps every start reachable."""


@dataclass(frozen=True)
class ReproduceConfig:
    """One reproduction run (saved beside its results; ``--resume`` matches its parts)."""

    quick: bool = False
    conditions: tuple[str, ...] = tuple(c.name for c in CONDITIONS)
    seed: int = 0
    kbf_width: float = 0.25
    narrow_width: float = 0.05
    t1_starts: int = 4
    t2_starts: int = 5
    t2_methods: tuple[str, ...] = ("two-stage", "two-stage-length", "one-stage", "one-stage-warm")
    narrow_conditions: tuple[str, ...] | None = None
    """Conditions of the narrow-band run (``None``: the same as ``conditions``)."""
    narrow_starts: int | None = None
    narrow_methods: tuple[str, ...] | None = None
    """Methods of the narrow-band run (``None``: ``t2_methods``)."""
    cones: tuple[float, ...] = (60.0, 75.0, 90.0)
    sens_conditions: tuple[str, ...] = ("x0.6_z0_k2", "x0.8_z-0.1_k2")
    sens_starts: int = 2
    sens_methods: tuple[str, ...] = ("two-stage", "two-stage-length", "one-stage")
    kbf_conditions: tuple[tuple[str, str, float], ...] = KBF_CONDITIONS
    kbf_levels: tuple[float, ...] = (1.0, 1.5, 2.0, 2.5, 3.0, 3.5)
    kbf_trials: int = 20
    kbf_band_width: float = 0.1
    kbf_plan_starts: int = 4
    parts: tuple[str, ...] = PARTS

    def __post_init__(self) -> None:
        for p in self.parts:
            if p not in PARTS:
                raise ValueError(f"part {p!r} is unknown; allowed: {', '.join(PARTS)}")
        names = {c.name for c in CONDITIONS}
        for c in (*self.conditions, *self.sens_conditions, *(self.narrow_conditions or ())):
            if c not in names:
                raise ValueError(f"condition {c!r} is unknown; allowed: {', '.join(sorted(names))}")
        for name in ("t1_starts", "t2_starts", "sens_starts", "kbf_trials", "kbf_plan_starts"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}={getattr(self, name)} is invalid: it must be >= 1")
        if not self.kbf_levels:
            raise ValueError("kbf_levels is empty")

    @classmethod
    def quick_config(cls, **kw: Any) -> ReproduceConfig:
        """``--quick``: a small subset that runs in about a minute on two cores."""
        base = dict(
            quick=True, conditions=("x0.8_z-0.1_k3",), t1_starts=1, t2_starts=1,
            t2_methods=("two-stage", "two-stage-length", "one-stage", "one-stage-warm"),
            narrow_starts=1, cones=(60.0, 75.0, 90.0), sens_conditions=("x0.8_z-0.1_k3",),
            sens_starts=1, sens_methods=("two-stage", "one-stage"),
            kbf_conditions=(KBF_CONDITIONS[0], KBF_CONDITIONS[1]), kbf_levels=(1.0, 2.0),
            kbf_trials=2, kbf_plan_starts=2,
        )
        base.update(kw)
        return cls(**base)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)
