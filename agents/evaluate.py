"""Policy versus planner on the same seeded tasks (the tables: :mod:`agents.eval_tables`;
the planner's episodes reused from earlier files: :mod:`agents.planner_episodes`).

An *agent* here is anything with ``act(obs, new_episode) -> action`` bound to an
environment: :class:`~agents.policy_agent.PolicyAgent` (an SB3 model, deterministic, optionally inside the
residual wrapper) or the :class:`~agents.expert.PlannerExpert` itself. Every agent runs
task ``i`` of terrain kind ``k`` as ``env(k).reset(seed=eval.seed + i)``, so all agents
see identical terrains, soils, targets and starts; kinds outside the training terrains
are marked held out.

Per episode: success, termination reason, excavated (held) volume and the target volume
(band middle x bucket volume), ``K_bf`` and whether it is in the band, cycle time
(steps x 0.1 s), joint path length (sum of the active joints' step lengths
``||dq||``, rad), cost (sum over steps) and per rule, and decision latency (wall ms per
action, mean and worst; the planner's includes its solves, a residual policy's includes
the expert's).

Command line::

    python -m agents.evaluate --run RUN_DIR [--episodes N] [--terrains flat,slope,random]
                              [--heldout-shapes]   (+ mound, trench, step, bumps, tilt, steep)
    python -m agents.evaluate --model FILE.zip --algo sac [--residual] [--out DIR]
    python -m agents.evaluate --planner --out DIR [--terrains K] [--task-seeds S1,S2]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from agents.eval_tables import (
    RULES,
    SHORT,
    agent_rows,
    markdown,
    planner_solved_rows,
    write_results,
)
from agents.planner_episodes import (
    check_same_tasks,
    planner_episodes_from,
    planner_paths,
    task_seeds,
)
from agents.policy_agent import PolicyAgent
from agents.rollout import rollout
from excav_gym.terrain_shapes import HELDOUT_SHAPES


def run_episode(agent, env, seed: int, record: bool = False) -> dict:
    """One seeded episode of ``agent`` in ``env``; metrics (and the episode record)."""
    u = env.unwrapped
    extra0 = agent.extra_time() if hasattr(agent, "extra_time") else 0.0
    think, worst, path, q_prev, q0 = 0.0, 0.0, 0.0, None, None

    def act(obs, first: bool):
        nonlocal think, worst
        t0 = time.perf_counter()
        a = agent.act(obs, first)
        dt = time.perf_counter() - t0
        think += dt
        worst = max(worst, dt)
        return a

    def joints(*_) -> None:
        nonlocal path, q_prev, q0
        q = u.joint_positions()
        if q_prev is not None:
            path += float(np.linalg.norm(q - q_prev))
        else:
            q0 = q
        q_prev = q

    ep = rollout(env, act, seed=seed, on_reset=joints, on_step=joints, keep_infos=True)
    info, steps = ep.final_info, ep.steps
    total_cost = ep.info_sum("cost")
    costs = {r: ep.info_sum(f"cost_{r}") for r in RULES}
    if hasattr(agent, "extra_time"):
        think += agent.extra_time() - extra0
    vb = u.robot.bucket.volume
    lo, hi = info["target_lo"], info["target_hi"]
    out = {
        "seed": int(seed),
        "terrain": info["terrain_kind"],
        "success": bool(info["is_success"]),
        "reason": info["terminated_reason"],
        "excavated_cm3": 1e6 * float(info["excavated_volume"]),
        "target_cm3": 1e6 * 0.5 * (lo + hi) * vb,
        "kbf": float(info["kbf"]),
        "target": [float(lo), float(hi)],
        "kbf_in_band": bool(lo <= info["kbf"] <= hi),
        "cycle_time_s": steps * u.dt,
        "joint_path_rad": path,
        "cost": total_cost,
        **{f"cost_{r}": v for r, v in costs.items()},
        "steps": steps,
        "latency_ms": 1e3 * think / max(steps, 1),
        "latency_max_ms": 1e3 * worst,
        "q0": [round(float(x), 6) for x in q0],  # the task's start: identifies the draw
    }
    if record:
        out["record"] = u.episode_record()
    return out


def _logged(log: Path | None, key: str) -> dict:
    """Episodes already in the log ``(agent, terrain, seed) -> episode``. The log's first
    line holds ``key`` (what was evaluated: models, settings); a log of another key is
    moved aside to ``<log>.old`` and a new one begun. A torn last line (a crash mid-write)
    is ignored."""
    done: dict = {}
    if log is None:
        return done
    lines = log.read_text().splitlines() if log.is_file() else []
    try:
        same = bool(lines) and json.loads(lines[0]).get("key") == key
    except (ValueError, AttributeError):
        same = False
    if not same:
        if log.is_file():
            log.replace(log.with_name(log.name + ".old"))
        log.parent.mkdir(parents=True, exist_ok=True)
        log.write_text(json.dumps({"key": key}) + "\n")
        return done
    for line in lines[1:]:
        try:
            e = json.loads(line)
        except ValueError:
            continue
        done[(e.pop("agent"), e["terrain"], int(e["seed"]))] = e
    return done


def evaluate_agents(agents: dict, kinds, episodes: int, seed: int, train_kinds,
                    record: int = 0, progress: bool = True, log: Path | None = None,
                    log_key: str = "") -> dict:
    """Run every agent (``name -> (agent, env_for_kind)``, ``env_for_kind(kind) -> env``
    or a dict of envs) on ``episodes`` tasks per kind; returns rows, episodes, records.

    ``log``: a JSON-lines file each finished episode is appended to at once; episodes
    already in it under the same ``log_key`` are taken from it, not rerun (a crashed or
    stopped evaluation resumes where it was; the ``record`` episodes are always rerun,
    their paths are not logged)."""
    from tqdm import tqdm

    done = _logged(log, log_key)
    rows, eps, records = [], {}, {}
    total = len(agents) * len(kinds) * episodes
    bar = tqdm(total=total, desc="evaluation", unit="ep", disable=not progress)
    for name, (make_agent, make_env) in agents.items():
        eps[name] = []
        for kind in kinds:
            todo = [i for i in range(episodes)
                    if i < record or (name, kind, seed + i) not in done]
            env = make_env(kind) if todo else None
            agent = make_agent(env) if todo else None
            kind_eps = []
            for i in range(episodes):
                if i not in todo:
                    kind_eps.append(done[(name, kind, seed + i)])
                    bar.update(1)
                    continue
                ep = run_episode(agent, env, seed + i, record=i < record)
                if "record" in ep:
                    records[(name, kind, seed + i)] = ep.pop("record")
                if log is not None:
                    with open(log, "a") as f:
                        f.write(json.dumps({"agent": name, **ep}) + "\n")
                kind_eps.append(ep)
                bar.update(1)
            if env is not None:
                env.close()
            eps[name] += kind_eps
        rows += agent_rows(name, eps[name], kinds, train_kinds)
    bar.close()
    return {"rows": rows, "episodes": eps, "records": records}


# --------------------------------------------------------------------- CLI
def _policy_agents(model, algo_name, residual: bool, scale: float, expert_cfg, name: str,
                   env_cfg=None, shield: bool = False):
    """``(name, (make_agent, make_env))`` of a policy; ``shield``: its actions through
    :class:`~excav_gym.shield.ShieldedAgent` (the projection's time counts as decision
    time)."""
    from agents.envs import EnvFactory

    def make_env(kind):
        return EnvFactory((kind,), scale if residual else None,
                          expert_cfg if residual else None, env=env_cfg)()

    def make_agent(env):
        agent = PolicyAgent(model, env, name)
        if shield:
            from excav_gym.shield import ShieldedAgent

            return ShieldedAgent(agent, env)
        return agent

    return name, (make_agent, make_env)


def planner_agent(expert_cfg=None, env_cfg=None):
    """The planner expert (:class:`~agents.config.ExpertConfig` ``expert_cfg``, ``None``:
    the defaults) in the environment ``env_cfg`` (``None``: the registered one)."""
    from agents.envs import make_env
    from agents.expert import PlannerExpert

    return "planner", (lambda env: PlannerExpert(env, expert_cfg),
                       lambda kind: make_env((kind,), env=env_cfg))


def file_digest(path: Path) -> str:
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def evaluate_run(run_dir: Path, episodes: int | None = None, kinds=None, progress=True,
                 out_dir: Path | None = None, print_table: bool = True,
                 shield: bool | None = None, planner_from: Path | None = None) -> dict:
    """Evaluate a run folder's final model (and its warm-start policy, when saved)
    against the planner; writes ``evaluation/`` in the run folder. ``shield`` (default:
    the run's ``eval.shield``): also the final model through the rule shield.
    ``planner_from``: the planner's episodes taken from an earlier ``results.json`` of the
    same tasks (:func:`planner_episodes_from`) instead of rerunning the planner."""
    from agents import plots
    from agents.algos import load_model
    from agents.checkpoints import check_model_file
    from agents.config import load

    run_dir = Path(run_dir)
    cfg = load(run_dir / "config.yaml")
    kinds = tuple(kinds or cfg.eval.terrains)
    episodes = episodes or cfg.eval.episodes
    residual = cfg.warmstart == "residual"
    expert = cfg.expert
    agents = {}
    models = [("final_model.zip", f"{cfg.algo}+{cfg.warmstart}")]
    if (run_dir / "best_model.zip").is_file():
        models.append(("best_model.zip", f"{cfg.algo}+{cfg.warmstart} (best curve point)"))
    if (run_dir / "warmstart_model.zip").is_file():
        models.append(("warmstart_model.zip", f"{cfg.warmstart} only (before RL)"))
    shield = cfg.eval.shield if shield is None else shield
    if shield:
        models.insert(1, ("final_model.zip", f"{cfg.algo}+{cfg.warmstart} + shield"))
    for fname, label in models:
        path = check_model_file(run_dir / fname)
        model = load_model(cfg.algo, path)
        name, spec = _policy_agents(model, cfg.algo, residual, cfg.residual_scale, expert, label,
                                    cfg.env, shield=label.endswith(" + shield"))
        agents[name] = spec
    planner_eps = None
    if planner_from is not None:
        planner_eps = planner_episodes_from(planner_from, kinds, episodes, cfg.eval.seed)
    else:
        name, spec = planner_agent(expert, cfg.env)
        agents[name] = spec
    out_dir = Path(out_dir or run_dir / "evaluation")
    key = json.dumps({"models": {f: file_digest(run_dir / f) for f, _ in models},
                      "config": (run_dir / "config.yaml").read_text(), "episodes": episodes},
                     sort_keys=True)
    res = evaluate_agents(agents, kinds, episodes, cfg.eval.seed, cfg.train_terrains,
                          record=cfg.eval.plot_paths, progress=progress,
                          log=out_dir / "episodes.jsonl", log_key=key)
    if planner_eps is not None:
        unchecked = check_same_tasks(planner_eps, res["episodes"])
        if unchecked:
            print(f"note: {unchecked} planner episodes from {planner_from} carry no start "
                  "(q0) to compare with this run's tasks", file=sys.stderr)
        res["episodes"]["planner"] = planner_eps
        res["rows"] += agent_rows("planner", planner_eps, kinds, cfg.train_terrains)
    res["rows"] += planner_solved_rows(res["episodes"])
    meta = {"title": f"{cfg.algo} + {cfg.warmstart} vs planner", "run": str(run_dir),
            "episodes_per_terrain": episodes, "eval_seed": cfg.eval.seed,
            "train_terrains": list(cfg.train_terrains), "held_out": list(cfg.held_out),
            "planner_from": (",".join(map(str, planner_paths(planner_from)))
                             if planner_from is not None else None)}
    data = write_results(out_dir, res, meta)
    plots.bucket_paths(res["records"], out_dir)
    curve = run_dir / "learning_curve.json"
    if curve.is_file():
        plots.learning_curves({f"{cfg.algo}+{cfg.warmstart}": json.loads(curve.read_text())},
                              out_dir / "learning_curve.png")
    if print_table:
        print(markdown(data["rows"], SHORT))
    return data


def main(argv=None) -> int:
    from agents.algos import ALGOS

    p = argparse.ArgumentParser(prog="python -m agents.evaluate", description=__doc__.split("\n")[0])
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--run", type=Path, help="a run folder of train.py")
    g.add_argument("--model", type=Path, help="an SB3 model file (.zip)")
    g.add_argument("--planner", action="store_true",
                   help="the planner alone (default expert settings) into --out: a "
                        "results.json for --planner-from")
    p.add_argument("--algo", choices=ALGOS, help="algorithm of --model")
    p.add_argument("--residual", action="store_true", help="--model acts in the residual wrapper")
    p.add_argument("--episodes", type=int, default=None, help="tasks per terrain kind")
    p.add_argument("--terrains", default=None, help="comma-separated kinds (flat,slope,random)")
    p.add_argument("--heldout-shapes", action="store_true",
                   help="also evaluate on the held-out shapes (" + ", ".join(HELDOUT_SHAPES)
                        + "; excav_gym.terrain_shapes), with a 'held-out shapes' row")
    p.add_argument("--seed", type=int, default=100_000, help="first task seed (--model, --planner)")
    p.add_argument("--task-seeds", default=None,
                   help="--planner only: comma-separated task seeds to run instead of "
                        "--seed .. --seed + --episodes - 1")
    p.add_argument("--out", type=Path, default=None, help="output folder")
    p.add_argument("--video", action="store_true",
                   help="also write videos/<kind>.mp4 in the output folder: the policy and "
                        "the planner side by side on each kind's first task")
    p.add_argument("--planner-from", default=None,
                   help="take the planner's episodes from this results.json of the same "
                        "tasks (an earlier evaluation) instead of rerunning the planner; "
                        "several comma-separated: a task in a later file replaces it")
    p.add_argument("--shield", action="store_true",
                   help="also evaluate the policy through the rule shield (excav_gym.shield: "
                        "rules 4, 5, 8 and the stay row), its own row")
    a = p.parse_args(argv)
    try:
        kinds = tuple(a.terrains.split(",")) if a.terrains else None
        if a.heldout_shapes:
            base = kinds or (None if a.run is not None else ("flat", "slope", "random"))
            if base is None:
                from agents.config import load

                base = load(a.run / "config.yaml").eval.terrains if (
                    a.run / "config.yaml").is_file() else ()
            kinds = (*base, *(k for k in HELDOUT_SHAPES if k not in base))
        if kinds:
            from agents.envs import terrain_kwargs

            for k in kinds:
                terrain_kwargs((k,))
        if a.episodes is not None and a.episodes < 1:
            raise ValueError(f"--episodes={a.episodes} is invalid: at least 1")
        if a.task_seeds is not None and not a.planner:
            raise ValueError("--task-seeds is for --planner only")
        if a.planner:
            return _evaluate_planner(a, kinds)
        if a.run is not None:
            if not (a.run / "config.yaml").is_file():
                raise ValueError(f"{a.run} is not a run folder (no config.yaml)")
            evaluate_run(a.run, a.episodes, kinds, out_dir=a.out, shield=a.shield or None,
                         planner_from=a.planner_from)
            if a.video:
                _run_videos(a.run, kinds, a.out)
            return 0
        if a.algo is None:
            raise ValueError("--model needs --algo")
        return _evaluate_model(a, kinds)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2



def _evaluate_planner(a, kinds) -> int:
    """``--planner``: the planner's episodes on ``kinds`` (per task seed) into ``--out``,
    resumable through ``episodes.jsonl`` there."""
    if a.out is None:
        raise ValueError("--planner needs --out DIR")
    kinds = kinds or ("flat", "slope", "random")
    seeds = (task_seeds(a.task_seeds) if a.task_seeds is not None
             else list(range(a.seed, a.seed + (a.episodes or 8))))
    agents = dict([planner_agent()])
    eps, rows = [], []
    for s in seeds:  # one task seed at a time: any list of seeds, each logged when done
        res = evaluate_agents(agents, kinds, 1, s, (), log=a.out / "episodes.jsonl",
                              log_key=json.dumps({"planner": "default expert"}))
        eps += res["episodes"]["planner"]
    from agents.config import TrainConfig

    train = TrainConfig().train_terrains  # held-out marks as for the default job
    rows = agent_rows("planner", sorted(eps, key=lambda e: (kinds.index(e["terrain"]),
                                                            e["seed"])), kinds, train)
    data = write_results(a.out, {"rows": rows, "episodes": {"planner": eps}},
                         {"title": "planner", "task_seeds": seeds})
    print(markdown(data["rows"], SHORT))
    return 0


def _evaluate_model(a, kinds) -> int:
    from agents import plots
    from agents.algos import load_model
    from agents.checkpoints import check_model_file

    model = load_model(a.algo, check_model_file(a.model))
    kinds = kinds or ("flat", "slope", "random")
    agents = dict([_policy_agents(model, a.algo, a.residual, 0.3, None, a.model.stem),
                   planner_agent()])
    res = evaluate_agents(agents, kinds, a.episodes or 8, a.seed, (), record=3)
    out = a.out or a.model.parent / f"{a.model.stem}_evaluation"
    data = write_results(out, res, {"title": f"{a.model.name} vs planner", "model": str(a.model)})
    plots.bucket_paths(res["records"], out)
    print(markdown(data["rows"], SHORT))
    if a.video:
        from agents.video import write_videos

        write_videos(model, kinds, a.seed, out / "videos", residual_scale=0.3 if a.residual
                     else None)
        print(f"videos: {out / 'videos'}")
    return 0


def _run_videos(run_dir: Path, kinds, out_dir: Path | None) -> None:
    """``--video`` for a run folder: its final model against the planner."""
    from agents.algos import load_model
    from agents.config import load
    from agents.video import write_videos

    cfg = load(run_dir / "config.yaml")
    model = load_model(cfg.algo, run_dir / "final_model.zip")
    out = Path(out_dir or run_dir / "evaluation") / "videos"
    write_videos(model, tuple(kinds or cfg.eval.terrains), cfg.eval.seed, out, cfg.env,
                 cfg.expert, cfg.residual_scale if cfg.warmstart == "residual" else None)
    print(f"videos: {out}")


if __name__ == "__main__":
    raise SystemExit(main())
