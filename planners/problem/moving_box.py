"""SLSQP inside a moving box trust region, with one quasi-Newton matrix per segment.

SciPy's SLSQP kernel (Kraft's SQP: BFGS Hessian, QP by LSQ, L1-merit line search) is
driven iteration by iteration through its reverse-communication interface
(``scipy.optimize._slsqplib.slsqp``, SciPy >= 1.16, the same C code ``minimize(...,
method="SLSQP")`` loops over). Between two iterations the box moves with the iterate and
its radius adapts, while the BFGS matrix and the merit weights carry on; a restart-box
trust region (a fresh SLSQP call per box) throws both away at every box.

A *segment* is one kernel run; it ends when the kernel stops (converged, iteration limit,
inconsistent linearisation) or stalls: its line search needs :attr:`MovingBox.stall_line`
or more trial points, a sign that the linearisation no longer describes the problem (the
rules' direction rows, rule 5's surface mask). SLSQP's merit function lets iterates leave
the feasible set; an infeasible segment end is followed by a *restoration* segment (the
same kernel on the constraints alone, from that point). The solve returns the best
feasible iterate of all segments; the solve stops when a segment converges from a feasible
point, or once two segments in a row improve the best feasible objective by less than
:attr:`MovingBox.stall_rtol` (relative; the second one starts with a smaller box,
:attr:`MovingBox.retreat`). A segment that ends infeasible and cannot be restored goes
back to the best feasible iterate.

Box (the decision vector's first ``n_add`` entries additive, the rest positive and
multiplicative): ``x_i +- r`` for the waypoints (rad), ``x_i x/÷ (1 + r)`` for the
intervals (s).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

try:  # the kernel's reverse-communication interface (SciPy >= 1.16)
    from scipy.optimize._slsqplib import slsqp as _slsqp_kernel
except ImportError as err:  # pragma: no cover - guarded by the scipy requirement
    raise ImportError(
        "planners.problem.moving_box needs SciPy >= 1.16 (scipy.optimize._slsqplib.slsqp); "
        "install a newer scipy"
    ) from err

Objective = Callable[[np.ndarray], tuple[float, np.ndarray]]
"""``x -> (f, df/dx)``."""
Rows = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
"""``x -> (c [m], dc/dx [m, n])``: equality rows first (``c = 0``), then ``c >= 0``."""

@dataclass(frozen=True)
class MovingBox:
    """Knobs of :func:`moving_box` (radii in rad on waypoints; intervals by ``1 + r``)."""

    radius: float = 0.3
    """Initial box radius."""
    radius_max: float = 0.3
    radius_min: float = 2e-3
    grow: float = 1.5
    """Factor on the radius after a full step that reached the box's edge."""
    shrink: float = 0.7
    """Factor on ``min(radius, 1.5 |step|)`` after a step the line search shortened."""
    stall_line: int = 4
    """A segment ends once the line search needs this many trial points in one iteration."""
    stall_rtol: float = 1e-3
    """The solve stops once a segment improves the best feasible objective by less."""
    max_segments: int = 8
    restore_iter: int = 30
    """Iterations of one restoration segment."""
    retreat: float = 0.3
    """Factor on the next segment's first radius after a segment that did not improve the
    best feasible objective by :attr:`stall_rtol` (two such segments in a row end the solve)."""
    feasible: float = 1e-6
    """Largest constraint violation of a feasible iterate."""
    acc: float = 1e-7
    """The kernel's accuracy (SciPy's ``ftol``)."""


@dataclass
class Segment:
    """The end of one kernel run."""

    x: np.ndarray
    iterations: int
    mode: int
    stalled: bool
    violation: float


class _Best:
    """The best feasible iterate seen so far (objective value ``f``)."""

    def __init__(self) -> None:
        self.x: np.ndarray | None = None
        self.f = np.inf

    def offer(self, x: np.ndarray, f: float) -> None:
        if f < self.f:
            self.x, self.f = np.array(x, dtype=float), float(f)


def _violation(c: np.ndarray, meq: int) -> float:
    v = max(0.0, -float(np.min(c[meq:]))) if c.size > meq else 0.0
    return max(v, float(np.max(np.abs(c[:meq])))) if meq else v


def _box(x: np.ndarray, r: float, lo: np.ndarray, hi: np.ndarray, n_add: int):
    xl, xu = lo.copy(), hi.copy()
    xl[:n_add] = np.maximum(lo[:n_add], x[:n_add] - r)
    xu[:n_add] = np.minimum(hi[:n_add], x[:n_add] + r)
    free = lo[n_add:] < hi[n_add:]
    xl[n_add:] = np.where(free, np.maximum(lo[n_add:], x[n_add:] / (1 + r)), lo[n_add:])
    xu[n_add:] = np.where(free, np.minimum(hi[n_add:], x[n_add:] * (1 + r)), hi[n_add:])
    return xl, xu


def _step_size(x: np.ndarray, x_prev: np.ndarray, n_add: int) -> float:
    s = float(np.max(np.abs(x[:n_add] - x_prev[:n_add]))) if n_add else 0.0
    if x.size > n_add:
        s = max(s, float(np.max(np.abs(np.log(x[n_add:] / x_prev[n_add:])))))
    return s


def kernel_segment(fun: Objective, rows: Rows, meq: int, x0: np.ndarray, bounds: np.ndarray,
                   n_add: int, max_iter: int, opts: MovingBox = MovingBox(),
                   best: _Best | None = None, restoration: bool = False,
                   radius: float | None = None) -> Segment:
    """One kernel run from ``x0`` inside the moving box (``bounds [n, 2]``: the fixed
    variable bounds the box stays within; ``radius``: its initial radius, default
    ``opts.radius``). ``restoration``: minimise nothing, stop at the first feasible
    iterate. ``best`` collects the feasible iterates (objective ``fun``)."""
    lo, hi = bounds[:, 0].astype(float), bounds[:, 1].astype(float)
    x = np.clip(np.array(x0, dtype=float), lo, hi)
    n = x.size
    f_of = (lambda z: (0.0, np.zeros(n))) if restoration else fun
    c, jac = rows(x)
    c = np.array(c, dtype=float)
    m = c.size
    a = np.asfortranarray(jac, dtype=float)
    f, g = f_of(x)
    state = {"acc": opts.acc, "alpha": 0.0, "f0": 0.0, "gs": 0.0, "h1": 0.0, "h2": 0.0,
             "h3": 0.0, "h4": 0.0, "t": 0.0, "t0": 0.0, "tol": 10 * opts.acc, "exact": 0,
             "inconsistent": 0, "reset": 0, "iter": 0, "itermax": int(max_iter), "line": 0,
             "m": m, "meq": meq, "mode": 0, "n": n}
    size = (n * (n + 1) // 2 + 3 * m * n - (m + 5 * n + 7) * meq + 9 * m + 8 * n * n + 35 * n
            + meq * meq + 28)  # SciPy's own workspace formula
    buffer = np.zeros(max(size, 1))
    indices = np.zeros(max(m + 2 * n + 2, 1), dtype=np.int32)
    mult = np.zeros(max(1, m + 2 * n + 2))
    radius = opts.radius if radius is None else radius
    xl, xu = _box(x, radius, lo, hi, n_add)
    x_prev, stalled = x.copy(), False
    g = np.array(g, dtype=float)
    while True:
        _slsqp_kernel(state, f, g, a, c, x, mult, xl, xu, buffer, indices)
        mode = state["mode"]
        if mode == 1:  # a line-search trial point: values only
            f = f_of(x)[0]
            c[:] = rows(x)[0]
            continue
        if mode != -1:
            break
        # the step is taken: gradients, then move and resize the box for the next QP
        g = np.array(f_of(x)[1], dtype=float)
        a[:] = rows(x)[1]
        v = _violation(c, meq)
        if v <= opts.feasible:
            if restoration:
                mode = 0
                break
            if best is not None:
                best.offer(x, f)
        if not restoration and state["line"] >= opts.stall_line:
            stalled = True
            break
        step = _step_size(x, x_prev, n_add)
        if state["line"] > 1:
            radius = max(opts.radius_min, opts.shrink * min(radius, 1.5 * step))
        elif step > 0.8 * radius:
            radius = min(opts.radius_max, opts.grow * radius)
        x_prev = x.copy()
        xl, xu = _box(x, radius, lo, hi, n_add)
    v = _violation(c, meq)
    if best is not None and not restoration and v <= opts.feasible:
        best.offer(x, fun(x)[0])
    return Segment(x, int(state["iter"]), int(mode), stalled, v)


def _improved(before: float, after: float, opts: MovingBox) -> bool:
    return before - after > opts.stall_rtol * max(1e-3, abs(after))


def moving_box(fun: Objective, rows: Rows, meq: int, x0: np.ndarray, bounds: np.ndarray,
               n_add: int, max_iter: int, opts: MovingBox = MovingBox(),
               ) -> tuple[np.ndarray, int, bool, str]:
    """Minimise ``fun`` subject to ``rows`` within ``bounds`` from ``x0`` (see the module
    docstring); returns ``(x, iterations, feasible, message)``: the best feasible iterate,
    or the last one when none was feasible."""
    best = _Best()
    x = np.array(x0, dtype=float)
    c0 = rows(x)[0]
    if _violation(np.asarray(c0), meq) <= opts.feasible:
        best.offer(x, fun(x)[0])
    iterations, last, msg = 0, best.f, "segments exhausted"
    radius, strikes, segments = opts.radius, 0, 0
    while segments < opts.max_segments:
        if iterations >= max_iter:
            msg = "iteration limit"
            break
        seg = kernel_segment(fun, rows, meq, x, bounds, n_add, max_iter - iterations, opts, best,
                             radius=radius)
        iterations += max(seg.iterations, 1)
        segments += 1
        x = seg.x
        if seg.violation > opts.feasible:
            rest = kernel_segment(fun, rows, meq, x, bounds, n_add,
                                  max(1, min(opts.restore_iter, max_iter - iterations)), opts,
                                  restoration=True)
            iterations += max(rest.iterations, 1)
            if rest.violation <= opts.feasible:
                x = rest.x
                best.offer(x, fun(x)[0])
            else:  # lost: go back to the best feasible iterate
                x = best.x if best.x is not None else rest.x
        elif seg.mode == 0 and not seg.stalled:
            msg = "converged"
            break
        if _improved(last, best.f, opts):
            strikes, radius = 0, opts.radius
        else:
            # no progress: once more with a smaller first box, then stop
            strikes += 1
            radius *= opts.retreat
            if strikes >= 2 or radius < opts.radius_min:
                msg = ("converged: two segments in a row improved the objective by less than "
                       "stall_rtol")
                break
        last = best.f
    if best.x is None:
        return x, iterations, False, f"no feasible iterate ({msg})"
    return best.x, iterations, True, msg
