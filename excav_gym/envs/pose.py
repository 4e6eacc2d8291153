"""The bucket pose for one configuration, in plain floats (the environment's hot path).

:class:`Poser` evaluates the closed-form chain of :class:`~excav_gym.planar_arm.PlanarArm`
(same constants, same formulas: ``P = J2 + Ry(q2)[a2 + Ry(q3)[a3 + Ry(q4) c]]`` in the
pan frame, rotated by the swing) for a single joint vector with ``math`` instead of
batched numpy: a few microseconds instead of a few hundred. The plane -> world transforms
are :class:`~excav_gym.plane.DigPlane`'s plain-float forms. The tests check it against
``PlanarArm`` to rounding. World frame (docs/design.md section 1), metres, radians.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from excav_gym.planar_arm import PlanarArm
from excav_gym.plane import DigPlane


def _rot(vx: float, vz: float, c: float, s: float) -> tuple[float, float]:
    """Rotation about ``+y`` of ``(x, z)`` by the angle with cosine ``c``, sine ``s``."""
    return c * vx + s * vz, -s * vx + c * vz


class Pose(NamedTuple):
    """The bucket and the arm's clearance points for one configuration.

    In-plane ``(r, z)``: ``tip``, ``heel``, ``tip_velocity`` (m/s, the in-plane part),
    ``heading`` (unit ``(h_r, h_z)``) and ``heading_angle`` (rad, unwrapped). World:
    ``tip_world``, ``heel_world``, ``tip_velocity_world`` (includes the swing),
    ``points_world`` (the clearance points, with ``radii``). ``normal`` is the digging
    plane's unit normal ``(nx, ny, 0)`` (DigPlane.normal), ``swing`` its angle.
    """

    tip: tuple[float, float]
    heel: tuple[float, float]
    heading: tuple[float, float]
    heading_angle: float
    tip_velocity: tuple[float, float]
    tip_world: tuple[float, float, float]
    heel_world: tuple[float, float, float]
    tip_velocity_world: tuple[float, float, float]
    points_world: tuple[tuple[float, float, float], ...]
    normal: tuple[float, float, float]
    swing: float


class Poser:
    """Single-configuration forward kinematics and tip velocity of a :class:`PlanarArm`."""

    def __init__(self, arm: PlanarArm) -> None:
        self.arm = arm
        self._j2 = (arm.j2[0], arm.j2[2])
        self._a2 = (arm.a2[0], arm.a2[2])
        self._a3 = (arm.a3[0], arm.a3[2])
        self._tip = (arm.tip.c[0], arm.tip.c[2])
        self._heel = (arm.heel.c[0], arm.heel.c[2])
        self._offset = arm.heading_offset
        self._tip_off = arm.offset
        self._heel_off = arm.point_offset(arm.heel)
        self._points = tuple((p.link, p.c[0], p.c[2], arm.point_offset(p)) for p in arm.points)
        self.radii = tuple(p.radius for p in arm.points)
        self.names = tuple(p.name for p in arm.points)

    def lowest_clearance(self, pose: Pose, height) -> tuple[float, int]:
        """``(c, k)``: the smallest height ``c`` (m) of an arm point's body (its centre minus
        its radius) above the surface ``height(x, y)`` (world, m), and that point's index
        ``k``. The one definition of the arm's clearance (the env's test, the start check,
        the shield's ``clear`` row)."""
        low, k = math.inf, -1
        for i, ((x, y, z), rad) in enumerate(zip(pose.points_world, self.radii, strict=True)):
            c = z - rad - height(x, y)
            if c < low:
                low, k = c, i
        return low, k

    def pose(self, q: tuple[float, ...], qd: tuple[float, ...]) -> Pose:
        """The pose for active joints ``q`` (4, rad) and velocities ``qd`` (4, rad/s)."""
        q1, q2, q3, q4 = float(q[0]), float(q[1]), float(q[2]), float(q[3])
        w1, w2, w3, w4 = float(qd[0]), float(qd[1]), float(qd[2]), float(qd[3])
        c2, s2 = math.cos(q2), math.sin(q2)
        t23 = q2 + q3
        c23, s23 = math.cos(t23), math.sin(t23)
        t234 = t23 + q4
        c234, s234 = math.cos(t234), math.sin(t234)
        j2x, j2z = self._j2
        dx, dz = _rot(self._a2[0], self._a2[1], c2, s2)
        j3x, j3z = j2x + dx, j2z + dz
        dx, dz = _rot(self._a3[0], self._a3[1], c23, s23)
        j4x, j4z = j3x + dx, j3z + dz
        dx, dz = _rot(self._tip[0], self._tip[1], c234, s234)
        tr, tz = j4x + dx, j4z + dz
        dx, dz = _rot(self._heel[0], self._heel[1], c234, s234)
        hr, hz = j4x + dx, j4z + dz
        # in-plane tip velocity: sum over joints k of perp(tip - J_k) * qd_k, perp(u) = (u_z, -u_x)
        vr = (tz - j2z) * w2 + (tz - j3z) * w3 + (tz - j4z) * w4
        vz = -(tr - j2x) * w2 - (tr - j3x) * w3 - (tr - j4x) * w4
        ang = self._offset - t234
        c1, s1 = math.cos(q1), math.sin(q1)
        xy = DigPlane.xy_cs
        tx, ty = xy(c1, s1, tr, self._tip_off)
        heel_w = (*xy(c1, s1, hr, self._heel_off), hz)
        # the in-plane velocity in the world plus the swing's: w1 z x tip
        vx, vy = DigPlane.vec_xy_cs(c1, s1, vr)
        v_w = (vx - w1 * ty, vy + w1 * tx, vz)
        pts = []
        for link, cx, cz, off in self._points:
            if link == 1:
                ox, oz, (px, pz) = j2x, j2z, _rot(cx, cz, c2, s2)
            elif link == 2:
                ox, oz, (px, pz) = j3x, j3z, _rot(cx, cz, c23, s23)
            else:
                ox, oz, (px, pz) = j4x, j4z, _rot(cx, cz, c234, s234)
            pts.append((*xy(c1, s1, ox + px, off), oz + pz))
        return Pose(
            tip=(tr, tz),
            heel=(hr, hz),
            heading=(math.cos(ang), math.sin(ang)),
            heading_angle=ang,
            tip_velocity=(vr, vz),
            tip_world=(tx, ty, tz),
            heel_world=heel_w,
            tip_velocity_world=v_w,
            points_world=tuple(pts),
            normal=(*DigPlane.normal_cs(c1, s1), 0.0),
            swing=q1,
        )
