"""The digging plane: the vertical plane that holds the bucket-tip path (pure numpy).

For swing angle ``q1`` the arm of the UR5 lies in a vertical plane offset sideways from
the base axis by a constant ``offset`` (m, the scalar lateral offset). In-plane
coordinates are ``r`` (horizontal, along the radial direction ``e_r``, growing away from
the robot) and world ``z``. A world point is ``origin + r * e_r`` horizontally, with
``origin = offset * normal``; ``normal`` is the plane's unit horizontal normal (to the
robot's left) and ``e_r = (n_y, -n_x) = (cos q1, sin q1)``.

:class:`DigPlane` is the one owner of every plane <-> world transform. Its instance
methods work on numpy arrays for one plane; the static ``*_cs`` forms take the swing's
cosine and sine instead, so that the hot paths (one configuration in plain floats,
:mod:`excav_gym.envs.pose`) and batches of swings (:mod:`excav_gym.planar_arm`) use the
same formulas: floats in, floats out; arrays broadcast.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from excav_gym.pairs import stack2


@dataclass(frozen=True)
class DigPlane:
    """Vertical plane at swing ``swing`` (rad) with lateral ``offset`` (m) from the base axis."""

    swing: float
    offset: float = 0.0

    # ------------------------------------------------------------ plain-float / broadcast forms
    @staticmethod
    def xy_cs(c: Any, s: Any, r: Any, offset: Any) -> tuple[Any, Any]:
        """World ``(x, y)`` (m) of in-plane abscissae ``r`` (m) on the plane(s) of swing
        cosine ``c``, sine ``s`` and lateral ``offset`` (m): ``r e_r + offset normal``."""
        return c * r - s * offset, s * r + c * offset

    @staticmethod
    def vec_xy_cs(c: Any, s: Any, v_r: Any) -> tuple[Any, Any]:
        """World ``(x, y)`` components of in-plane vectors with radial component ``v_r``."""
        return c * v_r, s * v_r

    @staticmethod
    def normal_cs(c: Any, s: Any) -> tuple[Any, Any]:
        """Unit horizontal normal ``(n_x, n_y)`` of the plane of swing cosine ``c``, sine ``s``."""
        return -s, c

    @staticmethod
    def radial_of(normal: Sequence[float]) -> tuple[float, float]:
        """The in-plane radial direction ``e_r = (n_y, -n_x)`` (world x, y) of a plane with
        unit horizontal normal ``normal`` (``[n_x, n_y, ...]``; ``e_r = normal x z``)."""
        return normal[1], -normal[0]

    # ------------------------------------------------------------ one plane, numpy
    @property
    def direction(self) -> np.ndarray:
        """The radial direction ``e_r`` (world x, y): unit horizontal vector along ``r``."""
        return np.array([np.cos(self.swing), np.sin(self.swing)])

    @property
    def normal(self) -> np.ndarray:
        """Unit horizontal normal of the plane (world x, y), to the robot's left."""
        return np.array(self.normal_cs(np.cos(self.swing), np.sin(self.swing)))

    def xy(self, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World ``(x, y)`` of in-plane abscissae ``r`` (any shape)."""
        r = np.asarray(r, dtype=float)
        return self.xy_cs(np.cos(self.swing), np.sin(self.swing), r, self.offset)

    def to_world(self, rz: np.ndarray) -> np.ndarray:
        """``[..., 2]`` in-plane ``(r, z)`` to world ``[..., 3]``."""
        rz = np.asarray(rz, dtype=float)
        x, y = self.xy(rz[..., 0])
        return np.stack([x, y, rz[..., 1]], axis=-1)

    def to_plane(self, xyz: np.ndarray) -> np.ndarray:
        """World ``[..., 3]`` to in-plane ``(r, z)`` ``[..., 2]`` (drops the normal part)."""
        return self.vec_to_plane(xyz)

    def vec_to_plane(self, v: np.ndarray) -> np.ndarray:
        """World vectors ``[..., 3]`` to in-plane components ``[..., 2]``."""
        v = np.asarray(v, dtype=float)
        r = v[..., 0] * np.cos(self.swing) + v[..., 1] * np.sin(self.swing)
        return stack2(r, v[..., 2])

    def vec_to_world(self, v: np.ndarray) -> np.ndarray:
        """In-plane vectors ``[..., 2]`` to world ``[..., 3]``."""
        v = np.asarray(v, dtype=float)
        x, y = self.vec_xy_cs(np.cos(self.swing), np.sin(self.swing), v[..., 0])
        return np.stack([x, y, v[..., 1]], axis=-1)

    @classmethod
    def through(cls, x: float, y: float, offset: float) -> tuple[DigPlane, float]:
        """The plane with lateral ``offset`` (m) through world ``(x, y)`` and that point's ``r``.

        Raises ``ValueError`` when the point is closer to the base axis than ``|offset|``.
        """
        rho2 = x * x + y * y - offset * offset
        if rho2 <= 0:
            raise ValueError(
                f"point (x={x}, y={y}) is within {abs(offset):.4f} m of the base axis; "
                "no digging plane passes through it"
            )
        r = float(np.sqrt(rho2))
        swing = float(np.arctan2(y, x) - np.arctan2(offset, r))
        return cls(swing=swing, offset=offset), r
