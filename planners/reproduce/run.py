"""Running the reproduction: every part as independent tasks in one pool of workers.

A task is one Table I or II condition (at one band or rule cone) or one Section V-A
condition at one ``K_bf`` level. Tasks run in worker processes (this machine's process
pool, or Ray actors with ``backend="ray"``: :mod:`excav_gym.parallel`), each limited to
one BLAS/OpenMP thread (:func:`planners.threads.solver_threads`), longest first; each result
is written to ``DIR/parts/<task>.json`` as soon as it finishes, so ``--resume`` reuses the
tasks of an identical configuration. The V-A tasks import :mod:`agents.kbf_soil` inside
the worker (the planners library never imports ``agents`` at module level).
"""

from __future__ import annotations

import importlib
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from planners.compare.conditions import CONDITIONS
from planners.reproduce.config import ReproduceConfig
from planners.result import write_json_atomic
from planners.threads import solver_threads

RUNNERS = {
    "t1": ("planners.reproduce.table1", "run_condition"),
    "t2": ("planners.reproduce.table2", "run_condition"),
    "kbf": ("agents.kbf_soil", "run_level"),
}
"""Task kind -> (module, function); the module is imported in the worker."""
COST = {"t1": 1.0, "t2": 6.0, "kbf": 4.0}
"""Rough relative cost of a task kind (longest first keeps both workers busy)."""


@dataclass(frozen=True)
class Task:
    key: str
    kind: str
    kwargs: dict[str, Any] = field(default_factory=dict)
    group: str = ""

    @property
    def cost(self) -> float:
        c = COST[self.kind]
        if self.kind == "t2":
            c *= self.kwargs.get("starts", 1) * len(self.kwargs.get("methods", (1, 1, 1, 1)))
        if self.kind == "kbf":
            c *= self.kwargs.get("trials", 1) * (1.5 if self.kwargs.get("finish_time", 10) < 8 else 1.0)
        return c


def run_task(kind: str, kwargs: dict[str, Any]) -> dict[str, Any]:
    """Run one task in this process (one solver thread)."""
    module, fn = RUNNERS[kind]
    with solver_threads(1):
        return getattr(importlib.import_module(module), fn)(**kwargs)


def _run(task: Task) -> dict[str, Any]:
    return run_task(task.kind, task.kwargs)


def _cond(name: str) -> dict[str, float]:
    c = next(c for c in CONDITIONS if c.name == name)
    return {"x": c.x, "z": c.z, "kbf": c.kbf}


def tasks(cfg: ReproduceConfig) -> list[Task]:
    """Every task of ``cfg``'s parts."""
    out: list[Task] = []
    parts = set(cfg.parts)
    if "table1" in parts:
        for n in cfg.conditions:
            out.append(Task(f"t1_{n}", "t1", {"cond": _cond(n), "kbf_width": cfg.kbf_width,
                                              "starts": cfg.t1_starts, "seed": cfg.seed}, "table1"))
    if "table2" in parts:
        for n in cfg.conditions:
            out.append(Task(f"t2_{n}", "t2", {"cond": _cond(n), "kbf_width": cfg.kbf_width,
                                              "starts": cfg.t2_starts, "seed": cfg.seed,
                                              "methods": list(cfg.t2_methods)}, "table2"))
    if "narrow" in parts:
        for n in cfg.narrow_conditions or cfg.conditions:
            out.append(Task(f"t2n_{n}", "t2", {"cond": _cond(n), "kbf_width": cfg.narrow_width,
                                               "starts": cfg.narrow_starts or cfg.t2_starts,
                                               "seed": cfg.seed,
                                               "methods": list(cfg.narrow_methods or cfg.t2_methods)},
                            "narrow"))
    if "sensitivity" in parts:
        for cone in cfg.cones:
            for n in cfg.sens_conditions:
                out.append(Task(f"s1_c{cone:g}_{n}", "t1", {
                    "cond": _cond(n), "kbf_width": cfg.kbf_width, "starts": cfg.sens_starts,
                    "seed": cfg.seed, "cone_deg": cone}, f"sens1_{cone:g}"))
                out.append(Task(f"s2_c{cone:g}_{n}", "t2", {
                    "cond": _cond(n), "kbf_width": cfg.kbf_width, "starts": cfg.sens_starts,
                    "seed": cfg.seed, "cone_deg": cone, "methods": list(cfg.sens_methods)},
                    f"sens2_{cone:g}"))
    if "kbf" in parts:
        for name, terrain, ft in cfg.kbf_conditions:
            for k in cfg.kbf_levels:
                out.append(Task(f"kbf_{name}_k{k:g}", "kbf", {
                    "terrain": terrain, "finish_time": ft, "kbf": k,
                    "kbf_width": cfg.kbf_band_width, "trials": cfg.kbf_trials,
                    "seed": cfg.seed, "n_starts": cfg.kbf_plan_starts}, f"kbf_{name}"))
    return out


def _cached(path: Path, task: Task) -> dict[str, Any] | None:
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return d.get("result") if d.get("kwargs") == json.loads(json.dumps(task.kwargs)) else None


def execute(task_list: list[Task], out_dir: Path, workers: int = 2, resume: bool = False,
            progress: bool = True, backend: str = "process",
            address: str | None = None) -> dict[str, dict[str, Any]]:
    """Run (or reuse) every task; ``key -> result``. ``backend``/``address``: where the
    tasks run (:func:`excav_gym.parallel.open_pool`; the same results on each)."""
    from tqdm import tqdm

    from excav_gym.parallel import check_backend, open_pool

    check_backend(backend, address)

    parts = out_dir / "parts"
    parts.mkdir(parents=True, exist_ok=True)
    done: dict[str, dict[str, Any]] = {}
    todo = []
    for t in task_list:
        hit = _cached(parts / f"{t.key}.json", t) if resume else None
        if hit is not None:
            done[t.key] = hit
        else:
            todo.append(t)
    todo.sort(key=lambda t: -t.cost)
    bar = tqdm(total=len(task_list), initial=len(done), desc="reproduce", unit="task",
               disable=not progress)

    def finish(t: Task, res: dict[str, Any]) -> None:
        done[t.key] = res
        write_json_atomic({"key": t.key, "kind": t.kind, "kwargs": t.kwargs, "result": res},
                          parts / f"{t.key}.json")
        bar.set_postfix_str(t.key)
        bar.update()

    if todo:
        # one task on the process pool: in this process (Ray runs where it was asked to)
        n = 1 if backend == "process" and len(todo) <= 1 else workers
        with open_pool(backend, n, _run, address=address) as pool:
            for i, res in pool.imap(todo):
                finish(todo[i], res)
    bar.close()
    return done


def reproduce(cfg: ReproduceConfig, out_dir: str | os.PathLike[str] = "docs/results/paper",
              workers: int = 2, resume: bool = False, progress: bool = True,
              backend: str = "process", address: str | None = None) -> dict[str, Any]:
    """Run ``cfg`` and write every table, JSON, Markdown and figure under ``out_dir``
    (``backend``/``address``: where the tasks run, see :func:`execute`)."""
    from planners.reproduce.report import write_all

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    task_list = tasks(cfg)
    results = execute(task_list, out, workers, resume, progress, backend, address)
    wall = time.perf_counter() - t0
    stamp = out / "parts" / "wall_time.json"
    keys = sorted(t.key for t in task_list)
    if wall < 5.0 and resume:  # every task reused: report the run that computed them
        try:
            prev = json.loads(stamp.read_text())
            if prev.get("tasks") == keys:
                wall = float(prev["wall_time_s"])
        except (OSError, ValueError, KeyError):
            pass
    else:
        write_json_atomic({"wall_time_s": wall, "tasks": keys}, stamp)
    return write_all(cfg, task_list, results, out, wall, workers)
