"""The comparison as Markdown: the paper's numbers beside ours, then the summary."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from excav_gym.fileio import write_text_atomic
from planners.compare.aggregate import ratio
from planners.compare.conditions import BASELINE, CompareConfig, Condition


def _fmt(v: Any, nd: int = 4) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def markdown(table: int, cfg: CompareConfig, results: list[dict[str, Any]], summary: dict) -> str:
    """The comparison as Markdown (the paper's numbers beside ours)."""
    base = BASELINE[table]
    lines = []
    if table == 1:
        lines += [
            "# Table I: minimal joint-trajectory length, three-phase vs one-stage", "",
            f"Length = sum of squared differences of {_dense()} dense samples (rad^2); "
            f"K_bf range (K, K + {cfg.kbf_width:g}); one-stage best of {cfg.starts} starts; "
            f"three-phase grid `{cfg.three_phase_grid}`.", "",
            "| start (x, z) m | K_bf | paper 3-phase | paper 1-stage | paper ratio "
            "| ours 3-phase | ours 1-stage | ours ratio | 1-stage success |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in results:
            c, m, p = Condition(**r["condition"]), r["methods"], r["paper"]
            lines.append(
                f"| ({c.x:g}, {c.z:g}) | {c.kbf:g} | {p[base]:.4f} | **{p['one-stage']:.4f}** "
                f"| {p['one-stage'] / p[base]:.2f} | {_fmt(m[base].get('value'))} "
                f"| **{_fmt(m['one-stage'].get('value'))}** "
                f"| {_fmt(ratio(m['one-stage'].get('value'), m[base].get('value')), 2)} "
                f"| {_fmt(m['one-stage'].get('success_rate'), 2)} |"
            )
    else:
        lines += [
            "# Table II: total time (s), two-stage vs one-stage", "",
            f"{cfg.starts} initial trajectories per condition (all intervals 2 s, seeds "
            f"{cfg.seed}..{cfg.seed + cfg.starts - 1}, the same for both methods); "
            f"statistics over the successful ones; std with ddof=0; K_bf range (K, K + {cfg.kbf_width:g}).",
            "",
            "| start (x, z) m | K_bf | paper 2-stage min/mean/std | paper 1-stage min/mean/std "
            "| ours 2-stage min/mean/std | ours 1-stage min/mean/std | success 2-stage | success 1-stage |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in results:
            c, m, p = Condition(**r["condition"]), r["methods"], r["paper"]

            def trip(d):
                return " / ".join(_fmt(d.get(k), 2) for k in ("min", "mean", "std"))

            lines.append(
                f"| ({c.x:g}, {c.z:g}) | {c.kbf:g} | {trip(p[base])} | **{trip(p['one-stage'])}** "
                f"| {trip(m[base])} | **{trip(m['one-stage'])}** "
                f"| {_successes(m[base], cfg.starts)} | {_successes(m['one-stage'], cfg.starts)} |"
            )
    lines += ["", "## Summary (mean over conditions of the ratio one-stage / baseline)", "",
              "| quantity | paper | ours | target | met |", "|---|---|---|---|---|"]
    for k, chk in summary["targets"].items():
        if k == "success_rate":
            continue
        lines.append(f"| {k} | {_fmt(summary.get('paper_' + k), 3)} | {_fmt(chk['value'], 3)} "
                     f"| {chk['target']} | {_fmt(chk['met'])} |")
    sr = summary["success_rate"]
    chk = summary["targets"].get("success_rate", {"target": "-", "met": None})
    lines.append(f"| success rate (1-stage, {base}) | - | {_fmt(sr['one-stage'], 2)}, "
                 f"{_fmt(sr[base], 2)} | {chk['target']} | {_fmt(chk['met'])} |")
    fb = summary.get("fallbacks", {})
    if any(fb.values()):
        lines += ["", "Fallbacks (valid plans that are not the method's own optimum, e.g. a "
                  "returned warm start; not counted as successes): "
                  + ", ".join(f"{k} {v}" for k, v in fb.items()) + "."]
    lines += ["", f"Conditions run: {summary['conditions']} of 12.", ""]
    return "\n".join(lines)


def _successes(m: dict[str, Any], starts: int) -> str:
    """``k/n``, with the fallbacks (valid plans that are not the method's own) beside it."""
    text = f"{m['n_success']}/{starts}"
    f = m.get("fallbacks", 0)
    return f"{text} (+{f} fallback)" if f else text


def _dense() -> int:
    from planners.problem.samples import DENSE_SAMPLES

    return DENSE_SAMPLES


def write_markdown_atomic(text: str, path: Path) -> Path:
    """Write the Markdown ``text`` to ``path`` atomically."""
    return write_text_atomic(path, text)
