"""Figures of the agents: learning curves and policy-vs-planner bucket paths (Agg)."""

from __future__ import annotations

from pathlib import Path


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def learning_curves(curves: dict, path: Path) -> Path:
    """``curves``: label -> list of points ``{"steps", "success_rate", "mean_cost"}``;
    success rate and mean cost per episode against env steps."""
    plt = _plt()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    for label, pts in curves.items():
        if not pts:
            continue
        x = [p["steps"] for p in pts]
        a.plot(x, [p["success_rate"] for p in pts], marker="o", ms=3, label=label)
        b.plot(x, [p["mean_cost"] for p in pts], marker="o", ms=3, label=label)
    a.axhline(0.8, color="0.6", ls=":", lw=1)
    a.set(xlabel="env steps", ylabel="evaluation success rate", ylim=(-0.02, 1.02))
    b.set(xlabel="env steps", ylabel="mean cost per episode")
    b.set_yscale("symlog", linthresh=0.05)
    a.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def bucket_paths(records: dict, out_dir: Path) -> list[Path]:
    """One figure per task: every agent's tip path over the terrain before the dig.
    ``records``: ``(agent, kind, seed) -> EpisodeRecord``."""
    plt = _plt()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tasks: dict = {}
    for (agent, kind, seed), rec in records.items():
        tasks.setdefault((kind, seed), {})[agent] = rec
    paths = []
    for (kind, seed), recs in sorted(tasks.items()):
        fig, ax = plt.subplots(figsize=(7.5, 4), constrained_layout=True)
        first = next(iter(recs.values()))
        ax.fill_between(first.r, first.before, first.before.min() - 0.05, color="0.88")
        ax.plot(first.r, first.before, color="0.45", lw=1.2, label="terrain before")
        for agent, rec in recs.items():
            kbf = rec.kbf[-1] if len(rec.kbf) else 0.0
            ax.plot(rec.tips[:, 0], rec.tips[:, 1], lw=1.6,
                    label=f"{agent}: {rec.outcome or 'running'}, K_bf {kbf:.2f}")
        lo, hi = first.target
        ax.set_title(f"{kind} terrain, task seed {seed}: target K_bf {lo:.2f}-{hi:.2f}")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set(xlabel="r along the digging plane (m)", ylabel="z (m)")
        ax.legend(fontsize=7, loc="lower left")
        p = out_dir / f"paths_{kind}_{seed}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths
