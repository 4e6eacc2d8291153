"""Typed, frozen configuration of the robot, the bucket and the excavation rules.

All lengths in metres, angles in radians, times in seconds. Every dataclass here is
frozen and validates itself: a bad value raises ``ValueError`` naming the value and
what is allowed (:mod:`excav_gym.validate`). :func:`~excav_gym.config_loader.from_dict`
(re-exported here) builds any of them from plain (YAML) mappings and rejects unknown keys.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from excav_gym.config_loader import from_dict
from excav_gym.validate import fail, interval, nonneg, positive

JOINT_NAMES: tuple[str, ...] = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
"""All six UR5 joints in URDF order; files and APIs list joint vectors in this order."""

ACTIVE_JOINTS: tuple[int, ...] = (0, 1, 2, 3)
"""Indices of the four active joints: swing, boom, stick, bucket."""


@dataclass(frozen=True)
class BucketGeometry:
    """The bucket: an open box with a bottom plate, a back plate and two side plates.

    ``width`` is the cutting-edge length (lateral, across the digging plane),
    ``plate_length`` the bottom-plate length from heel to tip, ``back_height`` the back
    plate's height above the bottom plate, ``volume`` the rated capacity (m^3).
    ``mount_offset = (a, b)`` places the flange at ``heel + a*h + b*n_int`` (m): above
    the bottom plate and behind the cutting edge, facing into the bucket.
    """

    width: float = 0.08
    plate_length: float = 0.07
    back_height: float = 0.0714
    volume: float = 4.0e-4
    plate_thickness: float = 0.004
    mount_offset: tuple[float, float] = (-0.01, 0.15)
    mass: float = 0.35

    def __post_init__(self) -> None:
        for name in ("width", "plate_length", "back_height", "volume", "plate_thickness", "mass"):
            positive(f"bucket.{name}", getattr(self, name))
        if len(self.mount_offset) != 2:
            fail("bucket.mount_offset", self.mount_offset, "a pair (a, b) of numbers")


@dataclass(frozen=True)
class RobotConfig:
    """UR5 + bucket: fixed wrist values, joint limits and the velocity cap.

    Limits are for the four active joints in order (swing, boom, stick, bucket).
    ``velocity_cap`` (rad/s) caps every active joint below its hardware limit; the
    paper's experiments use 0.3 rad/s.
    """

    wrist_2: float = -math.pi / 2
    wrist_3: float = 0.0
    position_lower: tuple[float, float, float, float] = (-math.pi, -math.pi, -math.pi, -2 * math.pi)
    position_upper: tuple[float, float, float, float] = (math.pi, 0.0, math.pi, 2 * math.pi)
    velocity_limit: tuple[float, float, float, float] = (3.15, 3.15, 3.15, 3.2)
    velocity_cap: float = 0.3
    acceleration_limit: float = 1.0
    bucket: BucketGeometry = field(default_factory=BucketGeometry)

    def __post_init__(self) -> None:
        positive("velocity_cap", self.velocity_cap)
        positive("acceleration_limit", self.acceleration_limit)
        for lo, hi, name in zip(self.position_lower, self.position_upper, JOINT_NAMES, strict=False):
            if not lo < hi:
                raise ValueError(f"position limits of {name}: lower={lo} must be < upper={hi}")
        for v, name in zip(self.velocity_limit, JOINT_NAMES, strict=False):
            positive(f"velocity_limit[{name}]", v)

    @property
    def vmax(self) -> tuple[float, ...]:
        """Effective per-joint velocity bound (rad/s): min(hardware limit, cap)."""
        return tuple(min(v, self.velocity_cap) for v in self.velocity_limit)

    def full_q(self, q4: Any) -> Any:
        """Append the fixed wrist_2/wrist_3 values to active-joint vectors ``[..., 4]``."""
        import numpy as np

        q4 = np.asarray(q4, dtype=float)
        tail = np.broadcast_to([self.wrist_2, self.wrist_3], q4.shape[:-1] + (2,))
        return np.concatenate([q4, tail], axis=-1)


@dataclass(frozen=True)
class RuleConfig:
    """Cone half-angles (rad) and tolerances of the eight excavation rules.

    ``entry_translation_cone`` (rule 2), ``exit_translation_cone`` (rule 3),
    ``entry_heading_cone`` (rule 6) and ``exit_heading_cone`` (rule 7) are half-angles of
    cones about ``-n``, ``n``, ``-n`` and up; ``pi/2`` turns a cone into the half-plane of
    the DESIGN table. ``surface_tol`` (m) is rule 1's tolerance. ``turn_tol`` (rule 4) and
    ``heading_turn_tol`` (rule 8) are tolerances on ``cross(v_i, v_{i+1})``: the default
    1e-3 accepts a counter-clockwise flicker of ~0.06 deg between samples (numerical noise
    where the bucket is almost still); a negative value demands a strictly clockwise turn
    (a margin the planner uses). ``push_tol`` is rule 5's tolerance on ``-t . n_int(h)``
    (negative: demand a margin).
    """

    entry_translation_cone: float = math.radians(75.0)
    exit_translation_cone: float = math.radians(75.0)
    entry_heading_cone: float = math.radians(75.0)
    exit_heading_cone: float = math.radians(60.0)
    surface_tol: float = 0.002
    turn_tol: float = 1e-3
    heading_turn_tol: float = 1e-3
    push_tol: float = 0.0
    below_surface_eps: float = 1e-4

    def __post_init__(self) -> None:
        for name in (
            "entry_translation_cone",
            "exit_translation_cone",
            "entry_heading_cone",
            "exit_heading_cone",
        ):
            interval(f"rules.{name}", getattr(self, name), 0.0, math.pi / 2 + 1e-12,
                     lo_open=True, allowed="in (0, pi/2] rad")
        for name in ("surface_tol", "below_surface_eps"):
            nonneg(f"rules.{name}", getattr(self, name))
        for name in ("turn_tol", "heading_turn_tol", "push_tol"):
            interval(f"rules.{name}", getattr(self, name), -1.0, 1.0, lo_open=True, hi_open=True)


__all__ = [
    "ACTIVE_JOINTS",
    "JOINT_NAMES",
    "BucketGeometry",
    "RobotConfig",
    "RuleConfig",
    "from_dict",
]
