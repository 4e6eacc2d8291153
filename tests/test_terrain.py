"""Tests of excav_gym.terrain: bilinear queries, generators, specs and files."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from excav_gym import terrain
from excav_gym.plane import DigPlane
from excav_gym.terrain import (
    GENERATORS,
    SPEC_FORMS,
    Heightmap,
    flat,
    load_npz,
    parse_spec,
    save_npz,
    slope,
    smooth_random,
)

# A hand-made, non-planar 3x3 grid: nodes at x = 1.0, 1.5, 2.0 and y = 2.0, 2.5, 3.0.
H3 = np.array([[0.0, 1.0, 2.0], [3.0, 4.0, 5.0], [6.0, 7.0, 9.0]])
RES = 0.5


@pytest.fixture
def hm3() -> Heightmap:
    return Heightmap(H3, (1.0, 2.0), RES)


# ------------------------------------------------------------------- the dataclass
def test_grid_properties(hm3: Heightmap) -> None:
    assert (hm3.nx, hm3.ny) == (3, 3)
    assert hm3.x_max == 2.0 and hm3.y_max == 3.0
    assert hm3.cell_area == 0.25
    np.testing.assert_allclose(hm3.xs, [1.0, 1.5, 2.0])
    np.testing.assert_allclose(hm3.ys, [2.0, 2.5, 3.0])
    assert hm3.heights.dtype == np.float64
    assert isinstance(hm3.origin, tuple) and isinstance(hm3.resolution, float)


def test_heights_are_a_read_only_copy() -> None:
    src = H3.copy()
    hm = Heightmap(src, (1.0, 2.0), RES)
    src[0, 0] = 100.0
    assert hm.heights[0, 0] == 0.0
    with pytest.raises(ValueError):
        hm.heights[0, 0] = 1.0


def test_integer_heights_become_float64() -> None:
    hm = Heightmap(np.arange(6).reshape(2, 3), (0, 0), 1)
    assert hm.heights.dtype == np.float64 and hm.resolution == 1.0


def test_equality_and_repr(hm3: Heightmap) -> None:
    assert hm3 == Heightmap(H3.copy(), (1.0, 2.0), 0.5)
    assert hm3 != Heightmap(H3 + 1e-12, (1.0, 2.0), 0.5)
    assert hm3 != Heightmap(H3, (1.0, 2.1), 0.5)
    assert "nx=3" in repr(hm3) and len(repr(flat(0.0))) < 200


# ------------------------------------------------------------------- bilinear height
@pytest.mark.parametrize(
    ("x", "y", "z"),
    [
        (1.0, 2.0, 0.0),  # corner nodes
        (2.0, 3.0, 9.0),
        (1.0, 3.0, 2.0),
        (2.0, 2.0, 6.0),
        (1.5, 2.5, 4.0),  # interior node
        (1.25, 2.25, 2.0),  # cell centre: (0 + 1 + 3 + 4) / 4
        (1.75, 2.75, 6.25),  # cell centre: (4 + 5 + 7 + 9) / 4
        (1.25, 2.0, 1.5),  # edge midpoint: (0 + 3) / 2
        (2.0, 2.75, 8.0),  # edge midpoint: (7 + 9) / 2
        (1.1, 2.4, 1.4),  # in the first cell z = 3 u + v: 0.6 + 0.8
    ],
)
def test_bilinear_height(hm3: Heightmap, x: float, y: float, z: float) -> None:
    assert hm3.height(x, y) == pytest.approx(z, abs=1e-12)


@pytest.mark.parametrize(
    ("x", "y", "z"),
    [
        (0.0, 2.0, 0.0),  # before x0: clamp to the first row
        (-5.0, -5.0, 0.0),  # outside both: the corner
        (5.0, 5.0, 9.0),
        (0.0, 2.25, 0.5),  # clamped x, interpolated y: (0 + 1) / 2
        (1.75, 10.0, 7.0),  # clamped y: (5 + 9) / 2
        (3.0, 2.5, 7.0),  # past x_max on a node column
    ],
)
def test_height_is_clamped_outside(hm3: Heightmap, x: float, y: float, z: float) -> None:
    assert hm3.height(x, y) == pytest.approx(z, abs=1e-12)


def test_height_broadcasts(hm3: Heightmap) -> None:
    x = np.array([1.0, 1.5, 2.0])[:, None]
    y = np.array([2.0, 2.5, 3.0, 10.0])[None, :]
    z = hm3.height(x, y)
    assert z.shape == (3, 4)
    np.testing.assert_allclose(z[:, :3], H3)
    np.testing.assert_allclose(z[:, 3], H3[:, 2])
    assert hm3.height(1.5, 2.5).shape == ()


# ------------------------------------------------------------------- gradients, normals
def test_gradient_inside_a_cell(hm3: Heightmap) -> None:
    # cell (1, 1) at its centre: dz/dx = (0.5 (7 - 4) + 0.5 (9 - 5)) / 0.5, dz/dy likewise
    gx, gy = hm3.gradient(1.75, 2.75)
    assert gx == pytest.approx(7.0) and gy == pytest.approx(3.0)
    # first cell is the plane z = 3 u + v with u, v in cells: 6 and 2 per metre
    gx, gy = hm3.gradient(1.1, 2.4)
    assert gx == pytest.approx(6.0) and gy == pytest.approx(2.0)


def test_gradient_picks_the_upper_cell_on_borders(hm3: Heightmap) -> None:
    # x = 1.5 is the border of cells i = 0 (dz/dx = 6) and i = 1 (dz/dx = 7 at y = 2.75)
    assert hm3.gradient(1.5, 2.75)[0] == pytest.approx(7.0)
    # on the last node row the last cell is used
    assert hm3.gradient(2.0, 2.75)[0] == pytest.approx(7.0)
    # on the first node row the first cell is used: dz/dx = (0.5 (3 - 0) + 0.5 (4 - 1)) / 0.5
    assert hm3.gradient(1.0, 2.25)[0] == pytest.approx(6.0)


def test_gradient_is_zero_in_clamped_directions(hm3: Heightmap) -> None:
    gx, gy = hm3.gradient(2.5, 2.75)  # past x_max: dz/dy along the last row, (9 - 7) / 0.5
    assert gx == 0.0 and gy == pytest.approx(4.0)
    gx, gy = hm3.gradient(1.25, 1.0)  # before y0: dz/dx along the first column
    assert gx == pytest.approx(6.0) and gy == 0.0
    gx, gy = hm3.gradient(-1.0, 9.0)
    assert gx == 0.0 and gy == 0.0


def test_gradient_matches_finite_differences() -> None:
    hm = smooth_random(7)
    rng = np.random.default_rng(0)
    x = rng.uniform(0.15, 1.05, 200)
    y = rng.uniform(-0.35, 0.35, 200)
    # keep away from cell borders, where the piecewise derivative jumps
    x = hm.origin[0] + (np.floor((x - hm.origin[0]) / hm.resolution) + 0.5) * hm.resolution
    eps = 1e-6
    gx, gy = hm.gradient(x, y)
    np.testing.assert_allclose(
        gx, (hm.height(x + eps, y) - hm.height(x - eps, y)) / (2 * eps), atol=1e-6
    )
    y = hm.origin[1] + (np.floor((y - hm.origin[1]) / hm.resolution) + 0.5) * hm.resolution
    gx, gy = hm.gradient(x, y)
    np.testing.assert_allclose(
        gy, (hm.height(x, y + eps) - hm.height(x, y - eps)) / (2 * eps), atol=1e-6
    )


def test_flat_gradient_and_normal() -> None:
    hm = flat(0.02)
    x, y = np.meshgrid(np.linspace(0.0, 1.3, 7), np.linspace(-0.5, 0.5, 5))
    gx, gy = hm.gradient(x, y)
    assert np.all(gx == 0.0) and np.all(gy == 0.0)
    n = hm.normal(x, y)
    assert n.shape == (5, 7, 3)
    np.testing.assert_allclose(n, np.broadcast_to([0.0, 0.0, 1.0], n.shape))
    np.testing.assert_allclose(hm.height(x, y), 0.02)


def test_slope_height_gradient_and_normal() -> None:
    deg = 20.0
    hm = slope(-0.03, deg)
    tan = math.tan(math.radians(deg))
    assert hm.height(0.6, 0.0) == pytest.approx(-0.03, abs=1e-12)
    assert hm.height(0.6, 0.33) == pytest.approx(-0.03, abs=1e-12)
    assert hm.height(0.85, -0.1) == pytest.approx(-0.03 + 0.25 * tan, abs=1e-12)
    assert hm.height(0.1, 0.0) == pytest.approx(-0.03 - 0.5 * tan, abs=1e-12)
    gx, gy = hm.gradient([0.3, 0.6, 0.95], [0.0, 0.2, -0.3])
    np.testing.assert_allclose(gx, tan)
    np.testing.assert_allclose(gy, 0.0, atol=1e-12)
    n = hm.normal(0.7, 0.1)
    s, c = math.sin(math.radians(deg)), math.cos(math.radians(deg))
    np.testing.assert_allclose(n, [-s, 0.0, c], atol=1e-12)
    assert np.linalg.norm(n) == pytest.approx(1.0)


def test_slope_downhill_and_custom_grid() -> None:
    hm = slope(0.1, -10.0, x_range=(0.0, 1.0), y_range=(0.0, 0.5), resolution=0.05)
    assert (hm.nx, hm.ny) == (21, 11) and hm.origin == (0.0, 0.0)
    assert hm.height(1.0, 0.2) == pytest.approx(0.1 - 0.4 * math.tan(math.radians(10.0)))


def test_default_grid_covers_the_workspace() -> None:
    hm = flat(0.0)
    assert hm.origin == pytest.approx((0.1, -0.4))
    assert (hm.nx, hm.ny) == (101, 81) and hm.resolution == 0.01
    assert hm.x_max == pytest.approx(1.1) and hm.y_max == pytest.approx(0.4)


# ------------------------------------------------------------------- profiles
def test_profile_swing_zero_on_a_slope() -> None:
    deg = 15.0
    tan = math.tan(math.radians(deg))
    hm = slope(0.0, deg)
    r = np.array([0.3, 0.6, 0.9])
    z, dz = hm.profile(DigPlane(swing=0.0), r)
    np.testing.assert_allclose(z, tan * (r - 0.6), atol=1e-12)
    np.testing.assert_allclose(dz, tan)


def test_profile_swing_thirty_on_a_slope() -> None:
    deg, swing = 15.0, math.radians(30.0)
    tan = math.tan(math.radians(deg))
    hm = slope(0.01, deg)
    r = np.linspace(0.3, 0.7, 5)
    z, dz = hm.profile(DigPlane(swing=swing), r)
    np.testing.assert_allclose(z, 0.01 + tan * (r * math.cos(swing) - 0.6), atol=1e-12)
    np.testing.assert_allclose(dz, tan * math.cos(swing))


def test_profile_with_lateral_offset_and_broadcasting() -> None:
    hm = smooth_random(3)
    plane = DigPlane(swing=0.4, offset=0.05)
    r = np.linspace(0.3, 0.8, 6)[:, None]
    offsets = np.array([-0.04, 0.0, 0.04])[None, :]
    z, dz = hm.profile(plane, r, offsets)
    assert z.shape == dz.shape == (6, 3)
    lat = 0.05 + offsets
    x = -lat * math.sin(0.4) + r * math.cos(0.4)
    y = lat * math.cos(0.4) + r * math.sin(0.4)
    np.testing.assert_allclose(z, hm.height(x, y))
    gx, gy = hm.gradient(x, y)
    np.testing.assert_allclose(dz, gx * math.cos(0.4) + gy * math.sin(0.4))


# ------------------------------------------------------------------- volumes, copies
def test_volume_above(hm3: Heightmap) -> None:
    assert hm3.volume_above() == pytest.approx(37 * 0.25)  # heights sum to 37
    assert hm3.volume_above(1.0) == pytest.approx((37 - 9) * 0.25)
    assert hm3.volume_above(10.0) == pytest.approx((37 - 90) * 0.25)  # signed
    assert hm3.volume_above(np.full((3, 3), 1.0)) == pytest.approx(7.0)
    hm = flat(0.05)
    assert hm.volume_above(0.0) == pytest.approx(hm.heights.sum() * hm.cell_area)
    assert hm.volume_above(0.0) == pytest.approx(0.05 * 101 * 81 * 1e-4)


def test_volume_above_rejects_bad_base(hm3: Heightmap) -> None:
    with pytest.raises(ValueError, match=r"\(2,\)"):
        hm3.volume_above(np.zeros(2))
    with pytest.raises(ValueError, match="non-finite"):
        hm3.volume_above(np.nan)


def test_with_heights(hm3: Heightmap) -> None:
    new = hm3.with_heights(H3 * 2)
    assert new.origin == hm3.origin and new.resolution == hm3.resolution
    assert new.height(1.25, 2.25) == pytest.approx(4.0)
    assert hm3.height(1.25, 2.25) == pytest.approx(2.0)
    with pytest.raises(ValueError, match=r"\(2, 3\)"):
        hm3.with_heights(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="non-finite"):
        hm3.with_heights(np.full((3, 3), np.inf))


# ------------------------------------------------------------------- exactness (property)
@settings(max_examples=100, deadline=None)
@given(
    a=st.floats(-5.0, 5.0),
    b=st.floats(-5.0, 5.0),
    c=st.floats(-2.0, 2.0),
    x0=st.floats(-1.0, 1.0),
    y0=st.floats(-1.0, 1.0),
    res=st.floats(0.01, 0.5),
    nx=st.integers(2, 8),
    ny=st.integers(2, 8),
    fu=st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5),
    fv=st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5),
)
def test_bilinear_reproduces_planes(
    a: float,
    b: float,
    c: float,
    x0: float,
    y0: float,
    res: float,
    nx: int,
    ny: int,
    fu: list[float],
    fv: list[float],
) -> None:
    xs = x0 + res * np.arange(nx)
    ys = y0 + res * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    hm = Heightmap(a * gx + b * gy + c, (x0, y0), res)
    x = x0 + np.asarray(fu) * (nx - 1) * res
    y = y0 + np.asarray(fv) * (ny - 1) * res
    np.testing.assert_allclose(hm.height(x, y), a * x + b * y + c, rtol=0, atol=1e-9)
    zx, zy = hm.gradient(x, y)
    np.testing.assert_allclose(zx, a, rtol=0, atol=1e-7)
    np.testing.assert_allclose(zy, b, rtol=0, atol=1e-7)


# ------------------------------------------------------------------- random terrain
def test_random_is_deterministic_and_seed_dependent() -> None:
    a, b, c = smooth_random(5), smooth_random(5), smooth_random(6)
    np.testing.assert_array_equal(a.heights, b.heights)
    assert not np.allclose(a.heights, c.heights)
    assert smooth_random(5, max_tilt_deg=5.0) == smooth_random(5, max_tilt_deg=5.0)


def test_random_shape_amplitude_and_smoothness() -> None:
    hm = smooth_random(11, base_z=-0.05, amplitude=0.03)
    assert (hm.nx, hm.ny) == (101, 81) and hm.origin == pytest.approx((0.1, -0.4))
    dev = hm.heights + 0.05
    assert np.abs(dev).max() == pytest.approx(0.03)
    assert abs(dev.mean()) < 1e-12
    # smooth: neighbouring nodes differ by a small fraction of the amplitude
    assert np.abs(np.diff(hm.heights, axis=0)).max() < 0.2 * 0.03
    assert np.abs(np.diff(hm.heights, axis=1)).max() < 0.2 * 0.03
    assert np.all(smooth_random(1, base_z=0.02, amplitude=0.0).heights == 0.02)


def test_random_tilt_changes_the_surface() -> None:
    plain, tilted = smooth_random(4), smooth_random(4, max_tilt_deg=10.0)
    assert not np.allclose(plain.heights, tilted.heights)
    slope_x = (tilted.heights - plain.heights)[-1, 0] - (tilted.heights - plain.heights)[0, 0]
    assert abs(slope_x) <= math.tan(math.radians(10.0)) * 1.0 + 1e-12


@pytest.mark.parametrize(
    ("kwargs", "bad"),
    [
        ({"seed": -1}, "-1"),
        ({"seed": 1.5}, "1.5"),
        ({"seed": 0, "amplitude": -0.1}, "-0.1"),
        ({"seed": 0, "length_scale": 0.0}, "length_scale=0.0"),
        ({"seed": 0, "max_tilt_deg": 95.0}, "95.0"),
    ],
)
def test_random_rejects_bad_arguments(kwargs: dict, bad: str) -> None:
    with pytest.raises(ValueError, match=bad):
        smooth_random(**kwargs)


@pytest.mark.parametrize(
    ("call", "bad"),
    [
        (lambda: flat(0.0, x_range=(1.0, 0.5)), r"\(1.0, 0.5\)"),
        (lambda: flat(0.0, resolution=0.0), "resolution=0.0"),
        (lambda: flat(float("nan")), "nan"),
        (lambda: slope(0.0, 90.0), "90.0"),
        (lambda: flat(0.0, resolution=1e-6), "resolution=1e-06"),
    ],
)
def test_generators_reject_bad_arguments(call, bad: str) -> None:
    with pytest.raises(ValueError, match=bad):
        call()


def test_generator_registry() -> None:
    assert GENERATORS == {"flat": flat, "slope": slope, "random": smooth_random}
    assert SPEC_FORMS == ("flat:Z", "slope:Z:DEG", "random:SEED", "PATH.npz")


# ------------------------------------------------------------------- specs
def test_parse_spec_forms(tmp_path) -> None:
    assert parse_spec("flat:0.05") == flat(0.05)
    assert parse_spec("flat:-0.02") == flat(-0.02)
    assert parse_spec("slope:0.0:10") == slope(0.0, 10.0)
    assert parse_spec(" slope:-0.01:-5.5 ") == slope(-0.01, -5.5)
    assert parse_spec("random:3") == smooth_random(3)
    path = save_npz(smooth_random(2), tmp_path / "t.npz")
    assert parse_spec(str(path)) == smooth_random(2)


@pytest.mark.parametrize(
    "spec",
    [
        "cube:1",
        "flat",
        "flat:",
        "flat:1:2",
        "slope:0",
        "slope:0:1:2",
        "flat:abc",
        "slope:0:ten",
        "random:1.5",
        "random:-3",
        "flat:nan",
        "slope:0:90",
        "no/such/terrain.npz",
        "",
    ],
)
def test_parse_spec_rejects_bad_specs(spec: str) -> None:
    with pytest.raises(ValueError) as info:
        parse_spec(spec)
    msg = str(info.value)
    assert repr(spec.strip()) in msg
    assert "flat:Z" in msg and "slope:Z:DEG" in msg and "random:SEED" in msg
    assert "\n" not in msg


# ------------------------------------------------------------------- files
def test_npz_round_trip(tmp_path) -> None:
    hm = Heightmap(H3, (1.0, 2.0), RES)
    path = tmp_path / "sub" / "h.npz"
    path.parent.mkdir()
    assert save_npz(hm, path) == path
    back = load_npz(path)
    assert back == hm
    assert back.origin == (1.0, 2.0) and back.resolution == 0.5
    assert sorted(os.listdir(path.parent)) == ["h.npz"]  # no temporary files left
    with np.load(path) as data:  # the docs/design.md section 3 layout
        assert data["heights"].shape == (3, 3)
        assert data["origin"].tolist() == [1.0, 2.0]
        assert float(data["resolution"]) == 0.5


def test_save_npz_overwrites_atomically(tmp_path, monkeypatch) -> None:
    path = tmp_path / "h.npz"
    save_npz(flat(0.0), path)
    save_npz(flat(0.01), path)
    assert load_npz(path) == flat(0.01)

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(terrain.np, "savez_compressed", boom)
    with pytest.raises(OSError, match="disk full"):
        save_npz(flat(0.02), path)
    monkeypatch.undo()
    assert load_npz(path) == flat(0.01)  # the old file is intact
    assert os.listdir(tmp_path) == ["h.npz"]


@pytest.mark.parametrize("missing", ["heights", "origin", "resolution"])
def test_load_npz_missing_key(tmp_path, missing: str) -> None:
    arrays = {"heights": H3, "origin": np.array([0.0, 0.0]), "resolution": np.float64(0.1)}
    del arrays[missing]
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match=f"lacks key '{missing}'"):
        load_npz(path)
    with pytest.raises(ValueError, match=f"lacks key '{missing}'.*flat:Z"):
        parse_spec(str(path))


def test_load_npz_bad_contents(tmp_path) -> None:
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file at all")
    with pytest.raises(ValueError, match="cannot read terrain file"):
        load_npz(garbage)
    with pytest.raises(ValueError, match="does not exist"):
        load_npz(tmp_path / "missing.npz")
    single = tmp_path / "single.npy"
    np.save(single, H3)
    with pytest.raises(ValueError, match="not an .npz archive"):
        load_npz(single)
    nan = tmp_path / "nan.npz"
    np.savez(nan, heights=np.full((2, 2), np.nan), origin=[0.0, 0.0], resolution=0.1)
    with pytest.raises(ValueError, match="nan.npz.*4 non-finite"):
        load_npz(nan)
    bad_res = tmp_path / "res.npz"
    np.savez(bad_res, heights=H3, origin=[0.0, 0.0], resolution=[0.1, 0.2])
    with pytest.raises(ValueError, match=r"\[0.1, 0.2\]"):
        load_npz(bad_res)


# ------------------------------------------------------------------- validation
def test_nan_heights_name_count_and_first_index() -> None:
    h = H3.copy()
    h[1, 2] = np.nan
    h[2, 0] = np.inf
    with pytest.raises(
        ValueError, match=r"2 non-finite value\(s\), the first nan at index \(1, 2\)"
    ):
        Heightmap(h, (0.0, 0.0), 0.1)


@pytest.mark.parametrize("res", [0.0, -0.01, float("nan"), float("inf"), True, "0.1"])
def test_bad_resolution(res) -> None:
    with pytest.raises(ValueError, match=f"resolution={res!r}".replace("(", r"\(")):
        Heightmap(H3, (0.0, 0.0), res)


@pytest.mark.parametrize(
    ("heights", "bad"),
    [
        (np.zeros(5), r"\(5,\)"),
        (np.zeros((1, 4)), r"\(1, 4\)"),
        (np.zeros((2, 2, 2)), r"\(2, 2, 2\)"),
        (np.array(3.0), r"\(\)"),
        (np.zeros((2, 2), dtype=complex), "complex"),
        ([["a", "b"], ["c", "d"]], "cannot be read"),
    ],
)
def test_bad_heights_shape_or_type(heights, bad: str) -> None:
    with pytest.raises(ValueError, match=bad):
        Heightmap(heights, (0.0, 0.0), 0.1)


@pytest.mark.parametrize("origin", [(0.0,), (0.0, 1.0, 2.0), (0.0, float("nan")), ("a", 0.0), None])
def test_bad_origin(origin) -> None:
    with pytest.raises(ValueError, match="origin=") as info:
        Heightmap(H3, origin, 0.1)
    assert repr(origin) in str(info.value)
