"""The paper's figure for one condition: joint trajectories and bucket-tip paths of both
methods, drawn from the saved best plans (matplotlib, Agg)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from excav_gym.fileio import atomic_write
from planners.compare.conditions import BASELINE, Condition


def _load_plan(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text())


def draw_figure(out_dir: Path, table: int, cond: Condition, path: Path | None = None) -> Path | None:
    """Joint trajectories and bucket paths of both methods for ``cond`` (the paper's Fig.)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from planners.problem.setting import make_setting
    from planners.request import PlanRequest

    plans_dir = out_dir / f"table{table}" / "plans" / cond.name
    base = BASELINE[table]
    plans = {m: _load_plan(plans_dir / f"{m}.json") for m in ("one-stage", base)
             if (plans_dir / f"{m}.json").exists()}
    if not plans:
        return None
    setting = make_setting(PlanRequest.from_spec(cond.terrain, start_x=cond.x,
                                                 kbf=(cond.kbf, cond.kbf + 0.25)))
    colours = {"one-stage": "tab:red", base: "tab:blue"}
    fig, axes = plt.subplots(2, 1, figsize=(9, 9), gridspec_kw={"height_ratios": [1.3, 1.0]})
    names = ("boom", "stick", "bucket")
    styles = ("-", "--", ":")
    for m, d in plans.items():
        t = np.asarray(d["samples"]["t"])
        q = np.asarray(d["samples"]["q"])
        for j in range(3):  # displacement: the bucket joint's 2-pi wrap differs per method
            axes[0].plot(t, q[:, 1 + j] - q[0, 1 + j], styles[j], color=colours[m],
                         label=f"{m}: {names[j]}")
    axes[0].set_xlabel("time (s)")
    axes[0].set_ylabel("joint displacement from the start (rad)")
    axes[0].set_title(f"Joint trajectories, start ({cond.x:g}, {cond.z:g}) m, K_bf = {cond.kbf:g}")
    axes[0].legend(fontsize=7, ncol=2)
    ax = axes[1]
    r_all, z_all = [], []
    for m, d in plans.items():
        tip = np.asarray(d["samples"]["tip"])
        rz = setting.plane.to_plane(tip)
        hv = setting.plane.vec_to_plane(np.asarray(d["samples"]["heading"]))
        r_all.append(rz[:, 0])
        z_all += [rz[:, 1], rz[:, 1] + 0.03 * hv[:, 1]]
        label = f"{m}: length {d['joint_length']:.4f}, {d['duration']:.2f} s, K_bf {d['kbf']:.2f}"
        ax.plot(rz[:, 0], rz[:, 1], color=colours[m], label=label)
        idx = np.linspace(0, len(rz) - 1, 13).astype(int)
        ax.quiver(rz[idx, 0], rz[idx, 1], hv[idx, 0], hv[idx, 1], color=colours[m], angles="xy",
                  scale_units="xy", scale=1 / 0.03, width=0.003, alpha=0.7)
    r = np.concatenate(r_all)
    rr = np.linspace(r.min() - 0.05, r.max() + 0.05, 200)
    ax.plot(rr, setting.terrain.profile(setting.plane, rr)[0], "--", color="0.5", label="terrain")
    z = np.concatenate(z_all)
    ax.set_ylim(z.min() - 0.01, max(z.max(), float(setting.terrain.profile(setting.plane, rr)[0].max())) + 0.01)
    ax.set_aspect("equal")
    ax.set_xlabel("r (m, away from the robot)")
    ax.set_ylabel("z (m)")
    ax.set_title("Bucket-tip paths (arrows: heading)")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.45), ncol=1)
    fig.tight_layout()
    path = path or out_dir / f"table{table}_{cond.name}.png"
    atomic_write(path, lambda f: fig.savefig(f, dpi=120, format=path.suffix[1:] or "png"))
    plt.close(fig)
    return path
