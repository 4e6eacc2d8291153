"""The soil model's terrain query: one float point at a time, ``Heightmap``'s arithmetic."""

from __future__ import annotations

import numpy as np


class NodeQuery:
    """:class:`~excav_gym.terrain_query.TerrainQuery` on a node array ``heights [nx, ny]``
    (m) with node ``[0, 0]`` at world ``origin`` (m) and cell size ``resolution`` (m).

    The same operations as :meth:`excav_gym.heightmap.Heightmap.height` (grid coordinate by
    division, clamping, cell choice, bilinear form), so the same numbers, for one float
    point in plain floats. ``frozen=True``: the array never changes and its rows become
    lists on first read (fast scalar reads; converting all of them would cost ~0.1 ms a
    reset); otherwise the live array is read at every call (it follows in-place changes).
    """

    __slots__ = ("heights", "x0", "y0", "resolution", "nx", "ny", "_rows")

    def __init__(
        self,
        heights: np.ndarray,
        origin: tuple[float, float],
        resolution: float,
        frozen: bool = False,
    ) -> None:
        self.heights = heights
        self.x0, self.y0 = float(origin[0]), float(origin[1])
        self.resolution = float(resolution)
        self.nx, self.ny = heights.shape
        self._rows: list[list[float] | None] | None = [None] * self.nx if frozen else None

    def height(self, x: float, y: float) -> float:
        """Bilinear height (m) at world ``(x, y)`` (m), clamped to the grid."""
        nx, ny = self.nx, self.ny
        u = min(max((x - self.x0) / self.resolution, 0.0), nx - 1.0)
        v = min(max((y - self.y0) / self.resolution, 0.0), ny - 1.0)
        i, j = min(int(u), nx - 2), min(int(v), ny - 2)
        s, t = u - i, v - j
        rows = self._rows
        if rows is not None:
            r0, r1 = rows[i], rows[i + 1]
            if r0 is None:
                r0 = rows[i] = self.heights[i].tolist()
            if r1 is None:
                r1 = rows[i + 1] = self.heights[i + 1].tolist()
            a, b, c, d = r0[j], r0[j + 1], r1[j], r1[j + 1]
        else:
            (a, b), (c, d) = self.heights[i : i + 2, j : j + 2].tolist()
        return (1 - s) * ((1 - t) * a + t * b) + s * ((1 - t) * c + t * d)
