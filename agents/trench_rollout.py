"""Rollout demonstrations for the trench scheduler: one step of policy improvement over the
paper's procedure at the first dig (the rollout algorithm: try each candidate action, follow
the base policy to the end, keep the best; Bertsekas, *Rollout, Policy Iteration, and
Distributed Reinforcement Learning*, 2020).

Why the first dig: the request grid (``benchmarks/trench_request_grid.py``,
``docs/results/paper/productivity/request_grid/``) showed that the procedure's first request
(entry 0.84 m, ``K_bf = 3``) leaves the region's far-end node 6-7 mm above the target on
flat terrain, 1-2 mm more than the success tolerance, and that shaving that sliver later is
where the long (12-cycle) episodes begin; a first request 1 cm further out or with a larger
``K_bf`` leaves none.

For every demonstration terrain (reset seeds ``demo_seed + i``) each candidate first request
- the procedure's entry plus ``entry_offsets`` (clipped into the env's entry range;
duplicates dropped) times ``kbf`` - is run as the first cycle, the procedure does the rest;
the kept episode is the best by :func:`rollout_key` (success, then fewest cycles, then least
total time, then least rule cost). The demonstrations are those episodes (their labels:
the executed actions); every rollout is reported, and ``env_steps`` counts all of them.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from agents.trench_config import TrenchTrainConfig, make_env


@dataclass(frozen=True)
class FirstThenProcedure:
    """``predict``: ``first`` (an action) on the episode's first cycle, then the procedure."""

    first: np.ndarray
    procedure: object

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        n = len(self.procedure.env.region.sample_x)
        a, _ = self.procedure.predict(obs)  # keeps the procedure's retry state in step
        if float(np.asarray(obs)[n + 1]) == 0.0:
            return np.asarray(self.first, dtype=np.float32), state
        return a, state


def rollout_key(summary: dict) -> tuple:
    """Higher is better: success, then fewer cycles, less total time, less rule cost."""
    return (summary["success"], -summary["cycles"], -summary["total_time"], -summary["cost"])


def candidates(env, obs, procedure, kbfs, entry_offsets) -> list[tuple[float, float]]:
    """``(entry_x, K_bf)`` candidates around the procedure's first request: its entry plus
    each offset (clipped into the env's range) times each ``K_bf``; the procedure's own
    request first, duplicates (within 0.1 mm) dropped."""
    u = env.unwrapped
    e0 = procedure.entry(obs)
    lo, hi = u.cfg.entry_range
    out: list[tuple[float, float]] = [(e0, procedure.kbf)]
    for off in entry_offsets:
        for k in kbfs:
            c = (float(np.clip(e0 + off, lo, hi)), float(k))
            if not any(abs(c[0] - x) < 1e-4 and c[1] == y for x, y in out):
                out.append(c)
    return out


_WORKER: dict = {}


def _init(cfg: TrenchTrainConfig) -> None:
    from agents.trench_policy import PaperProcedure

    env = make_env(cfg)
    _WORKER.update(env=env, procedure=PaperProcedure(env, runway=cfg.runway))


def _run(task: tuple[int, tuple[float, float]]):
    from agents.trench_demos import run_demo_episode

    seed, cand = task
    env, proc = _WORKER["env"], _WORKER["procedure"]
    first = env.unwrapped.action_for(*cand)
    rows, summ = run_demo_episode(env, FirstThenProcedure(first, proc), seed)
    return seed, cand, rows, summ


def _first_candidates(cfg: TrenchTrainConfig) -> dict[int, list]:
    from agents.trench_policy import PaperProcedure

    env = make_env(cfg)
    proc = PaperProcedure(env, runway=cfg.runway)
    out = {}
    for i in range(cfg.demo_episodes):
        seed = cfg.demo_seed + i
        obs, _ = env.reset(seed=seed)
        out[seed] = candidates(env, obs, proc, cfg.rollout_kbf, cfg.rollout_entry_offsets)
    env.close()
    return out


def collect_rollout_demos(cfg: TrenchTrainConfig, say=print):
    """The rollout teacher's demonstrations (see the module docstring) -> a
    :class:`agents.demos.DemoSet`; ``say`` gets one line per rollout and per terrain.
    Runs ``cfg.demo_workers`` processes. Returns ``(demos, report)``: ``report`` one dict
    per rollout (seed, ``first_entry_x``, ``first_kbf``, cycles, success, total time, rule
    cost, mean requested K_bf, ``kept``, ``procedure_first``)."""
    from agents.trench_demos import demo_set

    cands = _first_candidates(cfg)
    tasks = [(seed, c) for seed, cs in cands.items() for c in cs]
    results: dict[int, list] = {seed: [] for seed in cands}
    report = []
    ctx = multiprocessing.get_context("spawn")  # a fresh PyBullet client per worker
    with ProcessPoolExecutor(max_workers=cfg.demo_workers, mp_context=ctx, initializer=_init,
                             initargs=(cfg,)) as pool:
        for j, (seed, cand, rows, summ) in enumerate(pool.map(_run, tasks), 1):
            results[seed].append((cand, rows, summ))
            report.append({**summ, "first_entry_x": cand[0], "first_kbf": cand[1]})
            say(f"rollout {j}/{len(tasks)} seed {seed} first ({cand[0]:.3f} m, K_bf "
                f"{cand[1]:g}): {summ['cycles']} cycles, {summ['total_time']:.1f} s, "
                f"success {summ['success']}")
    kept = []
    for seed, rs in results.items():
        cand, rows, summ = max(rs, key=lambda r: rollout_key(r[2]))  # ties: the first listed
        base = next(s for c, _, s in rs if c == cands[seed][0])
        say(f"terrain {seed}: kept first ({cand[0]:.3f} m, K_bf {cand[1]:g}): "
            f"{summ['cycles']} cycles, success {summ['success']} (the procedure's first: "
            f"{base['cycles']} cycles, success {base['success']})")
        kept.append((rows, summ))
        for r in report:
            if r["seed"] == seed:
                first = (r["first_entry_x"], r["first_kbf"])
                r["procedure_first"], r["kept"] = first == cands[seed][0], first == cand
    steps = sum(r["cycles"] for r in report)
    d = demo_set(kept, len(tasks), steps)
    return d, report


__all__ = ["FirstThenProcedure", "candidates", "collect_rollout_demos", "rollout_key"]
