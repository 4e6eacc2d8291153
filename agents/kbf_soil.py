"""The paper's Section V-A in simulation: requested ``K_bf`` against the soil actually dug.

For one condition (terrain spec x finish time) and one ``K_bf`` level, each trial

1. resets ``ExcavGym/UR5Dig-v0`` on the condition's fixed terrain with seed ``seed + i``:
   the soil parameters (density, friction, cohesion, repose angle, ...) and the start
   (tip ``x``, 2-6 cm above the surface, heading) come from the env's own randomisation;
2. plans, with the one-stage planner (length objective, the expert's rules), a dig that
   starts under the tip, with the requested band ``(K, K + kbf_width)`` and the fixed
   total time ``finish_time`` (:class:`planners.request.PlanRequest` ``finish_time``);
3. executes it with the expert's tracker (:mod:`agents.expert`): the expert's approach
   and entry lines (:class:`agents.reference.PathFollower`), then the planned joint path
   **in time** -- the reference ``q(t), qd(t)`` of the plan, feed-forward velocity plus
   the expert's P pull (``kp``) -- so the finish time is the executed dig time (the
   expert's own follower runs every path at one cruise speed, which would erase the
   5 s / 10 s factor), then the expert's lift until the env sees the bucket leave the soil;
4. records, when the episode ends with the bucket out of the soil, the held soil weight
   ``held_volume * density * g`` (N: the soil model's held mass times ``g``), the fill
   fraction of the bucket, the achieved ``K_bf`` and the cut, spilled and pushed
   (displaced) volumes summed over the episode.

:func:`run_level` is called by ``python -m planners reproduce`` (which imports this
module lazily: the planners library never imports ``agents`` at module level).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from agents.config import ExpertConfig
from agents.expert import PlannerExpert
from agents.reference import PathFollower, task_line, wrap_near
from excav_gym.soil import GRAVITY
from planners.one_stage import plan as one_stage_plan
from planners.request import PlanRequest
from planners.threads import solver_threads

EXTRA_STEPS = 80
"""Control steps (0.1 s) allowed beyond the finish time (approach, entry, lift)."""


class TimedPlanExpert(PlannerExpert):
    """:class:`~agents.expert.PlannerExpert` that plans a fixed band with a fixed finish
    time and tracks the dig in time (see the module docstring)."""

    def __init__(self, env, band: tuple[float, float], finish_time: float,
                 config: ExpertConfig | None = None, n_starts: int = 4) -> None:
        self.band = (float(band[0]), float(band[1]))
        self.finish_time = float(finish_time)
        cfg = config or ExpertConfig()
        super().__init__(env, replace(cfg, n_starts=n_starts))
        self.plan_messages: list[str] = []

    def _band(self, target):  # the requested band itself, not the target shrunk
        return self.band

    def _solve(self, x: float, y: float, band, seed: int):
        c = self.cfg
        req = PlanRequest(
            terrain=self.env.reference_terrain, start_x=float(x), start_y=float(y),
            kbf=tuple(band), objective="length", finish_time=self.finish_time,
            vmax=float(self.robot.velocity_cap), n_starts=c.n_starts, min_feasible=1,
            max_iter=c.max_iter, seed=int(seed), robot=self.robot,
            rules=c.plan_rules(self.env.rules),
        )
        t0 = time.perf_counter()
        try:
            with solver_threads():
                res = one_stage_plan(req)
        except ValueError as err:
            self.plan_messages.append(str(err))
            res = None
        self.plan_time_s += time.perf_counter() - t0
        self.plans += 1
        if res is not None:
            self.plan_messages.append(res.message)
        return res

    def reset(self) -> None:
        super().reset()
        self._dig_t = None
        self._shift = np.zeros(4)

    def _build(self, q: np.ndarray, res) -> None:
        c = self.cfg
        q0 = res.sample(0.0)[0][0, :4]
        self._shift = wrap_near(q0, q, self.lower, self.upper) - q0
        tq = np.linspace(0.0, res.duration, c.path_points)
        q_plan = res.sample(tq)[0][:, :4] + self._shift
        q_pre = self._pre_entry(q_plan)
        approach = task_line(self.arm, q, q_pre)
        entry = task_line(self.arm, q_pre, q_plan[0], n=6)
        path = np.vstack([approach[:-1], entry])
        corner = float(np.sum(np.max(np.abs(np.diff(approach, axis=0)) / self.vmax, axis=1)))
        self._follow = PathFollower(path, self.vmax, c.speed_frac, c.kp, c.ramp, c.floor,
                                    slow=(corner,))
        self._entry_s = corner
        self._lift_dir = self._exit_direction(q_plan)
        self._dig_t = None
        self.phase = "approach"

    def act(self, obs: np.ndarray, new_episode: bool = False) -> np.ndarray:
        if new_episode or self.env.decode_observation(obs).time_left >= 1.0:
            self.reset()
        if self._needs_plan:
            self.replan(obs)
        q = self._joints()
        f, res = self._follow, self.last_plan
        if f is not None and not f.done and self._dig_t is None:
            a = f.action(q)
            if not f.done:
                self.phase = "approach"
                return a
            self._dig_t = 0.0
        if f is not None and self._dig_t is not None and res is not None:
            t = self._dig_t + self.dt  # the reference one control step ahead
            if t <= res.duration + 1e-9:
                self._dig_t = t
                qr, qdr, _ = res.sample(t)
                v = qdr[0, :4] + self.cfg.kp * (qr[0, :4] + self._shift - q)
                self.phase = "dig"
                return np.clip(v / self.vmax, -1.0, 1.0).astype(np.float32)
        self.phase = "lift"
        return self._lift(q)


def make_env(terrain: str, band: tuple[float, float], finish_time: float):
    """``ExcavGym/UR5Dig-v0`` on a fixed terrain with the target band ``band``."""
    import gymnasium as gym

    import excav_gym  # noqa: F401  (registers the ids)

    steps = int(math.ceil(finish_time / 0.1)) + EXTRA_STEPS
    return gym.make("ExcavGym/UR5Dig-v0", terrain=terrain, target=tuple(band),
                    max_episode_steps=steps, config={"horizon": steps})


def run_trial(env, expert: TimedPlanExpert, seed: int) -> dict[str, Any]:
    """One seeded trial; the measurements at the end of the episode."""
    from agents.rollout import rollout

    phases: list[str] = []
    sums = {"cut_volume": 0.0, "spilled_volume": 0.0, "displaced_volume": 0.0}
    dig_steps = [0]

    def act(obs, first):
        a = expert.act(obs, new_episode=first)
        phases.append(expert.phase)
        if expert.phase == "dig":
            dig_steps[0] += 1
        return a

    def on_step(tr):
        for k in sums:
            sums[k] += float(tr.info[k])

    start = {}

    def on_reset(obs, info):
        u = env.unwrapped
        start["x"] = float(u.pose_at(u.joint_positions()).tip_world[0])

    plans0, t0 = expert.plans, expert.plan_time_s
    ep = rollout(env, act, seed=seed, on_reset=on_reset, on_step=on_step)
    u = env.unwrapped
    info = ep.final_info
    density = float(u.soil.params.density)
    held = float(info["excavated_volume"])
    volume = float(u.robot.bucket.volume)
    res = expert.last_plan if expert.plans > plans0 else None
    planned = res is not None and res.success
    out_of_soil = info["terminated_reason"] in ("success", "left_terrain")
    return {
        "seed": int(seed),
        "planned": bool(planned),
        "plan_kbf": float(res.kbf) if planned else None,
        "plan_duration": float(res.duration) if planned else None,
        "plan_time_s": float(expert.plan_time_s - t0),
        "start_x": start.get("x"),
        "density": density,
        "repose_deg": math.degrees(float(u.soil.params.repose_angle)),
        "held_volume": held,
        "weight_n": held * density * GRAVITY,
        "fill": held / volume,
        "full_weight_n": volume * density * GRAVITY,
        "kbf": float(info["kbf"]),
        "cut_volume": sums["cut_volume"],
        "spilled_volume": sums["spilled_volume"],
        "pushed_volume": sums["displaced_volume"],
        "dig_time_s": 0.1 * dig_steps[0],
        "steps": ep.steps,
        "reason": info["terminated_reason"],
        "out_of_soil": bool(out_of_soil),
        "is_success": bool(info["is_success"]),
        "valid": bool(planned and out_of_soil),
    }


def run_level(terrain: str, finish_time: float, kbf: float, kbf_width: float,
              trials: int, seed: int = 0, n_starts: int = 4) -> dict[str, Any]:
    """``trials`` seeded trials (seeds ``seed .. seed + trials - 1``) of one condition at
    one ``K_bf`` level; the trials and their mean / std weight over the valid ones."""
    t0 = time.perf_counter()
    band = (float(kbf), float(kbf) + float(kbf_width))
    env = make_env(terrain, band, finish_time)
    try:
        expert = TimedPlanExpert(env, band, finish_time, n_starts=n_starts)
        rows = []
        for i in range(trials):
            rows.append(run_trial(env, expert, seed + i))
    finally:
        env.close()
    w = np.array([r["weight_n"] for r in rows if r["valid"]], dtype=float)
    return {
        "terrain": terrain, "finish_time": float(finish_time), "kbf": float(kbf),
        "band": list(band), "trials": rows, "weights_n": [r["weight_n"] for r in rows],
        "valid": int(len(w)),
        "mean_n": float(w.mean()) if len(w) else None,
        "std_n": float(w.std()) if len(w) else None,
        "wall_time_s": time.perf_counter() - t0,
    }


__all__ = ["TimedPlanExpert", "make_env", "run_level", "run_trial"]
