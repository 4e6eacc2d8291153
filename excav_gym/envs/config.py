"""Typed, frozen configuration of the digging environment (reward weights, task, env).

Every dataclass validates itself and raises ``ValueError`` naming the bad value. Units:
metres, radians unless a name ends in ``_deg``, seconds, m^3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from excav_gym.config import RobotConfig, RuleConfig
from excav_gym.soil import SoilRandomization
from excav_gym.terrain import HEIGHT_RANGE, WORKSPACE
from excav_gym.validate import fail, int_min, interval, is_finite, nonneg, one_of, pair, positive

PHYSICS_HZ = 240.0
REWARD_MODES = ("dense", "sparse")
TERRAIN_KINDS = ("flat", "slope", "random")


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (each term is reported as ``info["reward_<name>"]``).

    ``progress``: per unit increase of ``min(K_bf, hi)``; ``overfill``: per unit increase
    of ``max(K_bf - hi, 0)`` (a penalty); ``success``: terminal bonus; ``failure``:
    penalty on an unsuccessful termination; ``time``: penalty per step; ``effort``:
    penalty per unit ``sum(action**2)``; ``cost``: penalty per unit ``info["cost"]``
    (the ``cost_as_penalty`` lambda).
    """

    progress: float = 2.0
    overfill: float = 2.0
    success: float = 10.0
    failure: float = 1.0
    time: float = 0.01
    effort: float = 0.01
    cost: float = 0.0

    def __post_init__(self) -> None:
        for name in ("progress", "overfill", "success", "failure", "time", "effort", "cost"):
            nonneg(f"reward.{name}", getattr(self, name))

    @classmethod
    def for_mode(cls, mode: str, cost: float = 0.0) -> RewardWeights:
        """Default weights of ``mode``: ``dense`` (all terms) or ``sparse`` (success only)."""
        one_of("reward_mode", mode, REWARD_MODES)
        if mode == "sparse":
            return cls(progress=0.0, overfill=0.0, failure=0.0, time=0.0, effort=0.0, cost=cost)
        return cls(cost=cost)


@dataclass(frozen=True)
class TaskConfig:
    """How episodes are drawn and judged.

    Terrain: ``terrain_weights`` over ``flat``/``slope``/``random``; flat height
    ``flat_z``; slope height at ``x = 0.6`` m ``slope_z`` and angle ``slope_deg``; smooth
    random base ``random_z``, ``random_amplitude``, ``random_length_scale``,
    ``random_tilt_deg``. Start: tip world ``x`` (``start_x``, the in-plane ``r`` at swing
    0), swing ``swing``, tip height above the surface ``start_clearance``, heading
    ``start_heading_deg``. Target: ``K_bf`` lower bound ``target_lo``, band width
    ``target_width``. Success: ``min_fill`` of the bucket volume held on leaving the
    terrain. The dig begins (the bucket can "leave the terrain") once the tip has been
    ``entry_depth`` m below the reference surface: a shallower graze, e.g. over a
    trench's rim, does not end the episode. Failure: a joint within
    ``joint_limit_margin`` rad of a limit.
    """

    terrain_weights: tuple[float, float, float] = (1.0, 1.0, 1.0)
    flat_z: tuple[float, float] = (-0.08, 0.02)
    slope_z: tuple[float, float] = (-0.06, 0.0)
    slope_deg: tuple[float, float] = (-12.0, 12.0)
    random_z: tuple[float, float] = (-0.07, -0.01)
    random_amplitude: tuple[float, float] = (0.005, 0.025)
    random_length_scale: float = 0.12
    random_tilt_deg: float = 5.0
    start_x: tuple[float, float] = (0.55, 0.85)
    swing: tuple[float, float] = (0.0, 0.0)
    start_clearance: tuple[float, float] = (0.02, 0.06)
    start_heading_deg: tuple[float, float] = (-145.0, -125.0)
    target_lo: tuple[float, float] = (1.0, 2.5)
    target_width: float = 0.5
    min_fill: float = 0.1
    entry_depth: float = 0.005
    joint_limit_margin: float = 1e-3
    soil: SoilRandomization = field(default_factory=SoilRandomization)

    def __post_init__(self) -> None:
        w = self.terrain_weights
        if not (
            isinstance(w, tuple | list)
            and len(w) == len(TERRAIN_KINDS)
            and all(is_finite(v) and v >= 0 for v in w)
            and sum(w) > 0
        ):
            fail("terrain_weights", w, f"{len(TERRAIN_KINDS)} finite weights >= 0 "
                 f"(for {', '.join(TERRAIN_KINDS)}) with a positive sum")
        pair("flat_z", self.flat_z, -0.3, 0.2)
        pair("slope_z", self.slope_z, -0.3, 0.2)
        pair("slope_deg", self.slope_deg, -30.0, 30.0)
        pair("random_z", self.random_z, -0.3, 0.2)
        pair("random_amplitude", self.random_amplitude, 0.0, 0.1)
        pair("start_x", self.start_x, 0.3, 1.0)
        pair("swing", self.swing, -math.pi, math.pi)
        pair("start_clearance", self.start_clearance, 0.0, 0.3)
        pair("start_heading_deg", self.start_heading_deg, -270.0, 90.0)
        pair("target_lo", self.target_lo, 0.0)
        for name in ("random_length_scale", "target_width", "random_tilt_deg"):
            nonneg(name, getattr(self, name))
        interval("min_fill", self.min_fill, 0.0, 1.0)
        interval("entry_depth", self.entry_depth, 0.0, 0.1)
        nonneg("joint_limit_margin", self.joint_limit_margin)


@dataclass(frozen=True)
class EnvConfig:
    """The environment: robot, rules, task, rewards, timing, grid and observation.

    ``substeps`` physics steps (240 Hz) per control step (24: 10 Hz control);
    ``horizon`` the episode length used for the time feature and the env's own
    truncation (``gymnasium.make``'s ``max_episode_steps`` overrides it);
    ``profile_points`` terrain samples from ``profile_range = (behind, ahead)`` m around
    the tip along the digging plane; ``grid_*`` the terrain grid (the PyBullet
    heightfield and the soil model share it); ``sync_tol`` (m) the largest soil height
    change tolerated before the PyBullet heightfield is rewritten (it is always rewritten
    before a render, a ray query or an arm-contact query that could reach it);
    ``min_speed`` (m/s) below which the tip's translation direction counts as undefined
    for rules 4 and 5.
    """

    robot: RobotConfig = field(default_factory=RobotConfig)
    rules: RuleConfig = field(default_factory=RuleConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    reward: RewardWeights = field(default_factory=RewardWeights)
    substeps: int = 24
    horizon: int = 150
    profile_points: int = 16
    profile_range: tuple[float, float] = (0.25, 0.1)
    grid_x: tuple[float, float] = WORKSPACE.x_range
    grid_y: tuple[float, float] = WORKSPACE.y_range
    grid_resolution: float = WORKSPACE.resolution
    height_range: tuple[float, float] = HEIGHT_RANGE
    sync_tol: float = 0.005
    min_speed: float = 1e-3
    swept_slices: int = 5
    solver_iterations: int = 20

    def __post_init__(self) -> None:
        for name in ("substeps", "horizon", "profile_points", "swept_slices", "solver_iterations"):
            int_min(name, getattr(self, name), 1)
        r = self.profile_range
        if not (isinstance(r, tuple | list) and len(r) == 2 and all(is_finite(v) and v >= 0
                                                                     for v in r)):
            fail("profile_range", r, "a pair (behind, ahead) of finite distances >= 0 (m)")
        pair("grid_x", self.grid_x)
        pair("grid_y", self.grid_y)
        pair("height_range", self.height_range)
        positive("grid_resolution", self.grid_resolution, "a finite number > 0 (m)")
        for name in ("sync_tol", "min_speed"):
            nonneg(name, getattr(self, name))

    @property
    def dt(self) -> float:
        """Control period (s): ``substeps`` physics steps of 1/240 s."""
        return self.substeps / PHYSICS_HZ
