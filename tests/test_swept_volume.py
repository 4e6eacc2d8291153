"""Tests of excav_gym.swept_volume against closed-form areas and volumes.

Every expectation is computed by hand: the trapezoid rule over the tip path is exact for
integrands linear along the path, equals the inscribed polygon's area for an ellipse,
and the midpoint slices across the bucket width are exact for heights linear across it.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from excav_gym.config import BucketGeometry
from excav_gym.plane import DigPlane
from excav_gym.swept_volume import fill_factor, fill_volume, slice_offsets, swept_volume
from excav_gym.terrain import Heightmap, flat, slope, smooth_random

W = 0.08  # default cutting-edge width (m)
NORMAL0 = np.array([0.0, 1.0])  # unit normal of the swing-0 plane (world +y)


def re_repr(value: object) -> str:
    return re.escape(repr(value))


def _plane_path(rz: np.ndarray, swing: float = 0.0, offset: float = 0.0) -> np.ndarray:
    return DigPlane(swing=swing, offset=offset).to_world(np.asarray(rz, dtype=float))


def _affine_map(c0: float, cx: float, cy: float) -> Heightmap:
    """Heights ``c0 + cx (x - 0.6) + cy y`` on the default workspace grid (bilinear-exact)."""
    xs = 0.1 + 0.01 * np.arange(101)
    ys = -0.4 + 0.01 * np.arange(81)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return Heightmap(c0 + cx * (gx - 0.6) + cy * gy, (0.1, -0.4), 0.01)


def _half_ellipse(n_seg: int, a: float, b: float, depth0: float = 0.0) -> np.ndarray:
    """Tip path r = 0.6 + a cos s, z = depth0 - b sin s, s = 0..pi in ``n_seg`` equal steps."""
    s = np.linspace(0.0, math.pi, n_seg + 1)
    return np.stack([0.6 + a * np.cos(s), depth0 - b * np.sin(s)], axis=-1)


# ------------------------------------------------------------------- closed forms
def test_rectangle_volume_is_exact() -> None:
    tips = np.array([[0.7, 0.0, 0.0], [0.7, 0.0, -0.05], [0.6, 0.0, -0.05], [0.6, 0.0, 0.0]])
    for n_slices in (1, 3, 5):
        v = swept_volume(tips, NORMAL0, flat(0.0), W, n_slices).volume
        assert v == pytest.approx(0.05 * 0.1 * W, rel=1e-12, abs=0.0)


def test_rectangle_with_dense_horizontal_samples() -> None:
    xs = np.linspace(0.7, 0.6, 37)
    bottom = np.stack([xs, np.zeros_like(xs), np.full_like(xs, -0.05)], axis=-1)
    tips = np.vstack([[0.7, 0.0, 0.0], bottom, [0.6, 0.0, 0.0]])
    v = swept_volume(tips, NORMAL0, flat(0.0), W, 5).volume
    assert v == pytest.approx(0.05 * 0.1 * W, rel=1e-12)


def test_half_ellipse_equals_inscribed_polygon_and_converges_quadratically() -> None:
    a, b = 0.1, 0.05
    exact = math.pi * a * b / 2 * W
    errors = []
    for n in (16, 32, 64, 128):
        tips = _plane_path(_half_ellipse(n, a, b))
        v = swept_volume(tips, NORMAL0, flat(0.0), W, 5).volume
        # Trapezoids between the chords and z = 0 tile the inscribed polygon: n triangles
        # from the centre with apex angle pi / n each.
        polygon = n / 2 * a * b * math.sin(math.pi / n) * W
        assert v == pytest.approx(polygon, rel=1e-12)
        err = exact - v
        # leading term of pi - n sin(pi/n) is pi^3 / (6 n^2)
        assert 0 < err <= a * b / 2 * W * math.pi**3 / (6 * n * n)
        errors.append(err)
    ratios = [errors[i] / errors[i + 1] for i in range(len(errors) - 1)]
    for ratio in ratios:
        assert 3.98 < ratio < 4.01
    assert errors[-1] / exact < 1.1e-4  # ~ pi^2 / (6 * 128^2)


@pytest.mark.parametrize("deg", [10.0, -15.0, 25.0])
def test_horizontal_path_under_a_slope(deg: float) -> None:
    z0, zp = 0.01, -0.08
    x1, x2 = 0.72, 0.48
    xs = np.linspace(x1, x2, 25)
    tips = np.stack([xs, np.zeros_like(xs), np.full_like(xs, zp)], axis=-1)
    # vertical entry and exit from the surface add nothing (zero horizontal length)
    tan = math.tan(math.radians(deg))
    h1, h2 = z0 + tan * (x1 - 0.6), z0 + tan * (x2 - 0.6)
    tips = np.vstack([[x1, 0.0, h1], tips, [x2, 0.0, h2]])
    area = (x1 - x2) * (z0 + tan * ((x1 + x2) / 2 - 0.6) - zp)
    v = swept_volume(tips, NORMAL0, slope(z0, deg), W, 4).volume
    assert v == pytest.approx(area * W, rel=1e-10)


def test_horizontal_path_crossing_a_slope_is_a_triangle() -> None:
    # surface z = tan(20 deg) (x - 0.6); the path at z = -0.03 meets it at x_c.
    tan = math.tan(math.radians(20.0))
    zp = -0.03
    xc = 0.6 + zp / tan
    xs = np.concatenate([np.linspace(0.8, xc, 21), np.linspace(xc, 0.4, 11)[1:]])
    tips = np.stack([xs, np.zeros_like(xs), np.full_like(xs, zp)], axis=-1)
    triangle = 0.5 * (0.8 - xc) * (tan * (0.8 - 0.6) - zp)
    v = swept_volume(tips, NORMAL0, slope(0.0, 20.0), W, 3).volume
    assert v == pytest.approx(triangle * W, rel=1e-9)


@pytest.mark.parametrize("n_slices", [1, 2, 3, 5, 8])
def test_heights_linear_across_the_width_are_exact(n_slices: int) -> None:
    c0, cx, cy = 0.0, 0.2, 0.3
    y0 = 0.1  # the plane's lateral offset
    x1, x2 = 0.75, 0.5
    xs = np.linspace(x1, x2, 26)
    zs = np.linspace(-0.06, -0.08, 26)  # depth linear along the path: trapezoid-exact
    tips = np.stack([xs, np.full_like(xs, y0), zs], axis=-1)
    hm = _affine_map(c0, cx, cy)
    # int int (H - z) dy dx over [x2, x1] x [y0 - W/2, y0 + W/2]
    mean_h = c0 + cx * ((x1 + x2) / 2 - 0.6) + cy * y0
    mean_z = (-0.06 - 0.08) / 2
    expected = W * (x1 - x2) * (mean_h - mean_z)
    v = swept_volume(tips, NORMAL0, hm, W, n_slices).volume
    assert v == pytest.approx(expected, rel=1e-10)


@pytest.mark.parametrize("n_slices", [1, 2, 3, 4, 5, 7, 10])
def test_clipping_across_the_width_uses_the_slice_midpoints(n_slices: int) -> None:
    # H = cy * y; the path runs at z = 0 along y = 0, so half the edge is under soil and
    # the depth on slice j is max(cy * y_j, 0) with y_j the slice centre.
    cy, length = 0.5, 0.2
    xs = np.linspace(0.7, 0.5, 11)
    tips = np.stack([xs, np.zeros_like(xs), np.zeros_like(xs)], axis=-1)
    v = swept_volume(tips, NORMAL0, _affine_map(0.0, 0.0, cy), W, n_slices).volume
    n = n_slices
    if n % 2 == 0:
        expected = length * cy * W**2 / 8
    else:
        expected = length * cy * W**2 * (n * n - 1) / (8 * n * n)
    assert v == pytest.approx(expected, rel=1e-9, abs=1e-18)


def test_slice_offsets_are_strip_midpoints() -> None:
    np.testing.assert_allclose(slice_offsets(0.08, 4), [-0.03, -0.01, 0.01, 0.03], atol=1e-15)
    np.testing.assert_allclose(slice_offsets(0.08, 1), [0.0], atol=0)


def test_path_above_the_surface_sweeps_nothing() -> None:
    rz = _half_ellipse(40, 0.1, 0.05, depth0=0.06)  # lowest point 0.01 m above z = 0
    tips = _plane_path(rz)
    assert swept_volume(tips, NORMAL0, flat(0.0), W, 5).volume == 0.0
    res = swept_volume(tips, NORMAL0, flat(0.0), W, 5, gradient=True)
    assert res.volume == 0.0
    np.testing.assert_array_equal(res.grad, np.zeros_like(tips))


@pytest.mark.parametrize("swing, offset", [(0.5, 0.1), (-0.7, 0.10915), (1.2, -0.05)])
def test_swing_does_not_change_the_volume_on_flat_terrain(swing: float, offset: float) -> None:
    rz = _half_ellipse(50, 0.1, 0.05, depth0=-0.02)
    hm = flat(-0.02, x_range=(-1.2, 1.2), y_range=(-1.2, 1.2), resolution=0.02)
    ref = swept_volume(_plane_path(rz), NORMAL0, hm, W, 5).volume
    plane = DigPlane(swing=swing, offset=offset)
    v = swept_volume(plane.to_world(rz), plane.normal, hm, W, 5).volume
    assert ref > 0
    assert v == pytest.approx(ref, rel=1e-12)


# ------------------------------------------------------------------- gradient
def _fd_gradient(tips: np.ndarray, terrain: Heightmap, eps: float = 1e-7) -> np.ndarray:
    g = np.zeros_like(tips)
    for i in range(tips.shape[0]):
        for k in range(3):
            up, dn = tips.copy(), tips.copy()
            up[i, k] += eps
            dn[i, k] -= eps
            g[i, k] = (
                swept_volume(up, NORMAL0, terrain, W, 5).volume
                - swept_volume(dn, NORMAL0, terrain, W, 5).volume
            ) / (2 * eps)
    return g


def _depths(tips: np.ndarray, terrain: Heightmap) -> np.ndarray:
    offs = slice_offsets(W, 5)
    return terrain.height(tips[:, 0, None], tips[:, 1, None] + offs[None, :]) - tips[:, 2, None]


def test_gradient_matches_finite_differences_fully_below() -> None:
    hm = smooth_random(7)  # surface within [-0.08, -0.02]
    rng = np.random.default_rng(1)
    rz = _half_ellipse(30, 0.1, 0.04, depth0=-0.1)
    tips = _plane_path(rz, offset=0.03) + rng.normal(scale=2e-3, size=(31, 3))
    assert _depths(tips, hm).min() > 0.01
    res = swept_volume(tips, NORMAL0, hm, W, 5, gradient=True)
    assert res.grad.shape == tips.shape
    fd = _fd_gradient(tips, hm)
    scale = np.abs(fd).max()
    assert scale > 0
    np.testing.assert_allclose(res.grad, fd, rtol=1e-6, atol=1e-7 * scale)


def test_gradient_matches_finite_differences_partly_above() -> None:
    # clipped samples (tip above the surface) have zero derivative, away from the kink
    hm = smooth_random(21)
    rz = _half_ellipse(24, 0.12, 0.06, depth0=-0.04)
    # off the grid lines (x = 0.6, y = 0), where the bilinear surface has kinks
    tips = _plane_path(rz, offset=0.0033) + np.array([0.0017, 0.0, 0.0])
    d = _depths(tips, hm)
    assert (d > 0).any() and (d < 0).any()
    assert np.abs(d).min() > 1e-3
    res = swept_volume(tips, NORMAL0, hm, W, 5, gradient=True)
    fd = _fd_gradient(tips, hm)
    scale = np.abs(fd).max()
    np.testing.assert_allclose(res.grad, fd, rtol=1e-6, atol=1e-7 * scale)
    fully_above = (d < 0).all(axis=1)
    np.testing.assert_array_equal(res.grad[fully_above, 2], 0.0)


# ------------------------------------------------------------------- fill factor, errors
def test_fill_factor_is_volume_over_bucket_volume() -> None:
    assert BucketGeometry().volume == 4.0e-4
    tips = np.array([[0.7, 0.0, 0.0], [0.7, 0.0, -0.05], [0.6, 0.0, -0.05], [0.6, 0.0, 0.0]])
    v = swept_volume(tips, NORMAL0, flat(0.0), W, 5).volume
    assert fill_factor(v, 4.0e-4) == pytest.approx(v / 4.0e-4, rel=1e-15)
    assert fill_factor(v, 4.0e-4) == pytest.approx(1.0, rel=1e-12)  # 0.05 * 0.1 * 0.08 = 4e-4
    assert fill_factor(2e-4, BucketGeometry().volume) == pytest.approx(0.5)


@pytest.mark.parametrize("bad", [0.0, -1e-4, float("nan")])
def test_fill_factor_rejects_non_positive_bucket_volume(bad: float) -> None:
    with pytest.raises(ValueError, match="bucket volume"):
        fill_factor(1e-4, bad)
    with pytest.raises(ValueError, match="bucket volume"):
        fill_volume(2.0, bad)


def test_fill_volume_inverts_fill_factor() -> None:
    assert fill_volume(2.5, 4.0e-4) == 2.5 * 4.0e-4
    assert fill_factor(fill_volume(1.7, 4.0e-4), 4.0e-4) == pytest.approx(1.7, rel=1e-15)


@pytest.mark.parametrize("width", [0.0, -0.08, float("nan")])
def test_bad_width_raises(width: float) -> None:
    tips = _plane_path(_half_ellipse(10, 0.1, 0.05))
    with pytest.raises(ValueError, match=r"width=" + re_repr(width)):
        swept_volume(tips, NORMAL0, flat(0.0), width, 5)


@pytest.mark.parametrize("n_slices", [0, -3])
def test_bad_n_slices_raises(n_slices: int) -> None:
    tips = _plane_path(_half_ellipse(10, 0.1, 0.05))
    with pytest.raises(ValueError, match=rf"n_slices={n_slices}"):
        swept_volume(tips, NORMAL0, flat(0.0), W, n_slices)


@pytest.mark.parametrize("shape", [(5, 2), (1, 3), (5,), (2, 3, 1), (0, 3)])
def test_bad_tips_shape_raises(shape: tuple[int, ...]) -> None:
    with pytest.raises(ValueError, match=r"tips has shape " + re_repr(shape)):
        swept_volume(np.zeros(shape), NORMAL0, flat(0.0), W, 5)
