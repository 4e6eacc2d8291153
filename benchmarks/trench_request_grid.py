"""Can any request rescue a stuck trench episode? A grid of dig requests on one state.

The long (12-cycle) episodes of ``ExcavGym/UR5Trench-v0`` repeat requests the planner cannot
plan (``docs/results/paper/productivity/scheduler.md``, v4). Whether a *scheduler* could do
better there depends on whether some request plans and digs from that state at all. This
script replays the paper's procedure for ``--prefix`` cycles on one seeded terrain (the
env is exactly deterministic per seed), then tries every (entry x, K_bf) request of a grid
as the next cycle, each from a fresh replay, and records what it did::

    python benchmarks/trench_request_grid.py --terrain train --seed 10025 --prefix 2 \\
        --out docs/results/paper/productivity/request_grid/train-10025-after2.json

Prints a table (rows: entry x, columns: K_bf; a cell: the dig's outcome and the volume it
removed from above the target, cm^3) and writes JSON with every request's info.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

SHORT = {"success": "ok", "no_plan": "-", "no_start": "ns", "arm_contact": "arm",
         "left_terrain": "left", "time_limit": "time"}


def _floats(text: str, name: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SystemExit(f"error: --{name} {text!r} is not a comma-separated list of numbers") from None
    if not vals:
        raise SystemExit(f"error: --{name} is empty; give at least one number")
    return vals


def replay(env, seed: int, prefix: int):
    """Reset on ``seed`` and run the paper's procedure for ``prefix`` cycles; returns the
    observation, the procedure's records of those cycles and whether the episode ended."""
    from agents.trench_policy import PaperProcedure

    pol = PaperProcedure(env)
    obs, info = env.reset(seed=seed)
    rec = []
    for _ in range(prefix):
        a, _ = pol.predict(obs)
        obs, _, term, trunc, info = env.step(a)
        rec.append({k: info[k] for k in ("entry_x", "kbf_request", "feasible", "dig_reason",
                                         "region_above_volume", "region_done")})
        if term or trunc:
            return obs, rec, True
    return obs, rec, False


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--terrain", default="train", help="the trench env's terrain (train, heldout, a spec)")
    p.add_argument("--seed", type=int, required=True, help="the episode's reset seed")
    p.add_argument("--prefix", type=int, required=True, help="procedure cycles before the grid")
    p.add_argument("--entries", default="0.45,0.5,0.55,0.6,0.65,0.7,0.75,0.8,0.85")
    p.add_argument("--kbfs", default="1,2,3,4")
    p.add_argument("--objective", default="time", choices=("time", "length"))
    p.add_argument("--out", required=True, help="JSON file to write")
    args = p.parse_args(argv)
    if args.prefix < 0:
        raise SystemExit(f"error: --prefix {args.prefix} is invalid: it must be >= 0")
    entries, kbfs = _floats(args.entries, "entries"), _floats(args.kbfs, "kbfs")
    import gymnasium as gym

    import excav_gym  # noqa: F401

    try:
        env = gym.make("ExcavGym/UR5Trench-v0", terrain=args.terrain,
                       config={"objective": args.objective})
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    u = env.unwrapped
    (e0, e1), (k0, k1) = u.cfg.entry_range, u.cfg.kbf_range
    for e in entries:
        if not e0 <= e <= e1:
            raise SystemExit(f"error: entry {e} is outside the env's entry range [{e0}, {e1}] m")
    for k in kbfs:
        if not k0 <= k <= k1:
            raise SystemExit(f"error: K_bf {k} is outside the env's range [{k0}, {k1}]")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    obs0, prefix_rec, ended = replay(env, args.seed, args.prefix)
    if ended:
        raise SystemExit(f"error: the episode ended within the {args.prefix} prefix cycles")
    above0 = prefix_rec[-1]["region_above_volume"] if prefix_rec else None
    from excav_gym.envs.trench_env import PROFILE_SCALE

    xs = u.region.sample_x
    profile_cm = (np.asarray(obs0[: len(xs)], float) * PROFILE_SCALE * 100).round(2).tolist()
    print("profile above target (cm) at x = " + ", ".join(
        f"{x:.2f}: {z:+.1f}" for x, z in zip(xs, profile_cm, strict=True)), flush=True)
    rows = []
    t0 = time.perf_counter()
    for e in entries:
        for k in kbfs:
            replay(env, args.seed, args.prefix)
            w = time.perf_counter()
            obs1, _, term, _, info = env.step(u.action_for(e, k))
            rows.append({"entry_x": e, "kbf_request": k, "feasible": info["feasible"],
                         "dig_reason": info["dig_reason"], "kbf": info["kbf"],
                         "removed_volume": info["removed_volume"], "cost": info["cost"],
                         "region_above_volume": info["region_above_volume"],
                         "region_done": bool(info["region_done"]),
                         "plan_time_s": float(u.last_cycle.plan_time_s),
                         "profile_after_cm": (np.asarray(obs1[: len(xs)], float) * PROFILE_SCALE
                                              * 100).round(2).tolist(),
                         "cycle_wall_s": time.perf_counter() - w})
            r = rows[-1]
            print(f"entry {e:.2f} K_bf {k:.1f}: {r['dig_reason'] or 'no dig'}, removed "
                  f"{r['removed_volume'] * 1e6:.1f} cm^3, done {r['region_done']}, far end "
                  f"{r['profile_after_cm'][-1]:+.2f} cm, "
                  f"plan {r['plan_time_s']:.1f} s ({time.perf_counter() - t0:.0f} s)", flush=True)
            doc = {"terrain": args.terrain, "seed": args.seed, "prefix": args.prefix,
                   "objective": args.objective, "prefix_cycles": prefix_rec,
                   "region_above_before_cm3": None if above0 is None else above0 * 1e6,
                   "profile_x": np.asarray(xs).tolist(), "profile_above_target_cm": profile_cm,
                   "requests": rows, "wall_s": time.perf_counter() - t0}
            out.write_text(json.dumps(doc, indent=1))  # after every request: nothing is lost
    env.close()
    print(f"\nterrain {args.terrain} seed {args.seed} after {args.prefix} procedure cycles "
          f"(region above target: {doc['region_above_before_cm3']} cm^3)")
    print("entry \\ K_bf | " + " | ".join(f"{k:g}" for k in kbfs))
    for e in entries:
        cells = []
        for k in kbfs:
            r = next(r for r in rows if r["entry_x"] == e and r["kbf_request"] == k)
            tag = SHORT.get(r["dig_reason"], r["dig_reason"])
            cells.append(tag + ("" if not r["feasible"] else f" {r['removed_volume'] * 1e6:.0f}")
                         + (" DONE" if r["region_done"] else ""))
        print(f"{e:.2f} | " + " | ".join(cells))
    n_ok = sum(r["feasible"] for r in rows)
    n_done = sum(r["region_done"] for r in rows)
    print(f"{n_ok}/{len(rows)} requests dug, {n_done} finished the region; wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
