"""The digging task: what an episode starts from, when it ends and whether it succeeded.

:meth:`DigTask.sample` draws an :class:`Episode` from the environment's random generator:
the terrain (flat, slope or smooth random, weighted; or one fixed terrain), the soil
parameters (:class:`~excav_gym.soil.SoilRandomization`), the target ``K_bf`` band and a
start configuration that holds the bucket tip 2-6 cm above the surface at ``x`` in
``[0.55, 0.85]`` m with the heading about -135 deg (elbow up, by closed-form IK).

:meth:`DigTask.outcome` judges every control step from a :class:`StepState` (the
quantities the environment measured) and returns an :class:`Outcome`: failure (a joint
at its limit, a clearance point below the soil surface, an arm link touching the
terrain), the bucket leaving the terrain after having been in it, successfully (holding
more than ``min_fill`` of the bucket volume, heading up within rule 7's cone, ``K_bf`` in
the band) or not, or the time limit. :data:`TERMINATION_REASONS` names every reason.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from excav_gym.config import RobotConfig, RuleConfig
from excav_gym.envs.config import TERRAIN_KINDS, TaskConfig
from excav_gym.envs.pose import Poser
from excav_gym.envs.surface import Surface
from excav_gym.planar_arm import PlanarArm
from excav_gym.plane import DigPlane
from excav_gym.rules import RULES, DigSamples
from excav_gym.soil import SoilParams
from excav_gym.terrain import GridSpec, Heightmap, flat, parse_spec, slope, smooth_random
from excav_gym.terrain_shapes import FAMILIES
from excav_gym.terrain_shapes import draw as draw_family

TERMINATION_REASONS = (
    "",
    "success",
    "left_terrain",
    "joint_limit",
    "arm_contact",
    "clearance",
    "time_limit",
)
"""Every value of ``Outcome.reason`` and ``info["terminated_reason"]`` ("" while the
episode runs); :meth:`DigTask.outcome` is their only source."""


@dataclass(frozen=True)
class Episode:
    """One episode's draw: terrain (on the env grid), its kind, soil, target band and the
    start (active joints ``q0`` and the tip's ``(r, z)``, heading angle, swing)."""

    terrain: Heightmap
    kind: str
    soil: SoilParams
    target: tuple[float, float]
    q0: np.ndarray
    start: tuple[float, float, float, float]


def parse_terrain(terrain) -> tuple[str, Heightmap | None]:
    """``terrain`` argument -> (mode, fixed map): ``None``/"mixed" -> weighted kinds;
    "flat"/"slope"/"random" -> that kind with random parameters; a family of
    :mod:`excav_gym.terrain_shapes` ("wide", "heldout") or one held-out shape ("mound",
    "trench", "step", "bumps", "tilt", "steep") -> drawn from it; a spec (``flat:Z``,
    ``slope:Z:DEG``, ``random:SEED``), a ``.npz`` path or a :class:`Heightmap` -> fixed."""
    if terrain is None or terrain == "mixed":
        return "mixed", None
    if isinstance(terrain, Heightmap):
        return "fixed", terrain
    if isinstance(terrain, str | os.PathLike):
        if str(terrain) in TERRAIN_KINDS or str(terrain) in FAMILIES:
            return str(terrain), None
        return "fixed", parse_spec(str(terrain))
    raise ValueError(
        f"terrain={terrain!r} is invalid: allowed None, 'mixed', {', '.join(map(repr, TERRAIN_KINDS))}, "
        "a spec flat:Z / slope:Z:DEG / random:SEED, a .npz path or a Heightmap"
    )


class DigTask:
    """Episode sampling and the step outcome for one environment configuration
    (``rules``: the success test's rule 7 cone; default :class:`RuleConfig`)."""

    def __init__(
        self,
        cfg: TaskConfig,
        robot: RobotConfig,
        arm: PlanarArm,
        grid: GridSpec,
        terrain=None,
        target: tuple[float, float] | None = None,
        start_x: float | None = None,
        rules: RuleConfig | None = None,
    ) -> None:
        self.cfg, self.robot, self.arm, self.grid = cfg, robot, arm, grid
        self.rules = rules if rules is not None else RuleConfig()
        self.mode, fixed = parse_terrain(terrain)
        self.fixed = grid.resample(fixed) if fixed is not None else None
        if target is not None:
            lo, hi = (float(v) for v in target)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
                raise ValueError(f"target={target!r} is invalid: (lo, hi) with 0 <= lo <= hi")
            target = (lo, hi)
        self.target = target
        if start_x is not None and not (0.3 <= float(start_x) <= 1.0):
            raise ValueError(f"start_x={start_x!r} is invalid: allowed [0.3, 1.0] m")
        self.start_x = None if start_x is None else float(start_x)
        self._poser = Poser(arm)
        w = np.asarray(cfg.terrain_weights, dtype=float)
        self._p = w / w.sum()

    # ----------------------------------------------------------------- terrain
    def _terrain(self, rng: np.random.Generator) -> tuple[str, Heightmap]:
        if self.fixed is not None:
            return "fixed", self.fixed
        if self.mode in FAMILIES:  # a terrain family or held-out shape (terrain_shapes)
            return draw_family(self.mode, rng, **self.grid.kwargs())
        kind = self.mode if self.mode != "mixed" else TERRAIN_KINDS[rng.choice(3, p=self._p)]
        c, g = self.cfg, self.grid.kwargs()
        if kind == "flat":
            return kind, flat(float(rng.uniform(*c.flat_z)), **g)
        if kind == "slope":
            return kind, slope(
                float(rng.uniform(*c.slope_z)), float(rng.uniform(*c.slope_deg)), **g
            )
        return kind, smooth_random(
            int(rng.integers(2**31 - 1)),
            float(rng.uniform(*c.random_z)),
            float(rng.uniform(*c.random_amplitude)),
            c.random_length_scale,
            max_tilt_deg=c.random_tilt_deg,
            **g,
        )

    # ----------------------------------------------------------------- start
    def start_ok(self, q: np.ndarray, hm: Heightmap) -> bool:
        """Joints inside the limits (with margin) and every arm point above the terrain."""
        lo, hi = self.robot.position_lower, self.robot.position_upper
        if any(not lo[i] + 0.05 <= q[i] <= hi[i] - 0.05 for i in range(4)):
            return False
        pose = self._poser.pose(q, (0.0, 0.0, 0.0, 0.0))
        surface = Surface(hm.heights, hm.origin, hm.resolution)
        x, y, z = pose.heel_world
        if z <= surface.height(x, y):
            return False
        return self._poser.lowest_clearance(pose, surface.height)[0] > 0.0

    def sample(self, rng: np.random.Generator, tries: int = 64,
               clear: Callable[[np.ndarray, Heightmap], bool] | None = None) -> Episode:
        """Draw an episode; raises ``RuntimeError`` when no valid start is found.

        ``clear(q, terrain)``: the engine's own test that the arm at ``q`` touches nothing
        (the environment's PyBullet contact query); a start must pass it as well as
        :meth:`start_ok`, whose spheres do not cover every link's collision shape."""
        c = self.cfg
        kind, hm = self._terrain(rng)
        soil = c.soil.sample(rng)
        if self.target is not None:
            target = self.target
        else:
            lo = float(rng.uniform(*c.target_lo))
            target = (lo, lo + c.target_width)
        offset = self.arm.offset
        for _ in range(tries):
            r = self.start_x if self.start_x is not None else float(rng.uniform(*c.start_x))
            swing = float(rng.uniform(*c.swing))
            x, y = DigPlane.xy_cs(math.cos(swing), math.sin(swing), r, offset)
            z = float(hm.height(x, y)) + float(rng.uniform(*c.start_clearance))
            heading = math.radians(float(rng.uniform(*c.start_heading_deg)))
            try:
                q = self.arm.ik(r, z, heading, swing, elbow_up=True)
            except ValueError:
                continue
            if self.start_ok(q, hm) and (clear is None or clear(q, hm)):
                return Episode(hm, kind, soil, target, q, (r, z, heading, swing))
        raise RuntimeError(
            f"no valid start found in {tries} tries on {kind} terrain {hm!r}: check "
            "TaskConfig.start_x / start_clearance / start_heading_deg"
        )

    def with_start(self, ep: Episode, q0,
                   clear: Callable[[np.ndarray, Heightmap], bool] | None = None) -> Episode:
        """``ep`` starting from the active joints ``q0`` instead (validated; ``clear`` as in
        :meth:`sample`)."""
        q = np.asarray(q0, dtype=float).reshape(-1)
        if q.shape != (4,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q0={q0!r} is invalid: 4 finite active-joint angles (rad)")
        if not self.start_ok(q, ep.terrain) or (clear is not None and not clear(q, ep.terrain)):
            raise ValueError(
                f"q0={q.tolist()} is invalid: a joint is within 0.05 rad of its limit or an "
                "arm link is not clear of the terrain"
            )
        pose = self._poser.pose(q, (0.0, 0.0, 0.0, 0.0))
        start = (pose.tip[0], pose.tip[1], pose.heading_angle, pose.swing)
        return replace(ep, q0=q, start=start)


    # ----------------------------------------------------------------- outcome
    def outcome(self, st: StepState, arm_contacts: Callable[[], tuple[str, ...]]) -> Outcome:
        """Termination, truncation, reason and success after one control step.

        ``arm_contacts`` queries the arm links touching the terrain; it is called only
        when no joint is at its limit and no clearance point is below the surface."""
        c = self.cfg
        reason, contacts = "", ()
        if joint_at_limit(st.q, self.robot, c.joint_limit_margin):
            reason = "joint_limit"
        elif st.clearance < 0.0:
            reason = "clearance"
        else:
            contacts = arm_contacts()
            if contacts:
                reason = "arm_contact"
        ok = False
        if not reason and st.was_in_soil and not st.in_soil and st.heel_depth <= 0.0:
            ok = success(st.held_volume, self.robot.bucket.volume, c.min_fill, st.heading,
                         self.rules, st.kbf, st.target)
            reason = "success" if ok else "left_terrain"
        terminated = bool(reason)
        truncated = not terminated and st.steps >= st.horizon
        if truncated:
            reason = "time_limit"
        return Outcome(terminated, truncated, reason, ok, contacts)


@dataclass(frozen=True)
class StepState:
    """What :meth:`DigTask.outcome` judges, measured after a control step.

    ``q`` active joints (rad); ``clearance`` lowest height (m) of an arm point's body above
    the current soil surface; ``in_soil`` the tip below the reference (pre-dig) surface now,
    ``was_in_soil`` at any step of the episode so far (this one included); ``heel_depth``
    (m) of the bucket heel below the reference surface; ``held_volume`` (m^3) the soil in
    the bucket; ``heading`` the unit in-plane heading ``(h_r, h_z)``; ``kbf`` the fill
    factor so far and ``target`` its band; ``steps`` taken of ``horizon``.
    """

    q: np.ndarray
    clearance: float
    in_soil: bool
    was_in_soil: bool
    heel_depth: float
    held_volume: float
    heading: tuple[float, float]
    kbf: float
    target: tuple[float, float]
    steps: int
    horizon: int


@dataclass(frozen=True)
class Outcome:
    """The task's verdict on a step: ``reason`` is one of :data:`TERMINATION_REASONS`
    ("" while running); ``contacts`` the arm links found touching the terrain."""

    terminated: bool
    truncated: bool
    reason: str
    is_success: bool
    contacts: tuple[str, ...] = ()


def joint_at_limit(q: np.ndarray, robot: RobotConfig, margin: float) -> bool:
    """An active joint within ``margin`` (rad) of its limit."""
    lo, hi = robot.position_lower, robot.position_upper
    return any(q[i] <= lo[i] + margin or q[i] >= hi[i] - margin for i in range(4))


def heading_up(h: tuple[float, float], rules: RuleConfig) -> bool:
    """Rule 7 holds for the heading ``h`` (inside the exit cone about up)."""
    s = DigSamples(
        p=np.zeros((2, 2)),
        t=np.zeros((2, 2)),
        h=np.array([h, h], dtype=float),
        surface_z=np.zeros(2),
        surface_slope=np.zeros(2),
    )
    return RULES["rule7"](s, rules, False).worst <= 0.0


def success(held: float, volume: float, min_fill: float, h, rules, kbf: float, target) -> bool:
    """The success test on leaving the terrain."""
    return held > min_fill * volume and heading_up(h, rules) and target[0] <= kbf <= target[1]
