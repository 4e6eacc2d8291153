"""``train.py``'s command line: parse, validate, run. Bad input -> one line, exit 2.

With no arguments it runs the built-in default job (:class:`agents.config.TrainConfig`
defaults, written out in ``configs/default.yaml``): collect 400 expert demonstrations
(plans with a rule-5 margin, so a learner that imitates them with a small error still
keeps rule 5; executed actions with noise 0.03, expert labels: DART), warm-start TD3
from them (behaviour cloning + demonstrations in the replay buffer + a critic-only
warm-up), train 10k env steps on the cost-penalised reward with the actor guarded
(:class:`agents.callbacks.ActorGuard`), evaluate against the planner on seeded tasks
including a held-out terrain kind, and print the comparison table.

``--env`` picks the job (:data:`JOBS`): ``dig`` (the default: one scoop,
``ExcavGym/UR5Dig-v0``, the flags below) or ``trench`` (a dig scheduler on
``ExcavGym/UR5Trench-v0``, one step = one dig cycle: :mod:`agents.trench_train`, its own
flags: ``train.py --env trench --help``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agents.algos import ALGOS
from agents.warmstart import WARM_STARTS
from excav_gym.validate import int_min

JOBS: dict[str, str] = {
    "dig": "agents.cli:main_dig",
    "trench": "agents.trench_train:main",
}
"""``train.py --env NAME`` -> the ``module:function(argv, prog)`` that runs that job."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit code 2 (argparse prints usage too)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def parser(prog: str = "train.py") -> argparse.ArgumentParser:
    p = _Parser(prog=prog, description=(
        "Warm-start an SB3 agent from the excavation planner, train it and evaluate it "
        "against the planner. With no arguments: the built-in default job "
        "(configs/default.yaml)."))
    p.add_argument("--env", choices=tuple(JOBS), default="dig",
                   help="the job: dig (one scoop, UR5Dig-v0; default) or trench (a dig "
                        "scheduler on UR5Trench-v0: train.py --env trench --help)")
    p.add_argument("--algo", choices=ALGOS, default=None, help="RL algorithm (default: td3)")
    p.add_argument("--warmstart", choices=tuple(WARM_STARTS), default=None,
                   help="warm-start mode (default: bc+demos)")
    p.add_argument("--timesteps", type=int, default=None, help="env steps of RL training (default: 10000)")
    p.add_argument("--n-envs", type=int, default=None, help="parallel training environments (default: 1)")
    p.add_argument("--seed", type=int, default=None, help="seed of the run (default: 0)")
    p.add_argument("--config", type=Path, default=None, help="YAML file over the defaults")
    p.add_argument("--out", type=Path, default=None, help="run folder (default: runs/<algo>-<warmstart>-seed<N>-<time>)")
    p.add_argument("--resume", action="store_true", help="continue --out from its newest checkpoint")
    p.add_argument("--demos", type=Path, default=None, help="use this demonstration file (.npz)")
    p.add_argument("--demo-episodes", type=int, default=None, help="expert episodes to collect")
    p.add_argument("--backend", choices=("process", "ray"), default=None,
                   help="where demonstrations are collected: this machine's process pool "
                        "(default) or Ray")
    p.add_argument("--ray-address", default=None,
                   help="a running Ray cluster (HOST:PORT) for --backend ray (default: local)")
    p.add_argument("--eval-episodes", type=int, default=None, help="evaluation tasks per terrain")
    p.add_argument("--constraint", choices=("penalty", "lagrangian"), default=None,
                   help="the rule cost in training: a fixed penalty cost_penalty (default) or "
                        "a Lagrange multiplier adapted to keep the episode cost under "
                        "--cost-budget (agents.lagrangian)")
    p.add_argument("--cost-budget", type=float, default=None,
                   help="episode rule-cost budget of --constraint lagrangian (default: 0.05)")
    p.add_argument("--lagrange-cost-source", choices=("training", "deterministic"), default=None,
                   help="the cost a dual step of --constraint lagrangian reads: the training "
                        "episodes (default; exploration noise included) or noise-free probe "
                        "episodes of the current policy (lagrange_probe_episodes)")
    p.add_argument("--dagger-rounds", type=int, default=None,
                   help="DAgger rounds after cloning (bc/bc+demos warm starts; default: 0), "
                        "on the training terrains (e.g. --train-terrains wide)")
    p.add_argument("--train-terrains", default=None,
                   help="comma-separated training kinds (flat,slope,random) or 'wide' "
                        "(excav_gym.terrain_shapes; default: wide)")
    return p


def _positive(name: str, v: int | None) -> None:
    """``--name`` is unset or a positive integer."""
    if v is not None:
        int_min(f"--{name}", v, 1, "a positive integer")


def build_config(a: argparse.Namespace):
    """Defaults < ``--config`` YAML < flags."""
    from agents.config import TrainConfig, from_mapping, load, merge, to_dict

    _positive("timesteps", a.timesteps)
    _positive("n-envs", a.n_envs)
    _positive("demo-episodes", a.demo_episodes)
    _positive("eval-episodes", a.eval_episodes)
    if a.seed is not None:
        int_min("--seed", a.seed, 0)
    cfg = load(a.config) if a.config is not None else TrainConfig()
    over: dict = {k: v for k, v in (("algo", a.algo), ("warmstart", a.warmstart),
                                    ("timesteps", a.timesteps), ("n_envs", a.n_envs),
                                    ("seed", a.seed), ("constraint", a.constraint),
                                    ("cost_budget", a.cost_budget),
                                    ("lagrange_cost_source", a.lagrange_cost_source))
                  if v is not None}
    if a.dagger_rounds is not None:
        int_min("--dagger-rounds", a.dagger_rounds, 0)
        over["bc"] = {"dagger_rounds": a.dagger_rounds}
    if a.train_terrains is not None:
        over["train_terrains"] = [k.strip() for k in a.train_terrains.split(",") if k.strip()]
    demos = {k: v for k, v in (("file", str(a.demos) if a.demos else None),
                               ("episodes", a.demo_episodes), ("backend", a.backend),
                               ("ray_address", a.ray_address)) if v is not None}
    if a.ray_address is not None and (a.backend or "process") != "ray":
        raise ValueError("--ray-address needs --backend ray")
    if demos:
        over["demos"] = demos
    if a.eval_episodes is not None:
        over["eval"] = {"episodes": a.eval_episodes}
    if not over:
        return cfg
    return from_mapping(TrainConfig, merge(to_dict(cfg), over))


def _split_env(argv: list[str]) -> tuple[str, list[str]]:
    """``--env NAME`` / ``--env=NAME`` taken out of ``argv`` (default ``dig``)."""
    rest, env, i = [], "dig", 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--env" and i + 1 < len(argv):
            env, i = argv[i + 1], i + 2
            continue
        if arg.startswith("--env="):
            env = arg.split("=", 1)[1]
        else:
            rest.append(arg)
        i += 1
    return env, rest


def _run_env(rest: list[str]) -> str | None:
    """The job a run folder was trained by (``run.json``'s ``env``), for ``--resume --out
    DIR`` without ``--env``; ``None`` when the folder does not say."""
    import json
    from pathlib import Path

    out = None
    for i, arg in enumerate(rest):
        if arg == "--out" and i + 1 < len(rest):
            out = rest[i + 1]
        elif arg.startswith("--out="):
            out = arg.split("=", 1)[1]
    path = Path(out) / "run.json" if out else None
    if path is None or not path.is_file():
        return None
    try:
        env = json.loads(path.read_text()).get("env")
    except (OSError, ValueError):
        return None
    return env if env in JOBS else None


def main(argv=None) -> int:
    """Dispatch on ``--env`` (:data:`JOBS`)."""
    import importlib

    argv = list(sys.argv[1:] if argv is None else argv)
    env, rest = _split_env(argv)
    if "--resume" in rest and not any(a == "--env" or a.startswith("--env=") for a in argv):
        env = _run_env(rest) or env
    if env not in JOBS:
        print(f"train.py: error: argument --env: invalid choice: {env!r} (choose from "
              f"{', '.join(map(repr, JOBS))})", file=sys.stderr)
        return 2
    mod, fn = JOBS[env].split(":")
    job = getattr(importlib.import_module(mod), fn)
    return job(rest, prog="train.py" if env == "dig" else f"train.py --env {env}")


def main_dig(argv=None, prog: str = "train.py") -> int:
    """The dig job (``ExcavGym/UR5Dig-v0``)."""
    from agents.train import UsageError, execute, prepare, resumed_config

    a = parser(prog).parse_args(argv)
    command = ["train.py", *(sys.argv[1:] if argv is None else argv)]
    try:
        if a.resume:
            if a.config is not None:
                raise UsageError("--config cannot be given with --resume (the run folder "
                                 "holds its configuration)")
            _positive("timesteps", a.timesteps)
            _positive("n-envs", a.n_envs)
            if a.out is None:
                raise UsageError("--resume needs --out RUN_DIR (the run folder to continue)")
            cfg = resumed_config(a.out, {"algo": a.algo, "warmstart": a.warmstart,
                                         "seed": a.seed, "timesteps": a.timesteps,
                                         "n_envs": a.n_envs})
        else:
            cfg = build_config(a)
        plan = prepare(cfg, a.out, a.resume, command)
    except ValueError as err:
        msg = str(err).splitlines()[0] if str(err) else type(err).__name__
        print(f"train.py: error: {msg}", file=sys.stderr)
        return 2
    return execute(plan)


__all__ = ["JOBS", "build_config", "main", "main_dig", "parser"]
