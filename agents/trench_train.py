"""The trench job: a learned dig scheduler on ``ExcavGym/UR5Trench-v0`` (issue 14).

    python train.py --env trench [--algo sac|ppo|td3] [--warmstart none|bc|bc+demos]
        [--timesteps CYCLES] [--seed N] [--config YAML] [--out RUN_DIR] [--resume]
    python -m agents.trench_train ...            (the same)

One env step is one dig cycle (a semi-MDP), so ``timesteps`` counts cycles. The job
(:class:`agents.trench_config.TrenchTrainConfig`, frozen; ``configs/trench.yaml``
writes the defaults out):

1. the run folder as ``train.py``'s dig job writes it: ``config.yaml`` (the resolved
   configuration, readable by ``--config``), ``command.txt``/``command.json``,
   ``status.json``, ``checkpoints/`` (atomic, ``latest.json``), ``logs/`` (SB3's CSV),
   ``monitor/`` (per training episode: return, cycles, success);
2. warm start (``bc``, ``bc+demos``): ``demo_episodes`` episodes of the paper's
   procedure (:class:`agents.trench_policy.PaperProcedure`) on the training terrains
   (reset seeds ``demo_seed + i``; :mod:`agents.trench_demos`), saved as ``demos.npz``;
   the actor is cloned on the procedure's actions (:func:`agents.bc.clone`,
   :class:`agents.config.BCConfig` ``bc``), ``bc+demos`` also puts the transitions in the
   SAC/TD3 replay buffer and fits the critic on them (``bc.critic_steps``);
   ``warmstart.json``, ``warmstart_model.zip``;
3. RL for ``timesteps`` cycles (SAC/TD3: the actor's step frozen for
   ``bc.freeze_steps`` cycles, then at ``bc.actor_lr_scale`` x the learning rate:
   :class:`agents.callbacks.ActorGuard`); every ``eval_every`` cycles a learning-curve
   point on ``curve_episodes`` seeded training terrains (seeds ``curve_seed + i``,
   disjoint from the demonstrations' and from the evaluation's 10000+ / 20000+ used in
   ``docs/results/paper/productivity/scheduler.md``), ``learning_curve.json``;
4. ``final_model.zip``, ``best_model.zip`` (the best curve point, :func:`selection_key`:
   highest success rate, then lowest mean total time + ``w_cost / w_time`` s per unit of
   mean rule cost) and what ``python -m agents.productivity --policy
   RUN_DIR`` loads: ``model.zip`` (``deploy``: ``best`` or ``final``) and ``run.json``
   (``algo``, ``env: "trench"``, the env configuration, ``deploy``, steps). Ctrl-C or
   SIGTERM during RL saves a checkpoint and still deploys ``model.zip`` (``run.json``
   ``interrupted: true``), exit code 130; ``--resume --out RUN_DIR [--timesteps N]`` goes on.

The env is ``UR5Trench-v0`` with ``env`` (a :class:`~excav_gym.envs.trench_cycle.TrenchConfig`;
the job's default differs from the env's in two fields: ``objective: length``, the
planner objective of every dig - about 15x cheaper per cycle than ``time`` on one core
and the one with which the procedure finishes the paper's region, see
``docs/results/paper/productivity/README.md``; and ``w_cost: 0.5`` (:data:`TRAIN_W_COST`),
so that the rule cost is in the reward the scheduler learns from).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.trench_config import (
    ALGO_DEFAULTS,
    DEMO_TEACHERS,
    ENV_ID,
    TERRAINS,
    TRENCH_ALGOS,
    TRENCH_WARM_STARTS,
    TrenchTrainConfig,
    dump,
    load_config,
    make_env,
)
from agents.trench_demos import collect_demos, load_demos
from excav_gym.config_loader import from_dict, merge, to_dict
from excav_gym.envs.trench_cycle import TrenchConfig
from excav_gym.fileio import write_json_atomic, write_text_atomic
from excav_gym.validate import int_min


@dataclass(frozen=True)
class _Monitored:
    cfg: TrenchTrainConfig
    filename: str

    def __call__(self):
        from stable_baselines3.common.monitor import Monitor

        return Monitor(make_env(self.cfg), filename=self.filename,
                       info_keywords=("is_success", "cycles", "total_time"),
                       override_existing=False)


def make_vec_env(cfg: TrenchTrainConfig, run_dir: Path):
    from stable_baselines3.common.vec_env import DummyVecEnv

    (run_dir / "monitor").mkdir(parents=True, exist_ok=True)
    venv = DummyVecEnv([_Monitored(cfg, str(run_dir / "monitor" / "env0"))])
    venv.seed(cfg.seed)
    return venv


def _procedure_teacher(cfg: TrenchTrainConfig, say=print):
    return collect_demos(cfg, say), None


def _rollout_teacher(cfg: TrenchTrainConfig, say=print):
    from agents.trench_rollout import collect_rollout_demos

    return collect_rollout_demos(cfg, say)


TEACHERS = {"procedure": _procedure_teacher, "rollout": _rollout_teacher}
"""``TrenchTrainConfig.demo_teacher`` -> ``(cfg, say) -> (DemoSet, report or None)``
(``report``: written to ``rollouts.json``)."""


# --------------------------------------------------------------------- learning curve
class CurveEvaluator:
    """The deterministic policy on ``curve_episodes`` seeded training terrains."""

    def __init__(self, cfg: TrenchTrainConfig):
        self.env = make_env(cfg)
        self.seeds = [cfg.curve_seed + i for i in range(cfg.curve_episodes)]

    def __call__(self, model) -> dict:
        from agents.productivity import run_episode

        eps = [run_episode(self.env, model, s) for s in self.seeds]
        return {"success_rate": float(np.mean([e["success"] for e in eps])),
                "mean_cost": float(np.mean([e["cost"] for e in eps])),
                "mean_cycles": float(np.mean([e["cycles"] for e in eps])),
                "mean_total_time": float(np.mean([e["total_time"] for e in eps])),
                "episodes": len(eps)}


def selection_key(p: dict, s_per_cost: float) -> tuple:
    """A curve point's rank: completion first, then the shortest total time with the rule
    cost counted as ``s_per_cost`` seconds per unit (the reward's ``w_cost / w_time``)."""
    return (p["success_rate"], -(p["mean_total_time"] + s_per_cost * p["mean_cost"]))


def _curve(evaluate, every: int, path: Path, points, best: Path, s_per_cost: float = 0.0):
    from agents.callbacks import LearningCurve

    class TrenchCurve(LearningCurve):
        @staticmethod
        def _key(p: dict) -> tuple:
            return selection_key(p, s_per_cost)

    return TrenchCurve(evaluate, every, path, points, best=best)


# --------------------------------------------------------------------- run
@dataclass(frozen=True)
class Plan:
    cfg: TrenchTrainConfig
    run_dir: Path
    resume: dict | None
    command: tuple[str, ...]


def default_run_dir(cfg: TrenchTrainConfig, root: Path = Path("runs")) -> Path:
    from agents.checkpoints import new_run_dir

    return new_run_dir(f"trench-{cfg.algo}-{cfg.warmstart}-seed{cfg.seed}", root)


def prepare(cfg: TrenchTrainConfig, out: Path | None, resume: bool, command=()) -> Plan:
    """Check the request before anything is written (``ValueError`` naming the problem)."""
    from agents.checkpoints import check_fresh, check_resumable, latest

    if resume:
        return Plan(cfg, out, latest(check_resumable(out)), tuple(command))
    run_dir = check_fresh(out or default_run_dir(cfg))
    if cfg.needs_demos and cfg.demos_file is not None:
        d = load_demos(Path(cfg.demos_file))
        n = cfg.env.profile_points + 3
        if d.obs.shape[1] != n:
            raise ValueError(f"demonstration file {cfg.demos_file} has {d.obs.shape[1]}-D "
                             f"observations, the env {n}")
    return Plan(cfg, run_dir, None, tuple(command))


def _status(run_dir: Path, state: str, **kw) -> None:
    write_json_atomic(run_dir / "status.json",
                      {"state": state, "time": time.strftime("%Y-%m-%d %H:%M:%S"), **kw})


def _write_command(run_dir: Path, command, resumed: bool) -> None:
    cmd = {"argv": list(command), "cwd": os.getcwd(), "python": sys.version.split()[0],
           "platform": platform.platform(), "time": time.strftime("%Y-%m-%d %H:%M:%S"),
           "resume": resumed}
    history: list = []
    if (run_dir / "command.json").is_file():
        try:
            history = json.loads((run_dir / "command.json").read_text())
        except (OSError, ValueError):
            history = []
    history = [*history, cmd] if isinstance(history, list) else [cmd]
    write_json_atomic(run_dir / "command.json", history)
    write_text_atomic(run_dir / "command.txt", "\n".join(
        " ".join(h["argv"]) for h in history if isinstance(h, dict)) + "\n")


def seconds_per_cost(env: TrenchConfig) -> float:
    """The reward's price of a unit of rule cost in seconds (``w_cost / w_time``)."""
    return env.w_cost / env.w_time if env.w_time > 0 else 0.0


def deployed_point(run_dir: Path, cfg: TrenchTrainConfig) -> int | None:
    """The cycle of the curve point ``best_model.zip`` holds (the first best by
    :func:`selection_key`, as the curve saved it), or ``None`` without a curve."""
    path = run_dir / "learning_curve.json"
    points = json.loads(path.read_text()) if path.is_file() else []
    if not points:
        return None
    keys = [selection_key(p, seconds_per_cost(cfg.env)) for p in points]
    return int(points[keys.index(max(keys))]["steps"])


def write_run_json(cfg: TrenchTrainConfig, run_dir: Path, steps: int,
                   interrupted: bool = False) -> Path:
    """``run.json``: what :func:`agents.productivity.load_policy` reads (and, with
    ``deploy: best``, ``deployed_steps``: the cycle of the deployed curve point)."""
    deployed = deployed_point(run_dir, cfg) if cfg.deploy == "best" else int(steps)
    return write_json_atomic(run_dir / "run.json", {
        "algo": cfg.algo, "env": "trench", "env_id": ENV_ID, "env_config": to_dict(cfg.env),
        "terrain": cfg.terrain, "warmstart": cfg.warmstart, "deploy": cfg.deploy,
        "steps": int(steps), "seed": cfg.seed, "interrupted": bool(interrupted),
        "deployed_steps": deployed})


def _deploy(cfg: TrenchTrainConfig, run_dir: Path, steps: int, interrupted: bool = False) -> Path:
    """``model.zip`` <- ``best_model.zip`` (``deploy: best``, when there is one) or
    ``final_model.zip``, and ``run.json``; returns the source."""
    best = run_dir / "best_model.zip"
    src = best if cfg.deploy == "best" and best.is_file() else run_dir / "final_model.zip"
    shutil.copyfile(src, run_dir / "model.zip")
    write_run_json(dataclasses.replace(cfg, deploy="best" if src == best else "final"), run_dir,
                   steps, interrupted)
    return src


def execute(plan: Plan, say=print) -> int:
    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.utils import set_random_seed

    from agents import demos as demos_mod
    from agents.algos import OFF_POLICY, load_model, make_model
    from agents.callbacks import ActorGuard, Checkpointer, ProgressBar
    from agents.checkpoints import save_checkpoint, save_model, stop_signals
    from agents.warmstart import WARM_STARTS

    torch.set_num_threads(1)
    cfg, run_dir = plan.cfg, plan.run_dir
    set_random_seed(cfg.seed)
    run_dir.mkdir(parents=True, exist_ok=True)
    session = len(sorted((run_dir / "logs").glob("session*"))) if plan.resume else 0
    write_text_atomic(run_dir / "config.yaml", dump(cfg))
    _write_command(run_dir, plan.command, plan.resume is not None)
    _status(run_dir, "running", session=session)
    t0 = time.perf_counter()
    venv = make_vec_env(cfg, run_dir)
    demos, points = None, []
    if plan.resume is not None:
        model = load_model(cfg.algo, plan.resume["model"], env=venv)
        if plan.resume.get("replay") is not None:
            model.load_replay_buffer(plan.resume["replay"])
        if cfg.bc.reg_alpha > 0 and (run_dir / "demos.npz").is_file():
            demos = load_demos(run_dir / "demos.npz")
        if (run_dir / "learning_curve.json").is_file():
            points = [p for p in json.loads((run_dir / "learning_curve.json").read_text())
                      if p["steps"] <= model.num_timesteps]
        say(f"resuming {run_dir} at cycle {model.num_timesteps} of {cfg.timesteps}")
    else:
        if cfg.needs_demos and cfg.demos_file is not None:
            demos = load_demos(Path(cfg.demos_file))
            demos_mod.save(demos, run_dir / "demos.npz")
        elif cfg.needs_demos:
            demos, report = TEACHERS[cfg.demo_teacher](cfg, say)
            demos_mod.save(demos, run_dir / "demos.npz")
            if report is not None:
                write_json_atomic(run_dir / "rollouts.json", report)
        if demos is not None:
            say(f"demonstrations ({cfg.demo_teacher}): {demos.n_episodes} episodes, "
                f"{len(demos)} cycles, success {int(demos.episode_success.sum())}/"
                f"{demos.n_episodes}; {demos.steps_used} env steps to collect")
        kw = {**ALGO_DEFAULTS[cfg.algo], **cfg.algo_kwargs}
        model = make_model(cfg.algo, venv, cfg.seed, warm=cfg.needs_demos, overrides=kw)
    model.set_logger(configure(str(run_dir / "logs" / f"session{session}"), ["csv"]))
    if plan.resume is None:
        info = {"mode": cfg.warmstart, "demo_cycles": len(demos) if demos is not None else 0}
        if cfg.needs_demos:
            info.update(WARM_STARTS[cfg.warmstart].apply(model, demos, cfg))
            save_model(model, run_dir / "warmstart_model.zip")
        write_json_atomic(run_dir / "warmstart.json", info)
        save_checkpoint(model, run_dir, 0, {"phase": "warmstart"})
    curve = _curve(CurveEvaluator(cfg), cfg.eval_every, run_dir / "learning_curve.json",
                   points, run_dir / "best_model.zip", seconds_per_cost(cfg.env))
    if cfg.eval_every > 0 and not curve.points:
        p = curve.record(model.num_timesteps, model)
        say(f"before RL: success {p['success_rate']:.0%}, {p['mean_cycles']:.2f} cycles, "
            f"{p['mean_total_time']:.1f} s on {p['episodes']} curve terrains")
    remaining = cfg.timesteps - model.num_timesteps
    cbs = [ProgressBar(cfg.timesteps, model.num_timesteps),
           Checkpointer(run_dir, cfg.checkpoint_every), curve]
    b = cfg.bc
    if cfg.algo in OFF_POLICY and cfg.needs_demos and (b.freeze_steps > 0 or b.actor_lr_scale != 1.0
                                                       or b.anchor > 0 or b.reg_alpha > 0):
        alpha = b.reg_alpha if demos is not None else 0.0
        cbs.append(ActorGuard(demos if alpha > 0 else None, alpha,
                              max(b.freeze_steps - model.num_timesteps, 0), b.actor_lr_scale,
                              b.batch_size, cfg.seed, b.reg_norm, b.anchor))
    if remaining > 0:
        try:
            with stop_signals():  # Ctrl-C / SIGTERM: a checkpoint, also for a background run
                model.learn(total_timesteps=remaining, callback=CallbackList(cbs),
                            reset_num_timesteps=plan.resume is None, log_interval=5)
        except KeyboardInterrupt:
            cbs[0]._on_training_end()
            entry = save_checkpoint(model, run_dir, model.num_timesteps, {"phase": "interrupted"})
            save_model(model, run_dir / "final_model.zip")
            src = _deploy(cfg, run_dir, model.num_timesteps, interrupted=True)
            _status(run_dir, "interrupted", steps=int(model.num_timesteps), model=src.name)
            say(f"\ninterrupted at cycle {entry['steps']} (model.zip = {src.name}): continue "
                f"with --resume --out {run_dir}")
            venv.close()
            return 130
    if cfg.eval_every > 0 and (not curve.points or curve.points[-1]["steps"] < model.num_timesteps):
        curve.record(model.num_timesteps, model)
    venv.close()
    model.logger.close()
    save_model(model, run_dir / "final_model.zip")
    save_checkpoint(model, run_dir, model.num_timesteps, {"phase": "final"})
    src = _deploy(cfg, run_dir, model.num_timesteps)
    wall = round(time.perf_counter() - t0, 1)
    _status(run_dir, "complete", steps=int(model.num_timesteps), wall_s=wall,
            model=src.name)
    say(f"run folder: {run_dir} (model.zip = {src.name}, {model.num_timesteps} cycles, "
        f"{wall} s); evaluate: python -m agents.productivity --policy {run_dir} "
        f"--terrain heldout --episodes 30 --out DIR")
    return 0


# --------------------------------------------------------------------- command line
def parser(prog: str = "train.py --env trench") -> argparse.ArgumentParser:
    from agents.cli import _Parser

    p = _Parser(prog=prog, description=(
        "Train a dig scheduler (one step = one dig cycle) on ExcavGym/UR5Trench-v0, "
        "warm-started by cloning the paper's procedure."))
    p.add_argument("--algo", choices=TRENCH_ALGOS, default=None, help="default: sac")
    p.add_argument("--warmstart", choices=TRENCH_WARM_STARTS, default=None,
                   help="default: bc+demos (ppo: bc)")
    p.add_argument("--timesteps", type=int, default=None, help="dig cycles of RL (default: 800)")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--terrain", choices=TERRAINS, default=None, help="default: train")
    p.add_argument("--objective", choices=("time", "length"), default=None,
                   help="planner objective of every dig (default: length)")
    p.add_argument("--demo-episodes", type=int, default=None,
                   help="procedure episodes to clone (default: 20)")
    p.add_argument("--demo-teacher", choices=DEMO_TEACHERS, default=None,
                   help="who demonstrates: procedure (default) or rollout (the best first "
                        "request around the procedure's, by rollouts of it)")
    p.add_argument("--demos", default=None,
                   help="demos.npz of an earlier trench run (instead of collecting)")
    p.add_argument("--eval-every", type=int, default=None,
                   help="cycles between learning-curve points (0: off; default: 200)")
    p.add_argument("--config", type=Path, default=None, help="YAML over the defaults")
    p.add_argument("--out", type=Path, default=None,
                   help="run folder (default: runs/trench-<algo>-<warmstart>-seed<N>-<time>)")
    p.add_argument("--resume", action="store_true", help="continue --out from its newest checkpoint")
    return p


def build_config(a: argparse.Namespace) -> TrenchTrainConfig:
    if a.demo_episodes is not None:
        int_min("--demo-episodes", a.demo_episodes, 1, "a positive integer")
    if a.timesteps is not None:
        int_min("--timesteps", a.timesteps, 0, "dig cycles of RL, >= 0 (0: the clone only)")
    if a.eval_every is not None:
        int_min("--eval-every", a.eval_every, 0)
    if a.seed is not None:
        int_min("--seed", a.seed, 0)
    cfg = load_config(a.config)
    over = {k: v for k, v in (("algo", a.algo), ("warmstart", a.warmstart),
                              ("timesteps", a.timesteps), ("seed", a.seed),
                              ("terrain", a.terrain), ("demo_episodes", a.demo_episodes),
                              ("eval_every", a.eval_every), ("demos_file", a.demos),
                              ("demo_teacher", a.demo_teacher))
            if v is not None}
    if a.algo == "ppo" and a.warmstart is None and cfg.warmstart == "bc+demos":
        over["warmstart"] = "bc"
    if a.objective is not None:
        over["env"] = {"objective": a.objective}
    if not over:
        return cfg
    return from_dict(TrenchTrainConfig, merge(to_dict(cfg), over))


def main(argv: list[str] | None = None, prog: str = "train.py --env trench") -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    a = parser(prog).parse_args(argv)
    command = [*prog.split(), *argv]
    try:
        if a.resume:
            if a.config is not None:
                raise ValueError("--config cannot be given with --resume (the run folder "
                                 "holds its configuration)")
            if a.out is None:
                raise ValueError("--resume needs --out RUN_DIR (the run folder to continue)")
            cfg = load_config(a.out / "config.yaml") if (a.out / "config.yaml").is_file() else None
            if cfg is None:
                raise ValueError(f"cannot resume {a.out}: it is not a run folder (no config.yaml)")
            if a.timesteps is not None:
                int_min("--timesteps", a.timesteps, 1, "a positive integer")
                cfg = dataclasses.replace(cfg, timesteps=a.timesteps)
        else:
            cfg = build_config(a)
        plan = prepare(cfg, a.out, a.resume, command)
    except (ValueError, TypeError) as err:
        msg = str(err).splitlines()[0] if str(err) else type(err).__name__
        print(f"{prog}: error: {msg}", file=sys.stderr)
        return 2
    return execute(plan)


__all__ = ["build_config", "execute", "main", "parser", "prepare", "selection_key"]

if __name__ == "__main__":
    raise SystemExit(main(prog="python -m agents.trench_train"))
