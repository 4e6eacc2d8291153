"""The planner expert: the one-stage planner plus a tracking controller, as a policy.

:class:`PlannerExpert` is bound to one environment (``UR5DigEnv`` or any wrapper of it)
because it needs what the observation does not hold: the reference terrain
(``env.reference_terrain``), the joint state (``env.sim.joint_states()``) and the
kinematics (``env.arm``, ``env.poser``). The target band is read from the observation.

An episode is three phases, each a joint reference tracked by
:func:`~agents.reference.track_action` (feed-forward velocity + P on the position
error, divided by ``vmax`` and clipped to ``[-1, 1]``):

1. **approach** - from the reset pose (bucket a few cm above the soil) to a pre-entry
   pose ``pre_entry`` m back along the plan's entry direction with the entry heading,
   then a short straight-in move to the plan's first configuration (tip on the surface);
2. **dig** - the planned trajectory, retimed so its fastest joint runs at
   ``speed_frac * vmax`` (uniform retiming keeps the path, the rules and ``K_bf``);
3. **lift** - resolved-rate control: tip straight up, heading held, until the
   environment sees the bucket leave the soil and ends the episode.

The planner is asked for ``K_bf`` inside the target band shrunk by ``kbf_margin`` on
each side (the tracking error moves the realised ``K_bf``); the entry point is the
tip's current ``(x, y)``. :meth:`PlannerExpert.replan` plans again from the current
state (the DAgger oracle): above the soil a fresh plan; in the soil with a plan, the
plan is re-synchronised to its sample closest to the current joints; in the soil
without a plan, the expert lifts out (the planner only plans digs that start on the
surface).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from agents.reference import JointMove, RetimedPlan, lift_action, track_action, wrap_near
from excav_gym.envs.observation import KBF_SCALE
from planners.one_stage import plan as one_stage_plan
from planners.request import PlanRequest

PHASES = ("approach", "entry", "dig", "lift")


@dataclass(frozen=True)
class ExpertConfig:
    """Planner and controller settings of the expert.

    ``kbf_margin``: the planned band is the target shrunk by this much on each side (at
    least ``min_band`` wide); ``objective``/``n_starts``/``max_iter``: planner options;
    ``retries``: extra plans tried (other seeds and entry points ``entry_offsets`` m
    along the plane) when one fails; ``speed_frac``: fastest planned joint speed as a
    fraction of ``vmax``; ``approach_frac``: the same for the approach moves; ``kp``: P
    gain (1/s); ``pre_entry``: distance (m) of the pre-entry point back along the entry
    direction; ``lift_frac``: fastest joint speed while lifting.
    """

    kbf_margin: float = 0.15
    min_band: float = 0.1
    objective: str = "length"
    n_starts: int = 6
    max_iter: int = 150
    entry_offsets: tuple[float, ...] = (0.0, -0.03, 0.03, -0.06)
    speed_frac: float = 0.6
    approach_frac: float = 0.7
    kp: float = 4.0
    pre_entry: float = 0.015
    lift_frac: float = 0.7
    exit_speed: float = 0.3
    lift_heading_deg: float = 115.0
    lift_turn: float = 0.04
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0 < self.speed_frac <= 1 or not 0 < self.approach_frac <= 1:
            raise ValueError("speed_frac and approach_frac must lie in (0, 1]")
        if self.kp < 0 or self.kbf_margin < 0 or self.min_band <= 0:
            raise ValueError("kp and kbf_margin must be >= 0, min_band > 0")


class PlannerExpert:
    """SB3-style policy (``predict``) that plans with the one-stage planner and tracks it.

    ``env``: the environment it acts in (wrappers are looked through with
    ``.unwrapped``). Call :meth:`predict` once per environment step, with the latest
    observation; a new episode is detected from ``episode_start`` or the observation's
    ``time_left`` feature being 1.
    """

    def __init__(self, env, config: ExpertConfig | None = None) -> None:
        self.env = env.unwrapped
        self.cfg = config or ExpertConfig()
        u = self.env
        self.arm = u.arm
        self.robot = u.cfg.robot
        self.vmax = np.asarray(u.cfg.robot.vmax, dtype=float)
        self.dt = float(u.cfg.dt)
        self.lower = np.asarray(self.robot.position_lower, dtype=float)
        self.upper = np.asarray(self.robot.position_upper, dtype=float)
        self.slices = u.obs_builder.slices
        self.plans = 0
        self.plan_time_s = 0.0
        self.last_plan = None
        self.failures = 0
        self._episode_seed = 0
        self.reset()

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget the current plan (the next ``predict`` plans again)."""
        self.phase = "lift"
        self._segments: list[tuple[str, object]] = []
        self._k = 0
        self._plan_ref: RetimedPlan | None = None
        self._lift_dir = (0.0, 1.0)
        self._needs_plan = True

    def _joints(self) -> np.ndarray:
        return np.asarray(self.env.sim.joint_states()[0][:4], dtype=float)

    def _target(self, obs: np.ndarray) -> tuple[float, float]:
        t = np.asarray(obs, dtype=float)[self.slices["target"]] * KBF_SCALE
        return float(t[0]), float(t[1])

    def _band(self, target: tuple[float, float]) -> tuple[float, float]:
        lo, hi = target
        c = self.cfg
        a, b = lo + c.kbf_margin, hi - c.kbf_margin
        if b - a < c.min_band:
            mid = 0.5 * (lo + hi)
            a, b = mid - 0.5 * c.min_band, mid + 0.5 * c.min_band
        return max(a, 0.05), max(b, 0.05 + c.min_band)

    # ----------------------------------------------------------------- planning
    def _solve(self, x: float, y: float, band: tuple[float, float], seed: int):
        c = self.cfg
        req = PlanRequest(
            terrain=self.env.reference_terrain,
            start_x=float(x),
            start_y=float(y),
            kbf=band,
            objective=c.objective,
            vmax=float(self.robot.velocity_cap),
            n_starts=c.n_starts,
            min_feasible=1,
            max_iter=c.max_iter,
            seed=int(seed),
            robot=self.robot,
            rules=self.env.cfg.rules,
        )
        t0 = time.perf_counter()
        try:
            res = one_stage_plan(req)
        except ValueError:
            res = None
        self.plan_time_s += time.perf_counter() - t0
        self.plans += 1
        return res

    def replan(self, obs: np.ndarray) -> bool:
        """Plan from the environment's current state; True when the expert has a dig to
        follow (a fresh plan, or the old one re-synchronised), False when it lifts out."""
        obs = np.asarray(obs, dtype=float).reshape(-1)
        q = self._joints()
        in_soil = obs[self.slices["in_soil"]][0] > 0.5 or obs[self.slices["depth"]][0] > 0.0
        self._k = 0
        if in_soil:
            if self._plan_ref is not None:
                return self._resync(q)
            self._segments, self.phase, self._needs_plan = [], "lift", False
            return False
        pose = self.env.poser.pose(q, (0.0, 0.0, 0.0, 0.0))
        lat = pose.lateral
        d = (lat[1], -lat[0])  # the plane's horizontal direction (r growing)
        band = self._band(self._target(obs))
        x0, y0 = pose.tip_world[0], pose.tip_world[1]
        res = None
        for i, off in enumerate(self.cfg.entry_offsets):
            res = self._solve(x0 + off * d[0], y0 + off * d[1], band,
                              self.cfg.seed + 7919 * self._episode_seed + i)
            if res is not None and res.success:
                break
        self._needs_plan = False
        if res is None or not res.success:
            self.failures += 1
            self._segments, self.phase, self._plan_ref = [], "lift", None
            return False
        self.last_plan = res
        self._build(q, res)
        return True

    def _build(self, q: np.ndarray, res) -> None:
        q_plan0 = res.sample(np.array([0.0]))[0][0, :4]
        shift = wrap_near(q_plan0, q, self.lower, self.upper) - q_plan0
        ref = RetimedPlan.timed(res, self.vmax, self.cfg.speed_frac, shift)
        q_start = q_plan0 + shift
        q_pre = self._pre_entry(q_start, res)
        c = self.cfg
        self._plan_ref = ref
        t_end, self._lift_dir = self._exit(res)
        self._segments = [
            ("approach", JointMove.timed(q, q_pre, self.vmax, c.approach_frac)),
            ("entry", JointMove.timed(q_pre, q_start, self.vmax, 0.5 * c.approach_frac)),
            ("dig", ref.cut(t_end)),
        ]
        self.phase = "approach"

    def _exit(self, res) -> tuple[float, tuple[float, float]]:
        """Where the dig hands over to the lift: the plan time (s) after which the planned
        tip slows below ``exit_speed`` of its peak (the spline stops at its end, and a
        bucket standing still in the soil is pushed around by the soil force), and the
        planned tip direction there (the lift goes on along it, never turning
        counter-clockwise and never flatter than 45 deg above horizontal)."""
        t = np.asarray(res.samples["t"], dtype=float)
        rz = self.arm.tip_rz(np.asarray(res.samples["q"], dtype=float)[:, :4])
        step = np.diff(rz, axis=0)
        speed = np.hypot(step[:, 0], step[:, 1]) / np.maximum(np.diff(t), 1e-9)
        fast = np.nonzero(speed >= self.cfg.exit_speed * speed.max())[0]
        k = int(fast[-1]) if len(fast) else len(step) - 1
        d = step[k]
        ang = math.atan2(d[1], d[0]) % (2 * math.pi)  # in [0, 2 pi)
        # going up: (0, pi); keep it within [pi/4, 3 pi/4], turning clockwise only
        if not 0.0 < ang < math.pi or ang > 0.75 * math.pi:
            ang = 0.75 * math.pi
        return float(t[k + 1]), (math.cos(ang), math.sin(ang))

    def _pre_entry(self, q_start: np.ndarray, res) -> np.ndarray:
        """Joints with the tip ``pre_entry`` m back along the plan's entry direction."""
        arm = self.arm
        tips = res.samples["tip"]
        q6 = res.samples["q"]
        head = float(arm.heading_angle(q_start))
        r0, z0 = arm.tip_rz(q_start)
        # entry direction from the first dense samples, in the plane
        q_a = q6[min(5, len(q6) - 1), :4]
        r1, z1 = arm.tip_rz(q_a)
        v = np.array([r1 - r0, z1 - z0])
        n = float(np.hypot(*v))
        if n < 1e-6 or len(tips) < 2:
            v = np.array([0.0, -1.0])
        else:
            v /= n
        p = np.array([r0, z0]) - self.cfg.pre_entry * v
        try:
            return arm.ik(p[0], p[1], head, q_start[0], True, near=q_start)
        except ValueError:
            return q_start

    def _resync(self, q: np.ndarray) -> bool:
        ref = self._plan_ref
        qs = ref.samples(400)
        i = int(np.argmin(np.sum((qs - q) ** 2, axis=1)))
        t0 = i / 399 * ref.duration
        self._segments = [("dig", _Offset(ref, t0))]
        self.phase = "dig"
        self._needs_plan = False
        return True

    # ----------------------------------------------------------------- acting
    def act(self, obs: np.ndarray, new_episode: bool = False) -> np.ndarray:
        """The action (float32 (4,)) for the current state; advances the clock one step."""
        obs = np.asarray(obs, dtype=float).reshape(-1)
        if new_episode or obs[self.slices["time_left"]][0] >= 1.0:
            self.reset()
            self._episode_seed += 1
        if self._needs_plan:
            self.replan(obs)
        q = self._joints()
        t = self._k * self.dt
        self._k += 1
        for name, ref in self._segments:
            if t < ref.duration:
                self.phase = name
                q_ref, qd_ref = ref.at(t)
                qn, _ = ref.at(t + self.dt)
                ff = (qn - q_ref) / self.dt
                return track_action(q_ref, ff, q, self.vmax, self.cfg.kp)
            t -= ref.duration
        self.phase = "lift"
        return self._lift(q)

    def _lift(self, q: np.ndarray) -> np.ndarray:
        """Tip along the lift direction; the heading turns clockwise (never back) towards
        ``lift_heading_deg`` over ``lift_turn`` m of lift, then holds."""
        c = self.cfg
        head = float(self.arm.heading_angle(q))
        err = (head - math.radians(c.lift_heading_deg) + math.pi) % (2 * math.pi) - math.pi
        rate = -min(err, math.radians(60.0)) / c.lift_turn if err > 0 else 0.0
        return lift_action(self.arm, q, self.vmax, self._lift_dir, rate, c.lift_frac)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        """SB3's ``predict``: ``(action, state)``; ``obs`` of shape ``(n,)`` or ``(1, n)``."""
        obs = np.asarray(obs)
        start = bool(np.any(episode_start)) if episode_start is not None else False
        if obs.ndim == 2:
            if obs.shape[0] != 1:
                raise ValueError(
                    f"PlannerExpert acts in one environment: got a batch of {obs.shape[0]} "
                    "observations"
                )
            return self.act(obs[0], start)[None, :], state
        return self.act(obs, start), state


@dataclass(frozen=True)
class _Offset:
    """A reference started ``t0`` s into ``ref``."""

    ref: object
    t0: float

    @property
    def duration(self) -> float:
        return max(self.ref.duration - self.t0, 0.0)

    def at(self, t: float):
        return self.ref.at(t + self.t0)


def run_episode(env, expert: PlannerExpert, seed: int | None = None, record: bool = False):
    """Run one expert episode; returns a dict of arrays (obs, actions, rewards, ...) and the
    final info. ``seed`` seeds ``env.reset``."""
    obs, info = env.reset(seed=seed)
    out = {"obs": [], "actions": [], "rewards": [], "infos": []}
    done, first = False, True
    while not done:
        a = expert.act(obs, new_episode=first)
        first = False
        out["obs"].append(obs)
        out["actions"].append(a)
        obs, r, term, trunc, info = env.step(a)
        out["rewards"].append(float(r))
        if record:
            out["infos"].append(info)
        done = term or trunc
    out["final_info"] = info
    out["terminated"] = bool(term)
    return out


__all__ = ["PHASES", "ExpertConfig", "PlannerExpert", "run_episode"]
_ = math
