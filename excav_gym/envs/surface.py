"""Fast bilinear queries on a node-height array (the environment's hot path).

The same surface as :class:`excav_gym.heightmap.Heightmap` (bilinear between nodes, clamped
to the edge values outside the grid, a point on a cell border belongs to the cell on its
``+x``/``+y`` side, the last row/column to the last cell), for a single point with
``math`` and for a handful of points with lean numpy. It reads a live array, so it
follows the soil model's heights without copies. Both classes implement
:class:`~excav_gym.terrain_query.TerrainQuery` (``Surface.height``: one float point;
``HeightQuery.height``: arrays). ``tests/test_terrain_query.py`` checks them against
``Heightmap.height``/``gradient``.
"""

from __future__ import annotations

import numpy as np


class HeightQuery:
    """The ``height(x, y)`` query of a :class:`Surface` for arrays, under the name the
    domain functions call on a terrain (``swept_volume`` reads only ``height`` when no
    gradient is requested)."""

    def __init__(self, surface: Surface) -> None:
        self.height = surface.grid_height


class Surface:
    """Bilinear surface over ``heights [nx, ny]`` (m) with node ``[0, 0]`` at ``origin``."""

    def __init__(self, heights: np.ndarray, origin: tuple[float, float], resolution: float):
        self.heights = heights
        self.x0, self.y0 = float(origin[0]), float(origin[1])
        self.res = float(resolution)
        self.inv = 1.0 / self.res
        self.nx, self.ny = heights.shape
        if not heights.flags.c_contiguous:
            raise ValueError("Surface needs a C-contiguous heights array (it reads it live)")
        self._flat = heights.reshape(-1)  # a view that follows in-place changes
        self._origin2 = np.array([[self.x0], [self.y0]])
        self._hi2 = np.array([[self.nx - 1.0], [self.ny - 1.0]])
        self._cell2 = np.array([[self.nx - 2], [self.ny - 2]])
        self._corners = np.array([[0], [1], [self.ny], [self.ny + 1]])

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        del state["_flat"]  # a view: pickling would turn it into an independent copy
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._flat = self.heights.reshape(-1)

    def _cell(self, x: float, y: float) -> tuple[int, int, float, float]:
        u = (x - self.x0) * self.inv
        v = (y - self.y0) * self.inv
        u = min(max(u, 0.0), self.nx - 1.0)
        v = min(max(v, 0.0), self.ny - 1.0)
        i = min(int(u), self.nx - 2)
        j = min(int(v), self.ny - 2)
        return i, j, u - i, v - j

    def height(self, x: float, y: float) -> float:
        """Height (m) at world ``(x, y)``."""
        i, j, s, t = self._cell(x, y)
        item, k, ny = self._flat.item, i * self.ny + j, self.ny
        a, b, c, d = item(k), item(k + 1), item(k + ny), item(k + ny + 1)
        return (1.0 - s) * ((1.0 - t) * a + t * b) + s * ((1.0 - t) * c + t * d)

    def height_slope(self, x: float, y: float, dx: float, dy: float) -> tuple[float, float]:
        """Height (m) and slope along the horizontal unit direction ``(dx, dy)`` (m/m).

        Outside the grid the clamped direction has zero derivative (as ``Heightmap``).
        """
        u = (x - self.x0) * self.inv
        v = (y - self.y0) * self.inv
        in_x = -1e-9 <= u <= self.nx - 1 + 1e-9
        in_y = -1e-9 <= v <= self.ny - 1 + 1e-9
        i, j, s, t = self._cell(x, y)
        item, k, ny = self._flat.item, i * self.ny + j, self.ny
        a, b, c, d = item(k), item(k + 1), item(k + ny), item(k + ny + 1)
        z = (1.0 - s) * ((1.0 - t) * a + t * b) + s * ((1.0 - t) * c + t * d)
        gx = ((1.0 - t) * (c - a) + t * (d - b)) * self.inv if in_x else 0.0
        gy = ((1.0 - s) * (b - a) + s * (d - c)) * self.inv if in_y else 0.0
        return z, gx * dx + gy * dy

    def along(self, x0: float, y0: float, dx: float, dy: float, t: np.ndarray) -> np.ndarray:
        """Heights (m) at the world points ``(x0 + t dx, y0 + t dy)`` for a 1-D ``t``."""
        uv = (np.array([[x0], [y0]]) - self._origin2 + np.array([[dx], [dy]]) * t) * self.inv
        uv = np.minimum(np.maximum(uv, 0.0), self._hi2)
        ij = np.minimum(uv.astype(np.intp), self._cell2)
        f = uv - ij
        c = self._flat.take(ij[0] * self.ny + ij[1] + self._corners)
        low = c[0] + f[1] * (c[1] - c[0])
        return low + f[0] * (c[2] + f[1] * (c[3] - c[2]) - low)

    def grid_height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Heights (m) at world points ``x, y`` (arrays of one shape, any dimension): the
        ``Heightmap.height`` query for arrays, e.g. as the terrain of ``swept_volume``."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        return self.heights_at(x.reshape(-1), y.reshape(-1)).reshape(x.shape)

    def heights_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Heights (m) at world points ``x, y`` (1-D arrays of equal length)."""
        u = np.minimum(np.maximum((x - self.x0) * self.inv, 0.0), self.nx - 1.0)
        v = np.minimum(np.maximum((y - self.y0) * self.inv, 0.0), self.ny - 1.0)
        i = np.minimum(u.astype(np.intp), self.nx - 2)
        j = np.minimum(v.astype(np.intp), self.ny - 2)
        s = u - i
        t = v - j
        flat = self._flat
        k = i * self.ny + j
        a = flat.take(k)
        b = flat.take(k + 1)
        c = flat.take(k + self.ny)
        d = flat.take(k + self.ny + 1)
        low = a + t * (b - a)
        return low + s * (c + t * (d - c) - low)
