"""Plots of a plan: bucket tip path over the terrain profile, and joint trajectories.

Headless (matplotlib's Agg canvas; pyplot and its global backend are not touched), so it
works on machines without a display and inside worker processes.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from excav_gym.fileio import atomic_write
from excav_gym.plane import DigPlane
from planners.request import PlanRequest
from planners.result import PlanResult

N_ARROWS = 15
"""Number of heading arrows drawn along the tip path."""

ACTIVE = ((1, "boom (shoulder_lift)"), (2, "stick (elbow)"), (3, "bucket (wrist_1)"))
"""Column of the six-joint vector and label of each active in-plane joint."""


def _plane(req: PlanRequest) -> DigPlane:
    """The digging plane of the request (the planner's own, or a plain radial fallback)."""
    from planners.problem.setting import make_setting

    try:
        return make_setting(req).plane
    except ValueError:  # unreachable entry point: still draw the terrain
        return DigPlane(swing=math.atan2(req.start_y, req.start_x))


def _title(result: PlanResult, req: PlanRequest) -> str:
    lo, hi = req.kbf
    head = (
        f"{result.method} / {result.objective}: {result.status}  |  terrain {req.terrain_spec}, "
        f"start x={req.start_x:g} m, K_bf in [{lo:g}, {hi:g}]"
    )
    if result.samples.get("t") is not None and len(result.samples["t"]):
        head += (
            f"\nK_bf={result.kbf:.3f}, T={result.duration:.2f} s, "
            f"length={result.joint_length:.4f} rad^2, solve {result.solve_time_s:.2f} s"
        )
    if not result.success:
        msg = result.message if len(result.message) <= 110 else result.message[:107] + "..."
        head += f"\n{msg}"
    return head


def plot_plan(result: PlanResult, req: PlanRequest, path: str | os.PathLike[str]) -> Path:
    """Draw ``result`` (planned for ``req``) into the image ``path``; returns the path.

    Top: tip path (blue) over the terrain profile (grey dashed) in the digging plane,
    ``r`` to the right and ``z`` up at equal aspect, with red heading arrows at about
    :data:`N_ARROWS` sampled poses. Bottom: boom, stick and bucket angles against time,
    knots marked. Plans without samples (e.g. infeasible with no start) show only the
    terrain. The file is written to a temporary name and moved into place.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = Path(path)
    plane = _plane(req)
    s = result.samples
    t = np.asarray(s.get("t", np.zeros(0)), dtype=float)
    has = t.size > 0

    fig = Figure(figsize=(8.0, 8.0), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    ax, axj = fig.subplots(2, 1, height_ratios=[1.3, 1.0])

    # ------------------------------------------------------------- tip path
    r_entry = float(plane.to_plane(np.array([req.start_x, req.start_y, 0.0]))[0])
    if has:
        rz = plane.to_plane(np.asarray(s["tip"], dtype=float))
        hz = plane.vec_to_plane(np.asarray(s["heading"], dtype=float))
        r_lo, r_hi = float(rz[:, 0].min()), float(rz[:, 0].max())
    else:
        rz = hz = np.zeros((0, 2))
        r_lo = r_hi = r_entry
    pad = max(0.05, 0.25 * (r_hi - r_lo))
    r_grid = np.linspace(r_lo - pad, r_hi + pad, 300)
    z_surf = req.terrain.profile(plane, r_grid)[0]
    ax.plot(r_grid, z_surf, color="0.45", ls="--", lw=1.5, label="terrain")
    if has:
        ax.plot(rz[:, 0], rz[:, 1], color="tab:blue", lw=2.0, label="bucket tip path")
        idx = np.unique(np.linspace(0, len(rz) - 1, N_ARROWS).round().astype(int))
        size = 0.15 * max(r_hi - r_lo, float(np.ptp(rz[:, 1])), 0.04)
        ax.quiver(
            rz[idx, 0], rz[idx, 1], hz[idx, 0] * size, hz[idx, 1] * size,
            angles="xy", scale_units="xy", scale=1.0, color="tab:red", width=0.004,
            label="heading",
        )
        ax.plot(*rz[0], "o", color="tab:green", ms=6, label="entry")
        ax.plot(*rz[-1], "s", color="tab:purple", ms=6, label="exit")
    else:
        ax.axvline(r_entry, color="tab:green", lw=1.0, label="requested entry")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("r along the digging plane (m)")
    ax.set_ylabel("z (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(_title(result, req), fontsize=9)

    # ------------------------------------------------------------- joints
    if has:
        q = np.asarray(s["q"], dtype=float)
        kt = np.asarray(result.knots_t, dtype=float)
        kq = np.asarray(result.knots_q, dtype=float)
        for col, label in ACTIVE:
            (line,) = axj.plot(t, q[:, col], lw=1.6, label=label)
            if kt.size and kq.ndim == 2 and kq.shape[0] == kt.size:
                axj.plot(kt, kq[:, col], "o", color=line.get_color(), ms=5)
        for k in np.asarray(result.knots_t, dtype=float):
            axj.axvline(k, color="0.85", lw=0.8, zorder=0)
        axj.legend(loc="best", fontsize=8)
    else:
        axj.text(0.5, 0.5, "no trajectory", ha="center", va="center", transform=axj.transAxes)
    axj.set_xlabel("time (s)")
    axj.set_ylabel("joint angle (rad)")
    axj.grid(True, alpha=0.3)

    fmt = path.suffix.lstrip(".").lower() or "png"
    return atomic_write(path, lambda f: fig.savefig(f, format=fmt))
