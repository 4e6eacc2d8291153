"""The PyBullet side of the environment: the one module that imports ``pybullet``.

:class:`BulletSim` owns one physics client (``DIRECT``, or ``GUI`` on request) with the
UR5 + bucket loaded once (fixed base) and the terrain as one ``GEOM_HEIGHTFIELD`` created
once on a fixed grid with a fixed height range. It answers named questions
(:meth:`joint_states`, :meth:`arm_terrain_contacts`, :meth:`terrain_heights_at`) and
takes named commands (:meth:`reset_joints`, :meth:`set_joint_velocities`,
:meth:`apply_bucket_force`, :meth:`set_bucket_payload`, :meth:`set_terrain`,
:meth:`step`, :meth:`render_rgb`). Frames: the world frame is the UR5 base frame
(docs/design.md section 1), metres, radians, seconds, kilograms, newtons.

Physics: fixed 240 Hz time step, deterministic pair ordering, the four active joints in
``VELOCITY_CONTROL`` with the URDF's effort limits, ``wrist_2``/``wrist_3`` held at the
robot configuration's fixed values by a stiff position servo. No robot link collides
with the terrain in the physics: the soil model (``excav_gym.soil``) is the bucket-soil
interaction, its resistance applied here as an external force every substep, and an arm
link touching the terrain ends an episode, so :meth:`arm_terrain_contacts` finds such
contacts with closest-point queries on demand (on the links that
:meth:`links_near_terrain` cannot rule out) instead of in every substep. Collision pairs
between the arm and the 16k-triangle heightfield would otherwise cost ~60 us per substep
even without contact.

Rendering uses a copy of the URDF whose visual STL meshes have their facet normals
computed (:func:`excav_gym.bullet_assets.visual_urdf`); the collision geometry is the
URDF's.

Heightfield: PyBullet centres a heightfield on the midpoint of the grid in ``x``/``y``
and on the midpoint of its minimum and maximum height in ``z``, with those extremes
fixed when the shape is created. The shape is therefore created with a fixed range
``height_range = (lo, hi)`` (one node at ``lo``, the rest at ``hi``) and immediately
overwritten in place (``replaceHeightfieldIndex``), and the body is placed at
``(x_mid, y_mid, (lo + hi) / 2)``: world heights then equal the numpy heights at every
node (float32 rounding) and along the cell edges; inside a cell PyBullet's two triangles
differ from the bilinear surface by at most the cell's twist. Heights are clipped into
the range. The node ``heights[i, j]`` is the PyBullet data element ``i + j * nx``.

Pickling stores the construction arguments and the mutable state (joints, terrain,
payload, commands) and rebuilds a ``DIRECT`` client on unpickling.
"""

from __future__ import annotations

import contextlib
import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from excav_gym.quiet import silenced as _silenced

with _silenced():
    import pybullet
    from pybullet_utils.bullet_client import BulletClient

from excav_gym.bullet_assets import visual_urdf
from excav_gym.config import ACTIVE_JOINTS, JOINT_NAMES, RobotConfig
from excav_gym.robot_model import BUCKET_LINK, HEEL_FRAME, TIP_FRAME, urdf_path
from excav_gym.terrain import HEIGHT_RANGE, GridSpec

TIME_STEP: float = 1.0 / 240.0
"""Physics time step (s)."""

_FIXED_JOINT_FORCE = 500.0  # N m: the wrist_2 / wrist_3 hold (stiff, well above soil loads)
_IGNORED_LINKS = (BUCKET_LINK, TIP_FRAME, HEEL_FRAME)
_TERRAIN_GROUP = 1 << 5  # collision group bit of the terrain (ray tests filter on it)


@dataclass(frozen=True)
class TerrainGrid:
    """The heightfield's fixed grid: ``shape = (nx, ny)`` nodes, ``origin`` (m) of node
    ``[0, 0]``, cell ``resolution`` (m) and the fixed ``height_range = (lo, hi)`` (m)."""

    shape: tuple[int, int]
    origin: tuple[float, float]
    resolution: float
    height_range: tuple[float, float] = HEIGHT_RANGE

    def __post_init__(self) -> None:
        nx, ny = self.shape
        if nx < 2 or ny < 2:
            raise ValueError(f"terrain grid shape={self.shape!r} is invalid: at least 2 x 2 nodes")
        if not self.resolution > 0:
            raise ValueError(f"terrain grid resolution={self.resolution!r} must be > 0 m")
        lo, hi = self.height_range
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(
                f"terrain grid height_range={self.height_range!r} is invalid: finite (lo, hi), lo < hi"
            )

    @classmethod
    def of(cls, spec: GridSpec, height_range: tuple[float, float] | None = None) -> TerrainGrid:
        """The heightfield grid of the terrain grid ``spec`` (height range: the default)."""
        if height_range is None:
            return cls(spec.shape, spec.origin, spec.resolution)
        return cls(spec.shape, spec.origin, spec.resolution, height_range)

    @property
    def centre(self) -> tuple[float, float, float]:
        """World position of the heightfield body (m)."""
        nx, ny = self.shape
        lo, hi = self.height_range
        return (
            self.origin[0] + 0.5 * (nx - 1) * self.resolution,
            self.origin[1] + 0.5 * (ny - 1) * self.resolution,
            0.5 * (lo + hi),
        )


@dataclass(frozen=True)
class Camera:
    """A look-at camera: ``target`` (m, world), ``distance`` (m), ``yaw``/``pitch`` (deg,
    PyBullet's convention), vertical field of view ``fov`` (deg)."""

    target: tuple[float, float, float] = (0.5, 0.11, 0.12)
    distance: float = 1.1
    yaw: float = 0.0
    pitch: float = -18.0
    fov: float = 50.0
    near: float = 0.02
    far: float = 5.0


class BulletSim:
    """One PyBullet world with the UR5 + bucket and a heightfield terrain.

    ``robot`` gives the bucket (hence the URDF) and the fixed wrist values; the active
    joints' effort limits come from the URDF, the fixed wrists are held by a 500 N m
    servo (they model locked joints). ``grid`` fixes the heightfield. ``gui=True`` opens
    the PyBullet GUI (never in tests). ``solver_iterations`` sets ``numSolverIterations``.
    """

    def __init__(
        self,
        robot: RobotConfig,
        grid: TerrainGrid,
        *,
        gui: bool = False,
        solver_iterations: int = 20,
    ) -> None:
        self.robot = robot
        self.grid = grid
        self.gui = bool(gui)
        self.solver_iterations = int(solver_iterations)
        self._client: BulletClient | None = None
        self._build()

    # ----------------------------------------------------------------- construction
    def _build(self) -> None:
        mode = pybullet.GUI if self.gui else pybullet.DIRECT
        with _silenced() if mode == pybullet.DIRECT else contextlib.nullcontext():
            c = BulletClient(connection_mode=mode)
        self._client = c
        # hot calls bound once (BulletClient.__getattr__ builds a partial on every access)
        cid = c._client
        self._step_fn = functools.partial(pybullet.stepSimulation, physicsClientId=cid)
        self._force_fn = functools.partial(pybullet.applyExternalForce, physicsClientId=cid)
        self._states_fn = functools.partial(pybullet.getJointStates, physicsClientId=cid)
        self._motor_fn = functools.partial(pybullet.setJointMotorControlArray, physicsClientId=cid)
        self._aabb_fn = functools.partial(pybullet.getAABB, physicsClientId=cid)
        c.resetSimulation()
        c.setTimeStep(TIME_STEP)
        c.setGravity(0.0, 0.0, -9.81)
        c.setPhysicsEngineParameter(
            deterministicOverlappingPairs=1, numSolverIterations=self.solver_iterations
        )
        if self.gui:
            c.configureDebugVisualizer(pybullet.COV_ENABLE_GUI, 0)
        self.robot_id = c.loadURDF(visual_urdf(urdf_path(self.robot.bucket)), useFixedBase=True)
        self._link_names: dict[int, str] = {-1: "base_link"}
        self._joint_index: dict[str, int] = {}
        forces = {}
        for j in range(c.getNumJoints(self.robot_id)):
            info = c.getJointInfo(self.robot_id, j)
            name, link = info[1].decode(), info[12].decode()
            self._joint_index[name] = j
            self._link_names[j] = link
            forces[name] = float(info[10])
        self.joints = tuple(self._joint_index[n] for n in JOINT_NAMES)
        self.active = tuple(self.joints[i] for i in ACTIVE_JOINTS)
        self.fixed = tuple(j for j in self.joints if j not in self.active)
        self.active_forces = [forces[JOINT_NAMES[i]] for i in ACTIVE_JOINTS]
        self.bucket_link = next(k for k, v in self._link_names.items() if v == BUCKET_LINK)
        self._contact_links = tuple(
            k
            for k, v in sorted(self._link_names.items())
            if k >= 0 and v not in _IGNORED_LINKS and c.getCollisionShapeData(self.robot_id, k)
        )
        self._bucket_mass = float(c.getDynamicsInfo(self.robot_id, self.bucket_link)[0])
        # every joint starts with its default motor off; the active ones get velocity
        # control, the fixed wrists a stiff position hold
        c.setJointMotorControlArray(
            self.robot_id,
            list(self.joints),
            pybullet.VELOCITY_CONTROL,
            targetVelocities=[0.0] * 6,
            forces=[0.0] * 6,
        )
        self._fixed_q = [self.robot.wrist_2, self.robot.wrist_3]
        self._hold_fixed()
        self._command = np.zeros(4)
        self._force: tuple[list[float], list[float]] | None = None
        self._payload = 0.0
        self._create_terrain()
        self.reset_joints(self.robot.full_q([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2]))

    def _hold_fixed(self) -> None:
        self.client.setJointMotorControlArray(
            self.robot_id,
            list(self.fixed),
            pybullet.POSITION_CONTROL,
            targetPositions=self._fixed_q,
            targetVelocities=[0.0, 0.0],
            forces=[_FIXED_JOINT_FORCE] * 2,
            positionGains=[1.0, 1.0],
            velocityGains=[1.0, 1.0],
        )

    def _create_terrain(self) -> None:
        c, g = self.client, self.grid
        nx, ny = g.shape
        lo, hi = g.height_range
        data = np.full(nx * ny, hi)
        data[0] = lo
        self._hf_args = {
            "shapeType": pybullet.GEOM_HEIGHTFIELD,
            "meshScale": [g.resolution, g.resolution, 1.0],
            "numHeightfieldRows": nx,
            "numHeightfieldColumns": ny,
        }
        self.terrain_shape = c.createCollisionShape(heightfieldData=data.tolist(), **self._hf_args)
        self.terrain_id = c.createMultiBody(0, self.terrain_shape, basePosition=list(g.centre))
        c.changeVisualShape(self.terrain_id, -1, rgbaColor=[0.55, 0.42, 0.28, 1.0])
        # the terrain is in its own collision group and collides with nothing: the soil
        # model is the bucket's contact, and an arm link touching the terrain ends the
        # episode, found by ``arm_terrain_contacts`` (closest-point queries)
        for link in range(-1, c.getNumJoints(self.robot_id)):
            c.setCollisionFilterPair(self.robot_id, self.terrain_id, link, -1, 0)
        c.setCollisionFilterGroupMask(self.terrain_id, -1, _TERRAIN_GROUP, -1)
        self._terrain = np.full((nx, ny), 0.5 * (lo + hi))
        self.set_terrain(self._terrain)

    @property
    def client(self) -> BulletClient:
        if self._client is None:
            raise RuntimeError("the PyBullet client is closed")
        return self._client

    @property
    def closed(self) -> bool:
        return self._client is None

    # ----------------------------------------------------------------- robot
    def reset_joints(self, q: Any, qd: Any | None = None) -> None:
        """Teleport the joints to ``q`` (6 values, URDF order, or the 4 active ones with
        the fixed wrists appended) with velocities ``qd`` (default zero); commands stop.
        The wrist hold keeps its target, the robot configuration's fixed values."""
        q = np.asarray(q, dtype=float)
        if q.shape == (4,):
            q = self.robot.full_q(q)
        if q.shape != (6,):
            raise ValueError(f"q has shape {q.shape}: 4 or 6 joint values are required")
        qd = np.zeros(6) if qd is None else np.asarray(qd, dtype=float)
        if qd.shape == (4,):
            qd = np.concatenate([qd, np.zeros(2)])
        c = self.client
        for j, qi, vi in zip(self.joints, q, qd, strict=True):
            c.resetJointState(self.robot_id, j, float(qi), float(vi))
        self.set_joint_velocities(np.zeros(4))
        self._force = None

    def set_joint_velocities(self, qd: Any) -> None:
        """Velocity targets (rad/s) of the four active joints, held until changed."""
        qd = np.asarray(qd, dtype=float)
        if self._client is None:
            raise RuntimeError("the PyBullet client is closed")
        self._command = qd.copy()
        self._motor_fn(
            self.robot_id,
            self.active,
            pybullet.VELOCITY_CONTROL,
            targetVelocities=qd.tolist(),
            forces=self.active_forces,
        )

    def apply_bucket_force(self, force_world: Any, point_world: Any) -> None:
        """Apply ``force_world`` (N) at ``point_world`` (m) on the bucket in every substep
        of the following :meth:`step` calls, until replaced (``None`` or zero clears it)."""
        if force_world is None:
            self._force = None
            return
        f = [float(v) for v in force_world]
        if not any(f):
            self._force = None
            return
        self._force = (f, [float(v) for v in point_world])

    def set_bucket_payload(self, mass: float) -> None:
        """Load the bucket link with ``mass`` kg of held soil (bucket mass + soil)."""
        mass = max(float(mass), 0.0)
        if abs(mass - self._payload) <= 1e-9:
            return
        self._payload = mass
        self.client.changeDynamics(self.robot_id, self.bucket_link, mass=self._bucket_mass + mass)

    @property
    def payload(self) -> float:
        return self._payload

    def step(self, substeps: int = 1) -> None:
        """Advance ``substeps`` physics steps of :data:`TIME_STEP`."""
        if self._client is None:
            raise RuntimeError("the PyBullet client is closed")
        step = self._step_fn
        if self._force is None:
            for _ in range(substeps):
                step()
            return
        f, p = self._force
        apply = self._force_fn
        rid, link, frame = self.robot_id, self.bucket_link, pybullet.WORLD_FRAME
        for _ in range(substeps):
            apply(rid, link, f, p, frame)
            step()

    def joint_states(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions (rad) and velocities (rad/s) of the six joints, ``([6], [6])``."""
        if self._client is None:
            raise RuntimeError("the PyBullet client is closed")
        states = self._states_fn(self.robot_id, self.joints)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def link_position(self, name: str) -> np.ndarray:
        """World position (m) of the link ``name`` (e.g. ``bucket_tip``), from PyBullet."""
        idx = next((k for k, v in self._link_names.items() if v == name), None)
        if idx is None or idx < 0:
            raise ValueError(f"unknown link {name!r}; links: {sorted(self._link_names.values())}")
        return np.array(self.client.getLinkState(self.robot_id, idx, computeForwardKinematics=1)[4])

    def link_boxes(self, links=None) -> dict[int, tuple]:
        """Grid index boxes under the bounding boxes of ``links`` (default: every arm link
        but the bucket): ``{link: (i0, i1, j0, j1, z_min)}``, half-open, clipped to the
        grid, with the bounding box's lowest ``z`` (m)."""
        if self._client is None:
            raise RuntimeError("the PyBullet client is closed")
        g = self.grid
        x0, y0 = g.origin
        inv = 1.0 / g.resolution
        nx, ny = g.shape
        aabb, rid = self._aabb_fn, self.robot_id
        out = {}
        for k in self._contact_links if links is None else links:
            (ax, ay, az), (bx, by, _) = aabb(rid, k)
            i0 = max(math.floor((ax - x0) * inv), 0)
            i1 = min(math.ceil((bx - x0) * inv) + 1, nx)
            j0 = max(math.floor((ay - y0) * inv), 0)
            j1 = min(math.ceil((by - y0) * inv) + 1, ny)
            out[k] = (i0, i1, j0, j1, az)
        return out

    def links_near_terrain(
        self, heights: Any | None = None, margin: float = 0.0
    ) -> dict[int, tuple[int, int, int, int]]:
        """The arm links (bucket excluded) whose bounding box reaches below the highest
        terrain node under it plus ``margin`` (m), the only ones that can touch, with the
        grid boxes under them: ``{link: (i0, i1, j0, j1)}``.

        ``heights [nx, ny]`` (default: the heightfield's) is the terrain to test against,
        e.g. soil heights not yet written into the heightfield.
        """
        h = self._terrain if heights is None else heights
        near = {}
        for k, (i0, i1, j0, j1, z) in self.link_boxes().items():
            if i0 < i1 and j0 < j1 and z <= float(h[i0:i1, j0:j1].max()) + margin:
                near[k] = (i0, i1, j0, j1)
        return near

    def arm_terrain_contacts(self, margin: float = 0.0, links=None) -> tuple[str, ...]:
        """Names (sorted) of the arm links other than the bucket and its frames that touch
        the heightfield (closer than ``margin`` m), by PyBullet closest-point queries.

        ``links`` (link indices) restricts the query (default: :meth:`links_near_terrain`).
        """
        c, rid, tid = self.client, self.robot_id, self.terrain_id
        if links is None:
            links = self.links_near_terrain(margin=margin)
        names = [
            self._link_names[k] for k in links if c.getClosestPoints(rid, tid, margin, linkIndexA=k)
        ]
        return tuple(sorted(names))

    def link_distances(
        self, names: tuple[str, ...], max_distance: float = 1.0
    ) -> dict[str, tuple[float, np.ndarray | None, np.ndarray | None]]:
        """For each named link: its smallest distance (m) to the heightfield, the closest
        point on the link and the contact normal on the terrain (world frame), by PyBullet
        closest points; ``(max_distance, None, None)`` where nothing is nearer than that."""
        c, rid, tid = self.client, self.robot_id, self.terrain_id
        index = {v: k for k, v in self._link_names.items()}
        unknown = [n for n in names if n not in index]
        if unknown:
            raise ValueError(f"unknown link {unknown[0]!r}; links: {sorted(index)}")
        out = {}
        for n in names:
            pts = c.getClosestPoints(rid, tid, max_distance, linkIndexA=index[n])
            if not pts:
                out[n] = (max_distance, None, None)
                continue
            best = min(pts, key=lambda pt: pt[8])
            out[n] = (float(best[8]), np.array(best[5]), np.array(best[7]))
        return out

    # ----------------------------------------------------------------- terrain
    def set_terrain(self, heights: Any) -> None:
        """Write ``heights [nx, ny]`` (m, world z) into the heightfield, clipped to the
        grid's height range (in place; the shape is never recreated)."""
        h = np.asarray(heights, dtype=float)
        if h.shape != self.grid.shape:
            raise ValueError(
                f"heights has shape {h.shape}: the heightfield grid is {self.grid.shape}"
            )
        lo, hi = self.grid.height_range
        h = np.clip(h, lo, hi)
        self._terrain = h.copy()
        self.client.createCollisionShape(
            heightfieldData=h.T.ravel().tolist(),
            replaceHeightfieldIndex=self.terrain_shape,
            **self._hf_args,
        )

    @property
    def terrain(self) -> np.ndarray:
        """The heights last written (clipped), ``[nx, ny]`` (m); a copy."""
        return self._terrain.copy()

    def terrain_heights_at(self, xy: Any) -> np.ndarray:
        """PyBullet's terrain height (m) at world points ``xy [k, 2]`` by vertical ray
        tests that see the terrain only; ``nan`` where a ray misses it."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        lo, hi = self.grid.height_range
        top = [[float(x), float(y), hi + 1.0] for x, y in xy]
        bottom = [[float(x), float(y), lo - 1.0] for x, y in xy]
        hits = self.client.rayTestBatch(top, bottom, collisionFilterMask=_TERRAIN_GROUP)
        return np.array([h[3][2] if h[0] == self.terrain_id else np.nan for h in hits])

    # ----------------------------------------------------------------- rendering
    def render_rgb(self, width: int = 320, height: int = 240, camera: Camera | None = None):
        """An RGB image ``[height, width, 3]`` uint8 with the TinyRenderer (headless)."""
        cam = camera or Camera()
        c = self.client
        view = c.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=list(cam.target),
            distance=cam.distance,
            yaw=cam.yaw,
            pitch=cam.pitch,
            roll=0.0,
            upAxisIndex=2,
        )
        proj = c.computeProjectionMatrixFOV(cam.fov, width / height, cam.near, cam.far)
        img = c.getCameraImage(
            int(width),
            int(height),
            viewMatrix=view,
            projectionMatrix=proj,
            renderer=pybullet.ER_TINY_RENDERER,
            flags=pybullet.ER_NO_SEGMENTATION_MASK,
        )
        rgba = np.asarray(img[2], dtype=np.uint8).reshape(int(height), int(width), 4)
        return np.ascontiguousarray(rgba[..., :3])

    # ----------------------------------------------------------------- lifecycle
    def close(self) -> None:
        """Disconnect; safe to call more than once."""
        c, self._client = self._client, None
        if c is not None:
            try:
                c.disconnect()
            except pybullet.error:
                pass

    def __del__(self) -> None:  # pragma: no cover - interpreter shutdown order varies
        try:
            self.close()
        except Exception:
            pass

    def __getstate__(self) -> dict[str, Any]:
        state: dict[str, Any] = {
            "robot": self.robot,
            "grid": self.grid,
            "solver_iterations": self.solver_iterations,
            "closed": self.closed,
        }
        if not self.closed:
            q, qd = self.joint_states()
            state.update(
                q=q,
                qd=qd,
                terrain=self._terrain,
                command=self._command,
                force=self._force,
                payload=self._payload,
            )
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.robot = state["robot"]
        self.grid = state["grid"]
        self.gui = False
        self.solver_iterations = state["solver_iterations"]
        self._client = None
        self._build()
        if state["closed"]:
            self.close()
            return
        self.set_terrain(state["terrain"])
        self.reset_joints(state["q"], state["qd"])
        self.set_joint_velocities(state["command"])
        self._force = state["force"]
        self.set_bucket_payload(state["payload"])
