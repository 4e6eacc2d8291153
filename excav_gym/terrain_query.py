"""The one terrain-query protocol: what the domain code reads of a terrain surface.

Every terrain surface in the project is the same one: heights at the nodes of a regular
grid in the world ``(x, y)`` plane, bilinear between the nodes, clamped to the edge
values outside the grid (a point on a cell border belongs to the cell on its ``+x`` /
``+y`` side, the last node row/column to the last cell). World frame (UR5 base), metres.

Implementations:

* :class:`excav_gym.heightmap.Heightmap` -- the reference (numpy arrays, broadcasting;
  also :class:`TerrainGradientQuery`);
* :class:`excav_gym.envs.surface.Surface` (one float point, ``math``) and
  :class:`excav_gym.envs.surface.HeightQuery` (arrays) -- the environment's fast paths on
  a live node array;
* :class:`excav_gym.soil.query.NodeQuery` -- the soil model's fast path (one float point,
  ``Heightmap``'s arithmetic bit for bit).

The fast paths agree with ``Heightmap`` to rounding (``tests/test_terrain_query.py``).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class TerrainQuery(Protocol):
    """A terrain surface that answers heights."""

    def height(self, x: Any, y: Any) -> Any:
        """Terrain height (m, world ``z``) at world ``(x, y)`` (m).

        Every implementation takes floats; array implementations (``Heightmap``,
        ``HeightQuery``) broadcast arrays and return an array of their shape.
        """
        ...


@runtime_checkable
class TerrainGradientQuery(TerrainQuery, Protocol):
    """A terrain surface that also answers the slope (e.g. for swept-volume gradients)."""

    def gradient(self, x: Any, y: Any) -> tuple[Any, Any]:
        """``(dz/dx, dz/dy)`` (m/m) of the bilinear surface at world ``(x, y)``; zero along
        a clamped direction outside the grid."""
        ...

    def height_gradient(self, x: Any, y: Any) -> tuple[Any, Any, Any]:
        """``height`` and ``gradient`` at once: ``(z, dz/dx, dz/dy)`` (one cell lookup)."""
        ...
