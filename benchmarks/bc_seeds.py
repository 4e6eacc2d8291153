"""Seed robustness of behaviour cloning: one demonstration file, several BC seeds.

Each seed builds a fresh SB3 model (``--algo``, train.py's defaults), clones its actor on the
demonstrations with train.py's BC settings (``agents.bc.clone``, ``TrainConfig().bc`` or
``--config``) and runs the deterministic policy (numpy inference) on the evaluation's seeded
tasks: ``--episodes`` per evaluation terrain kind (``eval.terrains``) from ``--eval-seed`` (the same tasks as
``python -m agents.evaluate --episodes N``). A cloned policy is only as good as its worst
seed: the table shows each seed's success, mean cost per episode and its per-rule split.

Usage (from the repository root)::

    PYTHONPATH=. python benchmarks/bc_seeds.py --demos runs/<run>/demos.npz --seeds 0,1,2 \\
        --episodes 30 --out results/bc_seeds.json

Writes ``--out`` (JSON, rewritten after every seed) and a Markdown table next to it.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def clone_and_evaluate(demos, algo: str, seed: int, cfg, episodes: int, eval_seed: int) -> dict:
    """One BC seed: clone a fresh model, run it on the seeded tasks; the row of the table."""
    import numpy as np

    from agents.algos import make_model
    from agents.bc import clone
    from agents.envs import EnvFactory
    from agents.evaluate import run_episode
    from agents.policy_agent import PolicyAgent
    from excav_gym.rules import RULES

    bc_cfg, kinds = cfg.bc, tuple(cfg.eval.terrains)
    env = EnvFactory(tuple(cfg.train_terrains), env=cfg.env)()
    model = make_model(algo, env, seed, warm=True, overrides=dict(cfg.algo_kwargs))
    t0 = time.perf_counter()
    res = clone(model, demos, epochs=bc_cfg.epochs, batch_size=bc_cfg.batch_size, lr=bc_cfg.lr,
                seed=seed, ppo_log_std=bc_cfg.ppo_log_std, sac_log_std=bc_cfg.sac_log_std)
    fit_s = time.perf_counter() - t0
    env.close()
    eps = []
    for kind in kinds:
        e = EnvFactory((kind,), env=cfg.env)()
        agent = PolicyAgent(model, e)
        eps += [run_episode(agent, e, eval_seed + i) for i in range(episodes)]
        e.close()

    def mean(key, kind=None):
        return float(np.mean([x[key] for x in eps if kind is None or x["terrain"] == kind]))

    return {
        "seed": seed, "episodes": len(eps), "success_rate": mean("success"),
        "mean_cost": mean("cost"), "median_cost": float(np.median([x["cost"] for x in eps])),
        "max_cost": float(np.max([x["cost"] for x in eps])),
        **{f"cost_{r}": mean(f"cost_{r}") for r in RULES},
        "per_kind": {k: {"success_rate": mean("success", k), "mean_cost": mean("cost", k)}
                     for k in kinds},
        "failures": sorted({x["reason"] for x in eps if not x["success"]}),
        "action_mse": res.action_mse, "fit_s": fit_s,
    }


def markdown(result: dict) -> str:
    kinds = result["kinds"]
    head = ["seed", "success", "cost/ep", "median", "max", "rule 4", "rule 7",
            *[f"{k} success / cost" for k in kinds], "BC s"]
    out = [f"# BC seed robustness ({result['algo']}, {result['demo_episodes']} demonstrations, "
           f"{result['demo_transitions']} transitions, {result['episodes']} tasks per kind)", "",
           "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in result["rows"]:
        pk = [f"{100 * r['per_kind'][k]['success_rate']:.0f}% / {r['per_kind'][k]['mean_cost']:.3f}"
              for k in kinds]
        out.append("| " + " | ".join([
            str(r["seed"]), f"{100 * r['success_rate']:.1f}%", f"{r['mean_cost']:.3f}",
            f"{r['median_cost']:.3f}", f"{r['max_cost']:.3f}", f"{r['cost_rule4']:.3f}",
            f"{r['cost_rule7']:.3f}", *pk, f"{r['fit_s']:.0f}"]) + " |")
    agg = aggregate(result["rows"])
    if agg:
        from agents.stats import fmt

        out += ["", f"Over {agg['success_rate']['n']} seeds, IQM [95% stratified-bootstrap CI]: "
                f"success {fmt(agg['success_rate'], percent=True)}, cost/episode "
                f"{fmt(agg['mean_cost'])}."]
    return "\n".join(out) + "\n"


def aggregate(rows: list[dict]) -> dict | None:
    """IQM and 95 % CI over the seeds (:func:`agents.stats.summary`) of success and cost,
    for at least ``agents.stats.MIN_SEEDS`` seeds; ``None`` for fewer."""
    from agents.stats import MIN_SEEDS, summary

    if len(rows) < MIN_SEEDS:
        return None
    return {k: summary([r[k] for r in rows]) for k in ("success_rate", "mean_cost")}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--demos", type=Path, required=True, help="a demonstration file (.npz)")
    p.add_argument("--algo", default="td3", choices=("sac", "td3", "ppo"))
    p.add_argument("--seeds", default="0,1,2", help="comma-separated BC seeds")
    p.add_argument("--episodes", type=int, default=30, help="tasks per terrain kind")
    p.add_argument("--eval-seed", type=int, default=None, help="first task seed (default: eval.seed)")
    p.add_argument("--config", type=Path, default=None, help="YAML over train.py's defaults")
    p.add_argument("--out", type=Path, default=Path("results/bc_seeds.json"))
    a = p.parse_args(argv)

    import torch

    from agents import demos as demos_mod
    from agents.config import TrainConfig, load, to_dict
    from excav_gym.fileio import write_json_atomic, write_text_atomic

    try:
        seeds = [int(s) for s in a.seeds.split(",") if s.strip()]
        if not seeds:
            raise ValueError(f"--seeds {a.seeds!r} is invalid: give one or more integers")
        if a.episodes < 1:
            raise ValueError(f"--episodes {a.episodes} is invalid: at least 1")
        cfg = load(a.config) if a.config else TrainConfig()
        demos = demos_mod.load(a.demos)
    except ValueError as err:
        print(f"bc_seeds.py: error: {err}", file=sys.stderr)
        return 2
    torch.set_num_threads(1)
    eval_seed = cfg.eval.seed if a.eval_seed is None else a.eval_seed
    result = {"algo": a.algo, "demos": str(a.demos), "demo_episodes": demos.n_episodes,
              "demo_transitions": len(demos), "demo_env_steps": demos.steps_used,
              "episodes": a.episodes, "eval_seed": eval_seed, "kinds": list(cfg.eval.terrains),
              "train_terrains": list(cfg.train_terrains), "bc": to_dict(cfg.bc),
              "rows": []}
    for seed in seeds:
        row = clone_and_evaluate(demos, a.algo, seed, cfg, a.episodes, eval_seed)
        result["rows"].append(row)
        print(f"seed {seed}: success {100 * row['success_rate']:.1f} %, cost {row['mean_cost']:.3f}"
              f" (rule 4 {row['cost_rule4']:.3f}, rule 7 {row['cost_rule7']:.3f})", flush=True)
        result["aggregate"] = aggregate(result["rows"])
        write_json_atomic(a.out, result)
        write_text_atomic(a.out.with_suffix(".md"), markdown(result))
    print(markdown(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
