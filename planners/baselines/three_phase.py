"""The classical three-phase excavation baseline (Singh 1995, as the paper uses it).

The bucket-tip path in the digging plane is

1. **penetration**: a straight line of length ``l_p`` from the entry point, ``alpha_p``
   below the surface tangent, towards the robot;
2. **drag**: a straight line of length ``l_d`` towards the robot, horizontal
   (``drag="horizontal"``) or parallel to the surface tangent at the entry
   (``drag="surface"``);
3. **curl**: a circular arc of radius ``r``, tangent to the drag, turning the translation
   clockwise up towards vertical until the tip reaches the surface; if the arc is
   vertical before it reaches the surface, a vertical line finishes the exit.

Penetration and drag are pure translations (as in the classical scheme): the heading is
constant, ``heading_lead`` counter-clockwise of the penetration direction (so the entry
heading satisfies rule 6 and the plate never presses the soil, rule 5). Through the curl
the heading rotates clockwise, linearly in the turned angle of the arc, to the least
rotated heading that rule 7 accepts (``exit_margin`` inside the exit heading cone), but
at least ``exit_lead`` counter-clockwise of the exit translation (rule 5); rule 8 holds
as the rotation is monotone. Rotating the bucket as little as the rules allow is the
schedule most favourable to the baseline's joint length. Joints come from the
closed-form IK (batched, continuous); each phase is executed rest-to-rest with a
trapezoidal velocity profile in joint-space arc length, time-scaled to the tightest
duration within the joint velocity and acceleration limits
(:class:`~planners.baselines.geometry.RestToRestPath`). A trapezoid with short ramps is
close to the constant joint speed that minimises the paper's length measure for a given
path, so the baseline is timed in its own favour.

:func:`plan` searches a grid over ``(l_p, alpha_p, l_d, r)`` exhaustively for the plan with
the smallest joint length (the paper's Eq., :attr:`planners.problem.DenseCheck.joint_length`)
that passes the same dense check as every other method. The drag lengths of the grid are
spread over the interval that gives a fill factor inside the requested range (the swept
volume is affine in ``l_d`` on a plane surface), so no grid point is wasted on a
``K_bf`` that cannot pass. Path geometry, IK and the fill-factor screening are vectorised
over the whole grid; candidates are then fully evaluated in order of a joint-length lower
bound until no remaining candidate can beat the best one found.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from excav_gym.config import RuleConfig
from excav_gym.swept_volume import fill_factor, swept_volume
from planners.baselines.geometry import RestToRestPath, batch_ik
from planners.problem import (
    DENSE_SAMPLES,
    DenseCheck,
    Setting,
    check_setting,
    dense_check,
    make_setting,
    no_trajectory,
    result_from,
)
from planners.request import PlanRequest
from planners.result import PlanResult
from planners.trajectory import full_joint_sampler

METHOD = "three-phase"
BOUND_SAFETY = 0.98
"""The joint-length bound from the dense geometric path is shrunk by this factor before
pruning (the dense check's 241 chords are a slightly shorter polyline than the path)."""


@dataclass(frozen=True)
class ThreePhaseParams:
    """One three-phase excavation: lengths in m, angle in rad."""

    l_p: float
    alpha_p: float
    l_d: float
    r: float

    def as_dict(self) -> dict[str, float]:
        d = asdict(self)
        d["alpha_p_deg"] = math.degrees(self.alpha_p)
        return d


@dataclass(frozen=True)
class ThreePhaseGrid:
    """The search grid. ``l_d`` is not listed: ``n_drag`` drag lengths are spread over
    the fill-factor-feasible interval (``kbf_inset`` of the range kept clear at both
    ends) for every ``(l_p, alpha_p, r)``. Angles in degrees, lengths in m.

    The default bounds are the classical, bucket-sized scheme (the bucket's plate is
    0.07 m): penetration up to 0.1 m, curl radius up to 0.1 m. The optimum sits on
    those bounds (long shallow penetration, wide curl), so the result depends on them:
    :data:`WIDE_GRID` lifts them until the optimum is inside the grid, where the drag
    vanishes and the "three-phase" path degenerates to a penetrate-and-scoop.
    ``exit_heading``: ``"least"`` rotates the bucket only as far as rule 7 needs
    (favours the baseline), ``"follow"`` ends ``exit_lead_deg`` counter-clockwise of
    the exit translation (the bucket curls with the tip).
    """

    l_p: tuple[float, ...] = (0.02, 0.035, 0.05, 0.065, 0.08, 0.1)
    alpha_p_deg: tuple[float, ...] = (20.0, 25.0, 30.0, 40.0, 50.0, 60.0)
    r: tuple[float, ...] = (0.02, 0.035, 0.05, 0.07, 0.1)
    n_drag: int = 4
    kbf_inset: float = 0.12
    drag: str = "horizontal"
    heading_lead_deg: float = 5.0
    exit_heading: str = "least"
    exit_lead_deg: float = 10.0
    exit_margin_deg: float = 3.0
    samples: tuple[int, int, int] = (90, 120, 200)
    max_full_evals: int = 2000
    prune: bool = True

    def __post_init__(self) -> None:
        if self.exit_heading not in ("follow", "least"):
            raise ValueError(f"exit_heading={self.exit_heading!r} is invalid; allowed: follow, least")
        if self.drag not in ("horizontal", "surface"):
            raise ValueError(f"drag={self.drag!r} is invalid; allowed: horizontal, surface")
        if self.n_drag < 1:
            raise ValueError(f"n_drag={self.n_drag} is invalid: it must be >= 1")
        if not 0.0 <= self.kbf_inset < 0.5:
            raise ValueError(f"kbf_inset={self.kbf_inset} is invalid: allowed [0, 0.5)")
        for name in ("l_p", "r"):
            if not all(v > 0 for v in getattr(self, name)):
                raise ValueError(f"{name}={getattr(self, name)} is invalid: lengths must be > 0")
        if not all(0.0 < a < 90.0 for a in self.alpha_p_deg):
            raise ValueError(f"alpha_p_deg={self.alpha_p_deg} is invalid: allowed (0, 90) deg")

    @property
    def size(self) -> int:
        return len(self.l_p) * len(self.alpha_p_deg) * len(self.r) * self.n_drag


SMALL_GRID = ThreePhaseGrid(
    l_p=(0.035, 0.05, 0.065), alpha_p_deg=(40.0, 55.0), r=(0.035, 0.05), n_drag=2,
)
"""A quick grid for tests and smoke runs."""

WIDE_GRID = ThreePhaseGrid(
    l_p=(0.04, 0.08, 0.12, 0.16, 0.2, 0.25, 0.3),
    alpha_p_deg=(16.0, 18.0, 20.0, 25.0, 30.0, 40.0, 50.0),
    r=(0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.6),
)
"""Bounds lifted until the optimum is inside (sensitivity of Table I to the grid)."""

GRIDS = {"default": ThreePhaseGrid(), "small": SMALL_GRID, "wide": WIDE_GRID}
"""Named grids (the ``compare --three-phase-grid`` choices)."""


# ----------------------------------------------------------------------------- geometry


@dataclass
class TipPaths:
    """Tip paths of ``C`` candidates, by phase: ``rz [C, P_k, 2]``, ``heading [C, P_k]``."""

    params: np.ndarray  # [C, 4] l_p, alpha_p, l_d, r
    phases_rz: list[np.ndarray]
    phases_h: list[np.ndarray]
    valid: np.ndarray  # [C]
    curl_angle: np.ndarray  # [C] turned angle of the arc (rad)
    exit_length: np.ndarray  # [C] vertical exit line (m)

    @property
    def rz(self) -> np.ndarray:
        """The whole path ``[C, P, 2]`` (phase end points not repeated)."""
        parts = [self.phases_rz[0]] + [p[:, 1:] for p in self.phases_rz[1:]]
        return np.concatenate(parts, axis=1)

    @property
    def heading(self) -> np.ndarray:
        parts = [self.phases_h[0]] + [h[:, 1:] for h in self.phases_h[1:]]
        return np.concatenate(parts, axis=1)


def _surface(setting: Setting, r: np.ndarray) -> np.ndarray:
    return setting.terrain.profile(setting.plane, r)[0]


def tip_paths(
    setting: Setting, params: np.ndarray, grid: ThreePhaseGrid, rules: RuleConfig | None = None
) -> TipPaths:
    """Vectorised tip paths and headings of the candidates ``params [C, 4]``.

    ``rules``: the rules the plan is judged by (default ``setting.rules``); only the exit
    heading cone is read, to place the final heading.
    """
    rules = rules or setting.rules
    params = np.atleast_2d(np.asarray(params, dtype=float))
    l_p, alpha, l_d, rad = params.T
    C = len(params)
    r0 = setting.r_start
    z0, s0 = setting.terrain.profile(setting.plane, np.array([r0]))
    z0, tilt = float(z0[0]), float(np.arctan(s0[0]))
    p0 = np.array([r0, z0])
    th_p = tilt - np.pi + alpha  # penetration translation angle
    th_d = np.full(C, -np.pi if grid.drag == "horizontal" else tilt - np.pi)
    lead = math.radians(grid.heading_lead_deg)
    exit_lead = math.radians(grid.exit_lead_deg)
    psi_top = -1.5 * np.pi + rules.exit_heading_cone - math.radians(grid.exit_margin_deg)
    psi0 = th_p + lead

    n_p, n_d, n_c = grid.samples
    u = np.linspace(0.0, 1.0, n_p)
    pen = p0 + (u[None, :, None] * l_p[:, None, None]) * np.stack([np.cos(th_p), np.sin(th_p)], -1)[:, None]
    p1 = pen[:, -1]
    u = np.linspace(0.0, 1.0, n_d)
    drag = p1[:, None] + (u[None, :, None] * l_d[:, None, None]) * np.stack(
        [np.cos(th_d), np.sin(th_d)], -1)[:, None]
    p2 = drag[:, -1]
    valid = (_surface(setting, p1[:, 0]) - p1[:, 1] > 1e-3) & (_surface(setting, p2[:, 0]) - p2[:, 1] > 1e-3)

    # curl: centre on the clockwise side of the drag direction
    centre = p2 + rad[:, None] * np.stack([np.sin(th_d), -np.cos(th_d)], -1)

    def arc(phi):  # phi [C, ...] turned angle -> tip [C, ..., 2]
        ext = (C,) + (1,) * (phi.ndim - 1)
        th = th_d.reshape(ext) - phi
        rr = rad.reshape(ext)
        return centre.reshape(ext + (2,)) + rr[..., None] * np.stack(
            [-np.sin(th), np.cos(th)], -1)

    def above(phi):  # tip height above the surface at turned angle phi [C]
        p = arc(phi)
        return p[..., 1] - _surface(setting, p[..., 0])

    phi_max = th_d + 1.5 * np.pi  # translation pointing straight up
    full = above(phi_max) < 0.0
    lo, hi = np.zeros(C), phi_max.copy()
    for _ in range(60):  # bisection for the first surface crossing (arc rises monotonically)
        mid = 0.5 * (lo + hi)
        up = above(mid) >= 0.0
        hi = np.where(up, mid, hi)
        lo = np.where(up, lo, mid)
    phi_end = np.where(full, phi_max, hi)
    p3 = arc(phi_end)
    exit_len = np.where(full, np.maximum(_surface(setting, p3[:, 0]) - p3[:, 1], 0.0), 0.0)
    # phase 3 sampled uniformly in tip arc length over arc + vertical exit
    arc_len = rad * phi_end
    total = arc_len + exit_len
    s = np.linspace(0.0, 1.0, n_c)[None, :] * total[:, None]
    on_arc = s <= arc_len[:, None]
    phi_s = np.where(on_arc, s / rad[:, None], phi_end[:, None])
    curl = arc(phi_s)
    curl[..., 1] += np.where(on_arc, 0.0, s - arc_len[:, None])
    # the exit point lies exactly on the surface (rule 1)
    curl[:, -1, 1] = _surface(setting, curl[:, -1, 0])

    t_end = th_d - phi_end
    if grid.exit_heading == "follow":
        psi_end = np.minimum(t_end + exit_lead, psi_top)
    else:
        psi_end = np.minimum(psi0, psi_top)
    frac = np.clip(phi_s / phi_end[:, None], 0.0, 1.0)
    psi_curl = psi0[:, None] + frac * (psi_end - psi0)[:, None]
    valid &= (phi_end > 1e-3) & (psi_end >= t_end) & (psi_end <= psi0)
    h_pen = np.broadcast_to(psi0[:, None], (C, n_p))
    h_drag = np.broadcast_to(psi0[:, None], (C, n_d))
    return TipPaths(params, [pen, drag, curl], [h_pen, h_drag, psi_curl], valid, phi_end, exit_len)


def kbf_of_paths(setting: Setting, rz: np.ndarray) -> np.ndarray:
    """Fill factor of each tip path ``rz [C, P, 2]`` (the shared swept-volume function)."""
    out = np.empty(len(rz))
    for i, p in enumerate(rz):
        tips = setting.plane.to_world(p)
        vol = swept_volume(tips, setting.plane.normal, setting.terrain, setting.bucket_width,
                           setting.n_slices).volume
        out[i] = fill_factor(vol, setting.bucket_volume)
    return out


def candidate_params(setting: Setting, grid: ThreePhaseGrid) -> np.ndarray:
    """All grid points ``[C, 4]`` with their drag lengths placed in the feasible K_bf band."""
    lp, al, rr = np.meshgrid(np.asarray(grid.l_p), np.radians(grid.alpha_p_deg), np.asarray(grid.r),
                             indexing="ij")
    base = np.stack([lp.ravel(), al.ravel(), np.zeros(lp.size), rr.ravel()], -1)
    ref = 0.1
    probe = np.concatenate([base, base + np.array([0.0, 0.0, ref, 0.0])])
    k = kbf_of_paths(setting, tip_paths(setting, probe, grid).rz)
    k0, k1 = k[: len(base)], k[len(base):]
    slope = (k1 - k0) / ref  # d K_bf / d l_d
    lo, hi = setting.kbf
    band = hi - lo
    targets = (np.linspace(lo + grid.kbf_inset * band, hi - grid.kbf_inset * band, grid.n_drag)
               if grid.n_drag > 1 else np.array([0.5 * (lo + hi)]))
    with np.errstate(divide="ignore", invalid="ignore"):
        l_d = (targets[None, :] - k0[:, None]) / slope[:, None]
    out = np.repeat(base, grid.n_drag, axis=0)
    out[:, 2] = l_d.ravel()
    keep = np.isfinite(out[:, 2]) & (out[:, 2] >= 0.0) & np.repeat(slope > 1e-6, grid.n_drag)
    return out[keep]


# ----------------------------------------------------------------------------- evaluation


@dataclass
class Candidate:
    params: ThreePhaseParams
    path: RestToRestPath
    check: DenseCheck
    phases_q: list[np.ndarray]


def _sampler(setting: Setting, robot, path: RestToRestPath):
    return full_joint_sampler(setting.swing, robot, path)


def _joint_phases(setting: Setting, paths: TipPaths) -> tuple[list[np.ndarray], np.ndarray]:
    """IK of every phase: joint paths ``[C, P_k, 3]`` and the candidates that are reachable."""
    q, ok = batch_ik(setting.arm, paths.rz, paths.heading, setting.swing)
    sizes = [p.shape[1] for p in paths.phases_rz]
    bounds = np.cumsum([0] + [sizes[0]] + [s - 1 for s in sizes[1:]])
    phases = [q[:, (bounds[i] - (1 if i else 0)): bounds[i + 1]] for i in range(len(sizes))]
    return phases, ok & paths.valid


def evaluate(req: PlanRequest, setting: Setting, params: ThreePhaseParams,
             grid: ThreePhaseGrid | None = None) -> Candidate | None:
    """Build and dense-check one three-phase plan; ``None`` if its path is unreachable."""
    grid = grid or ThreePhaseGrid()
    arr = np.array([[params.l_p, params.alpha_p, params.l_d, params.r]])
    paths = tip_paths(setting, arr, grid, req.rules)
    phases, ok = _joint_phases(setting, paths)
    if not ok[0]:
        return None
    return _full_eval(req, setting, params, [p[0] for p in phases])


def _full_eval(req, setting, params, phases_q) -> Candidate | None:
    try:
        path = RestToRestPath(phases_q, setting.vmax, setting.amax)
    except ValueError:
        return None
    chk, _ = dense_check(check_setting(setting, req), _sampler(setting, req.robot, path),
                         path.duration)
    return Candidate(params, path, chk, phases_q)


def plan(req: PlanRequest, grid: ThreePhaseGrid | None = None) -> PlanResult:
    """Exhaustive three-phase grid search for the best feasible trajectory.

    Best = the shortest joint trajectory (objective ``"length"``, the paper's use), or the
    shortest duration (``"time"``; every reachable grid point is then evaluated).
    """
    grid = grid or ThreePhaseGrid()
    by_time = req.objective == "time"

    def score(c: Candidate) -> float:
        return c.path.duration if by_time else c.check.joint_length

    t0 = time.perf_counter()
    setting = make_setting(req)
    params = candidate_params(setting, grid)
    evaluated, best, closest = 0, None, None
    n_reach = 0
    if len(params):
        paths = tip_paths(setting, params, grid, req.rules)
        phases, ok = _joint_phases(setting, paths)
        n_reach = int(ok.sum())
        # lower bound of the dense joint length: (sum of phase arc lengths)^2 / (samples - 1)
        arc = sum(np.linalg.norm(np.diff(p, axis=1), axis=2).sum(axis=1) for p in phases)
        bound = arc**2 / (DENSE_SAMPLES - 1)
        order = [i for i in np.argsort(bound) if ok[i]]
        for i in order[: grid.max_full_evals]:
            if (grid.prune and not by_time and best is not None
                    and BOUND_SAFETY * bound[i] >= best.check.joint_length):
                break  # no remaining candidate can be shorter
            p = ThreePhaseParams(*params[i])
            cand = _full_eval(req, setting, p, [ph[i] for ph in phases])
            evaluated += 1
            if cand is None:
                continue
            if cand.check.ok:
                if best is None or score(cand) < score(best):
                    best = cand
            elif closest is None or cand.check.max_violation < closest.check.max_violation:
                closest = cand
    elapsed = time.perf_counter() - t0
    extra = {"grid_size": grid.size, "candidates_in_kbf_band": int(len(params)),
             "reachable": n_reach, "evaluated": evaluated, "drag": grid.drag}
    chosen = best or closest
    if best is not None:
        status = "success"
        what = "fastest" if by_time else "shortest"
        msg = f"{what} feasible three-phase plan of {evaluated} evaluated grid points"
    elif closest is not None:
        name, v = closest.check.worst()
        status = "infeasible"
        msg = (f"no grid point passes the dense check ({evaluated} evaluated); closest "
               f"violates {name!r} by {v:.3g}")
    else:
        status = "infeasible"
        msg = (f"no reachable three-phase path with K_bf in {list(req.kbf)} on the grid "
               f"({len(params)} in the K_bf band, {n_reach} reachable)")
    if chosen is None:
        return no_trajectory(req, METHOD, status, msg, elapsed, extra)
    extra["params"] = chosen.params.as_dict()
    path = chosen.path
    knots_t = path.knots_t
    knots_q3 = path(knots_t)[0]
    return result_from(req, setting, METHOD, status, msg, _sampler(setting, req.robot, path),
                       path.duration, knots_t, knots_q3, elapsed, evaluated, extra)
