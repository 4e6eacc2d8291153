"""Closed-form, batched kinematics of the UR5 + bucket as a planar chain (pure numpy).

With ``wrist_2``/``wrist_3`` fixed, boom, stick and bucket joints all turn about the same
lateral axis, so every point of the arm moves in a vertical plane rotated by the swing
``q1``. In the *pan frame* (world turned by ``-q1`` about ``z``) a point ``P`` fixed to
link ``k`` is::

    P = J2 + Ry(q2) [a2 + Ry(q3) [a3 + Ry(q4) c]]     (k = 4: wrist and bucket)

with ``Ry`` the rotation about ``+y`` (clockwise in the ``(r, z)`` view). The constant
vectors are read off the URDF by :mod:`excav_gym.kinematics` (Pinocchio), which also
checks this module against full forward kinematics. All arrays are batched over a leading
axis; joint vectors have the 4 active joints ``(swing, boom, stick, bucket)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from excav_gym.pairs import stack2
from excav_gym.plane import DigPlane

LINKS = {"upper_arm": 1, "forearm": 2, "wrist": 3}
"""Link index of a point: after which active joint (0-based: 1 boom, 2 stick, 3 bucket)."""


def _rot_xz(v: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Rotate ``(x, z)`` pairs ``v [..., 2]`` (or one constant pair ``[2]``) about ``+y`` by
    ``theta [...]``."""
    c, s = np.cos(theta), np.sin(theta)
    return stack2(c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1])


def _perp(v: np.ndarray) -> np.ndarray:
    """d/dtheta of a rotation about +y applied to ``(x, z)``: ``(z, -x)``."""
    return stack2(v[..., 1], -v[..., 0])


@dataclass(frozen=True)
class ArmPoint:
    """A point fixed to link ``link`` (1, 2 or 3), offset ``c`` ([x, y, z], m) in the pan
    frame at zero joint angles, measured from that link's joint; ``radius`` (m) is the
    clearance it needs from the terrain."""

    name: str
    link: int
    c: tuple[float, float, float]
    radius: float = 0.0


@dataclass(frozen=True)
class PlanarArm:
    """The planar chain: joint positions at zero angles (pan frame) and named points."""

    j2: tuple[float, float, float]
    a2: tuple[float, float, float]
    a3: tuple[float, float, float]
    tip: ArmPoint
    heel: ArmPoint
    points: tuple[ArmPoint, ...]
    position_lower: tuple[float, ...]
    position_upper: tuple[float, ...]

    # ------------------------------------------------------------------ geometry
    @property
    def offset(self) -> float:
        """Lateral offset (m) of the bucket tip's digging plane from the base axis."""
        return self.point_offset(self.tip)

    def point_offset(self, point: ArmPoint) -> float:
        """Lateral offset (m) of the plane in which ``point`` moves, from the base axis."""
        off = self.j2[1] + point.c[1]
        off += (self.a2[1] if point.link >= 2 else 0.0) + (self.a3[1] if point.link >= 3 else 0.0)
        return float(off)

    @property
    def heading_offset(self) -> float:
        """Heading angle (rad, in the digging plane) at boom+stick+bucket angles = 0."""
        d = np.subtract(self.tip.c, self.heel.c)
        return float(np.arctan2(d[2], d[0]))

    def _xz(self, v: tuple[float, float, float]) -> np.ndarray:
        return np.array([v[0], v[2]])

    def point_rz(self, q: np.ndarray, point: ArmPoint) -> np.ndarray:
        """In-plane ``(r, z)`` of ``point`` for active-joint vectors ``q [..., 4]``."""
        q = np.asarray(q, dtype=float)
        pts = self._chain(q, point)
        return pts[-1]

    def _chain(self, q: np.ndarray, point: ArmPoint) -> list[np.ndarray]:
        """Joint positions J2, J3, J4 (as needed) and the point, each ``[..., 2]``."""
        q2, q3, q4 = q[..., 1], q[..., 2], q[..., 3]
        j2 = np.broadcast_to(self._xz(self.j2), q.shape[:-1] + (2,))
        c = self._xz(point.c)
        if point.link == 1:
            return [j2, j2 + _rot_xz(c, q2)]
        j3 = j2 + _rot_xz(self._xz(self.a2), q2)
        if point.link == 2:
            return [j2, j3, j3 + _rot_xz(c, q2 + q3)]
        j4 = j3 + _rot_xz(self._xz(self.a3), q2 + q3)
        return [j2, j3, j4, j4 + _rot_xz(c, q2 + q3 + q4)]

    def point_rz_jacobian(self, q: np.ndarray, point: ArmPoint) -> tuple[np.ndarray, np.ndarray]:
        """``(r, z) [..., 2]`` of ``point`` and its Jacobian ``[..., 2, 4]`` w.r.t. ``q``.

        The swing column is zero: in-plane coordinates do not depend on the swing.
        """
        q = np.asarray(q, dtype=float)
        pts = self._chain(q, point)
        p = pts[-1]
        jac = np.zeros(q.shape[:-1] + (2, 4))
        for k, jk in enumerate(pts[:-1]):
            jac[..., :, k + 1] = _perp(p - jk)
        return p, jac

    def points_rz_jacobian(
        self, q: np.ndarray, points: tuple[ArmPoint, ...]
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(r, z) [P, ..., 2]`` of several points and Jacobians ``[P, ..., 2, 4]``.

        The chain (joint positions) is computed once for all points.
        """
        q = np.asarray(q, dtype=float)
        q2, q3, q4 = q[..., 1], q[..., 2], q[..., 3]
        j2 = np.broadcast_to(self._xz(self.j2), q.shape[:-1] + (2,))
        j3 = j2 + _rot_xz(self._xz(self.a2), q2)
        j4 = j3 + _rot_xz(self._xz(self.a3), q2 + q3)
        joints = (j2, j3, j4)
        angles = (q2, q2 + q3, q2 + q3 + q4)
        n_pts = len(points)
        ps = np.empty((n_pts,) + q.shape[:-1] + (2,))
        js = np.zeros((n_pts,) + q.shape[:-1] + (2, 4))
        for i, pt in enumerate(points):
            p = joints[pt.link - 1] + _rot_xz(self._xz(pt.c), angles[pt.link - 1])
            for k in range(pt.link):
                d = p - joints[k]
                js[i, ..., 0, k + 1] = d[..., 1]  # _perp(p - J_k) = (z, -x)
                js[i, ..., 1, k + 1] = -d[..., 0]
            ps[i] = p
        return ps, js

    def heading_angle(self, q: np.ndarray) -> np.ndarray:
        """Heading angle ``atan2(h_z, h_r)`` (rad, unwrapped: offset - (q2+q3+q4))."""
        q = np.asarray(q, dtype=float)
        return self.heading_offset - (q[..., 1] + q[..., 2] + q[..., 3])

    def heading(self, q: np.ndarray) -> np.ndarray:
        """Unit heading ``(h_r, h_z) [..., 2]`` in the digging plane."""
        a = self.heading_angle(q)
        return stack2(np.cos(a), np.sin(a))

    def tip_rz(self, q: np.ndarray) -> np.ndarray:
        """Bucket-tip ``(r, z)`` for ``q [..., 4]``."""
        return self.point_rz(q, self.tip)

    def plane(self, swing: float) -> DigPlane:
        """The digging plane of the bucket tip at swing ``swing``."""
        return DigPlane(swing=float(swing), offset=self.offset)

    def to_world(self, q: np.ndarray, rz: np.ndarray, offset: float) -> np.ndarray:
        """World ``[..., 3]`` of in-plane points ``rz`` on the plane of lateral ``offset`` (m)
        at swing ``q[..., 0]`` (:meth:`DigPlane.xy_cs`, batched over the swings)."""
        q1 = np.asarray(q, dtype=float)[..., 0]
        x, y = DigPlane.xy_cs(np.cos(q1), np.sin(q1), rz[..., 0], offset)
        return np.stack([x, y, rz[..., 1]], axis=-1)

    def point_world(self, q: np.ndarray, point: ArmPoint) -> np.ndarray:
        """World position ``[..., 3]`` of ``point``."""
        return self.to_world(q, self.point_rz(q, point), self.point_offset(point))

    def tip_world(self, q: np.ndarray) -> np.ndarray:
        return self.point_world(q, self.tip)

    def heel_world(self, q: np.ndarray) -> np.ndarray:
        return self.point_world(q, self.heel)

    def tip_world_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World tip ``[..., 3]`` and Jacobian ``[..., 3, 4]`` w.r.t. the active joints."""
        q = np.asarray(q, dtype=float)
        rz, jrz = self.point_rz_jacobian(q, self.tip)
        p = self.to_world(q, rz, self.offset)
        c, s = np.cos(q[..., 0]), np.sin(q[..., 0])
        jac = np.zeros(q.shape[:-1] + (3, 4))
        jac[..., 0, 0] = -p[..., 1]
        jac[..., 1, 0] = p[..., 0]
        jac[..., 0, 1:], jac[..., 1, 1:] = DigPlane.vec_xy_cs(
            c[..., None], s[..., None], jrz[..., 0, 1:]
        )
        jac[..., 2, 1:] = jrz[..., 1, 1:]
        return p, jac

    # ------------------------------------------------------------------ inverse kinematics
    def ik(
        self,
        r: float,
        z: float,
        heading: float,
        swing: float = 0.0,
        elbow_up: bool = True,
        near: np.ndarray | None = None,
    ) -> np.ndarray:
        """Active joints placing the tip at in-plane ``(r, z)`` with heading angle ``heading``.

        Closed form; ``elbow_up`` picks the branch. Each angle is shifted by a multiple of
        2 pi to lie closest to ``near`` (default: the middle of its limits) within the
        limits. Raises ``ValueError`` naming the target when it is out of reach or no
        wrapping fits the limits.
        """
        q3, rho = self.ik_closed_form(np.array([r, z]), np.asarray(heading, float), elbow_up)
        lo, hi = self.wrist_reach
        if not lo <= float(rho) <= hi:
            raise ValueError(
                f"IK target (r={r:.4f}, z={z:.4f}, heading={heading:.4f} rad) is out of reach: "
                f"wrist distance {float(rho):.4f} m, allowed [{lo:.4f}, {hi:.4f}] m"
            )
        q2, q3, q4 = (float(v) for v in q3)
        q = np.array([swing, q2, q3, q4], dtype=float)
        return self._wrap_into_limits(q, (r, z, heading), near)

    def ik_closed_form(
        self, rz: np.ndarray, heading: np.ndarray, elbow_up: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised closed-form IK core: boom, stick, bucket ``[..., 3]`` (not wrapped)
        for tip targets ``rz [..., 2]`` and heading angles ``heading [...]``, and the
        shoulder-wrist distance ``[...]`` (m); targets outside :attr:`wrist_reach` get
        clipped, meaningless angles."""
        rz = np.asarray(rz, dtype=float)
        q234 = self.heading_offset - np.asarray(heading, dtype=float)
        j4 = rz - _rot_xz(np.broadcast_to(self._xz(self.tip.c), rz.shape), q234)
        a2, a3 = self._xz(self.a2), self._xz(self.a3)
        l2, l3 = float(np.hypot(*a2)), float(np.hypot(*a3))
        d = j4 - self._xz(self.j2)
        rho = np.hypot(d[..., 0], d[..., 1])
        cos_b = (rho**2 - l2**2 - l3**2) / (2 * l2 * l3)
        # beta: relative angle of link 3 w.r.t. link 2 in the standard (ccw) sense.
        beta = np.arccos(np.clip(cos_b, -1.0, 1.0)) * (-1.0 if elbow_up else 1.0)
        gamma2 = np.arctan2(d[..., 1], d[..., 0]) - np.arctan2(
            l3 * np.sin(beta), l2 + l3 * np.cos(beta)
        )
        alpha2 = np.arctan2(a2[1], a2[0])
        alpha3 = np.arctan2(a3[1], a3[0])
        q2 = alpha2 - gamma2
        q3 = (alpha3 - alpha2) - beta
        return np.stack([q2, q3, q234 - q2 - q3], axis=-1), rho

    @property
    def wrist_reach(self) -> tuple[float, float]:
        """Reachable shoulder-to-wrist distances ``(min, max)`` (m)."""
        l2, l3 = float(np.hypot(*self._xz(self.a2))), float(np.hypot(*self._xz(self.a3)))
        return abs(l2 - l3), l2 + l3

    def _wrap_into_limits(
        self, q: np.ndarray, target: tuple[float, float, float], near: np.ndarray | None
    ) -> np.ndarray:
        lo, hi = np.asarray(self.position_lower), np.asarray(self.position_upper)
        ref = 0.5 * (lo + hi) if near is None else np.asarray(near, dtype=float)
        out = q.copy()
        for i in range(4):
            k = np.round((ref[i] - q[i]) / (2 * np.pi))
            cands = q[i] + 2 * np.pi * (k + np.array([0.0, -1.0, 1.0]))
            ok = cands[(cands >= lo[i] - 1e-9) & (cands <= hi[i] + 1e-9)]
            out[i] = ok[np.argmin(np.abs(ok - ref[i]))] if ok.size else cands[0]
            if not lo[i] - 1e-9 <= out[i] <= hi[i] + 1e-9:
                raise ValueError(
                    f"IK target (r={target[0]:.4f}, z={target[1]:.4f}, heading={target[2]:.4f}) "
                    f"needs joint {i} = {out[i]:.4f} rad, outside its limits [{lo[i]:.4f}, {hi[i]:.4f}]"
                )
        return out
