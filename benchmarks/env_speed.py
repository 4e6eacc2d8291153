"""Speed and memory benchmark of ``ExcavGym/UR5Dig-v0``.

Measures, in one run on this machine:

* the raw PyBullet bound: the same robot and heightfield stepped with the same 24
  substeps per control step under random velocity commands, without the soil model,
  observation, costs or rewards (``excav_gym.bullet_bench.raw_step_bench``);
* env steps/s in one process (``gymnasium.make``, random actions, auto-reset), measured in
  chunks interleaved with the raw bound so that both see the same machine load, after
  ``--warm-resets`` resets (the soil model caches tables per soil parameters; a long
  training run sees the warm state);
* env steps/s with SB3 ``SubprocVecEnv`` on 2 workers (total env steps over both);
* resident memory (RSS) growth over 500 resets (each followed by a few steps);
* milliseconds per 320x240 ``rgb_array`` frame.

Prints a table and writes JSON (``--out``, default ``results/env_speed.json``)::

    python benchmarks/env_speed.py [--steps 4000] [--resets 500] [--out results/env_speed.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import psutil
from tqdm import tqdm

import excav_gym
from excav_gym.bullet_bench import raw_step_bench
from excav_gym.fileio import write_text_atomic

ENV_ID = "ExcavGym/UR5Dig-v0"
TARGETS = {
    "ratio_to_raw": 0.70,
    "single_steps_per_s": 1000.0,
    "rss_growth_mb": 50.0,
    "frame_ms": 30.0,
}


def env_chunk(env, rng: np.random.Generator, steps: int, stats: dict) -> float:
    """Step ``env`` ``steps`` times with random actions (auto-reset); returns seconds."""
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(rng.uniform(-1.0, 1.0, 4).astype(np.float32))
        stats["in_soil"] += bool(info["in_soil"])
        if terminated or truncated:
            t = time.perf_counter()
            env.reset()
            stats["reset_s"] += time.perf_counter() - t
            stats["episodes"] += 1
    return time.perf_counter() - start


def _timed(obj, name: str, stats: dict, key: str) -> None:
    """Accumulate the time spent in ``obj.name`` into ``stats[key]``."""
    fn = getattr(obj, name)

    def wrapper(*args, **kwargs):
        t = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            stats[key] += time.perf_counter() - t

    setattr(obj, name, wrapper)


def single_process(steps: int, chunks: int, seed: int, warm_resets: int) -> dict:
    env = gym.make(ENV_ID)
    env.reset(seed=seed)
    for _ in tqdm(range(warm_resets), desc="warm-up resets", unit="reset"):
        env.reset()  # fills the soil model's per-soil caches (steady state of a long run)
    rng = np.random.default_rng(seed)
    stats = {"in_soil": 0, "reset_s": 0.0, "episodes": 0, "soil_reset_s": 0.0}
    env_chunk(env, rng, 200, dict(stats))  # warm-up steps
    _timed(env.unwrapped.soil, "reset", stats, "soil_reset_s")
    chunk = max(1, steps // chunks)
    env_time = raw_time = 0.0
    with tqdm(total=2 * chunk * chunks, desc="env vs raw (1 process)", unit="step") as bar:
        for k in range(chunks):
            env_time += env_chunk(env, rng, chunk, stats)
            bar.update(chunk)
            rate = raw_step_bench(steps=chunk, seed=seed + k)
            raw_time += chunk / rate
            bar.update(chunk)
    env.close()
    n = chunk * chunks
    episodes = max(stats["episodes"], 1)
    return {
        "steps": n,
        "env_steps_per_s": n / env_time,
        "raw_steps_per_s": n / raw_time,
        "ratio_to_raw": raw_time / env_time,
        "ratio_to_raw_without_resets": raw_time / (env_time - stats["reset_s"]),
        "episodes": stats["episodes"],
        "mean_reset_ms": 1e3 * stats["reset_s"] / episodes,
        "mean_soil_reset_ms": 1e3 * stats["soil_reset_s"] / episodes,
        "reset_share": stats["reset_s"] / env_time,
        "in_soil_fraction": stats["in_soil"] / n,
        "warm_resets": warm_resets,
    }


def _make_env():
    import gymnasium as gym  # noqa: F811 (runs in the worker)

    return gym.make(f"excav_gym:{ENV_ID}")


def subproc(steps: int, seed: int) -> dict:
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = SubprocVecEnv([_make_env, _make_env])
    vec.seed(seed)
    vec.reset()
    rng = np.random.default_rng(seed)
    for _ in range(50):  # warm-up
        vec.step(rng.uniform(-1, 1, (2, 4)).astype(np.float32))
    start = time.perf_counter()
    for _ in tqdm(range(steps), desc="SubprocVecEnv x2", unit="step"):
        vec.step(rng.uniform(-1, 1, (2, 4)).astype(np.float32))
    elapsed = time.perf_counter() - start
    vec.close()
    return {"workers": 2, "vec_steps": steps, "env_steps_per_s": 2 * steps / elapsed}


def memory(resets: int, seed: int) -> dict:
    proc = psutil.Process(os.getpid())
    env = gym.make(ENV_ID)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(20):  # warm-up: caches and allocator pools
        env.reset()
        env.step(rng.uniform(-1, 1, 4).astype(np.float32))
    before = proc.memory_info().rss
    for _ in tqdm(range(resets), desc="RSS over resets", unit="reset"):
        env.reset()
        for _ in range(3):
            env.step(rng.uniform(-1, 1, 4).astype(np.float32))
    after = proc.memory_info().rss
    env.close()
    return {
        "resets": resets,
        "rss_before_mb": before / 2**20,
        "rss_after_mb": after / 2**20,
        "rss_growth_mb": (after - before) / 2**20,
    }


def frames(n: int, seed: int, width: int = 320, height: int = 240) -> dict:
    env = gym.make(ENV_ID, render_mode="rgb_array", render_width=width, render_height=height)
    env.reset(seed=seed)
    env.render()
    times = []
    for _ in tqdm(range(n), desc="rgb_array frames", unit="frame"):
        env.step(env.action_space.sample())
        t = time.perf_counter()
        frame = env.render()
        times.append(time.perf_counter() - t)
    env.close()
    assert frame.shape == (height, width, 3)
    return {
        "frames": n,
        "size": [width, height],
        "frame_ms_median": 1e3 * float(np.median(times)),
        "frame_ms_mean": 1e3 * float(np.mean(times)),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=4000, help="single-process env steps")
    ap.add_argument("--chunks", type=int, default=8, help="env/raw interleaving chunks")
    ap.add_argument("--vec-steps", type=int, default=1500, help="SubprocVecEnv steps")
    ap.add_argument("--resets", type=int, default=500)
    ap.add_argument(
        "--warm-resets", type=int, default=300, help="resets before timing (soil caches)"
    )
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="results/env_speed.json")
    args = ap.parse_args(argv)
    if args.warm_resets < 0:
        print("error: --warm-resets must be >= 0", file=sys.stderr)
        return 2
    for name in ("steps", "chunks", "vec_steps", "resets", "frames"):
        if getattr(args, name) < 1:
            print(f"error: --{name.replace('_', '-')} must be >= 1", file=sys.stderr)
            return 2

    load0 = os.getloadavg()
    single = single_process(args.steps, args.chunks, args.seed, args.warm_resets)
    vec = subproc(args.vec_steps, args.seed)
    mem = memory(args.resets, args.seed)
    frame = frames(args.frames, args.seed)
    measured = {
        "ratio_to_raw": single["ratio_to_raw"],
        "single_steps_per_s": single["env_steps_per_s"],
        "rss_growth_mb": mem["rss_growth_mb"],
        "frame_ms": frame["frame_ms_median"],
    }
    passed = {
        "ratio_to_raw": measured["ratio_to_raw"] >= TARGETS["ratio_to_raw"],
        "single_steps_per_s": measured["single_steps_per_s"] >= TARGETS["single_steps_per_s"],
        "rss_growth_mb": measured["rss_growth_mb"] < TARGETS["rss_growth_mb"],
        "frame_ms": measured["frame_ms"] <= TARGETS["frame_ms"],
    }
    result = {
        "env_id": ENV_ID,
        "excav_gym": excav_gym.__version__,
        "command": " ".join(
            [Path(sys.argv[0]).name, *(argv if argv is not None else sys.argv[1:])]
        ),
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "load_average_start": load0,
            "load_average_end": os.getloadavg(),
        },
        "substeps": 24,
        "single_process": single,
        "subproc_vec_env": vec,
        "memory": mem,
        "render": frame,
        "targets": TARGETS,
        "measured": measured,
        "passed": passed,
    }
    out = Path(args.out)
    write_text_atomic(out, json.dumps(result, indent=2) + "\n")

    rows = [
        (
            "env steps/s, 1 process",
            f"{single['env_steps_per_s']:.0f}",
            ">= 1000",
            passed["single_steps_per_s"],
        ),
        ("raw PyBullet bound, steps/s", f"{single['raw_steps_per_s']:.0f}", "", None),
        ("ratio env / raw", f"{single['ratio_to_raw']:.2f}", ">= 0.70", passed["ratio_to_raw"]),
        ("env steps/s, SubprocVecEnv x2", f"{vec['env_steps_per_s']:.0f}", "", None),
        (
            f"RSS growth over {args.resets} resets, MB",
            f"{mem['rss_growth_mb']:.1f}",
            "< 50",
            passed["rss_growth_mb"],
        ),
        (
            "ms per 320x240 rgb_array frame",
            f"{frame['frame_ms_median']:.1f}",
            "<= 30",
            passed["frame_ms"],
        ),
        (
            "ratio env / raw without the resets",
            f"{single['ratio_to_raw_without_resets']:.2f}",
            "",
            None,
        ),
        (
            "mean reset, ms (of which soil model)",
            f"{single['mean_reset_ms']:.2f} ({single['mean_soil_reset_ms']:.2f})",
            "",
            None,
        ),
        ("share of env time in resets", f"{100 * single['reset_share']:.0f} %", "", None),
        ("steps with the tip in the soil", f"{100 * single['in_soil_fraction']:.0f} %", "", None),
    ]
    print()
    print("| measure | value | target | ok |")
    print("| --- | ---: | --- | --- |")
    for name, value, target, ok in rows:
        print(f"| {name} | {value} | {target} | {'' if ok is None else ('yes' if ok else 'NO')} |")
    print(f"\nload average {load0[0]:.2f} -> {os.getloadavg()[0]:.2f}; wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
