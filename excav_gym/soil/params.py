"""Soil parameters and their domain randomisation (SI units; angles in rad)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from excav_gym.validate import fail, interval, is_finite, nonneg, positive

GRAVITY: float = 9.81
"""Gravitational acceleration (m/s^2)."""


@dataclass(frozen=True)
class SoilParams:
    """Soil properties (SI units; angles in rad).

    ``density`` (kg/m^3; light soil: the paper's full bucket weighs ~1.6 N),
    ``friction_angle`` (internal, phi), ``cohesion`` (Pa), ``repose_angle`` (free-surface
    slope of held and slumping soil), ``soil_metal_friction`` (delta), ``surcharge``
    (Pa on the surface ahead of the bucket).
    """

    density: float = 1000.0
    friction_angle: float = math.radians(32.0)
    cohesion: float = 200.0
    repose_angle: float = math.radians(35.0)
    soil_metal_friction: float = math.radians(20.0)
    surcharge: float = 0.0

    def __post_init__(self) -> None:
        positive("soil.density", self.density, "a finite number > 0 (kg/m^3)")
        for name in ("friction_angle", "repose_angle", "soil_metal_friction"):
            interval(f"soil.{name}", getattr(self, name), 0.0, math.pi / 2, lo_open=True,
                     hi_open=True, allowed="in (0, pi/2) rad")
        for name in ("cohesion", "surcharge"):
            nonneg(f"soil.{name}", getattr(self, name), "a finite number >= 0 (Pa)")

    @property
    def unit_weight(self) -> float:
        """Weight per volume, ``density * g`` (N/m^3)."""
        return self.density * GRAVITY


@dataclass(frozen=True)
class SoilRandomization:
    """Uniform ranges ``(lo, hi)`` of every :class:`SoilParams` field (domain randomisation)."""

    density: tuple[float, float] = (800.0, 1400.0)
    friction_angle: tuple[float, float] = (math.radians(28.0), math.radians(38.0))
    cohesion: tuple[float, float] = (0.0, 500.0)
    repose_angle: tuple[float, float] = (math.radians(30.0), math.radians(40.0))
    soil_metal_friction: tuple[float, float] = (math.radians(15.0), math.radians(25.0))
    surcharge: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            rng = getattr(self, f.name)
            ok = (
                isinstance(rng, tuple)
                and len(rng) == 2
                and all(is_finite(v) for v in rng)
                and rng[0] <= rng[1]
            )
            if not ok:
                fail(f"soil.randomization.{f.name}", rng,
                     "a pair (lo, hi) of finite numbers, lo <= hi")
        # both ends must be valid parameters (SoilParams raises naming the bad one)
        SoilParams(**{f.name: getattr(self, f.name)[0] for f in fields(self)})
        SoilParams(**{f.name: getattr(self, f.name)[1] for f in fields(self)})

    def sample(self, rng: np.random.Generator) -> SoilParams:
        """Draw one :class:`SoilParams`, each field uniform in its range."""
        return SoilParams(
            **{f.name: float(rng.uniform(*getattr(self, f.name))) for f in fields(self)}
        )
