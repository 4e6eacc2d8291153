"""Terrain heightmaps: bilinear queries, generators, command-line specs and ``.npz`` files.

Pure numpy (plus ``scipy.ndimage`` for smoothing). Frame: the world frame (UR5 base),
``x`` forward away from the robot, ``y`` to the robot's left, ``z`` up; metres.

A :class:`Heightmap` stores terrain heights at grid *nodes*: ``heights[i, j]`` is the
world ``z`` at ``(x0 + i * res, y0 + j * res)``. Between nodes the surface is the
bilinear interpolant of the four surrounding nodes; outside the grid it is clamped to
the edge values (so the clamped direction is flat).

Volumes use the *cell-centred* convention: every node stands for a square cell of area
``res**2`` centred on it, so the soil volume of a map is ``heights.sum() * cell_area``
(relative to ``z = 0``). The soil model relies on exactly this sum for conservation.

Terrain specs (command lines, configs)::

    flat:Z        flat at height Z (m)
    slope:Z:DEG   height Z at x = 0.6 m, rising away from the robot (with x) by DEG degrees
    random:SEED   smooth random terrain, seeded (excav-gym's extension to DESIGN section 3)
    PATH.npz      a file with keys ``heights``, ``origin``, ``resolution``
"""

from __future__ import annotations

import math
import numbers
import os
import tempfile
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage

from excav_gym.plane import DigPlane
from excav_gym.validate import finite, is_real, positive


def _node_count(lo: float, hi: float, resolution: float) -> int:
    """Nodes covering ``[lo, hi]`` (m) at ``resolution`` (m): a range that is a whole number
    of cells (to 1e-9 relative) ends on a node, any other is rounded up to whole cells."""
    cells = (float(hi) - float(lo)) / resolution
    k = round(cells)
    return (k if abs(cells - k) <= 1e-9 * max(1.0, cells) else math.ceil(cells)) + 1


@dataclass(frozen=True)
class GridSpec:
    """A regular grid of terrain nodes covering world ``x_range`` x ``y_range`` (m) with
    cell size ``resolution`` (m); node ``[0, 0]`` at ``(x_range[0], y_range[0])``."""

    x_range: tuple[float, float]
    y_range: tuple[float, float]
    resolution: float

    @property
    def origin(self) -> tuple[float, float]:
        """World ``(x, y)`` (m) of node ``[0, 0]``."""
        return float(self.x_range[0]), float(self.y_range[0])

    @property
    def shape(self) -> tuple[int, int]:
        """Node counts ``(nx, ny)`` (what the generators build on these ranges)."""
        res = float(self.resolution)
        return (
            _node_count(self.x_range[0], self.x_range[1], res),
            _node_count(self.y_range[0], self.y_range[1], res),
        )

    def kwargs(self) -> dict[str, Any]:
        """``x_range``, ``y_range``, ``resolution`` as generator keyword arguments."""
        return {"x_range": self.x_range, "y_range": self.y_range, "resolution": self.resolution}


WORKSPACE: GridSpec = GridSpec(x_range=(0.1, 1.1), y_range=(-0.4, 0.4), resolution=0.01)
"""The one terrain grid definition: the UR5 digging workspace (m). The generators' default
grid, the environment's grid (``EnvConfig.grid_*``) and the PyBullet heightfield's."""

SLOPE_X_REF: float = 0.6
"""World ``x`` (m) at which ``slope:Z:DEG`` has height ``Z`` (DESIGN section 3)."""

NPZ_KEYS: tuple[str, ...] = ("heights", "origin", "resolution")
"""Keys a terrain ``.npz`` file must hold (DESIGN section 3)."""

_MAX_NODES = 50_000_000  # refuse grids that would not fit in memory comfortably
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
        i, j, s, t, _, _ = self._locate(x, y)
        h = self.heights
        z = (1.0 - s) * ((1.0 - t) * h[i, j] + t * h[i, j + 1]) + s * (
            (1.0 - t) * h[i + 1, j] + t * h[i + 1, j + 1]
        )
        return np.asarray(z)

    def gradient(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        """Exact ``(dz/dx, dz/dy)`` (m/m) of the bilinear surface at world ``(x, y)``.

        Piecewise per cell (border points use the cell chosen by :meth:`_locate`).
        Outside the grid the clamped direction has zero derivative.
        """
        i, j, s, t, in_x, in_y = self._locate(x, y)
        h = self.heights
        dzdx = ((1.0 - t) * (h[i + 1, j] - h[i, j]) + t * (h[i + 1, j + 1] - h[i, j + 1])) / (
            self.resolution
        )
        dzdy = ((1.0 - s) * (h[i, j + 1] - h[i, j]) + s * (h[i + 1, j + 1] - h[i + 1, j])) / (
            self.resolution
        )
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
        zx, zy = self.gradient(x, y)
        return self.height(x, y), np.asarray(zx * d[0] + zy * d[1])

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


# --------------------------------------------------------------------- generators
def _grid(
    x_range: tuple[float, float], y_range: tuple[float, float], resolution: float
) -> tuple[tuple[float, float], np.ndarray, np.ndarray]:
    """Origin and world ``X, Y`` node coordinates ``[nx, ny]`` covering the ranges."""
    res = positive("resolution", resolution)
    counts = []
    for name, rng in (("x_range", x_range), ("y_range", y_range)):
        try:
            vals = tuple(rng)
        except TypeError:
            vals = ()
        ok = len(vals) == 2 and all(is_real(v) and math.isfinite(v) for v in vals)
        if not ok or not rng[1] > rng[0]:
            raise ValueError(
                f"{name}={rng!r} is invalid: it must be two finite numbers (lo, hi), hi > lo (m)"
            )
        counts.append(_node_count(rng[0], rng[1], res))
    if counts[0] * counts[1] > _MAX_NODES:
        raise ValueError(
            f"resolution={resolution!r} gives a {counts[0]} x {counts[1]} grid: at most "
            f"{_MAX_NODES} nodes are allowed"
        )
    origin = (float(x_range[0]), float(y_range[0]))
    xs = origin[0] + res * np.arange(counts[0])
    ys = origin[1] + res * np.arange(counts[1])
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return origin, gx, gy


def _slope_deg(name: str, deg: object) -> float:
    d = finite(name, deg, "a finite angle in degrees, -90 < deg < 90")
    if not -90.0 < d < 90.0:
        raise ValueError(f"{name}={deg!r} is invalid: it must be in degrees, -90 < deg < 90")
    return d


def flat(
    z: float,
    *,
    x_range: tuple[float, float] = WORKSPACE.x_range,
    y_range: tuple[float, float] = WORKSPACE.y_range,
    resolution: float = WORKSPACE.resolution,
) -> Heightmap:
    """Flat terrain at world height ``z`` (m) over ``x_range`` x ``y_range`` (m)."""
    zf = finite("z", z)
    origin, gx, _ = _grid(x_range, y_range, resolution)
    return Heightmap(np.full(gx.shape, zf), origin, resolution)


def slope(
    z: float,
    deg: float,
    *,
    x_ref: float = SLOPE_X_REF,
    x_range: tuple[float, float] = WORKSPACE.x_range,
    y_range: tuple[float, float] = WORKSPACE.y_range,
    resolution: float = WORKSPACE.resolution,
) -> Heightmap:
    """Plane of height ``z`` (m) at ``x = x_ref`` rising with ``x`` by ``deg`` degrees.

    Positive ``deg`` rises away from the robot; the surface is constant along ``y``.
    """
    zf = finite("z", z)
    d = _slope_deg("deg", deg)
    xr = finite("x_ref", x_ref)
    origin, gx, _ = _grid(x_range, y_range, resolution)
    return Heightmap(zf + math.tan(math.radians(d)) * (gx - xr), origin, resolution)


def smooth_random(
    seed: int,
    base_z: float = -0.05,
    amplitude: float = 0.03,
    length_scale: float = 0.12,
    *,
    max_tilt_deg: float = 0.0,
    x_range: tuple[float, float] = WORKSPACE.x_range,
    y_range: tuple[float, float] = WORKSPACE.y_range,
    resolution: float = WORKSPACE.resolution,
) -> Heightmap:
    """Smooth random terrain, deterministic for a given ``seed`` and grid.

    White noise from ``np.random.default_rng(seed)`` is smoothed by a Gaussian of
    standard deviation ``length_scale`` (m), made zero-mean and scaled so that its peak
    deviation is ``amplitude`` (m), then added to ``base_z`` (m). With
    ``max_tilt_deg > 0`` a random tilt, uniform in ``[-max_tilt_deg, max_tilt_deg]``
    degrees about each of ``x`` and ``y``, pivots about world ``(x, y) = (0.6, 0)``.
    """
    if not (isinstance(seed, numbers.Integral) and not isinstance(seed, bool | np.bool_)):
        raise ValueError(f"seed={seed!r} is invalid: it must be an integer >= 0")
    if seed < 0:
        raise ValueError(f"seed={seed!r} is invalid: it must be an integer >= 0")
    bz = finite("base_z", base_z)
    amp = finite("amplitude", amplitude, "a finite number >= 0 (m)")
    if amp < 0:
        raise ValueError(f"amplitude={amplitude!r} is invalid: it must be a finite number >= 0 (m)")
    ls = positive("length_scale", length_scale)
    tilt = finite("max_tilt_deg", max_tilt_deg, "in degrees, 0 <= max_tilt_deg < 90")
    if not 0.0 <= tilt < 90.0:
        raise ValueError(
            f"max_tilt_deg={max_tilt_deg!r} is invalid: it must be in degrees, "
            "0 <= max_tilt_deg < 90"
        )
    origin, gx, gy = _grid(x_range, y_range, resolution)
    rng = np.random.default_rng(int(seed))
    field = ndimage.gaussian_filter(
        rng.standard_normal(gx.shape), sigma=ls / float(resolution), mode="reflect"
    )
    field -= field.mean()
    peak = np.abs(field).max()
    field = field * (amp / peak) if peak > 0 else np.zeros_like(field)
    tx, ty = np.radians(rng.uniform(-tilt, tilt, size=2))
    field += math.tan(tx) * (gx - SLOPE_X_REF) + math.tan(ty) * gy
    return Heightmap(bz + field, origin, resolution)


GENERATORS: dict[str, Callable[..., Heightmap]] = {
    "flat": flat,
    "slope": slope,
    "random": smooth_random,
}
"""Terrain generators by spec kind; positional arguments follow the spec's fields."""


# --------------------------------------------------------------------- specs
def _spec_float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise ValueError(text)
    return v


def _spec_seed(text: str) -> int:
    v = int(text)
    if v < 0:
        raise ValueError(text)
    return v


_SPEC_FIELDS: dict[str, tuple[tuple[str, Callable[[str], Any]], ...]] = {
    "flat": (("Z", _spec_float),),
    "slope": (("Z", _spec_float), ("DEG", _spec_float)),
    "random": (("SEED", _spec_seed),),
}
"""Field names and parsers of each spec kind (keys match :data:`GENERATORS`)."""

SPEC_FORMS: tuple[str, ...] = (
    *(":".join([kind, *(name for name, _ in fields)]) for kind, fields in _SPEC_FIELDS.items()),
    "PATH.npz",
)
"""The allowed spec forms, for messages and help texts."""

_ALLOWED = "allowed forms: " + ", ".join(SPEC_FORMS) + " (Z in m, DEG in degrees, SEED >= 0)"


def parse_spec(spec: str) -> Heightmap:
    """The terrain a spec names: ``flat:Z``, ``slope:Z:DEG``, ``random:SEED`` or a path.

    ``random:SEED`` is :func:`smooth_random` with its defaults (an excav-gym extension).
    Anything else is read as a path to an ``.npz`` file (:func:`load_npz`).
    """
    if not isinstance(spec, str | os.PathLike) or not str(spec).strip():
        raise ValueError(f"terrain spec {spec!r} is empty or not a string; {_ALLOWED}")
    text = str(spec).strip()
    kind, _, rest = text.partition(":")
    if kind in _SPEC_FIELDS:
        fields = _SPEC_FIELDS[kind]
        parts = rest.split(":") if rest else []
        form = ":".join([kind, *(name for name, _ in fields)])
        if len(parts) != len(fields):
            raise ValueError(
                f"terrain spec {text!r} has {len(parts)} field(s) after {kind!r} but "
                f"{form} takes {len(fields)}; {_ALLOWED}"
            )
        args = []
        for (name, conv), part in zip(fields, parts, strict=True):
            try:
                args.append(conv(part.strip()))
            except ValueError:
                raise ValueError(
                    f"terrain spec {text!r}: {name}={part!r} is not a valid value "
                    f"(in {form}); {_ALLOWED}"
                ) from None
        try:
            return GENERATORS[kind](*args)
        except ValueError as err:
            raise ValueError(f"terrain spec {text!r}: {err}; {_ALLOWED}") from None
    path = Path(text)
    if path.suffix.lower() == ".npz" or path.exists():
        try:
            return load_npz(path)
        except ValueError as err:
            raise ValueError(f"terrain spec {text!r}: {err}; {_ALLOWED}") from None
    raise ValueError(
        f"terrain spec {text!r} is neither a known kind ({', '.join(_SPEC_FIELDS)}) nor an "
        f"existing file; {_ALLOWED}"
    )


# --------------------------------------------------------------------- files
def load_npz(path: str | os.PathLike[str]) -> Heightmap:
    """Read a terrain ``.npz`` with keys ``heights``, ``origin``, ``resolution``."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"terrain file {str(p)!r} does not exist or is not a file")
    try:
        data = np.load(p, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        raise ValueError(f"cannot read terrain file {str(p)!r}: {err}") from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise ValueError(
            f"terrain file {str(p)!r} is a single .npy array, not an .npz archive with keys "
            + ", ".join(NPZ_KEYS)
        )
    with data:
        for key in NPZ_KEYS:
            if key not in data.files:
                raise ValueError(
                    f"terrain file {str(p)!r} lacks key {key!r}; it has "
                    f"{sorted(data.files)} and needs {', '.join(NPZ_KEYS)}"
                )
        try:
            heights = data["heights"]
            origin = np.asarray(data["origin"], dtype=float).reshape(-1)
            res = np.asarray(data["resolution"])
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
            raise ValueError(f"cannot read terrain file {str(p)!r}: {err}") from None
    if res.size != 1 or res.dtype.kind not in "iuf":
        raise ValueError(
            f"terrain file {str(p)!r}: resolution={res.tolist()!r} is invalid: it must be "
            "one number > 0 (m)"
        )
    try:
        return Heightmap(heights, tuple(origin.tolist()), float(res.reshape(-1)[0]))
    except ValueError as err:
        raise ValueError(f"terrain file {str(p)!r}: {err}") from None


def save_npz(hm: Heightmap, path: str | os.PathLike[str]) -> Path:
    """Write ``hm`` to ``path`` atomically (temporary file in the same folder, then replace).

    The file is written exactly at ``path`` (no suffix is added); returns that path.
    """
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(
                f,
                heights=np.asarray(hm.heights),
                origin=np.asarray(hm.origin, dtype=np.float64),
                resolution=np.float64(hm.resolution),
            )
        os.chmod(tmp, 0o644)
        os.replace(tmp, p)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return p
