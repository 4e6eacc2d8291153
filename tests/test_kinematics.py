"""Tests of the robot model: Pinocchio vs PyBullet, the closed-form planar arm, IK, config.

Pinocchio (excav_gym.kinematics) and PyBullet read the same generated URDF and must agree;
the closed-form PlanarArm must agree with Pinocchio to rounding; all Jacobians are
checked against central finite differences.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET

import numpy as np
import pybullet as pb
import pytest

from excav_gym import config
from excav_gym.config import JOINT_NAMES, BucketGeometry, RobotConfig, RuleConfig
from excav_gym.kinematics import CLEARANCE_FRAMES, Kinematics, load_arm, load_kinematics
from excav_gym.plane import DigPlane
from excav_gym.robot_model import HEEL_FRAME, TIP_FRAME, urdf_path

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def kin() -> Kinematics:
    return load_kinematics()


@pytest.fixture(scope="module")
def arm():
    return load_arm()


@pytest.fixture(scope="module")
def wide(arm):
    """The same chain with joint limits wide enough for both elbow branches."""
    return dataclasses.replace(arm, position_lower=(-7.0,) * 4, position_upper=(7.0,) * 4)


def _random_q4(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-math.pi, math.pi, size=(n, 4))


# ------------------------------------------------------------------- Pinocchio vs PyBullet
def test_pinocchio_agrees_with_pybullet() -> None:
    path = urdf_path()
    kin = load_kinematics()
    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(path, useFixedBase=True, physicsClientId=cid)
        n = pb.getNumJoints(body, physicsClientId=cid)
        info = [pb.getJointInfo(body, j, physicsClientId=cid) for j in range(n)]
        joint_index = {i[1].decode(): i[0] for i in info}
        link_index = {i[12].decode(): i[0] for i in info}
        rng = np.random.default_rng(0)
        for _ in range(20):
            q = rng.uniform(-math.pi, math.pi, size=6)
            for name, value in zip(JOINT_NAMES, q, strict=True):
                pb.resetJointState(body, joint_index[name], float(value), physicsClientId=cid)
            tip, heel = kin.tip_heel(q)
            for frame, expected in ((TIP_FRAME, tip[0]), (HEEL_FRAME, heel[0])):
                state = pb.getLinkState(
                    body, link_index[frame], computeForwardKinematics=True, physicsClientId=cid
                )
                np.testing.assert_allclose(np.array(state[4]), expected, atol=1e-6)
    finally:
        pb.disconnect(cid)


# ------------------------------------------------------------------- closed form vs Pinocchio
def test_planar_arm_agrees_with_pinocchio(kin: Kinematics, arm) -> None:
    q4 = _random_q4(25, 1)
    tip, heel = kin.tip_heel(q4)
    np.testing.assert_allclose(arm.tip_world(q4), tip, atol=1e-9)
    np.testing.assert_allclose(arm.heel_world(q4), heel, atol=1e-9)
    frames = tuple(CLEARANCE_FRAMES[p.name][0] for p in arm.points)
    pos = kin.frame_positions(q4, frames)
    for j, point in enumerate(arm.points):
        np.testing.assert_allclose(
            arm.point_world(q4, point), pos[:, j], atol=1e-9, err_msg=point.name
        )
    # heading: world vector and unwrapped in-plane angle
    hw = kin.heading(q4)
    for qi, hi in zip(q4, hw, strict=True):
        plane = arm.plane(qi[0])
        np.testing.assert_allclose(plane.vec_to_world(arm.heading(qi)), hi, atol=1e-9)
        hr = plane.vec_to_plane(hi)
        diff = arm.heading_angle(qi) - math.atan2(hr[1], hr[0])
        assert abs(math.remainder(diff, 2 * math.pi)) < 1e-9
    # tip in-plane coordinates
    for qi, ti in zip(q4, tip, strict=True):
        np.testing.assert_allclose(arm.tip_rz(qi), arm.plane(qi[0]).to_plane(ti), atol=1e-9)


def test_six_joint_vectors_equal_four_with_fixed_wrists(kin: Kinematics) -> None:
    q4 = _random_q4(5, 2)
    q6 = RobotConfig().full_q(q4)
    assert q6.shape == (5, 6)
    np.testing.assert_array_equal(q6[:, 4:], [[-math.pi / 2, 0.0]] * 5)
    np.testing.assert_allclose(kin.tip_heel(q4)[0], kin.tip_heel(q6)[0], atol=0)
    with pytest.raises(ValueError, match="4 or 6 entries"):
        kin.tip_heel(np.zeros((2, 5)))


# ------------------------------------------------------------------- Jacobians
def _fd(fun, q: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    cols = []
    for k in range(q.shape[-1]):
        dq = np.zeros_like(q)
        dq[..., k] = eps
        cols.append((fun(q + dq) - fun(q - dq)) / (2 * eps))
    return np.stack(cols, axis=-1)


def test_pinocchio_tip_jacobian(kin: Kinematics) -> None:
    q4 = _random_q4(6, 3)
    jac = kin.tip_jacobian(q4)
    assert jac.shape == (6, 3, 4)
    fd = _fd(lambda q: kin.tip_heel(q)[0], q4)
    np.testing.assert_allclose(jac, fd, atol=1e-8)


def test_planar_tip_world_jacobian(kin: Kinematics, arm) -> None:
    q4 = _random_q4(10, 4)
    p, jac = arm.tip_world_jacobian(q4)
    np.testing.assert_allclose(p, arm.tip_world(q4), atol=1e-15)
    np.testing.assert_allclose(jac, _fd(arm.tip_world, q4), atol=1e-8)
    np.testing.assert_allclose(jac, kin.tip_jacobian(q4), atol=1e-9)


def test_point_rz_jacobians(arm) -> None:
    q4 = _random_q4(10, 5)
    for point in (arm.tip, arm.heel, *arm.points):
        p, jac = arm.point_rz_jacobian(q4, point)
        np.testing.assert_allclose(p, arm.point_rz(q4, point), atol=1e-15)
        fd = _fd(lambda q, pt=point: arm.point_rz(q, pt), q4)
        np.testing.assert_allclose(jac, fd, atol=1e-8, err_msg=point.name)
        np.testing.assert_array_equal(jac[..., 0], 0.0)  # in-plane: swing has no effect


def test_heading_angle_derivative(kin: Kinematics, arm) -> None:
    q4 = _random_q4(5, 6)

    def pin_angle(q: np.ndarray) -> np.ndarray:
        h = kin.heading(q)
        out = []
        for qi, hi in zip(q, h, strict=True):
            hr = arm.plane(qi[0]).vec_to_plane(hi)
            out.append(math.atan2(hr[1], hr[0]))
        return np.array(out)

    for fun in (arm.heading_angle, pin_angle):
        d = _fd(fun, q4)
        # atan2 jumps by 2 pi across its branch cut: take the remainder
        d = np.vectorize(lambda x: math.remainder(x * 2e-6, 2 * math.pi) / 2e-6)(d)
        np.testing.assert_allclose(d, np.tile([0.0, -1.0, -1.0, -1.0], (5, 1)), atol=1e-6)


# ------------------------------------------------------------------- inverse kinematics
TARGETS = [
    (r, z, hd * DEG)
    for r in (0.4, 0.5, 0.6, 0.7)
    for z in (-0.15, -0.05, 0.05)
    for hd in (-90.0, -135.0, -180.0)
]


def _check_round_trip(a, q: np.ndarray, r: float, z: float, heading: float, swing: float):
    np.testing.assert_allclose(a.tip_rz(q), [r, z], atol=1e-9)
    assert abs(math.remainder(float(a.heading_angle(q)) - heading, 2 * math.pi)) < 1e-9
    assert q[0] == swing


@pytest.mark.parametrize("elbow_up", [True, False])
def test_ik_round_trip_both_branches(wide, elbow_up: bool) -> None:
    for r, z, heading in TARGETS:
        for swing in (0.0, 0.4):
            q = wide.ik(r, z, heading, swing=swing, elbow_up=elbow_up)
            _check_round_trip(wide, q, r, z, heading, swing)
            # elbow_up: the elbow lies above the shoulder-wrist line
            j2, j3, j4, _ = wide._chain(q, wide.tip)
            d, e = j4 - j2, j3 - j2
            side = d[0] * e[1] - d[1] * e[0]
            assert (side > 0) == elbow_up


def test_ik_round_trip_with_default_limits(kin: Kinematics, arm) -> None:
    lo, hi = np.array(arm.position_lower), np.array(arm.position_upper)
    for r, z, heading in TARGETS:
        q = arm.ik(r, z, heading, swing=-0.3, elbow_up=True)
        _check_round_trip(arm, q, r, z, heading, -0.3)
        assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
        # and against full Pinocchio FK
        tip = kin.tip_heel(q)[0][0]
        np.testing.assert_allclose(arm.plane(-0.3).to_plane(tip), [r, z], atol=1e-9)
    # the elbow-down branch needs the boom below its upper limit of 0: a clear error
    with pytest.raises(ValueError, match="outside its limits"):
        arm.ik(0.6, -0.05, -135 * DEG, elbow_up=False)


def test_ik_near_picks_the_closest_wrapping(arm) -> None:
    rng = np.random.default_rng(7)
    for r, z, heading in TARGETS[::3]:
        q0 = arm.ik(r, z, heading)
        near = q0 + rng.uniform(-1.0, 1.0, size=4)
        q = arm.ik(r, z, heading, near=near)
        np.testing.assert_allclose(q, q0, atol=1e-12)
        assert np.all(np.abs(q - near) <= math.pi + 1e-9)
        # the bucket joint (limits +-2 pi) can wrap by a full turn toward the reference
        shift = -2 * math.pi if q0[3] > 0 else 2 * math.pi
        near2 = q0.copy()
        near2[3] += shift + rng.uniform(-0.5, 0.5)
        q2 = arm.ik(r, z, heading, near=near2)
        assert q2[3] == pytest.approx(q0[3] + shift, abs=1e-12)
        assert np.all(np.abs(q2 - near2) <= math.pi + 1e-9)
        _check_round_trip(arm, q2, r, z, heading, 0.0)


def test_ik_unreachable_target_names_it(arm) -> None:
    with pytest.raises(ValueError, match=r"r=2\.0000, z=-0\.0500") as err:
        arm.ik(2.0, -0.05, -90 * DEG)
    assert "out of reach" in str(err.value)


# ------------------------------------------------------------------- geometry of the model
def test_urdf_has_tip_and_heel_links() -> None:
    root = ET.parse(urdf_path()).getroot()
    links = {e.get("name") for e in root.iter("link")}
    assert {TIP_FRAME, HEEL_FRAME, "bucket", "tool0"} <= links
    joints = [e.get("name") for e in root.iter("joint") if e.get("type") == "revolute"]
    assert tuple(joints) == JOINT_NAMES
    plate = [v for v in root.iter("visual") if v.get("name") == "bottom_plate"]
    size = [float(x) for x in plate[0].find("geometry/box").get("size").split()]
    assert size[:2] == pytest.approx([0.07, 0.08])  # plate length (heel -> tip) x width


def test_heading_and_tip_lie_in_the_digging_plane(kin: Kinematics, arm) -> None:
    q4 = _random_q4(20, 8)
    tip, heel = kin.tip_heel(q4)
    hw = kin.heading(q4)
    assert arm.offset == pytest.approx(0.13585 - 0.1197 + 0.093, abs=1e-9)
    for qi, ti, hi, he in zip(q4, tip, hw, heel, strict=True):
        plane = DigPlane(swing=float(qi[0]), offset=arm.offset)
        assert float(hi[:2] @ plane.normal) == pytest.approx(0.0, abs=1e-9)
        assert float(ti[:2] @ plane.normal) == pytest.approx(arm.offset, abs=1e-9)
        assert float(he[:2] @ plane.normal) == pytest.approx(arm.offset, abs=1e-9)
        np.testing.assert_allclose(plane.to_world(plane.to_plane(ti)), ti, atol=1e-9)


def test_plate_length_is_tip_heel_distance(kin: Kinematics) -> None:
    tip, heel = kin.tip_heel(_random_q4(10, 9))
    np.testing.assert_allclose(np.linalg.norm(tip - heel, axis=-1), 0.07, atol=1e-9)
    geo = BucketGeometry()
    assert (geo.width, geo.plate_length, geo.volume) == (0.08, 0.07, 4.0e-4)


def test_other_bucket_geometry(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("EXCAV_GYM_CACHE", str(tmp_path))
    robot = RobotConfig(bucket=BucketGeometry(plate_length=0.09, width=0.1))
    k = Kinematics(robot)
    assert k.urdf.startswith(str(tmp_path))
    tip, heel = k.tip_heel(_random_q4(4, 10))
    np.testing.assert_allclose(np.linalg.norm(tip - heel, axis=-1), 0.09, atol=1e-9)
    a = k.planar_arm()
    np.testing.assert_allclose(a.tip_world(_random_q4(4, 10)), tip, atol=1e-9)


# ------------------------------------------------------------------- config validation
@pytest.mark.parametrize(
    "name", ["width", "plate_length", "back_height", "volume", "plate_thickness", "mass"]
)
@pytest.mark.parametrize("value", [0.0, -0.01, float("nan")])
def test_bucket_geometry_rejects_non_positive(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=rf"bucket\.{name}="):
        BucketGeometry(**{name: value})


@pytest.mark.parametrize("value", [0.0, -0.3, float("inf")])
def test_robot_config_rejects_bad_velocity_cap(value: float) -> None:
    with pytest.raises(ValueError, match="velocity_cap"):
        RobotConfig(velocity_cap=value)


def test_robot_config_vmax() -> None:
    assert RobotConfig().vmax == (0.3,) * 4
    assert RobotConfig(velocity_cap=5.0).vmax == (3.15, 3.15, 3.15, 3.2)


def test_from_dict() -> None:
    rc = config.from_dict(RobotConfig, {"velocity_cap": 0.5})
    assert rc == RobotConfig(velocity_cap=0.5)
    nested = config.from_dict(
        RobotConfig, {"bucket": {"width": 0.1}, "position_upper": [1.0, 0.0, 1.0, 1.0]}
    )
    assert nested.bucket == BucketGeometry(width=0.1)
    assert nested.position_upper == (1.0, 0.0, 1.0, 1.0)
    assert config.from_dict(RuleConfig, None) == RuleConfig()
    with pytest.raises(ValueError, match="unknown key 'velocity_kap'"):
        config.from_dict(RobotConfig, {"velocity_kap": 0.5})
    with pytest.raises(ValueError, match="unknown key 'bucket.depth'"):
        config.from_dict(RobotConfig, {"bucket": {"depth": 0.1}})
    with pytest.raises(ValueError, match="velocity_cap"):
        config.from_dict(RobotConfig, {"velocity_cap": -1.0})


def test_matrix_to_rpy_matches_scipy_and_rebuilds_the_matrix() -> None:
    from scipy.spatial.transform import Rotation

    from excav_gym.robot_model import _R_TOOL_BUCKET, matrix_to_rpy

    rng = np.random.default_rng(0)
    mats = [Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
            for _ in range(200)]
    mats += [_R_TOOL_BUCKET, Rotation.from_euler("xyz", [0.3, np.pi / 2, -0.2]).as_matrix(),
             Rotation.from_euler("xyz", [0.1, -np.pi / 2, 0.4]).as_matrix()]  # gimbal lock
    for r in mats:
        rpy = matrix_to_rpy(r)
        np.testing.assert_allclose(Rotation.from_euler("xyz", rpy).as_matrix(), r, atol=1e-9)
    np.testing.assert_allclose(matrix_to_rpy(_R_TOOL_BUCKET),
                               Rotation.from_matrix(_R_TOOL_BUCKET).as_euler("xyz"), atol=1e-12)
