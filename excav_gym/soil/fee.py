"""Cutting resistance: the Fundamental Earthmoving Equation with McKyes's wedge factors,
tabulated per soil, and the bearing capacity of a pressed plate (SI units, rad)."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from excav_gym.config import BucketGeometry
from excav_gym.soil.params import SoilParams

_ALPHA_DEG = np.arange(5.0, 90.5, 1.0)  # rake-angle grid (deg); rakes are clipped into it
_BETA_DEG = np.arange(1.0, 89.5, 0.5)  # failure-plane angles (deg) minimised over
_DEPTHS = np.geomspace(1e-4, 1.0, 41)  # depth nodes (m) of the tabulated FEE
_DEPTH_LIST: list[float] = _DEPTHS.tolist()
_ALPHA_MIN_DEG = float(_ALPHA_DEG[0])
_INV_LOG_DEPTH_STEP = 1.0 / math.log(_DEPTHS[1] / _DEPTHS[0])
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


class FeeTable:
    """A :func:`fee_table`: the ``[n_alpha, n_depth]`` array ``per`` (N/m^2), its rows as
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
def fee_table(params: SoilParams) -> FeeTable:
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
    return FeeTable(table, int(valid[0]), int(valid[-1]))


def fee_lookup(fee: FeeTable, depth: float, width: float, rake: float) -> float:
    """:func:`fee_force` on a prebuilt :func:`fee_table` (the per-step fast path)."""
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
    minimises ``F`` (:func:`fee_table`); ``F / (w d)`` is tabulated on 41 depth nodes
    (0.1 mm .. 1 m) and interpolated linearly in ``d``, which is exact for cohesionless
    soil (``F ~ d^2``). Zero for ``d <= 0``.
    """
    return fee_lookup(fee_table(params), depth, width, rake)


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


def bucket_force(
    fee: FeeTable,
    params: SoilParams,
    bucket: BucketGeometry,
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
    """Resistive force (N, world) on the bucket, opposite to the tip velocity ``v`` (m/s).

    The FEE cutting force (``fee``: :func:`fee_table` of ``params``) at the tip's
    ``depth`` (m), the effective blade being the chord from the cutting edge to the top of
    the back plate (the held soil and the plates form the cutting face; cross-section
    corners ``cr``/``cz``: in-plane ``r`` from the tip and world ``z`` of tip, heel, back
    top, front top; ``sigma = +-1`` the horizontal direction ahead); plus, when
    ``pushing``, the bearing pressure at the plate's mean submerged depth on its submerged
    area (``heel_depth``: m of the heel below the surface), scaled by ``-t . n_int``.
    """
    deepest = max(depth, heel_depth)
    if speed <= 0.0 or deepest <= 0.0:
        return np.zeros(3)
    bk, p = bucket, params
    rake = math.atan2(cz[2] - cz[0], -sigma * cr[2])
    mag = fee_lookup(fee, depth, bk.width, rake)
    if pushing:
        if depth > 0.0 and heel_depth > 0.0:
            submerged = 1.0
        else:
            submerged = deepest / (abs(depth) + abs(heel_depth))
        q_u = bearing_pressure(p, 0.5 * deepest, min(bk.width, bk.plate_length))
        mag += q_u * bk.width * bk.plate_length * submerged * min(-t_dot_n, 1.0)
    k = -mag / speed
    return np.array([k * v[0], k * v[1], k * v[2]])
