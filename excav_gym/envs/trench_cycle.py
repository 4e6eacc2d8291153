"""Dig cycles for the multi-cycle task: dig, lift, swing, dump, return (issue 14).

One :meth:`CycleRunner.run` is one excavation cycle on the current soil:

1. **approach** (kinematic) - from the ready pose to the start pose: the tip
   ``start_clearance`` m above the surface at the requested entry ``x`` on the swing-0
   digging plane, heading ``start_heading_deg``;
2. **dig** (PyBullet) - an inner :class:`~excav_gym.envs.dig_env.UR5DigEnv` is reset on
   the terrain *as it is now* (so the swept volume, ``K_bf``, the rules and "in the soil"
   are measured against the terrain at the start of this dig, as the paper re-measures
   the height map before every dig) and the executor digs: by default
   :class:`agents.expert.PlannerExpert` plans the dig with the one-stage planner for the
   requested ``K_bf`` and tracks it in PyBullet (approach line, planned path, lift out of
   the soil), exactly as in ``UR5Dig-v0``; or a learned ``UR5Dig-v0`` policy
   (``executor=``, :mod:`agents.dig_executor`);
   the inner episode ends when the bucket leaves the soil (or fails: joint limit,
   clearance, arm contact, time limit);
3. **lift, swing, dump, return** (kinematic) - joint-space straight lines at the joint
   velocity cap (trapezoidal profile, ``acceleration_limit``) through: lift (tip
   ``lift_height`` m up, bucket curled to ``carry_heading_deg``; pulled in where the arm
   cannot reach that high out there), carry (swing to
   ``dump_swing`` at radius ``dump_r``, ``dump_height`` m above the spoil heap), dump
   (heading turned on to ``dump_heading_deg``, -135 deg = 225: the bucket opens downwards, its holding
   capacity is zero and the soil model spills everything onto the spoil area as a
   repose cone), return (ready pose). Every kinematic segment steps the *same*
   :class:`~excav_gym.soil.SoilModel` at ``dt`` along the path, so spills in transport
   land where the bucket is and nothing is created or lost.

The kinematic segments are in the air: they add time but no rule costs, and arm-terrain
contact is not checked there. Volume: the soil model conserves terrain + bucket to
rounding; the terrain is the whole grid, i.e. region + spoil area + everything else.

An infeasible request (no start pose by IK at the entry, or no feasible plan) runs no
dig: it costs ``infeasible_time`` s (the approach and return it wasted plus the planning)
and is flagged ``feasible = False`` (the env adds a penalty). Nothing raises.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from excav_gym.envs.task import DigTask, Episode
from excav_gym.heightmap import Heightmap
from excav_gym.plane import DigPlane
from excav_gym.soil import SoilParams
from excav_gym.terrain import WORKSPACE, flat, parse_spec, slope, smooth_random
from excav_gym.validate import fail, int_min, is_finite, nonneg, pair, positive

TRAIN_KINDS = ("flat", "slope", "bumps")
"""Terrain kinds drawn for training (``terrain=None`` / ``"train"``)."""
HELDOUT_KINDS = ("step", "mound")
"""Terrain kinds never drawn for training (``terrain="heldout"``)."""
TRENCH_KINDS = TRAIN_KINDS + HELDOUT_KINDS


@dataclass(frozen=True)
class TrenchConfig:
    """The multi-cycle task. Lengths m, angles deg where the name says so, times s.

    Region: nodes with ``region[0] <= x <= region[1]`` and ``|y - y_c| <= region_half_width``
    (``y_c``: the swing-0 digging plane's ``y``, the arm's lateral offset, 0.109 m on the
    UR5); ``tolerance``: success when every region node is at or below
    ``target_height + tolerance``; ``profile_points``: observation samples along the region.
    Actions: entry ``x`` in ``entry_range``, ``K_bf`` in ``kbf_range`` (band
    ``+- kbf_band``). Poses: see :mod:`excav_gym.envs.trench_cycle`. Planner:
    ``objective`` (``"time"``: the paper's time-optimal digs), ``n_starts``,
    ``max_iter``, ``entry_offsets`` (the expert's). Reward: ``w_removed`` per bucket
    volume removed from above the target, ``w_time`` per second, ``infeasible_penalty``,
    ``w_cost`` per unit of the cycle's rule cost (0: the rules only in ``info``).
    ``obs_history``: append the last request (as its action, 2 values in [-1, 1]; 0 before
    the first) and the number of consecutive requests that ran no dig (divided by
    ``max_cycles``) to the observation, so that a policy can see that its last request
    failed (off by default: the observation of earlier runs).
    """

    region: tuple[float, float] = (0.4, 0.8)
    target_height: float = -0.12
    tolerance: float = 0.005
    region_half_width: float = 0.02
    profile_points: int = 21
    max_cycles: int = 12
    entry_range: tuple[float, float] = (0.42, 0.85)
    kbf_range: tuple[float, float] = (1.0, 4.0)
    kbf_band: float = 0.03
    start_clearance: float = 0.04
    start_heading_deg: float = -135.0
    ready_r: float = 0.55
    ready_height: float = 0.12
    lift_height: float = 0.10
    carry_heading_deg: float = 130.0
    dump_r: float = 0.55
    dump_swing: float = -0.5
    dump_height: float = 0.10
    dump_heading_deg: float = -135.0
    infeasible_time: float = 10.0
    objective: str = "time"
    n_starts: int = 2
    max_iter: int = 60
    entry_offsets: tuple[float, ...] = (0.0,)
    w_removed: float = 1.0
    w_time: float = 0.02
    infeasible_penalty: float = 1.0
    w_cost: float = 0.0
    obs_history: bool = False
    soil: SoilParams = field(default_factory=SoilParams)

    def __post_init__(self) -> None:
        pair("region", self.region, 0.3, 1.0)
        pair("entry_range", self.entry_range, 0.3, 1.0)
        pair("kbf_range", self.kbf_range, 0.05, 10.0)
        if not (is_finite(self.target_height) and -0.3 < self.target_height < 0.2):
            fail("target_height", self.target_height, "a height in (-0.3, 0.2) m")
        for name in ("tolerance", "region_half_width", "kbf_band", "infeasible_time",
                     "w_removed", "w_time", "infeasible_penalty", "w_cost"):
            nonneg(name, getattr(self, name))
        for name in ("start_clearance", "ready_height", "lift_height", "dump_height"):
            positive(name, getattr(self, name))
        int_min("profile_points", self.profile_points, 2)
        int_min("max_cycles", self.max_cycles, 1)
        int_min("n_starts", self.n_starts, 1)
        int_min("max_iter", self.max_iter, 1)
        if self.objective not in ("time", "length"):
            fail("objective", self.objective, "'time' or 'length'")


# --------------------------------------------------------------------- terrains
def trench_terrain(kind: str, rng: np.random.Generator) -> Heightmap:
    """A randomised terrain of ``kind`` (one of :data:`TRENCH_KINDS`) around -0.1 m."""
    g = WORKSPACE.kwargs()
    z = float(rng.uniform(-0.11, -0.09))
    if kind == "flat":
        return flat(z, **g)
    if kind == "slope":
        return slope(z, float(rng.uniform(-4.0, 4.0)), **g)
    if kind == "bumps":
        return smooth_random(int(rng.integers(2**31 - 1)), z, float(rng.uniform(0.003, 0.012)),
                             0.06, max_tilt_deg=2.0, **g)
    base = flat(z, **g)
    gx, _ = np.meshgrid(base.xs, base.ys, indexing="ij")
    if kind == "step":  # two levels, the step somewhere in the region
        x0, dz = float(rng.uniform(0.5, 0.7)), float(rng.uniform(-0.015, 0.015))
        return base.with_heights(base.heights + dz * (gx > x0))
    if kind == "mound":  # a ridge across the plane (constant along y)
        x0, a = float(rng.uniform(0.45, 0.75)), float(rng.uniform(0.005, 0.02))
        return base.with_heights(base.heights + a * np.exp(-0.5 * ((gx - x0) / 0.05) ** 2))
    raise ValueError(f"terrain kind {kind!r} is unknown; allowed: {', '.join(TRENCH_KINDS)}")


def parse_trench_terrain(terrain) -> tuple[tuple[str, ...], Heightmap | None]:
    """``terrain`` -> (kinds to draw from, fixed map): ``None``/"train" the training kinds,
    "heldout" the held-out kinds, a kind name that kind, a spec / ``.npz`` / Heightmap fixed."""
    if terrain is None or terrain == "train":
        return TRAIN_KINDS, None
    if terrain == "heldout":
        return HELDOUT_KINDS, None
    if isinstance(terrain, Heightmap):
        return (), terrain
    if isinstance(terrain, str):
        if terrain in TRENCH_KINDS:
            return (terrain,), None
        return (), parse_spec(terrain)
    raise ValueError(
        f"terrain={terrain!r} is invalid: allowed None, 'train', 'heldout', "
        f"{', '.join(map(repr, TRENCH_KINDS))}, a spec flat:Z / slope:Z:DEG / random:SEED, "
        "a .npz path or a Heightmap"
    )


# --------------------------------------------------------------------- region
class Region:
    """The region's nodes on a grid and the quantities measured on them."""

    def __init__(self, cfg: TrenchConfig, hm: Heightmap, y_c: float) -> None:
        xs, ys = hm.xs, hm.ys
        self.ix = np.nonzero((xs >= cfg.region[0] - 1e-9) & (xs <= cfg.region[1] + 1e-9))[0]
        self.iy = np.nonzero(np.abs(ys - y_c) <= cfg.region_half_width + 1e-9)[0]
        if len(self.ix) == 0 or len(self.iy) == 0:
            raise ValueError(f"region {cfg.region} has no grid nodes")
        self.xs = xs[self.ix]
        self.target = float(cfg.target_height)
        self.limit = self.target + float(cfg.tolerance)
        self.cell_area = float(hm.resolution) ** 2
        # profile bins: sample k takes the highest node of its bin of region columns
        edges = np.linspace(0, len(self.ix), cfg.profile_points + 1)
        self.bins = [(int(round(a)), max(int(round(b)), int(round(a)) + 1))
                     for a, b in zip(edges[:-1], edges[1:], strict=True)]
        self.sample_x = np.linspace(cfg.region[0], cfg.region[1], cfg.profile_points)

    def cells(self, heights: np.ndarray) -> np.ndarray:
        return heights[self.ix[0]:self.ix[-1] + 1, self.iy[0]:self.iy[-1] + 1]

    def column_max(self, heights: np.ndarray) -> np.ndarray:
        """Highest node of each region column (m), along ``xs``."""
        return self.cells(heights).max(axis=1)

    def profile(self, heights: np.ndarray) -> np.ndarray:
        """The observation's profile: highest node per bin minus the target (m)."""
        col = self.column_max(heights)
        return np.array([col[a:b].max() for a, b in self.bins]) - self.target

    def above(self, heights: np.ndarray) -> float:
        """Volume (m^3) of region soil above the target height."""
        return float(np.maximum(self.cells(heights) - self.target, 0.0).sum()) * self.cell_area

    def done(self, heights: np.ndarray) -> bool:
        """The success test: every region node at or below ``target + tolerance``."""
        return bool(self.cells(heights).max() <= self.limit)


# --------------------------------------------------------------------- the dig task
class CycleTask(DigTask):
    """A :class:`DigTask` whose next episode is set from outside (:meth:`set_dig`): the
    terrain now, the trench episode's soil, the requested band and the start joints."""

    def set_dig(self, terrain: Heightmap, soil: SoilParams, target, q0, start) -> None:
        self._next = Episode(terrain, "trench", soil, target, np.asarray(q0, float), start)

    def sample(self, rng: np.random.Generator, tries: int = 64,  # noqa: ARG002
               clear=None) -> Episode:  # noqa: ARG002
        """The episode :meth:`set_dig` set (its start was checked by the trench env)."""
        return self._next


def move_time(q0: np.ndarray, q1: np.ndarray, vmax: np.ndarray, amax: float) -> float:
    """Time (s) of a joint-space straight line with a trapezoidal speed profile on the
    joint that needs longest (velocity ``vmax``, acceleration ``amax``)."""
    t = 0.0
    for d, v in zip(np.abs(np.asarray(q1) - np.asarray(q0)), vmax, strict=True):
        d, v = float(d), float(v)
        t = max(t, d / v + v / amax if d > v * v / amax else 2.0 * math.sqrt(d / amax))
    return t


@dataclass
class CycleResult:
    """What one cycle did (volumes m^3, times s); ``costs`` the eight rule costs summed."""

    feasible: bool
    reason: str
    costs: np.ndarray
    cycle_time: float
    dig_time: float
    move_time: float
    collected_volume: float
    spilled_volume: float
    dumped_volume: float
    dig_steps: int
    plan_time_s: float
    wall_s: float
    kbf: float
    entry_x: float
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    decide_s: float = 0.0
    """Wall time (s) of the dig executor's ``act`` calls this cycle (solves included)."""


class CycleRunner:
    """Runs cycles with one inner ``UR5DigEnv`` (its PyBullet client, its soil model)."""

    def __init__(self, cfg: TrenchConfig, env_config=None, expert_config=None,
                 render_mode: str | None = None, render_width: int = 320,
                 render_height: int = 240, executor=None) -> None:
        from agents.config import ExpertConfig
        from agents.expert import PlannerExpert
        from excav_gym.envs.dig_env import UR5DigEnv

        self.cfg = cfg
        self.inner = UR5DigEnv(render_mode=render_mode, config=env_config,
                               render_width=render_width, render_height=render_height)
        u = self.inner
        u.task = CycleTask(u.cfg.task, u.robot, u.arm, u.grid, rules=u.cfg.rules)
        ecfg = expert_config or ExpertConfig()
        ecfg = replace(ecfg, objective=cfg.objective, n_starts=cfg.n_starts,
                       max_iter=cfg.max_iter, entry_offsets=tuple(cfg.entry_offsets))
        self.expert = PlannerExpert(u, ecfg)
        self.executor = self.expert if executor is None else executor
        """Who digs: ``act(obs, new_episode)``, ``phase`` (``"lift"`` after ``act`` on a new
        episode: no dig possible), ``plan_time_s``; the expert, or a learned dig policy
        (:class:`agents.dig_executor.PolicyExecutor`)."""
        self.arm, self.robot = u.arm, u.robot
        self.vmax = np.asarray(self.robot.vmax, dtype=float)
        self.amax = float(self.robot.acceleration_limit)
        self.y_c = float(self.arm.offset)
        self.dt = u.dt

    # ----------------------------------------------------------------- soil
    @property
    def soil(self):
        return self.inner.soil

    def load(self, hm: Heightmap, params: SoilParams) -> None:
        """Start an episode on ``hm`` with an empty bucket."""
        self.soil.reset(hm, params)
        self.params = params
        self.q = self.ready_pose()

    def heightmap(self) -> Heightmap:
        return self.soil.heightmap()

    def _surface(self, x: float, y: float) -> float:
        return float(self.soil.heightmap().height(x, y))

    # ----------------------------------------------------------------- poses
    def _ik(self, r: float, z: float, heading_deg: float, swing: float, near=None):
        return self.arm.ik(r, z, math.radians(heading_deg), swing, elbow_up=True, near=near)

    def ready_pose(self, near=None) -> np.ndarray:
        c = self.cfg
        x, y = DigPlane.xy_cs(1.0, 0.0, c.ready_r, self.y_c)
        hm = self.soil.heightmap()
        rows = np.abs(hm.ys - y) <= 0.05
        cols = (hm.xs >= c.region[0] - 0.1) & (hm.xs <= c.region[1] + 0.1)
        top = float(np.max(hm.heights[np.ix_(cols, rows)]))
        z = min(max(top, self._surface(x, y)) + c.ready_height, 0.25)
        for dz in (0.0, -0.05, -0.1, -0.15):
            try:
                return self._ik(c.ready_r, z + dz, c.start_heading_deg, 0.0, near=near)
            except ValueError:
                continue
        return self._ik(c.ready_r, 0.05, c.start_heading_deg, 0.0, near=near)

    def start_pose(self, x: float) -> tuple[np.ndarray, tuple[float, float, float, float]]:
        c = self.cfg
        z = self._surface(x, self.y_c) + c.start_clearance
        h = math.radians(c.start_heading_deg)
        q = self.arm.ik(x, z, h, 0.0, elbow_up=True, near=self.q)
        if not self.inner.task.start_ok(q, self.soil.heightmap()):
            raise ValueError(f"start pose at x={x:.3f} m is not clear of the terrain")
        return q, (x, z, h, 0.0)

    def _lift_pose(self, r: float, z: float, swing: float) -> np.ndarray:
        """The lift's end: ``z`` above the dig's end, the bucket curled; pulled in towards
        the robot (5 cm at a time) where the arm cannot reach that far out and up."""
        for dr in (0.0, -0.05, -0.10, -0.15, -0.20, -0.25):
            try:
                return self._ik(r + dr, z, self.cfg.carry_heading_deg, swing, near=self.q)
            except ValueError:
                continue
        return self._ik(self.cfg.ready_r, z, self.cfg.carry_heading_deg, swing, near=self.q)

    # ----------------------------------------------------------------- kinematic moves
    def _move(self, q1: np.ndarray, record: list) -> tuple[float, float]:
        """Joint-space line from ``self.q`` to ``q1``, the soil stepped along it; returns
        (time, spilled volume)."""
        q0 = self.q
        t = move_time(q0, q1, self.vmax, self.amax)
        n = max(int(math.ceil(t / self.dt)), 1)
        spilled = 0.0
        poser = self.inner.poser
        qd = (np.asarray(q1) - q0) / max(t, 1e-9)
        for k in range(1, n + 1):
            q = q0 + (q1 - q0) * (k / n)
            p = poser.pose(q, qd)
            st = self.soil.step(p.tip_world, p.heel_world, p.normal, p.tip_velocity_world,
                                t / n)
            spilled += st.spilled_volume
            record.append(p.tip_world)
        self.q = np.asarray(q1, dtype=float)
        return t, spilled

    # ----------------------------------------------------------------- one cycle
    def run(self, entry_x: float, kbf: float, seed: int) -> CycleResult:
        c = self.cfg
        w0 = time.perf_counter()
        path: list = []
        ex = self.executor
        plan_t0 = ex.plan_time_s
        target = (max(kbf - c.kbf_band - self.expert.cfg.kbf_margin, 0.0),
                  kbf + c.kbf_band + self.expert.cfg.kbf_margin)
        try:
            q_start, start = self.start_pose(entry_x)
        except ValueError:
            return self._infeasible("no_start", entry_x, kbf, w0, plan_t0)
        t_approach = move_time(self.q, q_start, self.vmax, self.amax)
        u = self.inner
        u.task.set_dig(self.heightmap(), self.params, target, q_start, start)
        obs, _ = u.reset(seed=int(seed))
        d0 = time.perf_counter()
        a = ex.act(obs, new_episode=True)
        decide = time.perf_counter() - d0
        if ex.phase == "lift":  # no feasible plan: nothing is dug
            return self._infeasible("no_plan", entry_x, kbf, w0, plan_t0, decide)
        costs = np.zeros(8)
        spilled = 0.0
        steps = 0
        info: dict = {}
        while True:
            obs, _, term, trunc, info = u.step(a)
            steps += 1
            costs += [info[f"cost_rule{i}"] for i in range(1, 9)]
            spilled += info["spilled_volume"]
            path.append(u._pose.tip_world)
            if term or trunc:
                break
            d0 = time.perf_counter()
            a = ex.act(obs)
            decide += time.perf_counter() - d0
        collected = float(self.soil.held_volume)
        self.q = u.joint_positions()
        t_dig = steps * self.dt
        # lift, carry, dump, return (kinematic, through the same soil model)
        p = u.pose_at(self.q)
        r, zt = p.tip
        z_lift = min(max(zt + c.lift_height, 0.0), 0.25)  # a failed dig can end far down
        t_moves, sp = self._move(self._lift_pose(r, z_lift, p.swing), path)
        spilled += sp
        dx, dy = DigPlane.xy_cs(math.cos(c.dump_swing), math.sin(c.dump_swing), c.dump_r,
                                self.y_c)
        hm = self.soil.heightmap()
        near = (np.hypot(*np.meshgrid(hm.xs - dx, hm.ys - dy, indexing="ij")) <= 0.12)
        z_dump = min(max(float(hm.heights[near].max()) + c.dump_height, 0.0), 0.25)
        t, sp = self._move(self._ik(c.dump_r, z_dump, c.carry_heading_deg, c.dump_swing,
                                    near=self.q), path)
        t_moves += t
        spilled += sp
        held = float(self.soil.held_volume)
        t, dumped = self._move(self._ik(c.dump_r, z_dump, c.dump_heading_deg, c.dump_swing,
                                        near=self.q), path)
        t_moves += t
        if self.soil.held_volume > 0.0:  # cannot happen at zero capacity; keep it exact
            raise RuntimeError(f"the bucket still holds {self.soil.held_volume} m^3 after dumping")
        dumped = held
        t, sp = self._move(self.ready_pose(near=self.q), path)
        t_moves += t
        return CycleResult(True, info.get("terminated_reason", ""), costs,
                           t_approach + t_dig + t_moves, t_dig, t_approach + t_moves,
                           collected, spilled, dumped, steps,
                           ex.plan_time_s - plan_t0, time.perf_counter() - w0,
                           float(info.get("kbf", 0.0)), entry_x, np.asarray(path), decide)

    def _infeasible(self, reason, entry_x, kbf, w0, plan_t0, decide=0.0) -> CycleResult:
        return CycleResult(False, reason, np.zeros(8), self.cfg.infeasible_time, 0.0,
                           self.cfg.infeasible_time, 0.0, 0.0, 0.0, 0,
                           self.executor.plan_time_s - plan_t0, time.perf_counter() - w0, kbf,
                           entry_x, decide_s=decide)

    def render(self):
        """The inner env's camera image (``rgb_array``) with the PyBullet arm teleported to
        the cycle's current joints (the kinematic segments move only ``self.q``) and the
        heightfield synced to the soil now; ``None`` without a render mode."""
        u = self.inner
        if u.render_mode is None:
            return None
        u.sim.reset_joints(np.asarray(self.q, dtype=float)[:4])
        return u.render()

    def close(self) -> None:
        self.inner.close()
