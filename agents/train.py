"""One training run: demonstrations, warm start, RL, checkpoints, evaluation.

:func:`prepare` validates everything a run needs (configuration, demonstration file,
checkpoint to resume from, output folder) *before anything is written*, so bad input
leaves every earlier run folder untouched; :func:`execute` then runs it:

1. the run folder: ``config.yaml`` (the resolved :class:`~agents.config.TrainConfig`,
   its ``env`` and ``expert`` sections included: :func:`agents.config.load` reads it
   back), ``command.txt``/``command.json``, ``status.json``;
2. expert demonstrations (``demos.npz``, collected in parallel, or a given file);
3. the model and its warm start (:mod:`agents.warmstart`), saved as
   ``warmstart_model.zip`` and as the step-0 checkpoint;
4. RL with a tqdm bar, atomic checkpoints every ``checkpoint_every`` steps, a learning
   curve (``learning_curve.json``), CSV and TensorBoard logs in ``logs/`` (SB3's and
   the env's own metrics: :class:`agents.callbacks.EnvMetrics`); Ctrl-C saves a
   checkpoint and returns 130; ``--resume`` continues from the newest checkpoint;
5. ``final_model.zip`` and the evaluation against the planner (``evaluation/``), whose
   table is printed.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import os
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.checkpoints import (
    check_fresh,
    check_resumable,
    latest,
    new_run_dir,
    save_checkpoint,
    save_model,
    stop_signals,
)
from agents.config import TrainConfig, dump
from agents.config import load as load_config
from excav_gym.fileio import write_json_atomic, write_text_atomic


class UsageError(ValueError):
    """Bad input: reported as one line on stderr with exit code 2."""


@dataclass(frozen=True)
class Plan:
    cfg: TrainConfig
    run_dir: Path
    resume: dict | None
    demos_file: Path | None
    command: tuple[str, ...]


# --------------------------------------------------------------------- prepare
def default_run_dir(cfg: TrainConfig, root: Path = Path("runs")) -> Path:
    return new_run_dir(f"{cfg.algo}-{cfg.warmstart}-seed{cfg.seed}", root)


def prepare(cfg: TrainConfig, out: Path | None, resume: bool, command=()) -> Plan:
    """Check the request; raises :class:`UsageError` naming the problem."""
    if resume:
        try:
            ckpt = latest(check_resumable(out))
        except ValueError as err:
            raise UsageError(str(err)) from None
        demo_path = out / "demos.npz" if (out / "demos.npz").is_file() else None
        if demo_path is not None:
            _check_demos(demo_path)
        return Plan(cfg, out, ckpt, demo_path, tuple(command))
    try:
        run_dir = check_fresh(out or default_run_dir(cfg))
    except ValueError as err:
        raise UsageError(str(err)) from None
    demo_path = None
    if cfg.demos.file is not None:
        demo_path = Path(cfg.demos.file)
        _check_demos(demo_path)
    return Plan(cfg, run_dir, None, demo_path, tuple(command))


def _check_demos(path: Path) -> None:
    from agents.demos import load

    try:
        d = load(path)
    except ValueError as err:
        raise UsageError(str(err)) from None
    if d.obs.shape[1] < 1:
        raise UsageError(f"demonstration file {path} holds no observations")


def resumed_config(run_dir: Path, overrides: dict) -> TrainConfig:
    """The run's stored configuration with the allowed ``overrides`` (``timesteps``,
    ``n_envs``); other differences are :class:`UsageError`."""
    if not (run_dir / "config.yaml").is_file():
        raise UsageError(f"cannot resume {run_dir}: it is not a run folder (no config.yaml)")
    try:
        cfg = load_config(run_dir / "config.yaml")
    except ValueError as err:
        raise UsageError(f"cannot resume {run_dir}: {err}") from None
    for key, value in overrides.items():
        if value is None:
            continue
        if key in ("timesteps", "n_envs"):
            cfg = dataclasses.replace(cfg, **{key: value})
        elif getattr(cfg, key) != value:
            raise UsageError(
                f"--{key.replace('_', '-')} cannot change on --resume (the run uses "
                f"{getattr(cfg, key)!r})"
            )
    return cfg


# --------------------------------------------------------------------- pieces
def tensorboard_available() -> bool:
    return importlib.util.find_spec("tensorboard") is not None


def make_vec_env(cfg: TrainConfig, run_dir: Path):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from agents.envs import EnvFactory

    residual = cfg.residual_scale if cfg.warmstart == "residual" else None
    factory = EnvFactory(tuple(cfg.train_terrains), residual, cfg.expert, cfg.cost_penalty,
                         cfg.env, adaptive=cfg.constraint == "lagrangian")
    (run_dir / "monitor").mkdir(parents=True, exist_ok=True)
    fns = [_Monitored(factory, str(run_dir / "monitor" / f"env{i}")) for i in range(cfg.n_envs)]
    venv = DummyVecEnv(fns) if cfg.n_envs == 1 else SubprocVecEnv(fns, start_method="spawn")
    venv.seed(cfg.seed)
    return venv


@dataclass(frozen=True)
class _Monitored:
    factory: object
    filename: str

    def __call__(self):
        import torch
        from stable_baselines3.common.monitor import Monitor

        torch.set_num_threads(1)
        return Monitor(self.factory(), filename=self.filename, info_keywords=("is_success",),
                       override_existing=False)


class CurveEvaluator:
    """Deterministic policy on ``episodes`` fixed tasks of the training terrains."""

    def __init__(self, cfg: TrainConfig):
        from agents.envs import EnvFactory

        residual = cfg.residual_scale if cfg.warmstart == "residual" else None
        self.env = EnvFactory(tuple(cfg.train_terrains), residual, cfg.expert, env=cfg.env)()
        self.seeds = [cfg.eval.seed + 50_000 + i for i in range(cfg.eval.curve_episodes)]

    def __call__(self, model) -> dict:
        from agents.rollout import rollout

        succ, cost, kbf = [], [], []
        for s in self.seeds:
            ep = rollout(self.env, lambda o, _: model.predict(o, deterministic=True)[0], seed=s,
                         keep_infos=True)
            succ.append(ep.final_info["is_success"])
            cost.append(ep.info_sum("cost"))
            kbf.append(ep.final_info["kbf"])
        return {"success_rate": float(np.mean(succ)), "mean_cost": float(np.mean(cost)),
                "mean_kbf": float(np.mean(kbf)), "episodes": len(self.seeds)}


PROBE_SEED_OFFSET = 300_000
"""Task seeds of the Lagrangian's noise-free probe: ``eval.seed + this + 10_000 * seed + k``
(apart from the curve's ``+ 50_000`` and the evaluation's own)."""


def _cost_probe(cfg: TrainConfig):
    """The Lagrangian's :class:`~agents.lagrangian.CostProbe` (``None``: the training
    episodes' cost, ``lagrange_cost_source: training``)."""
    if cfg.lagrange_cost_source != "deterministic":
        return None
    from agents.envs import EnvFactory
    from agents.lagrangian import CostProbe

    residual = cfg.residual_scale if cfg.warmstart == "residual" else None
    factory = EnvFactory(tuple(cfg.train_terrains), residual, cfg.expert, env=cfg.env)
    return CostProbe(factory, cfg.lagrange_probe_episodes,
                     cfg.eval.seed + PROBE_SEED_OFFSET + 10_000 * cfg.seed)


def configure_logger(model, run_dir: Path, session: int) -> list[str]:
    from stable_baselines3.common.logger import configure

    formats = ["csv"] + (["tensorboard"] if tensorboard_available() else [])
    model.set_logger(configure(str(run_dir / "logs" / f"session{session}"), formats))
    return formats


def _status(run_dir: Path, state: str, **kw) -> None:
    write_json_atomic(run_dir / "status.json",
                      {"state": state, "time": time.strftime("%Y-%m-%d %H:%M:%S"), **kw})


def _say(msg: str) -> None:
    print(msg, flush=True)


# --------------------------------------------------------------------- execute
def execute(plan: Plan, evaluate: bool = True) -> int:
    import torch
    from stable_baselines3.common.utils import set_random_seed

    torch.set_num_threads(1)
    cfg, run_dir = plan.cfg, plan.run_dir
    set_random_seed(cfg.seed)
    run_dir.mkdir(parents=True, exist_ok=True)
    sessions = sorted((run_dir / "logs").glob("session*")) if plan.resume else []
    session = len(sessions)
    write_text_atomic(run_dir / "config.yaml", dump(cfg))
    cmd = {"argv": list(plan.command), "cwd": os.getcwd(), "python": sys.version.split()[0],
           "platform": platform.platform(), "time": time.strftime("%Y-%m-%d %H:%M:%S"),
           "resume": plan.resume is not None}
    history = []
    if (run_dir / "command.json").is_file():
        try:
            history = json.loads((run_dir / "command.json").read_text())
        except (OSError, ValueError):
            history = []
    write_json_atomic(run_dir / "command.json",
                      [*history, cmd] if isinstance(history, list) else [cmd])
    write_text_atomic(run_dir / "command.txt", "\n".join(
        " ".join(h["argv"]) for h in [*history, cmd] if isinstance(h, dict)) + "\n")
    _status(run_dir, "running", session=session)
    t_start = time.perf_counter()
    try:
        model, venv, demos, curve = _setup(plan, session)
    except KeyboardInterrupt:
        _status(run_dir, "interrupted", phase="setup")
        _say(f"interrupted during setup; {run_dir} has no checkpoint beyond what is listed there")
        return 130
    code = _learn(plan, model, venv, demos, curve)
    venv.close()
    model.logger.close()  # flush and close the CSV / TensorBoard files of this session
    if code != 0:
        return code
    save_model(model, run_dir / "final_model.zip")
    save_checkpoint(model, run_dir, model.num_timesteps, {"phase": "final"})
    _status(run_dir, "trained", steps=int(model.num_timesteps),
            wall_s=round(time.perf_counter() - t_start, 1))
    if not evaluate:
        _status(run_dir, "complete", steps=int(model.num_timesteps), evaluated=False,
                wall_s=round(time.perf_counter() - t_start, 1))
        return 0
    from agents.evaluate import evaluate_run

    _say("\nEvaluation: policy vs planner on the same seeded tasks")
    evaluate_run(run_dir)
    _status(run_dir, "complete", steps=int(model.num_timesteps),
            wall_s=round(time.perf_counter() - t_start, 1))
    _say(f"\nrun folder: {run_dir} (results: {run_dir / 'evaluation' / 'results.md'})")
    return 0


def _setup(plan: Plan, session: int):
    from agents import demos as demos_mod
    from agents import warmstart
    from agents.algos import load_model, make_model

    cfg, run_dir = plan.cfg, plan.run_dir
    w = warmstart.get(cfg.warmstart, cfg.algo)
    venv = make_vec_env(cfg, run_dir)
    demos = None
    if plan.resume is not None:
        if plan.demos_file is not None:
            demos = demos_mod.load(plan.demos_file)
        model = load_model(cfg.algo, plan.resume["model"], env=venv)
        if plan.resume.get("replay") is not None:
            model.load_replay_buffer(plan.resume["replay"])
        configure_logger(model, run_dir, session)
        pts = []
        if (run_dir / "learning_curve.json").is_file():
            pts = json.loads((run_dir / "learning_curve.json").read_text())
        pts = [p for p in pts if p["steps"] <= model.num_timesteps]
        _say(f"resuming {run_dir} at step {model.num_timesteps} of {cfg.timesteps}")
        return model, venv, demos, pts
    if w.needs_demos:
        if plan.demos_file is not None:
            demos = demos_mod.load(plan.demos_file)
            _say(f"demonstrations: {plan.demos_file} ({demos.n_episodes} episodes)")
        else:
            d = cfg.demos
            demos = demos_mod.collect(d.episodes, d.seed, cfg.train_terrains, d.workers,
                                      expert=cfg.expert, noise=d.noise, env=cfg.env,
                                      backend=d.backend, ray_address=d.ray_address)
            _say(f"demonstrations: {demos.n_episodes} expert episodes ({len(demos)} steps; "
                 f"expert success {demos.n_episodes}/{demos.attempted}, "
                 f"{demos.steps_used} env steps in all)")
        demos_mod.save(demos, run_dir / "demos.npz")
    model = make_model(cfg.algo, venv, cfg.seed, warm=cfg.warmstart != "none",
                       overrides=dict(cfg.algo_kwargs), noise=cfg.td3_noise,
                       noise_steps=cfg.td3_noise_steps)
    formats = configure_logger(model, run_dir, session)
    if "tensorboard" not in formats:
        _say("TensorBoard is not installed: logs are written as CSV only (logs/)")
    info = {"mode": cfg.warmstart, **w.apply(model, demos, cfg)}
    if cfg.bc.dagger_rounds > 0 and cfg.warmstart in ("bc", "bc+demos"):
        info["dagger"] = _dagger(model, cfg, demos, run_dir)
    write_json_atomic(run_dir / "warmstart.json", info)
    if cfg.warmstart not in ("none", "residual"):
        save_model(model, run_dir / "warmstart_model.zip")
    save_checkpoint(model, run_dir, 0, {"phase": "warmstart"})
    return model, venv, demos, []


def _dagger(model, cfg: TrainConfig, demos, run_dir: Path) -> list[dict]:
    from agents import demos as demos_mod
    from agents.dagger import dagger
    from agents.envs import make_env

    env = make_env(cfg.train_terrains, env=cfg.env)
    b = cfg.bc
    data, log = dagger(model, env, demos, rounds=b.dagger_rounds, episodes=b.dagger_episodes,
                       beta=b.dagger_beta, seed=cfg.demos.seed + 100_000,
                       epochs=max(b.epochs // 2, 1), batch_size=b.batch_size, lr=b.lr,
                       expert=cfg.expert, ppo_log_std=b.ppo_log_std,
                       sac_log_std=b.sac_log_std)
    env.close()
    demos_mod.save(data, run_dir / "dagger_labels.npz")
    for entry in log:
        _say(f"DAgger round {entry['round']}: policy success {entry['policy_success']} "
             f"({entry['policy_episodes']} episodes), {entry['transitions']} labelled states, "
             f"{entry['env_steps_total']} env steps so far")
    return log


def _learn(plan: Plan, model, venv, demos, curve_points) -> int:
    from stable_baselines3.common.callbacks import CallbackList

    from agents.algos import OFF_POLICY
    from agents.callbacks import ActorGuard, Checkpointer, EnvMetrics, LearningCurve, ProgressBar

    cfg, run_dir = plan.cfg, plan.run_dir
    curve = LearningCurve(CurveEvaluator(cfg), cfg.eval.every, run_dir / "learning_curve.json",
                          curve_points, best=run_dir / "best_model.zip")
    if cfg.eval.every > 0 and not curve.points:
        p = curve.record(model.num_timesteps, model)
        _say(f"before RL: success {p['success_rate']:.0%}, cost/episode {p['mean_cost']:.3f} "
             f"on {p['episodes']} curve tasks")
    remaining = cfg.timesteps - model.num_timesteps
    if remaining <= 0:
        _say(f"already trained for {model.num_timesteps} >= {cfg.timesteps} steps")
        return 0
    cbs = [ProgressBar(cfg.timesteps, model.num_timesteps),
           Checkpointer(run_dir, cfg.checkpoint_every), curve, EnvMetrics()]
    if cfg.constraint == "lagrangian":
        from agents.lagrangian import LagrangeMultiplier

        cbs.append(LagrangeMultiplier(cfg.cost_penalty, cfg.cost_budget, cfg.lagrange_lr,
                                      cfg.lagrange_update_episodes, cfg.lagrange_max,
                                      run_dir / "lagrangian.json", probe=_cost_probe(cfg)))
    b = cfg.bc
    if cfg.algo in OFF_POLICY and cfg.warmstart != "none":
        alpha = b.reg_alpha if demos is not None else 0.0
        if alpha > 0 or b.freeze_steps > 0 or b.actor_lr_scale != 1.0 or b.anchor > 0:
            cbs.append(ActorGuard(demos, alpha, b.freeze_steps, b.actor_lr_scale,
                                  b.batch_size, cfg.seed, b.reg_norm, b.anchor))
    try:
        with stop_signals():  # Ctrl-C / SIGTERM: a checkpoint, also for a background run
            model.learn(total_timesteps=remaining, callback=CallbackList(cbs),
                        reset_num_timesteps=plan.resume is None and model.num_timesteps == 0,
                        log_interval=10)
    except KeyboardInterrupt:
        cbs[0]._on_training_end()
        entry = save_checkpoint(model, run_dir, model.num_timesteps, {"phase": "interrupted"})
        _status(run_dir, "interrupted", steps=int(model.num_timesteps))
        _say(f"\ninterrupted at step {entry['steps']}: checkpoint saved in "
             f"{run_dir / 'checkpoints'}; continue with --resume --out {run_dir}")
        return 130
    if cfg.eval.every > 0 and (not curve.points or curve.points[-1]["steps"] < model.num_timesteps):
        curve.record(model.num_timesteps, model)
    return 0
