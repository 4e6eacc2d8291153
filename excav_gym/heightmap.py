"""The terrain surface: :class:`Heightmap`, node heights with bilinear queries (numpy).

Frame: the world frame (UR5 base), ``x`` forward away from the robot, ``y`` to the
robot's left, ``z`` up; metres.

A :class:`Heightmap` stores terrain heights at grid *nodes*: ``heights[i, j]`` is the
world ``z`` at ``(x0 + i * res, y0 + j * res)``. Between nodes the surface is the
bilinear interpolant of the four surrounding nodes; outside the grid it is clamped to
the edge values (so the clamped direction is flat). It is the reference implementation of
:class:`~excav_gym.terrain_query.TerrainGradientQuery`.

Volumes use the *cell-centred* convention: every node stands for a square cell of area
``res**2`` centred on it, so the soil volume of a map is ``heights.sum() * cell_area``
(relative to ``z = 0``). The soil model relies on exactly this sum for conservation.

:mod:`excav_gym.terrain` makes terrains (generators, specs, files) and re-exports
:class:`Heightmap`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from excav_gym.plane import DigPlane
from excav_gym.validate import is_real, positive

_EDGE_TOL = 1e-9  # cells: points this close outside the edge still count as inside


@dataclass(frozen=True, eq=False, repr=False)
class Heightmap:
    """Terrain heights on a regular grid of nodes in the world ``(x, y)`` plane.

    ``heights[i, j]`` (m, world ``z``) is at world ``(x0 + i * resolution,
    y0 + j * resolution)``, ``origin = (x0, y0)`` (m). The stored array is a read-only
    float64 copy. Equality compares grids and heights exactly; instances are unhashable.
    The reference :class:`~excav_gym.terrain_query.TerrainGradientQuery`.
    """

    heights: np.ndarray
    origin: tuple[float, float]
    resolution: float

    def __post_init__(self) -> None:
        h = self.heights
        if np.iscomplexobj(h):
            raise ValueError("heights is complex: real heights (m) are required")
        try:
            arr = np.array(h, dtype=np.float64, copy=True)
        except (TypeError, ValueError) as err:
            raise ValueError(
                f"heights of type {type(h).__name__} cannot be read as float64 ({err}); "
                "a 2-D numeric array [nx, ny] is required"
            ) from None
        if arr.ndim != 2 or arr.shape[0] < 2 or arr.shape[1] < 2:
            raise ValueError(
                f"heights has shape {arr.shape}: a 2-D array [nx, ny] with nx >= 2 and "
                "ny >= 2 is required"
            )
        bad = ~np.isfinite(arr)
        if bad.any():
            first = tuple(int(k) for k in np.argwhere(bad)[0])
            raise ValueError(
                f"heights has {int(bad.sum())} non-finite value(s), the first "
                f"{float(arr[first])!r} at index {first}: all heights must be finite"
            )
        arr.setflags(write=False)

        res = positive("resolution", self.resolution)
        try:
            o = np.asarray(self.origin)
        except (TypeError, ValueError):
            o = np.asarray(None)
        if (
            o.shape != (2,)
            or not all(is_real(v) for v in o.tolist())
            or not np.all(np.isfinite(o.astype(float)))
        ):
            raise ValueError(
                f"origin={self.origin!r} is invalid: it must be two finite numbers (x0, y0) in m"
            )
        object.__setattr__(self, "heights", arr)
        object.__setattr__(self, "origin", (float(o[0]), float(o[1])))
        object.__setattr__(self, "resolution", res)

    # ----------------------------------------------------------------- grid facts
    @property
    def nx(self) -> int:
        """Number of nodes along world ``x``."""
        return int(self.heights.shape[0])

    @property
    def ny(self) -> int:
        """Number of nodes along world ``y``."""
        return int(self.heights.shape[1])

    @property
    def x_max(self) -> float:
        """World ``x`` of the last node row (m)."""
        return self.origin[0] + (self.nx - 1) * self.resolution

    @property
    def y_max(self) -> float:
        """World ``y`` of the last node column (m)."""
        return self.origin[1] + (self.ny - 1) * self.resolution

    @property
    def cell_area(self) -> float:
        """Area of one cell, ``resolution**2`` (m^2)."""
        return self.resolution * self.resolution

    @property
    def xs(self) -> np.ndarray:
        """World ``x`` of the node rows, ``[nx]`` (m)."""
        return self.origin[0] + self.resolution * np.arange(self.nx)

    @property
    def ys(self) -> np.ndarray:
        """World ``y`` of the node columns, ``[ny]`` (m)."""
        return self.origin[1] + self.resolution * np.arange(self.ny)

    # ----------------------------------------------------------------- queries
    def _locate(
        self, x: Any, y: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Cell indices, in-cell fractions and inside masks of world points.

        The cell of a point is ``floor`` of its grid coordinate (a point on a border
        between cells belongs to the cell on its ``+x`` / ``+y`` side), except on the
        last node row/column, which belongs to the last cell. Points within
        ``_EDGE_TOL`` cells of the grid's edge count as inside (rounding of ``x_max``).
        """
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        u = (x - self.origin[0]) / self.resolution
        v = (y - self.origin[1]) / self.resolution
        in_x = (u >= -_EDGE_TOL) & (u <= self.nx - 1 + _EDGE_TOL)
        in_y = (v >= -_EDGE_TOL) & (v <= self.ny - 1 + _EDGE_TOL)
        u = np.clip(u, 0.0, self.nx - 1)
        v = np.clip(v, 0.0, self.ny - 1)
        i = np.minimum(np.floor(u).astype(np.intp), self.nx - 2)
        j = np.minimum(np.floor(v).astype(np.intp), self.ny - 2)
        return i, j, u - i, v - j, in_x, in_y

    def height(self, x: Any, y: Any) -> np.ndarray:
        """Terrain height (m) at world ``(x, y)``; broadcasts, clamps outside the grid."""
        return self._height(*self._corners(x, y)[:6])

    def gradient(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        """Exact ``(dz/dx, dz/dy)`` (m/m) of the bilinear surface at world ``(x, y)``.

        Piecewise per cell (border points use the cell chosen by :meth:`_locate`).
        Outside the grid the clamped direction has zero derivative.
        """
        return self._gradient(*self._corners(x, y))

    def height_gradient(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`height` and :meth:`gradient` at once (one cell lookup): ``(z, dz/dx, dz/dy)``."""
        c = self._corners(x, y)
        return (self._height(*c[:6]), *self._gradient(*c))

    def _corners(self, x: Any, y: Any) -> tuple[np.ndarray, ...]:
        """In-cell fractions, the four corner heights of each point's cell, inside masks."""
        i, j, s, t, in_x, in_y = self._locate(x, y)
        h = self.heights
        return s, t, h[i, j], h[i, j + 1], h[i + 1, j], h[i + 1, j + 1], in_x, in_y

    @staticmethod
    def _height(s, t, h00, h01, h10, h11) -> np.ndarray:
        z = (1.0 - s) * ((1.0 - t) * h00 + t * h01) + s * ((1.0 - t) * h10 + t * h11)
        return np.asarray(z)

    def _gradient(self, s, t, h00, h01, h10, h11, in_x, in_y) -> tuple[np.ndarray, np.ndarray]:
        dzdx = ((1.0 - t) * (h10 - h00) + t * (h11 - h01)) / self.resolution
        dzdy = ((1.0 - s) * (h01 - h00) + s * (h11 - h10)) / self.resolution
        return np.asarray(np.where(in_x, dzdx, 0.0)), np.asarray(np.where(in_y, dzdy, 0.0))

    def normal(self, x: Any, y: Any) -> np.ndarray:
        """Upward unit normal ``[..., 3]`` (world frame) of the terrain at ``(x, y)``."""
        zx, zy = self.gradient(x, y)
        n = np.stack([-zx, -zy, np.ones_like(zx)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def profile(self, plane: DigPlane, r: Any, shift: Any = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Terrain height ``z`` (m) and slope ``dz/dr`` along a digging plane.

        ``r`` are in-plane abscissae (m, any shape); the query line is shifted by
        ``shift`` (m, broadcast with ``r``) along ``plane.normal``, on top of the
        plane's own ``offset`` (e.g. for slices across the bucket width).
        """
        x, y = plane.xy(r)
        off = np.asarray(shift, dtype=float)
        nrm = plane.normal
        x, y = x + off * nrm[0], y + off * nrm[1]
        d = plane.direction
        z, zx, zy = self.height_gradient(x, y)
        return z, np.asarray(zx * d[0] + zy * d[1])

    def volume_above(self, base: Any = 0.0) -> float:
        """Signed volume (m^3) of the terrain above ``base`` (m; scalar or ``[nx, ny]``).

        Cell-centred convention: ``sum(heights - base) * cell_area``; parts below
        ``base`` count negatively, so ``volume_above(0) == heights.sum() * cell_area``.
        """
        b = np.asarray(base, dtype=float)
        try:
            b = np.broadcast_to(b, self.heights.shape)
        except ValueError:
            raise ValueError(
                f"base of shape {b.shape} is invalid: a scalar or an array broadcastable "
                f"to the heights shape {self.heights.shape} is required"
            ) from None
        if not np.all(np.isfinite(b)):
            raise ValueError("base has non-finite values: it must be finite (m)")
        return float(np.sum(self.heights - b) * self.cell_area)

    def with_heights(self, heights: Any) -> Heightmap:
        """A new map on the same grid (origin, resolution and shape) with ``heights``."""
        shape = np.shape(heights)
        if shape != self.heights.shape:
            raise ValueError(
                f"heights has shape {shape}: the same shape as the grid, "
                f"{self.heights.shape}, is required"
            )
        return Heightmap(heights, self.origin, self.resolution)

    # ----------------------------------------------------------------- dunder
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Heightmap):
            return NotImplemented
        return (
            self.origin == other.origin
            and self.resolution == other.resolution
            and np.array_equal(self.heights, other.heights)
        )

    def __repr__(self) -> str:
        return (
            f"Heightmap(nx={self.nx}, ny={self.ny}, origin={self.origin}, "
            f"resolution={self.resolution}, z=[{self.heights.min():.4g}, "
            f"{self.heights.max():.4g}])"
        )
