"""The digging plane: the vertical plane that holds the bucket-tip path (pure numpy).

For swing angle ``q1`` the arm of the UR5 lies in a vertical plane offset sideways from
the base axis by a constant ``lateral`` (m). In-plane coordinates are ``r`` (horizontal,
along ``direction``, growing away from the robot) and world ``z``. A world point is
``origin + r * direction`` horizontally, with ``origin = lateral * normal``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DigPlane:
    """Vertical plane with unit horizontal ``direction`` and offset ``lateral`` (m)."""

    swing: float
    lateral: float = 0.0

    @property
    def direction(self) -> np.ndarray:
        """Unit horizontal vector along ``r`` (world x, y)."""
        return np.array([np.cos(self.swing), np.sin(self.swing)])

    @property
    def normal(self) -> np.ndarray:
        """Unit horizontal normal of the plane (world x, y), to the robot's left."""
        return np.array([-np.sin(self.swing), np.cos(self.swing)])

    def xy(self, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World ``(x, y)`` of in-plane abscissae ``r`` (any shape)."""
        r = np.asarray(r, dtype=float)
        o = self.lateral * self.normal
        d = self.direction
        return o[0] + r * d[0], o[1] + r * d[1]

    def to_world(self, rz: np.ndarray) -> np.ndarray:
        """``[..., 2]`` in-plane ``(r, z)`` to world ``[..., 3]``."""
        rz = np.asarray(rz, dtype=float)
        x, y = self.xy(rz[..., 0])
        return np.stack([x, y, rz[..., 1]], axis=-1)

    def to_plane(self, xyz: np.ndarray) -> np.ndarray:
        """World ``[..., 3]`` to in-plane ``(r, z)`` ``[..., 2]`` (drops the lateral part)."""
        xyz = np.asarray(xyz, dtype=float)
        r = xyz[..., 0] * np.cos(self.swing) + xyz[..., 1] * np.sin(self.swing)
        return np.stack([r, xyz[..., 2]], axis=-1)

    def vec_to_plane(self, v: np.ndarray) -> np.ndarray:
        """World vectors ``[..., 3]`` to in-plane components ``[..., 2]``."""
        v = np.asarray(v, dtype=float)
        r = v[..., 0] * np.cos(self.swing) + v[..., 1] * np.sin(self.swing)
        return np.stack([r, v[..., 2]], axis=-1)

    def vec_to_world(self, v: np.ndarray) -> np.ndarray:
        """In-plane vectors ``[..., 2]`` to world ``[..., 3]``."""
        v = np.asarray(v, dtype=float)
        d = self.direction
        return np.stack([v[..., 0] * d[0], v[..., 0] * d[1], v[..., 1]], axis=-1)

    @classmethod
    def through(cls, x: float, y: float, lateral: float) -> tuple[DigPlane, float]:
        """The plane with offset ``lateral`` through world ``(x, y)`` and that point's ``r``.

        Raises ``ValueError`` when the point is closer to the base axis than ``|lateral|``.
        """
        rho2 = x * x + y * y - lateral * lateral
        if rho2 <= 0:
            raise ValueError(
                f"point (x={x}, y={y}) is within {abs(lateral):.4f} m of the base axis; "
                "no digging plane passes through it"
            )
        r = float(np.sqrt(rho2))
        swing = float(np.arctan2(y, x) - np.arctan2(lateral, r))
        return cls(swing=swing, lateral=lateral), r
