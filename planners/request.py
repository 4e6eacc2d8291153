"""Typed planning request and its validation (one-line ``ValueError`` on bad input)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from excav_gym.config import RobotConfig, RuleConfig
from excav_gym.terrain import Heightmap, parse_spec

SOLVERS = ("slsqp", "ipopt")
"""NLP backends of the one-stage method: SciPy SLSQP (default) or IPOPT through CasADi."""
BOXES = ("restart", "moving")
"""Trust regions of the SLSQP backend (:data:`planners.problem.solve.BOXES` holds them):
a fresh SLSQP call per box, or one kernel run in a box that moves between iterations."""


@dataclass(frozen=True)
class PlanRequest:
    """What to plan: terrain, entry point, fill-factor range, objective and limits.

    ``start_x``/``start_y``: world position (m) where the tip enters the terrain.
    ``kbf``: ``(lo, hi)`` bucket fill factor range. ``objective``: a key of
    :data:`planners.objectives.OBJECTIVES`. ``finish_time``: fixed ``sum(dt)`` (s) or
    ``None``. ``vmax``: joint velocity cap (rad/s) or ``None`` for the robot's own cap.
    ``n_segments``: spline segments (``n``, waypoints ``n + 1``); ``per_segment``:
    optimizer samples per segment; ``dt_init``: initial intervals (s) or ``None`` for
    automatic; ``n_starts``: maximum multi-starts; ``min_feasible``: stop after this many
    feasible results; ``seed``: multi-start seed. ``solver``: one of :data:`SOLVERS`.
    ``box``: the SLSQP trust region, one of :data:`BOXES`, or ``None`` for the objective's
    own (:attr:`planners.objectives.Objective.box`: ``"moving"`` for time).
    """

    terrain: Heightmap
    start_x: float
    kbf: tuple[float, float]
    objective: str = "length"
    terrain_spec: str = "custom"
    start_y: float = 0.0
    finish_time: float | None = None
    vmax: float | None = None
    amax: float | None = None
    n_segments: int = 6
    per_segment: int = 5
    dt_bounds: tuple[float, float] = (0.1, 6.0)
    dt_init: float | None = None
    n_starts: int = 8
    min_feasible: int = 1
    max_iter: int = 150
    seed: int = 0
    robot: RobotConfig = field(default_factory=RobotConfig)
    rules: RuleConfig = field(default_factory=RuleConfig)
    n_slices: int = 5
    solver: str = "slsqp"
    box: str | None = None

    def __post_init__(self) -> None:
        if self.solver not in SOLVERS:
            raise ValueError(f"solver={self.solver!r} is unknown; allowed: {', '.join(SOLVERS)}")
        if self.box is not None and self.box not in BOXES:
            raise ValueError(f"box={self.box!r} is unknown; allowed: {', '.join(BOXES)} (or none)")
        lo, hi = self.kbf
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo <= 0 or lo > hi:
            raise ValueError(f"kbf=({lo}, {hi}) is invalid: need 0 < lo <= hi")
        for name in ("vmax", "amax", "finish_time", "dt_init"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}={v!r} is invalid: it must be a number > 0")
        if not math.isfinite(self.start_x):
            raise ValueError(f"start_x={self.start_x!r} is invalid: it must be finite (m)")
        if self.n_segments < 3:
            raise ValueError(f"n_segments={self.n_segments} is invalid: it must be >= 3")
        if self.per_segment < 2:
            raise ValueError(f"per_segment={self.per_segment} is invalid: it must be >= 2")
        if self.n_starts < 1 or self.min_feasible < 1:
            raise ValueError(
                f"n_starts={self.n_starts}, min_feasible={self.min_feasible}: both must be >= 1"
            )
        a, b = self.dt_bounds
        if not 0 < a < b:
            raise ValueError(f"dt_bounds={self.dt_bounds} is invalid: need 0 < lower < upper (s)")
        if self.finish_time is not None and not (
            a * self.n_segments <= self.finish_time <= b * self.n_segments
        ):
            raise ValueError(
                f"finish_time={self.finish_time} s is invalid: allowed "
                f"[{a * self.n_segments:g}, {b * self.n_segments:g}] s for {self.n_segments} segments"
            )

    @property
    def velocity_cap(self) -> float:
        return self.vmax if self.vmax is not None else self.robot.velocity_cap

    @property
    def acceleration_cap(self) -> float:
        return self.amax if self.amax is not None else self.robot.acceleration_limit

    @classmethod
    def from_spec(cls, terrain: str, **kw) -> PlanRequest:
        """Build a request from a terrain spec string (docs/design.md section 4)."""
        return cls(terrain=parse_spec(terrain), terrain_spec=terrain, **kw)
