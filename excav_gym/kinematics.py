"""Forward kinematics of the UR5 + bucket with Pinocchio (the one module that imports it).

:class:`Kinematics` loads the generated URDF, answers named geometric questions (tip,
heel, heading, digging-plane coordinates, Jacobians) for batches of configurations, and
extracts the closed-form :class:`~excav_gym.planar_arm.PlanarArm` that the planner and the
environment use in their hot loops. Frames and conventions: docs/design.md section 1 (world =
UR5 base frame, metres, radians).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pinocchio as pin

from excav_gym.config import JOINT_NAMES, RobotConfig
from excav_gym.planar_arm import ArmPoint, PlanarArm
from excav_gym.robot_model import FLANGE_FRAME, HEEL_FRAME, TIP_FRAME, urdf_path

# Points of the arm (besides the bucket) that must stay above the terrain, with the
# clearance radius (m) of the link body around them.
CLEARANCE_FRAMES: dict[str, tuple[str, int, float]] = {
    "elbow": ("forearm_link", 1, 0.06),
    "wrist_1": ("wrist_1_link", 2, 0.05),
    "wrist_3": ("wrist_3_link", 3, 0.045),
    "flange": (FLANGE_FRAME, 3, 0.04),
}


class Kinematics:
    """Pinocchio model of the robot; batched FK and Jacobians over ``q [N, 6]`` or ``[N, 4]``."""

    def __init__(self, robot: RobotConfig | None = None) -> None:
        self.robot = robot or RobotConfig()
        self.urdf = urdf_path(self.robot.bucket)
        self.model = pin.buildModelFromUrdf(self.urdf)
        self.data = self.model.createData()
        names = [self.model.names[i] for i in range(1, self.model.njoints)]
        if tuple(names) != JOINT_NAMES:
            raise ValueError(f"URDF joints {names} differ from the expected {JOINT_NAMES}")
        self._fid = {
            n: self.model.getFrameId(n)
            for n in (TIP_FRAME, HEEL_FRAME, *(v[0] for v in CLEARANCE_FRAMES.values()))
        }

    def _full(self, q: np.ndarray) -> np.ndarray:
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if q.shape[-1] == 4:
            q = self.robot.full_q(q)
        if q.shape[-1] != 6:
            raise ValueError(f"joint vectors must have 4 or 6 entries, got shape {q.shape}")
        return q

    def frame_positions(self, q: np.ndarray, frames: tuple[str, ...]) -> np.ndarray:
        """World positions ``[N, len(frames), 3]`` of named frames (full Pinocchio FK)."""
        q = self._full(q)
        out = np.empty((q.shape[0], len(frames), 3))
        ids = [self.model.getFrameId(f) for f in frames]
        for i, qi in enumerate(q):
            pin.forwardKinematics(self.model, self.data, qi)
            for j, fid in enumerate(ids):
                out[i, j] = pin.updateFramePlacement(self.model, self.data, fid).translation
        return out

    def tip_heel(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World bucket tip and heel ``[N, 3]`` each."""
        p = self.frame_positions(q, (TIP_FRAME, HEEL_FRAME))
        return p[:, 0], p[:, 1]

    def heading(self, q: np.ndarray) -> np.ndarray:
        """World unit heading (heel -> tip) ``[N, 3]``."""
        tip, heel = self.tip_heel(q)
        d = tip - heel
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def tip_jacobian(self, q: np.ndarray) -> np.ndarray:
        """World tip-position Jacobian ``[N, 3, 4]`` w.r.t. the four active joints."""
        q = self._full(q)
        out = np.empty((q.shape[0], 3, 4))
        fid = self._fid[TIP_FRAME]
        for i, qi in enumerate(q):
            pin.computeJointJacobians(self.model, self.data, qi)
            pin.updateFramePlacements(self.model, self.data)
            jac = pin.getFrameJacobian(
                self.model, self.data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )
            out[i] = jac[:3, :4]
        return out

    def planar_arm(self) -> PlanarArm:
        """Extract the closed-form planar chain (checked against this model in the tests)."""
        zero = np.zeros((1, 4))
        joints = self.frame_positions(zero, ("upper_arm_link", "forearm_link", "wrist_1_link"))[0]
        j2, j3, j4 = joints
        origin_of = {1: j2, 2: j3, 3: j4}

        def point(name: str, frame: str, link: int, radius: float) -> ArmPoint:
            p = self.frame_positions(zero, (frame,))[0, 0]
            return ArmPoint(name, link, tuple(float(x) for x in p - origin_of[link]), radius)

        r = self.robot
        return PlanarArm(
            j2=tuple(float(x) for x in j2),
            a2=tuple(float(x) for x in j3 - j2),
            a3=tuple(float(x) for x in j4 - j3),
            tip=point("tip", TIP_FRAME, 3, 0.0),
            heel=point("heel", HEEL_FRAME, 3, 0.0),
            points=tuple(point(n, f, k, rad) for n, (f, k, rad) in CLEARANCE_FRAMES.items()),
            position_lower=r.position_lower,
            position_upper=r.position_upper,
        )


@lru_cache(maxsize=8)
def load_kinematics(robot: RobotConfig | None = None) -> Kinematics:
    """Cached :class:`Kinematics` per robot configuration."""
    return Kinematics(robot)


@lru_cache(maxsize=8)
def load_arm(robot: RobotConfig | None = None) -> PlanarArm:
    """Cached closed-form planar arm per robot configuration."""
    return load_kinematics(robot).planar_arm()
