"""Every fast terrain query agrees with the reference ``Heightmap`` bilinear surface."""

from __future__ import annotations

import math

import numpy as np
import pytest

from excav_gym.config import BucketGeometry
from excav_gym.envs.surface import HeightQuery, Surface
from excav_gym.soil import SoilModel, SoilParams
from excav_gym.soil.query import NodeQuery
from excav_gym.terrain import Heightmap, smooth_random
from excav_gym.terrain_query import TerrainGradientQuery, TerrainQuery

TOL = 1e-12  # m (and m/m for slopes)


def _maps() -> list[Heightmap]:
    odd = np.random.default_rng(9).uniform(-0.1, 0.1, (13, 7))
    return [smooth_random(4, max_tilt_deg=5.0), Heightmap(odd, (0.237, -0.111), 0.0173)]


def _points(hm: Heightmap, n: int = 400, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Random points over the grid and 10 cells around it, plus nodes, cell borders and
    the grid's corners and edges."""
    rng = np.random.default_rng(seed)
    m = 10 * hm.resolution
    x = rng.uniform(hm.origin[0] - m, hm.x_max + m, n)
    y = rng.uniform(hm.origin[1] - m, hm.y_max + m, n)
    i = rng.integers(0, hm.nx, 40)
    j = rng.integers(0, hm.ny, 40)
    x0, x1, y0, y1 = hm.origin[0], hm.x_max, hm.origin[1], hm.y_max
    xb = np.concatenate([hm.xs[i], hm.xs[i[:20]], [x0, x1, x1, x0]])
    yb = np.concatenate([hm.ys[j], y[:20], [y0, y1, y0, y1]])
    return np.concatenate([x, xb]), np.concatenate([y, yb])


@pytest.mark.parametrize("k", [0, 1])
def test_env_surface_matches_heightmap(k: int) -> None:
    hm = _maps()[k]
    s = Surface(np.array(hm.heights), hm.origin, hm.resolution)
    x, y = _points(hm)
    ref = hm.height(x, y)
    got = np.array([s.height(float(a), float(b)) for a, b in zip(x, y, strict=True)])
    np.testing.assert_allclose(got, ref, rtol=0, atol=TOL)
    np.testing.assert_allclose(s.heights_at(x, y), ref, rtol=0, atol=TOL)
    np.testing.assert_allclose(
        s.grid_height(x.reshape(-1, 2), y.reshape(-1, 2)), ref.reshape(-1, 2), rtol=0, atol=TOL
    )
    np.testing.assert_allclose(HeightQuery(s).height(x, y), ref, rtol=0, atol=TOL)
    # slopes: on random points only (on a cell border the two sides' slopes differ)
    n = 400
    d = (math.cos(0.3), math.sin(0.3))
    gx, gy = hm.gradient(x[:n], y[:n])
    for a, b, sx, sy in zip(x[:n], y[:n], gx, gy, strict=True):
        z, sl = s.height_slope(float(a), float(b), *d)
        assert abs(z - float(hm.height(a, b))) <= TOL
        assert abs(sl - (sx * d[0] + sy * d[1])) <= TOL
    # along a line
    t = np.linspace(-0.3, 0.4, 57)
    x0, y0 = float(x[0]), float(y[0])
    np.testing.assert_allclose(
        s.along(x0, y0, *d, t), hm.height(x0 + t * d[0], y0 + t * d[1]), rtol=0, atol=TOL
    )


@pytest.mark.parametrize("k", [0, 1])
@pytest.mark.parametrize("frozen", [False, True])
def test_soil_node_query_is_heightmap_bit_for_bit(k: int, frozen: bool) -> None:
    hm = _maps()[k]
    q = NodeQuery(np.array(hm.heights), hm.origin, hm.resolution, frozen=frozen)
    x, y = _points(hm, seed=k)
    ref = hm.height(x, y)
    got = np.array([q.height(float(a), float(b)) for a, b in zip(x, y, strict=True)])
    np.testing.assert_allclose(got, ref, rtol=0, atol=TOL)
    np.testing.assert_array_equal(got, ref)


def test_soil_model_queries_follow_the_live_terrain_and_keep_the_reference() -> None:
    hm = smooth_random(6)
    m = SoilModel(hm, BucketGeometry(), SoilParams())
    x, y = _points(hm, n=100, seed=3)
    ref = hm.height(x, y)
    for query in (m._reference, m._live):
        assert isinstance(query, TerrainQuery)
        got = [query.height(float(a), float(b)) for a, b in zip(x, y, strict=True)]
        np.testing.assert_allclose(got, ref, rtol=0, atol=TOL)
    m.heights += 0.01  # in place: the live query follows, the reference stays
    now = hm.with_heights(m.heights).height(x, y)
    got = [m._live.height(float(a), float(b)) for a, b in zip(x, y, strict=True)]
    np.testing.assert_allclose(got, now, rtol=0, atol=TOL)
    got = [m._reference.height(float(a), float(b)) for a, b in zip(x, y, strict=True)]
    np.testing.assert_allclose(got, ref, rtol=0, atol=TOL)
    m.reset()  # a new array: new queries on it
    assert m._live.heights is m.heights
    np.testing.assert_array_equal(m._live.heights, hm.heights)


def test_every_query_implements_the_protocol() -> None:
    hm = smooth_random(1)
    s = Surface(np.array(hm.heights), hm.origin, hm.resolution)
    for q in (hm, s, HeightQuery(s), NodeQuery(np.array(hm.heights), hm.origin, 0.01)):
        assert isinstance(q, TerrainQuery)
    assert isinstance(hm, TerrainGradientQuery)
    assert not isinstance(object(), TerrainQuery)
