"""Terrains: the grid definition, generators, command-line specs and ``.npz`` files.

Pure numpy (plus ``scipy.ndimage`` for smoothing). Frame: the world frame (UR5 base),
``x`` forward away from the robot, ``y`` to the robot's left, ``z`` up; metres. The
surface itself is :class:`~excav_gym.heightmap.Heightmap` (re-exported here; nodes,
bilinear queries, the cell-centred volume convention). :data:`WORKSPACE` is the one
terrain grid definition.

Terrain specs (command lines, configs)::

    flat:Z        flat at height Z (m)
    slope:Z:DEG   height Z at x = 0.6 m, rising away from the robot (with x) by DEG degrees
    random:SEED   smooth random terrain, seeded (excav-gym's extension to docs/design.md section 3)
    PATH.npz      a file with keys ``heights``, ``origin``, ``resolution``
"""

from __future__ import annotations

import math
import numbers
import os
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from excav_gym.fileio import atomic_write
from excav_gym.heightmap import Heightmap
from excav_gym.validate import finite, is_real, positive

__all__ = [
    "GENERATORS",
    "NPZ_KEYS",
    "SLOPE_X_REF",
    "SPEC_FORMS",
    "WORKSPACE",
    "GridSpec",
    "Heightmap",
    "flat",
    "load_npz",
    "parse_spec",
    "save_npz",
    "slope",
    "smooth_random",
]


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

    def template(self) -> Heightmap:
        """A flat terrain (z = 0) on this grid."""
        return flat(0.0, **self.kwargs())

    def resample(self, hm: Heightmap) -> Heightmap:
        """``hm`` on this grid (bilinear; returned unchanged when the grids agree)."""
        t = self.template()
        if (
            hm.heights.shape == t.heights.shape
            and hm.origin == t.origin
            and math.isclose(hm.resolution, t.resolution)
        ):
            return hm
        gx, gy = np.meshgrid(t.xs, t.ys, indexing="ij")
        return t.with_heights(hm.height(gx, gy))


WORKSPACE: GridSpec = GridSpec(x_range=(0.1, 1.1), y_range=(-0.4, 0.4), resolution=0.01)
"""The one terrain grid definition: the UR5 digging workspace (m). The generators' default
grid, the environment's grid (``EnvConfig.grid_*``) and the PyBullet heightfield's."""

HEIGHT_RANGE: tuple[float, float] = (-0.4, 0.3)
"""World ``z`` range (m) the simulator's heightfield can show (``EnvConfig.height_range``
and ``bullet_sim.TerrainGrid`` default to it)."""

SLOPE_X_REF: float = 0.6
"""World ``x`` (m) at which ``slope:Z:DEG`` has height ``Z`` (docs/design.md section 3)."""

NPZ_KEYS: tuple[str, ...] = ("heights", "origin", "resolution")
"""Keys a terrain ``.npz`` file must hold (docs/design.md section 3)."""

_MAX_NODES = 50_000_000  # refuse grids that would not fit in memory comfortably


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
    from scipy import ndimage  # here: scipy.ndimage costs ~0.3-1 s of imports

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
    from excav_gym.terrain_shapes import SHAPE_FORMS, SHAPE_SPECS, parse_shape_spec

    if kind in SHAPE_SPECS:  # the shapes of excav_gym.terrain_shapes (mound:H:R, ...)
        try:
            return parse_shape_spec(kind, rest.split(":") if rest else [])
        except ValueError as err:
            raise ValueError(f"terrain spec {text!r}: {err}; shape forms: "
                             + ", ".join(SHAPE_FORMS)) from None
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
    """Write ``hm`` to ``path`` atomically (:func:`excav_gym.fileio.atomic_write`).

    The file is written exactly at ``path`` (no suffix is added); returns that path.
    """
    return atomic_write(
        path,
        lambda f: np.savez_compressed(
            f,
            heights=np.asarray(hm.heights),
            origin=np.asarray(hm.origin, dtype=np.float64),
            resolution=np.float64(hm.resolution),
        ),
    )
