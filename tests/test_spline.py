"""Tests for the mixed-order (quintic ends, cubic interior) spline in ``planners.spline``."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.polynomial import Polynomial

from planners.spline import (
    FractionSampler,
    MixedSpline,
    coefficient_weights,
    fractions_uniform,
    spline_weights_at_fractions,
    spline_weights_at_times,
)


def _random_case(seed: int, n: int = 6, d: int = 3) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.uniform(-2.0, 2.0, (n + 1, d)), rng.uniform(0.3, 2.0, n)


def _one_sided(spline: MixedSpline, knot: int, order: int) -> tuple[np.ndarray, np.ndarray]:
    """``order``-th derivative at knot ``t_knot`` from the left and right segment polynomials."""
    coef = spline.coefficients
    left = np.array([Polynomial(c).deriv(order)(spline.dt[knot - 1]) if order else
                     Polynomial(c)(spline.dt[knot - 1]) for c in coef[knot - 1].T])
    right = np.array([Polynomial(c).deriv(order)(0.0) if order else Polynomial(c)(0.0)
                      for c in coef[knot].T])
    return left, right


def _check_spline_conditions(q: np.ndarray, dt: np.ndarray) -> None:
    s = MixedSpline(q, dt)
    n = dt.size
    scale = [np.abs(q).max() / dt.min() ** m + 1.0 for m in range(4)]
    for i in range(n):  # interpolation of both ends of every segment
        c = s.coefficients[i]
        np.testing.assert_allclose(c[0], q[i], atol=1e-9 * scale[0])
        np.testing.assert_allclose(np.polyval(c[::-1], dt[i]), q[i + 1], atol=1e-9 * scale[0])
    for knot in range(1, n):  # C0, C1, C2 at interior knots
        for order in range(3):
            left, right = _one_sided(s, knot, order)
            np.testing.assert_allclose(left, right, atol=1e-9 * scale[order])
    for knot in (1, n - 1):  # jerk continuity at the quintic/cubic junctions
        left, right = _one_sided(s, knot, 3)
        np.testing.assert_allclose(left, right, atol=1e-9 * scale[3])
    _, v, a = s(np.array([0.0, s.duration]))
    np.testing.assert_allclose(v, 0.0, atol=1e-9 * scale[1])
    np.testing.assert_allclose(a, 0.0, atol=1e-9 * scale[2])


@pytest.mark.parametrize("n", [3, 4, 6, 8])
def test_interpolation_continuity_and_boundary(n: int) -> None:
    q, dt = _random_case(n, n=n)
    _check_spline_conditions(q, dt)


@settings(max_examples=60, deadline=None)
@given(
    data=st.data(),
    n=st.integers(3, 9),
    d=st.integers(1, 3),
)
def test_c2_continuity_random(data: st.DataObject, n: int, d: int) -> None:
    dt = data.draw(arrays(float, n, elements=st.floats(0.05, 5.0)))
    q = data.draw(arrays(float, (n + 1, d), elements=st.floats(-3.2, 3.2)))
    _check_spline_conditions(q, dt)


def test_segment_orders() -> None:
    q, dt = _random_case(1, n=6)
    c = MixedSpline(q, dt).coefficients
    assert c.shape == (6, 6, 3)
    assert np.all(c[1:-1, 4:] == 0.0)  # interior segments are cubic
    assert np.all(np.abs(c[[0, -1], 5]) > 1e-6)  # end segments are genuinely quintic
    # constant jerk (zero 4th derivative) on cubic segments, varying on quintic ones
    seg = np.repeat(np.arange(6), 5)
    tau = np.tile(np.linspace(0.0, 1.0, 5), 6)
    j = (spline_weights_at_fractions(dt, seg, tau, derivatives=False).jerk @ q).reshape(6, 5, 3)
    np.testing.assert_allclose(j[1:-1], np.broadcast_to(j[1:-1, :1], j[1:-1].shape), atol=1e-9)
    assert np.abs(j[0] - j[0, :1]).max() > 1e-3
    # only two jerk conditions: jerk jumps at knots strictly inside the cubic part
    left, right = _one_sided(MixedSpline(q, dt), 3, 3)
    assert np.abs(left - right).max() > 1e-3


def test_unknown_count() -> None:
    for n in range(3, 9):
        c = coefficient_weights(np.ones(n))
        assert c.shape == (n, 6, n + 1)
        # 6 + 6 + 4 (n - 2) = 4n + 4 coefficient slots, the rest structurally zero
        assert np.count_nonzero(np.abs(c).sum(axis=2)) == 4 * n + 4


def test_ramp_hand_computed() -> None:
    """Q = 0, 1, 2, 3 with dt = 1: by antisymmetry the middle cubic is 1.5 + a u + b u**3
    (u = t - 1.5); the five remaining conditions give a = 15/17, b = 8/17 and the first
    segment 74/17 t**3 - 84/17 t**4 + 27/17 t**5."""
    s = MixedSpline(np.arange(4.0)[:, None], np.ones(3))
    c = s.coefficients[..., 0] * 17
    np.testing.assert_allclose(c[0], [0, 0, 0, 74, -84, 27], atol=1e-10)
    np.testing.assert_allclose(c[1], [17, 21, -12, 8, 0, 0], atol=1e-10)
    q, v, a = s(np.array([1.0, 1.5, 2.0]))
    np.testing.assert_allclose(q[:, 0], [1.0, 1.5, 2.0], atol=1e-12)
    np.testing.assert_allclose(v[:, 0] * 17, [21, 15, 21], atol=1e-10)
    np.testing.assert_allclose(a[:, 0] * 17, [-24, 0, 24], atol=1e-10)
    np.testing.assert_allclose(s.jerk(np.array([1.5]))[:, 0] * 17, [48], atol=1e-10)


def test_constants_and_affine_invariance() -> None:
    _, dt = _random_case(2)
    seg, tau = fractions_uniform(6, 7)
    w = spline_weights_at_fractions(dt, seg, tau)
    # constant Q reproduces a constant: pos rows sum to one, derivatives to zero
    np.testing.assert_allclose(w.pos.sum(axis=1), 1.0, atol=1e-12)
    for m in (w.vel, w.acc, w.jerk):
        np.testing.assert_allclose(m.sum(axis=1), 0.0, atol=1e-9)
    for m in (w.dpos, w.dvel, w.dacc):
        np.testing.assert_allclose(m.sum(axis=2), 0.0, atol=1e-9)
    # waypoints are hit exactly at tau = 0
    np.testing.assert_allclose(w.pos[::7], np.eye(7), atol=1e-12)


def test_time_reversal_symmetry() -> None:
    q, dt = _random_case(3)
    fwd, rev = MixedSpline(q, dt), MixedSpline(q[::-1], dt[::-1])
    t = np.linspace(0.0, fwd.duration, 57)
    pf, vf, af = fwd(t)
    pr, vr, ar = rev(fwd.duration - t)
    np.testing.assert_allclose(pr, pf, atol=1e-10)
    np.testing.assert_allclose(vr, -vf, atol=1e-9)
    np.testing.assert_allclose(ar, af, atol=1e-8)


def test_time_scaling_and_euler_homogeneity() -> None:
    _, dt = _random_case(4)
    seg, tau = fractions_uniform(6, 6)
    w = spline_weights_at_fractions(dt, seg, tau)
    ws = spline_weights_at_fractions(2.5 * dt, seg, tau)
    np.testing.assert_allclose(ws.pos, w.pos, atol=1e-12)
    np.testing.assert_allclose(ws.vel, w.vel / 2.5, atol=1e-10)
    np.testing.assert_allclose(ws.acc, w.acc / 2.5**2, atol=1e-10)
    np.testing.assert_allclose(ws.t, 2.5 * w.t)
    # pos / vel / acc at fixed fractions are homogeneous of degree 0 / -1 / -2 in dt
    np.testing.assert_allclose(np.einsum("i,ikq->kq", dt, w.dpos), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.einsum("i,ikq->kq", dt, w.dvel), -w.vel, atol=1e-9)
    np.testing.assert_allclose(np.einsum("i,ikq->kq", dt, w.dacc), -2 * w.acc, atol=1e-8)
    np.testing.assert_allclose(w.dt_dt @ dt, w.t, atol=1e-12)


def test_time_derivative_weights_match_finite_differences() -> None:
    q, dt = _random_case(5)
    knots = np.concatenate([[0.0], np.cumsum(dt)])
    rng = np.random.default_rng(0)
    seg = np.repeat(np.arange(6), 4)
    t = knots[seg] + rng.uniform(0.1, 0.9, seg.size) * dt[seg]  # away from the knots
    h = 1e-5
    w = spline_weights_at_times(dt, t)
    wp, wm = spline_weights_at_times(dt, t + h), spline_weights_at_times(dt, t - h)
    for name, dname in (("pos", "vel"), ("vel", "acc"), ("acc", "jerk")):
        fd = (getattr(wp, name) - getattr(wm, name)) @ q / (2 * h)
        np.testing.assert_allclose(fd, getattr(w, dname) @ q, rtol=1e-6, atol=1e-6)


def _fd_dt(fn, dt: np.ndarray, h: float = 1e-6) -> dict[str, np.ndarray]:
    out: dict[str, list[np.ndarray]] = {"pos": [], "vel": [], "acc": [], "t": []}
    for i in range(dt.size):
        e = np.zeros_like(dt)
        e[i] = h
        wp, wm = fn(dt + e), fn(dt - e)
        for key in out:
            out[key].append((getattr(wp, key) - getattr(wm, key)) / (2 * h))
    return {k: np.stack(v) for k, v in out.items()}


@pytest.mark.parametrize("n", [3, 6])
def test_dt_derivatives_at_fractions(n: int) -> None:
    _, dt = _random_case(6 + n, n=n)
    seg, tau = fractions_uniform(n, 7)
    w = spline_weights_at_fractions(dt, seg, tau)
    fd = _fd_dt(lambda x: spline_weights_at_fractions(x, seg, tau, derivatives=False), dt)
    for name in ("pos", "vel", "acc"):
        an = getattr(w, "d" + name)
        assert an.shape == (n, seg.size, n + 1)
        np.testing.assert_allclose(an, fd[name], rtol=1e-5, atol=1e-6 * np.abs(an).max())
    np.testing.assert_allclose(w.dt_dt.T, fd["t"], atol=1e-8)


def test_dt_derivatives_at_times() -> None:
    _, dt = _random_case(7)
    knots = np.concatenate([[0.0], np.cumsum(dt)])
    seg = np.repeat(np.arange(6), 3)
    t = knots[seg] + np.tile([0.2, 0.5, 0.8], 6) * dt[seg]
    t = np.append(t, knots[-1] + 1.0)  # clipped to T: follows the end
    w = spline_weights_at_times(dt, t, derivatives=True)
    fd = _fd_dt(lambda x: spline_weights_at_times(x, t), dt)
    for name in ("pos", "vel", "acc"):
        an = getattr(w, "d" + name)
        np.testing.assert_allclose(an, fd[name], rtol=1e-5, atol=1e-6 * np.abs(an).max())
    np.testing.assert_allclose(w.dt_dt.T, fd["t"], atol=1e-8)
    np.testing.assert_array_equal(w.dt_dt[-1], 1.0)


def test_times_and_fractions_agree() -> None:
    q, dt = _random_case(8)
    seg, tau = fractions_uniform(6, 5)
    wf = spline_weights_at_fractions(dt, seg, tau, derivatives=False)
    wt = spline_weights_at_times(dt, wf.t)
    for name in ("pos", "vel", "acc", "jerk"):
        np.testing.assert_allclose(getattr(wt, name), getattr(wf, name), atol=1e-9)
    s = MixedSpline(q, dt)
    p, v, a = s(wf.t)
    np.testing.assert_allclose(p, wf.pos @ q, atol=1e-12)
    np.testing.assert_allclose(v, wf.vel @ q, atol=1e-12)
    np.testing.assert_allclose(a, wf.acc @ q, atol=1e-12)
    # clipping to [0, T]
    p, v, _ = s(np.array([-1.0, s.duration + 1.0]))
    np.testing.assert_allclose(p, q[[0, -1]], atol=1e-12)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    np.testing.assert_allclose(s.knots, np.concatenate([[0.0], np.cumsum(dt)]))


def test_fractions_uniform() -> None:
    seg, tau = fractions_uniform(4, 3)
    assert seg.size == tau.size == 13
    assert seg.dtype.kind == "i"
    assert (seg[0], tau[0], seg[-1], tau[-1]) == (0, 0.0, 3, 1.0)
    t = spline_weights_at_fractions(np.array([1.0, 2.0, 0.5, 1.5]), seg, tau, False).t
    assert np.all(np.diff(t) > 0)  # increasing, no duplicated knots
    np.testing.assert_allclose(t[[0, -1]], [0.0, 5.0])


_DT = np.ones(3)
_Q = np.zeros((4, 2))


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: MixedSpline(np.zeros((3, 1)), np.ones(2)), "n = 2"),
        (lambda: MixedSpline(_Q, np.array([1.0, -0.5, 1.0])), "dt[1] = -0.5"),
        (lambda: MixedSpline(_Q, np.array([1.0, 1.0, 0.0])), "dt[2] = 0.0"),
        (lambda: MixedSpline(_Q, np.array([np.nan, 1.0, 1.0])), "dt[0] = nan"),
        (lambda: MixedSpline(_Q, np.array([1.0, np.inf, 1.0])), "dt[1] = inf"),
        (lambda: MixedSpline(_Q, np.ones((3, 1))), "shape (3, 1)"),
        (lambda: MixedSpline(np.zeros((3, 2)), _DT), "Q has shape (3, 2)"),
        (lambda: MixedSpline(np.zeros(4), _DT), "Q has shape (4,)"),
        (lambda: MixedSpline(np.array([[0, 0], [0, np.nan], [0, 0], [0, 0]]), _DT),
         "Q[1, 1] = nan"),
        (lambda: spline_weights_at_fractions(_DT, np.array([0, 3]), np.zeros(2)), "seg[1] = 3"),
        (lambda: spline_weights_at_fractions(_DT, np.array([-1]), np.zeros(1)), "seg[0] = -1"),
        (lambda: spline_weights_at_fractions(_DT, np.array([0.5]), np.zeros(1)), "dtype float64"),
        (lambda: spline_weights_at_fractions(_DT, np.array([0]), np.array([1.5])),
         "tau[0] = 1.5"),
        (lambda: spline_weights_at_fractions(_DT, np.array([0]), np.array([np.nan])),
         "tau[0] = nan"),
        (lambda: spline_weights_at_fractions(_DT, np.array([0, 1]), np.zeros(3)), "equal length"),
        (lambda: spline_weights_at_times(_DT, np.array([0.0, np.nan])), "t[1] = nan"),
        (lambda: fractions_uniform(2, 4), "n = 2"),
        (lambda: fractions_uniform(5, 0), "per_segment = 0"),
    ],
)
def test_bad_inputs(call, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        call()


def test_fraction_sampler_gives_the_weights_of_spline_weights_at_fractions():
    """The optimizer's sampler (fractions checked once, powers kept) is the same map."""
    rng = np.random.default_rng(3)
    seg, tau = fractions_uniform(6, 4)
    sampler = FractionSampler(6, seg, tau)
    for _ in range(3):
        dt = rng.uniform(0.3, 2.0, 6)
        a, b = sampler.weights(dt), spline_weights_at_fractions(dt, seg, tau)
        for f in ("t", "pos", "vel", "acc", "jerk", "dpos", "dvel", "dacc", "dt_dt"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    with pytest.raises(ValueError, match="n = 6"):
        sampler.weights(np.ones(5))
    with pytest.raises(ValueError, match="seg"):
        FractionSampler(3, seg, tau)
