"""The productivity test (the paper's Section V-D) on ``ExcavGym/UR5Trench-v0``.

    python -m agents.productivity --policy heuristic --terrain flat:-0.1 --episodes 1 \\
        --out docs/results/paper/productivity

``--policy heuristic`` is :class:`agents.trench_policy.PaperProcedure` (``K_bf = 3``,
time-optimal digs, entry at the far end of the highest remaining stretch); ``--policy
RUN_DIR`` loads ``RUN_DIR/model.zip`` with the algorithm named in ``RUN_DIR/run.json``
(as ``train.py --env trench`` / :mod:`agents.trench_train` writes it: ``algo`` and the
``env_config`` the model was trained in, which the evaluation env is built with; its
``objective`` unless ``--objective`` is given; ``heuristic``: ``time`` unless given;
a model whose observation/action spaces differ from the env's is an error). Episode ``i`` is reset with
seed ``S + i``. Writes ``DIR/results.json`` (``episodes``: seed, cycles, total_time,
removed_volume, cost, success, and the per-cycle records; ``summary``: success_rate,
mean_cycles, mean_total_time, mean_cost), ``DIR/results.md`` and, with ``--figure``, the
profile after each dig of the first episode (``DIR/profiles.png``). ``--executor
RUN_DIR`` digs every cycle with a policy trained in ``UR5Dig-v0`` (a ``python train.py``
run folder; :mod:`agents.dig_executor`) instead of the planner + tracker; each cycle's
``decide_s`` is the executor's decision time (its solves and every action).
``--seeds S1,S2,...`` runs those reset seeds instead; the heuristic's ``--lead`` (m) and
``--fallback-kbf K1,K2,...`` change its entry lead and its K_bf retries (recorded in the
JSON).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

PAPER_CYCLES = 5
"""Digs the paper needs in its productivity test (Fig. "Five continuous excavations")."""


def run_meta(spec: str) -> dict | None:
    """``None`` for ``"heuristic"``, else the run folder's ``run.json`` (``ValueError``
    naming what is missing or wrong)."""
    if spec == "heuristic":
        return None
    run = Path(spec)
    meta, model = run / "run.json", run / "model.zip"
    if not (meta.is_file() and model.is_file()):
        raise ValueError(f"--policy {spec!r} is invalid: 'heuristic' or a run folder with "
                         "run.json and model.zip")
    try:
        data = json.loads(meta.read_text())
    except (OSError, ValueError) as err:
        raise ValueError(f"--policy {spec!r}: {meta} is not valid JSON: {err}") from None
    if not isinstance(data, dict) or "algo" not in data:
        raise ValueError(f"--policy {spec!r}: {meta} names no 'algo'")
    if data.get("env", "trench") != "trench":
        raise ValueError(f"--policy {spec!r} was trained on env {data['env']!r}, not 'trench'")
    return data


def load_policy(spec: str, env, runway: float = 0.2,
                fallback_kbf: tuple[float, ...] | None = None, lead: float | None = None):
    """``"heuristic"`` or a run folder -> an object with ``predict(obs)``
    (``fallback_kbf``: the procedure's K_bf retries after a request that ran no dig;
    ``lead``: how far beyond a stretch's far end it enters, m; ``None``: its defaults,
    2 then 1 and 0.03 m)."""
    meta = run_meta(spec)
    if meta is None:
        from agents.trench_policy import PaperProcedure

        kw = {} if fallback_kbf is None else {"fallback_kbf": tuple(fallback_kbf)}
        if lead is not None:
            kw["lead"] = float(lead)
        return PaperProcedure(env, runway=runway, **kw)
    from agents.algos import load_model

    try:
        model = load_model(meta["algo"], Path(spec) / "model.zip")
    except (ValueError, KeyError, OSError, RuntimeError) as err:
        raise ValueError(f"--policy {spec!r}: model.zip does not load as "
                         f"{meta['algo']!r}: {str(err).splitlines()[0] if str(err) else err}") from None
    for name in ("observation_space", "action_space"):
        if getattr(model, name).shape != getattr(env, name).shape:
            raise ValueError(f"--policy {spec!r}: the model's {name} {getattr(model, name).shape} "
                             f"is not the env's {getattr(env, name).shape}")
    return model


def run_episode(env, policy, seed: int, keep_profiles: bool = False) -> dict:
    """One seeded episode of ``policy``; returns its record (and the profiles)."""
    u = env.unwrapped
    obs, info = env.reset(seed=int(seed))
    xs = np.linspace(0.3, 0.9, 121)
    profiles = [u.profile_line(xs).tolist()] if keep_profiles else []
    cycles, total_cost, removed, rec = 0, 0.0, 0.0, []
    while True:
        a, _ = policy.predict(obs, deterministic=True)
        obs, _, term, trunc, info = env.step(a)
        cycles += 1
        total_cost += info["cost"]
        removed += info["removed_volume"]
        rec.append({k: info[k] for k in (
            "entry_x", "kbf_request", "kbf", "feasible", "dig_reason", "cycle_time", "dig_time",
            "move_time", "removed_volume", "collected_volume", "spilled_volume",
            "dumped_volume", "cost", "region_above_volume", "volume_error")})
        rec[-1]["plan_time_s"] = float(u.last_cycle.plan_time_s)
        rec[-1]["decide_s"] = float(u.last_cycle.decide_s)
        rec[-1]["wall_s"] = float(u.last_cycle.wall_s)
        if keep_profiles:
            profiles.append(u.profile_line(xs).tolist())
        if term or trunc:
            break
    out = {"seed": int(seed), "cycles": cycles, "total_time": float(info["total_time"]),
           "removed_volume": float(removed), "cost": float(total_cost),
           "success": bool(info["is_success"]), "terrain_kind": info["terrain_kind"],
           "volume_error": float(info["volume_error"]),
           "spoil_volume": float(info["spoil_volume"]), "per_cycle": rec}
    if keep_profiles:
        out["profiles"] = {"x": xs.tolist(), "z": profiles}
    return out


def summarise(episodes: list[dict]) -> dict:
    def mean(k):
        return float(np.mean([e[k] for e in episodes])) if episodes else 0.0

    return {"episodes": len(episodes),
            "success_rate": float(np.mean([e["success"] for e in episodes])) if episodes else 0.0,
            "mean_cycles": mean("cycles"), "mean_total_time": mean("total_time"),
            "mean_cost": mean("cost"), "mean_removed_volume": mean("removed_volume"),
            "mean_decide_s_per_cycle": float(np.mean([c["decide_s"] for e in episodes
                                                      for c in e["per_cycle"]]))
            if episodes else 0.0,
            "mean_cost_per_cycle": float(np.mean([e["cost"] / max(e["cycles"], 1)
                                                  for e in episodes])) if episodes else 0.0}


def markdown(args, episodes: list[dict], summary: dict) -> str:
    lines = [f"# Productivity test: policy `{args.policy}`, terrain `{args.terrain}`, "
             f"executor `{args.executor}`", "",
             f"Paper (Section V-D): {PAPER_CYCLES} digs, K_bf = 3, joint speed <= 0.3 rad/s.", "",
             "| seed | kind | cycles | total time (s) | removed (m^3) | cost | success |",
             "|---:|---|---:|---:|---:|---:|---|"]
    for e in episodes:
        lines.append(f"| {e['seed']} | {e['terrain_kind']} | {e['cycles']} | "
                     f"{e['total_time']:.1f} | {e['removed_volume']:.2e} | {e['cost']:.3f} | "
                     f"{'yes' if e['success'] else 'no'} |")
    s = summary
    lines += ["", f"Success rate {s['success_rate']:.2f}; mean cycles {s['mean_cycles']:.2f} "
              f"(paper {PAPER_CYCLES}); mean total time {s['mean_total_time']:.1f} s; mean cost "
              f"{s['mean_cost']:.3f} ({s['mean_cost_per_cycle']:.4f} per cycle); the dig "
              f"executor's decision time {s['mean_decide_s_per_cycle']:.3f} s per cycle.", ""]
    if episodes:
        lines += ["Cycles of the first episode:", "",
                  "| # | entry x (m) | K_bf req. | K_bf swept | dig | cycle time (s) | dig (s) | "
                  "removed (m^3) | collected (m^3) | above target left (m^3) |",
                  "|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|"]
        for i, c in enumerate(episodes[0]["per_cycle"], 1):
            lines.append(f"| {i} | {c['entry_x']:.3f} | {c['kbf_request']:.2f} | {c['kbf']:.2f} | "
                         f"{c['dig_reason']} | {c['cycle_time']:.1f} | {c['dig_time']:.1f} | "
                         f"{c['removed_volume']:.2e} | {c['collected_volume']:.2e} | "
                         f"{c['region_above_volume']:.2e} |")
    return "\n".join(lines) + "\n"


def plot_profiles(ep: dict, env, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cfg = env.unwrapped.cfg
    xs, zs = np.asarray(ep["profiles"]["x"]), np.asarray(ep["profiles"]["z"])
    n = len(zs) - 1
    fig, axes = plt.subplots(1, max(n, 1), figsize=(3.2 * max(n, 1), 2.8), sharey=True,
                             squeeze=False)
    for i, ax in enumerate(axes[0]):
        ax.plot(xs, zs[i], color="0.6", ls="--", lw=1, label="before")
        ax.plot(xs, zs[i + 1], color="saddlebrown", lw=1.5, label="after")
        for xr in cfg.region:
            ax.axvline(xr, color="tab:blue", ls="--", lw=1)
        ax.axhline(cfg.target_height, color="tab:orange", ls="--", lw=1)
        c = ep["per_cycle"][i]
        ax.set_title(f"dig {i + 1}: entry {c['entry_x']:.2f} m", fontsize=9)
        ax.set_xlabel("x (m)")
    axes[0][0].set_ylabel("z (m), swing-0 plane")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _seeds_and_procedure_options(p: argparse.ArgumentParser,
                                 args) -> tuple[list[int], tuple | None]:
    """The reset seeds (``--seeds`` or ``--seed``/``--episodes``) and the procedure's
    ``--fallback-kbf``; ``p.error`` (exit 2, one line) on bad values."""
    seeds = [args.seed + i for i in range(args.episodes)]
    if args.seeds is not None:
        try:
            seeds = [int(v) for v in args.seeds.split(",") if v.strip()]
        except ValueError:
            p.error(f"--seeds {args.seeds!r} is invalid: comma-separated integers are required")
        if not seeds:
            p.error("--seeds is empty: give at least one integer seed")
    if args.lead is not None and (args.policy != "heuristic" or not np.isfinite(args.lead)
                                  or not 0.0 <= args.lead <= 0.2):
        p.error(f"--lead {args.lead} is invalid: a heuristic's lead in [0, 0.2] m")
    fallback = None
    if args.fallback_kbf is not None:
        if args.policy != "heuristic":
            p.error("--fallback-kbf is the heuristic's option; --policy is a run folder")
        try:
            fallback = tuple(float(v) for v in args.fallback_kbf.split(",") if v.strip())
        except ValueError:
            fallback = None
        if not fallback or not all(np.isfinite(fallback)):
            p.error(f"--fallback-kbf {args.fallback_kbf!r} is invalid: comma-separated "
                    "finite K_bf values are required, e.g. 4,2,1")
    return seeds, fallback


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.productivity", description=__doc__.split("\n")[0])
    p.add_argument("--policy", default="heuristic", help="'heuristic' or a run folder")
    p.add_argument("--terrain", default="flat:-0.1",
                   help="spec, .npz, a kind (flat|slope|bumps|step|mound), 'train' or 'heldout'")
    p.add_argument("--episodes", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True)
    p.add_argument("--objective", default=None, choices=("time", "length"),
                   help="planner objective of every dig (default: the run's; heuristic: "
                        "time, the paper's)")
    p.add_argument("--max-cycles", type=int, default=None)
    p.add_argument("--runway", type=float, default=0.2,
                   help="heuristic: never enter nearer than region start + RUNWAY m, so the "
                        "soil a dig pushes ahead lands beyond the region (0: no floor)")
    p.add_argument("--fallback-kbf", default=None,
                   help="heuristic: the K_bf requests tried at the same entry after a request "
                        "that ran no dig, comma-separated (default 2,1: the procedure's; e.g. "
                        "4,2,1 tries a larger swept volume first)")
    p.add_argument("--lead", type=float, default=None,
                   help="heuristic: enter LEAD m beyond the far end of the stretch it digs "
                        "(default 0.03)")
    p.add_argument("--seeds", default=None,
                   help="comma-separated reset seeds (instead of --seed/--episodes)")
    p.add_argument("--figure", action="store_true", help="plot the first episode's profiles")
    p.add_argument("--executor", default="planner",
                   help="who digs each cycle: 'planner' (plan + track, default) or a dig run "
                        "folder of python train.py (RUN_DIR[:warmstart_model.zip]): the "
                        "learned executor")
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error(f"--episodes {args.episodes} is invalid: it must be >= 1")
    seeds, fallback = _seeds_and_procedure_options(p, args)
    import gymnasium as gym

    import excav_gym  # noqa: F401

    try:
        meta = run_meta(args.policy)
        config = dict((meta or {}).get("env_config") or {})
        args.objective = args.objective or config.get("objective", "time")
        config["objective"] = args.objective
        from agents.dig_executor import load_executor

        executor = load_executor(args.executor)
        env = gym.make("ExcavGym/UR5Trench-v0", terrain=args.terrain, max_cycles=args.max_cycles,
                       config=config, executor=executor)
        lo, hi = env.unwrapped.cfg.kbf_range
        bad = [k for k in fallback or () if not lo <= k <= hi]
        if bad:
            raise ValueError(f"--fallback-kbf {bad[0]} is outside the env's K_bf range "
                             f"[{lo}, {hi}]")
        policy = load_policy(args.policy, env, runway=args.runway, fallback_kbf=fallback,
                             lead=args.lead)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    episodes = []
    t0 = time.perf_counter()
    for i, seed in enumerate(seeds):
        ep = run_episode(env, policy, seed, keep_profiles=args.figure and i == 0)
        episodes.append(ep)
        print(f"[{i + 1}/{len(seeds)}] seed {ep['seed']}: {ep['cycles']} cycles, "
              f"{ep['total_time']:.1f} s, success {ep['success']} "
              f"({time.perf_counter() - t0:.0f} s wall)", flush=True)
    summary = summarise(episodes)
    from excav_gym.fileio import atomic_write

    doc = {"policy": args.policy, "terrain": args.terrain, "objective": args.objective,
           "executor": args.executor,
           "runway": args.runway if args.policy == "heuristic" else None,
           "fallback_kbf": None if fallback is None else list(fallback),
           "lead": args.lead,
           "seeds": seeds,
           "episodes": episodes, "summary": summary,
           "wall_s": time.perf_counter() - t0}
    text_json, text_md = json.dumps(doc, indent=1), markdown(args, episodes, summary)
    atomic_write(out / "results.json", lambda f: f.write(text_json.encode()))
    atomic_write(out / "results.md", lambda f: f.write(text_md.encode()))
    if args.figure:
        plot_profiles(episodes[0], env, out / "profiles.png")
    env.close()
    print(f"wrote {out / 'results.json'}, {out / 'results.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
