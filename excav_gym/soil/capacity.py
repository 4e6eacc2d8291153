"""The bucket's holding capacity: which part of its cross-section holds soil at a heading.

In the digging plane ``(r, z)`` the bucket's cross-section is the rectangle spanned by the
bottom plate (``plate_length`` along the heading ``h``) and the back plate
(``back_height`` along the interior normal ``n_int = (h_z, -h_r)``). Pure numpy.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np

_CAP_ANGLES = 361  # heading-angle samples (1 deg apart) of the capacity table over [-pi, pi]
_CAP_SAMPLES = 32  # samples per side of the bucket section in the capacity table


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
    per-point thresholds do not depend on the repose angle, so :func:`capacity_table`
    reuses them for every soil.
    """
    thr = _capacity_thresholds(plate_length, back_height, angles, n)
    return (thr <= math.tan(repose_angle)).mean(axis=1)


def capacity_table(plate_length: float, back_height: float, repose_angle: float) -> list[float]:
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
