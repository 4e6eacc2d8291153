"""Heightmap soil: cutting, collection, pushing, spilling and cutting resistance (numpy).

Frame: the world frame (UR5 base): ``x`` forward away from the robot, ``y`` to the
robot's left, ``z`` up. Metres, seconds, kilograms, newtons. The terrain is a
:class:`~excav_gym.terrain.Heightmap` grid of nodes; node ``[i, j]`` stands for a square
cell of area ``resolution**2`` centred on it, so the terrain volume is
``heights.sum() * cell_area`` (relative to ``z = 0``).

The bucket is described at every step by its tip (centre of the cutting edge), its heel
(centre of the rear edge of the bottom plate), the plane's unit ``normal`` (along the
cutting edge, pointing to the robot's left as :attr:`excav_gym.plane.DigPlane.normal`)
and the tip velocity. In the digging plane ``(r, z)`` (``e_r = normal x z``,
:meth:`excav_gym.plane.DigPlane.radial_of`) the heading is ``h = (tip - heel)/|tip - heel|`` and
the plate's interior normal ``n_int = (h_z, -h_r)`` (DESIGN section 1). The bucket's
cross-section is the rectangle with corners heel, tip, ``tip + H n_int`` and
``heel + H n_int`` (``H`` = back-plate height): bottom plate heel-tip, back plate at the
heel, open top and front.

Each :meth:`SoilModel.step` does, on a small window of cells around the bucket only
(vectorised, no Python loop over cells):

1. **Spill.** The holding capacity depends on the heading angle only
   (:func:`capacity_fraction`: walls must support the soil, whose free surface may not
   be steeper than the repose angle from either rim); held soil above it falls on the
   cells under the tip, spread as a cone as wide as a full bucket's repose heap.
2. **Cut.** Cells within the bucket width whose centres lie under the bucket's
   cross-section (or, for steps longer than a quarter cell, under the cutting edge's
   path ``tip - v dt -> tip``) are cut down to the lower envelope of that shape.
3. **Collect or push.** Edge-first motion (``t . n_int >= 0``) collects the cut soil up to
   the capacity; the excess, and all of it when the underside or back presses the soil
   (``t . n_int < 0`` below the surface: ``pushing``), is deposited evenly on the cells
   of a band two cells deep just ahead of the bucket (horizontal direction of motion;
   of the tip when the motion is nearly vertical), or on the nearest grid cell when that
   band is outside the grid.
4. **Relax.** Where soil was deposited, the window (less the cells under the bucket)
   slumps toward the repose slope by one explicit, volume-exact half-step (``x`` and
   ``y`` neighbours alternately, at most every 1/60 s); :meth:`SoilModel.settle` relaxes
   the whole map.
5. **Resist.** The cutting force is the Fundamental Earthmoving Equation with McKyes's
   wedge factors (:func:`fee_force`) at the tip's depth below the undisturbed surface
   (or a pile just ahead); pressing with the underside adds a bearing-capacity term
   (:func:`bearing_pressure`). The force opposes the tip velocity.

Terrain volume plus held volume is conserved to rounding: every removal is deposited.
The depth reference is the terrain at :meth:`SoilModel.reset`, so a second pass over a
trench in the same episode overestimates the depth there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import lru_cache
from typing import Any, Protocol

import numpy as np

from excav_gym.config import BucketGeometry
from excav_gym.plane import DigPlane

GRAVITY: float = 9.81
"""Gravitational acceleration (m/s^2)."""

_PUSH_TOL = 1e-6  # |t . n_int| below this counts as edge-first (pure penetration)
_RELAX_RATE = 0.25  # share of a neighbour pair's excess difference moved per axis and step
_ALPHA_DEG = np.arange(5.0, 90.5, 1.0)  # rake-angle grid (deg); rakes are clipped into it
_BETA_DEG = np.arange(1.0, 89.5, 0.5)  # failure-plane angles (deg) minimised over
_DEPTHS = np.geomspace(1e-4, 1.0, 41)  # depth nodes (m) of the tabulated FEE
_DEPTH_LIST: list[float] = _DEPTHS.tolist()
_ALPHA_MIN_DEG = float(_ALPHA_DEG[0])
_INV_LOG_DEPTH_STEP = 1.0 / math.log(_DEPTHS[1] / _DEPTHS[0])
_RELAX_PERIOD = 1.0 / 60.0  # s: the window relaxes at most this often (steps are ~1/240 s)
_AHEAD_CELLS = 5  # window margin (cells) ahead of the bucket, where displaced soil piles
_CAP_ANGLES = 361  # heading-angle samples (1 deg apart) of the capacity table over [-pi, pi]
_CAP_SAMPLES = 32  # samples per side of the bucket section in the capacity table


class HeightmapLike(Protocol):
    """What the soil model reads of a terrain: node heights on a regular grid."""

    heights: np.ndarray
    origin: tuple[float, float]
    resolution: float


def _check(name: str, value: float, ok: bool, allowed: str) -> None:
    if not ok:
        raise ValueError(f"soil.{name}={value!r} is invalid: allowed {allowed}")


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class SoilParams:
    """Soil properties (SI units; angles in rad).

    ``density`` (kg/m^3; light soil: the paper's full bucket weighs ~1.6 N),
    ``friction_angle`` (internal, phi), ``cohesion`` (Pa), ``repose_angle`` (free-surface
    slope of held and slumping soil), ``soil_metal_friction`` (delta), ``surcharge``
    (Pa on the surface ahead of the bucket).
    """

    density: float = 1000.0
    friction_angle: float = math.radians(32.0)
    cohesion: float = 200.0
    repose_angle: float = math.radians(35.0)
    soil_metal_friction: float = math.radians(20.0)
    surcharge: float = 0.0

    def __post_init__(self) -> None:
        d = self.density
        _check("density", d, _finite(d) and d > 0, "a finite number > 0 (kg/m^3)")
        for name in ("friction_angle", "repose_angle", "soil_metal_friction"):
            v = getattr(self, name)
            _check(name, v, _finite(v) and 0 < v < math.pi / 2, "(0, pi/2) rad")
        for name in ("cohesion", "surcharge"):
            v = getattr(self, name)
            _check(name, v, _finite(v) and v >= 0, "a finite number >= 0 (Pa)")

    @property
    def unit_weight(self) -> float:
        """Weight per volume, ``density * g`` (N/m^3)."""
        return self.density * GRAVITY


@dataclass(frozen=True)
class SoilRandomization:
    """Uniform ranges ``(lo, hi)`` of every :class:`SoilParams` field (domain randomisation)."""

    density: tuple[float, float] = (800.0, 1400.0)
    friction_angle: tuple[float, float] = (math.radians(28.0), math.radians(38.0))
    cohesion: tuple[float, float] = (0.0, 500.0)
    repose_angle: tuple[float, float] = (math.radians(30.0), math.radians(40.0))
    soil_metal_friction: tuple[float, float] = (math.radians(15.0), math.radians(25.0))
    surcharge: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            rng = getattr(self, f.name)
            ok = (
                isinstance(rng, tuple)
                and len(rng) == 2
                and all(_finite(v) for v in rng)
                and rng[0] <= rng[1]
            )
            _check(
                f"randomization.{f.name}", rng, ok, "a pair (lo, hi) of finite numbers, lo <= hi"
            )
        # both ends must be valid parameters (SoilParams raises naming the bad one)
        SoilParams(**{f.name: getattr(self, f.name)[0] for f in fields(self)})
        SoilParams(**{f.name: getattr(self, f.name)[1] for f in fields(self)})

    def sample(self, rng: np.random.Generator) -> SoilParams:
        """Draw one :class:`SoilParams`, each field uniform in its range."""
        return SoilParams(
            **{f.name: float(rng.uniform(*getattr(self, f.name))) for f in fields(self)}
        )


@dataclass(frozen=True)
class SoilStep:
    """What one :meth:`SoilModel.step` did (volumes in m^3 this step, force in N, world)."""

    cut_volume: float
    collected_volume: float
    displaced_volume: float
    spilled_volume: float
    held_volume: float
    force: np.ndarray
    held_mass: float
    pushing: bool
    depth: float = 0.0
    """Depth (m) of the tip below the soil surface (0 when above)."""
    capacity: float = 0.0
    """Holding capacity (m^3) at this step's heading."""


# --------------------------------------------------------------------- capacity
def _capacity_thresholds(
    plate_length: float, back_height: float, angles: Any, n: int
) -> np.ndarray:
    """``[n_angles, n * n]`` repose thresholds: a sample point holds soil iff its
    threshold is ``<= tan(repose)`` (``inf``: never; see :func:`capacity_fraction`)."""
    a = np.asarray(angles, dtype=float).reshape(-1, 1)
    u = (np.arange(n) + 0.5) / n * plate_length
    v = (np.arange(n) + 0.5) / n * back_height
    uu, vv = (m.ravel()[None, :] for m in np.meshgrid(u, v, indexing="ij"))
    hr, hz = np.cos(a), np.sin(a)
    nr, nz = hz, -hr
    r, z = uu * hr + vv * nr, uu * hz + vv * nz
    thr = np.full(r.shape, -np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for pr, pz in (
            (plate_length * hr, plate_length * hz),
            (back_height * nr, back_height * nz),
        ):
            # z <= pz + tan(repose) |r - pr| + 1e-12  <=>  (z - pz - 1e-12) / |r - pr| <= tan
            rise, run = z - pz - 1e-12, np.abs(r - pr)
            t = np.where(run > 0.0, rise / run, np.where(rise <= 0.0, -np.inf, np.inf))
            np.maximum(thr, t, out=thr)
        du, dv = -hz, hr  # "down" in the bucket's (u along h, v along n_int) coordinates
        su = np.where(du < 0, uu / -du, np.where(du > 0, (plate_length - uu) / du, np.inf))
        sv = np.where(dv < 0, vv / -dv, np.where(dv > 0, (back_height - vv) / dv, np.inf))
    thr[~np.where(su < sv, du < 0, dv < 0)] = np.inf
    return thr


def capacity_fraction(
    plate_length: float, back_height: float, repose_angle: float, angles: Any, n: int = 48
) -> np.ndarray:
    """Fraction of the bucket's rectangle that holds soil at heading angles ``angles``.

    ``angles`` (rad) are ``atan2(h_z, h_r)`` in the digging plane. The cross-section is
    sampled on ``n x n`` points; a point holds soil when (a) the vertical ray down from it
    leaves the rectangle through a wall (bottom or back plate), not an open face, and
    (b) it lies below both repose cones ``z <= z_P + tan(repose) |r - r_P|`` of the two
    rims ``P`` (the cutting edge and the top of the back plate). Flat with the tip toward
    the robot (``-pi``) about a third holds; curled (about ``3 pi / 4``) most of it;
    opening downward nothing.

    Condition (b) is tested as ``(z - z_P - 1e-12) / |r - r_P| <= tan(repose)``: the
    per-point thresholds do not depend on the repose angle, so :func:`_capacity_table`
    reuses them for every soil.
    """
    thr = _capacity_thresholds(plate_length, back_height, angles, n)
    return (thr <= math.tan(repose_angle)).mean(axis=1)


def _capacity_table(plate_length: float, back_height: float, repose_angle: float) -> list[float]:
    """Capacity fractions on ``_CAP_ANGLES`` heading angles over ``[-pi, pi]``.

    Cached per geometry and repose angle rounded to 0.1 deg (randomised soils reuse them);
    a new repose angle costs ~30 us (one search in the geometry's sorted per-point
    thresholds, :func:`_capacity_thresholds_cached`, built once per geometry in ~25 ms),
    with the same result as :func:`capacity_fraction` bit for bit.
    """
    return _capacity_table_cached(plate_length, back_height, round(math.degrees(repose_angle), 1))


@lru_cache(maxsize=4)
def _capacity_thresholds_cached(
    plate_length: float, back_height: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The capacity table's thresholds as search keys: the sorted distinct thresholds
    ``u``, and per angle ``k`` the sorted ``k * (len(u) + 1) + index in u`` of its
    points (int64, so one ``searchsorted`` counts every angle's held points at once),
    with the per-angle key offsets."""
    angles = np.linspace(-math.pi, math.pi, _CAP_ANGLES)
    thr = _capacity_thresholds(plate_length, back_height, angles, _CAP_SAMPLES)
    u, idx = np.unique(thr, return_inverse=True)
    stride = (u.size + 1) * np.arange(_CAP_ANGLES, dtype=np.int64)
    keys = np.sort(idx.reshape(thr.shape) + stride[:, None], axis=1).ravel()
    return u, keys, stride


@lru_cache(maxsize=128)
def _capacity_table_cached(
    plate_length: float, back_height: float, repose_deg: float
) -> list[float]:
    u, keys, stride = _capacity_thresholds_cached(plate_length, back_height)
    # a point holds iff its threshold <= tan(repose), i.e. its index in u < n_le
    n_le = int(np.searchsorted(u, math.tan(math.radians(repose_deg)), side="right"))
    n = keys.size // _CAP_ANGLES
    held = np.searchsorted(keys, stride + n_le) - n * np.arange(_CAP_ANGLES)
    return (held / n).tolist()


# --------------------------------------------------------------------- resistance
_ALPHA_RAD = np.radians(_ALPHA_DEG)[:, None]
_BETA_RAD = np.radians(_BETA_DEG)[None, :]
with np.errstate(divide="ignore"):
    _COT_ALPHA_PLUS_COT_BETA = 1.0 / np.tan(_ALPHA_RAD) + 1.0 / np.tan(_BETA_RAD)
_TAN_BETA = np.tan(_BETA_RAD)


def _mckyes_parts(
    friction_angle: float, soil_metal_friction: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``2 D`` (``[n_alpha, n_beta]``), ``2 (1 + cot beta cot(beta + phi))`` (``[n_beta]``)
    and the valid wedges (``D > 1e-6`` and a positive ``N_c`` numerator, which imply the
    other conditions: ``cot alpha + cot beta > 0`` on the grids, bounded factors).

    Doubling numerator and denominator is exact, so the factors divided out of these are
    bit-identical to the formulas of :func:`mckyes_factors`.
    """
    ad = _ALPHA_RAD + soil_metal_friction
    tbp = np.tan(_BETA_RAD + friction_angle)
    with np.errstate(divide="ignore", invalid="ignore"):
        den2 = 2.0 * np.cos(ad) + (2.0 * np.sin(ad)) / tbp
        num_c = 1.0 + 1.0 / (_TAN_BETA * tbp)
    return den2, 2.0 * num_c[0], (den2 > 2e-6) & (num_c > 0)


@lru_cache(maxsize=32)
def mckyes_factors(
    friction_angle: float, soil_metal_friction: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """McKyes wedge factors ``N_gamma, N_c, N_q`` on the (rake, failure angle) grid.

    Three ``[n_alpha, n_beta]`` arrays over rake angles ``alpha`` 5..90 deg (rows, 1 deg
    apart) and failure-plane angles ``beta`` 1..89 deg (columns, 0.5 deg apart), with
    ``D = cos(alpha + delta) + sin(alpha + delta) cot(beta + phi)``::

        N_gamma = (cot alpha + cot beta) / (2 D)
        N_c     = (1 + cot beta cot(beta + phi)) / D
        N_q     = (cot alpha + cot beta) / D

    Impossible wedges (``D <= 1e-6``) hold ``inf``.
    """
    den2, num_c2, ok = _mckyes_parts(friction_angle, soil_metal_friction)
    with np.errstate(divide="ignore", invalid="ignore"):
        n_g = np.where(ok, _COT_ALPHA_PLUS_COT_BETA / den2, np.inf)
        n_c = np.where(ok, num_c2 / den2, np.inf)
    return n_g, n_c, 2.0 * n_g


class _FeeTable:
    """A :func:`_fee_table`: the ``[n_alpha, n_depth]`` array ``per`` (N/m^2), its rows as
    lists made on first read (fast scalar reads), and the first and last valid rake row."""

    __slots__ = ("per", "rows", "k_lo", "k_hi")

    def __init__(self, per: np.ndarray, k_lo: int, k_hi: int) -> None:
        self.per = per
        self.rows: list[list[float] | None] = [None] * per.shape[0]
        self.k_lo, self.k_hi = k_lo, k_hi

    def row(self, k: int) -> list[float]:
        """Rake row ``k`` on the ``_DEPTHS`` nodes, as a list."""
        r = self.rows[k]
        if r is None:
            r = self.rows[k] = self.per[k].tolist()
        return r


_ROW_STARTS = _BETA_DEG.size * np.arange(_ALPHA_DEG.size)  # flat index of each rake row


@lru_cache(maxsize=64)
def _fee_table(params: SoilParams) -> _FeeTable:
    """``min_beta (gamma d N_gamma + c N_c + q N_q)`` (N/m^2) on the rake x depth grid.

    The failure angle is minimised over the whole ``beta`` grid for every (rake, depth)
    node, so it follows the mix of weight and cohesion terms.

    Only a bracket of the ``beta`` grid is evaluated, with the same result bit for bit
    (~0.3 ms per soil instead of ~4.5 ms). ``N_gamma`` and ``N_c`` are unimodal in
    ``beta``: with ``s = alpha + delta + phi`` and the valid wedges ``beta < pi - s``,
    ``N_c = cos(phi) / (sin(beta) sin(beta + s))`` (reciprocal of a product of
    log-concave sines), and ``d ln N_gamma / d beta = sin(alpha + delta) / (sin(beta +
    phi) sin(beta + s)) - sin(alpha) / (sin(beta) sin(beta + alpha))`` changes sign once,
    from - to +, because ``sin(beta) sin(beta + alpha) / (sin(beta + phi) sin(beta +
    s))`` increases (its log-derivative is the sum of ``cot(beta) - cot(beta + phi)``
    and ``cot(beta + alpha) - cot(beta + s)``, both positive as ``0 < phi`` and
    ``alpha < s``). Below both minimisers both factors are non-increasing and above both
    non-decreasing, hence so is any non-negative combination of them (in floating point
    too: rounded products and sums are monotone), so its minimum lies between the two
    minimisers: about 20 of the 177 angles per rake, evaluated as one ragged array
    reduced per rake. ``tests/test_soil.py`` compares it with the full minimisation.
    """
    den2, num_c2, ok = _mckyes_parts(params.friction_angle, params.soil_metal_friction)
    with np.errstate(divide="ignore", invalid="ignore"):
        n_g = _COT_ALPHA_PLUS_COT_BETA / den2
        n_c = num_c2 / den2
    bad = ~ok
    n_g[bad] = np.inf
    n_c[bad] = np.inf
    k_g, k_c = n_g.argmin(axis=1), n_c.argmin(axis=1)
    lo = np.minimum(k_g, k_c)
    count = np.maximum(k_g, k_c) + 1 - lo
    start = np.zeros_like(count)
    np.cumsum(count[:-1], out=start[1:])
    # flat indices of the brackets, rake after rake
    flat = np.arange(start[-1] + count[-1]) + np.repeat(_ROW_STARTS + lo - start, count)
    g = n_g.take(flat)
    per = np.multiply.outer(params.unit_weight * _DEPTHS, g)
    if params.cohesion > 0:
        per += params.cohesion * n_c.take(flat)
    if params.surcharge > 0:
        per += params.surcharge * (2.0 * g)
    table = np.minimum.reduceat(per, start, axis=1).T
    valid = np.flatnonzero(np.isfinite(table).all(axis=1))
    if valid.size == 0:
        raise ValueError(f"no valid McKyes wedge for {params!r}")
    return _FeeTable(table, int(valid[0]), int(valid[-1]))


def _fee_lookup(fee: _FeeTable, depth: float, width: float, rake: float) -> float:
    """:func:`fee_force` on a prebuilt :func:`_fee_table` (the per-step fast path)."""
    if not depth > 0.0:
        return 0.0
    k = min(max(int(round(math.degrees(rake) - _ALPHA_MIN_DEG)), fee.k_lo), fee.k_hi)
    row = fee.row(k)
    x = math.log(depth / _DEPTH_LIST[0]) * _INV_LOG_DEPTH_STEP
    if x <= 0.0:
        per = row[0]
    else:
        j = min(int(x), len(_DEPTH_LIST) - 2)
        d0, d1 = _DEPTH_LIST[j], _DEPTH_LIST[j + 1]
        per = row[j] + (depth - d0) * (row[j + 1] - row[j]) / (d1 - d0)
    return per * depth * width


def fee_force(params: SoilParams, depth: float, width: float, rake: float) -> float:
    """Fundamental Earthmoving Equation: cutting-force magnitude (N).

    ``F = (gamma d^2 N_gamma + c d N_c + q d N_q) w`` (Reece; McKyes's wedge factors,
    :func:`mckyes_factors`) with ``gamma = density g`` (N/m^3), cutting depth ``d`` (m),
    width ``w`` (m) and rake ``alpha`` (rad, the blade's angle from the horizontal behind
    the cutting edge; clipped to 5..90 deg and to wedges that exist). The failure angle
    minimises ``F`` (:func:`_fee_table`); ``F / (w d)`` is tabulated on 41 depth nodes
    (0.1 mm .. 1 m) and interpolated linearly in ``d``, which is exact for cohesionless
    soil (``F ~ d^2``). Zero for ``d <= 0``.
    """
    return _fee_lookup(_fee_table(params), depth, width, rake)


def bearing_pressure(params: SoilParams, depth: float, footing: float) -> float:
    """Ultimate bearing pressure (Pa) of a strip footing ``footing`` m wide at ``depth`` m.

    Terzaghi's form with Vesic's factors: ``q_u = c N_c + (gamma d + q) N_q +
    gamma B N_gamma / 2``, ``N_q = e^(pi tan phi) tan^2(pi/4 + phi/2)``,
    ``N_c = (N_q - 1) cot phi``, ``N_gamma = 2 (N_q + 1) tan phi``.
    """
    tan_phi = math.tan(params.friction_angle)
    n_q = math.exp(math.pi * tan_phi) * math.tan(math.pi / 4 + params.friction_angle / 2) ** 2
    n_c = (n_q - 1.0) / tan_phi
    n_g = 2.0 * (n_q + 1.0) * tan_phi
    gamma = params.unit_weight
    return (
        params.cohesion * n_c
        + (gamma * max(depth, 0.0) + params.surcharge) * n_q
        + 0.5 * gamma * footing * n_g
    )


# --------------------------------------------------------------------- model
def _vec3(name: str, v: Any) -> tuple[float, float, float]:
    """Three floats from a 3-vector (fast path for the per-step inputs)."""
    try:
        if len(v) != 3:
            raise TypeError
        x, y, z = float(v[0]), float(v[1]), float(v[2])
    except (TypeError, ValueError):
        raise ValueError(f"{name}={v!r} is invalid: a 3-vector (world frame) is required") from None
    if not math.isfinite(x + y + z):
        raise ValueError(f"{name}={v!r} is invalid: its entries must be finite")
    return x, y, z


class SoilModel:
    """Mutable heightmap soil around a bucket; see the module docstring for the physics.

    ``heights`` is the model's own ``[nx, ny]`` copy (m, world ``z``), changed in place by
    :meth:`step` (a new array after :meth:`reset`); ``held_volume`` (m^3) is the soil in
    the bucket. :meth:`dirty_region` tells which cells changed (for a PyBullet
    heightfield update). ``total_volume()`` is conserved by every method but ``reset``.
    """

    heights: np.ndarray
    held_volume: float

    def __init__(
        self, heightmap: HeightmapLike, bucket: BucketGeometry, params: SoilParams | None = None
    ) -> None:
        self.bucket = bucket
        self.params = params if params is not None else SoilParams()
        self._initial = heightmap
        self.reset(heightmap, self.params)

    # ----------------------------------------------------------------- state
    def reset(
        self,
        heightmap: HeightmapLike | None = None,
        params: SoilParams | None = None,
        held_volume: float = 0.0,
    ) -> None:
        """Restore the terrain (``heightmap``, else the one given at construction) and the
        bucket (empty, or holding ``held_volume`` m^3); ``params`` replaces the soil."""
        hm = heightmap if heightmap is not None else self._initial
        h = np.array(hm.heights, dtype=np.float64, copy=True)
        if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2 or not np.all(np.isfinite(h)):
            raise ValueError(
                f"heights of shape {h.shape} is invalid: finite [nx, ny] with nx, ny >= 2"
            )
        if not (_finite(held_volume) and held_volume >= 0):
            raise ValueError(f"held_volume={held_volume!r} is invalid: finite and >= 0 (m^3)")
        if params is not None:
            self.params = params
        self._hm = hm
        self.heights = h
        # undisturbed surface (the depth's reference): a copy, its rows made lists on
        # first read (fast scalar reads; converting all of them costs ~0.1 ms a reset)
        self._reference = h.copy()
        self._reference_rows: list[list[float] | None] = [None] * h.shape[0]
        self._hmax = float(h.max())  # upper bound of the heights (early exit in the air)
        self.held_volume = float(held_volume)
        self.resolution = float(hm.resolution)
        self.origin = (float(hm.origin[0]), float(hm.origin[1]))
        self.cell_area = self.resolution * self.resolution
        self.xs = self.origin[0] + self.resolution * np.arange(h.shape[0])
        self.ys = self.origin[1] + self.resolution * np.arange(h.shape[1])
        b, p = self.bucket, self.params
        self._cap_table = _capacity_table(b.plate_length, b.back_height, p.repose_angle)
        self._relax_drop = self.resolution * math.tan(p.repose_angle)
        # radius (m) of a repose-angle cone holding a full bucket: where spills land
        cone_r = (3.0 * b.volume / (math.pi * math.tan(p.repose_angle))) ** (1.0 / 3.0)
        self._spill_radius = max(cone_r, 1.5 * self.resolution)
        self._fee = _fee_table(p)  # built here, not in the first step
        self._relax_axis = 0
        self._relax_clock = 0.0
        self._dirty: list[int] | None = None

    def total_volume(self) -> float:
        """Terrain volume ``heights.sum() * cell_area`` plus held volume (m^3): conserved."""
        return float(self.heights.sum()) * self.cell_area + self.held_volume

    def terrain_volume(self) -> float:
        """Terrain volume ``heights.sum() * cell_area`` (m^3, relative to ``z = 0``)."""
        return float(self.heights.sum()) * self.cell_area

    @property
    def held_mass(self) -> float:
        """Mass of the held soil (kg)."""
        return self.held_volume * self.params.density

    def heightmap(self) -> Any:
        """The current terrain as a new heightmap on the same grid (via ``with_heights``)."""
        return self._hm.with_heights(self.heights)  # type: ignore[attr-defined]

    def capacity(self, heading_angle: float) -> float:
        """Holding capacity (m^3) at heading angle ``atan2(h_z, h_r)`` (rad), interpolated."""
        table = self._cap_table
        x = (heading_angle + math.pi) / (2 * math.pi) % 1.0 * (len(table) - 1)
        k = min(int(x), len(table) - 2)
        f = x - k
        return self.bucket.volume * ((1.0 - f) * table[k] + f * table[k + 1])

    def dirty_region(self) -> tuple[int, int, int, int] | None:
        """Index box ``(i0, i1, j0, j1)`` (half-open) of the cells changed since the last
        call, or ``None`` when none changed; the call clears the record."""
        d, self._dirty = self._dirty, None
        return None if d is None else (d[0], d[1], d[2], d[3])

    def _mark(self, i0: int, i1: int, j0: int, j1: int) -> None:
        d = self._dirty
        if d is None:
            self._dirty = [i0, i1, j0, j1]
        else:
            d[0], d[1], d[2], d[3] = min(d[0], i0), max(d[1], i1), min(d[2], j0), max(d[3], j1)

    # ----------------------------------------------------------------- helpers
    def _surface(self, arr: np.ndarray | None, x: float, y: float) -> float:
        """Bilinear height (m) at world ``(x, y)``, clamped to the grid, of the node array
        ``arr`` (``None``: the undisturbed reference surface)."""
        nx, ny = self.heights.shape
        u = min(max((x - self.origin[0]) / self.resolution, 0.0), nx - 1.0)
        v = min(max((y - self.origin[1]) / self.resolution, 0.0), ny - 1.0)
        i, j = min(int(u), nx - 2), min(int(v), ny - 2)
        s, t = u - i, v - j
        if arr is None:
            rows = self._reference_rows
            r0, r1 = rows[i], rows[i + 1]
            if r0 is None:
                r0 = rows[i] = self._reference[i].tolist()
            if r1 is None:
                r1 = rows[i + 1] = self._reference[i + 1].tolist()
            a, b, c, d = r0[j], r0[j + 1], r1[j], r1[j + 1]
        else:
            (a, b), (c, d) = arr[i : i + 2, j : j + 2].tolist()
        return (1 - s) * ((1 - t) * a + t * b) + s * ((1 - t) * c + t * d)

    def _deposit_at(self, volume: float, x: float, y: float) -> None:
        """Put ``volume`` m^3 on the grid cell nearest to world ``(x, y)`` (clamped)."""
        nx, ny = self.heights.shape
        i = min(max(int(round((x - self.origin[0]) / self.resolution)), 0), nx - 1)
        j = min(max(int(round((y - self.origin[1]) / self.resolution)), 0), ny - 1)
        self.heights[i, j] += volume / self.cell_area
        self._hmax = max(self._hmax, float(self.heights[i, j]))
        self._mark(i, i + 1, j, j + 1)

    def _deposit(self, w: np.ndarray, mask: np.ndarray, volume: float) -> bool:
        """Spread ``volume`` m^3 evenly over the cells ``w[mask]``; False if there are none."""
        count = int(np.count_nonzero(mask))
        if count == 0:
            return False
        np.add(w, volume / (count * self.cell_area), out=w, where=mask)
        return True

    def _deposit_cone(self, volume: float, x: float, y: float) -> None:
        """Put ``volume`` m^3 on the cells around world ``(x, y)`` as a cone.

        The cone's radius is that of a repose-angle heap of a full bucket, so spilling a
        whole bucket in pieces builds that heap; cells off the grid get nothing (the rest
        is scaled up), and the nearest cell takes it all when no cell is within reach.
        """
        rad = self._spill_radius
        res = self.resolution
        nx, ny = self.heights.shape
        x0, y0 = self.origin
        i0 = max(math.ceil((x - rad - x0) / res), 0)
        i1 = min(math.floor((x + rad - x0) / res) + 1, nx)
        j0 = max(math.ceil((y - rad - y0) / res), 0)
        j1 = min(math.floor((y + rad - y0) / res) + 1, ny)
        if i0 < i1 and j0 < j1:
            dx = self.xs[i0:i1, None] - x
            dy = self.ys[None, j0:j1] - y
            cone = np.maximum(rad - np.sqrt(dx * dx + dy * dy), 0.0)
            total = float(cone.sum())
            if total > 0.0:
                w = self.heights[i0:i1, j0:j1]
                w += cone * (volume / (total * self.cell_area))
                self._hmax = max(self._hmax, float(w.max()))
                self._mark(i0, i1, j0, j1)
                return
        self._deposit_at(volume, x, y)

    def _relax(self, w: np.ndarray, free: np.ndarray) -> None:
        """One explicit, volume-exact slumping step toward the repose slope.

        Between neighbours that are both ``free`` (not under the bucket), a quarter of the
        height difference beyond ``resolution * tan(repose)`` moves downhill; the step
        alternates between the ``x`` and ``y`` neighbours.
        """
        drop = self._relax_drop
        self._relax_axis ^= 1
        if self._relax_axis:
            w, free = w.T, free.T
        if w.shape[0] < 2:
            return
        d = w[1:] - w[:-1]
        m = np.minimum(np.maximum(d, -drop), drop)
        m -= d
        m *= free[1:] & free[:-1]
        m *= -_RELAX_RATE
        w[:-1] += m
        w[1:] -= m

    def settle(self, iterations: int = 50) -> None:
        """Relax the whole terrain toward the repose slope (``2 * iterations`` half-steps).

        The bucket is ignored: call it with the bucket out of the soil (e.g. between digs).
        """
        free = np.ones(self.heights.shape, dtype=bool)
        for _ in range(2 * int(iterations)):
            self._relax(self.heights, free)
        self._hmax = float(self.heights.max())
        self._mark(0, self.heights.shape[0], 0, self.heights.shape[1])

    # ----------------------------------------------------------------- step
    def step(self, tip: Any, heel: Any, normal: Any, tip_velocity: Any, dt: float) -> SoilStep:
        """Advance the soil by ``dt`` s with the bucket at ``tip`` and ``heel`` (m, world),
        its cutting edge along the digging plane's unit ``normal`` (world 3-vector,
        DigPlane.normal) and the tip moving at ``tip_velocity`` (m/s, world). Returns what
        happened (:class:`SoilStep`).
        """
        tx, ty, tz = _vec3("tip", tip)
        hx, hy, hz_ = _vec3("heel", heel)
        lx, ly, _ = _vec3("normal", normal)  # (lx, ly): across the cutting edge
        vx, vy, vz = _vec3("tip_velocity", tip_velocity)
        if not (_finite(dt) and dt > 0):
            raise ValueError(f"dt={dt!r} is invalid: it must be a finite number > 0 (s)")
        ln = math.hypot(lx, ly)
        if ln < 1e-9:
            raise ValueError(f"normal={normal!r} is invalid: it must have a horizontal part")
        lx, ly = lx / ln, ly / ln
        erx, ery = DigPlane.radial_of((lx, ly))  # e_r: the in-plane horizontal axis
        dr, dz = (tx - hx) * erx + (ty - hy) * ery, tz - hz_
        plate = math.hypot(dr, dz)
        if plate < 1e-9:
            raise ValueError("tip and heel coincide: the heading is undefined")
        hr, hz = dr / plate, dz / plate
        nr, nz = hz, -hr  # n_int in the plane
        vr = vx * erx + vy * ery
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        t_dot_n = (vr * nr + vz * nz) / speed if speed > 0.0 else 0.0
        res = self.resolution
        back = self.bucket.back_height
        self._relax_clock += dt

        # 1. spill what the current tilt cannot hold
        cap = self.capacity(math.atan2(hz, hr))
        spilled = max(self.held_volume - cap, 0.0)
        self.held_volume -= spilled

        # cross-section corners (r from the tip, world z): tip, heel, back top, front top
        cr = (0.0, -dr, -dr + back * nr, back * nr)
        cz = (tz, hz_, hz_ + back * nz, tz + back * nz)
        path = (-vr * dt, tz - vz * dt)  # the cutting edge one step ago
        r_min, r_max = min(*cr, path[0]), max(*cr, path[0])
        # "ahead" (horizontal): the motion, else where the tip points, else the robot
        if speed > 0.0 and abs(vr) > 0.2 * speed:
            sigma = 1.0 if vr > 0 else -1.0
        elif abs(hr) > 0.2:
            sigma = 1.0 if hr > 0 else -1.0
        else:
            sigma = -1.0
        front = r_max if sigma > 0 else -r_min

        # cutting depth: below the undisturbed surface at the tip, or a pile just ahead
        ahead_z = self._surface(self.heights, tx + sigma * res * erx, ty + sigma * res * ery)
        depth = max(self._surface(None, tx, ty), ahead_z) - tz
        heel_depth = -math.inf
        if t_dot_n < -_PUSH_TOL:
            heel_depth = self._surface(None, hx, hy) - hz_
        pushing = t_dot_n < -_PUSH_TOL and max(depth, heel_depth) > 0.0

        cut = collected = displaced = 0.0
        lowest = min(*cz, path[1])
        # early exit in the air: the global bound, then (tip not in the soil) the window's
        # own maximum, which on sloped terrain is far below the global one
        if lowest < self._hmax:
            win = self._window(tx, ty, erx, ery, lx, ly, r_min, r_max, sigma)
            if win is not None and (depth > 0.0 or lowest < self._window_max(win) + 1e-12):
                use_path = speed * dt > 0.25 * res and abs(path[0]) > 1e-12
                cut, collected, displaced = self._interact(
                    win,
                    (tx, ty, lx, ly, erx, ery),
                    cr,
                    cz,
                    path if use_path else None,
                    cap,
                    pushing,
                    sigma,
                    front,
                )
        if spilled > 0.0:  # after the cut, so the spilled soil stays where it fell
            self._deposit_cone(spilled, tx, ty)

        force = self._force(depth, heel_depth, pushing, t_dot_n, speed, (vx, vy, vz), cr, cz, sigma)
        return SoilStep(
            cut_volume=cut,
            collected_volume=collected,
            displaced_volume=displaced,
            spilled_volume=spilled,
            held_volume=self.held_volume,
            force=force,
            held_mass=self.held_volume * self.params.density,
            pushing=pushing,
            depth=max(depth, 0.0),
            capacity=cap,
        )

    def _window(
        self,
        tx: float,
        ty: float,
        erx: float,
        ery: float,
        lx: float,
        ly: float,
        r_min: float,
        r_max: float,
        sigma: float,
    ) -> tuple[int, int, int, int] | None:
        """Index box of the cells the bucket can touch this step, plus the deposit margin."""
        res = self.resolution
        ahead = (_AHEAD_CELLS + 1) * res
        r_lo = r_min - (ahead if sigma < 0 else 2.0 * res)
        r_hi = r_max + (ahead if sigma > 0 else 2.0 * res)
        half = 0.5 * self.bucket.width
        mx, my = half * abs(lx) + 2.0 * res, half * abs(ly) + 2.0 * res
        xa, xb = tx + r_lo * erx, tx + r_hi * erx
        ya, yb = ty + r_lo * ery, ty + r_hi * ery
        nx, ny = self.heights.shape
        x0, y0 = self.origin
        i0 = max(math.floor((min(xa, xb) - mx - x0) / res), 0)
        i1 = min(math.ceil((max(xa, xb) + mx - x0) / res) + 1, nx)
        j0 = max(math.floor((min(ya, yb) - my - y0) / res), 0)
        j1 = min(math.ceil((max(ya, yb) + my - y0) / res) + 1, ny)
        if i0 >= i1 or j0 >= j1:
            return None
        return i0, i1, j0, j1

    def _window_max(self, win: tuple[int, int, int, int]) -> float:
        """Highest node (m) in window ``win``: a bucket entirely above it cuts nothing.

        Exact early exit: the swept section's lower envelope never dips below its lowest
        corner (or the edge's previous position), so with all heights below it every cut
        is zero and :meth:`_interact` would change nothing (the ``1e-12`` m margin covers
        rounding in the envelope).
        """
        i0, i1, j0, j1 = win
        return float(self.heights[i0:i1, j0:j1].max())

    def _interact(
        self,
        win: tuple[int, int, int, int],
        frame: tuple[float, float, float, float, float, float],
        cr: tuple[float, ...],
        cz: tuple[float, ...],
        path: tuple[float, float] | None,
        cap: float,
        pushing: bool,
        sigma: float,
        front: float,
    ) -> tuple[float, float, float]:
        """Cut, collect or displace, deposit and relax on the cells of window ``win``.

        Returns the ``(cut, collected, displaced)`` volumes (m^3).
        """
        i0, i1, j0, j1 = win
        tx, ty, lx, ly, erx, ery = frame
        res = self.resolution
        half = 0.5 * self.bucket.width
        w = self.heights[i0:i1, j0:j1]
        dx = self.xs[i0:i1, None] - tx
        dy = self.ys[None, j0:j1] - ty
        rr = dx * erx + dy * ery  # in-plane offset of the cell centres from the tip (m)
        abs_s = np.abs(dx * lx + dy * ly)  # lateral offset from the tip (m)
        band = abs_s <= half
        zlow = self._envelope(rr, band, cr, cz, path)
        collected = displaced = 0.0
        excess = np.maximum(w - zlow, 0.0)
        cut = float(excess.sum()) * self.cell_area
        if cut > 0.0:
            w -= excess
            if pushing:
                displaced = cut
            else:
                collected = min(cut, max(cap - self.held_volume, 0.0))
                displaced = cut - collected
                self.held_volume += collected
        if displaced > 0.0:
            # the cells in a band two cells deep just ahead of the swept section
            ahead = (np.abs(rr - sigma * (front + res + 1e-9)) <= res) & (abs_s <= half + res)
            if not self._deposit(w, ahead, displaced):
                far = sigma * (front + res)
                self._deposit_at(displaced, tx + far * erx, ty + far * ery)
            if self._relax_clock >= _RELAX_PERIOD * (1.0 - 1e-9):
                self._relax_clock = 0.0
                self._relax(w, np.isinf(zlow))
            self._hmax = max(self._hmax, float(w.max()))
        if cut > 0.0:
            self._mark(i0, i1, j0, j1)
        return cut, collected, displaced

    @staticmethod
    def _envelope(
        rr: np.ndarray,
        band: np.ndarray,
        cr: tuple[float, ...],
        cz: tuple[float, ...],
        path: tuple[float, float] | None,
    ) -> np.ndarray:
        """Lowest ``z`` (m) of the swept cross-section above each cell (``inf`` off it).

        The rectangle (corners ``cr, cz``) is convex, so its lower boundary is the
        maximum of the two edge lines through its lowest corner, over its ``r`` range; the
        edge's path this step (``path -> tip``), when given, lowers it further.
        """
        k = cz.index(min(cz))
        rc, zc = cr[k], cz[k]
        zlow: Any = None
        for nb in (k - 1, (k + 1) % 4):
            span = cr[nb] - rc
            if abs(span) < 1e-12:
                continue  # a vertical edge adds nothing to the lower boundary
            slope = (cz[nb] - zc) / span
            line = rr * slope + (zc - rc * slope)
            zlow = line if zlow is None else np.maximum(zlow, line)
        if zlow is None:  # degenerate (zero-size) section
            zlow = np.full(rr.shape, zc)
        lo, hi = min(cr), max(cr)
        inside = band & (np.abs(rr - 0.5 * (lo + hi)) <= 0.5 * (hi - lo))
        zlow = np.where(inside, zlow, np.inf)
        if path is not None:
            pr, pz = path
            slope = (cz[0] - pz) / (0.0 - pr)
            on_path = band & (np.abs(rr - 0.5 * pr) <= 0.5 * abs(pr))
            zlow = np.minimum(zlow, np.where(on_path, rr * slope + cz[0], np.inf))
        return zlow

    def _force(
        self,
        depth: float,
        heel_depth: float,
        pushing: bool,
        t_dot_n: float,
        speed: float,
        v: tuple[float, float, float],
        cr: tuple[float, ...],
        cz: tuple[float, ...],
        sigma: float,
    ) -> np.ndarray:
        """Resistive force (N, world), opposite to the tip velocity.

        The FEE cutting force at the tip's depth, the effective blade being the chord from
        the cutting edge to the top of the back plate (the held soil and the plates form
        the cutting face); plus, when pushing, the bearing pressure at the plate's mean
        submerged depth on its submerged area, scaled by ``-t . n_int``.
        """
        deepest = max(depth, heel_depth)
        if speed <= 0.0 or deepest <= 0.0:
            return np.zeros(3)
        bk, p = self.bucket, self.params
        rake = math.atan2(cz[2] - cz[0], -sigma * cr[2])
        mag = _fee_lookup(self._fee, depth, bk.width, rake)
        if pushing:
            if depth > 0.0 and heel_depth > 0.0:
                submerged = 1.0
            else:
                submerged = deepest / (abs(depth) + abs(heel_depth))
            q_u = bearing_pressure(p, 0.5 * deepest, min(bk.width, bk.plate_length))
            mag += q_u * bk.width * bk.plate_length * submerged * min(-t_dot_n, 1.0)
        k = -mag / speed
        return np.array([k * v[0], k * v[1], k * v[2]])
