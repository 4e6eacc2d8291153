"""Swept volume and bucket fill factor, exactly as the paper defines them (pure numpy).

On each of ``l`` vertical slices across the bucket width (parallel to the digging plane,
at the midpoints of ``l`` equal strips of the cutting edge), the swept area is the
trapezoid rule over the tip path of ``h_i = max(H_j(x_i, y_i) - z_i, 0)`` (terrain height
on slice ``j`` minus tip height, zero where the tip is above the surface) against the
horizontal distance between consecutive samples:
``A_j = sum_i (h_i + h_{i+1}) / 2 * |xy_{i+1} - xy_i|``. The volume sums ``A_j * w / l``;
``K_bf = V_swept / V_bucket`` (:func:`fill_factor`, the one owner). World frame, metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np

from excav_gym.terrain_query import TerrainGradientQuery, TerrainQuery


@dataclass(frozen=True)
class SweptVolume:
    """Swept volume ``volume`` (m^3) and, when requested, ``grad`` = dV/d tips ``[m, 3]``."""

    volume: float
    grad: np.ndarray | None = None


def slice_offsets(width: float, n_slices: int) -> np.ndarray:
    """Lateral offsets (m) of the slice centres across a cutting edge of ``width``."""
    if not width > 0:
        raise ValueError(f"bucket width={width!r} is invalid: it must be > 0 m")
    if int(n_slices) < 1:
        raise ValueError(f"n_slices={n_slices!r} is invalid: it must be an integer >= 1")
    n = int(n_slices)
    return (-0.5 + (np.arange(n) + 0.5) / n) * width


def swept_volume(
    tips: np.ndarray,
    normal: np.ndarray,
    terrain: TerrainQuery,
    width: float,
    n_slices: int = 5,
    gradient: bool = False,
) -> SweptVolume:
    """Swept volume of a sampled tip path ``tips [m, 3]`` (world, m).

    ``normal`` is the digging plane's unit horizontal normal ``[2]`` (world x, y): the
    direction across the cutting edge. ``terrain`` answers ``height`` on arrays (and
    ``height_gradient`` when ``gradient=True``: a :class:`TerrainGradientQuery`). With
    ``gradient=True`` the exact derivative with respect to every tip coordinate is returned
    (the clipping at the surface is treated as a kink: the derivative of a clipped sample
    is 0).
    """
    tips = np.asarray(tips, dtype=float)
    if tips.ndim != 2 or tips.shape[1] != 3 or tips.shape[0] < 2:
        raise ValueError(f"tips has shape {tips.shape}: [m >= 2, 3] world points are required")
    offs = slice_offsets(width, n_slices)
    nrm = np.asarray(normal, dtype=float)
    dy = width / len(offs)
    xs = tips[:, 0, None] + offs[None, :] * nrm[0]  # [m, l]
    ys = tips[:, 1, None] + offs[None, :] * nrm[1]
    if gradient:
        z, gx, gy = cast(TerrainGradientQuery, terrain).height_gradient(xs, ys)
    else:
        z = terrain.height(xs, ys)
    depth = z - tips[:, 2, None]
    below = depth > 0.0
    h = np.where(below, depth, 0.0)
    seg = np.diff(tips[:, :2], axis=0)  # [m-1, 2]
    dx = np.hypot(seg[:, 0], seg[:, 1])  # [m-1]
    pair = 0.5 * (h[:-1] + h[1:]) * dy  # [m-1, l]
    volume = float(np.sum(pair.sum(axis=1) * dx))
    if not gradient:
        return SweptVolume(volume)
    grad = np.zeros_like(tips)
    # through the depths: each sample weighs half of its neighbouring segment lengths
    wdx = np.zeros(len(tips))
    wdx[:-1] += 0.5 * dx
    wdx[1:] += 0.5 * dx
    coef = np.where(below, dy * wdx[:, None], 0.0)  # [m, l]
    grad[:, 0] += np.sum(coef * gx, axis=1)
    grad[:, 1] += np.sum(coef * gy, axis=1)
    grad[:, 2] -= np.sum(coef, axis=1)
    # through the segment lengths
    unit = np.divide(seg, dx[:, None], out=np.zeros_like(seg), where=dx[:, None] > 0)
    c = pair.sum(axis=1)[:, None] * unit
    grad[1:, :2] += c
    grad[:-1, :2] -= c
    return SweptVolume(volume, grad)


def fill_factor(volume: float, bucket_volume: float) -> float:
    """``K_bf = V_swept / V_bucket`` (dimensionless) of a swept ``volume`` (m^3): the one
    place the fill factor is computed."""
    if not bucket_volume > 0:
        raise ValueError(f"bucket volume={bucket_volume!r} is invalid: it must be > 0 m^3")
    return float(volume) / float(bucket_volume)


def fill_volume(kbf: float, bucket_volume: float) -> float:
    """The swept volume (m^3) of fill factor ``kbf``: ``K_bf * V_bucket`` (the inverse of
    :func:`fill_factor`)."""
    if not bucket_volume > 0:
        raise ValueError(f"bucket volume={bucket_volume!r} is invalid: it must be > 0 m^3")
    return float(kbf) * float(bucket_volume)
