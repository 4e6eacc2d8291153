"""Mixed-order interpolating spline: quintic end segments, cubic interior (pure numpy).

For ``n >= 3`` segments with waypoints ``Q[0..n]`` (shape ``[n+1, d]``, e.g. joint angles in
radians) and time intervals ``dt[0..n-1]`` (seconds), segment ``i`` spans
``[t_i, t_{i+1}]`` with ``t_0 = 0`` and ``t_{i+1} = t_i + dt_i``. Segments ``0`` and ``n-1``
are quintic in ``t - t_i``, segments ``1..n-2`` cubic. The ``4n + 4`` coefficients are fixed by

* interpolation of both end waypoints of every segment (``2n``),
* C1 and C2 continuity at the ``n - 1`` interior knots (``2n - 2``),
* zero velocity and acceleration at ``t_0`` and ``t_n`` (``4``),
* jerk continuity at ``t_1`` and ``t_{n-1}``, the quintic/cubic junctions (``2``).

For fixed ``dt`` the spline is linear in ``Q``: any sample is ``W @ Q`` for a weight matrix ``W``
of shape ``[k, n+1]``. :func:`spline_weights_at_fractions` returns those weights for position,
velocity, acceleration and jerk, plus their exact derivatives with respect to ``dt`` (the
sample time ``t_seg + tau * dt_seg`` moves with ``dt``).

Internally each segment is solved in its normalised variable ``s = (t - t_i) / dt_i`` with
coefficients ``b_ij = a_ij * dt_i**j`` (units of ``Q``); the continuity rows are scaled by
``dt_{i-1}**k`` so that the matrix depends on ``dt`` only through ratios of adjacent intervals.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = [
    "FractionSampler",
    "MixedSpline",
    "SplineWeights",
    "coefficient_weights",
    "fractions_uniform",
    "spline_weights_at_fractions",
    "spline_weights_at_times",
]

_MAX_COEF = 6  # quintic: 6 coefficients per segment in the padded layout
_J = np.arange(_MAX_COEF)
# falling factorials j! / (j - m)! for derivative order m = 0..3 and power j = 0..5
_FALL = np.array([[np.prod(np.arange(j - m + 1, j + 1)) if j >= m else 0 for j in _J]
                  for m in range(4)], dtype=float)


@dataclass(frozen=True)
class SplineWeights:
    """Linear maps from waypoints ``Q`` ``[n+1, d]`` to ``k`` spline samples.

    ``pos @ Q`` is position, ``vel @ Q`` velocity (per second), ``acc @ Q`` acceleration
    (per second**2), ``jerk @ Q`` jerk (per second**3); each map has shape ``[k, n+1]``.
    ``dpos[i]``, ``dvel[i]``, ``dacc[i]`` (shape ``[n, k, n+1]``) are their derivatives
    with respect to ``dt[i]`` (per second), ``None`` when not requested. ``t`` are the sample
    times (s), ``seg`` / ``tau`` the segment index and fraction in ``[0, 1]`` of each sample,
    ``dt_dt[k, i]`` the derivative of ``t[k]`` with respect to ``dt[i]`` under the same
    convention as the weight derivatives.
    """

    t: np.ndarray
    seg: np.ndarray
    tau: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    jerk: np.ndarray
    dpos: np.ndarray | None = None
    dvel: np.ndarray | None = None
    dacc: np.ndarray | None = None
    dt_dt: np.ndarray | None = None


@dataclass(frozen=True)
class _Template:
    """``dt``-independent structure of the linear system for ``n`` segments."""

    n: int
    size: int  # 4n + 4
    offset: np.ndarray  # [n] first unknown of each segment
    n_coef: np.ndarray  # [n] 6 (quintic) or 4 (cubic)
    pad_col: np.ndarray  # [n, 6] unknown index of b_ij, ``size`` (dummy) where absent
    a0: np.ndarray  # [size, size] constant entries
    rhs: np.ndarray  # [size, n+1] waypoint selection (interpolation rows)
    var_row: np.ndarray  # [m] rows of the dt-dependent entries (one per continuity row)
    var_col: np.ndarray  # [m] column: coefficient b_{right, order}
    var_order: np.ndarray  # [m] derivative order 1..3
    var_left: np.ndarray  # [m] segment left of the knot
    var_right: np.ndarray  # [m] segment right of the knot


@lru_cache(maxsize=64)
def _template(n: int) -> _Template:
    n_coef = np.full(n, 4)
    n_coef[0] = n_coef[-1] = 6
    offset = np.concatenate([[0], np.cumsum(n_coef)[:-1]])
    size = int(n_coef.sum())
    if size != 4 * n + 4:  # pragma: no cover - structural invariant
        raise AssertionError(f"unknown count {size} != 4n+4 = {4 * n + 4}")
    pad_col = np.full((n, _MAX_COEF), size)
    for i in range(n):
        pad_col[i, : n_coef[i]] = offset[i] + np.arange(n_coef[i])

    a0 = np.zeros((size, size))
    rhs = np.zeros((size, n + 1))
    var: list[tuple[int, int, int, int, int]] = []
    r = 0
    for i in range(n):  # interpolation: b_i0 = q_i and sum_j b_ij = q_{i+1}
        a0[r, offset[i]] = 1.0
        rhs[r, i] = 1.0
        a0[r + 1, offset[i] : offset[i] + n_coef[i]] = 1.0
        rhs[r + 1, i + 1] = 1.0
        r += 2
    for m in range(1, n):  # continuity at knot t_m, rows scaled by dt_{m-1}**order
        left, right = m - 1, m
        orders = (1, 2, 3) if m in (1, n - 1) else (1, 2)
        for order in orders:
            cols = slice(offset[left], offset[left] + n_coef[left])
            a0[r, cols] = _FALL[order, : n_coef[left]]
            var.append((r, offset[right] + order, order, left, right))
            r += 1
    last = n - 1
    for order in (1, 2):  # zero velocity / acceleration at both ends
        a0[r, offset[0] + order] = 1.0
        cols = slice(offset[last], offset[last] + n_coef[last])
        a0[r + 1, cols] = _FALL[order, : n_coef[last]]
        r += 2
    if r != size:  # pragma: no cover - structural invariant
        raise AssertionError(f"condition count {r} != unknown count {size}")
    v = np.array(var, dtype=int)
    return _Template(n, size, offset, n_coef, pad_col, a0, rhs,
                     v[:, 0], v[:, 1], v[:, 2], v[:, 3], v[:, 4])


# ----------------------------------------------------------------------------- validation


def _check_dt(dt: np.ndarray) -> np.ndarray:
    dt = np.asarray(dt, dtype=float)
    if dt.ndim != 1:
        raise ValueError(f"dt must be a 1-D array of n >= 3 intervals (s), got shape {dt.shape}")
    if dt.size < 3:
        raise ValueError(f"dt has n = {dt.size} intervals; the mixed spline needs n >= 3")
    bad = ~(np.isfinite(dt) & (dt > 0.0))
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"dt[{i}] = {float(dt[i])} is invalid; intervals must be finite and > 0 (s)")
    return dt


def _check_q(q: np.ndarray, n: int) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[0] != n + 1:
        raise ValueError(f"Q has shape {q.shape}; expected (n+1, d) = ({n + 1}, d) for n = {n}")
    bad = ~np.isfinite(q)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise ValueError(f"Q[{i}, {j}] = {float(q[i, j])} is invalid; waypoints must be finite")
    return q


def _check_fractions(seg: np.ndarray, tau: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    seg_a = np.asarray(seg)
    tau = np.asarray(tau, dtype=float)
    if seg_a.ndim != 1 or tau.shape != seg_a.shape:
        raise ValueError(f"seg and tau must be 1-D of equal length, got {seg_a.shape} and {tau.shape}")
    if seg_a.size and not np.issubdtype(seg_a.dtype, np.integer):
        raise ValueError(f"seg must hold integers, got dtype {seg_a.dtype}")
    seg_a = seg_a.astype(np.intp, copy=False)
    bad = (seg_a < 0) | (seg_a >= n)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"seg[{i}] = {seg_a[i]} is out of range; allowed 0..{n - 1}")
    bad = ~((tau >= 0.0) & (tau <= 1.0))  # also catches nan
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"tau[{i}] = {float(tau[i])} is invalid; fractions must lie in [0, 1]")
    return seg_a, tau


# ----------------------------------------------------------------------------- core


def _solve(dt: np.ndarray, derivatives: bool) -> tuple[_Template, np.ndarray, np.ndarray | None]:
    """Normalised coefficient maps ``X`` ``[size, n+1]`` and ``dX/d dt`` ``[n, size, n+1]``."""
    tpl = _template(dt.size)
    ratio = dt[tpl.var_left] / dt[tpl.var_right]
    value = -_FALL[tpl.var_order, tpl.var_order] * ratio ** tpl.var_order
    a = tpl.a0.copy()
    a[tpl.var_row, tpl.var_col] = value
    a_inv = np.linalg.inv(a)
    x = a_inv @ tpl.rhs
    if not derivatives:
        return tpl, x, None
    # dA/d dt_i is nonzero only at the dt-dependent entries: d value / d dt_left = k v / dt_left,
    # d value / d dt_right = -k v / dt_right. Then dX_i = -A^{-1} (dA_i X).
    m = tpl.var_row.size
    d = np.zeros((tpl.n, m))
    kv = tpl.var_order * value
    d[tpl.var_left, np.arange(m)] = kv / dt[tpl.var_left]
    d[tpl.var_right, np.arange(m)] = -kv / dt[tpl.var_right]
    x_var = x[tpl.var_col]  # [m, n+1]
    dx = -np.matmul(a_inv[:, tpl.var_row], d[:, :, None] * x_var[None])
    return tpl, x, dx


def _powers(seg: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """``dt``-free part of the evaluation rows: ``[4, k, 6]`` = ``tau**(j - m)`` times the
    falling factorial, for derivative order ``m`` and power ``j``."""
    powers = tau[:, None, None] ** np.maximum(_J[None, :, None] - np.arange(4)[None, None, :], 0)
    return powers.transpose(2, 0, 1) * _FALL[:, None, :]


def _basis(tpl: _Template, seg: np.ndarray, tau: np.ndarray, dt_seg: np.ndarray,
           powers: np.ndarray | None = None) -> np.ndarray:
    """Evaluation rows ``[4, k, size]`` for position, velocity, acceleration and jerk
    (``powers``: :func:`_powers` of ``seg, tau`` if already known)."""
    k = seg.size
    vals = _powers(seg, tau) if powers is None else powers.copy()
    vals /= dt_seg[None, :, None] ** np.arange(4)[:, None, None]
    e = np.zeros((4, k, tpl.size + 1))
    e[:, np.arange(k)[:, None], tpl.pad_col[seg]] = vals
    return e[:, :, : tpl.size]


def _weights(dt: np.ndarray, seg: np.ndarray, tau: np.ndarray,
             derivatives: bool, powers: np.ndarray | None = None) -> SplineWeights:
    tpl, x, dx = _solve(dt, derivatives)
    n, k = dt.size, seg.size
    knots = np.concatenate([[0.0], np.cumsum(dt)])
    dt_seg = dt[seg]
    t = knots[seg] + tau * dt_seg
    e = _basis(tpl, seg, tau, dt_seg, powers).reshape(4 * k, tpl.size)
    pos, vel, acc, jerk = (e @ x).reshape(4, k, n + 1)
    if dx is None:
        return SplineWeights(t, seg, tau, pos, vel, acc, jerk)
    dall = np.matmul(e[: 3 * k], dx).reshape(n, 3, k, n + 1)
    dpos, dvel, dacc = dall[:, 0], dall[:, 1], dall[:, 2]
    # the basis of velocity / acceleration carries 1/dt_seg and 1/dt_seg**2
    onehot = (np.arange(n)[:, None] == seg[None, :]) / dt_seg[None, :]  # [n, k]
    dvel -= onehot[:, :, None] * vel[None]
    dacc -= 2.0 * onehot[:, :, None] * acc[None]
    cols = np.arange(n)[None, :]
    dt_dt = (cols < seg[:, None]) + tau[:, None] * (cols == seg[:, None])
    return SplineWeights(t, seg, tau, pos, vel, acc, jerk, dpos, dvel, dacc, dt_dt.astype(float))


# ----------------------------------------------------------------------------- public API


def fractions_uniform(n: int, per_segment: int) -> tuple[np.ndarray, np.ndarray]:
    """Sample ``per_segment`` fractions ``tau = 0, 1/p, ...`` in each of ``n`` segments plus the end.

    Returns ``(seg, tau)`` of length ``n * per_segment + 1``, increasing in time, covering
    ``t = 0`` and ``t = T`` with no knot duplicated.
    """
    if int(n) != n or n < 3:
        raise ValueError(f"n = {n} is invalid; the mixed spline needs an integer n >= 3")
    if int(per_segment) != per_segment or per_segment < 1:
        raise ValueError(f"per_segment = {per_segment} is invalid; allowed integers >= 1")
    n, p = int(n), int(per_segment)
    seg = np.append(np.repeat(np.arange(n), p), n - 1)
    tau = np.append(np.tile(np.arange(p) / p, n), 1.0)
    return seg, tau


def spline_weights_at_fractions(dt: np.ndarray, seg: np.ndarray, tau: np.ndarray,
                                derivatives: bool = True) -> SplineWeights:
    """Weights at ``t = t_seg + tau * dt_seg`` (``seg`` ints in ``0..n-1``, ``tau`` in ``[0, 1]``).

    The ``d*`` derivatives hold ``tau`` fixed, so they include the motion of the sample time
    with ``dt`` (``dt_dt``); they are smooth in ``dt``.
    """
    dt = _check_dt(dt)
    seg, tau = _check_fractions(seg, tau, dt.size)
    return _weights(dt, seg, tau, derivatives)


class FractionSampler:
    """:func:`spline_weights_at_fractions` at fixed ``seg``/``tau`` for ``n`` segments, for
    many ``dt``: the fractions are checked once and their powers kept (the optimizer's
    samples)."""

    def __init__(self, n: int, seg: np.ndarray, tau: np.ndarray) -> None:
        self.n = int(n)
        self.seg, self.tau = _check_fractions(seg, tau, self.n)
        self._powers = _powers(self.seg, self.tau)

    def weights(self, dt: np.ndarray, derivatives: bool = True) -> SplineWeights:
        """The weights (and ``d/d dt``) for intervals ``dt [n]`` (s)."""
        dt = _check_dt(dt)
        if dt.size != self.n:
            raise ValueError(f"dt has {dt.size} intervals; this sampler is for n = {self.n}")
        return _weights(dt, self.seg, self.tau, derivatives, self._powers)


def _fractions(dt: np.ndarray, knots: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    seg = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, dt.size - 1)
    return seg, np.clip((t - knots[seg]) / dt[seg], 0.0, 1.0)


def fractions_at_times(dt: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segments ``seg`` and fractions ``tau`` of times ``t`` (s, clipped to ``[0, T]``) for
    intervals ``dt [n]`` (s); a time on knot ``t_i`` is on segment ``i`` (``T`` on ``n-1``)."""
    dt = _check_dt(dt)
    knots = np.concatenate([[0.0], np.cumsum(dt)])
    return _fractions(dt, knots, np.clip(np.asarray(t, dtype=float), 0.0, knots[-1]))


def spline_weights_at_times(dt: np.ndarray, t: np.ndarray,
                            derivatives: bool = False) -> SplineWeights:
    """Weights at absolute times ``t`` (s), clipped to ``[0, T]``.

    A time on a knot ``t_i`` is evaluated on segment ``i`` (``T`` on segment ``n-1``). With
    ``derivatives`` the ``d*`` hold the requested time fixed (piecewise smooth; ``dt_dt`` is
    zero), except for times clipped to ``T``, which follow the end (``dt_dt`` is one).
    """
    dt = _check_dt(dt)
    t_req = np.asarray(t, dtype=float)
    if t_req.ndim != 1:
        raise ValueError(f"t must be a 1-D array of times (s), got shape {t_req.shape}")
    bad = ~np.isfinite(t_req)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"t[{i}] = {float(t_req[i])} is invalid; sample times must be finite (s)")
    knots = np.concatenate([[0.0], np.cumsum(dt)])
    tc = np.clip(t_req, 0.0, knots[-1])
    seg, tau = _fractions(dt, knots, tc)
    w = _weights(dt, seg, tau, derivatives)
    if not derivatives:
        return w
    # d/d dt_i at fixed t = d/d dt_i at fixed tau - (time derivative) * dt_k/d dt_i
    free = (t_req <= knots[-1]).astype(float)
    sh = w.dt_dt.T[:, :, None] * free[None, :, None]  # [n, k, 1]
    return SplineWeights(tc, seg, tau, w.pos, w.vel, w.acc, w.jerk,
                         w.dpos - sh * w.vel[None], w.dvel - sh * w.acc[None],
                         w.dacc - sh * w.jerk[None], w.dt_dt * (1.0 - free)[:, None])


def coefficient_weights(dt: np.ndarray) -> np.ndarray:
    """Maps ``[n, 6, n+1]`` from ``Q`` to coefficients ``a_ij`` of ``(t - t_i)**j``.

    ``a[i, j] = C[i, j] @ Q``; cubic segments have ``C[i, 4:] == 0``. Units: ``Q`` per s**j.
    """
    dt = _check_dt(dt)
    tpl, x, _ = _solve(dt, derivatives=False)
    x_pad = np.vstack([x, np.zeros((1, dt.size + 1))])[tpl.pad_col]  # [n, 6, n+1]
    return x_pad / dt[:, None, None] ** _J[None, :, None]


class MixedSpline:
    """The spline through waypoints ``Q`` ``[n+1, d]`` with intervals ``dt`` ``[n]`` (s)."""

    def __init__(self, q: np.ndarray, dt: np.ndarray) -> None:
        dt = _check_dt(dt).copy()
        q = _check_q(q, dt.size).copy()
        dt.flags.writeable = False
        q.flags.writeable = False
        self.q = q
        self.dt = dt
        coef = np.einsum("ijp,pd->ijd", coefficient_weights(dt), q)
        coef.flags.writeable = False
        self._coef = coef

    @property
    def n(self) -> int:
        """Number of segments."""
        return self.dt.size

    @property
    def duration(self) -> float:
        """Total time ``T`` (s)."""
        return float(self.dt.sum())

    @property
    def knots(self) -> np.ndarray:
        """Knot times ``t_0..t_n`` (s), shape ``[n+1]``."""
        return np.concatenate([[0.0], np.cumsum(self.dt)])

    @property
    def coefficients(self) -> np.ndarray:
        """Coefficients ``[n, 6, d]`` of ``(t - t_i)**j``; zero for ``j >= 4`` on cubic segments."""
        return self._coef

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration ``[k, d]`` at times ``t`` ``[k]`` (s, clipped)."""
        w = spline_weights_at_times(self.dt, np.atleast_1d(t))
        return w.pos @ self.q, w.vel @ self.q, w.acc @ self.q

    def jerk(self, t: np.ndarray) -> np.ndarray:
        """Third derivative ``[k, d]`` at times ``t`` ``[k]`` (s, clipped)."""
        w = spline_weights_at_times(self.dt, np.atleast_1d(t))
        return w.jerk @ self.q
