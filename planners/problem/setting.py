"""The fixed data of one planning problem, and the margins the optimizer keeps.

:func:`make_setting` turns a :class:`~planners.request.PlanRequest` into a
:class:`Setting` for the optimizer: the request's limits with safety margins (narrowed
rule cones and tolerances, a fill-factor band shrunk by ``kbf_margin``, joint caps scaled
by ``limit_margin``), so that a solution also passes the dense check. :func:`check_setting`
is the same setting with every margin removed: what the dense check judges against.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from excav_gym.config import RuleConfig
from excav_gym.kinematics import load_arm
from excav_gym.planar_arm import PlanarArm
from excav_gym.plane import DigPlane
from excav_gym.terrain import Heightmap
from planners.objectives import OBJECTIVES
from planners.request import PlanRequest

OPT_CONE_SHRINK = math.radians(3.0)
"""The optimizer sees the rule cones narrowed by this much (rad; a margin for the dense check)."""
OPT_TURN_MARGIN = 1e-3
"""Rules 4/8 on the optimizer's samples demand a clockwise turn of at least this cross."""
OPT_PUSH_MARGIN = 0.02
"""Rule 5 on the optimizer's samples demands ``t . n_int(h) >= 0.02`` below the surface."""
KBF_MARGIN = 0.02
"""The optimizer's fill-factor band is shrunk by this fraction of its width at each end."""
OPT_SOIL_MARGIN = 2.5e-4
"""The optimizer keeps the tip at least this deep (m; the environments' in-the-soil depth
is 1e-4) between the ends of the dig (:class:`~planners.problem.constraints.InSoil`)."""
LIMIT_MARGIN = 0.97
"""The optimizer's joint velocity and acceleration caps are this fraction of the limits."""


@dataclass(frozen=True)
class Setting:
    """Everything fixed during one solve (terrain, plane, limits, margins).

    ``plane``: the digging plane through the entry point; ``r_start`` (m): the entry
    point's abscissa in it; ``kbf``: the requested fill-factor band ``(lo, hi)``;
    ``bucket_width`` (m), ``bucket_volume`` (m^3); ``vmax`` (rad/s), ``amax`` (rad/s^2):
    joint caps; ``q_lower``/``q_upper`` [3] (rad): boom, stick, bucket limits;
    ``start_tol`` (m): allowed entry-point error. Margins: ``rules`` (as given: narrowed
    for the optimizer), ``kbf_margin`` (fraction of the band), ``limit_margin`` (factor
    on the caps). ``aggregate_limits``: joint-limit rows per ``"all"`` samples,
    ``"segment"`` or ``"none"`` (one row per sample). ``end_taus``: fractions of the first
    and last segment with an extra optimizer sample next to both ends. ``weighted_rules``:
    the optimizer linearises the norm-weighted forms of rules 4 and 5
    (:data:`excav_gym.rules.WEIGHTED_RULES`). ``kbf_bias``: added to the optimizer's K_bf
    before its band is applied: the dense check's K_bf minus the optimizer's at a solution
    that failed the check on K_bf (:func:`planners.one_stage.refine`; 0 otherwise).
    ``soil_margin`` (m): extra depth the interior samples keep below the surface.
    """

    arm: PlanarArm
    terrain: Heightmap
    plane: DigPlane
    r_start: float
    kbf: tuple[float, float]
    bucket_width: float
    bucket_volume: float
    vmax: float
    amax: float
    rules: RuleConfig
    q_lower: np.ndarray
    q_upper: np.ndarray
    n_slices: int = 5
    start_tol: float = 0.005
    kbf_margin: float = KBF_MARGIN
    limit_margin: float = LIMIT_MARGIN
    aggregate_limits: str = "all"  # "all" | "segment" | "none" (one row per sample)
    end_taus: tuple[float, ...] = (0.02,)
    weighted_rules: bool = False
    kbf_bias: float = 0.0
    soil_margin: float = 0.0

    @property
    def swing(self) -> float:
        """Swing angle (rad) of the digging plane."""
        return self.plane.swing


def make_setting(req: PlanRequest) -> Setting:
    """The optimizer's setting of ``req``; ``ValueError`` when the entry point is out of reach."""
    if req.objective not in OBJECTIVES:
        raise ValueError(
            f"objective={req.objective!r} is unknown; allowed: {', '.join(OBJECTIVES)}"
        )
    arm = load_arm(req.robot)
    plane, r0 = DigPlane.through(req.start_x, req.start_y, arm.offset)
    z0 = float(req.terrain.profile(plane, np.array([r0]))[0][0])
    reachable = False
    for head in np.radians(np.arange(-165.0, -110.0, 5.0)):
        try:
            arm.ik(r0, z0, head, plane.swing, True)
            reachable = True
            break
        except ValueError:
            continue
    if not reachable:
        raise ValueError(
            f"start_x={req.start_x} m (terrain z={z0:.3f} m) is out of reach of the bucket "
            "with an entry heading in [-165, -110] deg"
        )
    r = req.rules
    opt_rules = dataclasses.replace(
        r,
        entry_translation_cone=r.entry_translation_cone - OPT_CONE_SHRINK,
        exit_translation_cone=r.exit_translation_cone - OPT_CONE_SHRINK,
        entry_heading_cone=r.entry_heading_cone - OPT_CONE_SHRINK,
        exit_heading_cone=r.exit_heading_cone - OPT_CONE_SHRINK,
        surface_tol=0.5 * r.surface_tol,
        turn_tol=r.turn_tol - 2 * OPT_TURN_MARGIN,
        heading_turn_tol=r.heading_turn_tol - OPT_TURN_MARGIN,
        push_tol=r.push_tol - OPT_PUSH_MARGIN,
    )
    b = req.robot.bucket
    return Setting(
        arm=arm,
        terrain=req.terrain,
        plane=plane,
        r_start=r0,
        kbf=req.kbf,
        bucket_width=b.width,
        bucket_volume=b.volume,
        vmax=min(req.velocity_cap, *req.robot.velocity_limit),
        amax=req.acceleration_cap,
        rules=opt_rules,
        q_lower=np.asarray(req.robot.position_lower[1:]),
        q_upper=np.asarray(req.robot.position_upper[1:]),
        n_slices=req.n_slices,
        aggregate_limits=OBJECTIVES[req.objective].aggregate_limits,
        end_taus=OBJECTIVES[req.objective].end_taus,
        weighted_rules=OBJECTIVES[req.objective].weighted_rules or req.finish_time is not None,
        soil_margin=OPT_SOIL_MARGIN,
    )


def check_setting(setting: Setting, req: PlanRequest) -> Setting:
    """The same setting without the optimizer's margins: the request's own rules, the
    full fill-factor band and the full joint caps (what the dense check judges)."""
    return dataclasses.replace(setting, rules=req.rules, kbf_margin=0.0, limit_margin=1.0,
                               kbf_bias=0.0, soil_margin=0.0)
