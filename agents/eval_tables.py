"""The evaluation's tables: per-episode metrics summarised into rows (per terrain kind,
held-out shapes, planner-solved tasks, all), Markdown, and the ``results.json`` /
``results.md`` pair of an evaluation folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from agents.envs import is_held_out
from excav_gym.terrain_shapes import HELDOUT_SHAPES

RULES = tuple(f"rule{k}" for k in range(1, 9))

COLUMNS: tuple[tuple[str, str], ...] = (
    ("agent", "agent"),
    ("terrain", "terrain"),
    ("held_out", "held out"),
    ("episodes", "episodes"),
    ("success_rate", "success"),
    ("excavated_cm3", "excavated cm^3"),
    ("target_cm3", "target cm^3"),
    ("excavated_vs_target", "excavated / target"),
    ("kbf", "K_bf"),
    ("kbf_in_band", "K_bf in band"),
    ("cycle_time_s", "cycle s"),
    ("joint_path_rad", "joint path rad"),
    ("mean_cost", "cost / episode"),
    *((f"cost_{r}", f"cost {r}") for r in RULES),
    ("latency_ms", "ms / action"),
    ("latency_max_ms", "max ms / action"),
)
"""(key, Markdown header) of every column of the comparison table, in order."""


def summarise(episodes: list[dict], agent: str, terrain: str, held_out: bool) -> dict:
    e = episodes
    def m(key):
        return float(np.mean([x[key] for x in e])) if e else float("nan")

    exc, tgt = m("excavated_cm3"), m("target_cm3")
    return {
        "agent": agent, "terrain": terrain, "held_out": held_out, "episodes": len(e),
        "success_rate": m("success"), "excavated_cm3": exc, "target_cm3": tgt,
        "excavated_vs_target": float(np.mean([x["excavated_cm3"] / x["target_cm3"] for x in e])),
        "kbf": m("kbf"), "kbf_in_band": m("kbf_in_band"), "cycle_time_s": m("cycle_time_s"),
        "joint_path_rad": m("joint_path_rad"), "mean_cost": m("cost"),
        **{f"cost_{r}": m(f"cost_{r}") for r in RULES},
        "latency_ms": m("latency_ms"),
        "latency_max_ms": float(np.max([x["latency_max_ms"] for x in e])) if e else float("nan"),
    }



def agent_rows(name: str, episodes: list[dict], kinds, train_kinds) -> list[dict]:
    """One agent's table rows from its episodes: one per kind (in ``kinds`` order), the
    held-out shapes together (when some but not all episodes are on them) and all."""
    rows = [summarise([e for e in episodes if e["terrain"] == k], name, k,
                      is_held_out(k, train_kinds)) for k in kinds]
    shape_eps = [e for e in episodes if e["terrain"] in HELDOUT_SHAPES]
    if shape_eps and len(shape_eps) < len(episodes):
        rows.append(summarise(shape_eps, name, "held-out shapes", True))
    rows.append(summarise(episodes, name, "all", False))
    return rows


PLANNER_SOLVED = "held-out shapes, planner solved"
"""The row label of :func:`planner_solved_rows`."""


def planner_solved_rows(episodes: dict[str, list[dict]]) -> list[dict]:
    """Per agent (the planner's first), one row over the held-out-shape tasks that the
    planner solved (:data:`PLANNER_SOLVED`): success and cost on tasks known to be
    feasible, beside the all-task "held-out shapes" row. Empty without planner episodes on
    held-out shapes."""
    plan = episodes.get("planner") or []
    solved = {(e["terrain"], int(e["seed"])) for e in plan
              if e["success"] and e["terrain"] in HELDOUT_SHAPES}
    if not solved:
        return []
    rows = []
    for name in sorted(episodes, key=lambda n: n != "planner"):
        sel = [e for e in episodes[name] if (e["terrain"], int(e["seed"])) in solved]
        if sel:
            rows.append(summarise(sel, name, PLANNER_SOLVED, True))
    return rows


def _fmt(key: str, v) -> str:
    if isinstance(v, bool):
        return "yes" if v else ""
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if key in ("success_rate", "kbf_in_band"):
            return f"{100 * v:.0f}%"
        if key in ("latency_ms", "latency_max_ms"):
            return f"{v:.3g}"
        return f"{v:.3f}" if abs(v) < 100 else f"{v:.0f}"
    return str(v)


def markdown(rows: list[dict], columns=COLUMNS) -> str:
    head = "| " + " | ".join(h for _, h in columns) + " |"
    sep = "|" + "|".join("---" for _ in columns) + "|"
    body = ["| " + " | ".join(_fmt(k, r.get(k, "")) for k, _ in columns) + " |" for r in rows]
    return "\n".join([head, sep, *body])


SHORT = (("agent", "agent"), ("terrain", "terrain"), ("held_out", "held out"),
         ("success_rate", "success"), ("excavated_vs_target", "excav/target"), ("kbf", "K_bf"),
         ("cycle_time_s", "cycle s"), ("joint_path_rad", "joint rad"),
         ("mean_cost", "cost/ep"), ("latency_ms", "ms/action"))
"""The columns printed on the terminal (the files hold all of :data:`COLUMNS`)."""


def write_results(out_dir: Path, result: dict, meta: dict) -> dict:
    """``results.json`` (rows, per-episode metrics, meta) and ``results.md``."""
    from excav_gym.fileio import write_json_atomic, write_text_atomic

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    data = {"meta": meta, "columns": [k for k, _ in COLUMNS], "rows": result["rows"],
            "episodes": result["episodes"]}
    write_json_atomic(out_dir / "results.json", data)
    md = [f"# Evaluation: {meta.get('title', 'policy vs planner')}", ""]
    md += [f"- {k}: {v}" for k, v in meta.items() if k != "title"]
    md += ["", markdown(result["rows"]), "",
           "Success: the bucket left the soil holding > 10% of its volume, heading up, with "
           "K_bf in the target band. Cost: the eight rules' per-step costs summed over the "
           "episode. ms/action: wall time per decision (the planner's includes its solves).",
           ""]
    write_text_atomic(out_dir / "results.md", "\n".join(md))
    return data
