"""The observation vector: layout, normalisation and the builder.

A float32 vector, each feature scaled to roughly ``[-1, 1]`` and clipped into
``[-BOUND, BOUND]`` (the space's finite bounds). :data:`LAYOUT` lists the features in
order (``ObservationBuilder.slices`` maps a name to its slice):

=================  ====  ==========================================================
``q``              4     active joints, ``(q - mid) / half_range`` of the limits
``qd``             4     joint velocities / ``vmax``
``tip``            2     tip ``((r - 0.7) / 0.4, z / 0.3)`` in the digging plane (m)
``heading``        2     ``(cos, sin)`` of the heading angle
``tip_velocity``   2     in-plane tip velocity / 0.3 m/s
``profile``        P     current soil surface minus tip height / 0.1 m at ``P`` points
                         from ``r_tip - behind`` to ``r_tip + ahead`` along the plane
``kbf``            1     ``K_bf`` so far / 3
``target``         2     target band ``(lo, hi)`` / 3
``held``           1     held soil / bucket volume
``time_left``      1     remaining fraction of the episode
``in_soil``        1     1 when the tip is below the reference (pre-dig) surface
``depth``          1     tip depth below the reference surface / 0.1 m
=================  ====  ==========================================================

:meth:`ObservationBuilder.decode` inverts the layout: an :class:`Observation` in physical
units (the one place besides :meth:`~ObservationBuilder.build` that knows the slices and
scales).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from excav_gym.config import RobotConfig

BOUND: float = 5.0
"""Observation bounds ``[-BOUND, BOUND]`` (every feature is clipped into them)."""

R_CENTRE, R_SCALE, Z_SCALE = 0.7, 0.4, 0.3
V_SCALE, PROFILE_SCALE, KBF_SCALE = 0.3, 0.1, 3.0


def layout(profile_points: int) -> tuple[tuple[str, int], ...]:
    """``(name, size)`` of every feature, in order."""
    return (
        ("q", 4),
        ("qd", 4),
        ("tip", 2),
        ("heading", 2),
        ("tip_velocity", 2),
        ("profile", int(profile_points)),
        ("kbf", 1),
        ("target", 2),
        ("held", 1),
        ("time_left", 1),
        ("in_soil", 1),
        ("depth", 1),
    )


LAYOUT = layout(16)
"""The default layout (16 profile points)."""


@dataclass(frozen=True)
class Observation:
    """One observation in physical units, in the digging plane (``r`` along the plane, world
    ``z`` up; m, rad, s). A feature clipped at ``+-BOUND`` decodes to the clipped value.

    ``q`` [4] active joints (rad); ``qd`` [4] their velocities (rad/s); ``tip`` ``(r, z)``
    (m); ``heading`` unit ``(h_r, h_z)``; ``tip_velocity`` in-plane (m/s); ``profile`` [P]
    soil surface heights (m, world ``z``) at the tip's ``r + profile_offsets``; ``kbf`` the
    fill factor so far and ``target`` its band ``(lo, hi)``; ``held`` soil in the bucket
    (m^3); ``time_left`` remaining fraction of the episode; ``in_soil`` the tip below the
    reference surface; ``depth`` (m) of the tip below it.
    """

    q: np.ndarray
    qd: np.ndarray
    tip: tuple[float, float]
    heading: tuple[float, float]
    tip_velocity: tuple[float, float]
    profile: np.ndarray
    kbf: float
    target: tuple[float, float]
    held: float
    time_left: float
    in_soil: bool
    depth: float


class ObservationBuilder:
    """Builds the observation from plain floats and decodes it; owns the space and the
    layout."""

    def __init__(
        self,
        robot: RobotConfig,
        profile_points: int = 16,
        profile_range: tuple[float, float] = (0.25, 0.1),
        bucket_volume: float = 4.0e-4,
    ) -> None:
        self.layout = layout(profile_points)
        self.slices: dict[str, slice] = {}
        k = 0
        for name, size in self.layout:
            self.slices[name] = slice(k, k + size)
            k += size
        self.size = k
        lo, hi = np.asarray(robot.position_lower), np.asarray(robot.position_upper)
        self._mid = 0.5 * (lo + hi)
        self._inv_half = 2.0 / (hi - lo)
        self._inv_vmax = 1.0 / np.asarray(robot.vmax)
        behind, ahead = profile_range
        self.profile_offsets = np.linspace(-behind, ahead, int(profile_points))
        self._volume = float(bucket_volume)
        self._inv_volume = 1.0 / bucket_volume
        self.space = spaces.Box(-BOUND, BOUND, shape=(self.size,), dtype=np.float32)
        self._buf = np.zeros(self.size)
        self._k = self.slices["kbf"].start  # the layout's fixed order is used in build()
        if self.slices["profile"].start != 14 or self.slices["depth"].stop != self.size:
            raise AssertionError("ObservationBuilder.build assumes the LAYOUT order")

    def build(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        tip: tuple[float, float],
        heading: tuple[float, float],
        tip_velocity: tuple[float, float],
        profile: np.ndarray,
        kbf: float,
        target: tuple[float, float],
        held: float,
        time_left: float,
        in_soil: bool,
        depth: float,
    ) -> np.ndarray:
        """The observation (a new float32 array). ``profile`` holds the surface heights
        (m) at ``tip r + profile_offsets``; ``held`` is in m^3."""
        b, k = self._buf, self._k
        b[0:4] = (q - self._mid) * self._inv_half
        b[4:8] = qd * self._inv_vmax
        b[8:14] = (
            (tip[0] - R_CENTRE) / R_SCALE,
            tip[1] / Z_SCALE,
            heading[0],
            heading[1],
            tip_velocity[0] / V_SCALE,
            tip_velocity[1] / V_SCALE,
        )
        b[14:k] = (profile - tip[1]) * (1.0 / PROFILE_SCALE)
        b[k:] = (
            kbf / KBF_SCALE,
            target[0] / KBF_SCALE,
            target[1] / KBF_SCALE,
            held * self._inv_volume,
            time_left,
            1.0 if in_soil else 0.0,
            depth / PROFILE_SCALE,
        )
        np.clip(b, -BOUND, BOUND, out=b)
        return b.astype(np.float32)

    def decode(self, obs: np.ndarray) -> Observation:
        """The :class:`Observation` of a vector ``obs`` [size] (or [1, size]) that
        :meth:`build` made: each feature unscaled (float64)."""
        x = np.asarray(obs, dtype=np.float64).reshape(-1)
        if x.shape != (self.size,):
            raise ValueError(
                f"observation of shape {np.shape(obs)} does not match the layout's {self.size}"
            )
        f = {name: x[sl] for name, sl in self.slices.items()}
        tip_z = float(f["tip"][1] * Z_SCALE)
        return Observation(
            q=f["q"] / self._inv_half + self._mid,
            qd=f["qd"] / self._inv_vmax,
            tip=(float(f["tip"][0] * R_SCALE + R_CENTRE), tip_z),
            heading=(float(f["heading"][0]), float(f["heading"][1])),
            tip_velocity=(float(f["tip_velocity"][0] * V_SCALE),
                          float(f["tip_velocity"][1] * V_SCALE)),
            profile=f["profile"] * PROFILE_SCALE + tip_z,
            kbf=float(f["kbf"][0] * KBF_SCALE),
            target=(float(f["target"][0] * KBF_SCALE), float(f["target"][1] * KBF_SCALE)),
            held=float(f["held"][0] * self._volume),
            time_left=float(f["time_left"][0]),
            in_soil=bool(f["in_soil"][0] > 0.5),
            depth=float(f["depth"][0] * PROFILE_SCALE),
        )
