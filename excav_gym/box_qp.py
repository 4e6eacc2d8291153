"""The shield's small QP: the point of a box intersected with a few half-spaces nearest a
given point (exact dual coordinate ascent over the rows, the box in closed form; no solver)."""

from __future__ import annotations

import math

import numpy as np


def _line_root(c: np.ndarray, gi: np.ndarray, bi: float) -> float:
    """The ``lam >= 0`` with ``gi . clip(c - gi lam, -1, 1) = bi`` (the 1-D dual step; the
    left side falls with ``lam``, piecewise linearly); 0 when it already holds at 0,
    ``inf`` when no ``lam`` reaches it."""
    def f(lam: float) -> float:
        return float(gi @ np.clip(c - gi * lam, -1.0, 1.0)) - bi

    f0 = f(0.0)
    if f0 <= 0.0:
        return 0.0
    nz = gi != 0.0
    pts = np.concatenate([(c[nz] - 1.0) / gi[nz], (c[nz] + 1.0) / gi[nz]])
    pts = np.unique(pts[pts > 0.0])
    lo, flo = 0.0, f0
    for hi in pts:
        fhi = f(float(hi))
        if fhi <= 0.0:
            return lo + (hi - lo) * flo / (flo - fhi) if flo != fhi else float(hi)
        lo, flo = float(hi), fhi
    return math.inf


def project_box_halfspaces(a0: np.ndarray, g_rows: np.ndarray, b: np.ndarray,
                           tol: float = 1e-9, sweeps: int = 60) -> tuple[np.ndarray, bool]:
    """The point of ``{a : G a <= b, -1 <= a <= 1}`` nearest ``a0`` (Euclidean).

    Exact dual coordinate ascent: for multipliers ``lam >= 0`` of the rows the box
    minimiser is ``a(lam) = clip(a0 - G^T lam, -1, 1)`` (separable), and each sweep maximises
    the concave dual exactly along each ``lam_i`` (a piecewise-linear root,
    :func:`_line_root`). Returns ``(a, True)``, or ``(clip(a0), False)`` when no action
    satisfies every row inside the box."""
    a0 = np.asarray(a0, dtype=float)
    clipped = np.clip(a0, -1.0, 1.0)
    k = len(b)
    if k == 0 or np.all(g_rows @ clipped <= b + tol):
        return clipped, True
    lam = np.zeros(k)
    for _ in range(sweeps):
        moved = 0.0
        for i in range(k):
            c = a0 - g_rows.T @ lam + g_rows[i] * lam[i]
            li = _line_root(c, g_rows[i], float(b[i]))
            if not math.isfinite(li):
                return clipped, False
            moved = max(moved, abs(li - lam[i]))
            lam[i] = li
        if moved <= tol:
            break
    a = np.clip(a0 - g_rows.T @ lam, -1.0, 1.0)
    if np.all(g_rows @ a <= b + 1e-7):
        return a, True
    return clipped, False


__all__ = ["project_box_halfspaces"]
