"""What the planner expert's plans cost in the environment, rule by rule (a check, not a timing).

Usage (from the repository root)::

    python benchmarks/expert_rules.py [--objective time] [--box moving,restart]
        [--terrain flat] [--episodes 10] [--seed 1000] [--out FILE.json]

For each trust-region box (``planners.request.BOXES``), runs ``--episodes`` seeded
``ExcavGym/UR5Dig-v0`` episodes (seeds ``--seed``, ``--seed + 1``, ...) with the
:class:`~agents.expert.PlannerExpert` planning with ``--objective`` on that box, and sums
each episode's ``info["cost_rule1..8"]``. A plan passes the planner's dense check; this
measures whether it still keeps the rules once executed (tracked by the expert, judged by
the environment at the real surface crossings). Prints a table; writes JSON with ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if __package__ in (None, ""):
    sys.path.insert(0, str(ROOT))

RULES = tuple(range(1, 9))


def run(objective: str, box: str, terrain: str, episodes: int, seed: int) -> dict:
    """Per-episode executed rule costs of the expert on one box, and their means."""
    import gymnasium as gym

    import excav_gym  # noqa: F401  (registers the environments)
    from agents.config import ExpertConfig
    from agents.expert import PlannerExpert
    from agents.rollout import rollout

    env = gym.make("ExcavGym/UR5Dig-v0", terrain=terrain)
    expert = PlannerExpert(env, ExpertConfig(objective=objective, box=box))
    rows = []
    for k in range(episodes):
        ep = rollout(env, expert.act, seed=seed + k, keep_infos=True)
        plan = expert.last_plan
        rows.append({
            "seed": seed + k,
            "success": bool(ep.final_info.get("is_success", False)),
            "cost": ep.info_sum("cost"),
            "rules": {f"rule{r}": ep.info_sum(f"cost_rule{r}") for r in RULES},
            "plan_duration_s": None if plan is None else float(plan.duration),
        })
    env.close()
    mean = {f"rule{r}": float(np.mean([e["rules"][f"rule{r}"] for e in rows])) for r in RULES}
    return {"box": box, "episodes": rows, "success": sum(e["success"] for e in rows),
            "mean_cost": float(np.mean([e["cost"] for e in rows])), "mean_rules": mean}


def main(argv: list[str] | None = None) -> int:
    from planners.objectives import OBJECTIVES
    from planners.request import BOXES

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--objective", default="time", help=f"one of {', '.join(OBJECTIVES)}")
    p.add_argument("--box", default="moving,restart", help=f"comma list of {', '.join(BOXES)}")
    p.add_argument("--terrain", default="flat")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=1000)
    p.add_argument("--out", type=Path, default=None)
    a = p.parse_args(argv)
    if a.objective not in OBJECTIVES:
        p.error(f"--objective={a.objective!r} is invalid: allowed {', '.join(OBJECTIVES)}")
    boxes = [b.strip() for b in a.box.split(",") if b.strip()]
    for b in boxes:
        if b not in BOXES:
            p.error(f"--box={b!r} is invalid: allowed {', '.join(BOXES)}")
    if a.episodes < 1:
        p.error(f"--episodes={a.episodes} is invalid: it must be >= 1")
    runs = [run(a.objective, b, a.terrain, a.episodes, a.seed) for b in boxes]
    print(f"Expert, objective `{a.objective}`, terrain `{a.terrain}`, {a.episodes} episodes "
          f"(seeds {a.seed}..{a.seed + a.episodes - 1}); mean executed rule cost per episode.\n")
    print("| box | success | cost | " + " | ".join(f"rule {r}" for r in RULES) + " |")
    print("|---|---|---|" + "---|" * len(RULES))
    for r in runs:
        cells = " | ".join(f"{r['mean_rules'][f'rule{k}']:.3f}" for k in RULES)
        print(f"| {r['box']} | {r['success']}/{a.episodes} | {r['mean_cost']:.3f} | {cells} |")
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        args = argv if argv is not None else sys.argv[1:]
        doc = {"command": " ".join(["python", "benchmarks/expert_rules.py", *args]),
               "objective": a.objective, "terrain": a.terrain, "runs": runs}
        a.out.write_text(json.dumps(doc, indent=1))
        print(f"\nwrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
