"""Tests of the heightmap soil model: conservation, scooping, pushing, spilling, FEE."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from excav_gym.config import BucketGeometry
from excav_gym.soil import (
    SoilModel,
    SoilParams,
    SoilRandomization,
    SoilStep,
    capacity_fraction,
    fee_force,
    mckyes_factors,
)
from excav_gym.soil import capacity as capacity_mod
from excav_gym.soil import fee as fee_mod
from excav_gym.terrain import Heightmap, flat, slope, smooth_random

BUCKET = BucketGeometry()
NORMAL = np.array([0.0, 1.0, 0.0])  # DigPlane(swing=0).normal
SURFACE = 0.2


def small_flat(z: float = SURFACE) -> Heightmap:
    return flat(z, x_range=(0.3, 1.0), y_range=(-0.2, 0.2))


def unit(deg: float) -> np.ndarray:
    """In-plane (swing 0) unit vector at angle ``deg`` from +x toward +z."""
    a = math.radians(deg)
    return np.array([math.cos(a), 0.0, math.sin(a)])


def pose(tip: np.ndarray, heading_deg: float) -> tuple[np.ndarray, np.ndarray]:
    tip = np.asarray(tip, dtype=float)
    return tip, tip - BUCKET.plate_length * unit(heading_deg)


def volume_scale(model: SoilModel) -> float:
    return float(np.abs(model.heights).sum()) * model.cell_area + model.held_volume


def scoop(model: SoilModel, r0: float = 0.7, radius: float = 0.06, speed: float = 0.05):
    """Enter at r0, turn translation and heading clockwise from -100 deg to -250 deg
    (heading 10 deg counter-clockwise of the translation, so rule 5 holds), leave."""
    dt = 1.0 / 240.0
    th0, th1 = -100.0, -250.0
    n = int(radius * math.radians(th0 - th1) / speed / dt)
    tip = np.array([r0, 0.0, SURFACE])
    steps, tips = [], []
    for k in range(n + 60):
        f = min(k / n, 1.0)
        th = th0 + (th1 - th0) * f
        v = speed * unit(th)
        tip = tip + v * dt
        t, heel = pose(tip, th + 10.0)
        steps.append(model.step(t, heel, NORMAL, v, dt))
        tips.append(t)
    return steps, np.array(tips)


# --------------------------------------------------------------------- params
@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("density", 0.0),
        ("density", -5.0),
        ("density", math.inf),
        ("friction_angle", 0.0),
        ("friction_angle", math.pi / 2),
        ("repose_angle", 2.0),
        ("soil_metal_friction", -0.1),
        ("cohesion", -1.0),
        ("surcharge", math.nan),
    ],
)
def test_bad_params_raise_naming_the_value(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=rf"{field}={value!r}"):
        SoilParams(**{field: value})


def test_randomization_samples_within_ranges_and_rejects_bad_ranges() -> None:
    rnd = SoilRandomization()
    a = [rnd.sample(np.random.default_rng(3)) for _ in range(2)]
    assert a[0] == a[1]  # seeded
    for p in (rnd.sample(np.random.default_rng(s)) for s in range(20)):
        assert rnd.density[0] <= p.density <= rnd.density[1]
        assert rnd.friction_angle[0] <= p.friction_angle <= rnd.friction_angle[1]
    with pytest.raises(ValueError, match="density"):
        SoilRandomization(density=(2000.0, 1000.0))
    with pytest.raises(ValueError, match="cohesion=-1.0"):
        SoilRandomization(cohesion=(-1.0, 10.0))


def test_step_rejects_bad_inputs() -> None:
    m = SoilModel(small_flat(), BUCKET, SoilParams())
    tip = np.array([0.6, 0.0, 0.3])
    with pytest.raises(ValueError, match="heading"):
        m.step(tip, tip, NORMAL, np.zeros(3), 0.01)
    with pytest.raises(ValueError, match="dt"):
        m.step(tip, tip + [0.07, 0, 0], NORMAL, np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="tip_velocity"):
        m.step(tip, tip + [0.07, 0, 0], NORMAL, [0.0, math.nan, 0.0], 0.01)
    with pytest.raises(ValueError, match="normal"):
        m.step(tip, tip + [0.07, 0, 0], [0.0, 0.0, 1.0], np.zeros(3), 0.01)


# --------------------------------------------------------------------- capacity
def test_capacity_depends_on_tilt() -> None:
    frac = capacity_fraction(
        BUCKET.plate_length, BUCKET.back_height, math.radians(35.0), np.radians([-180, -45, 135])
    )
    flat_toward_robot, opening_down, curled = frac
    assert opening_down == 0.0
    assert 0.2 < flat_toward_robot < 0.5  # a heap sloping down to the open front
    assert curled > 0.75  # plates form a V: nearly the whole box holds


# --------------------------------------------------------------------- conservation
step_strategy = st.tuples(
    st.floats(0.25, 1.05),  # tip x (the grid spans 0.3 .. 1.0: some steps are off it)
    st.floats(-0.25, 0.25),  # tip y
    st.floats(0.10, 0.32),  # tip z (terrain about 0.15 .. 0.25)
    st.floats(-180.0, 180.0),  # heading angle in the plane (deg)
    st.floats(-0.3, 0.3),  # v_r
    st.floats(-0.3, 0.3),  # v_z
    st.floats(-0.6, 0.6),  # swing (rad)
    st.floats(1e-3, 0.1),  # dt
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    steps=st.lists(step_strategy, min_size=1, max_size=40),
    held0=st.floats(0.0, 4e-4),
    seed=st.integers(0, 3),
    params=st.sampled_from(
        [
            SoilParams(),
            SoilParams(cohesion=0.0, repose_angle=math.radians(30.0), surcharge=100.0),
            SoilParams(density=1500.0, friction_angle=math.radians(40.0)),
        ]
    ),
)
def test_volume_is_conserved_over_random_trajectories(steps, held0, seed, params) -> None:
    base = smooth_random(seed, base_z=SURFACE, x_range=(0.3, 1.0), y_range=(-0.2, 0.2))
    m = SoilModel(base, BUCKET, params)
    m.reset(held_volume=held0)
    v0 = m.total_volume()
    for x, y, z, hdeg, vr, vz, swing, dt in steps:
        er = np.array([math.cos(swing), math.sin(swing), 0.0])
        lat = np.array([-math.sin(swing), math.cos(swing), 0.0])
        h = math.cos(math.radians(hdeg)) * er + [0.0, 0.0, math.sin(math.radians(hdeg))]
        tip = np.array([x, y, z])
        res = m.step(tip, tip - BUCKET.plate_length * h, lat, vr * er + [0, 0, vz], dt)
        assert 0.0 <= res.held_volume <= BUCKET.volume + 1e-15
        assert res.cut_volume == pytest.approx(res.collected_volume + res.displaced_volume)
        assert np.all(np.isfinite(res.force))
    assert np.all(np.isfinite(m.heights))
    assert abs(m.total_volume() - v0) <= 1e-9 * volume_scale(m)


def test_random_walk_exercises_every_branch_and_conserves() -> None:
    """A seeded bucket wandering through the surface: it cuts, collects, pushes, spills."""
    rng = np.random.default_rng(7)
    base = smooth_random(1, base_z=SURFACE, x_range=(0.3, 1.0), y_range=(-0.2, 0.2))
    m = SoilModel(base, BUCKET, SoilParams())
    v0 = m.total_volume()
    tip, heading, seen = np.array([0.65, 0.0, SURFACE]), -120.0, set()
    for _ in range(3000):
        v = np.array([rng.normal(-0.02, 0.05), 0.0, rng.normal(0.0, 0.05)])
        heading += rng.normal(0.0, 4.0)
        tip = np.clip(tip + v / 60.0, [0.35, -0.1, SURFACE - 0.06], [0.95, 0.1, SURFACE + 0.05])
        t, heel = pose(tip, heading)
        r = m.step(t, heel, NORMAL, v, 1.0 / 60.0)
        seen |= {
            name
            for name, hit in (
                ("collect", r.collected_volume > 0),
                ("displace", r.displaced_volume > 0),
                ("push", r.pushing),
                ("spill", r.spilled_volume > 0),
            )
            if hit
        }
    assert seen == {"collect", "displace", "push", "spill"}
    assert abs(m.total_volume() - v0) <= 1e-9 * volume_scale(m)


def test_deposits_off_the_grid_land_on_the_nearest_cells() -> None:
    m = SoilModel(small_flat(), BUCKET, SoilParams())
    v0 = m.total_volume()
    # push toward the robot with the underside at the grid's near edge (x0 = 0.3)
    for k in range(60):
        tip = np.array([0.31 - 0.002 * k, 0.0, SURFACE - 0.02 - 0.001 * k])
        t, heel = pose(tip, -180.0)
        m.step(t, heel, NORMAL, [-0.05, 0.0, -0.05], 0.04)
    assert m.heights[0].max() > SURFACE  # the soil piled on the edge row
    assert abs(m.total_volume() - v0) <= 1e-9 * volume_scale(m)


# --------------------------------------------------------------------- scenarios
def test_scripted_scoop_digs_a_trench_and_fills_the_bucket() -> None:
    m = SoilModel(small_flat(), BUCKET, SoilParams())
    v0 = m.total_volume()
    steps, tips = scoop(m)
    final = steps[-1]
    assert not any(s.pushing for s in steps)  # rule 5 holds all along
    assert 0.0 < final.held_volume <= final.capacity <= BUCKET.volume
    assert final.held_mass == pytest.approx(final.held_volume * 1000.0)
    assert final.held_volume > 0.3 * BUCKET.volume
    # the terrain is lower where the tip passed below the surface
    hm = m.heightmap()
    below = tips[:, 2] < SURFACE - 0.01
    assert below.sum() > 50
    lowered = hm.height(tips[below, 0], tips[below, 1]) < SURFACE - 0.005
    assert lowered.mean() > 0.9
    assert abs(m.total_volume() - v0) <= 1e-9 * volume_scale(m)


def test_scoop_in_a_swung_plane_matches_the_straight_one() -> None:
    """The cell geometry is frame-free: the same scoop in a plane swung by 30 deg."""
    straight = SoilModel(small_flat(), BUCKET, SoilParams())
    held_straight = scoop(straight)[0][-1].held_volume
    swing = math.radians(30.0)
    er = np.array([math.cos(swing), math.sin(swing), 0.0])
    lat = np.array([-math.sin(swing), math.cos(swing), 0.0])
    m = SoilModel(small_flat(), BUCKET, SoilParams())
    dt, speed, tip = 1.0 / 240.0, 0.05, np.array([0.55, 0.0, SURFACE]) + 0.1 * er
    th0, th1 = -100.0, -250.0
    n = int(0.06 * math.radians(th0 - th1) / speed / dt)
    for k in range(n + 60):
        f = min(k / n, 1.0)
        th = math.radians(th0 + (th1 - th0) * f)
        v = speed * (math.cos(th) * er + [0.0, 0.0, math.sin(th)])
        tip = tip + v * dt
        h = math.cos(th + math.radians(10)) * er + [0.0, 0.0, math.sin(th + math.radians(10))]
        r = m.step(tip, tip - BUCKET.plate_length * h, lat, v, dt)
    assert r.held_volume == pytest.approx(held_straight, rel=0.15)


def test_pressing_with_the_underside_displaces_soil() -> None:
    m = SoilModel(small_flat(), BUCKET, SoilParams())
    v0 = m.total_volume()
    # plate flat, tip toward the robot (interior up), moving down and toward the robot
    v = np.array([-0.03, 0.0, -0.03])
    dt = 1.0 / 240.0
    tip = np.array([0.7, 0.0, SURFACE - 0.005])
    results = []
    for _ in range(240):
        tip = tip + v * dt
        t, heel = pose(tip, -180.0)
        results.append(m.step(t, heel, NORMAL, v, dt))
    assert all(r.pushing for r in results)
    assert all(r.held_volume == 0.0 for r in results)
    cut = sum(r.cut_volume for r in results)
    assert cut > 1e-5
    assert sum(r.displaced_volume for r in results) == pytest.approx(cut)
    ahead = m.heights[(m.xs < tip[0]) & (m.xs > tip[0] - 0.05)]
    assert ahead.max() > SURFACE + 0.005  # the soil piled up ahead of the bucket
    # pressing resists much more than cutting edge-first at the same depth
    edge_first = fee_force(m.params, results[-1].depth, BUCKET.width, math.radians(45.0))
    assert np.linalg.norm(results[-1].force) > 5.0 * edge_first
    assert abs(m.total_volume() - v0) <= 1e-9 * volume_scale(m)


def test_tilting_a_full_bucket_open_downward_spills_onto_the_terrain() -> None:
    m = SoilModel(small_flat(), BUCKET, SoilParams())
    tip = np.array([0.6, 0.0, SURFACE + 0.15])  # in the air
    curled = m.capacity(math.radians(135.0))
    m.reset(held_volume=curled)
    t, heel = pose(tip, 135.0)
    first = m.step(t, heel, NORMAL, np.zeros(3), 0.01)
    assert first.spilled_volume == 0.0 and first.held_volume == pytest.approx(curled)
    held, terrain = [first.held_volume], [m.terrain_volume()]
    for deg in np.linspace(135.0, -45.0, 37)[1:]:  # clockwise until the opening faces down
        t, heel = pose(tip, deg)
        r = m.step(t, heel, NORMAL, np.zeros(3), 0.01)
        held.append(r.held_volume)
        terrain.append(m.terrain_volume())
        assert r.held_volume <= r.capacity + 1e-18
        assert terrain[-1] - terrain[-2] == pytest.approx(r.spilled_volume, rel=1e-9, abs=1e-15)
    assert np.all(np.diff(held) <= 0.0)
    assert held[-1] == 0.0
    assert terrain[-1] - terrain[0] == pytest.approx(curled, rel=1e-9)
    under = m.heightmap().height(tip[0], tip[1])
    assert under > SURFACE  # the soil fell on the cells under the tip


# --------------------------------------------------------------------- resistance
def test_fee_force_is_quadratic_in_depth_for_cohesionless_soil() -> None:
    p = SoilParams(cohesion=0.0)
    rake = math.radians(45.0)
    f = np.array([fee_force(p, d, BUCKET.width, rake) for d in (0.01, 0.02, 0.04)])
    assert np.all(f > 0)
    np.testing.assert_allclose(f[1:] / f[:-1], 4.0, rtol=1e-9)
    assert fee_force(p, 0.0, BUCKET.width, rake) == 0.0
    assert fee_force(p, -0.01, BUCKET.width, rake) == 0.0
    # cohesion adds a term linear in depth; the total still grows with depth
    c = [fee_force(SoilParams(), d, BUCKET.width, rake) for d in np.linspace(0.002, 0.1, 20)]
    assert np.all(np.diff(c) > 0)
    assert fee_force(SoilParams(), 0.02, BUCKET.width, rake) > f[1]


def drag_force(depth: float, params: SoilParams) -> SoilStep:
    m = SoilModel(small_flat(), BUCKET, params)
    tip = np.array([0.7, 0.0, SURFACE - depth])
    t, heel = pose(tip, -170.0)
    return m.step(t, heel, NORMAL, [-0.05, 0.0, 0.0], 1.0 / 240.0)


def test_model_force_opposes_motion_grows_with_depth_and_vanishes_above() -> None:
    p = SoilParams(cohesion=0.0)
    r1, r2 = drag_force(0.02, p), drag_force(0.04, p)
    assert r1.depth == pytest.approx(0.02) and not r1.pushing
    assert r1.force[0] > 0.0  # the bucket moves toward -x
    np.testing.assert_allclose(r1.force[1:], 0.0, atol=1e-12)
    assert np.linalg.norm(r2.force) / np.linalg.norm(r1.force) == pytest.approx(4.0, rel=1e-6)
    above = drag_force(-0.01, SoilParams())
    assert above.depth == 0.0 and np.all(above.force == 0.0)
    m = SoilModel(small_flat(), BUCKET, SoilParams())
    t, heel = pose(np.array([0.7, 0.0, SURFACE - 0.03]), -170.0)
    still = m.step(t, heel, NORMAL, np.zeros(3), 0.01)
    assert np.all(still.force == 0.0)


# --------------------------------------------------------------------- bookkeeping
def test_dirty_region_covers_the_changed_cells_and_resets() -> None:
    m = SoilModel(small_flat(), BUCKET, SoilParams())
    assert m.dirty_region() is None
    before = m.heights.copy()
    scoop(m)
    box = m.dirty_region()
    assert box is not None
    i0, i1, j0, j1 = box
    changed = np.argwhere(m.heights != before)
    assert changed.size > 0
    assert np.all((changed[:, 0] >= i0) & (changed[:, 0] < i1))
    assert np.all((changed[:, 1] >= j0) & (changed[:, 1] < j1))
    assert m.dirty_region() is None


def test_reset_restores_terrain_and_settle_conserves() -> None:
    base = small_flat()
    m = SoilModel(base, BUCKET, SoilParams())
    scoop(m)
    v = m.total_volume()
    m.settle(20)
    assert abs(m.total_volume() - v) <= 1e-9 * volume_scale(m)
    m.reset()
    assert m.held_volume == 0.0
    np.testing.assert_array_equal(m.heights, base.heights)


def test_long_pass_on_the_full_grid_collects_and_conserves() -> None:
    """400 physics-rate steps of a drag on the env-sized grid (timing: benchmarks/)."""
    m = SoilModel(flat(SURFACE), BUCKET, SoilParams())  # 101 x 81 nodes
    v0 = m.total_volume()
    v = np.array([-0.05, 0.0, 0.0])
    tips = [np.array([0.9, 0.0, SURFACE - 0.03]) + v * k / 240.0 for k in range(400)]
    cut = 0.0
    for t in tips:
        t, heel = pose(t, -170.0)
        cut += m.step(t, heel, NORMAL, v, 1.0 / 240.0).cut_volume
    assert m.held_volume > 0.0
    assert cut >= m.held_volume
    assert abs(m.total_volume() - v0) <= 1e-9 * volume_scale(m)
    # the trench lies along the path: below the surface at the path's middle only
    assert m.heights[m.heights < SURFACE - 1e-9].size > 0
    i = int(round((0.86 - m.origin[0]) / m.resolution))  # the path: x 0.9 -> 0.817 m
    j = int(round((0.0 - m.origin[1]) / m.resolution))
    assert m.heights[i, j] < SURFACE


# --------------------------------------------------------------------- fast tables
def reference_mckyes(phi: float, delta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The McKyes factors straight from the formulas (the former implementation)."""
    a = np.radians(np.arange(5.0, 90.5, 1.0))[:, None]
    b = np.radians(np.arange(1.0, 89.5, 0.5))[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        den = np.cos(a + delta) + np.sin(a + delta) / np.tan(b + phi)
        n_g = (1.0 / np.tan(a) + 1.0 / np.tan(b)) / (2.0 * den)
        n_c = (1.0 + 1.0 / (np.tan(b) * np.tan(b + phi))) / den
    ok = (den > 1e-6) & (n_g > 0) & (n_c > 0) & np.isfinite(n_g) & np.isfinite(n_c)
    n_g, n_c = np.where(ok, n_g, np.inf), np.where(ok, n_c, np.inf)
    return n_g, n_c, 2.0 * n_g


def reference_fee_table(p: SoilParams) -> np.ndarray:
    """The FEE table by brute force over every failure angle of the grid."""
    n_g, n_c, n_q = reference_mckyes(p.friction_angle, p.soil_metal_friction)
    d = np.geomspace(1e-4, 1.0, 41)[None, :, None]
    with np.errstate(invalid="ignore"):
        per = p.unit_weight * d * n_g[:, None, :]
        if p.cohesion > 0:
            per = per + p.cohesion * n_c[:, None, :]
        if p.surcharge > 0:
            per = per + p.surcharge * n_q[:, None, :]
    return per.min(axis=-1)


def fee_param_sweep() -> list[SoilParams]:
    rng = np.random.default_rng(11)
    out = [SoilRandomization().sample(rng) for _ in range(20)]
    for phi in np.radians([1.0, 12.0, 28.0, 38.0, 55.0, 75.0, 89.0]):
        for delta in np.radians([1.0, 15.0, 25.0, 45.0, 70.0, 89.0]):
            for c, q in ((0.0, 0.0), (200.0, 0.0), (40.0, 300.0), (1e5, 0.0)):
                out.append(
                    SoilParams(
                        density=float(rng.uniform(500.0, 2500.0)),
                        friction_angle=float(phi),
                        soil_metal_friction=float(delta),
                        cohesion=c,
                        surcharge=q,
                    )
                )
    return out


def test_fee_table_equals_the_full_failure_angle_minimisation_bit_for_bit() -> None:
    for p in fee_param_sweep():
        for got, want in zip(
            mckyes_factors.__wrapped__(p.friction_angle, p.soil_metal_friction),
            reference_mckyes(p.friction_angle, p.soil_metal_friction),
            strict=True,
        ):
            np.testing.assert_array_equal(got, want)
        want = reference_fee_table(p)
        rows = np.flatnonzero(np.isfinite(want).all(axis=1))
        if rows.size == 0:
            with pytest.raises(ValueError, match="no valid McKyes wedge"):
                fee_mod.fee_table.__wrapped__(p)
            continue
        fee = fee_mod.fee_table.__wrapped__(p)
        np.testing.assert_array_equal(fee.per, want, err_msg=repr(p))
        assert (fee.k_lo, fee.k_hi) == (rows[0], rows[-1])
        assert fee.row(rows[-1]) == want[rows[-1]].tolist()


def reference_capacity_fraction(plate, back, repose, angles, n):
    """The capacity fraction by testing every sample point (the former implementation)."""
    a = np.asarray(angles, dtype=float).reshape(-1, 1)
    u = (np.arange(n) + 0.5) / n * plate
    v = (np.arange(n) + 0.5) / n * back
    uu, vv = (m.ravel()[None, :] for m in np.meshgrid(u, v, indexing="ij"))
    hr, hz = np.cos(a), np.sin(a)
    nr, nz = hz, -hr
    r, z = uu * hr + vv * nr, uu * hz + vv * nz
    held = np.ones(r.shape, dtype=bool)
    for pr, pz in ((plate * hr, plate * hz), (back * nr, back * nz)):
        held &= z <= pz + math.tan(repose) * np.abs(r - pr) + 1e-12
    du, dv = -hz, hr
    with np.errstate(divide="ignore", invalid="ignore"):
        su = np.where(du < 0, uu / -du, np.where(du > 0, (plate - uu) / du, np.inf))
        sv = np.where(dv < 0, vv / -dv, np.where(dv > 0, (back - vv) / dv, np.inf))
    held &= np.where(su < sv, du < 0, dv < 0)
    return held.mean(axis=1)


@pytest.mark.parametrize("geometry", [BUCKET, BucketGeometry(plate_length=0.1, back_height=0.03)])
def test_capacity_table_equals_direct_sampling(geometry: BucketGeometry) -> None:
    plate, back = geometry.plate_length, geometry.back_height
    angles = np.linspace(-math.pi, math.pi, 361)
    for deg in (5.0, 30.0, 31.7, 35.0, 38.3, 40.0, 60.0, 85.0):
        got = capacity_mod._capacity_table_cached.__wrapped__(plate, back, deg)
        want = reference_capacity_fraction(plate, back, math.radians(deg), angles, 32)
        assert got == want.tolist()
    some = np.radians([-180.0, -97.0, -45.0, 0.0, 33.0, 90.0, 135.0, 179.0])
    np.testing.assert_array_equal(
        capacity_fraction(plate, back, 0.6, some),
        reference_capacity_fraction(plate, back, 0.6, some, 48),
    )


def test_local_early_exit_in_the_air_changes_nothing() -> None:
    """The window-maximum exit gives the same steps and terrain as always interacting."""
    rng = np.random.default_rng(3)
    base = slope(SURFACE, 20.0, x_range=(0.3, 1.0), y_range=(-0.2, 0.2))
    fast, slow = SoilModel(base, BUCKET, SoilParams()), SoilModel(base, BUCKET, SoilParams())
    slow._window_max = lambda win: math.inf  # type: ignore[method-assign]
    calls = {"n": 0, "cut": 0, "window_max": 0}
    interact, window_max = fast._interact, fast._window_max

    def counted(*args):
        calls["n"] += 1
        out = interact(*args)
        calls["cut"] += out[0] > 0.0
        return out

    def counted_max(win):
        calls["window_max"] += 1
        return window_max(win)

    fast._interact = counted  # type: ignore[method-assign]
    fast._window_max = counted_max  # type: ignore[method-assign]
    local_skips = 0
    tip, heading = np.array([0.5, 0.0, SURFACE + 0.02]), -150.0
    for k in range(1500):
        v = np.array([rng.normal(0.0, 0.05), 0.0, rng.normal(-0.01, 0.05)])
        heading += rng.normal(0.0, 4.0)
        lo = [0.35, -0.1, SURFACE - 0.06 + 0.36 * (tip[0] - 0.5)]  # follows the slope
        tip = np.clip(tip + v / 60.0, lo, [0.95, 0.1, SURFACE + 0.25])
        t, heel = pose(tip, heading)
        before = (calls["n"], calls["window_max"])
        a = fast.step(t, heel, NORMAL, v, 1.0 / 60.0)
        b = slow.step(t, heel, NORMAL, v, 1.0 / 60.0)
        local_skips += calls["window_max"] > before[1] and calls["n"] == before[0]
        for f in a.__dataclass_fields__:
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f"{f} step {k}")
    np.testing.assert_array_equal(fast.heights, slow.heights)
    assert fast.dirty_region() == slow.dirty_region()
    assert calls["cut"] > 100  # it dug
    assert local_skips > 20  # and skipped steps in the air below the global maximum
    # above the low end of the slope (below its global maximum): no interaction at all
    calls["n"] = 0
    t, heel = pose(np.array([0.4, 0.0, SURFACE + 0.01]), -170.0)
    assert t[2] < fast.heights.max()
    fast.step(t, heel, NORMAL, [-0.05, 0.0, 0.0], 1.0 / 240.0)
    assert calls["n"] == 0


def test_reset_with_fresh_soil_params_uses_their_tables() -> None:
    """A reset with randomised soil builds (or reuses) that soil's FEE and capacity tables
    and restores the terrain (timing: benchmarks/env_speed.py, mean_soil_reset_ms)."""
    base = slope(SURFACE, 15.0)
    m = SoilModel(base, BUCKET, SoilParams())
    rng = np.random.default_rng(0)
    params = [SoilRandomization().sample(rng) for _ in range(20)]
    for k, p in enumerate(params):
        if k < 3:
            scoop(m)
        m.reset(base, p)
        assert m.params is p and m.held_volume == 0.0
        assert m._fee is fee_mod.fee_table(p)  # the per-soil cache
        want = capacity_mod.capacity_table(BUCKET.plate_length, BUCKET.back_height, p.repose_angle)
        assert m._cap_table == want
        np.testing.assert_array_equal(m.heights, base.heights)
    caps = set()
    for p in params[:5]:
        m.reset(base, p)
        caps.add(m.capacity(-2.5))
    assert len(caps) > 1  # the repose angle changes what the bucket holds
