"""Sample efficiency: env steps to reach 80% evaluation success, warm starts vs scratch.

Every (mode, seed) pair is one ``train.py`` run (same algorithm, same seeds, the same
demonstration file for every mode that uses demonstrations) whose learning curve is
evaluated every ``--every`` env steps on ``--curve-episodes`` fixed tasks of the
training terrains (deterministic policy; the first point is the warm-started policy
before any RL step). "Steps to 80%" is the first curve point with success >= 0.8
(``null``: not reached within ``--timesteps``) *plus the env steps of the expert
demonstrations* for the modes that use them (the demonstrations are environment
interaction too; counting only RL steps would make any warm start look free). The ratio
scratch / warm start uses ``--timesteps`` as a lower bound for scratch when scratch never
gets there.

Usage (from the repository root)::

    PYTHONPATH=. python benchmarks/sample_efficiency.py --tiny          # smoke test, ~1 min
    PYTHONPATH=. python benchmarks/sample_efficiency.py --algo td3 --modes none,bc,bc+demos \\
        --seeds 0,1,2 --timesteps 100000 --every 5000 --out results/sample_efficiency.json
    # long runs can go in separate processes and be summarised together:
    PYTHONPATH=. python benchmarks/sample_efficiency.py --modes bc --seeds 0 \
        --include results/scratch.json --out results/sample_efficiency.json

Writes ``--out`` (JSON, rewritten after every run), a Markdown table next to it and
``learning_curves.png``; the run folders go under ``<out stem>_runs/``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

THRESHOLD = 0.8


def steps_to(points: list[dict], threshold: float = THRESHOLD) -> int | None:
    for p in points:
        if p["success_rate"] >= threshold:
            return int(p["steps"])
    return None


def summarise(runs: list[dict], timesteps: int) -> list[dict]:
    import numpy as np

    from agents.stats import summary

    modes = sorted({r["mode"] for r in runs}, key=lambda m: (m != "none", m))
    scratch = [r["steps_to_80"] for r in runs if r["mode"] == "none"]
    scratch_steps = None
    if scratch:
        vals = [r["steps_to_80"] if r["steps_to_80"] is not None else r.get("timesteps", timesteps)
                for r in runs if r["mode"] == "none"]
        scratch_steps = float(np.median(vals))
        scratch_reached = all(s is not None for s in scratch)
    rows = []
    for m in modes:
        rs = [r for r in runs if r["mode"] == m]
        reached = [r["steps_to_80"] for r in rs if r["steps_to_80"] is not None]
        med = float(np.median(reached)) if len(reached) == len(rs) else None
        ratio, bound = None, None
        if scratch_steps is not None and med is not None and m != "none":
            if med == 0:  # above the threshold before any env step (the expert in the loop)
                bound = "from step 0"
            else:
                ratio = scratch_steps / med
                bound = "exact" if scratch_reached else "lower bound"
        rows.append({
            "mode": m, "seeds": [r["seed"] for r in rs],
            "steps_to_80": [r["steps_to_80"] for r in rs], "median_steps_to_80": med,
            "timesteps": [int(r.get("timesteps", timesteps)) for r in rs],
            "reached": f"{len(reached)}/{len(rs)}",
            "final_success": float(np.mean([r["curve"][-1]["success_rate"] for r in rs])),
            "best_success": float(np.mean([max(p["success_rate"] for p in r["curve"]) for r in rs])),
            "speedup_vs_scratch": ratio, "speedup_kind": bound,
            "wall_s": float(np.mean([r["wall_s"] for r in rs])),
            # IQM and its 95 % stratified-bootstrap CI over the seeds (CI from 3 seeds)
            "final_success_stats": summary([r["curve"][-1]["success_rate"] for r in rs]),
        })
    return rows


def markdown(rows: list[dict]) -> str:
    from agents.stats import fmt

    head = ("| mode | seeds | env steps to 80% (incl. demos) | median | reached | best success "
            "| final success | final success IQM [95% CI] | speed-up vs scratch | wall s |")
    out = [head, "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["speedup_kind"] == "from step 0":
            sp = "above 80% at step 0"
        elif r["speedup_vs_scratch"] is None:
            sp = ""
        else:
            sp = f"{r['speedup_vs_scratch']:.2g}x" + (
                " (lower bound: scratch never reached 80%)"
                if r["speedup_kind"] == "lower bound" else "")
        med = "" if r["median_steps_to_80"] is None else f"{r['median_steps_to_80']:.0f}"
        steps = ", ".join(str(v) if v is not None else f"not in {n}" for v, n in
                          zip(r["steps_to_80"], r.get("timesteps", [None] * len(r["seeds"])), strict=False))
        out.append(f"| {r['mode']} | {r['seeds']} | {steps} | {med} | {r['reached']} "
                   f"| {r['best_success']:.0%} | {r['final_success']:.0%} "
                   f"| {fmt(r['final_success_stats'], percent=True)} | {sp} | {r['wall_s']:.0f} |")
    return "\n".join(out)


def run_entry(run_dir: Path) -> dict:
    """The benchmark's record of a ``train.py`` run folder (its config, learning curve and,
    for modes that use them, its demonstration steps); ``timesteps`` is what it ran (a
    stopped run: its status's steps, not its budget)."""
    from agents import demos as demos_mod
    from agents.config import load
    from agents.warmstart import get

    run_dir = Path(run_dir)
    try:
        cfg = load(run_dir / "config.yaml")
        curve = json.loads((run_dir / "learning_curve.json").read_text())
        status = json.loads((run_dir / "status.json").read_text())
    except (OSError, ValueError) as err:
        raise ValueError(f"{run_dir} is not a run folder ({err})") from None
    extra = 0
    if get(cfg.warmstart, cfg.algo).needs_demos:
        extra = demos_mod.load(run_dir / "demos.npz").steps_used
    rl = steps_to(curve)
    # a run stopped early (status "interrupted") counts the steps it reached, so a scratch
    # run that never got to 80 % bounds the ratio by what it really tried
    done = status.get("state") == "complete"
    reached = int(cfg.timesteps if done else max(int(status.get("steps", 0)),
                                                  int(curve[-1]["steps"]) if curve else 0))
    return {"mode": cfg.warmstart, "seed": cfg.seed, "timesteps": reached,
            "planned_timesteps": cfg.timesteps, "complete": done,
            "run": str(run_dir), "curve": curve, "rl_steps_to_80": rl, "demo_steps": extra,
            "steps_to_80": None if rl is None else rl + extra,
            "wall_s": float(status.get("wall_s", 0.0))}


def included_runs(a) -> list[dict]:
    """Runs of the ``--include`` files; ``ValueError`` when one does not match ``a``."""
    runs = []
    for path in a.include:
        try:
            old = json.loads(Path(path).read_text())
        except (OSError, ValueError) as err:
            raise ValueError(f"--include {path}: cannot read it ({err})") from None
        for key in ("algo", "every", "curve_episodes"):
            if old.get(key) != getattr(a, key):
                raise ValueError(f"--include {path}: its {key}={old.get(key)!r} differs from "
                                 f"this run's {getattr(a, key)!r}")
        runs += [{"timesteps": old["timesteps"], **r, "included_from": str(path)}
                 for r in old["runs"]]
    return runs


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    from agents.algos import ALGOS

    p.add_argument("--algo", default="td3", choices=ALGOS,
                   help="RL algorithm (tqc, crossq: sb3-contrib)")
    p.add_argument("--modes", default="none,bc,bc+demos", help="comma-separated warm-start modes")
    p.add_argument("--seeds", default="0,1", help="comma-separated run seeds")
    p.add_argument("--timesteps", type=int, default=100_000)
    p.add_argument("--every", type=int, default=5000, help="env steps between curve points")
    p.add_argument("--curve-episodes", type=int, default=10)
    p.add_argument("--demo-episodes", type=int, default=60)
    p.add_argument("--demos", type=Path, default=None, help="an existing demonstration file")
    p.add_argument("--config", type=Path, default=None, help="YAML over the defaults")
    p.add_argument("--out", type=Path, default=Path("results/sample_efficiency.json"))
    p.add_argument("--include", type=Path, action="append", default=[],
                   help="runs of an earlier output JSON (same --algo/--every/--curve-episodes;"
                        " its own --timesteps) to summarise with these (repeatable)")
    p.add_argument("--from-runs", type=Path, nargs="+", default=None, metavar="RUN_DIR",
                   help="summarise these finished train.py run folders (e.g. one continued "
                        "with --resume --timesteps N) instead of training")
    p.add_argument("--tiny", action="store_true", help="smoke-test settings (minutes)")
    a = p.parse_args(argv)
    if a.tiny:
        a.modes, a.seeds, a.timesteps, a.every = "none,bc+demos", "0", 400, 200
        a.curve_episodes, a.demo_episodes = 2, 2
    from agents import demos as demos_mod
    from agents.config import TrainConfig, from_mapping, load, merge, to_dict
    from agents.plots import learning_curves
    from agents.train import UsageError, execute, prepare
    from agents.warmstart import get
    from excav_gym.fileio import write_json_atomic, write_text_atomic

    modes = [m for m in a.modes.split(",") if m]
    seeds = [int(s) for s in a.seeds.split(",") if s]
    try:
        for m in modes:
            get(m, a.algo)
        if a.timesteps <= 0 or a.every <= 0:
            raise ValueError("--timesteps and --every must be positive")
        base = load(a.config) if a.config else TrainConfig(algo=a.algo)
        runs = included_runs(a)
        if a.from_runs:
            runs += [run_entry(d) for d in a.from_runs]
            modes = []
    except ValueError as err:
        print(f"sample_efficiency.py: error: {err}", file=sys.stderr)
        return 2
    runs_dir = a.out.parent / f"{a.out.stem}_runs"
    stamp = time.strftime("%Y%m%d-%H%M%S")
    demo_file = a.demos
    if demo_file is None and any(get(m, a.algo).needs_demos for m in modes):
        demo_file = runs_dir / f"demos-{stamp}.npz"
        d = demos_mod.collect(a.demo_episodes, base.demos.seed, base.train_terrains,
                              base.demos.workers, expert=base.expert,
                              noise=base.demos.noise, env=base.env)
        demos_mod.save(d, demo_file)
    demo_steps = demos_mod.load(demo_file).steps_used if demo_file else 0  # dropped episodes too
    result = {"algo": a.algo, "threshold": THRESHOLD, "timesteps": a.timesteps,
              "every": a.every, "curve_episodes": a.curve_episodes,
              "demos": str(demo_file) if demo_file else None, "demo_steps": demo_steps,
              "runs": runs, "summary": []}
    for mode in modes:
        for seed in seeds:
            over = {"algo": a.algo, "warmstart": mode, "seed": seed, "timesteps": a.timesteps,
                    "checkpoint_every": max(min(a.timesteps, 4 * a.every), 1),
                    "eval": {"every": a.every, "curve_episodes": a.curve_episodes},
                    "demos": {"file": str(demo_file) if demo_file else None}}
            if a.tiny:
                over["demos"]["episodes"] = a.demo_episodes
                over["bc"] = {"epochs": 10, "critic_steps": 50}
                over["algo_kwargs"] = {"batch_size": 64, "buffer_size": 10_000}
            cfg = from_mapping(TrainConfig, merge(to_dict(base), over))
            run_dir = runs_dir / f"{a.algo}-{mode}-seed{seed}-{stamp}"
            t0 = time.perf_counter()
            try:
                code = execute(prepare(cfg, run_dir, False, ["sample_efficiency.py"]),
                               evaluate=False)
            except UsageError as err:
                print(f"sample_efficiency.py: error: {err}", file=sys.stderr)
                return 2
            if code != 0:
                return code
            runs.append({**run_entry(run_dir), "wall_s": round(time.perf_counter() - t0, 1)})
            result["summary"] = summarise(runs, a.timesteps)
            write_json_atomic(a.out, result)
    result["summary"] = summarise(runs, a.timesteps)
    write_json_atomic(a.out, result)
    md = markdown(result["summary"])
    write_text_atomic(a.out.with_suffix(".md"), f"# Sample efficiency ({a.algo})\n\n{md}\n")
    curves = {}
    for r in runs:
        curves[f"{r['mode']} (seed {r['seed']})"] = r["curve"]
    learning_curves(curves, a.out.parent / f"{a.out.stem}_learning_curves.png")
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
