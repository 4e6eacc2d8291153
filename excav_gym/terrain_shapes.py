"""Terrain families: a wider training distribution and held-out shapes training never samples.

Two named families, each a seeded draw ``family(rng, **grid) -> (kind, Heightmap)``
(``terrain="wide"`` / ``terrain="heldout"`` in the environment, or one held-out shape by
name, e.g. ``terrain="mound"``, drawing that shape's parameters):

``wide`` (training; :data:`WIDE`): the default kinds with wider ranges plus waves

==========  =================================================================
``flat``    height ``z`` in ``[-0.10, 0.04]`` m
``slope``   ``z`` at ``x = 0.6`` in ``[-0.07, 0.01]`` m, ``deg`` in ``[-12, 12]``
``random``  smooth random: base ``[-0.08, 0.0]`` m, amplitude ``[0.005, 0.04]`` m,
            length scale ``[0.08, 0.20]`` m, tilt up to 5 deg about ``x`` and ``y``
``waves``   ``z + a sin(2 pi x / L + phase)``: ``a`` in ``[0.005, 0.02]`` m, ``L`` in
            ``[0.25, 0.5]`` m, base ``[-0.07, 0.0]`` m
==========  =================================================================

``heldout`` (evaluation only; :data:`HELDOUT_SHAPES`): shapes no training family draws

==========  =================================================================
``mound``   a cosine mound ``H`` in ``[0.02, 0.04]`` m, radius ``R`` in ``[0.08, 0.15]`` m
``trench``  a flat-bottomed trench across ``y``, depth ``[0.015, 0.035]``, width
            ``[0.08, 0.16]`` m (2 cm cosine walls)
``step``    a smoothed step at ``x`` in ``[0.6, 0.8]``, height ``[-0.03, 0.03]`` m
``bumps``   3-6 Gaussian bumps/dips of ``+-[0.01, 0.025]`` m, sigma ``[0.03, 0.06]`` m
``tilt``    a side tilt (rising to the robot's left) of ``+-[6, 10]`` deg
``steep``   a slope of ``+-[14, 20]`` deg (training slopes stay within 12 deg)
==========  =================================================================

Every shape has a spec (command lines, ``terrain=``; see :data:`SHAPE_SPECS`):
``mound:H:R``, ``trench:D:W``, ``step:H``, ``bumps:SEED``, ``tilt:DEG``, ``waves:A:L``;
a spec's base height is ``BASE_Z`` and its feature sits at ``x = CENTRE_X`` (where the
start draws put the bucket). The steep slope's spec is ``slope:Z:DEG``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from excav_gym.terrain import WORKSPACE, Heightmap, _grid, flat, slope, smooth_random
from excav_gym.validate import finite, positive

BASE_Z = -0.03
"""Base height (m) of a shape given by its spec."""
CENTRE_X = 0.7
"""World ``x`` (m) of a spec shape's feature (mound centre, trench axis, step edge)."""

_G = WORKSPACE.kwargs()


def _mesh(grid: dict):
    """Origin, node coordinates ``X, Y`` and resolution of ``grid`` over the workspace's."""
    g = {**_G, **grid}
    origin, gx, gy = _grid(g["x_range"], g["y_range"], g["resolution"])
    return origin, gx, gy, float(g["resolution"])


def _nonneg(name: str, v: object) -> float:
    f = finite(name, v)
    if f < 0:
        raise ValueError(f"{name}={v!r} is invalid: it must be a finite number >= 0 (m)")
    return f


# --------------------------------------------------------------------- generators
def mound(height: float, radius: float, *, base_z: float = BASE_Z, cx: float = CENTRE_X,
          cy: float = 0.0, **grid) -> Heightmap:
    """A raised-cosine mound of ``height`` (m, < 0: a pit) and ``radius`` (m) at ``(cx, cy)``."""
    h, r = finite("height", height), positive("radius", radius)
    origin, gx, gy, res = _mesh(grid)
    d = np.hypot(gx - cx, gy - cy) / r
    bump = np.where(d < 1.0, 0.5 * (1.0 + np.cos(np.pi * np.minimum(d, 1.0))), 0.0)
    return Heightmap(finite("base_z", base_z) + h * bump, origin, res)


def trench(depth: float, width: float, *, base_z: float = BASE_Z, cx: float = CENTRE_X,
           wall: float = 0.02, **grid) -> Heightmap:
    """A flat-bottomed trench across ``y``: ``depth`` (m) below ``base_z`` over ``width`` (m)
    centred at ``x = cx``, with raised-cosine walls ``wall`` (m) wide."""
    d, w = _nonneg("depth", depth), positive("width", width)
    origin, gx, _, res = _mesh(grid)
    half = 0.5 * w
    u = np.clip((np.abs(gx - cx) - half) / wall + 1.0, 0.0, 1.0)  # 0 inside, 1 outside
    prof = 0.5 * (1.0 + np.cos(np.pi * u))
    return Heightmap(finite("base_z", base_z) - d * prof, origin,
                     res)


def step(height: float, *, base_z: float = BASE_Z, x_edge: float = CENTRE_X,
         width: float = 0.01, **grid) -> Heightmap:
    """A step of ``height`` (m; > 0 rises away from the robot) at ``x = x_edge``, smoothed
    by a ``tanh`` of ``width`` (m)."""
    h = finite("height", height)
    origin, gx, _, res = _mesh(grid)
    z = finite("base_z", base_z) + 0.5 * h * (1.0 + np.tanh((gx - x_edge) / positive("width",
                                                                                   width)))
    return Heightmap(z, origin, res)


def bumps(seed: int, *, base_z: float = BASE_Z, **grid) -> Heightmap:
    """3-6 Gaussian bumps and dips (``+-[0.01, 0.025]`` m, sigma ``[0.03, 0.06]`` m) in
    ``x`` ``[0.45, 0.95]``, ``y`` ``[-0.15, 0.15]``, from ``np.random.default_rng(seed)``."""
    if not isinstance(seed, int | np.integer) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed={seed!r} is invalid: it must be an integer >= 0")
    rng = np.random.default_rng(int(seed))
    origin, gx, gy, res = _mesh(grid)
    z = np.full(gx.shape, finite("base_z", base_z))
    for _ in range(int(rng.integers(3, 7))):
        a = rng.uniform(0.01, 0.025) * rng.choice((-1.0, 1.0))
        s = rng.uniform(0.03, 0.06)
        x0, y0 = rng.uniform(0.45, 0.95), rng.uniform(-0.15, 0.15)
        z += a * np.exp(-((gx - x0) ** 2 + (gy - y0) ** 2) / (2 * s * s))
    return Heightmap(z, origin, res)


def tilt(deg: float, *, base_z: float = BASE_Z, **grid) -> Heightmap:
    """A side tilt: height ``base_z`` at ``y = 0`` rising by ``deg`` degrees towards ``+y``
    (the robot's left), constant along ``x``."""
    d = finite("deg", deg)
    if not -45.0 < d < 45.0:
        raise ValueError(f"deg={deg!r} is invalid: it must be in degrees, -45 < deg < 45")
    origin, gx, gy, res = _mesh(grid)
    return Heightmap(finite("base_z", base_z) + math.tan(math.radians(d)) * gy, origin,
                     res)


def waves(amplitude: float, wavelength: float, *, base_z: float = BASE_Z, phase: float = 0.0,
          **grid) -> Heightmap:
    """``base_z + amplitude * sin(2 pi x / wavelength + phase)``: waves along ``x``."""
    a, lam = _nonneg("amplitude", amplitude), positive("wavelength", wavelength)
    origin, gx, _, res = _mesh(grid)
    z = finite("base_z", base_z) + a * np.sin(2 * np.pi * gx / lam + float(phase))
    return Heightmap(z, origin, res)


SHAPE_SPECS: dict[str, tuple[Callable[..., Heightmap], tuple[str, ...], tuple[type, ...]]] = {
    "mound": (mound, ("H", "R"), (float, float)),
    "trench": (trench, ("D", "W"), (float, float)),
    "step": (step, ("H",), (float,)),
    "bumps": (bumps, ("SEED",), (int,)),
    "tilt": (tilt, ("DEG",), (float,)),
    "waves": (waves, ("A", "L"), (float, float)),
}
"""Spec kind -> (generator, field names, field types) of the shape specs."""

SHAPE_FORMS: tuple[str, ...] = tuple(":".join([k, *f]) for k, (_, f, _) in SHAPE_SPECS.items())


def parse_shape_spec(kind: str, parts: list[str]) -> Heightmap:
    """The terrain of a shape spec ``kind:FIELD...`` (``ValueError`` naming a bad field)."""
    fn, names, types = SHAPE_SPECS[kind]
    form = ":".join([kind, *names])
    if len(parts) != len(names):
        raise ValueError(f"{form} takes {len(names)} field(s), {len(parts)} given")
    args = []
    for name, typ, part in zip(names, types, parts, strict=True):
        try:
            v = typ(part.strip())
        except ValueError:
            raise ValueError(f"{name}={part!r} is not a valid value (in {form})") from None
        if typ is float and not math.isfinite(v):
            raise ValueError(f"{name}={part!r} is not a valid value (in {form})")
        args.append(v)
    return fn(*args)


# --------------------------------------------------------------------- family draws
def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _sign(rng: np.random.Generator) -> float:
    return float(rng.choice((-1.0, 1.0)))


Draw = Callable[..., Heightmap]

WIDE: dict[str, Draw] = {
    "flat": lambda rng, **g: flat(_u(rng, -0.10, 0.04), **g),
    "slope": lambda rng, **g: slope(_u(rng, -0.07, 0.01), _u(rng, -12.0, 12.0), **g),
    "random": lambda rng, **g: smooth_random(
        int(rng.integers(2**31 - 1)), _u(rng, -0.08, 0.0), _u(rng, 0.005, 0.04),
        _u(rng, 0.08, 0.20), max_tilt_deg=5.0, **g),
    "waves": lambda rng, **g: waves(_u(rng, 0.005, 0.02), _u(rng, 0.25, 0.5),
                                    base_z=_u(rng, -0.07, 0.0), phase=_u(rng, 0, 2 * np.pi), **g),
}
"""The wider training family: kind -> ``draw(rng, **grid)``."""

HELDOUT_SHAPES: dict[str, Draw] = {
    "mound": lambda rng, **g: mound(_u(rng, 0.02, 0.04), _u(rng, 0.08, 0.15),
                                    base_z=_u(rng, -0.06, -0.02), cx=_u(rng, 0.6, 0.8),
                                    cy=_u(rng, -0.03, 0.03), **g),
    "trench": lambda rng, **g: trench(_u(rng, 0.015, 0.035), _u(rng, 0.08, 0.16),
                                      base_z=_u(rng, -0.05, -0.01), cx=_u(rng, 0.6, 0.8), **g),
    "step": lambda rng, **g: step(_sign(rng) * _u(rng, 0.01, 0.03), base_z=_u(rng, -0.05, -0.01),
                                  x_edge=_u(rng, 0.6, 0.8), **g),
    "bumps": lambda rng, **g: bumps(int(rng.integers(2**31 - 1)), base_z=_u(rng, -0.06, -0.02),
                                    **g),
    "tilt": lambda rng, **g: tilt(_sign(rng) * _u(rng, 6.0, 10.0), base_z=_u(rng, -0.06, -0.01),
                                  **g),
    "steep": lambda rng, **g: slope(_u(rng, -0.06, 0.0), _sign(rng) * _u(rng, 14.0, 20.0), **g),
}
"""The held-out shapes (never drawn by a training family): kind -> ``draw(rng, **grid)``."""

FAMILIES: dict[str, dict[str, Draw]] = {
    "wide": WIDE,
    "heldout": HELDOUT_SHAPES,
    **{k: {k: d} for k, d in HELDOUT_SHAPES.items()},
    "waves": {"waves": WIDE["waves"]},
}
"""Terrain modes beyond the default kinds: a family (``wide``, ``heldout``: a kind drawn
uniformly, then its parameters), one held-out shape or ``waves`` (its parameters drawn)."""

TRAIN_FAMILIES: tuple[str, ...] = ("wide",)
"""Families a training run may draw (held-out shapes are evaluation only)."""


def draw(mode: str, rng: np.random.Generator, **grid) -> tuple[str, Heightmap]:
    """Draw ``(kind, terrain)`` from the family or shape ``mode`` with ``rng``."""
    fam = FAMILIES[mode]
    kinds = tuple(fam)
    kind = kinds[int(rng.integers(len(kinds)))] if len(kinds) > 1 else kinds[0]
    return kind, fam[kind](rng, **grid)


__all__ = [
    "BASE_Z",
    "CENTRE_X",
    "FAMILIES",
    "HELDOUT_SHAPES",
    "SHAPE_FORMS",
    "SHAPE_SPECS",
    "TRAIN_FAMILIES",
    "WIDE",
    "bumps",
    "draw",
    "mound",
    "parse_shape_spec",
    "step",
    "tilt",
    "trench",
    "waves",
]
