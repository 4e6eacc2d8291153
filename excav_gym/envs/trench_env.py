"""``UR5TrenchEnv`` (``ExcavGym/UR5Trench-v0``): lower a region to a target height in
repeated dig cycles (the paper's Section V-D productivity task) - a semi-MDP.

One step is one whole cycle (:mod:`excav_gym.envs.trench_cycle`): approach, dig (the
one-stage planner + the expert's tracking in PyBullet, measured against the terrain at
the start of this dig), lift, swing, dump on the spoil area, return.

Action ``Box(-1, 1, (2,))``: ``a[0]`` the entry ``x`` (linear onto
``TrenchConfig.entry_range``, default 0.42-0.85 m, on the swing-0 digging plane; the dig
pulls towards the robot from there), ``a[1]`` the requested ``K_bf`` (linear onto
``kbf_range``, default 1-4; the planner gets ``K_bf +- kbf_band``). Out-of-range values
are clipped, NaN/inf or a wrong shape raise ``ValueError`` (as ``UR5Dig-v0``).

Observation (float32, ``profile_points + 3``): the region's height profile relative to
the target (highest node of each of ``profile_points`` bins along ``x``, divided by
``PROFILE_SCALE`` m, clipped to +-4), time used / ``max_cycles * TIME_SCALE`` s, cycles
done / ``max_cycles``, last cycle's collected volume / bucket volume (all clipped). With
``TrenchConfig.obs_history`` (opt-in) 3 more (``profile_points + 6``): the last request as
its action (entry, K_bf in [-1, 1]; 0, 0 before the first) and the consecutive requests
that ran no dig / ``max_cycles``.

Reward: ``w_removed * removed / V_bucket - w_time * cycle_time -
infeasible_penalty * (request infeasible) - w_cost * cost``, ``removed`` the drop of the
region's volume above the target height this cycle (m^3), ``cost`` the cycle's eight rule
costs summed (``info["cost"]``; ``w_cost`` is 0 by default, the trench job sets it).

Success (``is_success``, terminates): every grid node of the region - ``x`` in
``[region[0], region[1]]`` and ``|y - y_c| <= region_half_width`` (0.02 m; ``y_c`` the
swing-0 digging plane's ``y``, 0.109 m, the arm's lateral offset: the UR5's line ``y = 0``
of the paper maps to this plane) - at or below ``target_height + tolerance`` (5 mm).
Truncation after ``max_cycles`` cycles. Terrain: ``terrain=None``/"train" draws flat,
slope or bumps around -0.1 m per reset; "heldout" step or mound; a spec or ``.npz`` is
fixed. Soil parameters: ``TrenchConfig.soil`` (fixed; the default soil).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from excav_gym.config import from_dict
from excav_gym.envs.trench_cycle import (
    CycleRunner,
    Region,
    TrenchConfig,
    parse_trench_terrain,
    trench_terrain,
)
from excav_gym.heightmap import Heightmap

PROFILE_SCALE = 0.05
"""m per observation unit of the profile."""
TIME_SCALE = 60.0
"""s per cycle of the time feature's normalisation."""

TRENCH_INFO_KEYS: tuple[str, ...] = (
    "cost", *(f"cost_rule{i}" for i in range(1, 9)), "removed_volume", "collected_volume",
    "spilled_volume", "dumped_volume", "cycle_time", "dig_time", "move_time", "total_time",
    "cycles", "region_done", "is_success", "feasible", "dig_reason", "entry_x", "kbf_request",
    "kbf", "region_above_volume", "spoil_volume", "held_volume", "total_volume",
    "volume_error", "terrain_kind",
)
"""The keys of every ``info`` (reset and step); all deterministic per seed (wall-clock
figures such as the planning time are on :attr:`UR5TrenchEnv.last_cycle`)."""


def _action(action: Any) -> np.ndarray:
    a = np.asarray(action, dtype=np.float64).reshape(-1)
    if a.shape != (2,):
        raise ValueError(f"action has shape {np.shape(action)}: 2 values in [-1, 1] "
                         "(entry position, K_bf) are required")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action contains NaN or inf: {a.tolist()}; expected finite values "
                         "in [-1, 1]")
    return np.clip(a, -1.0, 1.0)


class UR5TrenchEnv(gym.Env):
    """Lower the region to the target height in as little time as possible.

    ``render_mode``: ``None`` or ``"rgb_array"`` (``render_width``/``render_height``
    pixels; one frame per cycle, so ``gymnasium.wrappers.RecordVideo`` works). Keyword
    arguments: ``terrain``, ``region``, ``target_height``, ``max_cycles`` (the
    DESIGN interface) and ``config`` (a :class:`TrenchConfig` or a dict of its fields;
    the four override it); ``executor``: who digs each cycle (default ``None``: the
    planner expert; or a learned dig policy, :func:`agents.dig_executor.load_executor`).
    :meth:`action_for` maps physical ``(entry_x, K_bf)`` to an
    action; :meth:`profile_line` gives the terrain along the plane (for plots).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(self, render_mode: str | None = None, *, terrain: Any = None,
                 region: tuple[float, float] | None = None,
                 target_height: float | None = None, max_cycles: int | None = None,
                 config: TrenchConfig | dict | None = None, render_width: int = 320,
                 render_height: int = 240, executor: Any = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r} is invalid; allowed: None, "
                             + ", ".join(map(repr, self.metadata["render_modes"])))
        self.render_mode = render_mode
        cfg = config if isinstance(config, TrenchConfig) else from_dict(TrenchConfig, config)
        over: dict = {}
        if region is not None:
            over["region"] = tuple(float(v) for v in region)
        if target_height is not None:
            over["target_height"] = float(target_height)
        if max_cycles is not None:
            over["max_cycles"] = int(max_cycles)
        self.cfg = cfg = replace(cfg, **over) if over else cfg
        self.kinds, self.fixed = parse_trench_terrain(terrain)
        self.runner = CycleRunner(cfg, render_mode=render_mode, render_width=render_width,
                                  render_height=render_height, executor=executor)
        if self.fixed is not None:
            self.fixed = self.runner.inner.task.grid.resample(self.fixed)
        self._template = self.runner.inner.grid.template()
        self.region = Region(cfg, self._template, self.runner.y_c)
        self._vbucket = float(self.runner.robot.bucket.volume)
        n = cfg.profile_points
        lo = np.concatenate([np.full(n, -4.0), [0.0, 0.0, 0.0]])
        hi = np.concatenate([np.full(n, 4.0), [4.0, 1.0, 2.0]])
        if cfg.obs_history:
            lo, hi = np.concatenate([lo, [-1.0, -1.0, 0.0]]), np.concatenate([hi, [1.0, 1.0, 1.0]])
        lo, hi = lo.astype(np.float32), hi.astype(np.float32)
        self.observation_space = spaces.Box(lo, hi, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        dx, dy = (math.cos(cfg.dump_swing), math.sin(cfg.dump_swing))
        from excav_gym.plane import DigPlane
        px, py = DigPlane.xy_cs(dx, dy, cfg.dump_r, self.runner.y_c)
        gx, gy = np.meshgrid(self._template.xs, self._template.ys, indexing="ij")
        self._spoil = np.hypot(gx - px, gy - py) <= 0.15
        self._started = False

    # ----------------------------------------------------------------- mapping
    def action_for(self, entry_x: float, kbf: float) -> np.ndarray:
        """The action requesting entry ``entry_x`` (m) and ``K_bf`` ``kbf`` (clipped)."""
        c = self.cfg

        def to(v, lo, hi):
            return float(np.clip(2.0 * (v - lo) / (hi - lo) - 1.0, -1.0, 1.0))

        return np.array([to(entry_x, *c.entry_range), to(kbf, *c.kbf_range)], dtype=np.float32)

    def decode_action(self, action: Any) -> tuple[float, float]:
        """``(entry_x, K_bf)`` of an action (validated, clipped)."""
        a = _action(action)
        c = self.cfg
        (e0, e1), (k0, k1) = c.entry_range, c.kbf_range
        return e0 + (a[0] + 1.0) * 0.5 * (e1 - e0), k0 + (a[1] + 1.0) * 0.5 * (k1 - k0)

    # ----------------------------------------------------------------- measures
    @property
    def heights(self) -> np.ndarray:
        """The soil heights now (m, the grid of :attr:`terrain`)."""
        return self.runner.soil.heights

    @property
    def terrain(self) -> Heightmap:
        return self.runner.heightmap()

    def profile_line(self, xs: np.ndarray) -> np.ndarray:
        """Heights (m) now along the swing-0 digging plane at world ``xs``."""
        return self.terrain.height(np.asarray(xs, float), np.full(len(xs), self.runner.y_c))

    def _observation(self) -> np.ndarray:
        c = self.cfg
        prof = np.clip(self.region.profile(self.heights) / PROFILE_SCALE, -4.0, 4.0)
        extra = [min(self._time / (c.max_cycles * TIME_SCALE), 4.0),
                 min(self._cycles / c.max_cycles, 1.0),
                 min(self._last_collected / self._vbucket, 2.0)]
        if c.obs_history:
            extra += [*self._last_action, min(self._no_dig / c.max_cycles, 1.0)]
        return np.concatenate([prof, extra]).astype(np.float32)

    def _info(self, res=None, removed: float = 0.0) -> dict[str, Any]:
        costs = res.costs if res is not None else np.zeros(8)
        soil = self.runner.soil
        total = float(soil.total_volume())
        above = self.region.above(self.heights)
        info: dict[str, Any] = {"cost": float(np.sum(costs))}
        for i in range(8):
            info[f"cost_rule{i + 1}"] = float(costs[i])
        info.update({
            "removed_volume": float(removed),
            "collected_volume": float(res.collected_volume) if res else 0.0,
            "spilled_volume": float(res.spilled_volume) if res else 0.0,
            "dumped_volume": float(res.dumped_volume) if res else 0.0,
            "cycle_time": float(res.cycle_time) if res else 0.0,
            "dig_time": float(res.dig_time) if res else 0.0,
            "move_time": float(res.move_time) if res else 0.0,
            "total_time": float(self._time),
            "cycles": int(self._cycles),
            "region_done": self.region.done(self.heights),
            "is_success": self.region.done(self.heights),
            "feasible": bool(res.feasible) if res else True,
            "dig_reason": res.reason if res else "",
            "entry_x": float(res.entry_x) if res else 0.0,
            "kbf_request": float(self._kbf_req),
            "kbf": float(res.kbf) if res else 0.0,
            "region_above_volume": above,
            "spoil_volume": float((self.heights - self._h0)[self._spoil].sum()) * self.region.cell_area,
            "held_volume": float(soil.held_volume),
            "total_volume": total,
            "volume_error": abs(total - self._total0) / max(abs(self._total0), 1e-12),
            "terrain_kind": self._kind,
        })
        return info

    # ----------------------------------------------------------------- API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}; none are allowed")
        rng = self.np_random
        if self.fixed is not None:
            self._kind, hm = "fixed", self.fixed
        else:
            self._kind = self.kinds[int(rng.integers(len(self.kinds)))]
            hm = trench_terrain(self._kind, rng)
        self.runner.load(hm, self.cfg.soil)
        self._h0 = self.heights.copy()
        self._total0 = float(self.runner.soil.total_volume())
        self._time, self._cycles, self._last_collected, self._kbf_req = 0.0, 0, 0.0, 0.0
        self._last_action, self._no_dig = (0.0, 0.0), 0
        self._started = True
        return self._observation(), self._info()

    def step(self, action):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = _action(action)
        entry_x, kbf = self.decode_action(a)
        c = self.cfg
        self._last_action = (float(a[0]), float(a[1]))
        before = self.region.above(self.heights)
        seed = int(self.np_random.integers(2**31 - 1))
        res = self.runner.run(float(entry_x), float(kbf), seed)
        removed = before - self.region.above(self.heights)
        self._time += res.cycle_time
        self._cycles += 1
        self._last_collected = res.collected_volume
        self._kbf_req = kbf
        self._no_dig = 0 if res.feasible else self._no_dig + 1
        info = self._info(res, removed)
        reward = (c.w_removed * removed / self._vbucket - c.w_time * res.cycle_time
                  - (0.0 if res.feasible else c.infeasible_penalty) - c.w_cost * info["cost"])
        self.last_cycle = res
        terminated = bool(info["region_done"])
        truncated = not terminated and self._cycles >= c.max_cycles
        return self._observation(), float(reward), terminated, truncated, info

    def render(self):
        """``rgb_array``: the PyBullet camera image (uint8 ``(H, W, 3)``) of the arm at its
        pose after the last cycle (the ready pose) over the soil now. One frame per step
        (one dig cycle), so ``RecordVideo`` records a frame per cycle."""
        if self.render_mode is None:
            gym.logger.warn('render() called with render_mode=None; make the env with '
                            'render_mode="rgb_array"')
            return None
        if not self._started:
            raise RuntimeError("call reset() before render()")
        return self.runner.render()

    def close(self) -> None:
        runner = getattr(self, "runner", None)
        if runner is not None:
            runner.close()
        super().close()


__all__ = ["TRENCH_INFO_KEYS", "TrenchConfig", "UR5TrenchEnv"]
