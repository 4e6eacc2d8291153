"""Cross-section figure of an episode (matplotlib ``Figure`` + Agg canvas: no pyplot
state, works headless).

Terrain before and after along the digging plane, the bucket-tip path coloured by time,
heading arrows, and the K_bf / held-soil / cost traces underneath.
"""

from __future__ import annotations

from pathlib import Path

from excav_gym.envs.record import EpisodeRecord


def plot_episode(record: EpisodeRecord, path: str | Path, arrows: int = 12) -> Path:
    """Write the episode figure to ``path`` (format from the suffix); returns the path."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(8, 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax, ax2 = fig.subplots(2, 1, gridspec_kw={"height_ratios": [3, 1.2]})
    ax.fill_between(
        record.r, record.before, record.before.min() - 0.05, color="0.85", label="terrain before"
    )
    ax.plot(record.r, record.before, color="0.4", lw=1.2)
    ax.plot(record.r, record.after, color="saddlebrown", lw=1.6, label="terrain after")
    tips = record.tips
    if len(tips):
        t = np.arange(len(tips))
        ax.plot(tips[:, 0], tips[:, 1], color="0.2", lw=0.8, alpha=0.6)
        sc = ax.scatter(
            tips[:, 0], tips[:, 1], c=t, cmap="viridis", s=9, zorder=3, label="bucket tip"
        )
        fig.colorbar(sc, ax=ax, label="step")
        k = np.unique(np.linspace(0, len(tips) - 1, min(arrows, len(tips))).astype(int))
        L = 0.03
        ax.quiver(
            tips[k, 0] - L * record.headings[k, 0],
            tips[k, 1] - L * record.headings[k, 1],
            L * record.headings[k, 0],
            L * record.headings[k, 1],
            angles="xy",
            scale_units="xy",
            scale=1.0,
            width=0.004,
            color="tab:red",
            label="heading (heel to tip)",
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("r along the digging plane (m)")
    ax.set_ylabel("z (m)")
    kbf = record.kbf[-1] if len(record.kbf) else 0.0
    ax.set_title(
        f"K_bf = {kbf:.2f} (target {record.target[0]:.2f}-{record.target[1]:.2f}), "
        f"outcome: {record.outcome or 'running'}"
    )
    ax.legend(loc="lower left", fontsize=8)
    steps = np.arange(len(record.kbf))
    ax2.plot(steps, record.kbf, label="K_bf")
    ax2.axhspan(record.target[0], record.target[1], color="tab:green", alpha=0.15, label="target")
    ax2.plot(steps, record.held / record.bucket_volume, label="held / bucket volume")
    ax2.plot(steps, np.cumsum(record.cost), label="cumulative cost")
    ax2.set_xlabel("step")
    ax2.legend(loc="upper left", fontsize=8)
    fig.savefig(path, dpi=120)
    return path
