"""The planner expert: the one-stage planner plus a tracking controller, as a policy.

:class:`PlannerExpert` is bound to one environment (``UR5DigEnv`` or any wrapper of it)
because it needs what the observation does not hold. It uses the env's public interface
only: the reference terrain (``reference_terrain``), the joint state
(``joint_positions()``), the kinematics (``arm``, ``pose_at(q)``, ``clearance_radii``),
``robot``, ``rules``, ``dt``, and ``decode_observation(obs)`` for the target band, the
time left and whether the tip is in the soil.

An episode is three phases:

1. **approach** - from the reset pose (bucket a few cm above the soil), the tip on a
   straight line (closed-form IK) to a pre-entry pose ``pre_entry`` m back along the
   plan's entry direction, already at the entry heading;
2. **dig** - straight in to the plan's first configuration (tip on the surface) and on
   along the planned joint path. Approach and dig are one joint path followed by
   :class:`~agents.reference.PathFollower`: the path tangent at a cruise speed
   (fastest joint at ``speed_frac * vmax``, slowed near the start and the pre-entry
   corner) plus a P pull onto the nearest path point, clipped to ``[-1, 1]``. It is
   state feedback (no clock), so a learner can imitate it and it labels any state for
   DAgger; following the path at its own pace keeps the planned geometry (the rules
   and ``K_bf`` are geometric) while skipping the spline's slow stretches. It does not
   stop at the plan's end: a bucket standing still with its heel in the soil is thrown
   about by the soil force (the model's resistance does not fade with speed);
3. **lift** - resolved-rate control: the tip goes on along the plan's exit direction
   while the heading turns clockwise to ``lift_heading_deg`` and holds, until the
   environment sees the bucket leave the soil and ends the episode.

The planner is asked for ``K_bf`` inside the target band shrunk by ``kbf_margin`` on
each side, i.e. near the band's middle (the length objective lands at the low end of
what it is given; a learner imitating the expert then has margin on both sides). The
entry point is the tip's current ``(x, y)``; a plan whose arm (not bucket: the planner
does not model the arm) comes closer to the terrain than ``clearance`` is replaced by
one from the next entry offset. The planner's seed is fixed (``seed``), so similar
tasks get similar plans (consistent demonstrations).

:meth:`PlannerExpert.replan` plans again from the current state (the DAgger oracle):
above the soil a fresh plan; in the soil with a plan, the follower re-locates on the
whole path (nearest point to the current joints); in the soil without a plan, the
expert lifts out (the planner only plans digs that start on the surface).
"""

from __future__ import annotations

import math
import time

import numpy as np

from agents.config import ExpertConfig
from agents.reference import PathFollower, lift_action, task_line, wrap_near
from agents.rollout import rollout
from excav_gym.plane import DigPlane
from planners.one_stage import plan as one_stage_plan
from planners.request import PlanRequest
from planners.threads import solver_threads

PHASES = ("approach", "dig", "lift")


class PlannerExpert:
    """SB3-style policy (``predict``) that plans with the one-stage planner and follows
    the plan.

    ``env``: the environment it acts in (wrappers are looked through with
    ``.unwrapped``). Call :meth:`predict` (or :meth:`act`) once per environment step
    with the latest observation; a new episode is detected from ``episode_start`` or the
    observation's ``time_left`` feature being 1 (then it plans: 0.2-2 s). ``plans``,
    ``plan_time_s``, ``failures`` and ``last_plan`` report on its planning.
    """

    def __init__(self, env, config: ExpertConfig | None = None) -> None:
        self.env = env.unwrapped
        self.cfg = config or ExpertConfig()
        u = self.env
        self.arm = u.arm
        self.robot = u.robot
        self.vmax = np.asarray(self.robot.vmax, dtype=float)
        self.dt = u.dt
        self.lower = np.asarray(self.robot.position_lower, dtype=float)
        self.upper = np.asarray(self.robot.position_upper, dtype=float)
        self.plans = 0
        self.plan_time_s = 0.0
        self.last_plan = None
        self.failures = 0
        self.reset()

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget the current plan (the next ``predict`` plans again)."""
        self.phase = "lift"
        self._follow: PathFollower | None = None
        self._entry_s = 0.0
        self._lift_dir = (0.0, 1.0)
        self._needs_plan = True

    def _joints(self) -> np.ndarray:
        return self.env.joint_positions()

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
            rules=self.cfg.plan_rules(self.env.rules),
            box=c.box,
        )
        t0 = time.perf_counter()
        try:
            with solver_threads():  # one BLAS thread per solve (EXCAV_SOLVER_THREADS)
                res = one_stage_plan(req)
        except ValueError:
            res = None
        self.plan_time_s += time.perf_counter() - t0
        self.plans += 1
        return res

    def replan(self, obs: np.ndarray) -> bool:
        """Plan from the environment's current state; True when the expert has a dig to
        follow (a fresh plan, or the old one re-synchronised), False when it lifts out."""
        o = self.env.decode_observation(obs)
        q = self._joints()
        in_soil = o.in_soil or o.depth > 0.0
        if in_soil:
            if self._follow is not None:
                return self._resync(q)
            self.phase, self._needs_plan = "lift", False
            return False
        pose = self.env.pose_at(q)
        d = DigPlane.radial_of(pose.normal)  # the plane's horizontal direction (r growing)
        band = self._band(o.target)
        x0, y0 = pose.tip_world[0], pose.tip_world[1]
        best, best_margin = None, -math.inf
        for i, off in enumerate(self.cfg.entry_offsets):
            res = self._solve(x0 + off * d[0], y0 + off * d[1], band, self.cfg.seed + i)
            if res is None or not res.success:
                continue
            margin = self.clearance_margin(res)
            if margin > best_margin:
                best, best_margin = res, margin
            if margin >= 0.0:
                break
        self._needs_plan = False
        res = best
        if res is None:
            self.failures += 1
            self.phase, self._follow = "lift", None
            return False
        self.last_plan = res
        self._build(q, res)
        return True

    def arm_clearance(self, res) -> np.ndarray:
        """Smallest height (m) of each arm clearance point's body (``env.clearance_names``)
        above the reference terrain along the plan's dense samples (the planner
        constrains the bucket only, not the arm)."""
        env = self.env
        pts = np.array([env.pose_at(q[:4]).points_world for q in res.samples["q"]])
        ground = env.reference_terrain.height(pts[..., 0], pts[..., 1])
        return np.min(pts[..., 2] - np.asarray(env.clearance_radii) - ground, axis=0)

    def clearance_margin(self, res) -> float:
        """``min(clearance - required)`` over the arm points (>= 0: the plan is kept)."""
        need = np.asarray(self.cfg.clearance, dtype=float)
        got = self.arm_clearance(res)
        if need.shape != got.shape:
            need = np.full(got.shape, float(np.min(need)))
        return float(np.min(got - need))

    def _build(self, q: np.ndarray, res) -> None:
        c = self.cfg
        tq = np.linspace(0.0, res.duration, c.path_points)
        q_plan = res.sample(tq)[0][:, :4]
        shift = wrap_near(q_plan[0], q, self.lower, self.upper) - q_plan[0]
        q_plan = q_plan + shift
        q_pre = self._pre_entry(q_plan)
        approach = task_line(self.arm, q, q_pre)
        entry = task_line(self.arm, q_pre, q_plan[0], n=6)
        path = np.vstack([approach[:-1], entry[:-1], q_plan])
        corner = float(np.sum(np.max(np.abs(np.diff(approach, axis=0)) / self.vmax, axis=1)))
        self._follow = PathFollower(path, self.vmax, c.speed_frac, c.kp, c.ramp, c.floor,
                                    slow=(corner,))
        self._entry_s = corner
        self._lift_dir = self._exit_direction(q_plan)
        self.phase = "approach"

    def _exit_direction(self, q_plan: np.ndarray) -> tuple[float, float]:
        """The planned tip direction over the plan's last ``exit_length`` m: the lift goes
        on along it (no turn against rule 4), but never flatter than 45 deg above the
        horizontal (turning clockwise towards up-and-back when it is)."""
        rz = self.arm.tip_rz(q_plan)
        d = np.linalg.norm(rz - rz[-1], axis=1)
        far = np.nonzero(d >= self.cfg.exit_length)[0]
        k = int(far[-1]) if len(far) else 0
        v = rz[-1] - rz[k]
        ang = math.atan2(v[1], v[0]) % (2 * math.pi) if np.hypot(*v) > 1e-9 else 0.5 * math.pi
        if 0.75 * math.pi < ang <= 1.5 * math.pi:  # back or down-back: turn clockwise
            ang = 0.75 * math.pi
        elif not 0.25 * math.pi <= ang <= 0.75 * math.pi:  # forward or down-forward
            ang = 0.25 * math.pi
        return math.cos(ang), math.sin(ang)

    def _pre_entry(self, q_plan: np.ndarray) -> np.ndarray:
        """Joints with the tip ``pre_entry`` m back along the plan's entry direction; the
        heading is the plan's first heading, extrapolated back at the plan's initial
        heading rate (rad per metre of tip travel) when ``smooth_entry``, so the straight
        entry line joins the plan without a jump in the joint velocities (a jump a learner
        blurs over a step, turning the tip against rule 4)."""
        arm = self.arm
        q0 = q_plan[0]
        rz = arm.tip_rz(q_plan)
        d = np.linalg.norm(rz - rz[0], axis=1)
        far = np.nonzero(d >= 0.005)[0]
        v = rz[far[0]] - rz[0] if len(far) else np.array([0.0, -1.0])
        v = v / max(float(np.hypot(*v)), 1e-9)
        p = rz[0] - self.cfg.pre_entry * v
        h0 = float(arm.heading_angle(q0))
        if self.cfg.smooth_entry and len(far):
            k = int(far[0])
            dh = (float(arm.heading_angle(q_plan[k])) - h0 + math.pi) % (2 * math.pi) - math.pi
            h0 -= self.cfg.pre_entry * dh / float(np.sum(np.linalg.norm(np.diff(rz[: k + 1], axis=0), axis=1)))
        try:
            return arm.ik(p[0], p[1], h0, q0[0], True, near=q0)
        except ValueError:
            return q0

    def _resync(self, q: np.ndarray) -> bool:
        """Continue the current dig from its path point closest to ``q``."""
        self._follow.locate(q, full=True)
        self._needs_plan = False
        return True

    # ----------------------------------------------------------------- acting
    def act(self, obs: np.ndarray, new_episode: bool = False) -> np.ndarray:
        """The action (float32 (4,)) for the current state (a function of the joints and
        the progress along the plan, not of time)."""
        if new_episode or self.env.decode_observation(obs).time_left >= 1.0:
            self.reset()
        if self._needs_plan:
            self.replan(obs)
        q = self._joints()
        f = self._follow
        if f is not None and not f.done:
            a = f.action(q)
            if not f.done:
                self.phase = "approach" if f.progress < self._entry_s else "dig"
                return a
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


def run_episode(env, expert: PlannerExpert, seed: int | None = None, record: bool = False,
                noise: float = 0.0) -> dict:
    """Run one expert episode; returns a dict of lists (``obs``, executed ``actions``,
    expert ``labels``, ``rewards``, step ``infos`` when ``record``), ``final_info``,
    ``last_obs`` and ``terminated``. ``seed`` seeds ``env.reset`` (and the noise);
    ``noise``: std of Gaussian noise added to the executed action (clipped to
    ``[-1, 1]``); the label is always the expert's own action."""
    rng = np.random.default_rng(None if seed is None else [int(seed), 7])
    labels: list[np.ndarray] = []

    def act(obs, first: bool) -> np.ndarray:
        label = expert.act(obs, new_episode=first)
        labels.append(label)
        if noise > 0:
            a = np.clip(label + noise * rng.standard_normal(label.shape), -1.0, 1.0)
            return a.astype(np.float32)
        return label

    ep = rollout(env, act, seed=seed, keep_infos=record)
    return {"obs": ep.obs, "actions": ep.actions, "labels": labels, "rewards": ep.rewards,
            "infos": ep.infos, "final_info": ep.final_info, "last_obs": ep.last_obs,
            "terminated": ep.terminated}


__all__ = ["PHASES", "ExpertConfig", "PlannerExpert", "run_episode"]
