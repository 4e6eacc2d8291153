"""The issue-16 comparison in one command: planner, clone, penalty RL, Lagrangian RL,
DAgger and the shielded policy on the same seeded tasks, per terrain kind and held-out
shape, for several training seeds.

For each seed it trains (``agents.train``, no evaluation of its own):

* ``penalty``: the default job (``cost_penalty`` 5; its ``warmstart_model.zip`` is the
  *clone*: behaviour cloning + demos, before RL);
* ``lagrangian``: the same with ``--constraint lagrangian --cost-budget B``;
* ``dagger``: on the wider family (``train_terrains: [wide]``, the default job's since
  2026-12-17) with DAgger rounds after cloning, then RL as the default job
  (a variant whose demonstrations would be the penalty run's takes its ``demos.npz``);

and evaluates ``planner``, ``clone``, ``penalty RL``, ``lagrangian RL``, ``DAgger`` and
``shielded`` (the penalty policy through :class:`~excav_gym.shield.ShieldedAgent`) on
``episodes`` tasks of each kind (``flat, slope, random`` and the held-out shapes of
:mod:`excav_gym.terrain_shapes`). Writes ``OUT/seed<N>/evaluation/results.{json,md}`` and
``OUT/comparison.{json,md}`` (means over seeds, the cost relative to the planner's on the
same tasks, decision time). With ``--planner-from`` the taken planner episodes go into
every seed's results too, after the stale-draw check of ``agents.evaluate``::

    python -m agents.compare --out runs/compare                     # the full run
    python -m agents.compare --out runs/smoke --smoke               # minutes: tiny budgets
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from agents.config import TrainConfig, from_mapping, merge, to_dict
from excav_gym.terrain_shapes import HELDOUT_SHAPES

KINDS = ("flat", "slope", "random", *HELDOUT_SHAPES)
AGENTS = ("planner", "clone", "penalty RL", "lagrangian RL", "DAgger", "shielded")
VARIANTS = ("penalty", "lagrangian", "dagger")
"""The trained variants (:func:`variants`)."""

SMOKE = {"timesteps": 300, "checkpoint_every": 300, "lagrange_update_episodes": 1,
         "demos": {"episodes": 12},
         "bc": {"epochs": 60, "critic_steps": 200, "freeze_steps": 100, "dagger_episodes": 3},
         "eval": {"every": 0, "plot_paths": 0}}
"""Overrides of ``--smoke`` (a few minutes on two cores; numbers are a smoke test only)."""


def variants(base: TrainConfig, budget: float, dagger_rounds: int) -> dict[str, TrainConfig]:
    def over(d: dict) -> TrainConfig:
        return from_mapping(TrainConfig, merge(to_dict(base), d))

    return {"penalty": base,
            "lagrangian": over({"constraint": "lagrangian", "cost_budget": budget}),
            "dagger": over({"train_terrains": ["wide"], "bc": {"dagger_rounds": dagger_rounds}})}


def _same_demos(cfg: TrainConfig, other: TrainConfig | None) -> bool:
    """Whether ``cfg`` would collect the very demonstrations ``other`` collects (same
    demos settings, expert, env and training kinds): then it takes ``other``'s file."""
    return other is not None and all(
        getattr(cfg, f) == getattr(other, f) for f in ("demos", "expert", "env", "train_terrains"))


def train_all(cfgs: dict[str, TrainConfig], out: Path) -> dict[str, Path]:
    from agents.train import execute, prepare

    runs = {}
    for name, cfg in cfgs.items():
        run = out / name
        if not (run / "final_model.zip").is_file():
            if name != "penalty" and _same_demos(cfg, cfgs.get("penalty")) and (
                    out / "penalty" / "demos.npz").is_file():
                cfg = dataclasses.replace(cfg, demos=dataclasses.replace(
                    cfg.demos, file=str(out / "penalty" / "demos.npz")))
            if run.exists():
                import shutil

                shutil.rmtree(run)
            t0 = time.perf_counter()
            code = execute(prepare(cfg, run, False), evaluate=False)
            if code != 0:
                raise RuntimeError(f"training {name} failed with exit code {code}")
            print(f"[compare] trained {name} in {time.perf_counter() - t0:.0f} s", flush=True)
        runs[name] = run
    return runs


def agent_specs(runs: dict[str, Path], cfg: TrainConfig, with_planner: bool) -> dict:
    from agents.algos import load_model
    from agents.envs import EnvFactory
    from agents.evaluate import planner_agent
    from agents.policy_agent import PolicyAgent
    from excav_gym.shield import ShieldedAgent

    def env_for(kind):
        return EnvFactory((kind,), env=cfg.env)()

    def policy(path, name, shield=False):
        model = load_model(cfg.algo, path)
        if shield:
            return lambda env: ShieldedAgent(PolicyAgent(model, env, name), env)
        return lambda env: PolicyAgent(model, env, name)

    specs = {}
    if with_planner:
        specs["planner"] = planner_agent(cfg.expert, cfg.env)[1]
    if "penalty" in runs:
        specs["clone"] = (policy(runs["penalty"] / "warmstart_model.zip", "clone"), env_for)
        specs["penalty RL"] = (policy(runs["penalty"] / "final_model.zip", "penalty"), env_for)
    if "lagrangian" in runs:
        specs["lagrangian RL"] = (policy(runs["lagrangian"] / "final_model.zip", "lagrangian"),
                                  env_for)
    if "dagger" in runs:
        specs["DAgger"] = (policy(runs["dagger"] / "final_model.zip", "dagger"), env_for)
    if "penalty" in runs:
        specs["shielded"] = (policy(runs["penalty"] / "final_model.zip", "shielded", True),
                             env_for)
    return specs


def summary(per_seed: list[dict], planner_rows: list[dict]) -> list[dict]:
    """Means over seeds per (agent, terrain); ``cost_vs_planner``: the agent's mean cost
    over the planner's on the same tasks."""
    plan = {r["terrain"]: r for r in planner_rows}
    groups: dict[tuple[str, str], list[dict]] = {}
    for rows in per_seed:
        for r in rows:
            groups.setdefault((r["agent"], r["terrain"]), []).append(r)
    out = []
    for (agent, terrain), rs in groups.items():
        p = plan.get(terrain)
        cost = float(np.mean([r["mean_cost"] for r in rs]))
        out.append({"agent": agent, "terrain": terrain, "seeds": len(rs),
                    "episodes": int(sum(r["episodes"] for r in rs)),
                    "success_rate": float(np.mean([r["success_rate"] for r in rs])),
                    "mean_cost": cost,
                    "cost_vs_planner": (cost / p["mean_cost"]) if p and p["mean_cost"] > 0
                    else (float("nan") if p is None else (0.0 if cost == 0 else float("inf"))),
                    **{f"cost_rule{k}": float(np.mean([r[f"cost_rule{k}"] for r in rs]))
                       for k in (4, 5, 7, 8)},
                    "latency_ms": float(np.mean([r["latency_ms"] for r in rs])),
                    "latency_max_ms": float(np.max([r["latency_max_ms"] for r in rs]))})
    from agents.eval_tables import PLANNER_SOLVED

    order = {a: i for i, a in enumerate(AGENTS)}
    tord = {t: i for i, t in enumerate((*KINDS, "held-out shapes", PLANNER_SOLVED, "all"))}
    return sorted(out, key=lambda r: (tord.get(r["terrain"], 99), order.get(r["agent"], 99)))


def pool_results(paths: list[Path]) -> tuple[list[dict], list[dict]]:
    """:func:`summary` over earlier runs' per-seed ``results.json`` (one training seed each,
    the planner's rows included): ``(rows, planner_rows)``. The planner's rows must agree
    across the files (the same tasks and planner episodes), else a one-line ``ValueError``."""
    from agents.eval_tables import PLANNER_SOLVED, planner_solved_rows

    planner_rows, per_seed = None, []
    for path in paths:
        data = json.loads(Path(path).read_text())
        rows = data["rows"]
        if not any(r["terrain"] == PLANNER_SOLVED for r in rows):  # files from before the row
            rows = rows + planner_solved_rows(data.get("episodes", {}))
        plan = [r for r in rows if r["agent"] == "planner"]
        if not plan:
            raise ValueError(f"{path} has no planner rows; pool files of agents.compare runs")
        if planner_rows is None:
            planner_rows = plan
        elif _planner_key(plan) != _planner_key(planner_rows):
            raise ValueError(f"{path}: its planner rows differ from {paths[0]}'s: the runs "
                             "were not on the same tasks and planner episodes")
        per_seed.append([r for r in rows if r["agent"] != "planner"])
    if planner_rows is None:
        raise ValueError("--pool needs at least one results.json")
    return summary([planner_rows, *per_seed], planner_rows), planner_rows


def _planner_key(rows: list[dict]) -> list:
    return sorted((r["terrain"], r["episodes"], round(r["mean_cost"], 12), r["success_rate"])
                  for r in rows)


COLS = (("terrain", "terrain"), ("agent", "agent"), ("seeds", "seeds"), ("episodes", "episodes"),
        ("success_rate", "success"), ("mean_cost", "cost/ep"), ("cost_vs_planner", "x planner"),
        ("cost_rule4", "rule4"), ("cost_rule5", "rule5"), ("cost_rule7", "rule7"),
        ("cost_rule8", "rule8"), ("latency_ms", "ms/action"), ("latency_max_ms", "max ms"))


def write_comparison(out: Path, title: str, meta: dict, rows: list[dict]) -> str:
    """``out/comparison.json`` and ``comparison.md`` (atomic); returns the Markdown table."""
    from agents.eval_tables import markdown
    from excav_gym.fileio import write_json_atomic, write_text_atomic

    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "comparison.json", {"meta": meta, "rows": rows})
    table = markdown(rows, COLS)
    write_text_atomic(out / "comparison.md", f"# {title}\n\n" + "\n".join(
        f"- {k}: {v}" for k, v in meta.items()) + "\n\n" + table + "\n")
    return table


def main(argv=None) -> int:
    from agents.eval_tables import PLANNER_SOLVED, planner_solved_rows, write_results
    from agents.evaluate import evaluate_agents, file_digest

    p = argparse.ArgumentParser(prog="python -m agents.compare", description=__doc__.split("\n")[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--seeds", default="0,1,2", help="training seeds (default 0,1,2)")
    p.add_argument("--episodes", type=int, default=30, help="tasks per kind (default 30)")
    p.add_argument("--kinds", default=",".join(KINDS))
    p.add_argument("--cost-budget", type=float, default=0.05)
    p.add_argument("--dagger-rounds", type=int, default=3)
    p.add_argument("--timesteps", type=int, default=None, help="RL env steps (default: the job's)")
    p.add_argument("--smoke", action="store_true", help="tiny budgets (SMOKE), minutes")
    p.add_argument("--variants", default=",".join(VARIANTS),
                   help="trained variants (default all: " + ",".join(VARIANTS) + "; penalty "
                        "gives the clone, penalty RL and shielded rows)")
    p.add_argument("--planner-from", type=Path, default=None,
                   help="take the planner's episodes from this results.json (python -m "
                        "agents.evaluate on the same tasks) instead of rerunning it")
    p.add_argument("--pool", default=None,
                   help="train nothing: the seed summary of earlier runs' per-seed "
                        "results.json files (comma-separated), written to --out")
    a = p.parse_args(argv)
    if a.pool is not None:
        paths = [Path(s) for s in a.pool.split(",") if s.strip()]
        missing = [str(q) for q in paths if not q.is_file()]
        try:
            if missing:
                raise ValueError(f"--pool file {missing[0]!r} does not exist")
            rows, _ = pool_results(paths)
        except ValueError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        meta = {"pooled": [str(q) for q in paths], "seeds": len(paths)}
        print(write_comparison(a.out, "Issue-16 comparison (pooled)", meta, rows))
        return 0
    seeds = [int(s) for s in a.seeds.split(",") if s.strip()]
    kinds = tuple(k for k in a.kinds.split(",") if k)
    names = tuple(v for v in a.variants.split(",") if v)
    bad = [v for v in names if v not in VARIANTS]
    if bad or not names:
        print(f"error: --variants={a.variants!r} is invalid; allowed: {', '.join(VARIANTS)}",
              file=sys.stderr)
        return 2
    base = TrainConfig()
    if a.smoke:
        base = from_mapping(TrainConfig, merge(to_dict(base), SMOKE))
    if a.timesteps is not None:
        base = dataclasses.replace(base, timesteps=a.timesteps)
    planner_rows, planner_eps = None, None
    if a.planner_from is not None:
        from agents.eval_tables import agent_rows
        from agents.planner_episodes import planner_episodes_from

        try:
            planner_eps = planner_episodes_from(a.planner_from, kinds, a.episodes,
                                                base.eval.seed)
        except ValueError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        planner_rows = agent_rows("planner", planner_eps, kinds, base.train_terrains)
    a.out.mkdir(parents=True, exist_ok=True)
    per_seed, t0 = [], time.perf_counter()
    for seed in seeds:
        cfg = dataclasses.replace(base, seed=seed)
        cfgs = variants(cfg, a.cost_budget, a.dagger_rounds)
        runs = train_all({n: cfgs[n] for n in names}, a.out / f"seed{seed}")
        specs = agent_specs(runs, cfg, with_planner=planner_rows is None)
        key = json.dumps({n: [file_digest(r / f) for f in ("warmstart_model.zip", "final_model.zip")
                              if (r / f).is_file()] for n, r in runs.items()}, sort_keys=True)
        res = evaluate_agents(specs, kinds, a.episodes, cfg.eval.seed, cfg.train_terrains,
                              log=a.out / f"seed{seed}" / "evaluation" / "episodes.jsonl",
                              log_key=key)
        if planner_eps is not None:  # the taken episodes must be this run's task draws
            from agents.planner_episodes import check_same_tasks

            unchecked = check_same_tasks(planner_eps, res["episodes"])
            if unchecked:
                print(f"note: {unchecked} planner episodes from {a.planner_from} carry no "
                      "start (q0) to compare with this run's tasks", file=sys.stderr)
            res["episodes"]["planner"] = planner_eps
            res["rows"] += planner_rows
        solved = planner_solved_rows(res["episodes"])
        res["rows"] += solved
        write_results(a.out / f"seed{seed}" / "evaluation", res,
                      {"title": f"issue-16 comparison, seed {seed}", "kinds": list(kinds),
                       "episodes_per_kind": a.episodes, "smoke": a.smoke})
        if planner_rows is None:
            planner_rows = [r for r in res["rows"] if r["agent"] == "planner"]
        elif not any(r["terrain"] == PLANNER_SOLVED for r in planner_rows):
            planner_rows = planner_rows + [r for r in solved if r["agent"] == "planner"]
        per_seed.append([r for r in res["rows"] if r["agent"] != "planner"])
    rows = summary([planner_rows, *per_seed], planner_rows)
    meta = {"seeds": seeds, "episodes_per_kind": a.episodes, "kinds": list(kinds),
            "smoke": a.smoke, "timesteps": base.timesteps, "cost_budget": a.cost_budget,
            "dagger_rounds": a.dagger_rounds, "wall_s": round(time.perf_counter() - t0, 1),
            "planner_from": str(a.planner_from) if a.planner_from else None,
            "variants": list(names)}
    print(write_comparison(a.out, "Issue-16 comparison", meta, rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
