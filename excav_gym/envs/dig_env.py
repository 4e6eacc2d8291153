"""``UR5DigEnv``: one excavation cycle with a PyBullet UR5 + bucket in heightmap soil.

The environment only joins the pieces: :class:`~excav_gym.bullet_sim.BulletSim` (the
physics), :class:`~excav_gym.soil.SoilModel` (the soil), :class:`~excav_gym.envs.pose.Poser`
(closed-form kinematics), :class:`~excav_gym.envs.task.DigTask` (episode draws; it
decides termination, truncation and success from what the env measured),
:class:`~excav_gym.envs.costs.DigCosts` (the eight rules as costs),
:mod:`~excav_gym.envs.rewards`, :class:`~excav_gym.envs.observation.ObservationBuilder`
and :class:`~excav_gym.envs.heightfield.LazyHeightfield`.

Control step (10 Hz): the normalised action times ``vmax`` becomes the velocity target of
the four active joints; 24 physics steps (240 Hz) run with the soil force of the previous
control step applied to the bucket in each; then the bucket pose (closed form, from the
PyBullet joint states) steps the soil model once over the 0.1 s, whose new force and
held-soil mass load the bucket for the next control step (a one-step lag). The PyBullet
heightfield follows the soil heights lazily (:mod:`excav_gym.envs.heightfield`).

Swept volume and ``K_bf`` accumulate per step over the tip segment against the terrain
as it was at reset (the paper's definition); ``excavated_volume`` is the soil the model
holds in the bucket. See :mod:`excav_gym.envs.costs` for the cost definitions,
:mod:`excav_gym.envs.rewards` for the reward and :mod:`excav_gym.envs.observation` for
the observation layout.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from excav_gym.bullet_sim import BulletSim, Camera, TerrainGrid
from excav_gym.config import from_dict
from excav_gym.envs.config import EnvConfig, RewardWeights
from excav_gym.envs.costs import RULE_NAMES, DigCosts, Sample
from excav_gym.envs.heightfield import LazyHeightfield
from excav_gym.envs.observation import Observation, ObservationBuilder
from excav_gym.envs.pose import Pose, Poser
from excav_gym.envs.record import EpisodeRecord, RecordBuffer
from excav_gym.envs.rewards import INFO_KEYS as REWARD_KEYS
from excav_gym.envs.rewards import reward_terms, zero_terms
from excav_gym.envs.surface import HeightQuery, Surface
from excav_gym.envs.task import DigTask, StepState
from excav_gym.kinematics import load_arm
from excav_gym.plane import DigPlane
from excav_gym.soil import SoilModel, SoilParams
from excav_gym.swept_volume import fill_factor, swept_volume
from excav_gym.terrain import GridSpec

if TYPE_CHECKING:
    from excav_gym.config import RuleConfig
    from excav_gym.terrain import Heightmap

COST_KEYS: tuple[str, ...] = tuple(f"cost_{n}" for n in RULE_NAMES)

INFO_KEYS: tuple[str, ...] = (
    "cost",
    *COST_KEYS,
    "swept_volume",
    "kbf",
    "excavated_volume",
    "is_success",
    *REWARD_KEYS,
    "terminated_reason",  # one of excav_gym.envs.task.TERMINATION_REASONS
    "held_volume",
    "soil_total_volume",
    "target_lo",
    "target_hi",
    "in_soil",
    "tip_depth",
    "cut_volume",
    "displaced_volume",
    "spilled_volume",
    "pushing",
    "soil_force",
    "arm_contacts",
    "terrain_kind",
    "step",
)
"""The keys of every ``info`` (reset and step), always all of them."""

_SWEPT_MARGIN = 0.02  # m: the swept volume is summed when a tip is below surface + this
_CONTACT_CHECK = 0.05  # m: PyBullet contact queries only when an arm point is this close


def _finite_action(action: Any) -> np.ndarray:
    """The action as float64, checked finite and clipped into ``[-1, 1]``."""
    a = np.asarray(action, dtype=np.float64).reshape(-1)
    if a.shape != (4,):
        raise ValueError(
            f"action has shape {np.shape(action)}: 4 normalised joint velocities in [-1, 1] "
            "are required"
        )
    if not math.isfinite(a[0] + a[1] + a[2] + a[3]):
        raise ValueError(
            f"action contains NaN or inf: {a.tolist()}; expected finite values in [-1, 1]"
        )
    return np.minimum(np.maximum(a, -1.0), 1.0)


class UR5DigEnv(gym.Env):
    """Dig one bucket of soil to a target fill factor ``K_bf`` without breaking the rules.

    Keyword arguments: ``terrain`` (None/"mixed", "flat", "slope", "random", a spec
    ``flat:Z`` / ``slope:Z:DEG`` / ``random:SEED``, a ``.npz`` path or a Heightmap),
    ``target`` (fixed ``(lo, hi)`` band; default random), ``start_x`` (fixed start, m),
    ``reward_mode`` ("dense" or "sparse": the default weights), ``reward_weights`` (a
    RewardWeights or a dict; overrides the mode's defaults, as does a non-default
    ``config.reward``), ``cost_as_penalty`` (lambda: adds ``-lambda * cost`` to the
    reward), ``config`` (an EnvConfig or a dict of its fields),
    ``render_width``/``render_height`` (pixels) and ``camera`` (a Camera).

    Public interface for agents (the planner expert, the evaluation): ``arm`` (the
    PlanarArm model), ``robot`` (RobotConfig), :attr:`rules`, :attr:`dt`,
    :attr:`reference_terrain`, :attr:`soil_surface`,
    :attr:`clearance_names`/:attr:`clearance_radii`,
    :meth:`joint_positions`, :meth:`pose_at`, :meth:`decode_observation`,
    :meth:`episode_record` and :meth:`terrain_check`; the rest is internal.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        terrain: Any = None,
        target: tuple[float, float] | None = None,
        start_x: float | None = None,
        reward_mode: str = "dense",
        reward_weights: RewardWeights | dict | None = None,
        cost_as_penalty: float = 0.0,
        config: EnvConfig | dict | None = None,
        render_width: int = 320,
        render_height: int = 240,
        camera: Camera | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode={render_mode!r} is invalid; allowed: None, "
                + ", ".join(map(repr, self.metadata["render_modes"]))
            )
        cfg = config if isinstance(config, EnvConfig) else from_dict(EnvConfig, config)
        # weights: reward_weights, else a non-default config.reward, else the mode's
        mode_weights = RewardWeights.for_mode(reward_mode)  # also validates the mode
        if isinstance(reward_weights, dict):
            reward_weights = from_dict(RewardWeights, reward_weights)
        if reward_weights is not None:
            weights = reward_weights
        elif cfg.reward != RewardWeights():
            weights = cfg.reward
        else:
            weights = mode_weights
        if cost_as_penalty:
            weights = replace(weights, cost=float(cost_as_penalty))  # validates lambda >= 0
        self.cfg = cfg = replace(cfg, reward=weights)
        self.reward_mode = reward_mode
        self.render_mode = render_mode
        self.render_size = (int(render_width), int(render_height))
        self.camera = camera or Camera()

        self.robot = cfg.robot
        self.arm = load_arm(cfg.robot)
        self.poser = Poser(self.arm)
        self.grid = GridSpec(cfg.grid_x, cfg.grid_y, cfg.grid_resolution)
        template = self.grid.template()
        self.task = DigTask(cfg.task, cfg.robot, self.arm, self.grid, terrain=terrain,
                            target=target, start_x=start_x, rules=cfg.rules)
        self.sim = BulletSim(
            cfg.robot,
            TerrainGrid(
                template.heights.shape, template.origin, template.resolution, cfg.height_range
            ),
            gui=render_mode == "human",
            solver_iterations=cfg.solver_iterations,
        )
        self.soil = SoilModel(template, cfg.robot.bucket, SoilParams())
        self.costs = DigCosts(cfg.rules, cfg.min_speed)
        self.obs_builder = ObservationBuilder(
            cfg.robot, cfg.profile_points, cfg.profile_range, cfg.robot.bucket.volume
        )
        self.observation_space = self.obs_builder.space
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        self._vmax = np.asarray(cfg.robot.vmax)
        self._volume = cfg.robot.bucket.volume
        self._record = RecordBuffer()
        self._hf = LazyHeightfield(self.sim, cfg.sync_tol)
        self._episode = None
        self._started = False

    # ----------------------------------------------------------------- helpers
    def _sample(self, pose: Pose) -> Sample:
        x, y, _ = pose.tip_world
        z, slope = self._ref.height_slope(x, y, *DigPlane.radial_of(pose.normal))
        return Sample(pose.tip, pose.tip_velocity, pose.heading, z, slope)

    def _heel_depth(self, pose: Pose) -> float:
        x, y, z = pose.heel_world
        return self._ref.height(x, y) - z

    def _profile(self, pose: Pose) -> np.ndarray:
        # points r_tip + offsets on the tip's plane line: start at the tip, step along e_r
        x, y, _ = pose.tip_world
        return self._surface.along(
            x, y, *DigPlane.radial_of(pose.normal), self.obs_builder.profile_offsets
        )

    def _clearance(self, pose: Pose) -> float:
        """Smallest height (m) of an arm point's body above the current soil surface."""
        return self.poser.lowest_clearance(pose, self._surface.height)[0]

    def _total_volume(self) -> float:
        """Terrain + held soil volume (m^3), recomputed only after the soil changed."""
        held = self.soil.held_volume
        if self._soil_total is None or self._soil_total[0] != held:
            self._soil_total = (held, float(self.soil.total_volume()))
        return self._soil_total[1]

    def _arm_contacts(self, clearance: float) -> tuple[str, ...]:
        if clearance > _CONTACT_CHECK:
            return ()
        near = self.sim.links_near_terrain(self.soil.heights)
        if not near:
            return ()
        self._hf.sync(self.soil.heights, boxes=list(near.values()))
        return self.sim.arm_terrain_contacts(links=tuple(near))

    def _start_clear(self, q: np.ndarray, hm: Heightmap) -> bool:
        """No arm link touches ``hm`` with the joints at ``q`` (PyBullet's contact query,
        the one :meth:`step` terminates on; the heightfield is written where needed)."""
        self.sim.reset_joints(q)
        near = self.sim.links_near_terrain(hm.heights)
        if not near:
            return True
        self._hf.mark_all()
        self._hf.sync(hm.heights, boxes=list(near.values()))
        return not self.sim.arm_terrain_contacts(links=tuple(near))

    def _horizon(self) -> int:
        spec = self.spec
        if spec is not None and spec.max_episode_steps:
            return int(spec.max_episode_steps)
        return self.cfg.horizon

    # ----------------------------------------------------------------- API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode. ``options`` may hold ``"q0"``: the four active joints to
        start from instead of the drawn start (the terrain, soil and target are still
        drawn); it must keep every arm point above the terrain."""
        super().reset(seed=seed)
        options = dict(options or {})
        q0 = options.pop("q0", None)
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}; allowed: 'q0'")
        ep = self.task.sample(self.np_random, clear=self._start_clear)
        if q0 is not None:
            ep = self.task.with_start(ep, q0, clear=self._start_clear)
        self._episode = ep
        self._target = ep.target
        hm = ep.terrain
        self._ref = Surface(hm.heights, hm.origin, hm.resolution)
        self._ref_query = HeightQuery(self._ref)  # Heightmap.height, fast, for swept_volume
        self._ref_map = hm
        self.soil.reset(hm, ep.soil)
        self._surface = Surface(self.soil.heights, hm.origin, hm.resolution)
        self._hf.mark_all()
        self._soil_total = None
        self.sim.reset_joints(ep.q0)
        self.sim.apply_bucket_force(None, None)
        self.sim.set_bucket_payload(0.0)
        q, qd = self.sim.joint_states()
        pose = self.poser.pose(q[:4], qd[:4])
        s = self._sample(pose)
        self.costs.reset(s)
        self._pose, self._s = pose, s
        self._q, self._qd = q[:4], qd[:4]
        self._swept = 0.0
        self._kbf = 0.0
        self._was_in = False
        self._steps = 0
        self._horizon_steps = self._horizon()
        self._started = True
        self._done_reason = ""
        self._record.clear()
        self._record.append(pose.tip, pose.heading, 0.0, 0.0, 0.0)
        self._record_start = (pose.swing, self.arm.offset)
        info = self._info((0.0,) * 8, zero_terms(), False, "", None, ())
        return self._observation(pose, s), info

    def step(self, action):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = _finite_action(action)
        cfg = self.cfg
        sim = self.sim
        sim.set_joint_velocities(a * self._vmax)
        sim.step(cfg.substeps)
        q6, qd6 = sim.joint_states()
        q, qd = q6[:4], qd6[:4]
        pose = self.poser.pose(q, qd)
        st = self.soil.step(
            pose.tip_world, pose.heel_world, pose.normal, pose.tip_velocity_world, cfg.dt
        )
        sim.apply_bucket_force(st.force, pose.tip_world)
        sim.set_bucket_payload(st.held_mass)
        box = self.soil.dirty_region()
        if box is not None:
            self._soil_total = None
            self._hf.mark(box)
        if self._surface.heights is not self.soil.heights:  # the model swapped its array
            self._surface = Surface(
                self.soil.heights, self._ref_map.origin, self._ref_map.resolution
            )

        s0, s1 = self._s, self._sample(pose)
        p0 = self._pose
        if max(s0.depth, s1.depth) > -_SWEPT_MARGIN:
            tips = np.array([p0.tip_world, pose.tip_world])
            self._swept += swept_volume(
                tips, pose.normal[:2], self._ref_query, cfg.robot.bucket.width, cfg.swept_slices
            ).volume
        kbf0, self._kbf = self._kbf, fill_factor(self._swept, self._volume)
        self._steps += 1

        in1 = self.costs.in_soil(s1)
        self._was_in = self._was_in or (in1 and s1.depth >= cfg.task.entry_depth)
        clearance = self._clearance(pose)
        state = StepState(q, clearance, in1, self._was_in, self._heel_depth(pose),
                          self.soil.held_volume, pose.heading, self._kbf, self._target,
                          self._steps, self._horizon_steps)
        out = self.task.outcome(state, lambda: self._arm_contacts(clearance))
        terminated, truncated, ok = out.terminated, out.truncated, out.is_success
        sc = self.costs.step(s1, self._crossing_surface(p0, pose), final=terminated or truncated)
        cost = sc.total
        rewards = reward_terms(
            cfg.reward,
            kbf0,
            self._kbf,
            self._target[1],
            float(a @ a),
            cost,
            ok,
            terminated and not ok,
        )
        reward = float(sum(rewards.values()))
        self._pose, self._s, self._q, self._qd = pose, s1, q, qd
        self._done_reason = out.reason
        self._record.append(pose.tip, pose.heading, self._kbf, cost, self.soil.held_volume)
        info = self._info(sc.costs, rewards, ok, out.reason, st, out.contacts)
        if self.render_mode == "human":
            self.render()
        return self._observation(pose, s1), reward, terminated, truncated, info

    def _crossing_surface(self, p0: Pose, p1: Pose):
        ref = self._ref
        (x0, y0, _), (x1, y1, _) = p0.tip_world, p1.tip_world
        dx, dy = DigPlane.radial_of(p1.normal)

        def at(lam: float) -> tuple[float, float]:
            return ref.height_slope(x0 + lam * (x1 - x0), y0 + lam * (y1 - y0), dx, dy)

        return at

    def _observation(self, pose: Pose, s: Sample) -> np.ndarray:
        left = max(self._horizon_steps - self._steps, 0) / self._horizon_steps
        return self.obs_builder.build(
            self._q,
            self._qd,
            pose.tip,
            pose.heading,
            pose.tip_velocity,
            self._profile(pose),
            self._kbf,
            self._target,
            self.soil.held_volume,
            left,
            self.costs.in_soil(s),
            s.depth,
        )

    def _info(self, costs, rewards, success, reason, soil, contacts) -> dict[str, Any]:
        c1, c2, c3, c4, c5, c6, c7, c8 = costs
        held = float(self.soil.held_volume)
        s = self._s
        info: dict[str, Any] = {
            "cost": float(c1 + c2 + c3 + c4 + c5 + c6 + c7 + c8),
            "cost_rule1": float(c1),
            "cost_rule2": float(c2),
            "cost_rule3": float(c3),
            "cost_rule4": float(c4),
            "cost_rule5": float(c5),
            "cost_rule6": float(c6),
            "cost_rule7": float(c7),
            "cost_rule8": float(c8),
            "swept_volume": float(self._swept),
            "kbf": float(self._kbf),
            "excavated_volume": held,
            "is_success": bool(success),
            **rewards,
            "terminated_reason": reason,
            "held_volume": held,
            "soil_total_volume": self._total_volume(),
            "target_lo": float(self._target[0]),
            "target_hi": float(self._target[1]),
            "in_soil": s.depth > self.costs.eps,
            "tip_depth": float(s.depth),
            "cut_volume": float(soil.cut_volume) if soil else 0.0,
            "displaced_volume": float(soil.displaced_volume) if soil else 0.0,
            "spilled_volume": float(soil.spilled_volume) if soil else 0.0,
            "pushing": bool(soil.pushing) if soil else False,
            "soil_force": math.sqrt(float(soil.force @ soil.force)) if soil else 0.0,
            "arm_contacts": ",".join(contacts),
            "terrain_kind": self._episode.kind,
            "step": int(self._steps),
        }
        return info

    # ----------------------------------------------------------------- extras
    def render(self):
        if self.render_mode is None:
            gym.logger.warn(
                "render() called with render_mode=None; make the env with "
                'render_mode="rgb_array" (or "human")'
            )
            return None
        self._hf.sync(self.soil.heights, force=True)
        if self.render_mode == "rgb_array":
            w, h = self.render_size
            return self.sim.render_rgb(w, h, self.camera)
        return None

    def episode_record(self) -> EpisodeRecord:
        """A snapshot of this episode for :func:`excav_gym.envs.plotting.plot_episode`."""
        if not self._started:
            raise RuntimeError("call reset() before episode_record()")
        swing, lat = self._record_start
        return self._record.snapshot(swing, lat, self._ref.heights_at, self._surface.heights_at,
                                     self._target, self._done_reason, self._volume)

    def terrain_check(self, xy: Any) -> tuple[np.ndarray, np.ndarray]:
        """Soil heights (numpy) and PyBullet heightfield heights (ray tests) at world
        points ``xy [k, 2]``, after writing the heightfield: the two must agree."""
        self._hf.sync(self.soil.heights, force=True)
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        return self._surface.heights_at(xy[:, 0], xy[:, 1]), self.sim.terrain_heights_at(xy)

    # ----------------------------------------------------------------- public interface
    @property
    def reference_terrain(self) -> Heightmap:
        """The terrain of this episode before any digging (world frame, m)."""
        return self._ref_map

    @property
    def soil_surface(self) -> Surface:
        """The current soil surface (a bilinear query on the live height array, world frame,
        m): what the clearance test and the arm-contact check read."""
        return self._surface

    @property
    def rules(self) -> RuleConfig:
        """The eight rules' parameters (the costs and the success test use them)."""
        return self.cfg.rules

    @property
    def dt(self) -> float:
        """The control step (s)."""
        return float(self.cfg.dt)

    @property
    def clearance_names(self) -> tuple[str, ...]:
        """Names of the arm's clearance points (elbow, wrists, flange), in order."""
        return self.poser.names

    @property
    def clearance_radii(self) -> tuple[float, ...]:
        """Radii (m) of the bodies about the clearance points that must stay above the soil."""
        return self.poser.radii

    def joint_positions(self) -> np.ndarray:
        """The four active joints' angles now (rad, float64), read from the simulator."""
        return np.asarray(self.sim.joint_states()[0][:4], dtype=float)

    def pose_at(self, q: Any) -> Pose:
        """The closed-form pose at rest at active joints ``q`` (4, rad): tip, heel and the
        clearance points (``points_world``; world frame, m), the digging plane's unit
        ``normal`` and the swing."""
        return self.poser.pose(q, (0.0, 0.0, 0.0, 0.0))

    def decode_observation(self, obs: Any) -> Observation:
        """An observation of this env in physical units (:class:`Observation`)."""
        return self.obs_builder.decode(obs)

    def close(self) -> None:
        sim = getattr(self, "sim", None)
        if sim is not None:
            sim.close()
        super().close()
