"""Tests of the PyBullet layer: heightfield placement, joints, contacts, pickling."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from excav_gym.bullet_bench import RECENTRE_EVERY, raw_step_run
from excav_gym.bullet_sim import TIME_STEP, BulletSim, TerrainGrid
from excav_gym.config import RobotConfig
from excav_gym.kinematics import load_arm
from excav_gym.terrain import WORKSPACE, slope, smooth_random

ROBOT = RobotConfig()
ARM = load_arm(ROBOT)


def _grid(hm) -> TerrainGrid:
    return TerrainGrid(hm.heights.shape, hm.origin, hm.resolution)


@pytest.fixture(scope="module")
def sim():
    hm = smooth_random(2, max_tilt_deg=5.0)
    s = BulletSim(ROBOT, _grid(hm))
    s.set_terrain(hm.heights)
    yield s
    s.close()


def test_heightfield_matches_numpy_at_nodes_and_edges(sim):
    hm = smooth_random(7)
    sim.set_terrain(hm.heights)
    rng = np.random.default_rng(0)
    i = rng.integers(0, hm.nx, 40)
    j = rng.integers(0, hm.ny - 1, 40)
    t = rng.uniform(0, 1, 40)  # along the cell edges in y, where the surfaces coincide
    x = hm.xs[i]
    y = hm.ys[j] + t * hm.resolution
    got = sim.terrain_heights_at(np.stack([x, y], axis=1))
    np.testing.assert_allclose(got, hm.height(x, y), atol=1e-6)  # float32 storage


def test_heightfield_matches_planar_terrain_everywhere(sim):
    hm = slope(-0.05, 12.0)
    sim.set_terrain(hm.heights)
    rng = np.random.default_rng(1)
    xy = np.stack([rng.uniform(0.15, 1.05, 50), rng.uniform(-0.35, 0.35, 50)], axis=1)
    np.testing.assert_allclose(sim.terrain_heights_at(xy), hm.height(xy[:, 0], xy[:, 1]), atol=1e-6)
    # rays skip the robot: the arm above a point does not hide the terrain
    q = ARM.ik(0.6, 0.1, math.radians(-135))
    sim.reset_joints(q)
    tip = ARM.tip_world(q)
    z = sim.terrain_heights_at([tip[:2]])[0]
    assert z == pytest.approx(float(hm.height(tip[0], tip[1])), abs=1e-6)


def test_heights_are_clipped_into_the_fixed_range(sim):
    lo, hi = sim.grid.height_range
    h = np.full(sim.grid.shape, 0.0)
    h[50, 40] = 10.0
    sim.set_terrain(h)
    assert sim.terrain.max() == hi
    assert sim.terrain_heights_at([[0.1 + 0.5, -0.4 + 0.4]])[0] == pytest.approx(hi, abs=1e-6)


def test_reset_joints_and_tracking_with_fixed_wrists(sim):
    sim.set_terrain(np.full(sim.grid.shape, -0.2))
    q = ARM.ik(0.7, 0.05, math.radians(-135))
    sim.reset_joints(q)
    np.testing.assert_allclose(sim.link_position("bucket_tip"), ARM.tip_world(q), atol=1e-9)
    np.testing.assert_allclose(sim.link_position("bucket_heel"), ARM.heel_world(q), atol=1e-9)
    v = np.array([0.1, -0.2, 0.2, 0.3])
    sim.set_joint_velocities(v)
    sim.apply_bucket_force([0.0, 0.0, -20.0], ARM.tip_world(q))
    sim.set_bucket_payload(0.3)
    sim.step(48)
    q6, qd6 = sim.joint_states()
    np.testing.assert_allclose(qd6[:4], v, atol=5e-3)
    np.testing.assert_allclose(q6[:4], q + v * 0.2, atol=5e-3)
    np.testing.assert_allclose(q6[4:], [ROBOT.wrist_2, ROBOT.wrist_3], atol=1e-4)
    sim.reset_joints(q)
    np.testing.assert_allclose(sim.joint_states()[1], 0.0, atol=1e-12)


def test_arm_terrain_contacts(sim):
    sim.set_terrain(np.full(sim.grid.shape, 0.0))
    q = ARM.ik(0.7, 0.05, math.radians(-135))
    sim.reset_joints(q)
    assert sim.arm_terrain_contacts() == ()
    # tip 20 cm deep: the wrist links are in the ground; the bucket itself never counts
    q = ARM.ik(0.7, -0.2, math.radians(-135))
    sim.reset_joints(q)
    names = sim.arm_terrain_contacts()
    assert names and "bucket" not in names
    assert set(names) <= {"forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link", "ee_link"}
    assert sim.links_near_terrain(np.full(sim.grid.shape, -1.0)) == {}
    near = sim.links_near_terrain()
    assert 3 in near  # link 3 is wrist_1_link, 20 cm deep
    assert all(len(box) == 4 for box in near.values())


def test_pickle_rebuilds_the_world(sim):
    hm = smooth_random(3)
    sim.set_terrain(hm.heights)
    q = ARM.ik(0.65, 0.05, math.radians(-140))
    sim.reset_joints(q)
    sim.set_joint_velocities([0.05, 0.0, 0.1, 0.0])
    sim.step(10)
    clone = pickle.loads(pickle.dumps(sim))
    try:
        a, b = sim.joint_states(), clone.joint_states()
        np.testing.assert_allclose(a[0], b[0], atol=1e-12)
        np.testing.assert_allclose(clone.terrain, sim.terrain)
        sim.step(24)
        clone.step(24)
        np.testing.assert_allclose(sim.joint_states()[0], clone.joint_states()[0], atol=1e-5)
    finally:
        clone.close()


def test_close_is_idempotent_and_render():
    hm = slope(0.0, 5.0)
    s = BulletSim(ROBOT, _grid(hm))
    s.set_terrain(hm.heights)
    img = s.render_rgb(64, 48)
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8 and img.std() > 0
    s.close()
    s.close()
    assert s.closed
    with pytest.raises(RuntimeError, match="closed"):
        s.step(1)
    closed = pickle.loads(pickle.dumps(s))
    assert closed.closed


def test_raw_step_run_steps_the_robot_as_commanded():
    """The raw bound's loop really runs ``substeps`` physics steps per control step with
    the recorded commands, re-centres the joints and holds the wrists (no timing here)."""
    steps, substeps = RECENTRE_EVERY + 2, 24
    run = raw_step_run(steps=steps, substeps=substeps, seed=3)
    assert (run.steps, run.substeps) == (steps, substeps)
    assert run.commands.shape == (steps, 4) and run.q.shape == (steps, 6)
    vmax = np.asarray(ROBOT.vmax)
    assert np.all(np.abs(run.commands) <= vmax) and np.all(np.ptp(run.commands, axis=0) > 0)
    # replay the first steps on a fresh world: the same joints, and one physics step
    # fewer per control step gives different ones
    sim = BulletSim(ROBOT, TerrainGrid.of(WORKSPACE))
    try:
        sim.set_terrain(np.full(sim.grid.shape, -0.05))
        sim.reset_joints(run.q_home)
        for k in range(3):
            sim.set_joint_velocities(run.commands[k])
            sim.step(substeps)
            np.testing.assert_allclose(sim.joint_states()[0], run.q[k], rtol=0, atol=1e-9)
        sim.reset_joints(run.q_home)
        sim.set_joint_velocities(run.commands[0])
        sim.step(substeps - 1)
        assert np.abs(sim.joint_states()[0] - run.q[0]).max() > 1e-4
    finally:
        sim.close()
    # the active joints follow the commands (velocity control), the wrists stay put;
    # every RECENTRE_EVERY steps the joints restart from home
    dt = substeps * TIME_STEP
    start = np.array(
        [run.q_home if k % RECENTRE_EVERY == 0 else run.q[k - 1] for k in range(steps)]
    )
    rate = (run.q[:, :4] - start[:, :4]) / dt
    assert np.median(np.abs(rate - run.commands)) < 1e-3
    assert np.abs(rate[RECENTRE_EVERY] - run.commands[RECENTRE_EVERY]).max() < 0.05
    np.testing.assert_allclose(run.q[:, 4:], np.broadcast_to(run.q_home[4:], (steps, 2)), atol=1e-5)


def test_link_distances_to_a_flat_terrain(sim):
    """Each named link's distance to the heightfield, its nearest point and the normal: on
    a flat terrain the nearest point is the link's lowest, straight above the surface."""
    q = ARM.ik(0.7, 0.05, math.radians(-135))
    sim.reset_joints(q)
    sim.set_terrain(np.full(sim.grid.shape, -0.1))
    out = sim.link_distances(("wrist_1_link", "wrist_2_link"), 0.5)
    for d, on_link, normal in out.values():
        assert 0.0 < d < 0.5
        assert on_link[2] == pytest.approx(-0.1 + d, abs=1e-6)
        assert abs(normal[2]) == pytest.approx(1.0)
    sim.set_terrain(np.full(sim.grid.shape, -0.3))
    d2 = sim.link_distances(("wrist_1_link",), 0.5)["wrist_1_link"][0]
    assert d2 == pytest.approx(out["wrist_1_link"][0] + 0.2, abs=1e-6)
    assert sim.link_distances(("wrist_1_link",), 0.01)["wrist_1_link"] == (0.01, None, None)
    with pytest.raises(ValueError, match="unknown link"):
        sim.link_distances(("no_such_link",))
